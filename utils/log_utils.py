"""CSV logs and run directories. Every file is rewritten atomically (temporary file + rename)."""

import csv
import io
import json
import os

from utils.files import atomic_write_bytes


class CsvLogger:
    """Rows of ``{metric: value}`` keyed by ``step``; the whole file is rewritten on each ``log``.

    Rewriting (instead of appending) keeps the file valid at every instant, lets new metric names
    appear mid-run, and makes a resumed run's log carry each step exactly once.
    """

    def __init__(self, path):
        self.path = path
        self.rows = []
        if os.path.exists(path):
            with open(path, newline='') as f:
                self.rows = [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(f)]

    def truncate_after(self, step):
        """Drop rows logged after ``step`` (used when a run resumes from an earlier checkpoint)."""
        self.rows = [r for r in self.rows if r['step'] <= step]
        self._write()

    def log(self, row, step):
        row = {'step': int(step), **{k: _scalar(v) for k, v in row.items()}}
        self.rows = [r for r in self.rows if r['step'] != row['step']] + [row]
        self._write()

    def _write(self):
        keys = ['step'] + sorted({k for r in self.rows for k in r} - {'step'})
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=keys)
        writer.writeheader()
        for r in self.rows:
            writer.writerow(r)
        atomic_write_bytes(self.path, buf.getvalue().encode())


def _scalar(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return v


def _parse(v):
    if v == '':
        return ''
    try:
        f = float(v)
        return int(f) if f.is_integer() and 'e' not in v and '.' not in v else f
    except ValueError:
        return v


def write_json(path, obj):
    atomic_write_bytes(path, json.dumps(obj, indent=2, sort_keys=True, default=str).encode())


def read_csv(path):
    with open(path, newline='') as f:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(f)]


class WandbLogger:
    """Weights & Biases mirror of the CSV logs (``--enable_wandb``); a no-op when disabled."""

    def __init__(self, enabled, run_dir, config, group):
        self.run = None
        if enabled:
            try:
                import wandb
            except ImportError:
                raise ImportError('--enable_wandb needs the wandb package: pip install wandb') from None
            self.run = wandb.init(project='dreamhiql', group=group, name=os.path.basename(run_dir), config=config,
                                  dir=run_dir)

    def log(self, metrics, step):
        if self.run is not None:
            self.run.log(metrics, step=step)


def print_eval_table(run_dir, metrics, step, episodes):
    """Success rate per task and overall, as main.py prints it after the last evaluation."""
    rows = sorted(k for k in metrics if k.endswith('_success') and 'overall' not in k)
    print(f'\n{run_dir}: evaluation at step {step} (success rate, {episodes} episodes per task)')
    for k in rows:
        print(f"  {k.split('/')[1].replace('_success', ''):<8} {100 * metrics[k]:6.1f}%")
    print(f"  {'overall':<8} {100 * metrics['evaluation/overall_success']:6.1f}%")
