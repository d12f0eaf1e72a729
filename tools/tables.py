"""Run directories as one pandas DataFrame, grouped into cells with their intervals, written as Markdown, CSV, PNG.

:func:`load_frame` reads every run once; :func:`build_groups` groups the finished runs by (task, agent, setting);
:class:`Table` picks a table's cells and writes its files; :func:`interval_sections` adds rliable's estimates
(``tools.stats``).
"""

import collections
import csv
import dataclasses
import functools
import io
import json
import math
import os

import numpy as np
import pandas as pd

from tools import stats
from tools.runs import OVERALL, describe, evaluation_se, load_run, read_train_log, seed_score
from utils.files import save_figure, write_text_atomic

TASK_ORDER = [f'{body}maze-{maze}-navigate-v0' for body in ('point', 'ant', 'humanoid')
              for maze in ('medium', 'large', 'giant', 'teleport')]
SHORT = {'suboptimal_transitions': 'n_low', 'suboptimal_ratio': 'ratio', 'agent.warmup_steps': 'warmup_steps'}
NO_RUNS = '(no finished runs for this table)'  # in place of a table without a finished run
# Config entries added to an agent after runs of it were committed, with the default that reproduces
# those runs (tests/test_aggregate.py checks them against the agent's get_config()).
ADDED_ENTRIES = dict(dream_hiql=dict(mix='value', novelty='learned', novelty_constant=0.5, novelty_input='state',
                                     low_actor_data='high'))
BOOTSTRAP = dict(reps=stats.REPS, seed=0)  # every interval's resamples and seed (--reps, --bootstrap_seed)
GROUP_CSV = ('mean', 'std', 'n', 'ci_lo', 'ci_hi')  # a group's CSV columns (ci: 95 % bootstrap interval of the mean)
STATS_CSV = ['kind', 'column', 'versus', 'task', 'preset', 'seeds', 'n', 'n_versus', 'point', 'lo', 'hi',
             'iqm', 'iqm_lo', 'iqm_hi', 'mean_difference', 'seeds_to_detect']
SETTING_FLAGS = ('train_steps', 'eval_episodes', 'eval_tasks', 'eval_temperature', 'eval_gaussian',
                 'suboptimal_transitions', 'suboptimal_ratio')  # the flags.json flags of a run's setting


# --- the runs as a DataFrame, and their groups --------------------------------------------------------
def _hashable(value):
    if isinstance(value, list):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, _hashable(v)) for k, v in value.items()))
    return value


def agent_label(run):
    name = run.agent.get('agent_name', 'unknown')
    return f'{name}_merged' if run.data.get('mode') == 'merged' else name


def signature(run):
    """Everything except the seed (and where the run is stored) that defines a run's setting."""
    low = run.data.get('suboptimal_path')
    sig = dict({k: run.flags.get(k) for k in SETTING_FLAGS}, preset=run.flags.get('preset', 'none'),
               train_transitions=run.data.get('train_transitions'),
               suboptimal_dataset=os.path.basename(low) if low else None,
               suboptimal_available=run.data.get('suboptimal_available_transitions'),
               suboptimal_seed=run.flags.get('suboptimal_seed') if low else None)
    sig.update({f'agent.{k}': _hashable(v) for k, v in run.agent.items() if k != 'agent_name'})
    for key, value in ADDED_ENTRIES.get(run.agent.get('agent_name'), {}).items():
        sig.setdefault(f'agent.{key}', value)  # a run logged before the entry existed ran as its default
    return sig


FRAME_COLUMNS = ['path', 'status', 'run', 'seed', 'task', 'agent', 'sig', 'setting', 'score', 'rule', 'train']


