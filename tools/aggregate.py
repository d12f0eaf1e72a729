"""Average run directories over seeds into the paper's tables and figures (Markdown, CSV, PNG).

    python -m tools.aggregate exp/table1_paper exp/table3_paper --out_dir=results/paper --table=table1,table3
    python -m tools.aggregate exp --out_dir=results/all --table=all

Every directory under the given roots that holds a ``flags.json`` is a run. Runs are grouped by
task (``flags.env_name``), agent (``agent.agent_name``, ``hiql_merged`` for an agent that saw D_high
and D_low merged, i.e. ``data.mode == 'merged'``) and setting. The setting is everything else
that can change a result: the preset, the evaluation protocol, the dataset sizes, the D_low
request (``--suboptimal_transitions`` / ``--suboptimal_ratio`` / ``--suboptimal_seed``) and the
full resolved agent config (``a_plus``, ``warmup_steps``, alphas, ...). Only runs that agree on
all of it, seeds aside, are averaged together; the keys that differ between groups of one
(task, agent, preset) make the group's label (e.g. ``a_plus=0.3``).

Statistics (the OGBench way):

* per seed: the mean overall success of the last three evaluations when the run has at least three
  evaluations after step 1, else its final evaluation (``tools.runs.seed_score``); every table's
  caption says how many runs used each rule;
* per group: the mean and the standard deviation over seeds, with ``ddof=0`` (numpy's default,
  the population std); one run per seed (a second run of the same seed and setting, e.g. the same
  cell in two run groups, is left out and listed under "Notes");
* only finished runs (last evaluation step >= ``flags.train_steps``) are averaged; unfinished runs
  and runs without ``eval.csv`` are listed under "Unfinished or missing runs" in every Markdown file.

Outputs in ``--out_dir``: ``<name>.md`` and ``<name>.csv`` per table or figure (a figure's CSV
holds the plotted numbers), ``<name>.png`` (or one PNG per body / task) per figure, and
``groups.csv`` with every group (``--groups_csv`` names it, or ``--groups_csv=`` leaves it out, so a
figure built into a folder from other roots keeps the folder's ``groups.csv``). Each file records
the command and the git commit that made it: in the Markdown header, and in the CSV as leading ``# `` comment lines (read with
``pandas.read_csv(path, comment='#')`` or :func:`read_table_csv`). Numbers are success rates in %.

Tables and figures (``--table``, comma-separated, or ``all``):

* ``table1``: tasks x agents (GCBC .. HIQL on D_high, DreamHIQL with its defaults), beside each cell
  the paper's Table 1 number and OGBench's published one;
* ``table2``: DreamHIQL warm-up on / off x ``--suboptimal_transitions``, beside each cell the paper's Table 2;
* ``table3``: HIQL merged / HIQL on D_high only / DreamHIQL per task, beside each cell the paper's Table 3;
* ``fig3``: success vs ``a_plus``; ``figs45``: improvement of DreamHIQL over HIQL-on-D_high vs maze
  size (free cells: medium 26, large 46, giant 86, teleport 45), one PNG per body (the paper's Fig. 4
  is antmaze, Fig. 5 humanoidmaze); ``fig6``: success vs ``--suboptimal_ratio``;
* ``curves``: overall success vs step, mean +- std over seeds, one PNG per task (one panel per agent).
"""

import argparse
import collections
import csv
import dataclasses
import functools
import io
import json
import math
import os
import shlex
import sys

import numpy as np

from tools import reference_numbers as ref
from tools import stats
from tools.runs import (OVERALL, atomic_output, checkout_commit, describe, find_run_dirs, load_run, seed_score,
                        write_text_atomic)

TABLES = ('table1', 'table2', 'table3', 'fig3', 'figs45', 'fig6', 'curves')
AGENT_TITLES = dict(gcbc='GCBC', gcivl='GCIVL', gciql='GCIQL', qrl='QRL', crl='CRL', hiql='HIQL',
                    dream_hiql='DreamHIQL (Ours)', hiql_merged='HIQL merged')
TASK_ORDER = [f'{body}maze-{maze}-navigate-v0' for body in ('point', 'ant', 'humanoid')
              for maze in ('medium', 'large', 'giant', 'teleport')]
# Signature keys shown under a shorter name in labels.
SHORT = {'suboptimal_transitions': 'n_low', 'suboptimal_ratio': 'ratio', 'agent.warmup_steps': 'warmup_steps'}
NO_RUNS = '(no finished runs for this table)'  # in place of a table without a finished run
DREAM_DEFAULTS = {'agent.a_plus': 0.5, 'agent.a_minus': 0.0}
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
        steps = self.sig.get('agent.warmup_steps', 'absent')
        return None if steps == 'absent' else ('off' if steps == 0 else 'on')

    def get(self, key):
        return self.warmup if key == 'warmup' else self.sig.get(key)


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
    """Groups of (task, preset, agent) matching ``conditions`` (signature keys, or 'warmup'), most seeds first."""
    found = [g for g in groups if g.task == task and g.preset == preset and g.agent == agent
             and all(g.get(k) == v for k, v in conditions.items())]
    return sorted(found, key=lambda g: -g.n)


