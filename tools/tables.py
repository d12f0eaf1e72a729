"""The paper's tables and figures, and the ones beyond it, declared as data: which runs, rows, arms, comparisons.

A :class:`Table` names its run folders and seeds (``tools.rebuild``), its arms (a column of cells: a label, which
group of seeds fills a cell, its grid column and row, the published number beside it), the (task, preset) rows it
shows and the arms it compares; ``tools.render`` does the rest. Published numbers (%) are copied by hand into
``published.json``: the paper's Tables 1-3 and OGBench's main table (mean, std over 8 seeds). The paper's Table 1
swaps OGBench's antmaze-large and -giant numbers in its benchmark columns (GCBC .. CRL): they are filed under the
right tasks, its HIQL and "Ours" columns (the authors' runs) as printed.
"""

import dataclasses
import json
import math
import os
from typing import Callable

from tools.frame import RECEIVED, describe
from tools.render import (METRIC_NAMES, RECEIVED_NAMES, common_steps, curve, interval_of, markdown, metric_cells,
                          metrics_at, num, pct, task_key)

with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'published.json')) as _file:
    PUBLISHED = json.load(_file)
T1_AGENTS, T3_AGENTS, FREE_CELLS = PUBLISHED['table1_agents'], PUBLISHED['table3_agents'], PUBLISHED['free_cells']


def paper_task(label):
    """'human-medium' -> 'humanoidmaze-medium-navigate-v0'."""
    body, maze = label.split('-')
    return f'{"humanoid" if body == "human" else body}maze-{maze}-navigate-v0'


_SWAP = PUBLISHED['benchmark_columns_row']
PAPER_T1 = {(paper_task(lab if a in ('hiql', 'dream_hiql') else _SWAP.get(lab, lab)), a): float(v)
            for lab, (row, _) in PUBLISHED['paper_rows'].items() for a, v in zip(T1_AGENTS, row)}
PAPER_T3 = {(paper_task(lab), a): v for lab, (_, row) in PUBLISHED['paper_rows'].items()
            for a, v in zip(T3_AGENTS, row)}
PAPER_T2 = {(w, (i + 1) * 100_000): v for w, row in PUBLISHED['table2_antmaze_teleport'].items()
            for i, v in enumerate(row)}
OGBENCH = {(t, a): (float(m), float(s)) for t, row in PUBLISHED['ogbench'].items() for a, (m, s) in zip(T1_AGENTS, row)}
TITLES = dict(gcbc='GCBC', gcivl='GCIVL', gciql='GCIQL', qrl='QRL', crl='CRL', hiql='HIQL',
              dream_hiql='DreamHIQL (Ours)')
HIQL, DREAM, MERGED, PAPER = 'HIQL on D_high', 'DreamHIQL', 'HIQL merged', 'DreamHIQL (the paper)'
SWITCHES = ('mix', 'novelty', 'novelty_constant', 'novelty_input', 'low_actor_data')  # agents/dream_hiql.py's
DREAM_ENTRIES = ('a_plus', 'a_minus', 'warmup_steps', *SWITCHES)  # the method's own; batch, networks etc. are free
R_METRICS = list(METRIC_NAMES)[:3]  # R on D_high and D_low states, the explore share


@dataclasses.dataclass
class Arm:
    label: str
    find: Callable  # a group (a row of tools.frame.group_runs) -> whether it fills this arm's cell
    col: str = None  # the grid column (default: the label)
    row: str = ''  # the grid row's extra key (Table 2's warm-up)
    paper: Callable = None  # task -> the published number beside the cell
    ogbench: Callable = None

    def __post_init__(self):
        self.col = self.col or self.label


@dataclasses.dataclass
class Table:
    name: str
    title: str
    runs: tuple  # the folders of results/cpu/runs it reads (tools.rebuild)
    arms: Callable  # groups -> [Arm]
    keys: Callable = None  # groups -> {(task, preset)} shown (default: wherever an arm has a group)
    comparisons: Callable = lambda arms: []  # the labels of the arms with cells -> [(X, Y)]
    seeds: tuple = None
    row_name: str = ''
    always_rows: tuple = ()
    intervals: bool = True
    per_seed: bool = False
    paired: bool = False
    grid: bool = True
    extra: Callable = None  # Build -> its own sections, CSV rows and figure
    pooled: Callable = None  # the labels of the arms with cells -> those pooled over a suite's tasks (default: all)


