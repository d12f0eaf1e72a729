"""Run directories grouped into cells, with their statistics, written as Markdown, CSV and PNG.

The generic half of ``tools.aggregate`` (the paper's tables and figures are ``tools.paper_tables``):

* grouping: finished runs (``tools.runs``) grouped by task (``flags.env_name``), agent
  (``agent.agent_name``, ``hiql_merged`` for an agent that saw D_high and D_low merged, i.e.
  ``data.mode == 'merged'``) and setting (:func:`signature`: everything but the seed that can change a
  result), one run per seed, each group labelled by the keys that differ between groups of one
  (task, agent, preset); :func:`select` and :func:`pick` find the group of a table cell;
* per-cell statistics: a group's per-seed scores (``tools.runs.seed_score``), their mean, std
  (``ddof=0``) and bootstrap interval, and :func:`interval_sections`, the estimates over tasks,
  probabilities of improvement and performance profiles of a table's columns (``tools.stats``, rliable);
* rendering: :func:`write_outputs` (a table's ``<name>.md`` and ``<name>.csv`` with the command and
  commit that made them), :func:`write_figure`, :func:`write_groups_csv`, :func:`read_table_csv`.

Every interval uses the resamples and seed of :data:`BOOTSTRAP` (``tools.aggregate --reps`` and
``--bootstrap_seed`` set it).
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

from tools import stats
from tools.runs import OVERALL, describe, evaluation_se, seed_score
from utils.files import atomic_output, write_text_atomic

TASK_ORDER = [f'{body}maze-{maze}-navigate-v0' for body in ('point', 'ant', 'humanoid')
              for maze in ('medium', 'large', 'giant', 'teleport')]
# Signature keys shown under a shorter name in labels.
SHORT = {'suboptimal_transitions': 'n_low', 'suboptimal_ratio': 'ratio', 'agent.warmup_steps': 'warmup_steps'}
NO_RUNS = '(no finished runs for this table)'  # in place of a table without a finished run
# Config entries added to an agent after runs of it were committed, with the default that reproduces
# those runs (tests/test_aggregate.py checks them against the agent's get_config()).
ADDED_ENTRIES = dict(dream_hiql=dict(mix='value', novelty='learned', novelty_constant=0.5, novelty_input='state',
                                     low_actor_data='high'))
BOOTSTRAP = dict(reps=stats.REPS, seed=0)  # every interval's resamples and seed (--reps, --bootstrap_seed)
GROUP_CSV = ('mean', 'std', 'n', 'ci_lo', 'ci_hi')  # a group's CSV columns (ci: 95 % bootstrap interval of the mean)


# --- grouping -------------------------------------------------------------------------------------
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
    f, d = run.flags, run.data
    low = d.get('suboptimal_path')
    sig = dict(
        preset=f.get('preset', 'none'), train_steps=f.get('train_steps'), eval_episodes=f.get('eval_episodes'),
        eval_tasks=f.get('eval_tasks'), eval_temperature=f.get('eval_temperature'),
        eval_gaussian=f.get('eval_gaussian'), train_transitions=d.get('train_transitions'),
        suboptimal_dataset=os.path.basename(low) if low else None,
        suboptimal_available=d.get('suboptimal_available_transitions'),
        suboptimal_transitions=f.get('suboptimal_transitions'), suboptimal_ratio=f.get('suboptimal_ratio'),
        suboptimal_seed=f.get('suboptimal_seed') if low else None)
    sig.update({f'agent.{k}': _hashable(v) for k, v in run.agent.items() if k != 'agent_name'})
    for key, value in ADDED_ENTRIES.get(run.agent.get('agent_name'), {}).items():
        sig.setdefault(f'agent.{key}', value)  # a run logged before the entry existed ran as its default
    return sig


@dataclasses.dataclass
class Group:
    task: str
    agent: str
    sig: dict
    runs: list  # finished runs, one per seed
    scores: list  # per-seed scores in [0, 1], same order as runs
    rules: list  # per-seed rule ('last3' / 'final')
    label: str = 'default'
    dropped: list = dataclasses.field(default_factory=list)  # duplicate-seed runs left out

    @property
    def n(self):
        return len(self.scores)

    @property
    def mean(self):
        return float(np.mean(self.scores))

    @property
    def std(self):
        return float(np.std(self.scores))  # ddof=0: numpy's default, the population std

    @functools.cached_property
    def interval(self):
        """The mean over seeds with its 95 % bootstrap interval (``tools.stats``, rliable)."""
        return stats.interval(self.scores, 'mean', **BOOTSTRAP)

    def seed_scores(self):
        return {r.flags.get('seed'): s for r, s in zip(self.runs, self.scores)}

    @property
    def preset(self):
        return self.sig['preset']

    @property
    def warmup(self):
        """'off' (no warm-up), 'on' (DreamHIQL's default: one pass over D_high), 'N updates' (another
        length, e.g. a longer warm-up), None for an agent without one."""
        steps = self.sig.get('agent.warmup_steps', 'absent')
        if steps == 'absent':
            return None
        if steps is None:  # the config's placeholder: one pass over D_high, filled in when the run starts
            return 'on'
        if steps == 0:
            return 'off'
        batch, n_high = self.sig.get('agent.batch_size'), self.sig.get('train_transitions')
        one_pass = math.ceil(n_high / batch) if batch and n_high else None
        return 'on' if steps == one_pass else f'{steps} updates'

    @property
    def low_transitions(self):
        """D_low transitions the run was asked for; all of D_low (what was available) when none was asked."""
        n = self.sig.get('suboptimal_transitions')
        return self.sig.get('suboptimal_available') if n is None and self.sig.get('suboptimal_ratio') is None else n

    def get(self, key):
        """A signature key, or one of the derived settings 'warmup' and 'low_transitions'."""
        return getattr(self, key) if key in ('warmup', 'low_transitions') else self.sig.get(key)


def build_groups(runs):
    """Finished runs -> groups (one run per seed), each with its setting label."""
    buckets = collections.OrderedDict()
    for run in runs:
        if run.status != 'finished':
            continue
        sig = signature(run)
        key = (run.flags.get('env_name'), agent_label(run), json.dumps(sig, sort_keys=True, default=str))
        buckets.setdefault(key, (sig, []))[1].append(run)
    groups = []
    for (task, agent, _), (sig, members) in buckets.items():
        seen, kept, dropped = set(), [], []
        for run in sorted(members, key=lambda r: r.path):
            seed = run.flags.get('seed')
            (dropped if seed in seen else kept).append(run)
            seen.add(seed)
        kept.sort(key=lambda r: (r.flags.get('seed'), r.path))
        scored = [seed_score(r.evals) for r in kept]
        groups.append(Group(task, agent, sig, kept, [s for s, _ in scored], [rule for _, rule in scored],
                            dropped=dropped))
    _label_groups(groups)
    return groups


def _label_groups(groups):
    by_cell = collections.defaultdict(list)
    for g in groups:
        by_cell[(g.task, g.agent, g.preset)].append(g)  # the preset is shown beside every label
    for members in by_cell.values():
        keys = sorted({k for g in members for k in g.sig})
        varying = [k for k in keys if len({json.dumps(g.sig.get(k), default=str) for g in members}) > 1]
        for g in members:
            parts = [f"{SHORT.get(k, k.removeprefix('agent.'))}={describe(g.sig.get(k))}" for k in varying]
            g.label = ', '.join(parts) or 'default'


def task_sort_key(task):
    return (TASK_ORDER.index(task), task) if task in TASK_ORDER else (len(TASK_ORDER), task)


def select(groups, task, preset, agent, **conditions):
    """Groups of (task, preset, agent) matching ``conditions`` (keys of :meth:`Group.get`), most seeds first."""
    found = [g for g in groups if g.task == task and g.preset == preset and g.agent == agent
             and all(g.get(k) == v for k, v in conditions.items())]
    return sorted(found, key=lambda g: -g.n)


def pick(ctx, notes, task, preset, agent, **conditions):
    """The group of one table cell (:func:`select`'s first), a note in ``notes`` when several settings match."""
    found = select(ctx.groups, task, preset, agent, **conditions)
    if len(found) > 1:
        notes.append(f'{task} ({preset}) {agent}: {len(found)} settings match; showing "{found[0].label}" '
                     f'(most seeds), not: ' + '; '.join(f'"{g.label}"' for g in found[1:]) + '.')
    return found[0] if found else None


def rows_for(groups, agents):
    """(task, preset) pairs that have a finished group of one of ``agents``, in table order."""
    keys = {(g.task, g.preset) for g in groups if g.agent in agents}
    return sorted(keys, key=lambda k: (task_sort_key(k[0]), k[1]))


def one_per_x(groups, key):
    """Keep, per (task, preset, x), the group with most seeds (others differ in another setting)."""
    best = {}
    for g in sorted(groups, key=lambda g: -g.n):
        best.setdefault((g.task, g.preset, json.dumps(g.get(key))), g)
    return list(best.values())


def series_by_task(groups, key):
    """{(task, preset): sorted [(x, group)]} of groups that differ in signature ``key``."""
    out = collections.defaultdict(list)
    for g in groups:
        out[(g.task, g.preset)].append((g.get(key), g))
    return {k: sorted(v, key=lambda p: p[0]) for k, v in sorted(out.items(), key=lambda kv: task_sort_key(kv[0][0]))}


# --- formatting -------------------------------------------------------------------------------------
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
    lines += ['| ' + ' | '.join(str(c).replace('|', '\\|') for c in row) + ' |' for row in rows]
    return '\n'.join(lines)


@dataclasses.dataclass
class Context:
    command: str
    commit: str
    runs: list
    groups: list
    out_dir: str


def rule_caption(groups):
    rules = collections.Counter(rule for g in groups for rule in g.rules)
    return (f"Per-seed score: mean overall success of the last three evaluations when a run has at least "
            f"three evaluations after step 1 (OGBench's protocol; {rules.get('last3', 0)} runs here), else the "
            f"final evaluation ({rules.get('final', 0)} runs here). Cells: mean over seeds [95 % percentile "
            f"interval of rliable's stratified bootstrap, {BOOTSTRAP['reps']} resamples; n = 1 gives no interval], "
            f"n = number of seeds; success rate in %. The CSV also holds the standard deviation (population std, "
            f"ddof=0). Only finished runs are averaged.")


def unfinished_section(runs):
    bad = [r for r in runs if r.status != 'finished']
    lines = ['## Unfinished or missing runs', '']
    if not bad:
        return '\n'.join(lines + ['None: every run under the given roots finished.'])
    rows = [(r.path, r.status, r.flags.get('env_name', '?'), agent_label(r) if r.agent else '?',
             r.flags.get('seed', '?'), r.reason) for r in bad]
    lines.append(f'{len(bad)} run(s) not averaged:')
    lines.append('')
    return '\n'.join(lines + [md_table(['run directory', 'status', 'task', 'agent', 'seed', 'reason'], rows)])


def notes_section(groups, extra=()):
    notes = list(extra)
    for g in groups:
        for run in g.dropped:
            notes.append(f'{run.path}: same seed and setting as a run already in the group '
                         f'({g.task}, {g.agent}, {g.label}); left out.')
    if not notes:
        return ''
    return '\n'.join(['## Notes', ''] + [f'* {n}' for n in notes])


def write_outputs(ctx, name, title, caption, header, md_rows, csv_header, csv_rows, used_groups, notes=(),
                  images=(), sections=()):
    """``sections``: extra (heading, Markdown) pairs placed after the main table."""
    os.makedirs(ctx.out_dir, exist_ok=True)
    parts = [f'# {title}', '', f'Command: `{ctx.command}`', '', f'Commit: `{ctx.commit}`', '', caption, '']
    parts += [f'![{os.path.basename(p)}]({os.path.basename(p)})' for p in images]
    if images:
        parts.append('')
    parts += [md_table(header, md_rows) if md_rows else NO_RUNS, '']
    for heading, body in sections:
        parts += [f'## {heading}', '', body, '']
    notes_md = notes_section(used_groups, notes)
    if notes_md:
        parts += [notes_md, '']
    parts += [unfinished_section(ctx.runs), '']
    write_text_atomic(os.path.join(ctx.out_dir, f'{name}.md'), '\n'.join(parts))
    buf = io.StringIO()
    buf.write(f'# command: {ctx.command}\n# commit: {ctx.commit}\n# {caption}\n')
    writer = csv.writer(buf)
    writer.writerow(csv_header)
    writer.writerows(csv_rows)
    write_text_atomic(os.path.join(ctx.out_dir, f'{name}.csv'), buf.getvalue(), newline='')


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported only when a figure is drawn)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path, dpi):
    """A PNG written atomically, like every other output here."""
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format='png')