# --- formatting -------------------------------------------------------------------------------------
def pct(x):
    return f'{100 * x:.1f}'


def cell_text(group):
    return '—' if group is None else f'{group.interval.text()} (n={group.n})'


def ref_text(paper=None, ogbench=None):
    parts = []
    if paper is not None:
        parts.append(f'paper {paper:g}')
    if ogbench is not None:
        parts.append(f'OGBench {ogbench[0]:g} ± {ogbench[1]:g}')
    return ' · '.join(parts)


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
    _pyplot().close(fig)
    return path


def read_table_csv(path):
    """Rows of a CSV written here (the leading ``# `` lines skipped), as dicts of strings."""
    with open(path, newline='') as f:
        return list(csv.DictReader(line for line in f if not line.startswith('#')))


def _num(x, scale=100.0):
    return '' if x is None else f'{scale * x:.6g}'


def _group_csv(g):
    return [_num(g.mean), _num(g.std), g.n, _num(g.interval.lo), _num(g.interval.hi)] if g else ['', '', 0, '', '']


def _rows_for(groups, agents):
    """(task, preset) pairs that have a finished group of one of ``agents``, in table order."""
    keys = {(g.task, g.preset) for g in groups if g.agent in agents}
    return sorted(keys, key=lambda k: (task_sort_key(k[0]), k[1]))


def _pick(ctx, notes, task, preset, agent, **conditions):
    found = select(ctx.groups, task, preset, agent, **conditions)
    if len(found) > 1:
        notes.append(f'{task} ({preset}) {agent}: {len(found)} settings match; showing "{found[0].label}" '
                     f'(most seeds), not: ' + '; '.join(f'"{g.label}"' for g in found[1:]) + '.')
    return found[0] if found else None


def dream_default(**extra):
    return dict(DREAM_DEFAULTS, warmup='on', suboptimal_transitions=None, suboptimal_ratio=None, **extra)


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
                         *map(_num, (g.interval.point, g.interval.lo, g.interval.hi, iqm.point, iqm.lo, iqm.hi)),
                         '', ''])
    return rows


def shared_tasks(columns, preset):
    """(task, preset) keys of ``preset`` where every column has a group, in table order: what the columns share."""
    keys = set.intersection(*({k for k, g in cells.items() if g is not None and k[1] == preset} for _, cells in columns))
    return sorted(keys, key=lambda k: task_sort_key(k[0]))


def _aggregate_rows(columns, presets):
    """Mean and IQM over the tasks every column has (so the rows compare like with like)."""
    md, out = [], []
    for preset in presets:
        keys = shared_tasks(columns, preset)
        for label, cells in columns:
            groups = [cells[k] for k in keys]
            matrix, seeds = common_seed_matrix(groups)
            if matrix is None:
                continue
            mean, iqm = stats.interval(matrix, 'mean', **BOOTSTRAP), stats.interval(matrix, 'iqm', **BOOTSTRAP)
            md.append([label, preset, len(groups), _seeds_text(seeds), mean.text(), iqm.text()])
            out.append(['all tasks', label, '', f'{len(groups)} tasks', preset, _seeds_text(seeds), len(seeds), '',
                        *map(_num, (mean.point, mean.lo, mean.hi, iqm.point, iqm.lo, iqm.hi)), '', ''])
    return md, out


def _improvement_rows(columns, comparisons, presets):
    cells = dict(columns)
    md, out = [], []
    for x_label, y_label in comparisons:
        pairs = [(k, cells[x_label].get(k), cells[y_label].get(k)) for k in cells[x_label]]
        pairs = [(k, gx, gy) for k, gx, gy in pairs if gx is not None and gy is not None]
        for (task, preset), gx, gy in sorted(pairs, key=lambda p: (task_sort_key(p[0][0]), p[0][1])):
            est = stats.improvement(gx.scores, gy.scores, **BOOTSTRAP)
            need = stats.seeds_to_detect(gx.scores, gy.scores)
            diff = gx.mean - gy.mean
            md.append([f'{x_label} vs {y_label}', f'{task} ({preset})', f'{gx.n}, {gy.n}', f'{100 * diff:+.1f}',
                       stats.improvement_text(est), _detect_text(need)])
            out.append(['improvement', x_label, y_label, task, preset, '', gx.n, gy.n,
                        *map(_num, (est.point, est.lo, est.hi), (1, 1, 1)), '', '', '', _num(diff),
                        '' if need is None else need])
        for preset in presets:
            chosen = [(gx, gy) for (t, p), gx, gy in pairs if p == preset]
            if len(chosen) < 2:
                continue
            mx, sx = common_seed_matrix([gx for gx, _ in chosen])
            my, sy = common_seed_matrix([gy for _, gy in chosen])
            if mx is None or my is None:
                continue
            est = stats.improvement(mx, my, **BOOTSTRAP)
            diff = float(mx.mean() - my.mean())
            md.append([f'{x_label} vs {y_label}', f'all {len(chosen)} tasks ({preset})', f'{len(sx)}, {len(sy)}',
                       f'{100 * diff:+.1f}', stats.improvement_text(est), '—'])
            out.append(['improvement', x_label, y_label, f'{len(chosen)} tasks', preset, '', len(sx), len(sy),
                        *map(_num, (est.point, est.lo, est.hi), (1, 1, 1)), '', '', '', _num(diff), ''])
    return md, out


