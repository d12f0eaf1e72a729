"""Run directories as data: find them, read them, decide whether they finished, score one seed.

A run directory holds main.py's ``flags.json`` (``flags``, ``agent``, ``agent_file``, ``preset_changes``,
``data``) and, once it has evaluated, ``eval.csv`` and ``train.csv``. :func:`load_run`'s status is what "finished"
means for ``tools.sweep`` and ``tools.aggregate``: ``finished`` (the last evaluation step >= ``flags.train_steps``),
``unfinished``, ``missing`` (no or an empty ``eval.csv``) or ``broken`` (``flags.json`` unreadable). Only the
standard library is imported, so the sweep runner starts fast on a machine without the training stack; the
results layer's DataFrame of runs is ``tools.frame``.
"""

import csv
import dataclasses
import json
import os

from utils.run_dir import ROLLING_CHECKPOINT

OVERALL = 'evaluation/overall_success'
REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclasses.dataclass
class Run:
    path: str
    status: str  # finished / unfinished / missing / broken
    reason: str  # one line for the "Unfinished or missing runs" list ('' when finished)
    meta: dict  # the parsed flags.json ({} when broken)
    evals: list  # rows of eval.csv (dicts), sorted by step; [] when missing
    flags = property(lambda self: self.meta.get('flags', {}))
    agent = property(lambda self: self.meta.get('agent', {}))
    data = property(lambda self: self.meta.get('data', {}))


def _number(text):
    try:
        value = float(text)
    except (TypeError, ValueError):
        return text
    return int(value) if value.is_integer() and '.' not in text and 'e' not in text.lower() else value


def read_eval_csv(path):
    """Rows of an ``eval.csv`` as dicts of numbers, sorted by step."""
    with open(path, newline='') as f:
        rows = [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]
    return sorted((r for r in rows if isinstance(r.get('step'), (int, float))), key=lambda r: r['step'])


def read_train_log(run_dir):
    """{step: row} of a run's ``train.csv``, cells as written (equal means equal to the last digit); {} without."""
    try:
        with open(os.path.join(run_dir, 'train.csv'), newline='') as f:
            rows = [(_number(r.get('step')), r) for r in csv.DictReader(f)]
    except (OSError, csv.Error):
        return {}
    return {int(step): r for step, r in sorted((p for p in rows if isinstance(p[0], (int, float))), key=lambda p: p[0])}


def load_run(path) -> Run:
    """Read one run directory; never raises for a malformed run (it is reported instead)."""
    try:
        with open(os.path.join(path, 'flags.json')) as f:
            meta = json.load(f)
        train_steps = int(meta['flags']['train_steps'])
    except (OSError, ValueError, KeyError, TypeError) as e:
        return Run(path, 'broken', f'flags.json unreadable ({type(e).__name__}: {e})', {}, [])
    if not os.path.exists(os.path.join(path, 'eval.csv')):
        return Run(path, 'missing', 'no eval.csv', meta, [])
    try:
        evals = read_eval_csv(os.path.join(path, 'eval.csv'))
    except (OSError, csv.Error) as e:
        return Run(path, 'missing', f'eval.csv unreadable ({e})', meta, [])
    if not evals:
        return Run(path, 'missing', 'eval.csv has no rows', meta, [])
    if evals[-1].get(OVERALL, '') == '':
        return Run(path, 'missing', f'eval.csv has no {OVERALL} column', meta, evals)
    last = int(evals[-1]['step'])
    if last < train_steps:
        return Run(path, 'unfinished', f'last evaluation at step {last} < train_steps {train_steps}', meta, evals)
    return Run(path, 'finished', '', meta, evals)


def run_status(path):
    """:func:`load_run`'s status, or 'absent' if the directory has no flags.json."""
    return load_run(path).status if os.path.exists(os.path.join(path, 'flags.json')) else 'absent'


def has_rolling_checkpoint(path):
    """Whether the run directory ``path`` holds main.py's rolling checkpoint (``--resume`` continues from it)."""
    return os.path.exists(os.path.join(path, ROLLING_CHECKPOINT))


def find_run_dirs(roots):
    """Every directory under ``roots`` (recursively, roots included) that holds a ``flags.json``, sorted."""
    found = set()
    for root in roots:
        if not os.path.isdir(root):
            raise FileNotFoundError(f'{root} is not a directory')
        found.update(os.path.normpath(d) for d, _, files in os.walk(root) if 'flags.json' in files)
    return sorted(found)
