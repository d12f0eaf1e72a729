"""The paper's tables and figures, built from the groups of ``tools.tables``.

One builder per ``--table`` of ``tools.aggregate`` (:data:`BUILDERS`), each taking a
``tools.tables.Context`` and writing its files into ``ctx.out_dir``:

* ``table1``: tasks x agents (GCBC .. HIQL on D_high, DreamHIQL with its defaults), beside each cell
  the paper's Table 1 number and OGBench's published one, and the same table by agent (the section
  ``tools.sync_readme`` copies into README.md);
* ``table2``: DreamHIQL warm-up on / off / other lengths x D_low transitions (``--suboptimal_transitions``; all
  of D_low is Table 1's run), beside each cell the paper's Table 2;
* ``table3``: HIQL merged / HIQL on D_high only / DreamHIQL per task, beside each cell the paper's Table 3;
* ``fig3``: success vs ``a_plus``; ``fig6``: success vs ``--suboptimal_ratio`` (both with HIQL on
  D_high as the dashed reference); ``figs45``: improvement of DreamHIQL over HIQL-on-D_high vs maze
  size (free cells: medium 26, large 46, giant 86, teleport 45), one PNG per body;
* ``curves``: overall success vs step, mean +- std over seeds, one PNG per task (one panel per agent);
* ``ablation`` (beyond the paper): DreamHIQL with one mechanism switch changed (``mix``, ``novelty``,
  ``novelty_input``, ``low_actor_data``) beside its paper settings and HIQL on D_high, per task, with
  the logged R on D_high / D_low states and the explore share at the last step;
* ``long`` (beyond the paper): HIQL on D_high against DreamHIQL on the tasks with ``--preset=cpu_long`` runs
  (250k updates), at every preset the runs hold (the CPU preset's 50k cells beside them): final success with
  intervals and P(X > Y), learning curves with 95 % intervals at every evaluation and the paper's full-scale
  numbers, the difference along training, and R on D_high / D_low and the explore share along training.

The published numbers beside the cells are ``tools.reference_numbers``.
"""

import collections
import math

import numpy as np

from tools import reference_numbers as ref
from tools import stats
from tools.mechanism import final_values, shared_logs, values_at
from tools.runs import describe
from tools.tables import (ADDED_ENTRIES, BOOTSTRAP, GROUP_CSV, NO_RUNS, SHORT, cell_text, csv_num, curve,
                          curve_values,                          estimate_text, group_csv_cells, has_interval, interval_sections,
                          md_table, one_per_x, pct, pick, pyplot, rows_for, rule_caption, select, series_by_task,
                          task_sort_key, write_figure, write_outputs)

TABLES = ('table1', 'table2', 'table3', 'fig3', 'figs45', 'fig6', 'curves', 'ablation', 'long')
AGENT_TITLES = dict(gcbc='GCBC', gcivl='GCIVL', gciql='GCIQL', qrl='QRL', crl='CRL', hiql='HIQL',
                    dream_hiql='DreamHIQL (Ours)', hiql_merged='HIQL merged')
DREAM_DEFAULTS = {'agent.a_plus': 0.5, 'agent.a_minus': 0.0}
# DreamHIQL's mechanism switches at the paper's settings (a run logged before they existed has them:
# tools.tables.ADDED_ENTRIES); novelty_constant is left out, it is unused with the learned R.
DREAM_SWITCHES = {f'agent.{k}': v for k, v in ADDED_ENTRIES['dream_hiql'].items() if k != 'novelty_constant'}


def dream_default(**extra):
    return dict(DREAM_DEFAULTS, **DREAM_SWITCHES, warmup='on', suboptimal_transitions=None, suboptimal_ratio=None,
                **extra)


def ref_text(paper=None, ogbench=None):
    parts = []
    if paper is not None:
        parts.append(f'paper {paper:g}')
    if ogbench is not None:
        parts.append(f'OGBench {ogbench[0]:g} ± {ogbench[1]:g}')
    return ' · '.join(parts)