def _profile_figure(ctx, name, columns, presets):
    """Performance profiles (share of runs x tasks above each success threshold) over the tasks every column has."""
    if not any(shared_tasks(columns, p) for p in presets):
        return None
    plt = _pyplot()
    taus = np.linspace(0, 1, 51)
    fig, axes = plt.subplots(1, len(presets), figsize=(5.5 * len(presets), 3.8), squeeze=False)
    drawn = False
    for ax, preset in zip(axes[0], presets):
        tasks = shared_tasks(columns, preset)
        for label, cells in columns:
            matrix, seeds = common_seed_matrix([cells[k] for k in tasks])
            if matrix is None:
                continue
            prof, lo, hi = stats.profile(matrix, taus, seed=BOOTSTRAP['seed'])
            line, = ax.plot(100 * taus, prof, label=f'{label} (n={len(seeds)})')
            ax.fill_between(100 * taus, lo, hi, alpha=0.15, color=line.get_color())
            drawn = True
        ax.set_xlabel('success threshold tau (%)')
        ax.set_ylabel('share of runs x tasks with success > tau')
        ax.set_title(f'{len(tasks)} task(s), {preset}', fontsize=9)
        ax.legend(fontsize=6)
    if not drawn:
        plt.close(fig)
        return None
    fig.suptitle(f'{name}: performance profiles (bands: 95 % bootstrap)', fontsize=10)
    return write_figure(ctx, fig, f'{name}_profile.png', dpi=110)


def interval_sections(ctx, name, columns, comparisons=()):
    """Interval estimates of a table's columns, and probabilities of improvement, with rliable.

    ``columns``: [(label, {(task, preset): Group or None})] in display order; ``comparisons``:
    [(label X, label Y)]. Returns (sections for :func:`write_outputs`, image paths) and writes
    ``<name>_stats.csv`` (every estimate, per task and over tasks, with its interval and seeds).
    """
    presets = sorted({p for _, cells in columns for (_, p), g in cells.items() if g is not None})
    agg_md, agg_csv = _aggregate_rows(columns, presets)
    imp_md, imp_csv = _improvement_rows(columns, comparisons, presets) if comparisons else ([], [])
    sections = []
    if agg_md:
        sections.append(('Interval estimates over tasks', (
            'Mean and interquartile mean (IQM: the 25 % trimmed mean) over runs x tasks, with 95 % percentile '
            f'intervals of rliable\'s stratified bootstrap ({BOOTSTRAP["reps"]} resamples, runs resampled within '
            'each task; seed fixed, so a rebuild gives the same digits), over the tasks where every column has '
            'runs, and the seeds every one of those tasks has. Per-task estimates are in the cells above and in ' f'`{name}_stats.csv`.\n\n'
            + md_table(['column', 'preset', 'tasks', 'seeds', 'mean [95 % CI]', 'IQM [95 % CI]'], agg_md))))
    if imp_md:
        sections.append(('Probability of improvement', (
            'P(X > Y): the chance that a run of X scores above a run of Y on the same task (Mann-Whitney U / '
            '(n_X n_Y), ties one half), averaged over tasks, with its 95 % bootstrap interval (runs of X and of Y '
            'resampled independently). 0.5 is no difference; "no detectable difference" when the interval holds '
            '0.5. Seeds to detect: per arm, for a two-sided t-test at 5 % with 80 % power to detect the measured '
            'mean difference (normal approximation with the pooled variance; a planning figure).\n\n'
            + md_table(['comparison', 'task', 'n (X, Y)', 'mean difference (points)', 'P(X > Y) [95 % CI]',
                        'seeds per arm to detect'], imp_md))))
    image = _profile_figure(ctx, name, columns, presets)
    if image:
        sections.append(('Performance profile', f'![{os.path.basename(image)}]({os.path.basename(image)})'))
    rows = _per_task_rows(columns) + agg_csv + imp_csv
    buf = io.StringIO()
    buf.write(f'# command: {ctx.command}\n# commit: {ctx.commit}\n# point/lo/hi: mean (kind task, all tasks) or '
              f'P(X > Y) (kind improvement) with its 95 % bootstrap interval, success in %; iqm: interquartile mean\n')
    writer = csv.writer(buf)
    writer.writerow(STATS_CSV)
    writer.writerows(rows)
    os.makedirs(ctx.out_dir, exist_ok=True)
    write_text_atomic(os.path.join(ctx.out_dir, f'{name}_stats.csv'), buf.getvalue(), newline='')
    return sections