def write_figure(ctx, fig, file_name, dpi):
    """Lay out ``fig``, write it to ``<out_dir>/<file_name>`` (atomically), close it; returns the path."""
    fig.tight_layout()
    path = os.path.join(ctx.out_dir, file_name)
    os.makedirs(ctx.out_dir, exist_ok=True)
    save_figure(fig, path, dpi=dpi)
    pyplot().close(fig)
    return path


def read_table_csv(path):
    """Rows of a CSV written here (the leading ``# `` lines skipped), as dicts of strings."""
    with open(path, newline='') as f:
        return list(csv.DictReader(line for line in f if not line.startswith('#')))


def csv_num(x, scale=100.0):
    """A number of a CSV cell: ``x`` scaled (to %, by default), six significant digits; '' for None."""
    return '' if x is None else f'{scale * x:.6g}'


def interval_csv_cells(est, n, scale=100.0):
    """An estimate's (point, lo, hi) CSV cells; lo and hi empty from one seed, which gives no interval
    (a reader that needs a number must not mistake the point for a zero-width interval)."""
    bounds = (est.lo, est.hi) if has_interval(n) else (None, None)
    return [csv_num(x, scale) for x in (est.point, *bounds)]


def group_csv_cells(g):
    """A group's CSV cells, the columns of :data:`GROUP_CSV` (empty cells and n = 0 for no group;
    empty ci cells for one seed)."""
    if g is None:
        return ['', '', 0, '', '']
    return [csv_num(g.mean), csv_num(g.std), g.n, *interval_csv_cells(g.interval, g.n)[1:]]