# --- Table 1 --------------------------------------------------------------------------------------
def table1(ctx):
    agents = ref.AGENTS_T1
    notes, used, md_rows, csv_rows = [], [], [], []
    columns = {agent: {} for agent in agents}
    for task, preset in rows_for(ctx.groups, agents):
        md_row, csv_row = [task, preset], [task, preset]
        for agent in agents:
            cond = dream_default() if agent == 'dream_hiql' else {}
            g = pick(ctx, notes, task, preset, agent, **cond)
            columns[agent][(task, preset)] = g
            used += [g] if g else []
            paper, ogb = ref.PAPER_TABLE1.get((task, agent)), ref.OGBENCH.get((task, agent))
            refs = ref_text(paper, ogb)
            md_row.append(cell_text(g) + (f' · {refs}' if refs else ''))
            csv_row += group_csv_cells(g) + [csv_num(paper, 1), csv_num(ogb and ogb[0], 1), csv_num(ogb and ogb[1], 1)]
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
def _warmup_order(w):
    """'on', 'off', then other warm-up lengths ('N updates') by N."""
    return (0, 0) if w == 'on' else (1, 0) if w == 'off' else (2, int(w.split()[0]))


def table2(ctx):
    cond = dict(DREAM_DEFAULTS, **DREAM_SWITCHES, suboptimal_ratio=None)
    dream = [g for g in ctx.groups if g.agent == 'dream_hiql' and g.low_transitions is not None
             and all(g.get(k) == v for k, v in cond.items())]
    # A task is in the table when it ran a D_low cut or a warm-up other than the default; its DreamHIQL run
    # on all of D_low with the default warm-up (Table 1's) is then the all-of-D_low, warm-up-on cell.
    swept = {(g.task, g.preset) for g in dream if g.get('suboptimal_transitions') is not None or g.warmup != 'on'}
    cands = [g for g in dream if (g.task, g.preset) in swept]
    notes, used, md_rows, csv_rows = [], [], [], []
    by_column = collections.defaultdict(dict)
    keys = sorted(swept, key=lambda k: (task_sort_key(k[0]), k[1]))
    columns = sorted({g.low_transitions for g in cands}
                     | {n for (t, n, _) in ref.PAPER_TABLE2 if any(t == k[0] for k in keys)})
    warmups = sorted({g.warmup for g in cands} | {'on', 'off'}, key=_warmup_order) if cands else []
    for task, preset in keys:
        for warmup in warmups:
            md_row, csv_row = [task, preset, warmup], [task, preset, warmup]
            for n in columns:
                g = pick(ctx, notes, task, preset, 'dream_hiql', warmup=warmup, low_transitions=n, **cond)
                by_column[(n, warmup)][(task, preset)] = g
                used += [g] if g else []
                paper = ref.PAPER_TABLE2.get((task, n, warmup))
                md_row.append(cell_text(g) + (f' · {ref_text(paper)}' if paper is not None else ''))
                csv_row += group_csv_cells(g) + [csv_num(paper, 1)]
            if any(by_column[(n, warmup)].get((task, preset)) for n in columns) or warmup in ('on', 'off'):
                md_rows.append(md_row)
                csv_rows.append(csv_row)
    header = ['task', 'preset', 'warm-up'] + [f'{n / 1e5:g} x 100k' for n in columns]
    csv_header = ['task', 'preset', 'warmup'] + [f'{n}_{c}' for n in columns for c in GROUP_CSV + ('paper',)]
    caption = (rule_caption(used) + ' DreamHIQL (a_plus 0.5) with warm-up (on: the default, one pass over D_high; '
               '"N updates": a warm-up of that length) and without (warmup_steps=0), by the number of D_low '
               'transitions (--suboptimal_transitions, whole episodes; the last column without a cut is all of '
               'D_low, Table 1\'s DreamHIQL runs). Beside each cell: the paper\'s Table 2 (antmaze-teleport, 8 runs).')
    label = lambda n, w: f'warm-up {w}, {n / 1e5:g} x 100k'  # noqa: E731
    titled = [(label(n, w), by_column[(n, w)]) for n in columns for w in warmups
              if any(by_column[(n, w)].values())]
    have = {t for t, _ in titled}
    # warm-up on vs off (the paper's question), and each other length vs the default one and vs none
    pairs = [(label(n, 'on'), label(n, 'off')) for n in columns] + [
        (label(n, w), label(n, base)) for n in columns for w in warmups if w not in ('on', 'off')
        for base in ('on', 'off')]
    pairs = [(x, y) for x, y in pairs if x in have and y in have]
    extra = interval_sections(ctx, 'table2', titled, pairs, paired=True)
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
    for task, preset in rows_for(ctx.groups, [a for a, _, _ in T3_COLUMNS]):
        md_row, csv_row = [task, preset], [task, preset]
        for agent, _, cond in T3_COLUMNS:
            g = pick(ctx, notes, task, preset, agent, **cond)
            columns[agent][(task, preset)] = g
            used += [g] if g else []
            paper = ref.PAPER_TABLE3.get((task, agent))
            md_row.append(cell_text(g) + (f' · {ref_text(paper)}' if paper is not None else ''))
            csv_row += group_csv_cells(g) + [csv_num(paper, 1)]
        md_rows.append(md_row)
        csv_rows.append(csv_row)
    header = ['task', 'preset'] + [title for _, title, _ in T3_COLUMNS]
    csv_header = ['task', 'preset'] + [f'{a}_{c}' for a, _, _ in T3_COLUMNS for c in GROUP_CSV + ('paper',)]
    caption = (rule_caption(used) + ' All three use the same D_high; "merged" and DreamHIQL use all of D_low '
               '(the paper: 1M + 1M transitions). Beside each cell: the paper\'s Table 3.')
    names = dict(hiql_merged='HIQL merged', hiql='HIQL on D_high', dream_hiql='DreamHIQL')
    titled = [(names[a], columns[a]) for a, _, _ in T3_COLUMNS]
    comparisons = [('DreamHIQL', 'HIQL on D_high'), ('DreamHIQL', 'HIQL merged')]
    extra = interval_sections(ctx, 'table3', titled, comparisons, per_seed=True)
    write_outputs(ctx, 'table3', 'Table 3: decoupled values vs merged data vs D_high only', caption, header,
                  md_rows, csv_header, csv_rows, used, notes, sections=extra)