def load_frame(run_dirs, seeds=None):
    """Every run directory read once into a DataFrame: a row a run with its status, flattened ``flags.json``
    (``flags.*``, ``agent.*``, ``data.*``), per-seed score and setting; ``seeds``: keep those (and broken runs)."""
    records = []
    for run in map(load_run, run_dirs):
        row = dict(path=run.path, status=run.status, run=run, seed=run.flags.get('seed'),
                   task=run.flags.get('env_name'))
        row.update({f'{part}.{k}': v for part in ('flags', 'agent', 'data') for k, v in run.meta.get(part, {}).items()})
        if run.status == 'finished':
            sig = signature(run)
            row.update(agent=agent_label(run), sig=sig, setting=json.dumps(sig, sort_keys=True, default=str),
                       train=read_train_log(run.path), **dict(zip(('score', 'rule'), seed_score(run.evals))))
        records.append(row)
    frame = pd.DataFrame(records)
    frame = frame.reindex(columns=list(dict.fromkeys(FRAME_COLUMNS + list(frame.columns))))
    if seeds is not None:
        frame = frame[(frame.status == 'broken') | frame.seed.isin(seeds)]
    return frame.reset_index(drop=True)


@dataclasses.dataclass
class Group:
    """The finished runs of one (task, agent, setting), one per seed, in seed order."""
    task: str
    agent: str
    sig: dict
    runs: list
    scores: list  # per-seed scores in [0, 1]
    rules: list  # per-seed rule ('last3' / 'final')
    label: str = 'default'
    dropped: list = dataclasses.field(default_factory=list)  # duplicate-seed runs left out
    logs: list = dataclasses.field(default_factory=list)  # each run's train.csv, {step: row}
    n = property(lambda self: len(self.scores))
    mean = property(lambda self: float(np.mean(self.scores)))
    std = property(lambda self: float(np.std(self.scores)))  # ddof=0: the population std
    preset = property(lambda self: self.sig['preset'])

    @functools.cached_property
    def interval(self):
        return stats.interval(self.scores, 'mean', **BOOTSTRAP)

    def seed_scores(self):
        return {r.flags.get('seed'): s for r, s in zip(self.runs, self.scores)}

    @property
    def warmup(self):
        """'off', 'on' (one pass over D_high, DreamHIQL's default), 'N updates', or None without a warm-up."""
        steps = self.sig.get('agent.warmup_steps', 'absent')
        if steps in ('absent', None, 0):  # None: the placeholder filled in with one pass when the run starts
            return {'absent': None, None: 'on', 0: 'off'}[steps]
        batch, n_high = self.sig.get('agent.batch_size'), self.sig.get('train_transitions')
        one_pass = math.ceil(n_high / batch) if batch and n_high else None
        return 'on' if steps == one_pass else f'{steps} updates'

    def get(self, key):
        """A signature key, 'warmup', or 'low_transitions' (D_low transitions asked for; all of D_low if none)."""
        if key == 'low_transitions':
            n = self.sig.get('suboptimal_transitions')
            return self.sig.get('suboptimal_available') if n is None and self.get('suboptimal_ratio') is None else n
        return self.warmup if key == 'warmup' else self.sig.get(key)


def build_groups(frame):
    """The finished runs of ``frame`` -> groups (one run per seed, the first by path), each labelled by the
    signature keys that differ between the groups of its (task, agent, preset)."""
    groups = []
    for (task, agent, _), rows in frame[frame.status == 'finished'].groupby(['task', 'agent', 'setting'],
                                                                             sort=False, dropna=False):
        rows = rows.sort_values('path', kind='stable')
        repeated = rows.seed.duplicated()
        kept = rows[~repeated].sort_values(['seed', 'path'], kind='stable')
        groups.append(Group(task, agent, kept.sig.iloc[0], list(kept.run), list(kept.score), list(kept.rule),
                            dropped=list(rows[repeated].run), logs=list(kept.train)))
    by_cell = collections.defaultdict(list)
    for g in groups:
        by_cell[(g.task, g.agent, g.preset)].append(g)
    for members in by_cell.values():
        keys = sorted({k for g in members for k in g.sig})
        varying = [k for k in keys if len({json.dumps(g.sig.get(k), default=str) for g in members}) > 1]
        for g in members:
            g.label = ', '.join(f"{SHORT.get(k, k.removeprefix('agent.'))}={describe(g.sig.get(k))}"
                                for k in varying) or 'default'
    return groups