def dream(g, *allowed, low=True, ratio=False):
    """A DreamHIQL group at the paper's settings but the ``allowed`` entries, on all of D_low unless ``low`` is
    False (a cut by transitions) or ``ratio`` (a cut by ratio)."""
    return (g.agent == 'dream_hiql' and set(g.changed) & set(DREAM_ENTRIES) <= set(allowed)
            and (g.ratio > 0 if ratio else g.ratio == 0) and (not low or g.all_low or ratio))


def hiql(g):  # any setting (antmaze-giant's run sets discount=0.995)
    return g.agent == 'hiql'


def where(test):
    return lambda groups: {(g.task, g.preset) for g in groups.itertuples() if test(g)}


def warmup(g):
    steps = g.changed.get('warmup_steps')
    return 'on' if steps is None else 'off' if steps == 0 else f'{steps} updates'


def table1_arms(groups):
    return [Arm(TITLES[a], lambda g, a=a: g.agent == a and (a != 'dream_hiql' or dream(g)),
                paper=lambda t, a=a: PAPER_T1.get((t, a)), ogbench=lambda t, a=a: OGBENCH.get((t, a)))
            for a in T1_AGENTS]


def table3_arms(groups):
    cols = ('Baseline: HIQL on D_high + D_low merged', 'Ablation: HIQL on D_high only', 'Ours: DreamHIQL')
    finds = (lambda g: g.agent == 'hiql_merged', hiql, dream)
    return [Arm(label, find, col, paper=lambda t, a=a: PAPER_T3.get((t, a)))
            for a, label, col, find in zip(T3_AGENTS, (MERGED, HIQL, DREAM), cols, finds)]


def table2_arms(groups):
    runs = [g for g in groups.itertuples() if dream(g, 'warmup_steps', low=False)]
    ws = sorted({warmup(g) for g in runs} | {'on', 'off'},
                key=lambda w: {'on': -2, 'off': -1}.get(w) or int(w.split()[0]))
    return [Arm(f'warm-up {w}, {n / 1e5:g} x 100k', lambda g, n=n, w=w: dream(g, 'warmup_steps', low=False) and
                g.low == n and warmup(g) == w, f'{n / 1e5:g} x 100k', w,
                lambda t, n=n, w=w: PAPER_T2.get((w, n)) if t.startswith('antmaze-teleport') else None)
            for n in sorted({g.low for g in runs} | {n for _, n in PAPER_T2}) for w in ws]


def table2_pairs(arms):
    """Warm-up on vs off at each size, then each other length vs on and vs off."""
    split = [a[len('warm-up '):].split(', ') for a in arms]
    return [(f'warm-up {x}, {n}', f'warm-up {y}, {n}') for w, n in split for x, y in [('on', 'off')] if w == 'on'] + [
        (f'warm-up {w}, {n}', f'warm-up {b}, {n}') for w, n in split if w not in ('on', 'off') for b in ('on', 'off')]


def sweep_arms(key, find):
    """One arm per value of ``key`` among the groups ``find`` accepts (increasing), then HIQL on D_high."""
    value = (lambda g: g.ratio) if key == 'ratio' else (lambda g: g.changed.get(key, 0.5))  # a_plus's default
    return lambda groups: [Arm(f'{key}={describe(v)}', lambda g, v=v: find(g) and value(g) == v) for v in sorted(
        {value(g) for g in groups.itertuples() if find(g)})] + [Arm(HIQL, hiql)]