# --- mechanism ablations (beyond the paper) ----------------------------------------------------------
ABLATION_METRICS = (('training/novelty/r_high', 'R on D_high'), ('training/novelty/r_low', 'R on D_low'),
                    ('training/low_actor/explore_share', 'explore share'))


def switch_label(g):
    """The switches a DreamHIQL group sets away from the paper's, e.g. 'novelty=constant (R = 0.185)'."""
    parts = []
    for key, default in DREAM_SWITCHES.items():
        value = g.get(key)
        if value != default:
            extra = f" (R = {g.get('agent.novelty_constant'):g})" if key == 'agent.novelty' else ''
            parts.append(f"{key.removeprefix('agent.')}={value}{extra}")
    return ', '.join(parts) or 'the paper (mix=value, novelty=learned on the state, low actor on D_high)'


def final_metrics(group):
    """{column: (mean, std)} of :data:`ABLATION_METRICS` over the group's runs at their last common logged step
    (``train.csv``); {} when a run has no such log (HIQL, or logs without train.csv)."""
    try:
        _, values = final_values([r.path for r in group.runs], [c for c, _ in ABLATION_METRICS])
    except SystemExit:  # tools.mechanism's input errors: no train.csv, no DreamHIQL metrics, no shared step
        return {}
    return {c: (float(np.mean(v)), float(np.std(v))) for c, v in values.items() if v}


