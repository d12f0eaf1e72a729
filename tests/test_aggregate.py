"""tools.aggregate (tools.tables, tools.paper_tables) and tools.sweep on hand-made run directories and
fake cells (no training); what the cells are (tools.cells) is tests/test_sweep_cells.py.

The run directories mimic what main.py writes (flags.json with 'flags', 'agent', 'agent_file',
'preset_changes', 'data'; eval.csv with 'step' and 'evaluation/overall_success'), with success
values chosen so that the means and standard deviations can be checked by hand.
"""

import csv
import dataclasses
import json
import math
import os
import shlex
import subprocess
import sys
import time

import matplotlib.colors as mcolors
import numpy as np
import pytest
from matplotlib.collections import PathCollection

from tools import aggregate, cells, export_runs, stats, sweep, tables
from tools.runs import find_run_dirs, has_rolling_checkpoint, load_run, run_status, seed_score

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASK = 'antmaze-teleport-navigate-v0'
HIQL_CONFIG = dict(agent_name='hiql', batch_size=32, discount=0.99, high_alpha=3.0, low_alpha=3.0,
                   value_hidden_dims=[32, 32])
DREAM_CONFIG = dict(HIQL_CONFIG, agent_name='dream_hiql', decoupled_datasets=True, a_minus=0.0, a_plus=0.5,
                    warmup_steps=32)  # one pass over 1000 D_high transitions at batch 32


@pytest.fixture(autouse=True)
def fewer_bootstrap_resamples(monkeypatch):
    """tools.aggregate's default of 10000 resamples per estimate is most of these tests' time; they check
    tables and files, not interval digits at that precision (tests/test_stats.py checks the estimates).
    A test that passes --reps keeps its own."""
    monkeypatch.setattr(stats, 'REPS', 500)
    monkeypatch.setattr(stats, 'PROFILE_REPS', 500)


def make_run(root, name, seed, overall, steps, agent=HIQL_CONFIG, train_steps=400, mode='single', write_eval=True,
             **flag_overrides):
    """A run directory: flags.json and (unless ``write_eval`` is False) eval.csv with ``overall`` at ``steps``."""
    path = os.path.join(root, name)
    os.makedirs(path)
    flags = dict(env_name=TASK, seed=seed, train_steps=train_steps, preset='tiny', eval_episodes=2, eval_tasks=None,
                 eval_temperature=0.0, eval_gaussian=None, suboptimal_transitions=None, suboptimal_ratio=None,
                 suboptimal_seed=0, run_group=os.path.basename(root), save_dir='exp')
    flags.update(flag_overrides)
    data = dict(mode=mode, train_transitions=1000)
    if mode in ('merged', 'decoupled'):
        data.update(suboptimal_path=f'/data/{TASK.replace("navigate", "navigate_noise2")}.npz',
                    suboptimal_available_transitions=1000)
    meta = dict(flags=flags, agent=dict(agent), agent_file=f"agents/{agent['agent_name']}.py", preset_changes={},
                data=data)
    with open(os.path.join(path, 'flags.json'), 'w') as f:
        json.dump(meta, f)
    if write_eval:
        with open(os.path.join(path, 'eval.csv'), 'w', newline='') as f:
            w = csv.writer(f)
            w.writerow(['step', 'evaluation/overall_success', 'evaluation/task1_success'])
            for s, v in zip(steps, overall):
                w.writerow([s, v, v])
    return path


STEPS5 = [1, 100, 200, 300, 400]  # >= 3 evaluations after step 1: the last-three rule
STEPS3 = [1, 200, 400]  # 2 evaluations after step 1: the final-evaluation rule
HIQL_CURVES = {0: [0.0, 0.2, 0.4, 0.6, 0.8], 1: [0.0, 0.1, 0.3, 0.5, 0.7], 2: [0.0, 0.4, 0.5, 0.6, 0.7]}
# last three: seed 0 -> 0.6, seed 1 -> 0.5, seed 2 -> 0.6; mean 56.667 %, std (ddof=0) sqrt(200/9) = 4.714 %
DREAM_FINAL = {0: 0.9, 1: 0.8, 2: 0.7}  # mean 80 %, std sqrt(200/3) = 8.165 %


@pytest.fixture(scope='module')
def runs_root(tmp_path_factory):
    root = tmp_path_factory.mktemp('runs') / 'exp'
    group = str(root / 'table1_tiny')
    for seed, values in HIQL_CURVES.items():
        make_run(group, f'{TASK}__hiql__sd{seed}', seed, values, STEPS5)
    for seed, final in DREAM_FINAL.items():
        make_run(group, f'{TASK}__dream_hiql__sd{seed}', seed, [0.0, final / 2, final], STEPS3, agent=DREAM_CONFIG,
                 mode='decoupled', suboptimal_dataset_name='x')
    make_run(group, f'{TASK}__hiql__sd3', 3, [0.0, 0.9], [1, 200])  # unfinished: 200 < 400
    make_run(group, f'{TASK}__gcbc__sd0', 0, [], [], agent=dict(agent_name='gcbc', batch_size=32),
             write_eval=False)  # missing eval.csv
    other = str(root / 'table3_tiny')
    make_run(other, f'{TASK}__hiql_merged__sd0', 0, [0.0, 0.3, 0.4], STEPS3, mode='merged')
    make_run(other, f'{TASK}__hiql_dup__sd0', 0, [0.0, 1.0, 1.0, 1.0, 1.0], STEPS5)  # same seed+setting as sd0
    t2 = str(root / 'table2_tiny')
    for warmup, final in (('warmup', 0.5), ('nowarmup', 0.25)):
        config = dict(DREAM_CONFIG, warmup_steps=32 if warmup == 'warmup' else 0)
        make_run(t2, f'{TASK}__{warmup}_n100000__sd0', 0, [0.0, final, final], STEPS3, agent=config,
                 mode='decoupled', suboptimal_transitions=100000)
    f3 = str(root / 'fig3_tiny')
    make_run(f3, f'{TASK}__aplus0.3__sd0', 0, [0.0, 0.2, 0.3], STEPS3, agent=dict(DREAM_CONFIG, a_plus=0.3),
             mode='decoupled')
    return str(root)


def read_md(out_dir, name):
    with open(os.path.join(out_dir, f'{name}.md')) as f:
        return f.read()


def md_rows(text):
    """The rows of the first Markdown table in ``text`` as lists of cells (header first, separator dropped)."""
    table, started = [], False
    for line in text.splitlines():
        if not line.startswith('|'):
            if started:
                break
            continue
        started = True
        if not line.startswith('| ---'):
            table.append([c.strip() for c in line.strip('|').split(' | ')])
    return table


# --- the per-seed rule and the statistics -----------------------------------------------------------
def test_seed_score_rules():
    rows = lambda vals, steps: [{'step': s, 'evaluation/overall_success': v} for s, v in zip(steps, vals)]
    assert seed_score(rows([0.0, 0.2, 0.4, 0.6, 0.8], STEPS5)) == (pytest.approx(0.6), 'last3')
    # exactly three evaluations after step 1: all three are averaged
    assert seed_score(rows([0.0, 0.3, 0.6, 0.9], [1, 10, 20, 30])) == (pytest.approx(0.6), 'last3')
    # two after step 1 (the CPU preset's 1, 25k, 50k): the final evaluation
    assert seed_score(rows([0.0, 0.3, 0.7], STEPS3)) == (0.7, 'final')
    assert seed_score(rows([0.4], [1])) == (0.4, 'final')


def test_evaluation_se_of_a_score():
    """Binomial per task, tasks weighted equally, over the evaluations the score averages."""
    from tools.runs import Run, evaluation_se
    final = {'step': 400, 'evaluation/task1_success': 0.5, 'evaluation/task2_success': 0.0}
    run = Run('x', 'finished', '', dict(flags=dict(eval_episodes=10)), [{'step': 1}, {'step': 200}, final])
    assert evaluation_se(run) == pytest.approx(math.sqrt(0.25 / 10) / 2)  # the final evaluation: (0.025 + 0) / 2^2
    three = [{'step': s, 'evaluation/task1_success': 0.5} for s in (100, 200, 300)]
    run = Run('x', 'finished', '', dict(flags=dict(eval_episodes=25)), [{'step': 1}] + three)
    assert evaluation_se(run) == pytest.approx(math.sqrt(3 * 0.01) / 3)  # last three: their mean's s.e.
    assert evaluation_se(Run('x', 'finished', '', dict(flags={}), three)) is None  # no episode count


def test_run_status(runs_root):
    g = os.path.join(runs_root, 'table1_tiny')
    assert run_status(os.path.join(g, f'{TASK}__hiql__sd0')) == 'finished'
    assert run_status(os.path.join(g, f'{TASK}__hiql__sd3')) == 'unfinished'
    assert run_status(os.path.join(g, f'{TASK}__gcbc__sd0')) == 'missing'
    assert run_status(os.path.join(g, 'nothing_here')) == 'absent'
    assert len(find_run_dirs([runs_root])) == 13


def test_export_runs_copies_logs_only(runs_root, tmp_path):
    group = os.path.join(runs_root, 'table1_tiny')
    checkpoint = os.path.join(group, f'{TASK}__hiql__sd0', 'checkpoint.msgpack')
    environment = os.path.join(group, f'{TASK}__hiql__sd0', 'environment.json')
    with open(checkpoint, 'wb') as f:
        f.write(b'not copied')
    with open(environment, 'w') as f:
        f.write('[{"start_step": 0}]')
    dest = str(tmp_path / 'runs')
    try:
        written = export_runs.export_runs([group], dest, match='__hiql__')
    finally:
        os.remove(checkpoint)  # the fixture is shared with the other tests
        os.remove(environment)
    names = [os.path.relpath(p, dest) for p in written]
    assert names == [f'table1_tiny/{TASK}__hiql__sd{s}' for s in (0, 1, 2, 3)]
    # the hand-made runs have no train.csv; environment.json is copied where a run has one
    assert sorted(os.listdir(written[0])) == ['environment.json', 'eval.csv', 'flags.json']
    assert sorted(os.listdir(written[1])) == ['eval.csv', 'flags.json']
    # the copies are the same runs: same status (sd3 stays unfinished) and the same scores
    assert [load_run(p).status for p in written] == [load_run(os.path.join(group, os.path.basename(p))).status
                                                     for p in written]
    assert load_run(written[3]).status == 'unfinished'
    assert load_run(written[1]).evals == load_run(os.path.join(group, f'{TASK}__hiql__sd1')).evals
    with pytest.raises(SystemExit, match='is not a directory'):
        export_runs.main([str(tmp_path / 'absent'), f'--to={dest}'])