def task_sort_key(task):
    return (TASK_ORDER.index(task), task) if task in TASK_ORDER else (len(TASK_ORDER), task)


def cell_order(key):
    """Table order of a (task, preset) key."""
    return task_sort_key(key[0]), key[1]


def select(groups, task, preset, agent, **conditions):
    """Groups of (task, preset, agent) matching ``conditions`` (keys of :meth:`Group.get`), most seeds first."""
    found = [g for g in groups if (g.task, g.preset, g.agent) == (task, preset, agent)
             and all(g.get(k) == v for k, v in conditions.items())]
    return sorted(found, key=lambda g: -g.n)


# --- formatting ---------------------------------------------------------------------------------------
def pct(x):
    return f'{100 * x:.1f}'


def has_interval(n):
    """One seed leaves the bootstrap nothing to resample: an interval (or verdict) needs two."""
    return n >= 2


def estimate_text(interval, n):
    """``57.1 [54.0, 59.6]``; from one seed just ``50.0``."""
    return interval.text() if has_interval(n) else pct(interval.point)


def cell_text(group):
    """``57.1 [54.0, 59.6] (n=3)``, or ``50.0 (n=1)``."""
    return '—' if group is None else f'{estimate_text(group.interval, group.n)} (n={group.n})'


def md_table(header, rows):
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '|'.join(' --- ' for _ in header) + '|']
    return '\n'.join(lines + ['| ' + ' | '.join(str(c).replace('|', '\\|') for c in row) + ' |' for row in rows])


def csv_num(x, scale=100.0):
    """A number of a CSV cell: ``x`` scaled (to %, by default), six significant digits; '' for None."""
    return '' if x is None else f'{scale * x:.6g}'


def interval_csv_cells(est, n, scale=100.0):
    """An estimate's (point, lo, hi) CSV cells; lo and hi empty from one seed, which gives no interval."""
    return [csv_num(x, scale) for x in (est.point, *((est.lo, est.hi) if has_interval(n) else (None, None)))]


def group_csv_cells(g):
    """A group's cells of :data:`GROUP_CSV` (empty cells and n = 0 for no group)."""
    return ['', '', 0, '', ''] if g is None else [csv_num(g.mean), csv_num(g.std), g.n,
                                                  *interval_csv_cells(g.interval, g.n)[1:]]


def seeds_text(seeds):
    return ','.join(map(str, seeds))


# --- files --------------------------------------------------------------------------------------------
Context = collections.namedtuple('Context', 'command commit runs groups out_dir')  # what every builder reads


def read_captions(path=os.path.join(os.path.dirname(os.path.abspath(__file__)), 'captions.txt')):
    """{name: text} of ``captions.txt``: a ``[name]`` line, then its paragraph (lines joined by spaces); prose kept
    apart from the code that fills in its ``{fields}``."""
    with open(path) as f:
        blocks = [b.split('\n') for b in f.read().split('\n\n') if b.startswith('[')]
    return {lines[0][1:-1]: ' '.join(line for line in lines[1:] if line) for lines in blocks}


CAPTIONS = read_captions()


def rule_caption(groups):
    rules = collections.Counter(rule for g in groups for rule in g.rules)
    return CAPTIONS['rule'].format(last3=rules.get('last3', 0), final=rules.get('final', 0), reps=BOOTSTRAP['reps'])


def unfinished_section(runs):
    bad = [r for r in runs if r.status != 'finished']
    if not bad:
        return '## Unfinished or missing runs\n\nNone: every run under the given roots finished.'
    rows = [(r.path, r.status, r.flags.get('env_name', '?'), agent_label(r) if r.agent else '?',
             r.flags.get('seed', '?'), r.reason) for r in bad]
    return (f'## Unfinished or missing runs\n\n{len(bad)} run(s) not averaged:\n\n'
            + md_table(['run directory', 'status', 'task', 'agent', 'seed', 'reason'], rows))