def ablation(ctx):
    cond = dict(DREAM_DEFAULTS, warmup='on', suboptimal_transitions=None, suboptimal_ratio=None)
    dream = [g for g in ctx.groups if g.agent == 'dream_hiql' and all(g.get(k) == v for k, v in cond.items())]
    varied = lambda g: any(g.get(k) != v for k, v in DREAM_SWITCHES.items())  # noqa: E731
    keys = sorted({(g.task, g.preset) for g in dream if varied(g)}, key=lambda k: (task_sort_key(k[0]), k[1]))
    notes, used, md_rows, csv_rows = [], [], [], []
    columns = collections.defaultdict(dict)
    paper_label, hiql_label = 'DreamHIQL (the paper)', 'HIQL on D_high'
    for task, preset in keys:
        base = pick(ctx, notes, task, preset, 'hiql', **ALL_OF_D_LOW)
        ours = pick(ctx, notes, task, preset, 'dream_hiql', **dream_default())
        variants = sorted((g for g in dream if (g.task, g.preset) == (task, preset) and varied(g)), key=switch_label)
        for label, g in [(hiql_label, base), (paper_label, ours)] + [(switch_label(g), g) for g in variants]:
            columns[label][(task, preset)] = g
            used += [g] if g else []
            metrics = final_metrics(g) if g else {}
            diff = '' if g is None or ours is None or g is ours else f'{100 * (g.mean - ours.mean):+.1f}'
            md_rows.append([task, preset, label, cell_text(g), diff or '—']
                           + [f'{metrics[c][0]:.3g} ± {metrics[c][1]:.2g}' if c in metrics else '—'
                              for c, _ in ABLATION_METRICS])
            csv_rows.append([task, preset, label, *group_csv_cells(g), csv_num(g.mean - ours.mean) if diff else '']
                            + [f'{x:.6g}' if c in metrics else '' for c, _ in ABLATION_METRICS
                               for x in metrics.get(c, (0, 0))])
    header = ['task', 'preset', 'setting', 'success (%)', 'vs DreamHIQL (points)'] + [
        f'{name} (last step)' for _, name in ABLATION_METRICS]
    csv_header = ['task', 'preset', 'setting', *GROUP_CSV, 'difference_vs_dream_hiql'] + [
        f'{c.rsplit("/", 1)[1]}_{s}' for c, _ in ABLATION_METRICS for s in ('mean', 'std')]
    caption = (rule_caption(used) + ' DreamHIQL with one mechanism switch of agents/dream_hiql.py changed (a_plus 0.5, '
               'warm-up on, all of D_low), beside DreamHIQL with the paper\'s settings and HIQL on D_high. '
               'mix=advantage: (1 - R(s_t)) A_exploit + R(s_t) A_explore, no cross term; novelty=constant: R(s) = '
               'the shown constant in the mix (the network still trains, and its R is what the R columns show); '
               'novelty_input=xy: R reads only the maze position; low_actor_data=both: the low-level policy also '
               'trains on D_low transitions. R and explore share: mean ± std over seeds (ddof=0) of the logged '
               'metrics (tools.mechanism) at the last step every seed logged; explore share: the part of the '
               'low-level advantage that comes from V_explore\'s terms.')
    titled = list(columns.items())
    comparisons = [(label, paper_label) for label in columns if label != paper_label]
    extra = interval_sections(ctx, 'ablation', titled, comparisons) if keys else []
    write_outputs(ctx, 'ablation', 'DreamHIQL mechanism ablations', caption, header, md_rows, csv_header, csv_rows,
                  used, notes, sections=extra)