def test_export_runs_back_into_a_sweep_layout(runs_root, tmp_path):
    group = os.path.join(runs_root, 'table1_tiny')
    dest = tmp_path / 'sweeps'
    kept = dest / 'table1_tiny' / f'{TASK}__hiql__sd1'
    kept.mkdir(parents=True)
    (kept / 'eval.csv').write_text('step\n')  # a run going on at the destination: left alone
    written = export_runs.main([group, f'--to={dest}', '--match=__hiql__', '--finished_only', '--keep_existing'])
    names = [os.path.basename(p) for p in written]
    assert names == [f'{TASK}__hiql__sd0', f'{TASK}__hiql__sd2']  # sd1 kept, sd3 unfinished
    assert (kept / 'eval.csv').read_text() == 'step\n' and not (kept / 'flags.json').exists()
    assert run_status(written[0]) == 'finished'


def test_groups_hand_computed(runs_root):
    frame = tables.load_frame(find_run_dirs([runs_root]))
    assert list(frame.status).count('finished') == 11 and frame.loc[0, 'flags.train_steps'] == 400
    groups = tables.build_groups(frame)
    by = {(g.agent, g.label): g for g in groups}
    hiql = next(g for g in groups if g.agent == 'hiql')
    assert hiql.n == 3 and hiql.rules == ['last3'] * 3
    assert hiql.scores == pytest.approx([0.6, 0.5, 0.6])
    assert hiql.mean == pytest.approx(17 / 30)
    assert hiql.std == pytest.approx(math.sqrt(2 / 900))  # ddof=0: sqrt(((1/30)^2 * 2 + (2/30)^2) / 3)
    assert [os.path.basename(r.path) for r in hiql.dropped] == [f'{TASK}__hiql_dup__sd0']
    dream = by[('dream_hiql', 'a_plus=0.5, warmup_steps=32, n_low=None')]
    assert dream.n == 3 and dream.rules == ['final'] * 3
    assert dream.mean == pytest.approx(0.8)
    assert dream.std == pytest.approx(math.sqrt(0.02 / 3))
    assert {g.agent for g in groups} == {'hiql', 'dream_hiql', 'hiql_merged'}  # unfinished/missing excluded


# --- the written tables -----------------------------------------------------------------------------
def recording_figures(mp):
    """Record every figure tools.tables writes (still writing it) into the returned {file name: Figure}."""
    figures, save = {}, tables.save_figure

    def record(fig, path, **kwargs):
        figures[os.path.basename(path)] = fig
        return save(fig, path, **kwargs)

    mp.setattr(tables, 'save_figure', record)
    return figures


@pytest.fixture(scope='module')
def aggregated_run(runs_root, tmp_path_factory):
    """(out_dir, {file name: Figure}) of ``--table=all`` over :func:`runs_root`."""
    out = str(tmp_path_factory.mktemp('results'))
    with pytest.MonkeyPatch.context() as mp:
        figures = recording_figures(mp)
        mp.setattr(stats, 'PROFILE_REPS', 500)  # a module fixture: set up before the autouse one above
        aggregate.main([runs_root, f'--out_dir={out}', '--table=all', '--reps=500'])
    return out, figures


@pytest.fixture(scope='module')
def aggregated(aggregated_run):
    return aggregated_run[0]


@pytest.fixture(scope='module')
def aggregated_figures(aggregated_run):
    return aggregated_run[1]


TAUS = np.linspace(0, 1, 51)  # tools.tables._profile_figure's thresholds


def assert_profile(ax, label, scores, band=True):
    """The line ``label`` is the share of ``scores`` above each tau (x in %), inside its band: with two or three
    runs the 95 % band is [all runs at the lowest, all at the highest] (each all-equal resample has mass >= 1/27
    > 2.5 %), with one run the line itself."""
    (line,) = [line for line in ax.get_lines() if line.get_label() == label]
    scores = np.asarray(scores, float)
    off_ties = np.abs(TAUS[:, None] - scores[None, :]).min(axis=1) > 1e-9  # a tie is the float's to decide
    np.testing.assert_allclose(line.get_xdata(), 100 * TAUS)
    shares = (scores[None, :] > TAUS[:, None]).mean(axis=1)
    np.testing.assert_array_equal(np.asarray(line.get_ydata())[off_ties], shares[off_ties])
    if band:
        (fill,) = [c for c in ax.collections if np.allclose(c.get_facecolor()[0][:3], mcolors.to_rgb(line.get_color()))]
        vertices = np.concatenate([path.vertices for path in fill.get_paths()])
        for x, lo, hi, keep in zip(100 * TAUS, scores.min() > TAUS, scores.max() > TAUS, off_ties):
            ys = vertices[np.isclose(vertices[:, 0], x), 1]
            if keep:
                expected = (float(lo), float(hi)) if len(scores) > 1 else (shares[x == 100 * TAUS][0],) * 2
                assert (ys.min(), ys.max()) == expected, (label, x)


def errorbar_points(container):
    """(x, y, lower end, upper end) of the points of a matplotlib errorbar container."""
    x, y = (np.asarray(v, float) for v in container.lines[0].get_data())
    segments = container.lines[2][0].get_segments()
    return x, y, np.array([seg[:, 1].min() for seg in segments]), np.array([seg[:, 1].max() for seg in segments])


def test_table1_markdown_and_csv(aggregated):
    text = read_md(aggregated, 'table1')
    rows = md_rows(text)
    assert rows[0] == ['task', 'preset', 'GCBC', 'GCIVL', 'GCIQL', 'QRL', 'CRL', 'HIQL', 'DreamHIQL (Ours)']
    assert len(rows) == 2 and rows[1][:2] == [TASK, 'tiny']
    # Percentile bootstrap of three seeds: a resample is all-minimum with probability 1/27 > 2.5 % (and
    # all-maximum likewise), so the 95 % interval is [min, max] exactly: HIQL 0.6, 0.5, 0.6; DreamHIQL 0.9, 0.8, 0.7.
    assert rows[1][7] == '56.7 [50.0, 60.0] (n=3) · paper 47 · OGBench 42 ± 3'
    assert rows[1][8] == '80.0 [70.0, 90.0] (n=3) · paper 52'
    assert rows[1][2] == '— · paper 26 · OGBench 26 ± 3'  # GCBC's only run has no eval.csv
    assert 'last three evaluations' in text and '3 runs here), else the final evaluation (3 runs here)' in text
    assert 'ddof=0' in text and "rliable's stratified bootstrap, 500 resamples" in text
    assert 'Command: `python -m tools.aggregate ' in text and 'Commit: `' in text
    # the same cells transposed (an agent per row), the section the README shows
    by_agent = md_rows(text.split('## By agent', 1)[1])
    assert by_agent[0] == ['agent', TASK.replace('-navigate-v0', '')]
    assert [r[0] for r in by_agent[1:]] == ['GCBC', 'GCIVL', 'GCIQL', 'QRL', 'CRL', 'HIQL', 'DreamHIQL (Ours)']
    assert [r[1] for r in by_agent[1:]] == rows[1][2:]
    table = tables.read_table_csv(os.path.join(aggregated, 'table1.csv'))
    assert len(table) == 1
    row = table[0]
    assert (row['task'], row['preset'], row['hiql_n']) == (TASK, 'tiny', '3')
    assert float(row['hiql_mean']) == pytest.approx(56.667, abs=1e-3)
    assert float(row['hiql_std']) == pytest.approx(4.714, abs=1e-3)
    assert float(row['dream_hiql_mean']) == pytest.approx(80.0)
    assert float(row['dream_hiql_std']) == pytest.approx(8.165, abs=1e-3)
    assert (row['hiql_ci_lo'], row['hiql_ci_hi'], row['dream_hiql_ci_lo'], row['dream_hiql_ci_hi']) == ('50', '60', '70', '90')
    assert (row['hiql_paper'], row['hiql_ogbench_mean'], row['hiql_ogbench_std']) == ('47', '42', '3')
    assert row['gcbc_n'] == '0' and row['gcbc_mean'] == ''
    with open(os.path.join(aggregated, 'table1.csv')) as f:
        head = [f.readline() for _ in range(2)]
    assert head[0].startswith('# command: python -m tools.aggregate') and head[1].startswith('# commit: ')


def test_unfinished_and_missing_are_listed(aggregated):
    for name in ('table1', 'table2', 'table3', 'fig3', 'curves'):
        text = read_md(aggregated, name)
        section = text.split('## Unfinished or missing runs', 1)[1]
        assert '2 run(s) not averaged' in section
        assert f'{TASK}__hiql__sd3 | unfinished' in section
        assert 'last evaluation at step 200 < train_steps 400' in section
        assert f'{TASK}__gcbc__sd0 | missing' in section and 'no eval.csv' in section
    assert f'{TASK}__hiql_dup__sd0: same seed and setting' in read_md(aggregated, 'table1')


