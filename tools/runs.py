"""Run directories as data: find them, read them, decide whether they finished, score one seed.

A run directory holds main.py's ``flags.json`` (``flags``, ``agent``, ``agent_file``, ``preset_changes``,
``data``) and, once it has evaluated, ``eval.csv`` and ``train.csv``. :func:`load_run`'s status is what "finished"
means for ``tools.sweep`` and ``tools.aggregate``: ``finished`` (the last evaluation step >= ``flags.train_steps``),
``unfinished``, ``missing`` (no or an empty ``eval.csv``) or ``broken`` (``flags.json`` unreadable). Only the
standard library is imported, so the sweep runner starts fast on a machine without the training stack.
"""

import csv
import dataclasses
import json
import math
import os

from utils.run_dir import ROLLING_CHECKPOINT

OVERALL = 'evaluation/overall_success'
REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAST_K = 3  # OGBench's per-seed score: the mean of the last three evaluations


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


def _scored_rows(evals):
    """(the evaluations a score averages, its rule): the last three after step 1 (untrained) if three, else the last."""
    trained = [r for r in evals if r['step'] > 1]
    return (trained[-LAST_K:], 'last3') if len(trained) >= LAST_K else (evals[-1:], 'final')


def seed_score(evals):
    """(score in [0, 1], rule 'last3' or 'final') of one finished run: its mean overall success (OGBench's)."""
    rows, rule = _scored_rows(evals)
    return sum(float(r[OVERALL]) for r in rows) / len(rows), rule


def evaluation_se(run):
    """The standard error of a run's score from its evaluation episodes alone (tasks weigh equally, each binomial
    over ``eval_episodes``; the scored evaluations independent); None without per-task columns or episodes."""
    episodes = run.flags.get('eval_episodes')
    if not episodes:
        return None
    rows, _ = _scored_rows(run.evals)
    variances = []
    for row in rows:
        rates = [float(v) for k, v in row.items() if k.startswith('evaluation/task') and k.endswith('_success')
                 and v != '']
        if not rates:
            return None
        variances.append(sum(p * (1 - p) / episodes for p in rates) / len(rates) ** 2)
    return math.sqrt(sum(variances)) / len(rows)


def describe(value):
    """Compact text of a config value for labels (tuples as 256x256)."""
    return 'x'.join(str(v) for v in value) if isinstance(value, (list, tuple)) else str(value)