# --- figures --------------------------------------------------------------------------------------
def _sweep_figure(ctx, name, title, key, xlabel, groups, caption, logx=False, baseline=None, reference=None):
    """Success vs the signature ``key`` (Figs. 3 and 6): one line per (task, preset), bars the 95 % interval,
    ``baseline(task, preset)`` (a group or None) dashed; its table, CSV and interval sections. ``reference``:
    an x (the agent's default) that every other x is also compared against."""
    series = series_by_task(groups, key)
    md_rows, csv_rows, images = [], [], []
    for (task, preset), points in series.items():
        for x, g in points:
            md_rows.append([task, preset, describe(x), cell_text(g)])
            csv_rows.append([task, preset, x] + group_csv_cells(g))
    if series:
        plt = pyplot()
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
    by_x = collections.defaultdict(dict)
    for (task, preset), points in series.items():
        for x, g in points:
            by_x[x][(task, preset)] = g
    # in increasing x, so a value only one task ran (0.25 beside 0.2, 0.3) sits in its place, not last
    label_of = {x: f'{SHORT.get(key, key.removeprefix("agent."))}={describe(x)}' for x in by_x}
    columns = {label_of[x]: cells for x, cells in sorted(by_x.items())}
    comparisons = []
    if baseline is not None:
        base = {k: baseline(*k) for k in series}
        if any(b is not None for b in base.values()):
            columns['HIQL on D_high'] = base
            comparisons = [(label, 'HIQL on D_high') for label in columns if label != 'HIQL on D_high']
    if reference in label_of:
        # after the baseline's, so adding these leaves every earlier estimate's digits as they were
        comparisons += [(label_of[x], label_of[reference]) for x in sorted(by_x) if x != reference]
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
    cond = dict(DREAM_SWITCHES, warmup='on', suboptimal_transitions=None, suboptimal_ratio=None)
    groups = [g for g in ctx.groups if g.agent == 'dream_hiql' and g.get('agent.a_minus') == 0.0
              and all(g.get(k) == v for k, v in cond.items())]
    groups = one_per_x(groups, 'agent.a_plus')
    # Table 1's DreamHIQL runs are A_plus = 0.5 on every task; only tasks where other values ran are a sweep.
    swept = {(g.task, g.preset) for g in groups if g.get('agent.a_plus') != DREAM_DEFAULTS['agent.a_plus']}
    groups = [g for g in groups if (g.task, g.preset) in swept]
    _sweep_figure(ctx, 'fig3', 'Fig. 3: DreamHIQL success vs A_plus', 'agent.a_plus', 'A_plus', groups,
                  'DreamHIQL with warm-up and all of D_low, A_minus = 0; dashed: HIQL on D_high only. Only tasks '
                  'where an A_plus other than 0.5 ran are shown. The paper prints no numbers for Fig. 3 '
                  '(its text: success first rises then falls as A_plus goes 0.1 -> 1.0; 0.5 is robust). '
                  'Each A_plus is compared with HIQL on D_high and with the default A_plus 0.5.',
                  baseline=_hiql_on_d_high(ctx), reference=DREAM_DEFAULTS['agent.a_plus'])


def fig6(ctx):
    cond = dict(DREAM_DEFAULTS, **DREAM_SWITCHES, warmup='on', suboptimal_transitions=None)
    groups = [g for g in ctx.groups if g.agent == 'dream_hiql' and g.get('suboptimal_ratio') is not None
              and all(g.get(k) == v for k, v in cond.items())]
    groups = one_per_x(groups, 'suboptimal_ratio')
    _sweep_figure(ctx, 'fig6', 'Fig. 6: DreamHIQL success vs |D_low| / |D_high|', 'suboptimal_ratio',
                  '|D_low| / |D_high| (--suboptimal_ratio)', groups,
                  'DreamHIQL (a_plus 0.5, warm-up on) with D_low cut to ratio x |D_high| transitions (whole '
                  'episodes); dashed: HIQL on D_high only. The paper prints no numbers for Fig. 6.',
                  logx=True, baseline=_hiql_on_d_high(ctx))