def _cell_value(v):
    return v if isinstance(v, str) else json.dumps(v, default=str)


def write_groups_csv(ctx, name='groups.csv'):
    """``<out_dir>/<name>``: every group, its scores and its whole setting, one row a group."""
    keys = sorted({k for g in ctx.groups for k in g.sig})
    rows = [[g.task, g.agent, g.label, g.n, csv_num(g.mean), csv_num(g.std), ' '.join(sorted(set(g.rules))),
             ' '.join(str(r.flags.get('seed')) for r in g.runs)] + [_cell_value(g.sig.get(k)) for k in keys]
            for g in sorted(ctx.groups, key=lambda g: (task_sort_key(g.task), g.agent, g.label))]
    buf = io.StringIO()
    buf.write(f'# command: {ctx.command}\n# commit: {ctx.commit}\n# {rule_caption(ctx.groups)}\n')
    writer = csv.writer(buf)
    writer.writerow(['task', 'agent', 'setting', 'n', 'mean', 'std', 'rules', 'seeds'] + keys)
    writer.writerows(rows)
    os.makedirs(ctx.out_dir, exist_ok=True)
    write_text_atomic(os.path.join(ctx.out_dir, name), buf.getvalue(), newline='')


# --- interval estimates (tools.stats, rliable) ------------------------------------------------------
STATS_CSV = ['kind', 'column', 'versus', 'task', 'preset', 'seeds', 'n', 'n_versus', 'point', 'lo', 'hi',
             'iqm', 'iqm_lo', 'iqm_hi', 'mean_difference', 'seeds_to_detect']


