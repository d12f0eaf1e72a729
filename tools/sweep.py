"""Run the cells of one experiment (seeds x tasks x variants), sharded, skipping finished runs.

The per-experiment scripts in ``scripts/sweeps/`` only list their variants and call this runner:

    python -m tools.sweep --experiment=table1 \\
        --paper_tasks="antmaze-medium-navigate-v0 ..." --cpu_tasks="pointmaze-medium-navigate-v0 ..." \\
        --cell="hiql --agent=agents/hiql.py" \\
        --cell="dream_hiql --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"

What runs is ``tools.cells``'s: a cell is (seed, task, variant), ``--cell`` is ``[group=NAME] VARIANT
ARG...`` with placeholders such as ``{noisy}``, and every ``main.py`` command gets OGBench's per-task
overrides, the scale's flags (``paper``: ``--eval_episodes=50``; ``cpu``: ``--preset=cpu``), ``--seed``,
``--save_dir``, ``--run_group=<experiment>_<scale>``, ``--run_name=<task>__<variant>__sd<seed>``,
``--progress=False`` and ``--extra_args`` (see that module). This module decides how they run.

Order and selection: cells are enumerated seed-major (all tasks and variants of seed 0 first, so a
partial sweep already fills every cell), numbered from 0; ``--shard=i/n`` keeps cells i, i+n, i+2n, ...
(before skipping, so a shard's cells do not depend on what has finished). A cell whose run directory
finished (``tools.runs.run_status``: eval.csv reaches ``flags.train_steps``) is skipped; one that
started but did not finish is restarted from scratch with ``--overwrite`` (``--unfinished=resume``:
continued with main.py's ``--resume`` where the run left its rolling checkpoint,
``utils.run_dir.ROLLING_CHECKPOINT``), unless a file in it changed in the last ``--active_grace_s``
seconds (600): then it is taken to be running in another worker or on another machine and skipped.
``--dry_run`` prints the commands (finished ones as ``# skip`` comments) and runs nothing.
``--variants="hiql dream_hiql"`` keeps only those of the script's variants (before numbering and
sharding), e.g. one agent of Table 1 on a new task.

Execution: ``--workers=N`` runs N cells at a time, each as its own ``main.py`` process, output to
``<save_dir>/<run_group>/_logs/<run_name>.log`` (with the git commit at the cell's start and the command at its
top).
With N > 1 and no ``XLA_PYTHON_CLIENT_MEM_FRACTION`` set, each process gets 0.9/N of a GPU's memory
(JAX would otherwise pre-allocate 75 % in the first one). ``--ray_address=ADDR`` (``local`` starts a
local cluster) submits one Ray task per cell instead (``pip install -r requirements-sweeps.txt``);
the task runs the same command in this repository's directory, so every Ray node must have the
checkout and ``--save_dir`` at the same paths (a shared file system). ``--dry_run_cmd=TEMPLATE``
replaces ``main.py`` by a shell command (``{run_dir}``, ``{run_name}``, ``{task}``, ``{variant}``,
``{seed}``, ``{log}``, shell-quoted) for testing the machinery without training.

Every option also reads an environment variable (the scripts' interface): SEEDS, TASKS, SCALE,
SHARD, DRY_RUN, WORKERS, RAY_ADDRESS, SAVE_DIR, EXTRA_ARGS, PYTHON, UNFINISHED, ACTIVE_GRACE_S,
VARIANTS; a command-line flag wins.
"""

import argparse
import concurrent.futures
import os
import re
import shlex
import subprocess
import sys
import threading
import time

from tools.cells import DEFAULT_SEEDS, SCALES, enumerate_cells, normalize_task, parse_cell
from tools.runs import REPO_ROOT, has_rolling_checkpoint, run_status
from utils.environment import checkout_commit
from utils.flag_defs import arg_type
from utils.validation import OneLineArgumentParser, run_cli
from utils.files import open_log


def parse_shard(text):
    match = re.fullmatch(r'\s*(\d+)\s*/\s*(\d+)\s*', text or '0/1')
    if not match or int(match.group(2)) < 1 or int(match.group(1)) >= int(match.group(2)):
        raise ValueError(f'SHARD must be i/n with 0 <= i < n (got {text!r})')
    return int(match.group(1)), int(match.group(2))


def shard(cells, index, count):
    return [c for c in cells if c.index % count == index]