# --- Table 1 --------------------------------------------------------------------------------------
def table1(ctx):
    agents = ref.AGENTS_T1
    notes, used, md_rows, csv_rows = [], [], [], []
    columns = {agent: {} for agent in agents}
    for task, preset in _rows_for(ctx.groups, agents):
        md_row, csv_row = [task, preset], [task, preset]
        for agent in agents:
            cond = dream_default() if agent == 'dream_hiql' else {}
            g = _pick(ctx, notes, task, preset, agent, **cond)
            columns[agent][(task, preset)] = g
            used += [g] if g else []
            paper, ogb = ref.PAPER_TABLE1.get((task, agent)), ref.OGBENCH.get((task, agent))
            refs = ref_text(paper, ogb)
            md_row.append(cell_text(g) + (f' · {refs}' if refs else ''))
            csv_row += _group_csv(g) + [_num(paper, 1), _num(ogb and ogb[0], 1), _num(ogb and ogb[1], 1)]
        md_rows.append(md_row)
        csv_rows.append(csv_row)
    header = ['task', 'preset'] + [AGENT_TITLES[a] for a in agents]
    csv_header = ['task', 'preset'] + [f'{a}_{c}' for a in agents
                                       for c in GROUP_CSV + ('paper', 'ogbench_mean', 'ogbench_std')]
    caption = (rule_caption(used) + ' GCBC .. HIQL train on D_high; DreamHIQL on D_high + D_low (decoupled, '
               'a_plus 0.5, warm-up on, all of D_low). Beside each cell: the paper\'s Table 1 (8 seeds, no std '
               'printed) and OGBench\'s published mean ± std (transcribed, not checked against the OGBench paper). Published numbers are for the paper scale (preset none, 1M updates); rows of another '
               'preset are not comparable to them.')
    titled = [(AGENT_TITLES[a], columns[a]) for a in agents]
    extra = interval_sections(ctx, 'table1', titled, [(AGENT_TITLES['dream_hiql'], AGENT_TITLES['hiql'])])
    write_outputs(ctx, 'table1', 'Table 1: success rate per task and agent', caption, header, md_rows,
                  csv_header, csv_rows, used, notes, sections=[(BY_AGENT, by_agent(md_rows, agents))] + extra)


BY_AGENT = 'By agent'  # the section of table1.md that README.md shows (tools.sync_readme copies it)


def by_agent(md_rows, agents):
    """Table 1 transposed (an agent per row, a task per column), narrow enough for a README."""
    if not md_rows:
        return NO_RUNS
    several_presets = len({row[1] for row in md_rows}) > 1
    header = ['agent'] + [row[0].replace('-navigate-v0', '') + (f' ({row[1]})' if several_presets else '')
                          for row in md_rows]
    rows = [[AGENT_TITLES[a]] + [row[2 + j] for row in md_rows] for j, a in enumerate(agents)]
    return md_table(header, rows)


# --- Table 2 --------------------------------------------------------------------------------------
def table2(ctx):
    cond = dict(DREAM_DEFAULTS, suboptimal_ratio=None)
    cands = [g for g in ctx.groups if g.agent == 'dream_hiql' and g.get('suboptimal_transitions') is not None
             and all(g.get(k) == v for k, v in cond.items())]
    notes, used, md_rows, csv_rows = [], [], [], []
    by_column = collections.defaultdict(dict)
    keys = sorted({(g.task, g.preset) for g in cands}, key=lambda k: (task_sort_key(k[0]), k[1]))
    columns = sorted({g.get('suboptimal_transitions') for g in cands}
                     | {n for (t, n, _) in ref.PAPER_TABLE2 if any(t == k[0] for k in keys)})
    for task, preset in keys:
        for warmup in ('on', 'off'):
            md_row, csv_row = [task, preset, warmup], [task, preset, warmup]
            for n in columns:
                g = _pick(ctx, notes, task, preset, 'dream_hiql', warmup=warmup, suboptimal_transitions=n, **cond)
                by_column[(n, warmup)][(task, preset)] = g
                used += [g] if g else []
                paper = ref.PAPER_TABLE2.get((task, n, warmup))
                md_row.append(cell_text(g) + (f' · {ref_text(paper)}' if paper is not None else ''))
                csv_row += _group_csv(g) + [_num(paper, 1)]
            md_rows.append(md_row)
            csv_rows.append(csv_row)
    header = ['task', 'preset', 'warm-up'] + [f'{n / 1e5:g} x 100k' for n in columns]
    csv_header = ['task', 'preset', 'warmup'] + [f'{n}_{c}' for n in columns for c in GROUP_CSV + ('paper',)]
    caption = (rule_caption(used) + ' DreamHIQL (a_plus 0.5) with warm-up (default: one pass over D_high) and '
               'without (warmup_steps=0), by the number of D_low transitions (--suboptimal_transitions, whole '
               'episodes). Beside each cell: the paper\'s Table 2 (antmaze-teleport, 8 runs).')
    label = lambda n, w: f'warm-up {w}, {n / 1e5:g} x 100k'  # noqa: E731
    titled = [(label(n, w), by_column[(n, w)]) for n in columns for w in ('on', 'off') if (n, w) in by_column]
    pairs = [(label(n, 'on'), label(n, 'off')) for n in columns if (n, 'on') in by_column and (n, 'off') in by_column]
    extra = interval_sections(ctx, 'table2', titled, pairs)
    write_outputs(ctx, 'table2', 'Table 2: warm-up ablation', caption, header, md_rows, csv_header, csv_rows,
                  used, notes, sections=extra)


