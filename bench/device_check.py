"""One prepared check for a GPU machine: paper-scale speed and a paper-scale training run, in minutes.

Run it through ``scripts/device_check.sh`` (which installs carried wheels first), from the repo root:

    bash scripts/device_check.sh                 # on the GPU machine: about 8 minutes
    bash scripts/device_check.sh --smoke         # the same steps on CPU at tiny sizes (a few minutes)

Steps, each run as the command a user would type (all of them are written to the report):
  1. data: small PointMaze-medium D_high (noise 0.5) and D_low (noise 30) with the seeded generator,
     in the background on the CPU while step 2 runs (unless ``--data_dir`` already holds them);
  2. ``bench/bench.py`` at paper scale (batch 1024, 3x512) for HIQL and DreamHIQL: the per-step host
     loop, the fused on-device loop, ``--num_seeds`` vmapped seeds, GFLOP/s against a measured matmul;
  3. ``main.py --num_seeds=N`` at paper scale for HIQL and DreamHIQL, with evaluation. The number of
     updates is sized from step 2's measured vmapped rate to fit ``--train_budget_s`` per agent.
Everything measured goes to ``<out_dir>/device_check.md`` and ``.csv`` (device, JAX version, commands),
rewritten after every step, so a run cut short still leaves what it measured.
"""

import csv
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import time

from absl import flags

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from tools.runs import read_eval_csv  # noqa: E402
from utils.files import atomic_output, copy_file, open_log, write_text_atomic  # noqa: E402
from utils import flag_defs as fd  # noqa: E402
from utils.environment import checkout_commit  # noqa: E402
from utils.validation import run_absl  # noqa: E402

FLAGS = flags.FLAGS
flags.DEFINE_bool('smoke', False, 'Tiny sizes on whatever device there is (CPU here): checks the plumbing, measures nothing.')
fd.text('out_dir', os.environ.get('OUT') or 'results/device_check',
        'Where the report goes (default $OUT, else results/device_check).', 'writable_dir')
fd.text('data_dir', None, 'Directory for the PointMaze datasets (default <work_dir>/data).', 'writable_dir')
fd.text('work_dir', '/tmp/dreamhiql_device_check', 'Run directories and logs (kept out of out_dir).', 'writable_dir')
fd.integer('num_seeds', None, 'Vmapped seeds in the bench and the training runs (default 8; 2 with --smoke).', 1)
fd.integer('episodes', None, 'Episodes per generated dataset (default 300; 10 with --smoke).', 2)
fd.integer('bench_steps', None, "bench.py's --steps (paper scale times steps // 10; default 10000).", 10)
fd.number('train_budget_s', 60, 'Seconds of updates per agent in step 3 (sets --train_steps).', 0, low_open=True)
fd.number('deadline_s', 480, 'Wall-clock target for the whole check: step 3 shortens its runs to end by then.', 0,
          low_open=True)
fd.number('overhead_s', 90, "Step 3's estimate of one run's seconds besides updates (start, compilation, "
          'evaluation), used with --deadline_s.', 0)
fd.integer('max_train_steps', 50_000, 'Cap on the training run length.', 1, fd.INT32_MAX)
fd.integer('eval_episodes', 5, 'Episodes per task in the training runs (5 tasks).', 1)
fd.items('agents', ['hiql', 'dream_hiql'], ('hiql', 'dream_hiql'), 'Agents to bench and train.')
flags.DEFINE_string('commit', None, "The code's commit for the report (default: git's; give it where the tree has no .git).")

ENV = 'pointmaze-medium-navigate-v0'
NOISY = 'pointmaze-medium-navigate_noise30-v0'
DATASETS = ((ENV, 0.5, 0), (NOISY, 30, 1))  # (file name, noise, seed): the quickstart's seeds
PYTHON = sys.executable  # every step runs under the interpreter that runs this script