def status_of(cell, active_grace_s=0.0, now=None):
    """'finished' (skip), 'absent' (start), 'active' (skip) or anything else (restart, see ``final_command``).

    An unfinished run directory with a file changed in the last ``active_grace_s`` seconds is taken
    to be running elsewhere (another worker, shard or machine) and left alone: restarting it with
    ``--overwrite`` would have two processes writing one run directory.
    """
    path = _abs(cell.run_dir)
    status = run_status(path)
    if status in ('absent', 'finished') or active_grace_s <= 0:
        return status
    newest = max((e.stat().st_mtime for e in os.scandir(path) if e.is_file()), default=0.0)
    return 'active' if (now or time.time()) - newest < active_grace_s else status


def _abs(path):
    return path if os.path.isabs(path) else os.path.join(REPO_ROOT, path)


def final_command(cell, status, dry_run_cmd=None, unfinished='overwrite'):
    """The command that runs ``cell`` (a list; a shell command under ``bash -c`` for --dry_run_cmd).

    A cell that started but did not finish restarts with ``--overwrite``; with ``unfinished='resume'``
    it continues with ``--resume`` where its run directory holds main.py's rolling checkpoint.
    """
    if dry_run_cmd is not None:
        values = dict(run_dir=cell.run_dir, run_name=cell.run_name, task=cell.task, variant=cell.variant,
                      seed=str(cell.seed), log=cell.log_path())
        return ['bash', '-c', dry_run_cmd.format(**{k: shlex.quote(v) for k, v in values.items()})]
    if status in ('absent', 'finished', 'active'):
        return list(cell.cmd)
    if unfinished == 'resume' and has_rolling_checkpoint(_abs(cell.run_dir)):
        return cell.cmd + ['--resume']
    return cell.cmd + ['--overwrite']


def git_commit():
    """The commit a cell starts on, ``-dirty`` when the checkout has uncommitted changes."""
    return checkout_commit(mark_dirty=True)


def run_process(cmd, cwd, log_path, header, env=None):
    """Run one cell's command, its output appended to ``log_path``; returns the exit code (also the Ray task)."""
    os.makedirs(os.path.dirname(log_path) or '.', exist_ok=True)
    with open_log(log_path) as log:  # appended: a restarted or resumed cell keeps its earlier attempts' output
        log.write(header)
        log.flush()
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=log, stderr=subprocess.STDOUT, env=env)
        _PROCS.add(proc)
        try:
            return proc.wait()
        finally:
            _PROCS.discard(proc)


_PROCS = set()  # running child processes, terminated on Ctrl-C


def _header(cmd, commit):
    return (f'# commit: {commit}\n# started: {time.strftime("%Y-%m-%d %H:%M:%S")}\n'
            f'# command: {shlex.join(cmd)}\n')


def _log_path(cell):
    return _abs(cell.log_path())


def run_local(todo, workers, echo=print, relaunch=None):
    """Run the cells on ``workers`` local processes; returns (the cells that failed, those skipped at launch).

    Each cell's log names the commit of the checkout when that cell starts: a long sweep picks up
    commits made while it runs, and its logs say which cells ran on which.

    ``relaunch(cell)`` (if given) is asked again right before a cell starts: another sweep (another
    worker pool, another machine) may have finished or started it since this one was planned. It
    returns the command to run now, or None to skip the cell.
    """
    env = dict(os.environ)
    if workers > 1 and 'XLA_PYTHON_CLIENT_MEM_FRACTION' not in env:
        env['XLA_PYTHON_CLIENT_MEM_FRACTION'] = f'{0.9 / workers:.3f}'
    lock, failed, skipped = threading.Lock(), [], []

    def one(item):
        cell, cmd = item
        if relaunch is not None:
            cmd = relaunch(cell)
            if cmd is None:
                with lock:
                    echo(f'[cell {cell.index}] skip {cell.run_group}/{cell.run_name}: finished or running elsewhere '
                         'since this sweep started')
                    skipped.append(cell)
                return 0
        with lock:
            echo(f'[cell {cell.index}] start {cell.run_group}/{cell.run_name} (log: {cell.log_path()})')
        t0 = time.time()
        rc = run_process(cmd, REPO_ROOT, _log_path(cell), _header(cmd, git_commit()), env)
        with lock:
            echo(f'[cell {cell.index}] {"done" if rc == 0 else f"FAILED (exit {rc})"} {cell.run_name} '
                 f'in {time.time() - t0:.0f} s')
            if rc != 0:
                failed.append(cell)
        return rc

    pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers)
    try:
        list(pool.map(one, todo))
    except KeyboardInterrupt:
        for proc in list(_PROCS):
            proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
    return failed, skipped