# --- Table 3 --------------------------------------------------------------------------------------
ALL_OF_D_LOW = dict(suboptimal_transitions=None, suboptimal_ratio=None)
T3_COLUMNS = (('hiql_merged', 'Baseline: HIQL on D_high + D_low merged', ALL_OF_D_LOW),
              ('hiql', 'Ablation: HIQL on D_high only', ALL_OF_D_LOW),
              ('dream_hiql', 'Ours: DreamHIQL', dream_default()))


def table3(ctx):
    notes, used, md_rows, csv_rows = [], [], [], []
    columns = {agent: {} for agent, _, _ in T3_COLUMNS}
    for task, preset in _rows_for(ctx.groups, [a for a, _, _ in T3_COLUMNS]):
        md_row, csv_row = [task, preset], [task, preset]
        for agent, _, cond in T3_COLUMNS:
            g = _pick(ctx, notes, task, preset, agent, **cond)
            columns[agent][(task, preset)] = g
            used += [g] if g else []
            paper = ref.PAPER_TABLE3.get((task, agent))
            md_row.append(cell_text(g) + (f' · {ref_text(paper)}' if paper is not None else ''))
            csv_row += _group_csv(g) + [_num(paper, 1)]
        md_rows.append(md_row)
        csv_rows.append(csv_row)
    header = ['task', 'preset'] + [title for _, title, _ in T3_COLUMNS]
    csv_header = ['task', 'preset'] + [f'{a}_{c}' for a, _, _ in T3_COLUMNS for c in GROUP_CSV + ('paper',)]
    caption = (rule_caption(used) + ' All three use the same D_high; "merged" and DreamHIQL use all of D_low '
               '(the paper: 1M + 1M transitions). Beside each cell: the paper\'s Table 3.')
    names = dict(hiql_merged='HIQL merged', hiql='HIQL on D_high', dream_hiql='DreamHIQL')
    titled = [(names[a], columns[a]) for a, _, _ in T3_COLUMNS]
    extra = interval_sections(ctx, 'table3', titled, [('DreamHIQL', 'HIQL on D_high'), ('DreamHIQL', 'HIQL merged')])
    write_outputs(ctx, 'table3', 'Table 3: decoupled values vs merged data vs D_high only', caption, header,
                  md_rows, csv_header, csv_rows, used, notes, sections=extra)


# --- figures --------------------------------------------------------------------------------------
def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _series(groups, key):
    """{(task, preset): sorted [(x, group)]} of groups that differ in signature ``key``."""
    out = collections.defaultdict(list)
    for g in groups:
        out[(g.task, g.preset)].append((g.get(key), g))
    return {k: sorted(v, key=lambda p: p[0]) for k, v in sorted(out.items(), key=lambda kv: task_sort_key(kv[0][0]))}


def _sweep_figure(ctx, name, title, key, xlabel, groups, caption, logx=False, baseline=None):
    series = _series(groups, key)
    md_rows, csv_rows, images = [], [], []
    for (task, preset), points in series.items():
        for x, g in points:
            md_rows.append([task, preset, describe(x), cell_text(g)])
            csv_rows.append([task, preset, x] + _group_csv(g))
    if series:
        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(6, 4))
        for i, ((task, preset), points) in enumerate(series.items()):
            xs = [x for x, _ in points]
            ms = np.array([100 * g.mean for _, g in points])
            bars = np.array([[100 * (g.mean - g.interval.lo), 100 * (g.interval.hi - g.mean)] for _, g in points]).T
            line = ax.errorbar(xs, ms, yerr=bars, marker='o', capsize=3, label=f'{task} ({preset})')
            if baseline is not None:
                b = baseline(task, preset)
                if b is not None:
                    ax.axhline(100 * b.mean, ls='--', color=line[0].get_color(), alpha=0.7,
                               label=f'HIQL on D_high, {task} ({preset})')
        if logx:
            ax.set_xscale('log', base=2)
        ax.set_xlabel(xlabel)
        ax.set_ylabel('success rate (%), bars: 95 % bootstrap CI')
        ax.set_title(title)
        ax.legend(fontsize=7)
        images.append(write_figure(ctx, fig, f'{name}.png', dpi=120))
    columns = collections.defaultdict(dict)
    for (task, preset), points in series.items():
        for x, g in points:
            columns[f'{SHORT.get(key, key.removeprefix("agent."))}={describe(x)}'][(task, preset)] = g
    comparisons = []
    if baseline is not None:
        base = {k: baseline(*k) for k in series}
        if any(b is not None for b in base.values()):
            columns['HIQL on D_high'] = base
            comparisons = [(label, 'HIQL on D_high') for label in columns if label != 'HIQL on D_high']
    extra = interval_sections(ctx, name, list(columns.items()), comparisons) if series else []
    write_outputs(ctx, name, title, rule_caption(groups) + ' ' + caption, ['task', 'preset', xlabel, 'success (%)'],
                  md_rows, ['task', 'preset', key, *GROUP_CSV], csv_rows, groups, images=images, sections=extra)