def write_csv(ctx, file_name, comments, header, rows):
    """``<out_dir>/<file_name>``: the command, commit and ``comments`` as ``# `` lines, then the table."""
    buf = io.StringIO()
    buf.write(''.join(f'# {c}\n' for c in [f'command: {ctx.command}', f'commit: {ctx.commit}', *comments]))
    csv.writer(buf).writerows([header] + rows)
    write_text_atomic(os.path.join(ctx.out_dir, file_name), buf.getvalue(), newline='')


class Table:
    """One table's files being built: the groups its cells show (``used``: the caption's counts of per-seed rules
    and the notes on left-out duplicate runs) and its notes (several settings matching a cell)."""

    def __init__(self, ctx, name):
        self.ctx, self.name, self.notes, self.used = ctx, name, [], []

    def pick(self, task, preset, agent, **conditions):
        """The group of one cell (:func:`select`'s first), with a note when several settings match."""
        found = select(self.ctx.groups, task, preset, agent, **conditions)
        if len(found) > 1:
            self.notes.append(f'{task} ({preset}) {agent}: {len(found)} settings match; showing "{found[0].label}" '
                              f'(most seeds), not: ' + '; '.join(f'"{g.label}"' for g in found[1:]) + '.')
        return found[0] if found else None

    def caption(self, name, **fields):
        """:func:`rule_caption` of the groups used so far, then the caption ``name`` (:data:`CAPTIONS`)."""
        return rule_caption(self.used) + ' ' + CAPTIONS[name].format(**fields)

    def write(self, title, caption, header, md_rows, csv_header, csv_rows, images=(), sections=()):
        """``<name>.md`` (table, ``sections``: (heading, Markdown) pairs, notes, unfinished runs) and ``<name>.csv``."""
        ctx = self.ctx
        parts = [f'# {title}', '', f'Command: `{ctx.command}`', '', f'Commit: `{ctx.commit}`', '', caption, '']
        parts += [f'![{os.path.basename(p)}]({os.path.basename(p)})' for p in images] + ([''] if images else [])
        parts += [md_table(header, md_rows) if md_rows else NO_RUNS, '']
        for heading, body in sections:
            parts += [f'## {heading}', '', body, '']
        notes = self.notes + [f'{run.path}: same seed and setting as a run already in the group '
                              f'({g.task}, {g.agent}, {g.label}); left out.' for g in self.used for run in g.dropped]
        if notes:
            parts += ['## Notes', ''] + [f'* {n}' for n in notes] + ['']
        parts += [unfinished_section(ctx.runs), '']
        write_text_atomic(os.path.join(ctx.out_dir, f'{self.name}.md'), '\n'.join(parts))
        write_csv(ctx, f'{self.name}.csv', [caption], csv_header, csv_rows)


def write_groups_csv(ctx, name='groups.csv'):
    """``<out_dir>/<name>``: every group, its scores and its whole setting, one row a group."""
    keys = sorted({k for g in ctx.groups for k in g.sig})
    value = lambda v: v if isinstance(v, str) else json.dumps(v, default=str)  # noqa: E731
    rows = [[g.task, g.agent, g.label, g.n, csv_num(g.mean), csv_num(g.std), ' '.join(sorted(set(g.rules))),
             ' '.join(str(r.flags.get('seed')) for r in g.runs)] + [value(g.sig.get(k)) for k in keys]
            for g in sorted(ctx.groups, key=lambda g: (task_sort_key(g.task), g.agent, g.label))]
    write_csv(ctx, name, [rule_caption(ctx.groups)], ['task', 'agent', 'setting', 'n', 'mean', 'std', 'rules',
                                                      'seeds'] + keys, rows)