def test_table2_and_table3(aggregated):
    rows = md_rows(read_md(aggregated, 'table2'))
    # all of D_low (1000 transitions here: Table 1's DreamHIQL runs) is a column beside the paper's ten
    assert rows[0][:5] == ['task', 'preset', 'warm-up', '0.01 x 100k', '1 x 100k'] and len(rows[0]) == 3 + 11
    on, off = rows[1], rows[2]
    assert on[2:5] == ['on', '80.0 [70.0, 90.0] (n=3)', '50.0 (n=1) · paper 50.95']  # n=1: no interval
    assert off[2:5] == ['off', '—', '25.0 (n=1) · paper 41.1']
    assert on[5] == '— · paper 46.5'
    rows = md_rows(read_md(aggregated, 'table3'))
    assert rows[0][2:] == ['Baseline: HIQL on D_high + D_low merged', 'Ablation: HIQL on D_high only',
                           'Ours: DreamHIQL']
    assert rows[1][2:] == ['40.0 (n=1) · paper 48.8', '56.7 [50.0, 60.0] (n=3) · paper 47.15',
                           '80.0 [70.0, 90.0] (n=3) · paper 51.65']
    table = tables.read_table_csv(os.path.join(aggregated, 'table3.csv'))
    assert list(table[0])[:8] == ['task', 'preset', 'hiql_merged_mean', 'hiql_merged_std', 'hiql_merged_n',
                                  'hiql_merged_ci_lo', 'hiql_merged_ci_hi', 'hiql_merged_paper']
    # The one merged seed gives no interval: its ci cells are empty, not a zero-width [40, 40].
    assert [table[0][f'hiql_merged_{k}'] for k in ('mean', 'n', 'ci_lo', 'ci_hi')] == ['40', '1', '', '']
    assert [table[0][f'dream_hiql_{k}'] for k in ('ci_lo', 'ci_hi')] == ['70', '90']


def test_table3_profile_plots_each_arms_seeds(aggregated, aggregated_figures):
    """table3_profile.png: one panel (one antmaze task), each arm's seeds' shares above tau with their bands."""
    (ax,) = aggregated_figures['table3_profile.png'].axes
    assert ax.get_title() == '1 antmaze task(s), tiny'
    assert [line.get_label() for line in ax.get_lines()] == ['HIQL merged (n=1)', 'HIQL on D_high (n=3)',
                                                             'DreamHIQL (n=3)']
    assert_profile(ax, 'HIQL merged (n=1)', [0.4])  # one seed: no band, the line itself
    assert_profile(ax, 'HIQL on D_high (n=3)', [np.mean(v[-3:]) for v in HIQL_CURVES.values()])
    assert_profile(ax, 'DreamHIQL (n=3)', list(DREAM_FINAL.values()))


def test_table3_probability_of_improvement(aggregated):
    """Every DreamHIQL seed (0.9, 0.8, 0.7) beats every HIQL seed (0.6, 0.5, 0.6) and the merged run (0.4):
    P(X > Y) = 1 in every resample, so [1.00, 1.00]; the t-test planning figure is 2 seeds per arm
    (d = 0.2333, pooled variance 0.00667: 2 * 2.8016^2 * 0.00667 / 0.2333^2 = 1.92)."""
    text = read_md(aggregated, 'table3')
    section = text.split('## Probability of improvement', 1)[1].split('\n## ', 1)[0]
    rows = md_rows(section)
    assert rows[0] == ['comparison', 'task', 'n (X, Y)', 'mean difference (points)', 'P(X > Y) [95 % CI]',
                       'seeds per arm to detect']
    assert rows[1] == ['DreamHIQL vs HIQL on D_high', f'{TASK} (tiny)', '3, 3', '+23.3', '1.00 [1.00, 1.00] (better)', '2']
    # One merged run: nothing to resample in that arm, so no interval and no verdict.
    assert rows[2] == ['DreamHIQL vs HIQL merged', f'{TASK} (tiny)', '3, 1', '+40.0',
                       '1.00 (one seed in an arm: no interval, no verdict)', '—']
    over = md_rows(text.split('## Interval estimates over tasks', 1)[1].split('\n## ', 1)[0])
    suite = TASK.split('-')[0]
    assert over[2] == ['HIQL on D_high', suite, 'tiny', '1', '0,1,2', '56.7 [50.0, 60.0]', '56.7 [50.0, 60.0]']  # IQM of 3 trims none
    assert os.path.getsize(os.path.join(aggregated, 'table3_profile.png')) > 1000
    stats_rows = tables.read_table_csv(os.path.join(aggregated, 'table3_stats.csv'))
    imp = [r for r in stats_rows if r['kind'] == 'improvement' and r['versus'] == 'HIQL on D_high']
    assert len(imp) == 1 and (imp[0]['point'], imp[0]['lo'], imp[0]['hi']) == ('1', '1', '1')
    one = [r for r in stats_rows if r['kind'] == 'improvement' and r['versus'] == 'HIQL merged']
    assert len(one) == 1 and (one[0]['point'], one[0]['lo'], one[0]['hi']) == ('1', '', '')  # one merged seed


def test_table3_per_seed_section(aggregated):
    """The README's view: each arm's mean, interval and seeds in seed order, then both comparisons."""
    section = read_md(aggregated, 'table3').split('## Per seed', 1)[1].split('\n## ', 1)[0]
    rows = md_rows(section)
    assert rows[0] == ['task', 'preset', 'HIQL merged', 'HIQL on D_high', 'DreamHIQL',
                       'DreamHIQL vs HIQL on D_high: P(X > Y)', 'DreamHIQL vs HIQL merged: P(X > Y)']
    assert rows[1] == [TASK, 'tiny', '40.0 (40.0)', '56.7 [50.0, 60.0] (60.0, 50.0, 60.0)',
                       '80.0 [70.0, 90.0] (90.0, 80.0, 70.0)', '1.00 [1.00, 1.00] (better)',
                       '1.00 (one seed in an arm: no interval, no verdict)']


def assert_figures_plot_the_tables(aggregated, figures):
    """Fig. 3, Figs. 4-5 and the learning curves drawn from the runs' numbers (the CSVs' and the hand-made runs')."""
    hiql_scores = [np.mean(v[-3:]) for v in HIQL_CURVES.values()]  # 0.6, 0.5, 0.6
    dream_scores = list(DREAM_FINAL.values())  # 0.9, 0.8, 0.7
    # Fig. 3: success vs A_plus (0.3: one seed, no bar; 0.5: three seeds, bar [min, max]) and HIQL dashed
    (ax,) = figures['fig3.png'].axes
    (container,) = ax.containers
    x, y, lo, hi = errorbar_points(container)
    np.testing.assert_allclose(x, [0.3, 0.5])
    np.testing.assert_allclose(np.stack([y, lo, hi]), [[30, 80], [30, 70], [30, 90]])
    (hiql,) = [line for line in ax.get_lines() if line.get_label().startswith('HIQL on D_high')]
    np.testing.assert_allclose(hiql.get_ydata(), [100 * np.mean(hiql_scores)] * 2)
    assert hiql.get_linestyle() == '--'
    # Figs. 4-5: DreamHIQL - HIQL at teleport's 45 free cells, bar the two std (ddof=0) in quadrature
    (ax,) = figures['figs45_antmaze.png'].axes
    (container,) = ax.containers
    x, y, lo, hi = errorbar_points(container)
    diff, sd = np.mean(dream_scores) - np.mean(hiql_scores), np.hypot(np.std(dream_scores), np.std(hiql_scores))
    np.testing.assert_allclose(np.stack([x, y, lo, hi]), [[45], [100 * diff], [100 * (diff - sd)], [100 * (diff + sd)]])
    paper = tables.read_table_csv(os.path.join(aggregated, 'figs45.csv'))[0]['paper']
    (scatter,) = [c for c in ax.collections if isinstance(c, PathCollection)]  # the paper's point
    np.testing.assert_allclose(scatter.get_offsets(), [[45, float(paper)]])
    # learning curves: the mean over seeds at each step, per agent panel
    panels = {ax.get_title(): ax for ax in figures[f'curves_{TASK}_tiny.png'].axes}
    curves = {(ax_title, line.get_label()): line for ax_title, ax in panels.items() for line in ax.get_lines()}
    hiql = curves[('HIQL', 'default (n=3)')]
    np.testing.assert_allclose(hiql.get_xdata(), STEPS5)
    np.testing.assert_allclose(hiql.get_ydata(), 100 * np.mean(list(HIQL_CURVES.values()), axis=0))
    dream = curves[('DreamHIQL (Ours)', 'a_plus=0.5, warmup_steps=32, n_low=None (n=3)')]
    np.testing.assert_allclose(dream.get_xdata(), STEPS3)
    np.testing.assert_allclose(dream.get_ydata(), [0, 100 * np.mean(dream_scores) / 2, 100 * np.mean(dream_scores)])
    merged = curves[('HIQL merged', 'default (n=1)')]
    np.testing.assert_allclose(merged.get_ydata(), [0, 30, 40])


def test_figures_written(aggregated, aggregated_figures):
    fig3 = tables.read_table_csv(os.path.join(aggregated, 'fig3.csv'))
    assert [(r['agent.a_plus'], r['mean'], r['n']) for r in fig3] == [('0.3', '30', '1'), ('0.5', '80', '3')]
    figs45 = tables.read_table_csv(os.path.join(aggregated, 'figs45.csv'))
    assert len(figs45) == 1 and figs45[0]['free_cells'] == '45'
    assert float(figs45[0]['improvement_mean']) == pytest.approx(80 - 170 / 3, abs=1e-3)
    assert float(figs45[0]['improvement_std']) == pytest.approx(math.hypot(8.165, 4.714), abs=1e-2)
    for png in ('fig3.png', 'figs45_antmaze.png', f'curves_{TASK}_tiny.png'):
        assert os.path.getsize(os.path.join(aggregated, png)) > 1000
    assert_figures_plot_the_tables(aggregated, aggregated_figures)
    assert os.path.exists(os.path.join(aggregated, 'fig6.md'))  # no ratio runs: an empty table, still written
    curves = tables.read_table_csv(os.path.join(aggregated, 'curves.csv'))
    hiql = [r for r in curves if r['agent'] == 'hiql']
    assert [r['step'] for r in hiql] == [str(s) for s in STEPS5]
    assert float(hiql[-1]['mean']) == pytest.approx(220 / 3, abs=1e-3)  # (0.8 + 0.7 + 0.7) / 3