def sweep_figure(xlabel, xscale='linear'):
    """Success against the swept value, a line per task with its 95 % intervals; HIQL on D_high dashed."""
    def draw(b):
        lines = []
        for task, preset in sorted({(c.task, c.preset) for c in b.cells}, key=lambda k: task_key(k[0])):
            pts = [c for c in b.cells if (c.task, c.preset) == (task, preset) and c.g is not None and c.arm != HIQL]
            ys = [100 * c.g.mean for c in pts]
            lines.append(dict(x=[float(c.arm.split('=')[1]) for c in pts], y=ys, marker='o', label=f'{task} ({preset})',
                              err=[[y - 100 * c.interval.lo for y, c in zip(ys, pts)],
                                   [100 * c.interval.hi - y for y, c in zip(ys, pts)]]))
            lines += [dict(hline=100 * c.g.mean, label=f'{HIQL}, {task}') for c in b.cells
                      if (c.task, c.preset, c.arm) == (task, preset, HIQL) and c.g is not None]
        b.figure([(b.decl.title, xlabel, 'success rate (%), bars: 95 % bootstrap CI', lines)], xscale=xscale)
    return draw


def figs45(b):
    """DreamHIQL - HIQL on D_high per task against the maze's free cells, a panel per body."""
    rows, panels, cells = [], {}, {(c.task, c.preset, c.arm): c for c in b.cells if c.g is not None}
    for task, preset in sorted({k[:2] for k in cells}, key=lambda k: (-ord(k[0][0]), task_key(k[0]))):
        ours, base, maze = cells.get((task, preset, DREAM)), cells.get((task, preset, HIQL)), task.split('-')[1]
        if ours is None or base is None or maze not in FREE_CELLS:
            continue
        diff, sd = ours.g.mean - base.g.mean, math.hypot(ours.g.std, base.g.std)  # independent seeds
        paper = PAPER_T3[(task, 'dream_hiql')] - PAPER_T3[(task, 'hiql')] if (task, 'hiql') in PAPER_T3 else None
        rows.append([task, preset, FREE_CELLS[maze], f'{pct(diff)} ± {pct(sd)}',
                     '' if paper is None else f'{round(paper, 1):g}'])
        b.csv.append(dict(kind='improvement_vs_size', task=task, preset=preset, free_cells=FREE_CELLS[maze],
                          mean=num(diff), std=num(sd), paper=num(paper, 1)))
        panel = panels.setdefault(task.split('-')[0], [])
        panel.append(dict(x=[FREE_CELLS[maze]], y=[100 * diff], err=[100 * sd], ls='none', label=f'{maze} ({preset})',
                          marker='s' if maze == 'teleport' else 'o'))
        panel += [dict(x=[FREE_CELLS[maze]], y=[paper], marker='x', ls='none', color='k', label=f'{maze}, paper')] \
            if paper is not None else []
    b.figure([(body, 'free cells of the maze', 'DreamHIQL - HIQL on D_high (points)', lines)
              for body, lines in panels.items()])
    b.section('Improvement vs maze size', 'figs45_rows', rows, ['task', 'preset', 'free cells',
                                                               'improvement (points of %)', 'paper'])


def switch_label(g):
    constant = f' (R = {g.changed.get("novelty_constant", 0.5):g})'  # the R a constant novelty mixes with
    return ', '.join(f'{k}={g.changed[k]}' + (constant if k == 'novelty' else '')
                     for k in SWITCHES if k in g.changed and k != 'novelty_constant')


def ablation_arms(groups):
    labels = sorted({switch_label(g) for g in groups.itertuples() if dream(g, *SWITCHES) and switch_label(g)})
    return [Arm(label, find, 'success (%)', label) for label, find in [(HIQL, hiql), (PAPER, dream)] + [
        (s, lambda g, s=s: dream(g, *SWITCHES) and switch_label(g) == s) for s in labels]]