def _hiql_on_d_high(ctx):
    """The dashed reference line of the sweep figures: HIQL on D_high only, per (task, preset)."""
    def baseline(task, preset):
        found = select(ctx.groups, task, preset, 'hiql', suboptimal_transitions=None, suboptimal_ratio=None)
        return found[0] if found else None
    return baseline


def fig3(ctx):
    cond = dict(warmup='on', suboptimal_transitions=None, suboptimal_ratio=None)
    groups = [g for g in ctx.groups if g.agent == 'dream_hiql' and g.get('agent.a_minus') == 0.0
              and all(g.get(k) == v for k, v in cond.items())]
    groups = _one_per_x(groups, 'agent.a_plus')
    # Table 1's DreamHIQL runs are A_plus = 0.5 on every task; only tasks where other values ran are a sweep.
    swept = {(g.task, g.preset) for g in groups if g.get('agent.a_plus') != DREAM_DEFAULTS['agent.a_plus']}
    groups = [g for g in groups if (g.task, g.preset) in swept]
    _sweep_figure(ctx, 'fig3', 'Fig. 3: DreamHIQL success vs A_plus', 'agent.a_plus', 'A_plus', groups,
                  'DreamHIQL with warm-up and all of D_low, A_minus = 0; dashed: HIQL on D_high only. Only tasks '
                  'where an A_plus other than 0.5 ran are shown. The paper prints no numbers for Fig. 3 '
                  '(its text: success first rises then falls as A_plus goes 0.1 -> 1.0; 0.5 is robust).',
                  baseline=_hiql_on_d_high(ctx))


def fig6(ctx):
    cond = dict(DREAM_DEFAULTS, warmup='on', suboptimal_transitions=None)
    groups = [g for g in ctx.groups if g.agent == 'dream_hiql' and g.get('suboptimal_ratio') is not None
              and all(g.get(k) == v for k, v in cond.items())]
    groups = _one_per_x(groups, 'suboptimal_ratio')
    _sweep_figure(ctx, 'fig6', 'Fig. 6: DreamHIQL success vs |D_low| / |D_high|', 'suboptimal_ratio',
                  '|D_low| / |D_high| (--suboptimal_ratio)', groups,
                  'DreamHIQL (a_plus 0.5, warm-up on) with D_low cut to ratio x |D_high| transitions (whole '
                  'episodes); dashed: HIQL on D_high only. The paper prints no numbers for Fig. 6.',
                  logx=True, baseline=_hiql_on_d_high(ctx))


def _one_per_x(groups, key):
    """Keep, per (task, preset, x), the group with most seeds (others differ in another setting)."""
    best = {}
    for g in sorted(groups, key=lambda g: -g.n):
        best.setdefault((g.task, g.preset, json.dumps(g.get(key))), g)
    return list(best.values())


def improvement(ctx, task, preset, notes):
    ours = _pick(ctx, notes, task, preset, 'dream_hiql', **dream_default())
    base = _pick(ctx, notes, task, preset, 'hiql', suboptimal_transitions=None, suboptimal_ratio=None)
    if ours is None or base is None:
        return None
    # Different seeds train different agents, so the two means are independent: their stds add in quadrature.
    return ours, base, ours.mean - base.mean, math.hypot(ours.std, base.std)