def read_table_csv(path):
    """Rows of a CSV written here (the leading ``# `` lines skipped), as dicts of strings."""
    with open(path, newline='') as f:
        return list(csv.DictReader(line for line in f if not line.startswith('#')))


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported only when a figure is drawn)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def write_figure(ctx, fig, file_name, dpi):
    """Lay out ``fig``, write it to ``<out_dir>/<file_name>``, close it; returns the path."""
    fig.tight_layout()
    save_figure(fig, os.path.join(ctx.out_dir, file_name), dpi=dpi)
    pyplot().close(fig)
    return os.path.join(ctx.out_dir, file_name)


# --- interval estimates over a table's columns (tools.stats, rliable) ---------------------------------
# ``columns``: [(label, {(task, preset): Group or None})] in display order; ``comparisons``: [(label X, label Y)].
def common_seed_matrix(groups):
    """(runs x tasks score matrix over the seeds every group has, those seeds); (None, []) when none is shared."""
    per_group = [g.seed_scores() for g in groups]
    common = sorted(set.intersection(*(set(d) for d in per_group))) if per_group else []
    return (np.array([[d[s] for d in per_group] for s in common]), common) if common else (None, [])


def in_scope(key, scope):
    """Whether a (task, preset) key is in a (preset, suite) scope such as ('cpu', 'pointmaze')."""
    return (key[1], key[0].split('-', 1)[0]) == scope


def scopes_of(columns):
    """(preset, suite) pairs with runs: estimates over tasks never mix presets or suites."""
    return sorted({(p, t.split('-', 1)[0]) for _, cells in columns for (t, p), g in cells.items() if g is not None})


def scope_columns(columns, scope):
    """The columns with a cell (a group, or None for one still missing) in ``scope``; the others take no part."""
    return [(label, cells) for label, cells in columns if any(in_scope(k, scope) for k in cells)]


def shared_tasks(columns, scope):
    """(task, preset) keys of ``scope`` where every column of :func:`scope_columns` has a group, in table order."""
    keys = [{k for k, g in cells.items() if g is not None and in_scope(k, scope)}
            for _, cells in scope_columns(columns, scope)]
    return sorted(set.intersection(*keys), key=lambda k: task_sort_key(k[0])) if keys else []


def scope_matrices(columns, scope):
    """(label, runs x tasks matrix, seeds) of each column of ``scope`` with seeds common to its shared tasks."""
    keys = shared_tasks(columns, scope)
    for label, cells in scope_columns(columns, scope):
        matrix, seeds = common_seed_matrix([cells[k] for k in keys])
        if matrix is not None:
            yield label, matrix, seeds


def _pairs(columns, x_label, y_label):
    """[((task, preset), group X, group Y)] where both columns have a group, in column X's order (which fixes the
    task order of an estimate over tasks, and so which resample each task gets)."""
    cells = dict(columns)
    pairs = [(k, gx, cells[y_label].get(k)) for k, gx in cells[x_label].items()]
    return [p for p in pairs if p[1] is not None and p[2] is not None]


def _aggregate_rows(columns, scopes):
    """Mean and IQM over the tasks of a suite every column has (so the rows compare like with like)."""
    md, out = [], []
    for preset, family in scopes:
        keys = shared_tasks(columns, (preset, family))
        for label, matrix, seeds in scope_matrices(columns, (preset, family)):
            mean, iqm = stats.interval(matrix, 'mean', **BOOTSTRAP), stats.interval(matrix, 'iqm', **BOOTSTRAP)
            md.append([label, family, preset, len(keys), seeds_text(seeds),
                       estimate_text(mean, len(seeds)), estimate_text(iqm, len(seeds))])
            out.append(['all tasks', label, '', f'{len(keys)} {family} tasks', preset, seeds_text(seeds),
                        len(seeds), '', *interval_csv_cells(mean, len(seeds)), *interval_csv_cells(iqm, len(seeds)),
                        '', ''])
    return md, out