def test_fig3_shows_only_swept_tasks_with_hiql_line(tmp_path):
    """A task with only Table 1's A_plus = 0.5 run is no sweep: it is left out of Fig. 3's table and lines."""
    other = 'pointmaze-medium-navigate-v0'
    root = str(tmp_path / 'runs')
    make_run(root, f'{TASK}__aplus0.3__sd0', 0, [0.0, 0.3], [1, 400], agent=dict(DREAM_CONFIG, a_plus=0.3),
             mode='decoupled')
    make_run(root, f'{TASK}__dream_hiql__sd0', 0, [0.0, 0.6], [1, 400], agent=DREAM_CONFIG, mode='decoupled')
    make_run(root, f'{other}__dream_hiql__sd0', 0, [0.0, 0.9], [1, 400], agent=DREAM_CONFIG, mode='decoupled',
             env_name=other)
    make_run(root, f'{TASK}__hiql__sd0', 0, [0.0, 0.4], [1, 400])
    aggregate.main([root, f'--out_dir={tmp_path}', '--table=fig3', '--groups_csv='])
    rows = tables.read_table_csv(str(tmp_path / 'fig3.csv'))
    assert [(r['task'], r['agent.a_plus'], r['mean']) for r in rows] == [(TASK, '0.3', '30'), (TASK, '0.5', '60')]
    assert 'dashed: HIQL on D_high only' in read_md(str(tmp_path), 'fig3')


def test_fig3_interval_columns_in_increasing_a_plus(tmp_path):
    """A value only a later task ran (0.25; tasks go pointmaze first) takes its place among the others in the
    interval sections, not after them."""
    other = 'pointmaze-teleport-navigate-v0'
    root = str(tmp_path / 'runs')
    for task, values in ((other, (0.1, 0.5)), (TASK, (0.1, 0.25, 0.5))):
        for a in values:
            make_run(root, f'{task}__aplus{a}__sd0', 0, [0.0, a], [1, 400], agent=dict(DREAM_CONFIG, a_plus=a),
                     mode='decoupled', env_name=task)
    aggregate.main([root, f'--out_dir={tmp_path}', '--table=fig3', '--groups_csv='])
    rows = [r for r in tables.read_table_csv(str(tmp_path / 'fig3_stats.csv')) if r['kind'] == 'all tasks']
    assert [r['column'] for r in rows if 'antmaze' in r['task']] == ['a_plus=0.1', 'a_plus=0.25', 'a_plus=0.5']
    assert [r['column'] for r in rows if 'pointmaze' in r['task']] == ['a_plus=0.1', 'a_plus=0.5']


def test_fig3_compares_each_a_plus_with_the_default(tmp_path):
    """Besides HIQL on D_high, every other A_plus is set against the default 0.5 (the question "is there a best
    A_plus"); 0.5 is not compared with itself."""
    root = str(tmp_path / 'runs')
    for seed in (0, 1):
        for a, score in ((0.1, 0.2), (0.5, 0.5), (1.0, 0.9)):
            make_run(root, f'{TASK}__aplus{a}__sd{seed}', seed, [0.0, score + seed / 10], [1, 400],
                     agent=dict(DREAM_CONFIG, a_plus=a), mode='decoupled')
        make_run(root, f'{TASK}__hiql__sd{seed}', seed, [0.0, 0.4 + seed / 10], [1, 400])
    aggregate.main([root, f'--out_dir={tmp_path}', '--table=fig3', '--groups_csv='])
    imp = [(r['column'], r['versus'], r['point']) for r in tables.read_table_csv(str(tmp_path / 'fig3_stats.csv'))
           if r['kind'] == 'improvement']
    assert [(x, y) for x, y, _ in imp] == [('a_plus=0.1', 'HIQL on D_high'), ('a_plus=0.5', 'HIQL on D_high'),
                                            ('a_plus=1.0', 'HIQL on D_high'), ('a_plus=0.1', 'a_plus=0.5'),
                                            ('a_plus=1.0', 'a_plus=0.5')]
    # every seed of 0.1 below every seed of 0.5, every seed of 1.0 above: P = 0 and 1
    assert [float(p) for x, y, p in imp if y == 'a_plus=0.5'] == [0.0, 1.0]
    assert 'a_plus=1.0 vs a_plus=0.5' in read_md(str(tmp_path), 'fig3')


def test_seeds_flag_keeps_only_those_seeds(runs_root, tmp_path):
    aggregate.main([runs_root, f'--out_dir={tmp_path}', '--table=fig3', '--groups_csv=', '--seeds=0,1'])
    rows = tables.read_table_csv(str(tmp_path / 'fig3.csv'))
    assert [(r['agent.a_plus'], r['mean'], r['n']) for r in rows] == [('0.3', '30', '1'), ('0.5', '85', '2')]
    with pytest.raises(SystemExit, match='--seeds must be comma-separated integers'):
        aggregate.main([runs_root, f'--out_dir={tmp_path}', '--seeds=zero'])


def test_groups_csv_can_be_renamed_or_left_out(runs_root, tmp_path):
    aggregate.main([runs_root, f'--out_dir={tmp_path}', '--table=table1'])
    before = (tmp_path / 'groups.csv').read_text()
    assert 'hiql' in before and not list(tmp_path.glob('*.tmp.*'))
    # A figure built into the same folder without its own groups list keeps the folder's.
    aggregate.main([runs_root, f'--out_dir={tmp_path}', '--table=fig3', '--groups_csv='])
    assert (tmp_path / 'groups.csv').read_text() == before and (tmp_path / 'fig3.md').exists()
    aggregate.main([runs_root, f'--out_dir={tmp_path}', '--table=fig3', '--groups_csv=groups_fig3.csv'])
    assert tables.read_table_csv(str(tmp_path / 'groups_fig3.csv'))[0].keys() >= {'task', 'agent', 'n', 'mean'}


def test_paper_numbers_mapping():
    from tools import paper_tables as ref
    # Benchmark columns of the paper's "ant-large" row are OGBench's antmaze-giant numbers (and vice versa).
    assert ref.PAPER_TABLE1[('antmaze-giant-navigate-v0', 'qrl')] == 14
    assert ref.PAPER_TABLE1[('antmaze-large-navigate-v0', 'qrl')] == 75
    assert ref.PAPER_TABLE1[('antmaze-giant-navigate-v0', 'hiql')] == 69  # own runs: as labelled
    assert ref.PAPER_TABLE3[('antmaze-giant-navigate-v0', 'hiql')] == 68.55
    assert ref.PAPER_TABLE2[('antmaze-teleport-navigate-v0', 1_000_000, 'off')] == 33.35
    assert len(ref.PAPER_TABLE1) == 8 * 7 and len(ref.PAPER_TABLE3) == 8 * 3


# --- the sweep runner -------------------------------------------------------------------------------
SWEEP_ENV = ('SEEDS', 'TASKS', 'SCALE', 'SHARD', 'DRY_RUN', 'WORKERS', 'RAY_ADDRESS', 'SAVE_DIR', 'EXTRA_ARGS',
             'PYTHON', 'UNFINISHED', 'NOISY_DIR', 'RATIOS', 'VARIANTS', 'ACTIVE_GRACE_S')


@pytest.fixture(autouse=True)
def clean_sweep_env(monkeypatch):
    """The runner reads its defaults from the environment: start every test from none of them."""
    for name in SWEEP_ENV:
        monkeypatch.delenv(name, raising=False)


VARIANTS = [cells.parse_cell('hiql --agent=agents/hiql.py'),
            cells.parse_cell('group=table1 dream --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}')]
TASKS = ['pointmaze-medium-navigate-v0', 'antmaze-giant-navigate-v0']


def test_shard():
    all_cells = cells.enumerate_cells('t', VARIANTS, TASKS, [0, 1, 2], 'cpu')
    parts = [sweep.shard(all_cells, i, 4) for i in range(4)]
    assert [c.index for c in parts[1]] == [1, 5, 9]
    assert sorted(c.index for p in parts for c in p) == list(range(12))
    assert sweep.parse_shard('2/5') == (2, 5)
    for bad in ('5/5', '1', 'a/b', '0/0'):
        with pytest.raises(ValueError):
            sweep.parse_shard(bad)


def write_finished(run_dir, last_step, train_steps=10, age_s=3600):
    """A run directory whose eval.csv stops at ``last_step``; its files last changed ``age_s`` seconds ago."""
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, 'flags.json'), 'w') as f:
        json.dump(dict(flags=dict(train_steps=train_steps)), f)
    with open(os.path.join(run_dir, 'eval.csv'), 'w') as f:
        f.write(f'step,evaluation/overall_success\n1,0.0\n{last_step},0.5\n')
    for name in ('flags.json', 'eval.csv'):
        os.utime(os.path.join(run_dir, name), (time.time() - age_s,) * 2)


def sweep_argv(save_dir, *extra):
    return ['--experiment=t', '--cell=hiql --agent=agents/hiql.py', '--cell=gcbc --agent=agents/gcbc.py',
            '--tasks=pointmaze-medium antmaze-medium', '--seeds=0', '--scale=cpu', f'--save_dir={save_dir}',
            '--python=py', *extra]