def common_seed_matrix(groups):
    """(runs x tasks score matrix over the seeds every group has, those seeds); (None, []) when none is shared."""
    per_group = [g.seed_scores() for g in groups]
    common = sorted(set.intersection(*(set(d) for d in per_group))) if per_group else []
    if not common:
        return None, []
    return np.array([[d[s] for d in per_group] for s in common]), common


def _seeds_text(seeds):
    return ','.join(str(s) for s in seeds)


def _detect_text(n):
    return '—' if n is None else ('never (equal means)' if n == math.inf else f'{n}')


def _per_task_rows(columns):
    rows = []
    for label, cells in columns:
        for (task, preset), g in cells.items():
            if g is None:
                continue
            iqm = stats.interval(g.scores, 'iqm', **BOOTSTRAP) if g.n >= 4 else g.interval  # IQM = mean for n <= 3
            rows.append(['task', label, '', task, preset, _seeds_text(sorted(g.seed_scores())), g.n, '',
                         *interval_csv_cells(g.interval, g.n), *interval_csv_cells(iqm, g.n), '', ''])
    return rows


def suite(task):
    """The task family an estimate over tasks stays within: 'pointmaze' for pointmaze-large-navigate-v0."""
    return task.split('-', 1)[0]


def scopes_of(columns):
    """(preset, suite) pairs with runs: estimates over tasks never mix presets or suites (a pointmaze
    and an antmaze score are not draws of one distribution)."""
    return sorted({(p, suite(t)) for _, cells in columns for (t, p), g in cells.items() if g is not None})


def in_scope(key, scope):
    """Whether a (task, preset) key belongs to a (preset, suite) scope."""
    return (key[1], suite(key[0])) == scope


def scope_columns(columns, scope):
    """The columns that take part in ``scope``: those with a cell there (a group, or None for one still
    missing). A column with no cell at all in a suite (an ablation switch run on one maze only) is not
    part of that suite's comparison, so it does not empty the task set the others share."""
    return [(label, cells) for label, cells in columns if any(in_scope(k, scope) for k in cells)]


