"""One renderer for every declared table (``tools.tables``): cells, intervals, comparisons, Markdown, CSV, figures.

A table's arms pick one group of seeds (``tools.frame.group_runs``) per (task, preset[, row]); from those cells come
the grid (pandas' ``to_markdown``), the per-seed cells, the mean and IQM over each suite's tasks, P(X > Y) with its
interval, exact Mann-Whitney p and seeds to detect, and seed-by-seed differences. ``<name>.md`` shows them;
``<name>.csv`` holds every number as a tidy row (``kind``: cell, suite, improvement, paired, or a table's own).
"""

import collections
import dataclasses
import io
import math
import os

import numpy as np
import pandas as pd

from tools import stats
from tools.frame import MECHANISM, RECEIVED
from tools.runs import REPO_ROOT, read_train_log
from utils.files import save_figure, write_text_atomic

TASK_ORDER = [f'{b}maze-{m}-navigate-v0' for b in ('point', 'ant', 'humanoid') for m in ('medium', 'large', 'giant',
                                                                                         'teleport')]
BOOTSTRAP = dict(reps=stats.REPS, seed=0)  # every interval's resamples and seed (--reps, --bootstrap_seed)
METRIC_NAMES = dict(zip(MECHANISM, ('R on D_high', 'R on D_low', 'explore share', 'mean advantage, V_exploit',
                                    'mean advantage, V_mix', 'mean V_exploit', 'mean V_explore', 'in warm-up')))
RECEIVED_NAMES = dict(zip(RECEIVED, ('corr(A_mix, A_exploit)', 'sign differs', "cross term's variance share")))
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'captions.txt')) as _f:  # [name], a paragraph
    CAPTIONS = {b[0][1:-1]: ' '.join(x for x in b[1:] if x) for b in (p.split('\n') for p in _f.read().split('\n\n'))
                if b[0].startswith('[')}


def task_key(task):
    return (TASK_ORDER.index(task), task) if task in TASK_ORDER else (len(TASK_ORDER), task)


def pct(x):
    return f'{100 * x:.1f}'


def num(x, scale=100.0):
    """A CSV number: scaled (to %, by default), six significant digits; '' for None."""
    return '' if x is None or (isinstance(x, float) and math.isnan(x)) else f'{scale * x:.6g}'


def ci(est, n, name='mean', scale=100.0):
    """CSV cells of an estimate: its point, and its bounds (lo, hi; iqm_lo, ...) from two seeds up."""
    pre = '' if name in ('mean', 'point') else f'{name}_'
    return {name: num(est.point, scale), f'{pre}lo': num(est.lo, scale) if n > 1 else '',
            f'{pre}hi': num(est.hi, scale) if n > 1 else ''}


def estimate_text(est, n):
    """``57.1 [54.0, 59.6]``; from one seed (no interval) just ``50.0``."""
    return est.text() if n >= 2 else pct(est.point)


def improvement_text(est, n):
    if n < 2:
        return f'{est.point:.2f} (one seed in an arm: no interval, no verdict)'
    verdict = 'no detectable difference' if est.covers(0.5) else ('better' if est.lo > 0.5 else 'worse')
    return f'{est.point:.2f} [{est.lo:.2f}, {est.hi:.2f}] ({verdict})'


def markdown(rows, header):
    if not rows:
        return '(no finished runs for this table)'
    return pd.DataFrame(rows, columns=header).to_markdown(index=False, disable_numparse=True)


_CACHE = {}


def interval_of(scores, metric='mean'):
    """An interval, computed once per (scores, metric, bootstrap) across every table of a build."""
    key = (tuple(np.asarray(scores).ravel()), np.shape(scores), metric, BOOTSTRAP['reps'], BOOTSTRAP['seed'])
    if key not in _CACHE:
        _CACHE[key] = stats.interval(scores, metric, **BOOTSTRAP)
    return _CACHE[key]