def run_ray(todo, address, cpus_per_cell, gpus_per_cell, commit, echo=print, local_num_cpus=None):
    try:
        import ray
    except ImportError:
        raise SystemExit('error: --ray_address needs Ray, which is not installed: pip install ray '
                         '(or pip install -r requirements-sweeps.txt)')
    # Workers import this module by name, so they need the repository on their path (same path on every node).
    runtime_env = dict(env_vars=dict(PYTHONPATH=REPO_ROOT))
    if address == 'local':
        ray.init(address='local', num_cpus=local_num_cpus, include_dashboard=False, runtime_env=runtime_env,
                 log_to_driver=False)
    else:
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=cpus_per_cell, num_gpus=gpus_per_cell)(run_process)
        pending = {}
        for cell, cmd in todo:
            ref = task.remote(cmd, REPO_ROOT, _log_path(cell), _header(cmd, commit))
            pending[ref] = cell
            echo(f'[cell {cell.index}] submitted {cell.run_group}/{cell.run_name} (log: {cell.log_path()})')
        failed = []
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            cell = pending.pop(ready[0])
            try:
                rc = ray.get(ready[0])
            except Exception as e:  # a task that died (node lost, ...) counts as a failed cell
                echo(f'[cell {cell.index}] Ray task error: {type(e).__name__}: {e}')
                rc = -1
            echo(f'[cell {cell.index}] {"done" if rc == 0 else f"FAILED (exit {rc})"} {cell.run_name}')
            if rc != 0:
                failed.append(cell)
        return failed
    finally:
        ray.shutdown()


def _env(name, default=None):
    value = os.environ.get(name)
    return default if value is None or value == '' else value


