"""How far the runs of a sweep have come: step, last success, speed and time left, one line a run.

    python -m tools.progress ~/dreamhiql_runs/sweeps/fig6_cpu [more roots or run dirs] [--active_only]

For every run directory under the roots (``tools.runs.find_run_dirs``) it reads ``flags.json``
(``train_steps``, ``eval_interval``), the last row of ``train.csv`` (``step``,
``time/updates_per_sec``) and ``eval.csv`` (last ``evaluation/overall_success``,
``time/eval_time``), and prints:

    run  status  step/train_steps  last success (at step)  updates/s  left  idle

``left`` is the remaining updates at the last logged speed plus the evaluations still due at the
last evaluation's duration; ``idle`` is how long ago a file of the run last changed, so a run that
died shows a growing idle time while a live one stays under a log interval. A closing line sums
the time left, i.e. the wall time if the runs go one after another at the logged speed
(divide by the worker count for a pool whose runs share cores the same way). It reads only, so it
is safe beside running sweeps; cells that have not started yet have no directory: the sweep's
``--dry_run`` lists them.
"""

import argparse
import math
import os
import sys
import time

from tools.runs import OVERALL, find_run_dirs, load_run, read_eval_csv

SPEED = 'time/updates_per_sec'
EVAL_TIME = 'time/eval_time'


def last_train_row(path):
    """The last row of a run's ``train.csv`` as numbers ({} when the file is absent or has no rows)."""
    train_csv = os.path.join(path, 'train.csv')
    rows = read_eval_csv(train_csv) if os.path.exists(train_csv) else []
    return rows[-1] if rows else {}


def _number(row, key):
    """``row[key]`` when it is a number, else None (a missing or empty cell)."""
    value = row.get(key)
    return float(value) if isinstance(value, (int, float)) else None


def last_change(path):
    """Seconds since the epoch of the newest file in a run directory."""
    stamps = [os.path.getmtime(os.path.join(path, name)) for name in os.listdir(path)]
    return max(stamps) if stamps else os.path.getmtime(path)


def evaluations_due(last_eval, train_steps, eval_interval):
    """Evaluations main.py still runs after step ``last_eval``: every multiple of ``eval_interval``
    up to ``train_steps``, and ``train_steps`` itself."""
    if last_eval >= train_steps:
        return 0
    multiples = train_steps // eval_interval - last_eval // eval_interval if eval_interval else 0
    return multiples + (1 if not eval_interval or train_steps % eval_interval else 0)


def progress_of(path, now=None):
    """A dict describing one run directory's progress (see the module docstring for the fields)."""
    run = load_run(path)
    now = time.time() if now is None else now
    train_steps = int(run.flags.get('train_steps', 0) or 0)
    eval_interval = int(run.flags.get('eval_interval', 0) or 0)
    train_row = last_train_row(path)
    step = int(train_row.get('step', 0))
    if run.evals:
        step = max(step, int(run.evals[-1]['step']))
    speed = _number(train_row, SPEED)
    eval_time = _number(run.evals[-1], EVAL_TIME) if run.evals else None
    left = None
    if run.status == 'finished':
        left = 0.0
    elif speed:
        last_eval = int(run.evals[-1]['step']) if run.evals else 0
        evals_due = evaluations_due(last_eval, train_steps, eval_interval)
        left = max(train_steps - step, 0) / speed + evals_due * (eval_time or 0.0)
    last = run.evals[-1] if run.evals else {}
    success = last.get(OVERALL)
    return {
        'run': os.path.basename(os.path.normpath(path)),
        'status': run.status,
        'step': step,
        'train_steps': train_steps,
        'success': success if isinstance(success, (int, float)) else None,
        'success_step': int(last['step']) if last else None,
        'speed': speed,
        'left_s': left,
        'idle_s': max(now - last_change(path), 0.0),
    }


def format_duration(seconds):
    """'1h05m', '12m', '40s'; '?' when unknown."""
    if seconds is None or math.isnan(seconds):
        return '?'
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f'{seconds // 3600}h{seconds % 3600 // 60:02d}m'
    if seconds >= 60:
        return f'{seconds // 60}m'
    return f'{seconds}s'


def format_line(p):
    success = '-' if p['success'] is None else f"{100 * p['success']:.1f}% @ {p['success_step']}"
    speed = '?' if p['speed'] is None else f"{p['speed']:.1f}"
    return (f"{p['run']}  {p['status']}  {p['step']}/{p['train_steps']}  {success}  {speed} upd/s  "
            f"left {format_duration(p['left_s'])}  idle {format_duration(p['idle_s'])}")


def report(paths, active_only=False, now=None):
    """The lines of the progress report for these run directories."""
    rows = [progress_of(path, now) for path in paths]
    if active_only:
        rows = [r for r in rows if r['status'] != 'finished']
    lines = [format_line(r) for r in rows]
    counts = {}
    for r in rows:
        counts[r['status']] = counts.get(r['status'], 0) + 1
    known = [r['left_s'] for r in rows if r['left_s'] is not None]
    unknown = len(rows) - len(known)
    summary = ', '.join(f'{n} {status}' for status, n in sorted(counts.items())) or 'no runs'
    lines.append(f'# {len(rows)} runs: {summary}; time left in all {format_duration(sum(known))}'
                 + (f' (+{unknown} runs with no speed logged yet)' if unknown else ''))
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('roots', nargs='+', help='run directories, or folders holding them (searched recursively)')
    parser.add_argument('--active_only', action='store_true', help='leave finished runs out')
    args = parser.parse_args(argv)
    try:
        paths = find_run_dirs([os.path.expanduser(r) for r in args.roots])
    except FileNotFoundError as e:
        sys.exit(f'tools.progress: {e}; pass a sweep folder such as ~/dreamhiql_runs/sweeps/table1_cpu.')
    for line in report(paths, args.active_only):
        print(line)


if __name__ == '__main__':
    main()