@dataclasses.dataclass
class Cell:
    """One arm's group of seeds (a row of group_runs, or None) at one (task, preset, row)."""
    task: str
    preset: str
    row: str
    arm: str
    col: str
    g: object
    paper: float = None
    ogbench: tuple = None
    n = property(lambda self: self.g.n if self.g is not None else 0)
    by_seed = property(lambda self: dict(zip(self.g.seeds, self.g.scores)))
    interval = property(lambda self: interval_of(self.g.scores))
    suite = property(lambda self: (self.preset, self.task.split('-')[0]))

    def text(self):
        refs = ([] if self.paper is None else [f'paper {self.paper:g}']) + (
            [f'OGBench {self.ogbench[0]:g} ± {self.ogbench[1]:g}'] if self.ogbench else [])
        return ' · '.join(['—' if self.g is None else f'{estimate_text(self.interval, self.n)} (n={self.n})'] + refs)


def matrix(cells):
    """(runs x tasks scores over the seeds every cell has, those seeds); (None, []) when they share none."""
    common = sorted(set.intersection(*(set(c.by_seed) for c in cells))) if cells else []
    return (np.array([[c.by_seed[s] for c in cells] for s in common]), common) if common else (None, [])


class Build:
    """One table being built from its declaration: its cells, notes, sections and CSV rows, then its files."""

    def __init__(self, decl, groups, frame, out_dir, command):
        self.decl, self.groups, self.frame, self.out_dir, self.command = decl, groups, frame, out_dir, command
        self.notes, self.sections, self.images, self.csv = [], [], [], []
        self.rows = list(groups.itertuples())  # read once: every cell picks from them
        keys = decl.keys(groups) if decl.keys else set(zip(groups.task, groups.preset))
        cells = [Cell(t, p, a.row, a.label, a.col, self.pick(t, p, a), a.paper and a.paper(t),
                      a.ogbench and a.ogbench(t)) for t, p in sorted(keys, key=lambda k: (task_key(k[0]), k[1]))
                 for a in decl.arms(groups)]
        keep = {(c.task, c.preset, c.row) for c in cells if c.g is not None or c.row in decl.always_rows}
        self.cells = [c for c in cells if (c.task, c.preset, c.row) in keep]
        self.cols = {}  # {arm: {(task, preset): Cell}} of the arms with a group, in declaration order
        for c in (c for c in self.cells if c.g is not None):
            self.cols.setdefault(c.arm, {})[(c.task, c.preset)] = c

    def pick(self, task, preset, arm):
        """Of the groups the arm accepts, the one with most seeds (a note when several)."""
        found = sorted((g for g in self.rows if (g.task, g.preset) == (task, preset) and arm.find(g)),
                       key=lambda g: -g.n)
        if len(found) > 1:
            self.notes.append(f'{task} ({preset}) {arm.label}: {len(found)} settings match; showing '
                              f'"{found[0].setting or "default"}" (most seeds), not: '
                              + '; '.join(f'"{g.setting or "default"}"' for g in found[1:]) + '.')
        return found[0] if found else None

    def grid(self):
        rows, cols = {}, list(dict.fromkeys(c.col for c in self.cells))
        for c in self.cells:
            rows.setdefault((c.task, c.preset, c.row), {})[c.col] = c.text()
            iqm = interval_of(c.g.scores, 'iqm') if c.n >= 4 else c.interval if c.g is not None else None
            self.csv.append(dict(kind='cell', task=c.task, preset=c.preset, row=c.row, arm=c.arm, n=c.n, **(dict(
                seeds=' '.join(map(str, c.g.seeds)), std=num(c.g.std), **ci(c.interval, c.n), **ci(iqm, c.n, 'iqm'))
                if c.g is not None else {}), paper=num(c.paper, 1), ogbench=num(c.ogbench and c.ogbench[0], 1),
                ogbench_std=num(c.ogbench and c.ogbench[1], 1)))
        extra = [self.decl.row_name] if self.decl.row_name else []
        return markdown([[t, p] + ([r] if extra else []) + [v.get(c, '—') for c in cols]
                         for (t, p, r), v in rows.items()], ['task', 'preset'] + extra + cols)

    def suite_rows(self):
        """Mean and IQM of each arm over the tasks of a suite that every arm in it has, at their common seeds (the
        declaration's ``pooled`` arms only, when it names them)."""
        rows, pooled = [], self.decl.pooled(list(self.cols)) if self.decl.pooled else list(self.cols)
        for suite in sorted({c.suite for c in self.cells if c.g is not None}):
            arms = [a for a in pooled if any(c.suite == suite for c in self.cols[a].values())]
            keys = sorted(set.intersection(*({k for k, c in self.cols[a].items() if c.suite == suite} for a in arms)),
                          key=lambda k: task_key(k[0]))
            for a in arms:
                m, seeds = matrix([self.cols[a][k] for k in keys])
                if m is not None:
                    mean, iqm = interval_of(m), interval_of(m, 'iqm')
                    rows.append([a, suite[1], suite[0], len(keys), ','.join(map(str, seeds)),
                                 estimate_text(mean, len(seeds)), estimate_text(iqm, len(seeds))])
                    self.csv.append(dict(kind='suite', task=f'{len(keys)} {suite[1]} tasks', preset=suite[0], arm=a,
                                         seeds=' '.join(map(str, seeds)), n=len(seeds), **ci(mean, len(seeds)),
                                         **ci(iqm, len(seeds), 'iqm')))
        self.section('Interval estimates over tasks', 'aggregate', rows, ['column', 'suite', 'preset', 'tasks', 'seeds',
                                                                         'mean [95 % CI]', 'IQM [95 % CI]'])

    def improvements(self, pairs):
        """P(X > Y) per task (its exact p and seeds to detect), then over each suite's tasks both arms have with two
        seeds; returns the per-task estimates."""
        rows, per_task = [], {}
        for x, y in pairs:
            both = sorted(((k, cx, self.cols[y][k]) for k, cx in self.cols[x].items() if k in self.cols[y]),
                          key=lambda b: (task_key(b[0][0]), b[0][1]))
            for (task, preset), cx, cy in both:
                sx, sy = cx.g.scores, cy.g.scores
                per_task[(x, y, task, preset)] = est = stats.improvement(sx, sy, **BOOTSTRAP)
                self.improvement_row(rows, x, y, f'{task} ({preset})', task, preset, sx, sy, est, stats.exact_p(sx, sy),
                                     stats.seeds_to_detect(sx, sy))
            for suite in sorted({cx.suite for _, cx, _ in both}):
                chosen = [(cx, cy) for _, cx, cy in both if cx.suite == suite and min(cx.n, cy.n) >= 2]
                (mx, _), (my, _) = matrix([p[0] for p in chosen]), matrix([p[1] for p in chosen])
                if len(chosen) >= 2 and mx is not None and my is not None:
                    self.improvement_row(rows, x, y, f'all {len(chosen)} {suite[1]} tasks ({suite[0]})',
                                         f'{len(chosen)} {suite[1]} tasks', suite[0], mx, my,
                                         stats.improvement(mx, my, **BOOTSTRAP))
        self.section('Probability of improvement', 'improvement', rows, [
            'comparison', 'task', 'n (X, Y)', 'mean difference (points)', 'P(X > Y) [95 % CI]', 'exact Mann-Whitney p',
            'seeds per arm to detect'])
        return per_task

    def improvement_row(self, rows, x, y, where, task, preset, sx, sy, est, p=None, need=None):
        n, diff = min(len(sx), len(sy)), float(np.mean(sx) - np.mean(sy))
        rows.append([f'{x} vs {y}', where, f'{len(sx)}, {len(sy)}', f'{100 * diff:+.1f}', improvement_text(est, n),
                     '—' if p is None else f'{p:.2f}',
                     {None: '—', math.inf: 'never (equal means)'}.get(need, str(need))])
        self.csv.append(dict(kind='improvement', task=task, preset=preset, arm=x, versus=y, n=len(sx), n_versus=len(sy),
                             mean=num(diff), **ci(est, n, 'point', 1), p=num(p, 1),
                             seeds_to_detect='' if need is None else need))

    def per_seed(self, pairs, per_task):
        keys = sorted({k for cells in self.cols.values() for k in cells}, key=lambda k: (task_key(k[0]), k[1]))
        rows = [list(k) + ['—' if c is None else f'{estimate_text(c.interval, c.n)} (' + ', '.join(
            pct(v) for _, v in sorted(c.by_seed.items())) + ')' for c in (cells.get(k) for cells in self.cols.values())]
            + [improvement_text(per_task[(x, y, *k)], min(self.cols[x][k].n, self.cols[y][k].n))
               if (x, y, *k) in per_task else '—' for x, y in pairs] for k in keys]
        self.section('Per seed', 'per_seed', rows,
                     ['task', 'preset', *self.cols] + [f'{x} vs {y}: P(X > Y)' for x, y in pairs])
        self.sections[:0] = [self.sections.pop()] if rows else []  # first among the sections

    def paired(self, pairs):
        """X - Y seed by seed: its t and bootstrap intervals, the evaluation noise of a difference and the networks
        both runs of every seed trained the same (every logged column equal to the last digit)."""
        rows = []
        for x, y in pairs:
            for (task, preset), cx in sorted(self.cols[x].items(), key=lambda kv: (task_key(kv[0][0]), kv[0][1])):
                cy = self.cols[y].get((task, preset))
                seeds = sorted(set(cx.by_seed) & set(cy.by_seed)) if cy else []
                if len(seeds) < 2:
                    continue
                diffs = np.array([cx.by_seed[s] - cy.by_seed[s] for s in seeds])
                t_est, boot = stats.t_interval(diffs), interval_of(diffs)
                runs = [[dict(zip(c.g.seeds, zip(c.g.ses, c.g.paths)))[s] for c in (cx, cy)] for s in seeds]
                ses = [se for pair in runs for se, _ in pair]
                noise = None if None in ses else math.sqrt(sum(se * se for se in ses) / len(seeds))
                shared = set.intersection(*(same_networks(a[1], b[1]) for a, b in runs))
                verdict = ('equal differences: no spread, no verdict' if t_est.lo == t_est.hi else
                           'no detectable difference' if t_est.covers(0) else 'X higher' if t_est.lo > 0 else 'X lower')
                rows.append([f'{x} vs {y}', f'{task} ({preset})', ','.join(map(str, seeds)),
                             ', '.join(f'{100 * d:+.1f}' for d in diffs), f'{t_est.text()} ({verdict})', boot.text(),
                             '—' if noise is None else pct(noise), ', '.join(sorted(shared)) or 'none'])
                self.csv += [dict(kind=kind, task=task, preset=preset, arm=x, versus=y, seeds=' '.join(map(str, seeds)),
                                  n=len(seeds), **ci(est, len(seeds)), noise=num(noise))
                             for kind, est in (('paired_t', t_est), ('paired_bootstrap', boot))]
        self.section('Paired by seed', 'paired', rows, [
            'comparison', 'task', 'seeds', 'X - Y per seed (points)', 'mean difference [95 % t interval]',
            '[95 % bootstrap]', 'evaluation noise of a difference (points, 1 s.e.)', 'identical networks'])

    def section(self, heading, caption, rows, header):
        if rows:
            self.sections.append((heading, CAPTIONS[caption].format(reps=BOOTSTRAP['reps'], name=self.decl.name)
                                  + '\n\n' + markdown(rows, header)))

    def figure(self, panels, cols=None, xscale='linear'):
        """``<name>.png``: a panel per (title, xlabel, ylabel, lines); a line is a dict of x, y (%), a label and
        optionally err or lo/hi (a band), ls, marker, color, or hline (a dashed reference at that y)."""
        cols = cols or max(len(panels), 1)
        rows = math.ceil(len(panels) / cols) or 1
        fig, axes = pyplot().subplots(rows, cols, squeeze=False, figsize=(4.8 * cols, 3.6 * rows))
        for ax, (title, xlabel, ylabel, lines) in zip(axes.flat, panels):
            for ln in lines:
                if 'hline' in ln:
                    ax.axhline(ln['hline'], ls='--', lw=1, color=ln.get('color'), label=ln['label'])
                    continue
                drawn = ax.errorbar(ln['x'], ln['y'], yerr=ln.get('err'), ls=ln.get('ls', '-'), marker=ln.get('marker'),
                                    capsize=3, lw=1, color=ln.get('color'), label=ln['label'])
                if 'lo' in ln:
                    ax.fill_between(ln['x'], ln['lo'], ln['hi'], alpha=0.2, color=drawn[0].get_color())
            ax.set(title=title, xlabel=xlabel, ylabel=ylabel, xscale=xscale)
            ax.legend(fontsize=6)
        fig.tight_layout()
        save_figure(fig, os.path.join(self.out_dir, f'{self.decl.name}.png'), dpi=100)
        pyplot().close(fig)
        self.images.append(f'{self.decl.name}.png')

    def write(self):
        d, used = self.decl, [c.g for c in self.cells if c.g is not None]
        grid, pairs = self.grid(), [p for p in d.comparisons(list(self.cols)) if set(p) <= set(self.cols)]
        if d.intervals:
            self.suite_rows()
            per_task = self.improvements(pairs)
            d.per_seed and self.per_seed(pairs, per_task)
            d.paired and self.paired(pairs)
        d.extra and d.extra(self)
        rules = collections.Counter(r for g in used for r in g.rules)
        caption = (CAPTIONS['rule'].format(last3=rules['last3'], final=rules['final'], reps=BOOTSTRAP['reps']) + ' '
                   + CAPTIONS[d.name].format(preset='cpu_long'))
        notes = self.notes + [f'{p}: same seed and setting as a run already in the group; left out.'
                              for g in used for p in g.dropped]
        bad = self.frame[self.frame.status != 'finished'].drop_duplicates('path')
        unfinished = markdown([[r.path, r.status, r.task, r.agent, r.seed, r.reason] for r in bad.itertuples()], [
            'run directory', 'status', 'task', 'agent', 'seed', 'reason']) if len(bad) else \
            'None: every run under the given roots finished.'
        parts = [f'# {d.title}', f'Command: `{self.command}`', caption, *[f'![{p}]({p})' for p in self.images],
                 grid if d.grid else '', *[f'## {h}\n\n{body}' for h, body in self.sections],
                 '## Notes\n\n' + '\n'.join(f'* {n}' for n in notes) if notes else '',
                 f'## Unfinished or missing runs\n\n{unfinished}']
        write_text_atomic(os.path.join(self.out_dir, f'{d.name}.md'), '\n\n'.join(p for p in parts if p) + '\n')
        write_csv(os.path.join(self.out_dir, f'{d.name}.csv'), [f'command: {self.command}', caption],
                  pd.DataFrame(self.csv))