def test_dry_run_skips_finished_and_restarts_unfinished(tmp_path):
    save = str(tmp_path / 'exp')
    write_finished(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__hiql__sd0'), 10)
    write_finished(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__gcbc__sd0'), 5)  # unfinished
    lines = []
    assert sweep.main(sweep_argv(save, '--dry_run'), echo=lines.append) == 0
    assert lines[0] == '# t (cpu): 4 cells, shard 0/1: 4, 1 finished (skipped), 3 to run (1 unfinished: restarted)'
    assert lines[1].startswith('# skip (finished): py main.py --env_name=pointmaze-medium-navigate-v0 '
                               '--agent=agents/hiql.py')
    assert lines[2].endswith('--run_name=pointmaze-medium-navigate-v0__gcbc__sd0 --progress=False --overwrite')
    assert '--overwrite' not in lines[3] and 'antmaze-medium-navigate-v0__hiql__sd0' in lines[3]
    assert len(lines) == 5
    # --unfinished=resume continues where main.py left its rolling checkpoint, else restarts
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume'), echo=lines.append)
    assert lines[2].endswith('--overwrite')
    checkpoint = os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__gcbc__sd0', 'checkpoint.msgpack')
    open(checkpoint, 'w').close()
    os.utime(checkpoint, (time.time() - 3600,) * 2)
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume'), echo=lines.append)
    assert lines[2].endswith('--progress=False --resume')
    assert lines[0].endswith('3 to run (0 unfinished: restarted, 1 resumed)')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--shard=1/2'), echo=lines.append)
    assert [line.split('--run_name=')[1].split()[0] for line in lines[1:]] == [
        'pointmaze-medium-navigate-v0__gcbc__sd0', 'antmaze-medium-navigate-v0__gcbc__sd0']
    assert not os.path.exists(os.path.join(save, 't_cpu', 'antmaze-medium-navigate-v0__hiql__sd0'))


def test_variants_keep_only_the_named_cells(tmp_path, monkeypatch):
    """VARIANTS picks cells by variant name (numbered and sharded after the pick); an unknown name is an error."""
    save = str(tmp_path / 'exp')
    lines = []
    assert sweep.main(sweep_argv(save, '--dry_run', '--variants=gcbc'), echo=lines.append) == 0
    assert lines[0] == '# t (cpu): 2 cells, shard 0/1: 2, 0 finished (skipped), 2 to run (0 unfinished: restarted)'
    assert [line.split('--run_name=')[1].split()[0] for line in lines[1:]] == [
        'pointmaze-medium-navigate-v0__gcbc__sd0', 'antmaze-medium-navigate-v0__gcbc__sd0']
    monkeypatch.setenv('VARIANTS', 'hiql')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--shard=1/2'), echo=lines.append)
    assert [line.split('--run_name=')[1].split()[0] for line in lines[1:]] == ['antmaze-medium-navigate-v0__hiql__sd0']
    with pytest.raises(SystemExit, match='VARIANTS names crl, which this sweep does not have; choose from hiql gcbc'):
        sweep.main(sweep_argv(save, '--dry_run', '--variants=hiql crl'))


def test_resume_continues_from_the_rolling_checkpoint(tmp_path):
    """--unfinished=resume continues a run that holds main.py's rolling checkpoint, and restarts one without."""
    from utils.run_dir import ROLLING_CHECKPOINT
    name = ROLLING_CHECKPOINT
    save = str(tmp_path / 'exp')
    run_dir = os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__hiql__sd0')
    write_finished(run_dir, 5)  # unfinished
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[1].endswith('--overwrite')  # no checkpoint yet: restarted
    open(os.path.join(run_dir, name), 'w').close()
    os.utime(os.path.join(run_dir, name), (time.time() - 3600,) * 2)
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--unfinished=resume', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[1].endswith('--progress=False --resume')
    assert has_rolling_checkpoint(run_dir)


def test_unfinished_but_active_run_is_left_alone(tmp_path, monkeypatch):
    save = str(tmp_path / 'exp')
    write_finished(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__hiql__sd0'), 5, age_s=10)
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[0] == ('# t (cpu): 2 cells, shard 0/1: 2, 0 finished (skipped), 1 active elsewhere (skipped: '
                        'files changed in the last 600 s; ACTIVE_GRACE_S=0 runs them when nothing else does), '
                        '1 to run (0 unfinished: restarted)')
    assert lines[1].startswith('# skip (active: files changed in the last 600 s): ')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--tasks=pointmaze-medium', '--active_grace_s=0'), echo=lines.append)
    assert lines[1].endswith('--overwrite')
    # the scripts' interface: ACTIVE_GRACE_S=0 after a crash picks the run up at once
    monkeypatch.setenv('ACTIVE_GRACE_S', '0')
    lines = []
    sweep.main(sweep_argv(save, '--dry_run', '--tasks=pointmaze-medium'), echo=lines.append)
    assert lines[1].endswith('--overwrite') and 'active' not in lines[0]


def fake_finish_cmd(tmp_path):
    """A --dry_run_cmd that makes the cell's run directory look finished (flags.json + eval.csv)."""
    write_finished(str(tmp_path / 'template'), 10)
    src = shlex.quote(str(tmp_path / 'template'))
    return f'mkdir -p {{run_dir}} && cp {src}/flags.json {src}/eval.csv {{run_dir}}/ && echo ran {{run_name}}'


def test_a_cell_finished_by_another_sweep_after_planning_is_skipped_at_launch(tmp_path):
    """Two sweeps share cells: the first cell's command finishes the second cell's run (as another
    machine would), so the second cell is skipped when its turn comes instead of failing on an
    existing run directory."""
    save = str(tmp_path / 'exp')
    write_finished(str(tmp_path / 'template'), 10)
    src = shlex.quote(str(tmp_path / 'template'))
    other = shlex.quote(os.path.join(save, 't_cpu', 'pointmaze-medium-navigate-v0__gcbc__sd0'))
    cmd = (f'mkdir -p {{run_dir}} {other} && cp {src}/flags.json {src}/eval.csv {{run_dir}}/ && '
           f'cp {src}/flags.json {src}/eval.csv {other}/ && touch {{run_dir}}.ran')
    lines = []
    argv = sweep_argv(save, '--tasks=pointmaze-medium', f'--dry_run_cmd={cmd}')
    assert sweep.main(argv, echo=lines.append) == 0
    ran = sorted(f for f in os.listdir(os.path.join(save, 't_cpu')) if f.endswith('.ran'))
    assert ran == ['pointmaze-medium-navigate-v0__hiql__sd0.ran']
    assert any('skip t_cpu/pointmaze-medium-navigate-v0__gcbc__sd0' in line for line in lines), lines
    assert lines[-1] == '# 1 of 1 cells succeeded (1 more skipped at launch: finished or running elsewhere)'


def test_worker_pool_runs_cells_then_skips_them(tmp_path):
    save = str(tmp_path / 'exp')
    lines = []
    argv = sweep_argv(save, '--workers=2', f'--dry_run_cmd={fake_finish_cmd(tmp_path)}')
    assert sweep.main(argv, echo=lines.append) == 0
    assert lines[-1] == '# 4 of 4 cells succeeded'
    names = sorted(os.listdir(os.path.join(save, 't_cpu')))
    assert names == ['_logs', 'antmaze-medium-navigate-v0__gcbc__sd0', 'antmaze-medium-navigate-v0__hiql__sd0',
                     'pointmaze-medium-navigate-v0__gcbc__sd0', 'pointmaze-medium-navigate-v0__hiql__sd0']
    with open(os.path.join(save, 't_cpu', '_logs', 'antmaze-medium-navigate-v0__hiql__sd0.log')) as f:
        log = f.read()
    assert log.startswith('# commit: ') and 'ran antmaze-medium-navigate-v0__hiql__sd0' in log
    lines = []
    assert sweep.main(argv, echo=lines.append) == 0  # everything finished now: nothing runs
    assert lines == ['# t (cpu): 4 cells, shard 0/1: 4, 4 finished (skipped), 0 to run (0 unfinished: restarted)']


def test_each_cell_log_names_the_commit_at_its_own_start(tmp_path, monkeypatch):
    """A commit made while a sweep runs shows in the logs of the cells started after it."""
    commits = iter(['aaaaaaa', 'bbbbbbb-dirty'])
    monkeypatch.setattr(sweep, 'git_commit', lambda: next(commits))
    save = str(tmp_path / 'exp')
    argv = sweep_argv(save, '--workers=1', '--tasks=pointmaze-medium', f'--dry_run_cmd={fake_finish_cmd(tmp_path)}')
    assert sweep.main(argv, echo=lambda _: None) == 0
    heads = []
    for name in ('pointmaze-medium-navigate-v0__hiql__sd0', 'pointmaze-medium-navigate-v0__gcbc__sd0'):
        with open(os.path.join(save, 't_cpu', '_logs', f'{name}.log')) as f:
            heads.append(f.readline())
    assert heads == ['# commit: aaaaaaa\n', '# commit: bbbbbbb-dirty\n']


def test_failed_cell_fails_the_sweep(tmp_path):
    lines = []
    rc = sweep.main(sweep_argv(str(tmp_path), '--seeds=0', '--tasks=pointmaze-medium', '--dry_run_cmd=exit 3'),
                    echo=lines.append)
    assert rc == 1 and 'FAILED (exit 3)' in '\n'.join(lines)


@pytest.mark.parametrize('script,n_cells', [('table1.sh', 7), ('table2.sh', 21), ('table3.sh', 3), ('fig3.sh', 10),
                                          ('fig6.sh', 3), ('figs45.sh', 2), ('ablation.sh', 6)])
@pytest.mark.e2e
def test_sweep_scripts_dry_run(script, n_cells, tmp_path):
    env = dict(os.environ, DRY_RUN='1', SEEDS='0', TASKS='pointmaze-teleport', SCALE='cpu',
               SAVE_DIR=str(tmp_path), PYTHON=sys.executable)
    out = subprocess.run(['bash', os.path.join(REPO, 'scripts', 'sweeps', script)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    commands = [line for line in out.stdout.splitlines() if not line.startswith('#')]
    assert len(commands) == n_cells
    assert all(' main.py --env_name=pointmaze-teleport-navigate-v0 ' in c and '--preset=cpu' in c for c in commands)
    assert os.listdir(tmp_path) == []  # a dry run creates nothing


@pytest.mark.e2e
def test_cpu_results_pipeline_dry_run(tmp_path):
    script = os.path.join(REPO, 'scripts', 'sweeps', 'cpu_results.sh')
    env = dict(os.environ, DRY_RUN='1', SEEDS='0', TASKS='pointmaze-teleport-navigate-v0',
               FIG_TASK='pointmaze-teleport-navigate-v0', SAVE_DIR=str(tmp_path), PYTHON=sys.executable,
               STEPS='table3 table1 fig6 fig3 giant')
    out = subprocess.run(['bash', script], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    commands = [line for line in out.stdout.splitlines() if not line.startswith(('#', '=='))]
    assert len(commands) == 3 + 7 + 3 + 10 + 1  # the four sweeps' cells for one task and one seed, giant's HIQL
    assert 'main.py --env_name=antmaze-giant-navigate-v0 --agent=agents/hiql.py' in commands[-1]
    assert '--agent.discount=0.995' in commands[-1] and '--seed=0' in commands[-1]
    assert all('--preset=cpu' in c for c in commands) and os.listdir(tmp_path) == []
    bad = subprocess.run(['bash', script], env=dict(env, STEPS='table3 tabel1'), capture_output=True, text=True)
    assert bad.returncode == 2 and 'unknown step: tabel1' in bad.stderr and bad.stdout == ''


@pytest.mark.e2e
def test_cpu_results_export_step_writes_every_table(tmp_path):
    """STEPS=export: the sweep's logs are copied to OUT/runs and every table and figure is built there."""
    from tools import mechanism
    save, out = tmp_path / 'sweeps', tmp_path / 'out'
    columns = {c: 0.5 for c, _ in mechanism.METRICS}
    for seed in (0, 1):
        make_run(str(save / 'table1_cpu'), f'{TASK}__hiql__sd{seed}', seed, [0.0, 0.4, 0.5], STEPS3)
        dream = make_run(str(save / 'table1_cpu'), f'{TASK}__dream_hiql__sd{seed}', seed, [0.0, 0.5, 0.7], STEPS3,
                         agent=DREAM_CONFIG, mode='decoupled')
        write_train_csv(dream, [dict(columns, step=s) for s in (200, 400)])
    # a seed Table 1 has and Fig. 3's sweep (SEEDS=0 1) did not run: in Table 1, not in Fig. 3's default point
    late = make_run(str(save / 'table1_cpu'), f'{TASK}__dream_hiql__sd2', 2, [0.0, 0.5, 0.4], STEPS3,
                    agent=DREAM_CONFIG, mode='decoupled')
    write_train_csv(late, [dict(columns, step=s) for s in (200, 400)])
    make_run(str(save / 'table3_cpu'), f'{TASK}__hiql_merged__sd0', 0, [0.0, 0.3, 0.4], STEPS3, mode='merged')
    make_run(str(save / 'fig3_cpu'), f'{TASK}__aplus0.3__sd0', 0, [0.0, 0.2, 0.3], STEPS3,
             agent=dict(DREAM_CONFIG, a_plus=0.3), mode='decoupled')
    env = dict(os.environ, STEPS='export', TASKS=TASK, SAVE_DIR=str(save), OUT=str(out), PYTHON=sys.executable,
               SEEDS='0 1', REPS='200')  # few resamples: the tables' layout is tested here, not their intervals
    proc = subprocess.run(['bash', os.path.join(REPO, 'scripts', 'sweeps', 'cpu_results.sh')], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ('table3.md', 'fig3.md'):  # REPS reaches every aggregate call
        assert '200 resamples' in (out / name).read_text(), name
    for name in ('table1.md', 'table3.md', 'figs45.md', 'figs45_antmaze.png', f'curves_{TASK}_tiny.png',
                 'mechanism_antmaze-teleport.md'):
        assert (out / name).exists(), name
    assert sorted(os.listdir(out / 'runs' / 'table1_cpu')) == sorted(os.listdir(save / 'table1_cpu'))
    figs45 = tables.read_table_csv(str(out / 'figs45.csv'))
    assert float(figs45[0]['improvement_mean']) == pytest.approx(10.0)  # DreamHIQL (70 + 70 + 40) / 3 - HIQL 50
    fig3 = tables.read_table_csv(str(out / 'fig3.csv'))
    assert [(r['agent.a_plus'], r['mean']) for r in fig3] == [('0.3', '30'), ('0.5', '70')]  # seeds 0 and 1 only
    # groups.csv is the tables' (with Table 3's merged run), not overwritten by the figure's call
    assert {r['agent'] for r in tables.read_table_csv(str(out / 'groups.csv'))} == {'hiql', 'dream_hiql',
                                                                                         'hiql_merged'}


def test_ray_missing_gives_install_hint(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, 'ray', None)  # makes `import ray` raise ImportError
    with pytest.raises(SystemExit, match='pip install ray'):
        sweep.main(sweep_argv(str(tmp_path), '--ray_address=local', '--dry_run_cmd=true'), echo=lambda _: None)


@pytest.mark.e2e
def test_ray_local_cluster_runs_two_cells(tmp_path):
    pytest.importorskip('ray', reason='ray is optional (requirements-sweeps.txt); the Ray path is not tested here')
    save = str(tmp_path / 'exp')
    lines = []
    argv = sweep_argv(save, '--tasks=pointmaze-medium', '--ray_address=local', '--ray_local_cpus=1',
                      '--dry_run_cmd=mkdir -p {run_dir} && echo {variant} > {run_dir}/marker')
    assert sweep.main(argv, echo=lines.append) == 0
    for variant in ('hiql', 'gcbc'):
        with open(os.path.join(save, 't_cpu', f'pointmaze-medium-navigate-v0__{variant}__sd0', 'marker')) as f:
            assert f.read().strip() == variant
    assert lines[-1] == '# 2 of 2 cells succeeded'


# --- tools.mechanism: DreamHIQL's logged metrics over seeds ------------------------------------------
def write_train_csv(run_dir, rows):
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, 'train.csv'), 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_mechanism_table_hand_computed(tmp_path):
    from tools import mechanism
    columns = [c for c, _ in mechanism.METRICS]
    runs = []
    for i, r_high in enumerate((0.1, 0.3)):  # mean 0.2, std 0.1 at step 2000
        rows = [dict({c: 0.5 for c in columns}, step=s) for s in (1000, 2000)]
        rows[1]['training/novelty/r_high'] = r_high
        runs.append(str(tmp_path / f'sd{i}'))
        write_train_csv(runs[-1], rows)
    table = mechanism.mechanism_table(runs, steps=[1900, 5000])  # both resolve to the logged step 2000
    rows = md_rows(table)
    assert rows[0][:2] == ['step', 'R on D_high states'] and len(rows[0]) == 1 + len(columns)
    assert len(rows) == 2 and rows[1][0] == '2000'
    assert rows[1][1] == '0.2 ± 0.1' and rows[1][2] == '0.5 ± 0'
    # a run that has not finished (flags.json + a short eval.csv) is left out and named
    short = make_run(str(tmp_path / 'g'), 'short', 0, [0.0], [1])
    write_train_csv(short, [dict({c: 0.9 for c in columns}, step=1000)])
    text = mechanism.main([*runs, short, '--steps=2000'])
    assert text.startswith('2 run(s)') and '0.2 ± 0.1' in text and text.rstrip().endswith(f'not finished): {short}')
    write_train_csv(str(tmp_path / 'hiql'), [{'step': 1, 'training/value/value_loss': 1.0}])
    with pytest.raises(SystemExit, match='only DreamHIQL runs'):
        mechanism.main([str(tmp_path / 'hiql')])


def test_added_entries_are_the_agents_defaults(runs_root):
    """A DreamHIQL run logged before the mechanism switches existed groups with one logged after them."""
    from agents.dream_hiql import get_config
    config = get_config()
    for key, value in tables.ADDED_ENTRIES['dream_hiql'].items():
        assert config[key] == value, key
    runs = [load_run(p) for p in find_run_dirs([runs_root])]
    old = [r for r in runs if r.agent.get('agent_name') == 'dream_hiql'][0]
    assert 'mix' not in old.agent  # the hand-made runs predate the switches

    def with_agent(**entries):
        return dataclasses.replace(old, meta={**old.meta, 'agent': {**old.agent, **entries}})
    assert tables.signature(with_agent(**tables.ADDED_ENTRIES['dream_hiql'])) == tables.signature(old)
    assert tables.signature(with_agent(mix='advantage')) != tables.signature(old)


class Cell:
    """A stand-in group for the tables' interval helpers: per-seed scores only."""

    def __init__(self, scores):
        import numpy as np
        self.scores, self.n = np.array(scores, float), len(scores)

    def seed_scores(self):
        return dict(enumerate(self.scores))


def test_over_tasks_rows_use_only_the_tasks_every_column_has():
    """A column with an extra task (HIQL on an ant maze, before DreamHIQL ran there) must not change the
    task set its 'over tasks' estimate is taken on."""
    a, b, c = ('pointmaze-medium-navigate-v0', 'cpu'), ('pointmaze-large-navigate-v0', 'cpu'), ('antmaze-medium-navigate-v0', 'cpu')
    g = object()
    columns = [('HIQL', {a: g, b: g, c: g}), ('DreamHIQL', {a: g, b: g, c: None})]
    assert tables.shared_tasks(columns, ('cpu', 'pointmaze')) == [a, b]
    assert tables.shared_tasks(columns, ('cpu', 'antmaze')) == []
    assert tables.shared_tasks(columns, ('none', 'pointmaze')) == []


def test_a_column_absent_from_a_suite_does_not_empty_its_shared_tasks():
    """An ablation switch run on one maze only (a constant R measured on that maze) has no cell at all in the
    other suite: the columns that are there still get their over-tasks rows; a None cell (a missing run)
    still counts."""
    point, ant = ('pointmaze-large-navigate-v0', 'cpu'), ('antmaze-medium-navigate-v0', 'cpu')
    columns = [('DreamHIQL', {point: Cell([0.5, 0.6]), ant: Cell([0.4, 0.5])}),
               ('R = 0.185', {point: Cell([0.6, 0.7])}), ('R = 0.027', {ant: Cell([0.3, 0.4])})]
    assert tables.shared_tasks(columns, ('cpu', 'antmaze')) == [ant]
    assert tables.shared_tasks(columns, ('cpu', 'pointmaze')) == [point]
    md, _ = tables._aggregate_rows(columns, tables.scopes_of(columns))
    assert [(row[0], row[1]) for row in md] == [('DreamHIQL', 'antmaze'), ('R = 0.027', 'antmaze'),
                                                ('DreamHIQL', 'pointmaze'), ('R = 0.185', 'pointmaze')]
    assert tables.shared_tasks(columns + [('missing', {ant: None})], ('cpu', 'antmaze')) == []


def test_profile_panels_only_where_the_columns_meet(tmp_path):
    """A suite that only one column has (HIQL on an ant maze before DreamHIQL ran there) gets no empty panel;
    with no shared suite at all there is no figure."""
    import warnings

    point, ant = ('pointmaze-medium-navigate-v0', 'cpu'), ('antmaze-medium-navigate-v0', 'cpu')
    columns = [('HIQL', {point: Cell([0.5, 0.6]), ant: Cell([0.4, 0.5])}), ('DreamHIQL', {point: Cell([0.6, 0.7])})]
    ctx = tables.Context(command='test', commit='none', runs=[], groups=[], out_dir=str(tmp_path))
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter('error')  # an empty panel's legend() warns
        figures = recording_figures(mp)
        path = tables._profile_figure(ctx, 't', columns, tables.scopes_of(columns))
    assert path == str(tmp_path / 't_profile.png') and os.path.exists(path)
    # DreamHIQL has no ant maze cell at all, so HIQL's ant maze panel is HIQL's alone; each panel its own runs
    ant_ax, point_ax = figures['t_profile.png'].axes
    assert (ant_ax.get_title(), point_ax.get_title()) == ('1 antmaze task(s), cpu', '1 pointmaze task(s), cpu')
    assert [line.get_label() for line in ant_ax.get_lines()] == ['HIQL (n=2)']
    assert_profile(ant_ax, 'HIQL (n=2)', [0.4, 0.5])
    assert [line.get_label() for line in point_ax.get_lines()] == ['HIQL (n=2)', 'DreamHIQL (n=2)']
    assert_profile(point_ax, 'HIQL (n=2)', [0.5, 0.6])
    assert_profile(point_ax, 'DreamHIQL (n=2)', [0.6, 0.7])
    assert tables._profile_figure(ctx, 'u', columns[:1] + [('X', {point: None})], [('cpu', 'pointmaze')]) is None


def test_profile_lines_stay_apart_past_ten_columns(tmp_path, monkeypatch):
    """Fig. 3 on pointmaze has 11 columns (10 A_plus values and HIQL): the 11th must not repeat the 1st's look."""
    point = ('pointmaze-teleport-navigate-v0', 'cpu')
    columns = [(f'a_plus={i / 10:.1f}', {point: Cell([0.1 + i / 100, 0.2])}) for i in range(1, 11)]
    columns.append(('HIQL on D_high', {point: Cell([0.2, 0.3])}))
    ctx = tables.Context(command='test', commit='none', runs=[], groups=[], out_dir=str(tmp_path))
    drawn = []
    monkeypatch.setattr(tables, 'write_figure', lambda ctx, fig, filename, dpi: drawn.append(fig))
    tables._profile_figure(ctx, 't', columns, tables.scopes_of(columns))
    looks = [(line.get_color(), line.get_linestyle()) for line in drawn[0].axes[0].get_lines()]
    assert len(looks) == 11 and len(set(looks)) == 11


# --- Table 2's other warm-up lengths, and the mechanism ablations ------------------------------------
def test_table2_long_warmup_row_and_all_of_d_low(tmp_path):
    """A warm-up other than one pass is its own row ('N updates'), compared with the default one; a run on
    all of D_low is the column of D_low's size."""
    root = str(tmp_path / 'runs')
    for seed, (on, off, long) in enumerate(((0.6, 0.2, 0.7), (0.4, 0.3, 0.8))):
        make_run(root, f'{TASK}__dream_hiql__sd{seed}', seed, [0.0, on], [1, 400], agent=DREAM_CONFIG,
                 mode='decoupled')
        make_run(root, f'{TASK}__nowarmup_all__sd{seed}', seed, [0.0, off], [1, 400], mode='decoupled',
                 agent=dict(DREAM_CONFIG, warmup_steps=0))
        make_run(root, f'{TASK}__warmup0.25x_all__sd{seed}', seed, [0.0, long], [1, 400], mode='decoupled',
                 agent=dict(DREAM_CONFIG, warmup_steps=100))
    out = str(tmp_path / 'out')
    aggregate.main([root, f'--out_dir={out}', '--table=table2', '--groups_csv=', '--reps=500'])
    text = read_md(out, 'table2')
    rows = md_rows(text)
    assert [r[2] for r in rows[1:]] == ['on', 'off', '100 updates']
    column = rows[0].index('0.01 x 100k')
    assert [r[column] for r in rows[1:]] == ['50.0 [40.0, 60.0] (n=2)', '25.0 [20.0, 30.0] (n=2)',
                                             '75.0 [70.0, 80.0] (n=2)']
    section = md_rows(text.split('## Probability of improvement', 1)[1])
    comparisons = ['warm-up on, 0.01 x 100k vs warm-up off, 0.01 x 100k',
                   'warm-up 100 updates, 0.01 x 100k vs warm-up on, 0.01 x 100k',
                   'warm-up 100 updates, 0.01 x 100k vs warm-up off, 0.01 x 100k']
    assert [r[0] for r in section[1:]] == comparisons
    assert section[1][3:5] == ['+25.0', '1.00 [1.00, 1.00] (better)']  # 0.6, 0.4 beat 0.2, 0.3 every time


def test_table2_paired_by_seed_with_identical_networks(tmp_path):
    """The paired section: each seed's X - Y, their mean with a t interval (wider than the bootstrap's range at two
    seeds), and the networks whose logs agree to the digit in every seed's pair (the warm-up leaves the values
    alone; a value column that differs in one seed's pair takes 'value' out)."""
    root, out = str(tmp_path / 'runs'), str(tmp_path / 'out')
    same = {'training/value/value_loss': '0.5', 'validation/value/value_loss': '0.6', 'training/novelty/r_high': '0.1'}
    arms = (('dream_hiql', DREAM_CONFIG), ('nowarmup_all', dict(DREAM_CONFIG, warmup_steps=0)),
            ('warmup0.25x_all', dict(DREAM_CONFIG, warmup_steps=100)))
    for seed, successes in enumerate(((0.6, 0.5, 0.7), (0.4, 0.2, 0.8))):  # on, off, long
        for (name, agent), success in zip(arms, successes):
            run = make_run(root, f'{TASK}__{name}__sd{seed}', seed, [0.0, success], [1, 400], agent=agent,
                           mode='decoupled')
            logged = dict(same, **{'training/low_actor/actor_loss': str(success)})
            if name == 'warmup0.25x_all' and seed == 1:
                logged['validation/value/value_loss'] = '0.61'
            write_train_csv(run, [dict(logged, step=s) for s in (200, 400)])
    aggregate.main([root, f'--out_dir={out}', '--table=table2', '--groups_csv=', '--reps=500'])
    text = read_md(out, 'table2')
    assert '## Paired by seed' in text
    rows = md_rows(text.split('## Paired by seed', 1)[1])
    assert rows[0][-1] == 'identical networks'
    on_off, long_on, long_off = rows[1:]
    assert on_off[0].startswith('warm-up on, 0.01 x 100k vs warm-up off') and on_off[2:4] == ['0,1', '+10.0, +20.0']
    # mean 15.0, sd 7.07 (ddof=1), t_{0.975, 1} = 12.706: 15.0 +- 63.5; the bootstrap of two values is their range
    assert on_off[4] == '15.0 [-48.5, 78.5] (no detectable difference)' and on_off[5] == '15.0 [10.0, 20.0]'
    # evaluation noise: one task, 2 episodes; seed 0 0.6 / 0.5, seed 1 0.4 / 0.2 -> sqrt((0.245 + 0.2) / 2) = 47.2 %
    assert on_off[6] == '47.2'
    assert on_off[7] == 'novelty, value'
    assert long_on[7] == 'novelty' and long_off[7] == 'novelty'  # seed 1's long warm-up logged another value loss
    assert 'no verdict' in tables._paired_verdict(stats.Estimate(0.004, 0.004, 0.004))
    stats_rows = tables.read_table_csv(os.path.join(out, 'table2_stats.csv'))
    paired = [r for r in stats_rows if r['kind'] == 'paired_t']
    assert len(paired) == 3 and paired[0]['point'] == '15' and paired[0]['mean_difference'] == '15'
    # without train.csv files nothing can be called identical
    for run in find_run_dirs([root]):
        os.remove(os.path.join(run, 'train.csv'))
    aggregate.main([root, f'--out_dir={out}', '--table=table2', '--groups_csv=', '--reps=500'])
    assert md_rows(read_md(out, 'table2').split('## Paired by seed', 1)[1])[1][7] == 'none'


def test_ablation_table_switch_rows_and_mechanism_metrics(tmp_path):
    """Each switch variant is a row beside the paper's DreamHIQL and HIQL, with its difference and the logged R
    and explore share at the last step; the variants stay out of Table 1's DreamHIQL cell."""
    from tools import mechanism
    root, out = str(tmp_path / 'runs'), str(tmp_path / 'out')
    metrics = {c: 0.5 for c, _ in mechanism.METRICS}
    variants = {  # run name: (switches, final success of seeds 0 and 1, their last logged R on D_high)
        'dream_hiql': ({}, (0.6, 0.8), (0.1, 0.3)),
        'mix_advantage': (dict(mix='advantage'), (0.5, 0.5), (0.2, 0.2)),
        'novelty_const0.2': (dict(novelty='constant', novelty_constant=0.2), (0.9, 0.7), (0.4, 0.4))}
    for name, (switch, finals, r_high) in variants.items():
        for seed in (0, 1):
            run = make_run(root, f'{TASK}__{name}__sd{seed}', seed, [0.0, finals[seed]], [1, 400],
                           agent=dict(DREAM_CONFIG, **switch), mode='decoupled')
            rows = [dict(metrics, step=s) for s in (200, 400)]
            rows[1]['training/novelty/r_high'] = r_high[seed]
            write_train_csv(run, rows)
    for seed, final in enumerate((0.4, 0.2)):
        make_run(root, f'{TASK}__hiql__sd{seed}', seed, [0.0, final], [1, 400])
    aggregate.main([root, f'--out_dir={out}', '--table=ablation,table1', '--groups_csv=', '--reps=500'])
    rows = md_rows(read_md(out, 'ablation'))
    assert rows[0][2:6] == ['setting', 'success (%)', 'vs DreamHIQL (points)', 'R on D_high (last step)']
    by = {r[2]: r for r in rows[1:]}
    assert list(by) == ['HIQL on D_high', 'DreamHIQL (the paper)', 'mix=advantage', 'novelty=constant (R = 0.2)']
    assert by['HIQL on D_high'][3:6] == ['30.0 [20.0, 40.0] (n=2)', '-40.0', '—']
    assert by['DreamHIQL (the paper)'][3:7] == ['70.0 [60.0, 80.0] (n=2)', '—', '0.2 ± 0.1', '0.5 ± 0']
    assert by['mix=advantage'][4:6] == ['-20.0', '0.2 ± 0']
    assert by['novelty=constant (R = 0.2)'][4] == '+10.0'
    table = tables.read_table_csv(os.path.join(out, 'ablation.csv'))
    assert [(r['setting'], r['r_high_mean']) for r in table][1:] == [('DreamHIQL (the paper)', '0.2'),
                                                                    ('mix=advantage', '0.2'),
                                                                    ('novelty=constant (R = 0.2)', '0.4')]
    # Table 1's DreamHIQL cell is the paper's setting alone, with no note of other matching settings
    t1 = read_md(out, 'table1')
    assert '70.0 [60.0, 80.0] (n=2)' in t1 and 'settings match' not in t1


@pytest.mark.e2e
def test_ablation_script_reads_the_committed_constant_and_adds_xy_on_ant_mazes(tmp_path):
    env = dict(os.environ, DRY_RUN='1', SEEDS='0', SCALE='cpu', SAVE_DIR=str(tmp_path), PYTHON=sys.executable)
    script = os.path.join(REPO, 'scripts', 'sweeps', 'ablation.sh')
    out = subprocess.run(['bash', script], env=dict(env, TASKS='pointmaze-large'), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    # the learned R's mean on D_high states over the committed seeds 0-2 (results/cpu/mechanism_pointmaze-large.md)
    assert '--agent.novelty=constant --agent.novelty_constant=0.185 ' in out.stdout
    assert 'novelty_input' not in out.stdout
    ant = subprocess.run(['bash', script], env=dict(env, TASKS='antmaze-teleport', NOVELTY_CONSTANT='0.03'),
                         capture_output=True, text=True, timeout=60)
    commands = [c for c in ant.stdout.splitlines() if not c.startswith('#')]
    assert ant.returncode == 0 and len(commands) == 7 and '--agent.novelty_input=xy' in commands[-1]
    missing = subprocess.run(['bash', script], env=dict(env, TASKS='antmaze-teleport', CONSTANT_SEEDS='0 7'),
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and 'sd7/train.csv is missing' in missing.stderr and missing.stdout == ''
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize('steps,expected', [(None, 'on'), (0, 'off'), (32, 'on'), (33, '33 updates'), ('absent', None)])
def test_warmup_setting_of_a_group(steps, expected):
    """'on' is one pass over D_high (ceil(1000 / 32) = 32 updates here) or the unfilled placeholder."""
    sig = dict(train_transitions=1000, **{'agent.batch_size': 32})
    if steps != 'absent':
        sig['agent.warmup_steps'] = steps
    assert tables.Group(TASK, 'dream_hiql', sig, [], [], []).warmup == expected


def test_long_table_compares_the_arms_along_training_beside_the_shorter_preset(tmp_path):
    """--table=long: the tasks with cpu_long runs, each at every preset given (the 50k cpu runs beside the 250k
    ones); success along training with intervals (3 seeds: [min, max], as in Table 1's test), the difference at each
    evaluation, DreamHIQL's R and explore share along training, and the figure's lines are those numbers."""
    root, out = str(tmp_path / 'runs'), str(tmp_path / 'out')
    steps = [1, 100, 200, 300, 400]
    hiql = {0: [0.0, 0.1, 0.2, 0.3, 0.4], 1: [0.0, 0.1, 0.2, 0.2, 0.3], 2: [0.0, 0.2, 0.2, 0.4, 0.5]}
    dream = {0: [0.0, 0.2, 0.3, 0.5, 0.6], 1: [0.0, 0.1, 0.4, 0.5, 0.6], 2: [0.0, 0.3, 0.3, 0.6, 0.7]}
    for seed in range(3):
        make_run(root, f'long__hiql__sd{seed}', seed, hiql[seed], steps, preset='cpu_long')
        run = make_run(root, f'long__dream__sd{seed}', seed, dream[seed], steps, agent=DREAM_CONFIG, mode='decoupled',
                       preset='cpu_long')
        write_train_csv(run, [{'step': s, 'training/novelty/r_high': 0.01 * (seed + 1), 'training/novelty/r_low': 0.5,
                               'training/low_actor/explore_share': s / 1000} for s in steps])
        make_run(root, f'short__hiql__sd{seed}', seed, [0.0, 0.1, 0.2], [1, 200, 400], preset='cpu')  # another preset
    make_run(root, 'other__hiql__sd0', 0, [0.0, 0.5], [1, 400], preset='cpu', env_name='pointmaze-medium-navigate-v0')
    with pytest.MonkeyPatch.context() as mp:
        figures = recording_figures(mp)
        aggregate.main([root, f'--out_dir={out}', '--table=long', '--groups_csv=', '--reps=500'])
    text = read_md(out, 'long')
    rows = md_rows(text)
    assert rows[0] == ['task', 'preset', 'HIQL on D_high', 'DreamHIQL']
    assert [r[:2] for r in rows[1:]] == [[TASK, 'cpu'], [TASK, 'cpu_long']]  # pointmaze has no cpu_long run: left out
    # last three evaluations per seed: HIQL 0.3, 0.2333, 0.3667 (mean 30.0); DreamHIQL 0.4667, 0.5, 0.5333 (50.0)
    assert rows[2][2].startswith('30.0 [23.3, 36.7] (n=3)') and rows[2][3].startswith('50.0 [46.7, 53.3] (n=3)')
    assert rows[1][3].startswith('— · paper') and rows[1][2].startswith('20.0 [20.0, 20.0] (n=3)')  # final-evaluation rule
    along = md_rows(text.split('## Along training', 1)[1])
    assert along[0] == ['task', 'update', 'HIQL on D_high', 'DreamHIQL', 'difference']
    assert [r[1] for r in along[1:]] == ['1', '100', '200', '300', '400']
    assert along[-1][2:] == ['40.0 [30.0, 50.0]', '63.3 [60.0, 70.0]', '+23.3']
    assert along[2][2:] == ['13.3 [10.0, 20.0]', '20.0 [10.0, 30.0]', '+6.7']
    mech = md_rows(text.split('## Mechanism along training', 1)[1])
    assert mech[0] == ['task', 'update', 'R on D_high', 'R on D_low', 'explore share']
    assert mech[-1] == [TASK, '400', '0.020 ± 0.008', '0.500 ± 0.000', '0.400 ± 0.000']
    # P(DreamHIQL > HIQL on D_high) on the cpu_long row: every DreamHIQL seed above every HIQL seed
    improvement = md_rows(text.split('## Probability of improvement', 1)[1])
    assert improvement[1][:2] == ['DreamHIQL vs HIQL on D_high', f'{TASK} (cpu_long)'] and improvement[1][4].startswith('1.00')
    # the figure: both arms' means and bands, the paper's dashed lines, DreamHIQL's R and explore share
    success_ax, mech_ax = figures[f'long_{TASK}.png'].axes
    lines = {line.get_label(): line for line in success_ax.get_lines()}
    np.testing.assert_allclose(lines['HIQL on D_high (n=3)'].get_ydata(), [0.0, 40 / 3, 20.0, 30.0, 40.0])
    np.testing.assert_allclose(lines['DreamHIQL (n=3)'].get_xdata(), steps)
    assert lines['DreamHIQL, paper (1M updates)'].get_ydata()[0] == pytest.approx(
        __import__('tools.paper_tables', fromlist=['x']).PAPER_TABLE3[(TASK, 'dream_hiql')])
    np.testing.assert_allclose([line.get_ydata()[-1] for line in mech_ax.get_lines()], [0.02, 0.5, 0.4])
    curve_rows = tables.read_table_csv(os.path.join(out, 'long.csv'))
    assert [(r['agent'], r['step'], r['mean']) for r in curve_rows][-1] == ('dream_hiql', '400', '63.3333')