class Report:
    """The Markdown and CSV report, rewritten whole after each step (atomically)."""

    def __init__(self, out_dir):
        self.out_dir, self.sections, self.rows = out_dir, {}, []
        os.makedirs(out_dir, exist_ok=True)

    def add(self, key, text):
        """Set section ``key`` (sections are written in key order, whatever order the steps finish in)."""
        self.sections[key] = text
        self.write()

    def metric(self, step, name, value, unit=''):
        self.rows.append(dict(step=step, metric=name, value=value, unit=unit))

    def write(self):
        text = '\n\n'.join(self.sections[k] for k in sorted(self.sections)) + '\n'
        write_text_atomic(os.path.join(self.out_dir, 'device_check.md'), text)
        with atomic_output(os.path.join(self.out_dir, 'device_check.csv')) as tmp, open(tmp, 'w', newline='') as f:
            writer = csv.DictWriter(f, fieldnames=('step', 'metric', 'value', 'unit'))
            writer.writeheader()
            writer.writerows(self.rows)


def sizes():
    smoke = FLAGS.smoke
    return dict(num_seeds=FLAGS.num_seeds or (2 if smoke else 8), episodes=FLAGS.episodes or (10 if smoke else 300),
                bench_steps=FLAGS.bench_steps or (20 if smoke else 10_000))


def quoted(cmd):
    return ' '.join(shlex.quote(c) for c in cmd)


def run_logged(cmd, log_path, env=None):
    """Run ``cmd`` from the repo root with its output in ``log_path``; (return code, seconds)."""
    t0 = time.time()
    with open_log(log_path, 'w') as log:
        rc = subprocess.call(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=env)
    return rc, time.time() - t0


def tail(path, n=15):
    with open(path, errors='replace') as f:
        return ''.join(f.readlines()[-n:])


def device_info():
    """The accelerator, JAX and the host as a dict (JAX read in a fresh process, so this one never holds the GPU)."""
    probe = ('import jax, json, os; d = jax.devices()[0]; print(json.dumps(dict(platform=d.platform, '
             'kind=d.device_kind, count=jax.device_count(), jax=jax.__version__)))')
    out = subprocess.run([PYTHON, '-c', probe], cwd=ROOT, capture_output=True, text=True)
    info = json.loads(out.stdout.strip().splitlines()[-1]) if out.returncode == 0 else dict(error=out.stderr[-500:])
    try:
        smi = subprocess.run(['nvidia-smi', '--query-gpu=name,memory.total,driver_version', '--format=csv,noheader'],
                             capture_output=True, text=True, timeout=30)
        info['nvidia_smi'] = smi.stdout.strip() if smi.returncode == 0 else None
    except (OSError, subprocess.TimeoutExpired):
        info['nvidia_smi'] = None
    info.update(python=platform.python_version(), cpus=os.cpu_count(), host=platform.node())
    return info


class Background:
    """A command run in the background whose end time is recorded when it ends (not when it is waited for)."""

    def __init__(self, cmd, log_path, env):
        import threading
        self.cmd, self.t0, self.seconds, self.rc = cmd, time.time(), None, None
        self.log = open_log(log_path, 'w')
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=self.log, stderr=subprocess.STDOUT, env=env)
        self.thread = threading.Thread(target=self._wait, daemon=True)
        self.thread.start()

    def _wait(self):
        self.rc = self.proc.wait()
        self.seconds = time.time() - self.t0
        self.log.close()

    def join(self):
        self.thread.join()
        return self.rc