def shared_tasks(columns, scope):
    """(task, preset) keys of ``scope`` where every column of :func:`scope_columns` has a group, in table
    order: what the columns share."""
    taking_part = scope_columns(columns, scope)
    if not taking_part:
        return []
    keys = set.intersection(*({k for k, g in cells.items() if g is not None and in_scope(k, scope)}
                              for _, cells in taking_part))
    return sorted(keys, key=lambda k: task_sort_key(k[0]))


def _aggregate_rows(columns, scopes):
    """Mean and IQM over the tasks of a suite every column has (so the rows compare like with like)."""
    md, out = [], []
    for preset, family in scopes:
        keys = shared_tasks(columns, (preset, family))
        for label, cells in scope_columns(columns, (preset, family)):
            groups = [cells[k] for k in keys]
            matrix, seeds = common_seed_matrix(groups)
            if matrix is None:
                continue
            mean, iqm = stats.interval(matrix, 'mean', **BOOTSTRAP), stats.interval(matrix, 'iqm', **BOOTSTRAP)
            md.append([label, family, preset, len(groups), _seeds_text(seeds),
                       estimate_text(mean, len(seeds)), estimate_text(iqm, len(seeds))])
            out.append(['all tasks', label, '', f'{len(groups)} {family} tasks', preset, _seeds_text(seeds), len(seeds), '',
                        *interval_csv_cells(mean, len(seeds)), *interval_csv_cells(iqm, len(seeds)), '', ''])
    return md, out


def _improvement_cell(est, gx, gy):
    # One seed in an arm: the "interval" is the point, and no verdict is drawn.
    return (stats.improvement_text(est) if has_interval(min(gx.n, gy.n))
            else f'{est.point:.2f} (one seed in an arm: no interval, no verdict)')


def seed_cell(group):
    """``52.7 [45.6, 58.8] (53.6, 45.6, 58.8)``: the mean with its interval, then each seed's score in seed order."""
    if group is None:
        return '—'
    per_seed = ', '.join(pct(v) for _, v in sorted(group.seed_scores().items()))
    return f'{estimate_text(group.interval, group.n)} ({per_seed})'


def _task_improvements(columns, comparisons):
    """{(X label, Y label, (task, preset)): P(X > Y) estimate} for every task both arms have: computed once
    (about a second each at 10k resamples) for every section that shows it."""
    cells = dict(columns)
    return {(x, y, k): stats.improvement(gx.scores, cells[y][k].scores, **BOOTSTRAP)
            for x, y in comparisons for k, gx in cells[x].items()
            if gx is not None and cells[y].get(k) is not None}


def per_seed_section(columns, comparisons, estimates):
    """One row per task: each column's mean, interval and per-seed scores, then P(X > Y) for each comparison.

    The view a reader compares arms by (what the README shows); ``columns`` and ``comparisons`` as in
    :func:`interval_sections`, ``estimates`` from :func:`_task_improvements`.
    """
    cells = dict(columns)
    keys = sorted({k for _, c in columns for k, g in c.items() if g is not None},
                  key=lambda k: (task_sort_key(k[0]), k[1]))
    rows = []
    for key in keys:
        row = [key[0], key[1]] + [seed_cell(c.get(key)) for _, c in columns]
        for x_label, y_label in comparisons:
            est = estimates.get((x_label, y_label, key))
            row.append('—' if est is None else _improvement_cell(est, cells[x_label][key], cells[y_label][key]))
        rows.append(row)
    header = (['task', 'preset'] + [label for label, _ in columns]
              + [f'{x} vs {y}: P(X > Y)' for x, y in comparisons])
    return ('Per seed', 'Cells: mean over seeds [95 % bootstrap interval] (each seed\'s score, in seed order); '
            'P(X > Y) as under "Probability of improvement".\n\n' + md_table(header, rows))