def improvement(ctx, task, preset, notes):
    ours = pick(ctx, notes, task, preset, 'dream_hiql', **dream_default())
    base = pick(ctx, notes, task, preset, 'hiql', suboptimal_transitions=None, suboptimal_ratio=None)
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
        csv_rows.append([task, preset, ref.FREE_CELLS[maze], csv_num(diff), csv_num(sd), ours.n, base.n,
                         csv_num(paper, 1)])
    if by_body:
        plt = pyplot()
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


def curves(ctx):
    md_rows, csv_rows, images = [], [], []
    by_task = collections.defaultdict(list)
    for g in ctx.groups:
        by_task[(g.task, g.preset)].append(g)
    plt = pyplot() if by_task else None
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
                    csv_rows.append([task, preset, agent, g.label, st, csv_num(mi), csv_num(si), g.n])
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


# --- longer training (beyond the paper) --------------------------------------------------------------
LONG_COLUMNS = (('hiql', 'HIQL on D_high', ALL_OF_D_LOW), ('dream_hiql', 'DreamHIQL', dream_default()))
LONG_PRESET = 'cpu_long'


def success_along_training(group):
    """[(step, Estimate of the mean overall success, in [0, 1])] at every step all of the group's seeds evaluated at."""
    steps, values = curve_values(group)
    out = []
    for step, at_step in zip(steps, values.T):
        est = (stats.interval(at_step, 'mean', **BOOTSTRAP) if has_interval(len(at_step))
               else stats.Estimate(float(at_step[0]), float(at_step[0]), float(at_step[0])))
        out.append((int(step), est))
    return out


def mechanism_along_training(group, steps):
    """{step: {column: (mean, std)}} of :data:`ABLATION_METRICS` at the given steps (those every run logged); {}
    when a run has no such log, as :func:`final_metrics`."""
    try:
        logs, common = shared_logs([r.path for r in group.runs])
    except SystemExit:  # tools.mechanism's input errors: no train.csv, no shared step
        return {}
    return {s: {c: (float(np.mean(v)), float(np.std(v))) for c, _ in ABLATION_METRICS
                for v in [values_at(logs, s, c)] if v} for s in steps if s in common}