def _task_improvements(columns, comparisons):
    """{(X label, Y label, (task, preset)): P(X > Y)} for every task both arms have, computed once."""
    return {(x, y, k): stats.improvement(gx.scores, gy.scores, **BOOTSTRAP)
            for x, y in comparisons for k, gx, gy in _pairs(columns, x, y)}


def _improvement_cell(est, n):
    """P(X > Y) with its interval and verdict; from one seed in an arm (``n``: the fewer seeds) the point alone."""
    return (stats.improvement_text(est) if has_interval(n)
            else f'{est.point:.2f} (one seed in an arm: no interval, no verdict)')


def _improvement_rows(columns, comparisons, scopes, estimates):
    """P(X > Y) per task (``estimates``: {(X, Y, (task, preset)): estimate}), then over the tasks of each suite."""
    md, out = [], []
    for x, y in comparisons:
        pairs = _pairs(columns, x, y)
        rows = [(f'{t} ({p})', t, p, gx.n, gy.n, gx.mean - gy.mean, estimates[(x, y, (t, p))],
                 stats.seeds_to_detect(gx.scores, gy.scores))
                for (t, p), gx, gy in sorted(pairs, key=lambda q: cell_order(q[0]))]
        for preset, family in scopes:
            # Over the tasks where both arms have at least two seeds (one-seed tasks would cut every task to one).
            chosen = [(gx, gy) for k, gx, gy in pairs
                      if in_scope(k, (preset, family)) and has_interval(min(gx.n, gy.n))]
            (mx, sx), (my, sy) = (common_seed_matrix([pair[i] for pair in chosen]) for i in (0, 1))
            if len(chosen) >= 2 and mx is not None and my is not None:
                rows.append((f'all {len(chosen)} {family} tasks ({preset})', f'{len(chosen)} {family} tasks', preset,
                             len(sx), len(sy), float(mx.mean() - my.mean()), stats.improvement(mx, my, **BOOTSTRAP),
                             None))
        for where, task, preset, nx, ny, diff, est, need in rows:
            md.append([f'{x} vs {y}', where, f'{nx}, {ny}', f'{100 * diff:+.1f}', _improvement_cell(est, min(nx, ny)),
                       '—' if need is None else ('never (equal means)' if need == math.inf else f'{need}')])
            out.append(['improvement', x, y, task, preset, '', nx, ny, *interval_csv_cells(est, min(nx, ny), scale=1),
                        '', '', '', csv_num(diff), '' if need is None else need])
    return md, out


def per_seed_section(columns, comparisons, estimates):
    """One row per task: each column's mean, interval and per-seed scores, then P(X > Y) of each comparison."""
    def seed_cell(g):
        if g is None:
            return '—'
        return f"{estimate_text(g.interval, g.n)} ({', '.join(pct(v) for _, v in sorted(g.seed_scores().items()))})"
    cells, rows = dict(columns), []
    for key in sorted({k for _, c in columns for k, g in c.items() if g is not None}, key=cell_order):
        rows.append([key[0], key[1]] + [seed_cell(c.get(key)) for _, c in columns] + [
            _improvement_cell(estimates[(x, y, key)], min(cells[x][key].n, cells[y][key].n))
            if (x, y, key) in estimates else '—' for x, y in comparisons])
    header = ['task', 'preset'] + [label for label, _ in columns] + [f'{x} vs {y}: P(X > Y)' for x, y in comparisons]
    return 'Per seed', CAPTIONS['per_seed'] + '\n\n' + md_table(header, rows)


def identical_networks(log_x, log_y):
    """The networks (``training/<net>/...``, ``validation/<net>/...`` columns) two runs' ``train.csv`` logs hold the
    same, to the last digit, at every step both have: the warm-up changes only the low actor, measured, not assumed."""
    steps = [s for s in log_x if s in log_y]
    nets = collections.defaultdict(list)
    for column in (c for c in (log_x[steps[0]] if steps else ()) if c in log_y[steps[0]] and c.count('/') >= 2):
        nets[column.split('/')[1]].append(column)
    return {net for net, cols in nets.items() if all(log_x[s][c] == log_y[s][c] for s in steps for c in cols)
            and any(log_x[s][c] != '' for s in steps for c in cols)}