def start_datasets(data_dir, episodes, log_dir):
    """Start the generator for each missing dataset on the CPU (JAX kept off the GPU); [Background]."""
    env = {**os.environ, 'JAX_PLATFORMS': 'cpu'}  # else each generator would take most of the GPU's memory
    jobs = []
    for name, noise, seed in DATASETS:
        path = os.path.join(data_dir, f'{name}.npz')
        if os.path.exists(path):
            continue
        cmd = [PYTHON, 'data_gen/generate_locomaze.py', '--env_name=pointmaze-medium-v0', '--dataset_type=navigate',
               f'--noise={noise}', f'--num_episodes={episodes}', '--max_episode_steps=1001', f'--seed={seed}',
               f'--save_path={path}']
        jobs.append(Background(cmd, os.path.join(log_dir, f'data_{name}.log'), env))
    return jobs


def bench_step(report, s, log_dir):
    """Step 2: bench.py; returns its CSV rows keyed by agent."""
    csv_path = os.path.join(log_dir, 'bench.csv')
    scale = 'tiny' if FLAGS.smoke else 'paper'
    cmd = [PYTHON, 'bench/bench.py', f'--scales={scale}', f'--agents={",".join(FLAGS.agents)}',
           f'--steps={s["bench_steps"]}', f'--num_seeds={s["num_seeds"]}', f'--csv_path={csv_path}']
    cmd += ['--eval_episodes=2', '--eval_envs=2', '--matmul_size=256'] if FLAGS.smoke else ['--matmul_size=8192']
    log = os.path.join(log_dir, 'bench.log')
    rc, secs = run_logged(cmd, log)
    if rc != 0:
        report.add('2', f'## 2. Benchmark: FAILED (exit {rc}, {secs:.0f} s)\n\n`{quoted(cmd)}`\n\n```\n{tail(log)}```')
        return {}
    with open(csv_path) as f:
        rows = {r['agent']: r for r in csv.DictReader(f)}
    with open(log) as f:
        table = ''.join(line for line in f if line.startswith(('|', 'float32', 'Evaluation', 'Peak')))
    lines = [f'## 2. Benchmark ({scale} scale, {secs:.0f} s with compilation)', f'`{quoted(cmd)}`', table.strip()]
    for agent, r in rows.items():
        host, fused, vmap, peak = (float(r[k]) for k in ('host', 'fused', 'vmap', 'matmul_gflops'))
        n = int(r['num_seeds'])
        for key, value, unit in (('host_updates_per_s', host, 'upd/s'), ('fused_updates_per_s', fused, 'upd/s'),
                                 (f'vmap{n}_seed_updates_per_s', vmap, 'seed-upd/s'),
                                 ('fused_over_host', fused / host, 'x'), (f'vmap{n}_over_{n}_sequential', vmap / fused, 'x'),
                                 ('fused_gflops', float(r['gflops']), 'GFLOP/s'),
                                 ('fused_share_of_matmul', float(r['gflops']) / peak, 'fraction'),
                                 ('hours_per_1M_updates_fused', 1e6 / fused / 3600, 'h')):
            report.metric('bench', f'{agent}/{key}', value, unit)
        lines.append(f'- {agent}: fused {fused / host:.2f}x the host loop (target on an H100: at least 10x); '
                     f'{n} vmapped seeds {vmap / fused:.2f}x {n} sequential fused runs (target: at least 4x); '
                     f'{1e6 / fused / 3600:.2f} h per 1M fused updates (OGBench reports 2-5 h per 1M-update run '
                     f'on an A5000, evaluation included).')
    report.metric('bench', 'matmul_gflops', float(next(iter(rows.values()))['matmul_gflops']), 'GFLOP/s')
    report.add('2', '\n\n'.join(lines))
    return rows


def wait_datasets(report, jobs, data_dir):
    lines, ok = ['## 1. Data (seeded generator, on the CPU beside step 2)'], True
    for job in jobs:
        ok &= job.join() == 0
        lines.append(f'- `{quoted(job.cmd)}`: exit {job.rc}, {job.seconds:.0f} s')
    missing = [n for n, _, _ in DATASETS if not os.path.exists(os.path.join(data_dir, f'{n}.npz'))]
    if not jobs:
        lines.append(f'- reused {", ".join(n for n, _, _ in DATASETS)} from {data_dir}')
    if missing:
        lines.append(f'- MISSING after generation: {", ".join(missing)} (see the data_*.log files in the work dir)')
    report.add('1', '\n'.join(lines))
    return ok and not missing