def long(ctx):
    tasks = sorted({g.task for g in ctx.groups if g.preset == LONG_PRESET}, key=task_sort_key)
    notes, used, md_rows, csv_rows, images, curve_md, mech_md = [], [], [], [], [], [], []
    columns = {agent: {} for agent, _, _ in LONG_COLUMNS}
    plt = pyplot() if tasks else None
    for task, preset in [k for k in rows_for(ctx.groups, [a for a, _, _ in LONG_COLUMNS]) if k[0] in tasks]:
        cells = [(agent, title, pick(ctx, notes, task, preset, agent, **cond)) for agent, title, cond in LONG_COLUMNS]
        md_rows.append([task, preset] + [cell_text(g) + (f' · {ref_text(ref.PAPER_TABLE3[(task, a)])}'
                                                         if (task, a) in ref.PAPER_TABLE3 else '')
                                         for a, _, g in cells])
        for agent, _, g in cells:
            columns[agent][(task, preset)] = g
            used += [g] if g else []
        if preset != LONG_PRESET:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
        curves_of = {}
        for (agent, title, g), color in zip(cells, ('tab:blue', 'tab:orange')):
            if g is None:
                continue
            curves_of[agent] = dict(success_along_training(g))
            steps = sorted(curves_of[agent])
            axes[0].plot(steps, [100 * curves_of[agent][s].point for s in steps], color=color, label=f'{title} (n={g.n})')
            axes[0].fill_between(steps, [100 * curves_of[agent][s].lo for s in steps],
                                 [100 * curves_of[agent][s].hi for s in steps], color=color, alpha=0.2)
            if (task, agent) in ref.PAPER_TABLE3:
                axes[0].axhline(ref.PAPER_TABLE3[(task, agent)], color=color, ls='--', lw=1,
                                label=f'{title}, paper (1M updates)')
            csv_rows += [[task, preset, agent, s, csv_num(e.point), csv_num(e.lo), csv_num(e.hi), g.n]
                         for s, e in sorted(curves_of[agent].items())]
            if agent == 'dream_hiql':
                mech = mechanism_along_training(g, steps)
                for (column, label), ls in zip(ABLATION_METRICS, ('-', '--', ':')):
                    xs = [s for s in steps if column in mech.get(s, {})]
                    axes[1].plot(xs, [mech[s][column][0] for s in xs], color='tab:orange', ls=ls, label=label)
                mech_md += [[task, str(s)] + [f'{mech[s][c][0]:.3f} ± {mech[s][c][1]:.3f}' if c in mech[s] else '—'
                                              for c, _ in ABLATION_METRICS] for s in sorted(mech)]
        shared = sorted(set.intersection(*(set(c) for c in curves_of.values()))) if len(curves_of) == 2 else []
        ns = {agent: g.n for agent, _, g in cells if g is not None}
        curve_md += [[task, str(s)] + [estimate_text(curves_of[a][s], ns[a]) for a, _, _ in LONG_COLUMNS]
                     + [f'{100 * (curves_of["dream_hiql"][s].point - curves_of["hiql"][s].point):+.1f}'] for s in shared]
        axes[0].set(xlabel='update', ylabel='overall success (%)', title=f'{task} ({preset})')
        axes[0].legend(fontsize=6)
        axes[1].set(xlabel='update', ylabel='DreamHIQL, mean over seeds', ylim=(0, 1), title='R(s) and explore share')
        axes[1].legend(fontsize=6)
        images.append(write_figure(ctx, fig, f'long_{task}.png', dpi=100))
    titled = [(title, columns[agent]) for agent, title, _ in LONG_COLUMNS]
    sections = interval_sections(ctx, 'long', titled, [('DreamHIQL', 'HIQL on D_high')], per_seed=True)
    if curve_md:
        sections.append(('Along training', 'Mean overall success [95 % bootstrap interval] over the seeds at each '
                         'evaluation of the cpu_long runs, and DreamHIQL minus HIQL on D_high (points).\n\n' + md_table(
                             ['task', 'update', 'HIQL on D_high', 'DreamHIQL', 'difference'], curve_md)))
    if mech_md:
        sections.append(('Mechanism along training', 'DreamHIQL\'s logged R(s) on D_high and D_low states and the '
                         'share of the low-level advantage from V_explore, mean ± std (ddof=0) over seeds, at the '
                         'evaluation steps.\n\n' + md_table(['task', 'update'] + [label for _, label in ABLATION_METRICS],
                                                             mech_md)))
    caption = (rule_caption(used) + f' Tasks with --preset={LONG_PRESET} runs (the CPU preset\'s batch and networks, '
               '250k updates), each beside its runs at the other presets given (e.g. the CPU preset\'s 50k). Beside '
               'each cell: the paper\'s Table 3 (1M updates, batch 1024, 3x512 networks). Figures: success along '
               'training with 95 % intervals and the paper\'s numbers (dashed); DreamHIQL\'s R(s) and explore share.')
    write_outputs(ctx, 'long', 'Longer training: HIQL on D_high vs DreamHIQL', caption,
                  ['task', 'preset'] + [title for _, title, _ in LONG_COLUMNS], md_rows,
                  ['task', 'preset', 'agent', 'step', 'mean', 'ci_lo', 'ci_hi', 'n'], csv_rows, used, notes,
                  images, sections)


BUILDERS = dict(table1=table1, table2=table2, table3=table3, fig3=fig3, figs45=figs45, fig6=fig6, curves=curves,
                ablation=ablation, long=long)