def figs45(ctx):
    notes, md_rows, csv_rows, used, images = [], [], [], [], []
    by_body = collections.defaultdict(list)
    keys = sorted({(g.task, g.preset) for g in ctx.groups if g.agent in ('dream_hiql', 'hiql')},
                  key=lambda k: (task_sort_key(k[0]), k[1]))
    for task, preset in keys:
        maze = task.split('-')[1] if task.count('-') >= 2 else None
        if maze not in ref.FREE_CELLS:
            continue
        found = improvement(ctx, task, preset, notes)
        if found is None:
            continue
        ours, base, diff, sd = found
        used += [ours, base]
        paper = ref.PAPER_IMPROVEMENT.get(task)
        body = task.split('-')[0]
        by_body[body].append((task, preset, maze, diff, sd, paper))
        md_rows.append([task, preset, ref.FREE_CELLS[maze], f'{pct(diff)} ± {pct(sd)}', cell_text(ours),
                        cell_text(base), '' if paper is None else f'{round(paper, 1):g}'])
        csv_rows.append([task, preset, ref.FREE_CELLS[maze], _num(diff), _num(sd), ours.n, base.n, _num(paper, 1)])
    if by_body:
        plt = _pyplot()
        for body, points in by_body.items():
            fig, ax = plt.subplots(figsize=(5, 3.6))
            for preset in sorted({p[1] for p in points}):
                pts = sorted([p for p in points if p[1] == preset], key=lambda p: ref.FREE_CELLS[p[2]])
                line = [p for p in pts if p[2] != 'teleport']
                tele = [p for p in pts if p[2] == 'teleport']
                if line:
                    ax.errorbar([ref.FREE_CELLS[p[2]] for p in line], [100 * p[3] for p in line],
                                yerr=[100 * p[4] for p in line], marker='o', capsize=3, label=f'ours ({preset})')
                if tele:
                    ax.errorbar([ref.FREE_CELLS['teleport']], [100 * tele[0][3]], yerr=[100 * tele[0][4]],
                                marker='s', capsize=3, ls='none', label=f'ours, teleport ({preset})')
            paper = [(ref.FREE_CELLS[p[2]], p[5], p[2]) for p in points if p[5] is not None]
            if paper:
                ax.scatter([x for x, _, _ in paper], [y for _, y, _ in paper], facecolors='none', edgecolors='k',
                           label='paper (Table 3: Ours - All expert)')
            for p in points:
                ax.annotate(p[2], (ref.FREE_CELLS[p[2]], 100 * p[3]), fontsize=7, xytext=(3, 3),
                            textcoords='offset points')
            ax.axhline(0, color='grey', lw=0.8)
            ax.set_xlabel('free cells of the maze')
            ax.set_ylabel('DreamHIQL - HIQL on D_high (points of %)')
            ax.set_title(f'{body}: improvement vs maze size')
            ax.legend(fontsize=7)
            images.append(write_figure(ctx, fig, f'figs45_{body}.png', dpi=120))
    caption = (rule_caption(used) + ' Improvement = mean of DreamHIQL (defaults) - mean of HIQL on D_high; its '
               'std combines the two std in quadrature (independent seeds). x: free cells (medium 26, large 46, '
               'giant 86, teleport 45; teleport drawn apart, its layout differs). Paper reference: the paper\'s '
               'Table 3, Ours - Ablations (its HIQL on all expert data, D_high) (Figs. 4-5 print no numbers). '
               'Fig. 4 = antmaze, Fig. 5 = humanoidmaze.')
    write_outputs(ctx, 'figs45', 'Figs. 4-5: improvement of DreamHIQL over HIQL on D_high vs maze size', caption,
                  ['task', 'preset', 'free cells', 'improvement (points of %)', 'DreamHIQL', 'HIQL on D_high',
                   'paper'], md_rows,
                  ['task', 'preset', 'free_cells', 'improvement_mean', 'improvement_std', 'n_ours', 'n_hiql',
                   'paper'], csv_rows, used, notes, images)


def curve(group):
    """(steps, mean, std) of overall success over the steps every seed of the group evaluated at."""
    common = set.intersection(*({int(r['step']) for r in run.evals} for run in group.runs))
    steps = sorted(common)
    values = np.array([[next(float(r[OVERALL]) for r in run.evals if int(r['step']) == s) for s in steps]
                       for run in group.runs])
    return steps, values.mean(axis=0), values.std(axis=0)


def curves(ctx):
    md_rows, csv_rows, images = [], [], []
    by_task = collections.defaultdict(list)
    for g in ctx.groups:
        by_task[(g.task, g.preset)].append(g)
    plt = _pyplot() if by_task else None
    for (task, preset), members in sorted(by_task.items(), key=lambda kv: (task_sort_key(kv[0][0]), kv[0][1])):
        agents = sorted({g.agent for g in members})
        fig, axes = plt.subplots(1, len(agents), figsize=(4 * len(agents), 3.2), squeeze=False, sharey=True)
        for ax, agent in zip(axes[0], agents):
            for g in [g for g in members if g.agent == agent]:
                steps, m, s = curve(g)
                label = g.label if len(g.label) <= 50 else g.label[:47] + '...'
                ax.plot(steps, 100 * m, label=f'{label} (n={g.n})')
                ax.fill_between(steps, 100 * (m - s), 100 * (m + s), alpha=0.2)
                for st, mi, si in zip(steps, m, s):
                    csv_rows.append([task, preset, agent, g.label, st, _num(mi), _num(si), g.n])
                md_rows.append([task, preset, agent, g.label, g.n, f'{pct(m[-1])} ± {pct(s[-1])} at step {steps[-1]}'])
            ax.set_title(AGENT_TITLES.get(agent, agent), fontsize=9)
            ax.set_xlabel('step')
            ax.legend(fontsize=6)
        axes[0][0].set_ylabel('overall success (%)')
        fig.suptitle(f'{task} ({preset})', fontsize=10)
        images.append(write_figure(ctx, fig, f'curves_{task}_{preset}.png', dpi=100))
    caption = ('Overall success vs training step: mean ± std (ddof=0) over the seeds of each group, at the steps '
               'every seed evaluated at; finished runs only. Table: the last point of each curve.')
    write_outputs(ctx, 'curves', 'Learning curves', caption, ['task', 'preset', 'agent', 'setting', 'n', 'final'],
                  md_rows, ['task', 'preset', 'agent', 'setting', 'step', 'mean', 'std', 'n'], csv_rows,
                  ctx.groups, images=images)