def last_metrics(b):
    """R and the explore share at the last step every seed of a cell logged, beside each cell's difference."""
    rows, paper = [], {(c.task, c.preset): c for c in b.cells if c.arm == PAPER and c.g is not None}
    for c in (c for c in b.cells if c.g is not None):
        steps = common_steps(b.frame, c.g.paths, R_METRICS[0])
        at = metrics_at(b.frame, c.g.paths, steps[-1:], R_METRICS)[0][1] if steps else {}
        ref = paper.get((c.task, c.preset))
        diff = None if ref is None or ref is c else c.g.mean - ref.g.mean
        rows.append([c.task, c.preset, c.arm, '—' if diff is None else f'{100 * diff:+.1f}']
                    + metric_texts(at, R_METRICS, '.3g', '.2g'))
        b.csv.append(dict(kind='mechanism', task=c.task, preset=c.preset, arm=c.arm, mean=num(diff),
                          **metric_cells(at)))
    b.section('Mechanism at the last step', 'ablation_metrics', rows, ['task', 'preset', 'setting',
              'vs DreamHIQL (points)'] + [f'{METRIC_NAMES[m]} (last step)' for m in R_METRICS])


def variant(g):
    """A DreamHIQL group's switches and A_plus away from the paper's, e.g. 'novelty=constant (R = 0)'."""
    a_plus = f"a_plus={g.changed['a_plus']:g}" if 'a_plus' in g.changed else ''
    return ', '.join(filter(None, [switch_label(g), a_plus]))


def long_arms(groups):
    """HIQL on D_high, DreamHIQL, then each variant of DreamHIQL that ran at length: which part costs the points."""
    found = sorted({variant(g) for g in groups.itertuples() if dream(g, 'a_plus', *SWITCHES) and variant(g)})
    return [Arm(HIQL, hiql, paper=lambda t: PAPER_T3.get((t, 'hiql'))),
            Arm(DREAM, dream, paper=lambda t: PAPER_T3.get((t, 'dream_hiql')))] + [
        Arm(v, lambda g, v=v: dream(g, 'a_plus', *SWITCHES) and variant(g) == v) for v in found]


def metric_texts(at, metrics, point='.3f', spread='.3f', missing='—'):
    """Each metric's ``mean ± std`` over seeds from ``at`` ({metric: (mean, std)}), or ``missing`` where not logged
    (the mechanism tables keep 3 significant digits; the along-training tables 3 decimals)."""
    return [f'{at[m][0]:{point}} ± {at[m][1]:{spread}}' if m in at else missing for m in metrics]


def long_extra(b):
    """Both arms' success along training and DreamHIQL's R and explore share, a row of panels per cpu_long task."""
    panels, along_rows, mech_rows, received_rows = [], [], [], []
    for task in sorted({c.task for c in b.cells if c.preset == 'cpu_long'}, key=task_key):
        cells = {c.arm: c for c in b.cells if (c.task, c.preset) == (task, 'cpu_long') and c.g is not None}
        est, lines, mech = {}, [], []
        for arm, colour in ((HIQL, 'tab:blue'), (DREAM, 'tab:orange')):
            if arm in cells:
                steps, values = curve(b.frame, cells[arm].g.paths)
                e = est[arm] = {s: interval_of(values[:, i]) for i, s in enumerate(steps)}  # one seed: a point
                lines.append(dict(x=steps, y=[100 * e[s].point for s in steps], lo=[100 * e[s].lo for s in steps],
                                  hi=[100 * e[s].hi for s in steps], color=colour, label=f'{arm} (n={cells[arm].n})'))
                lines += [dict(hline=cells[arm].paper, color=colour, label=f'{arm}, paper (1M updates)')] * (
                    cells[arm].paper is not None)
                b.csv += [dict(kind='along_training', task=task, preset='cpu_long', arm=arm, step=str(s), n=len(values),
                               mean=num(x.point), lo=num(x.lo), hi=num(x.hi)) for s, x in e.items()]
        if DREAM in cells:
            logged = metrics_at(b.frame, cells[DREAM].g.paths, sorted(est[DREAM]), R_METRICS)
            mech = [dict(x=[s for s, v in logged if m in v], y=[v[m][0] for _, v in logged if m in v], ls=ls,
                         color='tab:orange', label=METRIC_NAMES[m]) for m, ls in zip(R_METRICS, ('-', '--', ':'))]
            mech_rows += [[task, str(s)] + metric_texts(v, R_METRICS)
                          for s, v in logged]
        received_rows += received(b, task, [c for arm, c in cells.items() if arm != HIQL])
        if len(est) == 2:
            along_rows += [[task, str(s), est[HIQL][s].text(), est[DREAM][s].text(),
                            f'{100 * (est[DREAM][s].point - est[HIQL][s].point):+.1f}']
                           for s in est[HIQL] if s in est[DREAM]]
        panels += [(f'{task} (cpu_long)', 'update', 'overall success (%)', lines),
                   ('R(s) and explore share', 'update', 'DreamHIQL, mean over seeds', mech)]
    b.figure(panels, cols=2)
    b.section('Along training', 'long_curves', along_rows, ['task', 'update', HIQL, DREAM, 'difference'])
    b.section('Mechanism along training', 'long_mechanism', mech_rows,
              ['task', 'update'] + [METRIC_NAMES[m] for m in R_METRICS])
    b.section('What the low-level policy receives', 'long_received', received_rows,
              ['task', 'setting', 'runs', 'update'] + list(RECEIVED_NAMES.values()))