def write_csv(path, comments, table):
    """``table`` as CSV at ``path``, atomically, after ``comments`` as ``# `` lines."""
    buf = io.StringIO(''.join(f'# {c}\n' for c in comments))
    buf.seek(0, io.SEEK_END)
    table.to_csv(buf, index=False)
    write_text_atomic(path, buf.getvalue(), newline='')


def same_networks(path_x, path_y):
    """The networks (``training/<net>/...``, ``validation/<net>/...`` of ``train.csv``) two runs logged the same, to
    the last digit, at every step both logged: the warm-up changes only the low actor, measured, not assumed."""
    log_x, log_y = (read_train_log(os.path.join(REPO_ROOT, p)) for p in (path_x, path_y))  # relative: as committed
    steps = [s for s in log_x if s in log_y]
    nets = collections.defaultdict(list)
    for column in (c for c in (log_x[steps[0]] if steps else ()) if c in log_y[steps[0]] and c.count('/') >= 2):
        nets[column.split('/')[1]].append(column)
    return {net for net, cs in nets.items() if all(log_x[s][c] == log_y[s][c] for s in steps for c in cs)
            and any(log_x[s][c] != '' for s in steps for c in cs)}


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported when a figure is drawn)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def metrics_at(frame, paths, steps, metrics):
    """[(step, {metric: (mean, std over the runs, ddof=0)})] at each of ``steps`` every run logged."""
    rows = frame[frame.path.isin(paths)]
    return [(s, {m: (float(at[m].mean()), float(at[m].std(ddof=0))) for m in metrics if at[m].notna().all()})
            for s in steps for at in [rows[rows.step == s]] if at.path.nunique() == len(paths)]


def metric_cells(values):
    """CSV cells of metrics_at's {metric: (mean, std)}: ``r_high``, ``r_high_std``, ... to six significant digits."""
    return {m.split('/')[-1] + k: f'{values[m][i]:.6g}' for m in values for i, k in ((0, ''), (1, '_std'))}


def common_steps(frame, paths, column):
    """The steps at which every run of ``paths`` logged ``column``, in order."""
    logged = frame[frame.path.isin(paths)].dropna(subset=[column]).groupby('step').path.nunique()
    return [int(s) for s in logged.index[logged == len(set(paths))]]


def curve(frame, paths):
    """(steps every run evaluated at, overall success as (runs, steps))."""
    table = frame[frame.path.isin(paths)].pivot_table(index='path', columns='step', values='success').dropna(axis=1)
    return [int(s) for s in table.columns], table.loc[list(paths)].to_numpy()