def _improvement_rows(columns, comparisons, scopes, estimates=None):
    cells = dict(columns)
    estimates = _task_improvements(columns, comparisons) if estimates is None else estimates
    md, out = [], []
    for x_label, y_label in comparisons:
        pairs = [(k, cells[x_label].get(k), cells[y_label].get(k)) for k in cells[x_label]]
        pairs = [(k, gx, gy) for k, gx, gy in pairs if gx is not None and gy is not None]
        for (task, preset), gx, gy in sorted(pairs, key=lambda p: (task_sort_key(p[0][0]), p[0][1])):
            est = estimates[(x_label, y_label, (task, preset))]
            need = stats.seeds_to_detect(gx.scores, gy.scores)
            diff = gx.mean - gy.mean
            text = _improvement_cell(est, gx, gy)
            md.append([f'{x_label} vs {y_label}', f'{task} ({preset})', f'{gx.n}, {gy.n}', f'{100 * diff:+.1f}',
                       text, _detect_text(need)])
            out.append(['improvement', x_label, y_label, task, preset, '', gx.n, gy.n,
                        *interval_csv_cells(est, min(gx.n, gy.n), scale=1), '', '', '', csv_num(diff),
                        '' if need is None else need])
        for preset, family in scopes:
            # Over the tasks where both arms have at least two seeds (one-seed tasks would cut every task to one).
            chosen = [(gx, gy) for (t, p), gx, gy in pairs
                      if in_scope((t, p), (preset, family)) and has_interval(min(gx.n, gy.n))]
            if len(chosen) < 2:
                continue
            mx, sx = common_seed_matrix([gx for gx, _ in chosen])
            my, sy = common_seed_matrix([gy for _, gy in chosen])
            if mx is None or my is None:
                continue
            est = stats.improvement(mx, my, **BOOTSTRAP)
            diff = float(mx.mean() - my.mean())
            md.append([f'{x_label} vs {y_label}', f'all {len(chosen)} {family} tasks ({preset})', f'{len(sx)}, {len(sy)}',
                       f'{100 * diff:+.1f}', stats.improvement_text(est), '—'])
            out.append(['improvement', x_label, y_label, f'{len(chosen)} {family} tasks', preset, '', len(sx), len(sy),
                        *interval_csv_cells(est, min(len(sx), len(sy)), scale=1), '', '', '', csv_num(diff), ''])
    return md, out


def _train_log(path):
    """{step: row} of a run's ``train.csv``, cells as written (so equal means equal to the last digit; unlike
    ``tools.runs.read_eval_csv``, which parses numbers); {} without one."""
    try:
        with open(os.path.join(path, 'train.csv'), newline='') as f:
            return {row['step']: row for row in csv.DictReader(f)}
    except (OSError, KeyError, csv.Error):
        return {}


def identical_networks(path_x, path_y):
    """The networks (``training/<net>/...`` and ``validation/<net>/...`` columns) that two runs logged the same, to
    the last digit, at every step both ``train.csv`` files have.

    Two runs of one seed whose settings differ only in a later part of the agent share the rest: the warm-up
    changes only the low actor, so the values, R and the high actor train the same with and without it. This is
    that claim measured, not assumed (a network with only empty cells does not count as the same).
    """
    x, y = _train_log(path_x), _train_log(path_y)
    steps = [s for s in x if s in y]
    if not steps:
        return set()
    nets = collections.defaultdict(list)
    for column in x[steps[0]]:
        if column in y[steps[0]] and column.count('/') >= 2:
            nets[column.split('/')[1]].append(column)
    return {net for net, cols in nets.items()
            if all(x[s][c] == y[s][c] for s in steps for c in cols) and any(x[s][c] != '' for s in steps for c in cols)}


def _runs_by_seed(group):
    return {r.flags.get('seed'): r for r in group.runs}


def _paired_verdict(est):
    if est.lo == est.hi:  # every seed's difference the same: no spread to judge by
        return 'equal differences: no spread, no verdict'
    return 'no detectable difference' if est.covers(0.0) else ('X higher' if est.lo > 0 else 'X lower')


def _difference_se(runs_x, runs_y):
    """The evaluation noise of one seed's X - Y (root mean over seeds of se_x^2 + se_y^2, ``evaluation_se``);
    None where a run lacks what it needs."""
    ses = [(evaluation_se(rx), evaluation_se(ry)) for rx, ry in zip(runs_x, runs_y)]
    if any(a is None or b is None for a, b in ses):
        return None
    return math.sqrt(sum(a * a + b * b for a, b in ses) / len(ses))