def received(b, task, cells):
    """Each DreamHIQL arm's A_mix against A_exploit at its evaluation steps, over the runs that logged it."""
    rows, logging = [], set(b.frame.path[b.frame[RECEIVED[0]].notna()])  # the runs that logged the metrics
    for c in cells:
        paths = [p for p in c.g.paths if p in logging]
        logged = metrics_at(b.frame, paths, curve(b.frame, c.g.paths)[0], list(RECEIVED)) if paths else []
        for s, v in (x for x in logged if x[1]):
            rows.append([task, c.arm, f'{len(paths)} of {c.n}', str(s)]
                        + metric_texts(v, RECEIVED))
            b.csv.append(dict(kind='received', task=task, preset=c.preset, arm=c.arm, step=str(s), n=len(paths),
                              **metric_cells(v)))
    return rows


def curves_extra(b):
    """Every group's mean success along training (± std over seeds in the CSV), a panel per (task, preset)."""
    panels, rows = [], []
    for task, preset in sorted(set(zip(b.groups.task, b.groups.preset)), key=lambda k: (task_key(k[0]), k[1])):
        lines = []
        for g in b.groups[(b.groups.task == task) & (b.groups.preset == preset)].itertuples():
            steps, values = curve(b.frame, g.paths)
            m, s = values.mean(axis=0), values.std(axis=0)
            lines.append(dict(x=steps, y=100 * m, label=(g.agent + (f', {g.setting}' if g.setting else '')
                                                         + (f', low={g.low}' if g.low else ''))[:50] + f' (n={g.n})'))
            rows.append([task, preset, g.agent, g.setting or 'default', g.n,
                         f'{pct(m[-1])} ± {pct(s[-1])} at step {steps[-1]}'])
            b.csv += [dict(kind='curve', task=task, preset=preset, arm=g.agent, setting=g.setting, low=g.low,
                           ratio=g.ratio, step=st, mean=num(mi), std=num(si), n=g.n) for st, mi, si in zip(steps, m, s)]
        panels.append((f'{task} ({preset})', 'step', 'overall success (%)', lines))
    b.figure(panels, cols=4)
    b.section('Last point of each curve', 'curves_rows', rows, ['task', 'preset', 'agent', 'setting', 'n', 'final'])


def mechanism_extra(b):
    """DreamHIQL's logged metrics at the steps every seed logged closest to 1k, 10k, 25k, 50k, a section per task."""
    for g in (g for g in b.groups.itertuples() if dream(g) and g.preset == 'cpu'):
        common = common_steps(b.frame, g.paths, R_METRICS[0])
        steps = sorted({min(common, key=lambda c: (abs(c - s), c)) for s in (1000, 10000, 25000, 50000)})
        at = metrics_at(b.frame, g.paths, steps, list(METRIC_NAMES))
        b.csv += [dict(kind='mechanism', task=g.task, preset=g.preset, step=str(s), n=g.n, **metric_cells(v))
                  for s, v in at]
        b.sections.append((g.task, f'{g.n} run(s), mean ± std over runs (ddof=0):\n\n' + markdown(
            [[str(s)] + metric_texts(v, METRIC_NAMES, '.3g', '.2g', missing='-') for s, v in at],
            ['step'] + list(METRIC_NAMES.values()))))