def make_parser():
    p = OneLineArgumentParser(prog='python -m tools.sweep', description=__doc__.split('\n\n')[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--experiment', required=True, help='experiment name; the run group is <experiment>_<scale>')
    p.add_argument('--cell', action='append', default=[], help='[group=NAME] VARIANT ARG... (repeat)')
    p.add_argument('--paper_tasks', default='', help='default tasks at SCALE=paper (space-separated)')
    p.add_argument('--cpu_tasks', default='', help='default tasks at SCALE=cpu (space-separated)')
    p.add_argument('--tasks', default=_env('TASKS'), help='tasks (env TASKS); default: the scale\'s list')
    p.add_argument('--variants', default=_env('VARIANTS'),
                   help='only these of the --cell variants, by name (env VARIANTS); default: all')
    p.add_argument('--seeds', default=_env('SEEDS'), help=f'seeds (env SEEDS); default: {DEFAULT_SEEDS}')
    p.add_argument('--scale', default=_env('SCALE', 'paper'), choices=SCALES, help='env SCALE (default paper)')
    p.add_argument('--shard', default=_env('SHARD', '0/1'), help='i/n: run cells i, i+n, ... (env SHARD)')
    p.add_argument('--dry_run', action='store_true', default=_env('DRY_RUN', '0') not in ('0', 'false', 'False'),
                   help='print the commands, run nothing (env DRY_RUN=1)')
    p.add_argument('--workers', type=arg_type('integer', low=1), default=_env('WORKERS', '1'),
                   help='cells at a time (env WORKERS)')
    p.add_argument('--ray_address', default=_env('RAY_ADDRESS'),
                   help='submit one Ray task per cell to this cluster ("local": start one here; env RAY_ADDRESS)')
    p.add_argument('--ray_cpus_per_cell', type=arg_type('number', low=0, low_open=True), default=1.0)
    p.add_argument('--ray_gpus_per_cell', type=arg_type('number', low=0), default=0.0, help='e.g. 1 on a GPU cluster')
    p.add_argument('--ray_local_cpus', type=arg_type('integer', low=1), default=None,
                   help='CPUs of a --ray_address=local cluster')
    p.add_argument('--save_dir', type=arg_type('writable_dir'), default=_env('SAVE_DIR', 'exp'),
                   help='env SAVE_DIR (default exp)')
    p.add_argument('--python', default=_env('PYTHON', sys.executable), help='interpreter for main.py (env PYTHON)')
    p.add_argument('--extra_args', default=_env('EXTRA_ARGS', ''), help='appended to every command (env EXTRA_ARGS)')
    p.add_argument('--unfinished', default=_env('UNFINISHED', 'overwrite'), choices=('overwrite', 'resume'),
                   help='a started, unfinished cell: restart it (--overwrite) or continue it (--resume, where '
                        'main.py left a rolling checkpoint); env UNFINISHED')
    p.add_argument('--active_grace_s', type=arg_type('number', low=0), default=_env('ACTIVE_GRACE_S', 600.0),
                   help='skip an unfinished run whose files changed this recently (running elsewhere); 0: never '
                        '(env ACTIVE_GRACE_S)')
    p.add_argument('--dry_run_cmd', default=None, help='run this shell template instead of main.py (tests)')
    return p


def select_variants(variants, names):
    """The variants named in ``names``, in the script's order; an unknown name is an error naming the known ones."""
    known = [v.name for v in variants]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f'VARIANTS names {" ".join(unknown)}, which this sweep does not have; choose from '
                         f'{" ".join(known)}')
    return [v for v in variants if v.name in names]


def plan(args):
    """(all cells, this shard's cells with their status)."""
    variants = [parse_cell(c) for c in args.cell]
    if not variants:
        raise ValueError('no --cell given')
    if args.variants:
        variants = select_variants(variants, args.variants.split())
    tasks_text = args.tasks if args.tasks else (args.paper_tasks if args.scale == 'paper' else args.cpu_tasks)
    tasks = [normalize_task(t) for t in tasks_text.split()]
    seeds = [int(s) for s in (args.seeds or DEFAULT_SEEDS[args.scale]).split()]
    if not tasks or not seeds:
        raise ValueError('no tasks or no seeds: set TASKS / SEEDS')
    cells = enumerate_cells(args.experiment, variants, tasks, seeds, args.scale, args.save_dir, args.python,
                            shlex.split(args.extra_args))
    index, count = parse_shard(args.shard)
    mine = shard(cells, index, count)
    return cells, [(c, status_of(c, args.active_grace_s)) for c in mine]


SKIPPED = ('finished', 'active')  # statuses whose cell is not run


def launch_command(cell, status, args):
    """The command to run ``cell`` in ``status`` (None to skip it): at planning and again at launch."""
    return None if status in SKIPPED else final_command(cell, status, args.dry_run_cmd, args.unfinished)


def main(argv=None, echo=print):
    args = make_parser().parse_args(argv)
    try:
        cells, mine = plan(args)
    except ValueError as e:
        raise SystemExit(f'error: {e}')
    todo = [(c, cmd) for c, s in mine if (cmd := launch_command(c, s, args)) is not None]
    count = lambda *states: sum(s in states for _, s in mine)
    resume = sum(cmd[-1] == '--resume' for _, cmd in todo)
    restart = len(todo) - count('absent') - resume
    resumed = f', {resume} resumed' if resume else ''
    active = (f', {count("active")} active elsewhere (skipped: files changed in the last {args.active_grace_s:g} s; '
              f'ACTIVE_GRACE_S=0 runs them when nothing else does)' if count('active') else '')
    echo(f'# {args.experiment} ({args.scale}): {len(cells)} cells, shard {args.shard}: {len(mine)}, '
         f'{count("finished")} finished (skipped){active}, '
         f'{len(todo)} to run ({restart} unfinished: restarted{resumed})')
    if args.dry_run:
        for cell, status in mine:
            cmd = final_command(cell, status, args.dry_run_cmd, args.unfinished)
            prefix = {'finished': '# skip (finished): ', 'active': '# skip (active: files changed in the last '
                      f'{args.active_grace_s:g} s): '}.get(status, '')
            echo(prefix + shlex.join(cmd))
        return 0
    if not todo:
        return 0
    if args.ray_address:
        failed = run_ray(todo, args.ray_address, args.ray_cpus_per_cell, args.ray_gpus_per_cell, git_commit(), echo,
                         args.ray_local_cpus)
        skipped = []  # Ray tasks are not re-checked at launch
    else:
        failed, skipped = run_local(todo, max(1, args.workers), echo,
                                    relaunch=lambda c: launch_command(c, status_of(c, args.active_grace_s), args))
    ran = len(todo) - len(skipped)
    echo(f'# {ran - len(failed)} of {ran} cells succeeded'
         + (f' ({len(skipped)} more skipped at launch: finished or running elsewhere)' if skipped else '')
         + (': failed ' + ' '.join(c.run_name for c in failed) if failed else ''))
    return 1 if failed else 0


if __name__ == '__main__':
    try:
        run_cli(main)
    except BrokenPipeError:  # e.g. DRY_RUN=1 ... | head
        sys.stderr.close()
        sys.exit(0)