def _paired_verdict(est):
    if est.lo == est.hi:  # every seed's difference the same: no spread to judge by
        return 'equal differences: no spread, no verdict'
    return 'no detectable difference' if est.covers(0.0) else ('X higher' if est.lo > 0 else 'X lower')


def _difference_se(runs_x, runs_y):
    """The evaluation noise of one seed's X - Y (root mean over seeds of se_x^2 + se_y^2, ``evaluation_se``)."""
    ses = [(evaluation_se(rx), evaluation_se(ry)) for rx, ry in zip(runs_x, runs_y)]
    if any(a is None or b is None for a, b in ses):
        return None
    return math.sqrt(sum(a * a + b * b for a, b in ses) / len(ses))


def _paired_rows(columns, comparisons):
    """Per comparison and task, over the seeds both arms ran: X - Y per seed, its t and bootstrap intervals, shared
    networks (:func:`identical_networks`) and the evaluation noise of a difference."""
    md, out = [], []
    for x, y in comparisons:
        for (task, preset), gx, gy in sorted(_pairs(columns, x, y), key=lambda p: cell_order(p[0])):
            sx, sy = gx.seed_scores(), gy.seed_scores()
            seeds = sorted(set(sx) & set(sy))
            if not has_interval(len(seeds)):
                continue
            diffs = np.array([sx[s] - sy[s] for s in seeds])
            t_est, boot = stats.t_interval(diffs), stats.interval(diffs, 'mean', **BOOTSTRAP)
            rx, ry = (dict(zip((r.flags.get('seed') for r in g.runs), zip(g.runs, g.logs))) for g in (gx, gy))
            shared = set.intersection(*(identical_networks(rx[s][1], ry[s][1]) for s in seeds))
            noise = _difference_se([rx[s][0] for s in seeds], [ry[s][0] for s in seeds])
            md.append([f'{x} vs {y}', f'{task} ({preset})', seeds_text(seeds),
                       ', '.join(f'{100 * d:+.1f}' for d in diffs), f'{t_est.text()} ({_paired_verdict(t_est)})',
                       boot.text(), '—' if noise is None else pct(noise), ', '.join(sorted(shared)) or 'none'])
            out += [[kind, x, y, task, preset, seeds_text(seeds), len(seeds), len(seeds),
                     *interval_csv_cells(est, len(seeds)), '', '', '', csv_num(t_est.point), '']
                    for kind, est in (('paired_t', t_est), ('paired_bootstrap', boot))]
    return md, out


SECTION_HEADERS = dict(
    aggregate=['column', 'suite', 'preset', 'tasks', 'seeds', 'mean [95 % CI]', 'IQM [95 % CI]'],
    improvement=['comparison', 'task', 'n (X, Y)', 'mean difference (points)', 'P(X > Y) [95 % CI]',
                 'seeds per arm to detect'],
    paired=['comparison', 'task', 'seeds', 'X - Y per seed (points)', 'mean difference [95 % t interval]',
            '[95 % bootstrap]', 'evaluation noise of a difference (points, 1 s.e.)', 'identical networks'])
LINESTYLES = ('-', '--', ':')