ON_ALL, SEEDS3 = ('table1_cpu', 'table3_cpu'), (0, 1, 2)
TABLES = [
    Table('table1', 'Table 1: success rate per task and agent', ON_ALL, table1_arms,
          where(lambda g: g.agent in T1_AGENTS), lambda arms: [(TITLES['dream_hiql'], TITLES['hiql'])]),
    Table('table2', 'Table 2: warm-up ablation', ('table2_cpu', 'table1_cpu'), table2_arms,
          where(lambda g: dream(g, 'warmup_steps', low=False) and (warmup(g) != 'on' or not g.all_low)), table2_pairs,
          seeds=SEEDS3, row_name='warm-up', always_rows=('on', 'off'), paired=True),
    Table('table3', 'Table 3: decoupled values vs merged data vs D_high only', ON_ALL, table3_arms,
          where(lambda g: g.agent in T3_AGENTS), lambda arms: [(DREAM, HIQL), (DREAM, MERGED)], per_seed=True),
    Table('fig3', 'Fig. 3: DreamHIQL success vs A_plus', ('fig3_cpu', 'table1_cpu'),
          sweep_arms('a_plus', lambda g: dream(g, 'a_plus')),
          where(lambda g: dream(g, 'a_plus') and 'a_plus' in g.changed),  # each value vs HIQL, then vs the default
          lambda arms: [(a, HIQL) for a in arms if a != HIQL]
          + [(a, 'a_plus=0.5') for a in arms if a not in (HIQL, 'a_plus=0.5')],
          seeds=SEEDS3, extra=sweep_figure('A_plus')),
    Table('fig6', 'Fig. 6: DreamHIQL success vs |D_low| / |D_high|', ('fig6_cpu', 'table1_cpu'),
          sweep_arms('ratio', lambda g: dream(g, ratio=True)), where(lambda g: dream(g, ratio=True)),
          lambda arms: [(a, HIQL) for a in arms if a != HIQL], seeds=SEEDS3,
          extra=sweep_figure('|D_low| / |D_high| (--suboptimal_ratio)', 'log')),
    Table('figs45', 'Figs. 4-5: improvement of DreamHIQL over HIQL on D_high vs maze size', ON_ALL,
          lambda groups: [Arm(DREAM, dream), Arm(HIQL, hiql)], where(lambda g: g.agent == 'dream_hiql'),
          intervals=False, extra=figs45),
    Table('ablation', 'DreamHIQL mechanism ablations', ('ablation_cpu', 'table1_cpu'), ablation_arms,
          where(lambda g: dream(g, *SWITCHES) and switch_label(g)),
          lambda arms: [(a, PAPER) for a in arms if a != PAPER],
          seeds=SEEDS3, row_name='setting', extra=last_metrics),
    Table('long', 'Longer training: HIQL on D_high vs DreamHIQL and its variants', ('long_cpu_long', 'table1_cpu'),
          long_arms, lambda gs: {(t, p) for t, p in zip(gs.task, gs.preset)
                                 if t in set(gs.task[gs.preset == 'cpu_long'])},
          lambda arms: [(DREAM, HIQL)] + [(a, b) for a in arms[2:] for b in (DREAM, HIQL)], seeds=SEEDS3, per_seed=True,
          extra=long_extra, pooled=lambda arms: [a for a in arms if a in (HIQL, DREAM)]),  # variants ran one maze
    Table('curves', 'Learning curves', ON_ALL, lambda groups: [], intervals=False, grid=False, extra=curves_extra),
    Table('mechanism', "DreamHIQL's mechanism metrics along training", ('table1_cpu',), lambda groups: [],
          intervals=False, grid=False, extra=mechanism_extra),
]
NAMES = [t.name for t in TABLES]