def _paired_rows(columns, comparisons):
    """Per comparison and task, over the seeds both arms ran: each seed's X - Y, their mean with its t and bootstrap
    intervals, and the networks the pairs share (:func:`identical_networks`, in every seed's pair)."""
    cells = dict(columns)
    md, out = [], []
    for x_label, y_label in comparisons:
        keys = [k for k, g in cells[x_label].items() if g is not None and cells[y_label].get(k) is not None]
        for task, preset in sorted(keys, key=lambda k: (task_sort_key(k[0]), k[1])):
            gx, gy = cells[x_label][(task, preset)], cells[y_label][(task, preset)]
            sx, sy = gx.seed_scores(), gy.seed_scores()
            seeds = sorted(set(sx) & set(sy))
            if not has_interval(len(seeds)):
                continue
            diffs = np.array([sx[s] - sy[s] for s in seeds])
            t_est, boot = stats.t_interval(diffs), stats.interval(diffs, 'mean', **BOOTSTRAP)
            rx, ry = _runs_by_seed(gx), _runs_by_seed(gy)
            shared = set.intersection(*(identical_networks(rx[s].path, ry[s].path) for s in seeds))
            noise = _difference_se([rx[s] for s in seeds], [ry[s] for s in seeds])
            md.append([f'{x_label} vs {y_label}', f'{task} ({preset})', _seeds_text(seeds),
                       ', '.join(f'{100 * d:+.1f}' for d in diffs), f'{t_est.text()} ({_paired_verdict(t_est)})',
                       boot.text(), '—' if noise is None else pct(noise), ', '.join(sorted(shared)) or 'none'])
            for kind, est in (('paired_t', t_est), ('paired_bootstrap', boot)):
                out.append([kind, x_label, y_label, task, preset, _seeds_text(seeds), len(seeds), len(seeds),
                            *interval_csv_cells(est, len(seeds)), '', '', '', csv_num(t_est.point), ''])
    return md, out


PAIRED_TEXT = (
    'X - Y seed by seed, over the seeds both arms ran: a seed fixes the data subsets, initial networks and '
    'minibatches a setting leaves alone, so where a setting changes only part of the agent the rest trains the '
    'same (identical networks: those whose every logged training and validation column is equal, to the last '
    'digit, in both runs of every seed, from `train.csv`), and the per-seed differences are free of the '
    'seed-to-seed spread of what is shared. Mean difference with its Student t 95 % interval (ddof = 1; '
    't = 4.30 at three seeds) and rliable\'s percentile bootstrap of it (at three seeds, the range of the '
    'differences: too narrow to lean on at so few seeds); "no detectable difference" when the t interval holds 0. '
    'Evaluation noise: the standard error of one seed\'s difference from the evaluation episodes alone (binomial '
    'per task, `tools.runs.evaluation_se`), what evaluating the same two policies again would scatter it by: '
    'differences well inside it say the setting changed nothing the evaluation can see.')


LINESTYLES = ('-', '--', ':')