def train_steps_for(bench_row, num_seeds, seconds):
    """Updates that fit ``seconds`` at the bench's vmapped rate, in whole thousands (at least 1000)."""
    if FLAGS.smoke:
        return 40
    rate = float(bench_row['vmap']) / num_seeds if bench_row else 0.0  # vmapped steps per second
    steps = int(rate * seconds) // 1000 * 1000
    return max(1000, min(FLAGS.max_train_steps, steps))


def train_step(report, section, agent, bench_row, s, data_dir, log_dir, seconds):
    """Step 3 for one agent: ``main.py --num_seeds=N`` at paper scale with evaluation."""
    n, steps = s['num_seeds'], train_steps_for(bench_row, s['num_seeds'], seconds)
    cmd = [PYTHON, 'main.py', f'--env_name={ENV}', f'--agent=agents/{agent}.py', f'--dataset_dir={data_dir}',
           f'--num_seeds={n}', f'--train_steps={steps}', f'--log_interval={max(1, steps // 5)}',
           f'--eval_interval={steps}', f'--save_interval={steps}', f'--eval_episodes={FLAGS.eval_episodes}',
           f'--eval_num_envs={FLAGS.eval_episodes}', f'--save_dir={FLAGS.work_dir}/runs', '--run_group=device_check',
           f'--run_name={agent}', '--overwrite', '--progress=False']
    if agent == 'dream_hiql':
        cmd.append(f'--suboptimal_dataset_name={NOISY}')
    if FLAGS.smoke:
        cmd += ['--preset=tiny', '--eval_tasks=1'] + (['--agent.warmup_steps=10'] if agent == 'dream_hiql' else [])
    log = os.path.join(log_dir, f'train_{agent}.log')
    rc, wall = run_logged(cmd, log)
    title = f'## 3. Training: {agent}, {n} vmapped seeds x {steps} updates ({"tiny" if FLAGS.smoke else "paper"} scale)'
    if rc != 0:
        report.add(section, f'{title}: FAILED (exit {rc}, {wall:.0f} s)\n\n`{quoted(cmd)}`\n\n```\n{tail(log)}```')
        return False
    run_dirs = [os.path.join(FLAGS.work_dir, 'runs', 'device_check', f'{agent}_sd{seed:03d}') for seed in range(n)]
    train = [read_eval_csv(os.path.join(d, 'train.csv'))[-1] for d in run_dirs]  # the shared log reader
    evals = [read_eval_csv(os.path.join(d, 'eval.csv')) for d in run_dirs]
    final = [100 * float(e[-1]['evaluation/overall_success']) for e in evals]
    rate = float(train[0]['time/updates_per_sec'])  # vmapped steps per second over the last log interval
    train_time = float(train[0]['time/train_time'])  # all updates, the first compilation included
    eval_time = sum(float(r['time/eval_time']) for e in evals for r in e)
    mean = sum(final) / len(final)
    for name, value, unit in (('wall_s', wall, 's'), ('train_time_s', train_time, 's'),
                              ('steady_updates_per_s', rate, 'upd/s'), ('steady_seed_updates_per_s', n * rate, 'seed-upd/s'),
                              ('eval_time_s', eval_time, 's'), ('final_success_mean', mean, '%')):
        report.metric(f'train_{agent}', name, value, unit)
    per_seed = ', '.join(f'{x:.1f}' for x in final)
    report.add(section, f'{title}\n\n`{quoted(cmd)}`\n\n'
               f'- wall {wall:.0f} s: updates {train_time:.0f} s (first compilation included), evaluations {eval_time:.0f} s '
               f'({len(evals[0])} per seed, {FLAGS.eval_episodes} episodes per task)\n'
               f'- steady rate {rate:.1f} vmapped updates/s = {n * rate:.1f} seed-updates/s '
               f'({1e6 / max(rate, 1e-9) / 3600:.2f} h per 1M updates of all {n} seeds)\n'
               f'- success at step {steps} per seed (%): {per_seed}; mean {mean:.1f} '
               '(a short run on a small dataset: a check of the path, not a result)')
    return True


