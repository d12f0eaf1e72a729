"""Run directories as data: find them, read them, decide whether they finished, score one seed.

A run directory holds a ``flags.json`` written by ``main.py`` (keys ``flags``, ``agent``, ``agent_file``,
``preset_changes``, ``data``) and, once it has evaluated, ``eval.csv`` (``step``, ``evaluation/overall_success``,
``evaluation/taskN_success``, ...) and ``train.csv``. :func:`run_status` is what "finished" means for both
``tools.sweep`` (skip a finished cell) and ``tools.aggregate`` (average finished runs): ``finished`` (the last
evaluation step >= ``flags.train_steps``), ``unfinished`` (it stops before), ``missing`` (no or an empty
``eval.csv``), ``broken`` (``flags.json`` unreadable). Only the standard library is imported here, so the
sweep runner starts fast and runs on a machine without the training stack.
"""

import csv
import dataclasses
import json
import math
import os
from typing import Any, Optional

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

    @property
    def flags(self):
        return self.meta.get('flags', {})

    @property
    def agent(self):
        return self.meta.get('agent', {})

    @property
    def data(self):
        return self.meta.get('data', {})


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
    rows = [r for r in rows if isinstance(r.get('step'), (int, float))]
    return sorted(rows, key=lambda r: r['step'])


def read_train_log(run_dir):
    """{step: row} of a run's ``train.csv``, rows by step, cells as written (so equal means equal to the last
    digit); {} without one."""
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
    eval_path = os.path.join(path, 'eval.csv')
    if not os.path.exists(eval_path):
        return Run(path, 'missing', 'no eval.csv', meta, [])
    try:
        evals = read_eval_csv(eval_path)
    except (OSError, csv.Error) as e:
        return Run(path, 'missing', f'eval.csv unreadable ({e})', meta, [])
    if not evals:
        return Run(path, 'missing', 'eval.csv has no rows', meta, [])
    if OVERALL not in evals[-1] or evals[-1][OVERALL] == '':
        return Run(path, 'missing', f'eval.csv has no {OVERALL} column', meta, evals)
    last = int(evals[-1]['step'])
    if last < train_steps:
        return Run(path, 'unfinished', f'last evaluation at step {last} < train_steps {train_steps}', meta, evals)
    return Run(path, 'finished', '', meta, evals)


def run_status(path):
    """'finished', 'unfinished', 'missing' or 'broken' (see the module docstring); 'absent' if no flags.json."""
    if not os.path.exists(os.path.join(path, 'flags.json')):
        return 'absent'
    return load_run(path).status


def has_rolling_checkpoint(path):
    """Whether the run directory ``path`` holds main.py's rolling checkpoint (``--resume`` continues from it)."""
    return os.path.exists(os.path.join(path, ROLLING_CHECKPOINT))


def find_run_dirs(roots):
    """Every directory under ``roots`` (recursively, roots included) that holds a ``flags.json``, sorted."""
    found = set()
    for root in roots:
        if not os.path.isdir(root):
            raise FileNotFoundError(f'{root} is not a directory')
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames.sort()
            if 'flags.json' in filenames:
                found.add(os.path.normpath(dirpath))
    return sorted(found)


# --- the per-seed score (OGBench's protocol) ------------------------------------------------------
LAST_K = 3


def seed_score(evals: list) -> tuple[float, str]:
    """(score in [0, 1], rule) of one finished run: OGBench's mean overall success of the last three evaluations
    ('last3') when the run has three after step 1 (the untrained evaluation), else its final one ('final')."""
    rows, rule = _scored_rows(evals)
    return sum(float(r[OVERALL]) for r in rows) / len(rows), rule


def _scored_rows(evals):
    """The evaluations a run's score averages, and the rule's name (:func:`seed_score`)."""
    trained = [r for r in evals if r['step'] > 1]
    return (trained[-LAST_K:], 'last3') if len(trained) >= LAST_K else (evals[-1:], 'final')


def evaluation_se(run) -> Optional[float]:
    """The standard error of a run's score from its evaluation episodes alone: what evaluating the same policies
    again would scatter by. Per evaluation, tasks weigh equally and each task's success is binomial over
    ``eval_episodes`` episodes (var p (1 - p) / episodes); the score's evaluations count as independent.
    None without per-task columns or an episode count."""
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


def describe(value: Any) -> str:
    """Compact text of a config value for labels (tuples as 256x256)."""
    if isinstance(value, (list, tuple)):
        return 'x'.join(str(v) for v in value)
    return str(value)