def _cell_value(v):
    return v if isinstance(v, str) else json.dumps(v, default=str)


def write_groups_csv(ctx, name='groups.csv'):
    keys = sorted({k for g in ctx.groups for k in g.sig})
    rows = [[g.task, g.agent, g.label, g.n, _num(g.mean), _num(g.std), ' '.join(sorted(set(g.rules))),
             ' '.join(str(r.flags.get('seed')) for r in g.runs)] + [_cell_value(g.sig.get(k)) for k in keys]
            for g in sorted(ctx.groups, key=lambda g: (task_sort_key(g.task), g.agent, g.label))]
    buf = io.StringIO()
    buf.write(f'# command: {ctx.command}\n# commit: {ctx.commit}\n# {rule_caption(ctx.groups)}\n')
    writer = csv.writer(buf)
    writer.writerow(['task', 'agent', 'setting', 'n', 'mean', 'std', 'rules', 'seeds'] + keys)
    writer.writerows(rows)
    os.makedirs(ctx.out_dir, exist_ok=True)
    write_text_atomic(os.path.join(ctx.out_dir, name), buf.getvalue(), newline='')


BUILDERS = dict(table1=table1, table2=table2, table3=table3, fig3=fig3, figs45=figs45, fig6=fig6, curves=curves)


def parse_tables(values):
    names = [n.strip() for v in values for n in v.split(',') if n.strip()]
    if not names or 'all' in names:
        return list(TABLES)
    unknown = sorted(set(names) - set(TABLES))
    if unknown:
        raise SystemExit(f'error: unknown --table {unknown}; choose from {", ".join(TABLES)} or all')
    return names


def parse_seeds(text):
    """'0,2' -> {0, 2}; '' -> None (every seed)."""
    try:
        return {int(t) for t in text.split(',') if t.strip()} or None
    except ValueError:
        raise SystemExit(f'error: --seeds must be comma-separated integers, e.g. --seeds=0,1 (got {text!r})')


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog='python -m tools.aggregate', description=__doc__.split('\n\n')[0])
    parser.add_argument('roots', nargs='+', help='directories searched recursively for run directories')
    parser.add_argument('--out_dir', required=True, help='where the tables and figures go (e.g. results/NAME)')
    parser.add_argument('--table', action='append', default=[],
                        help=f'comma-separated, from {", ".join(TABLES)}, or all (default: all)')
    parser.add_argument('--groups_csv', default='groups.csv',
                        help='file name in --out_dir for the list of every group; empty: do not write it')
    parser.add_argument('--seeds', default='',
                        help='comma-separated seeds to keep (default: all), e.g. 0 to compare a sweep still in '
                             'progress at equal seeds')
    parser.add_argument('--reps', type=int, default=stats.REPS,
                        help=f'bootstrap resamples per interval (default {stats.REPS}; rliable\'s own default is 50000)')
    parser.add_argument('--bootstrap_seed', type=int, default=0, help='seed of the bootstrap resamples')
    args = parser.parse_args(argv)
    if args.reps < 100:
        raise SystemExit(f'error: --reps must be at least 100 (got {args.reps}); the default is {stats.REPS}')
    BOOTSTRAP.update(reps=args.reps, seed=args.bootstrap_seed)
    tables = parse_tables(args.table)
    seeds = parse_seeds(args.seeds)
    try:
        runs = [load_run(p) for p in find_run_dirs(args.roots)]
    except FileNotFoundError as e:
        raise SystemExit(f'error: {e}')
    if seeds is not None:  # a run without readable flags is kept, so it is still listed as broken
        runs = [r for r in runs if not r.flags or r.flags.get('seed') in seeds]
    command = ' '.join(shlex.quote(a) for a in ['python', '-m', 'tools.aggregate', *argv])
    ctx = Context(command=command, commit=checkout_commit(), runs=runs, groups=build_groups(runs), out_dir=args.out_dir)
    if args.groups_csv:
        write_groups_csv(ctx, args.groups_csv)
    for name in tables:
        BUILDERS[name](ctx)
    bad = sum(r.status != 'finished' for r in runs)
    print(f'{len(runs)} runs ({len(runs) - bad} finished, {bad} unfinished or missing), {len(ctx.groups)} groups; '
          f'wrote {", ".join(tables)} to {args.out_dir}')
    return ctx


if __name__ == '__main__':
    main()