def main(_):
    t_start = time.time()
    s = sizes()
    log_dir = os.path.join(FLAGS.work_dir, 'logs')
    data_dir = FLAGS.data_dir or os.path.join(FLAGS.work_dir, 'data')
    os.makedirs(log_dir, exist_ok=True)
    os.makedirs(data_dir, exist_ok=True)
    report = Report(FLAGS.out_dir)
    info = device_info()
    head = [f'# Device check{" (smoke: tiny sizes, no measurement)" if FLAGS.smoke else ""}',
            f'Command: `bash scripts/device_check.sh {" ".join(sys.argv[1:])}`'.rstrip(),
            f'- device: {info.get("platform")} ({info.get("kind")}), {info.get("count")} device(s); '
            f'nvidia-smi: {info.get("nvidia_smi") or "none"}',
            f'- JAX {info.get("jax")}, Python {info["python"]}, {info["cpus"]} CPU cores; '
            f'code at commit {FLAGS.commit or checkout_commit(mark_dirty=True)}',
            f'- sizes: {json.dumps(s)}; training budget {FLAGS.train_budget_s:g} s of updates per agent, '
            f'whole check sized to end by {FLAGS.deadline_s:g} s']
    report.add('0', '\n'.join(head[:2]) + '\n\n' + '\n'.join(head[2:]))
    for key in ('platform', 'kind', 'jax'):
        report.metric('device', key, info.get(key))
    if 'error' in info:
        report.add('0 error', f'JAX did not start:\n\n```\n{info["error"]}\n```')
        return 1

    jobs = start_datasets(data_dir, s['episodes'], log_dir)
    try:
        ok = run_steps(report, jobs, s, data_dir, log_dir, t_start)
    finally:
        copy_logs(log_dir)
    total = time.time() - t_start
    report.metric('total', 'wall_s', total, 's')
    report.add('9', f'Total wall time {total:.0f} s ({math.ceil(total / 60)} min); {"all steps passed" if ok else "A STEP FAILED"}.')
    print(f'device check {"passed" if ok else "FAILED"} in {total:.0f} s; report: {FLAGS.out_dir}/device_check.md')
    return 0 if ok else 1


def run_steps(report, jobs, s, data_dir, log_dir, t_start):
    """Steps 2 and 3 (step 1 is already running); True when all passed."""
    bench_rows = bench_step(report, s, log_dir)
    ok = wait_datasets(report, jobs, data_dir) and bool(bench_rows)
    if ok:
        for i, agent in enumerate(FLAGS.agents):
            left = len(FLAGS.agents) - i
            share = (FLAGS.deadline_s - (time.time() - t_start)) / left - FLAGS.overhead_s
            seconds = max(0.0, min(FLAGS.train_budget_s, share))
            ok &= train_step(report, f'3 {i}', agent, bench_rows.get(agent), s, data_dir, log_dir, seconds)
    return ok


def copy_logs(log_dir):
    """The bench's and the training runs' logs (and the bench CSV) into ``<out_dir>/logs``, for a look afterwards."""
    dest = os.path.join(FLAGS.out_dir, 'logs')
    os.makedirs(dest, exist_ok=True)
    for name in sorted(os.listdir(log_dir)):
        if name.startswith(('bench', 'train_')):
            copy_file(os.path.join(log_dir, name), os.path.join(dest, name))


if __name__ == '__main__':
    run_absl(lambda argv: sys.exit(main(argv)))