def _profile_figure(ctx, name, columns, scopes):
    """Performance profiles (share of runs x tasks above each success threshold) over the tasks every column has,
    one panel per (preset, suite)."""
    scopes = [scope for scope in scopes if shared_tasks(columns, scope)]  # a panel only where the columns meet
    if not scopes:
        return None
    plt = pyplot()
    taus = np.linspace(0, 1, 51)
    n_colours = len(plt.rcParams['axes.prop_cycle'])
    fig, axes = plt.subplots(1, len(scopes), figsize=(5.5 * len(scopes), 3.8), squeeze=False)
    drawn = False
    for ax, (preset, family) in zip(axes[0], scopes):
        tasks = shared_tasks(columns, (preset, family))
        for label, cells in scope_columns(columns, (preset, family)):
            matrix, seeds = common_seed_matrix([cells[k] for k in tasks])
            if matrix is None:
                continue
            prof, lo, hi = stats.profile(matrix, taus, seed=BOOTSTRAP['seed'])
            # each time the colour cycle wraps, a new line style keeps every column apart
            style = LINESTYLES[len(ax.get_lines()) // n_colours % len(LINESTYLES)]
            line, = ax.plot(100 * taus, prof, linestyle=style, label=f'{label} (n={len(seeds)})')
            ax.fill_between(100 * taus, lo, hi, alpha=0.15, color=line.get_color())
            drawn = True
        ax.set_xlabel('success threshold tau (%)')
        ax.set_ylabel('share of runs x tasks with success > tau')
        ax.set_title(f'{len(tasks)} {family} task(s), {preset}', fontsize=9)
        if ax.get_lines():
            ax.legend(fontsize=6)
    if not drawn:
        plt.close(fig)
        return None
    fig.suptitle(f'{name}: performance profiles (bands: 95 % bootstrap)', fontsize=10)
    return write_figure(ctx, fig, f'{name}_profile.png', dpi=110)


def interval_sections(ctx, name, columns, comparisons=(), per_seed=False, paired=False):
    """Interval estimates of a table's columns, and probabilities of improvement, with rliable.

    ``columns``: [(label, {(task, preset): Group or None})] in display order; ``comparisons``:
    [(label X, label Y)]; ``per_seed``: put :func:`per_seed_section` first; ``paired``: add the comparisons
    seed by seed (:func:`_paired_rows`), for arms run at the same seeds. Returns the sections for
    :func:`write_outputs` (the profile figure among them, as a link) and writes ``<name>_stats.csv``
    (every estimate, per task and over tasks, with its interval and seeds).
    """
    scopes = scopes_of(columns)
    estimates = _task_improvements(columns, comparisons)
    agg_md, agg_csv = _aggregate_rows(columns, scopes)
    imp_md, imp_csv = _improvement_rows(columns, comparisons, scopes, estimates) if comparisons else ([], [])
    sections = [per_seed_section(columns, comparisons, estimates)] if per_seed else []
    if agg_md:
        sections.append(('Interval estimates over tasks', (
            'Mean and interquartile mean (IQM: the 25 % trimmed mean) over runs x tasks, with 95 % percentile '
            f'intervals of rliable\'s stratified bootstrap ({BOOTSTRAP["reps"]} resamples, runs resampled within '
            'each task; seed fixed, so a rebuild gives the same digits), within each suite (pointmaze, antmaze, ...) '
            'over the tasks where every column has runs, and the seeds every one of those tasks has. Per-task estimates are in the cells above and in ' f'`{name}_stats.csv`.\n\n'
            + md_table(['column', 'suite', 'preset', 'tasks', 'seeds', 'mean [95 % CI]', 'IQM [95 % CI]'], agg_md))))
    if imp_md:
        sections.append(('Probability of improvement', (
            'P(X > Y): the chance that a run of X scores above a run of Y on the same task (Mann-Whitney U / '
            '(n_X n_Y), ties one half), averaged over tasks, with its 95 % bootstrap interval (runs of X and of Y '
            'resampled independently). 0.5 is no difference; "no detectable difference" when the interval holds '
            '0.5. Seeds to detect: per arm, for a two-sided t-test at 5 % with 80 % power to detect the measured '
            'mean difference (normal approximation with the pooled variance; a planning figure).\n\n'
            + md_table(['comparison', 'task', 'n (X, Y)', 'mean difference (points)', 'P(X > Y) [95 % CI]',
                        'seeds per arm to detect'], imp_md))))
    paired_md, paired_csv = _paired_rows(columns, comparisons) if paired else ([], [])
    if paired_md:
        sections.append(('Paired by seed', PAIRED_TEXT + '\n\n' + md_table(
            ['comparison', 'task', 'seeds', 'X - Y per seed (points)', 'mean difference [95 % t interval]',
             '[95 % bootstrap]', 'evaluation noise of a difference (points, 1 s.e.)', 'identical networks'],
            paired_md)))
    image = _profile_figure(ctx, name, columns, scopes)
    if image:
        sections.append(('Performance profile', f'![{os.path.basename(image)}]({os.path.basename(image)})'))
    rows = _per_task_rows(columns) + agg_csv + imp_csv + paired_csv
    buf = io.StringIO()
    buf.write(f'# command: {ctx.command}\n# commit: {ctx.commit}\n# point/lo/hi: mean (kind task, all tasks) or '
              f'P(X > Y) (kind improvement) with its 95 % bootstrap interval, success in %; iqm: interquartile mean\n')
    if paired_csv:
        buf.write('# kind paired_t / paired_bootstrap: the mean of the per-seed differences X - Y (points) with its '
                  'Student t / bootstrap 95 % interval\n')
    writer = csv.writer(buf)
    writer.writerow(STATS_CSV)
    writer.writerows(rows)
    os.makedirs(ctx.out_dir, exist_ok=True)
    write_text_atomic(os.path.join(ctx.out_dir, f'{name}_stats.csv'), buf.getvalue(), newline='')
    return sections


# --- learning curves ------------------------------------------------------------------------------
def curve_values(group):
    """(steps every seed of the group evaluated at, overall success as a (seeds, steps) array)."""
    common = set.intersection(*({int(r['step']) for r in run.evals} for run in group.runs))
    steps = sorted(common)
    values = np.array([[next(float(r[OVERALL]) for r in run.evals if int(r['step']) == s) for s in steps]
                       for run in group.runs])
    return steps, values


def curve(group):
    """(steps, mean, std) of overall success over the steps every seed of the group evaluated at."""
    steps, values = curve_values(group)
    return steps, values.mean(axis=0), values.std(axis=0)