def _profile_figure(ctx, name, columns, scopes):
    """Performance profiles (share of runs x tasks above each threshold), a panel per (preset, suite)."""
    scopes = [scope for scope in scopes if shared_tasks(columns, scope)]  # a panel only where the columns meet
    if not scopes:
        return None
    plt = pyplot()
    taus = np.linspace(0, 1, 51)
    n_colours = len(plt.rcParams['axes.prop_cycle'])
    fig, axes = plt.subplots(1, len(scopes), figsize=(5.5 * len(scopes), 3.8), squeeze=False)
    for ax, (preset, family) in zip(axes[0], scopes):
        for label, matrix, seeds in scope_matrices(columns, (preset, family)):
            prof, lo, hi = stats.profile(matrix, taus, seed=BOOTSTRAP['seed'])
            # each time the colour cycle wraps, a new line style keeps every column apart
            style = LINESTYLES[len(ax.get_lines()) // n_colours % len(LINESTYLES)]
            line, = ax.plot(100 * taus, prof, linestyle=style, label=f'{label} (n={len(seeds)})')
            ax.fill_between(100 * taus, lo, hi, alpha=0.15, color=line.get_color())
        ax.set_xlabel('success threshold tau (%)')
        ax.set_ylabel('share of runs x tasks with success > tau')
        ax.set_title(f'{len(shared_tasks(columns, (preset, family)))} {family} task(s), {preset}', fontsize=9)
        if ax.get_lines():
            ax.legend(fontsize=6)
    if not any(ax.get_lines() for ax in axes[0]):
        plt.close(fig)
        return None
    fig.suptitle(f'{name}: performance profiles (bands: 95 % bootstrap)', fontsize=10)
    return write_figure(ctx, fig, f'{name}_profile.png', dpi=110)


def interval_sections(ctx, name, columns, comparisons=(), per_seed=False, paired=False):
    """A table's interval sections (for :meth:`Table.write`, with the profile figure) and ``<name>_stats.csv``;
    ``per_seed``: :func:`per_seed_section` first; ``paired``: seed by seed (:func:`_paired_rows`) as well."""
    scopes = scopes_of(columns)
    estimates = _task_improvements(columns, comparisons)
    # the IQM of three runs or fewer trims none: the mean
    iqm = lambda g: stats.interval(g.scores, 'iqm', **BOOTSTRAP) if g.n >= 4 else g.interval  # noqa: E731
    sections = [per_seed_section(columns, comparisons, estimates)] if per_seed else []
    csv_rows = [['task', label, '', task, preset, seeds_text(sorted(g.seed_scores())), g.n, '',
                 *interval_csv_cells(g.interval, g.n), *interval_csv_cells(iqm(g), g.n), '', '']
                for label, cells in columns for (task, preset), g in cells.items() if g is not None]
    for kind, heading, (md, rows) in (
            ('aggregate', 'Interval estimates over tasks', _aggregate_rows(columns, scopes)),
            ('improvement', 'Probability of improvement', _improvement_rows(columns, comparisons, scopes, estimates)),
            ('paired', 'Paired by seed', _paired_rows(columns, comparisons) if paired else ([], []))):
        if md:
            text = CAPTIONS[kind].format(reps=BOOTSTRAP['reps'], name=name)
            sections.append((heading, text + '\n\n' + md_table(SECTION_HEADERS[kind], md)))
        csv_rows += rows
    image = _profile_figure(ctx, name, columns, scopes)
    if image:
        sections.append(('Performance profile', f'![{os.path.basename(image)}]({os.path.basename(image)})'))
    comments = ['point/lo/hi: mean (kind task, all tasks) or P(X > Y) (kind improvement) with its 95 % bootstrap '
                'interval, success in %; iqm: interquartile mean']
    if any(row[0] == 'paired_t' for row in csv_rows):
        comments.append('kind paired_t / paired_bootstrap: the mean of the per-seed differences X - Y (points) with '
                        'its Student t / bootstrap 95 % interval')
    write_csv(ctx, f'{name}_stats.csv', comments, STATS_CSV, csv_rows)
    return sections


def curve_values(group):
    """(steps every seed of the group evaluated at, overall success as a (seeds, steps) array)."""
    steps = sorted(set.intersection(*({int(r['step']) for r in run.evals} for run in group.runs)))
    values = np.array([[next(float(r[OVERALL]) for r in run.evals if int(r['step']) == s) for s in steps]
                       for run in group.runs])
    return steps, values
