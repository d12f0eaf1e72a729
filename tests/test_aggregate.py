"""The results layer on hand-made run directories: the runs as one DataFrame, the per-seed rule, groups, the
rendered tables (cells, P(X > Y), per seed, notes, unfinished runs) with numbers computed by hand."""

import csv
import io
import json
import os

import pytest

from tools import aggregate, export_runs, frame, render
from tools.runs import find_run_dirs, run_status

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASK = 'antmaze-teleport-navigate-v0'
HIQL_CONFIG = dict(agent_name='hiql', batch_size=32, discount=0.99, high_alpha=3.0, low_alpha=3.0,
                   value_hidden_dims=[32, 32])
DREAM_CONFIG = dict(HIQL_CONFIG, agent_name='dream_hiql', decoupled_datasets=True, a_minus=0.0, a_plus=0.5,
                    warmup_steps=32)  # one pass over 1000 D_high transitions at batch 32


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


def md_section(text, heading):
    """The Markdown table rows (cells, header first) under ``## heading`` (or the first table, heading None)."""
    lines = (text.split(f'## {heading}\n', 1)[1] if heading else text).split('\n## ', 1)[0].splitlines()
    rows = [[c.strip() for c in line.strip('|').split('|')] for line in lines if line.startswith('|')]
    return [r for r in rows if not set(''.join(r)) <= set('-: ')]


def test_the_frame_and_the_per_seed_rule(runs_root):
    """A row per run and step; last three evaluations after step 1 when three (HIQL), else the final one."""
    fr = frame.load_frame(find_run_dirs([runs_root]))
    runs = frame.score_runs(fr).set_index('path')
    hiql = runs.loc[os.path.join(runs_root, 'table1_tiny', f'{TASK}__hiql__sd1')]
    assert (hiql.score, hiql.rule) == (pytest.approx(0.5), 'last3')  # (0.3 + 0.5 + 0.7) / 3
    dream = runs.loc[os.path.join(runs_root, 'table1_tiny', f'{TASK}__dream_hiql__sd0')]
    assert (dream.score, dream.rule) == (pytest.approx(0.9), 'final')
    # eval_episodes 2, one task at p = 0.9: the binomial s.e. sqrt(0.9 * 0.1 / 2)
    assert dream.se == pytest.approx((0.09 / 2) ** 0.5)
    assert set(fr.status) == {'finished', 'unfinished', 'missing'} and len(fr[fr.path == hiql.name]) == 5


def test_groups_hand_computed_and_a_new_entry_joins_the_old_runs(runs_root, tmp_path):
    groups = frame.group_runs(frame.score_runs(frame.load_frame(find_run_dirs([runs_root]))))
    hiql = groups[groups.agent == 'hiql'].iloc[0]
    assert hiql.setting == 'batch_size=32, value_hidden_dims=32x32'  # away from agents/hiql.py's defaults
    assert hiql.seeds == (0, 1, 2) and hiql.scores == pytest.approx((0.6, 0.5, 0.6))  # hiql_dup: seed 0 again
    assert hiql['mean'] == pytest.approx(17 / 30) and len(hiql.dropped) == 1
    # a run logged before DreamHIQL had `mix` (no such entry in its flags.json) ran at its default: same group
    old = json.load(open(os.path.join(runs_root, 'table1_tiny', f'{TASK}__dream_hiql__sd0', 'flags.json')))
    old['agent'].pop('mix', None)
    new = dict(old, agent=dict(old['agent'], mix='value'))
    for name, meta in (('a', old), ('b', new)):
        os.makedirs(tmp_path / name)
        json.dump(dict(meta, flags=dict(meta['flags'], seed=ord(name))), open(tmp_path / name / 'flags.json', 'w'))
        open(tmp_path / name / 'eval.csv', 'w').write('step,evaluation/overall_success\n1,0\n400,0.5\n')
    joined = frame.group_runs(frame.score_runs(frame.load_frame(find_run_dirs([str(tmp_path)]))))
    assert len(joined) == 1 and joined.n[0] == 2
    new['agent']['mix'] = 'advantage'
    json.dump(new, open(tmp_path / 'b' / 'flags.json', 'w'))
    split = frame.group_runs(frame.score_runs(frame.load_frame(find_run_dirs([str(tmp_path)]))))
    assert sorted(split.setting) == [s for s in sorted(split.setting)] and 'mix=advantage' in split.setting.iloc[-1]


@pytest.fixture(scope='module')
def aggregated(runs_root, tmp_path_factory):
    out = tmp_path_factory.mktemp('out')
    aggregate.main([runs_root, f'--out_dir={out}', '--table=all'])  # every declaration, even with no runs for it
    return out


def test_table3_cells_per_seed_and_improvement(aggregated):
    text = (aggregated / 'table3.md').read_text()
    grid = md_section(text, None)
    assert grid[0] == ['task', 'preset', 'Baseline: HIQL on D_high + D_low merged', 'Ablation: HIQL on D_high only',
                       'Ours: DreamHIQL']
    # HIQL (0.6, 0.5, 0.6): three seeds, so the interval is [min, max]; DreamHIQL (0.9, 0.8, 0.7); merged one seed
    assert grid[1] == [TASK, 'tiny', '40.0 (n=1) · paper 48.8', '56.7 [50.0, 60.0] (n=3) · paper 47.15',
                       '80.0 [70.0, 90.0] (n=3) · paper 51.65']
    per_seed = md_section(text, 'Per seed')
    assert per_seed[1][3:5] == ['56.7 [50.0, 60.0] (60.0, 50.0, 60.0)', '80.0 [70.0, 90.0] (90.0, 80.0, 70.0)']
    improvement = md_section(text, 'Probability of improvement')
    # every DreamHIQL seed above every HIQL seed: P = 1 in every resample; exact p = 2 / C(6, 3) = 0.10
    assert improvement[1] == ['DreamHIQL vs HIQL on D_high', f'{TASK} (tiny)', '3, 3', '+23.3', '1.00 [1.00, 1.00] '
                              '(better)', '0.10', '2']
    assert improvement[2][4] == '1.00 (one seed in an arm: no interval, no verdict)'
    assert 'same seed and setting as a run already in the group; left out' in text
    unfinished = md_section(text, 'Unfinished or missing runs')
    assert sorted(r[1] for r in unfinished[1:]) == ['missing', 'unfinished']


def test_csv_holds_every_number(aggregated):
    rows = list(csv.DictReader(line for line in io.open(aggregated / 'table3.csv') if not line.startswith('#')))
    cell = next(r for r in rows if r['kind'] == 'cell' and r['arm'] == 'DreamHIQL')
    assert (cell['mean'], cell['std'], cell['lo'], cell['hi'], cell['n'], cell['seeds']) == (
        '80', '8.16497', '70', '90', '3', '0 1 2')
    imp = next(r for r in rows if r['kind'] == 'improvement' and r['versus'] == 'HIQL on D_high')
    assert (imp['point'], imp['p'], imp['mean']) == ('1', '0.1', '23.3333')
    runs_csv = list(csv.DictReader(line for line in io.open(aggregated / 'runs.csv') if not line.startswith('#')))
    assert {r['agent'] for r in runs_csv} == {'hiql', 'dream_hiql', 'hiql_merged'}


def test_table2_and_fig3_pick_their_arms(aggregated):
    t2 = md_section((aggregated / 'table2.md').read_text(), None)
    assert [r[2] for r in t2[1:]] == ['on', 'off']  # warm-up on (one pass) and off (0 updates)
    # columns: all of this D_low (1000 transitions: Table 1's DreamHIQL), then the cut at 100k with the paper's
    assert t2[1][3:5] == ['80.0 [70.0, 90.0] (n=3)', '50.0 (n=1) · paper 50.95']
    assert t2[2][4] == '25.0 (n=1) · paper 41.1'
    f3 = md_section((aggregated / 'fig3.md').read_text(), None)
    assert f3[0][2:] == ['a_plus=0.3', 'a_plus=0.5', 'HIQL on D_high'] and f3[1][2] == '30.0 (n=1)'


def test_seeds_flag_and_unknown_table(runs_root, tmp_path):
    aggregate.main([runs_root, f'--out_dir={tmp_path}', '--table=table3', '--seeds=0'])
    grid = md_section((tmp_path / 'table3.md').read_text(), None)
    assert grid[1][3:] == ['60.0 (n=1) · paper 47.15', '90.0 (n=1) · paper 51.65']
    with pytest.raises(SystemExit, match='unknown --table'):
        aggregate.main([runs_root, f'--out_dir={tmp_path}', '--table=table9'])


def test_run_status_and_export(runs_root, tmp_path):
    t1 = os.path.join(runs_root, 'table1_tiny')
    assert [run_status(os.path.join(t1, f'{TASK}__{n}')) for n in ('hiql__sd0', 'hiql__sd3', 'gcbc__sd0')] == [
        'finished', 'unfinished', 'missing']
    written = export_runs.export_runs([t1], str(tmp_path), finished_only=True)
    assert len(written) == 6 and sorted(os.listdir(written[0])) == ['eval.csv', 'flags.json']
    est = render.stats.Estimate(0.5, 0.25, 0.75)
    assert render.improvement_text(est, 3) == '0.50 [0.25, 0.75] (no detectable difference)'
    assert render.estimate_text(est, 1) == '50.0' and render.num(0.123456789) == '12.3457' and render.num(None) == ''


def test_table2_paired_by_seed_with_identical_networks(tmp_path):
    """Each seed's X - Y, their t interval, the evaluation noise of a difference, and the networks whose logs agree
    to the digit in every seed's pair (a value loss that differs in one seed's pair takes 'value' out)."""
    same = {'training/value/value_loss': '0.5', 'validation/value/value_loss': '0.6', 'training/novelty/r_high': '0.1'}
    arms = (('on', DREAM_CONFIG), ('off', dict(DREAM_CONFIG, warmup_steps=0)),
            ('long', dict(DREAM_CONFIG, warmup_steps=100)))
    for seed, successes in enumerate(((0.6, 0.5, 0.7), (0.4, 0.2, 0.8))):
        for (name, agent), success in zip(arms, successes):
            run = make_run(str(tmp_path / 'runs'), f'{name}__sd{seed}', seed, [0.0, success], [1, 400], agent=agent,
                           mode='decoupled')
            logged = dict(same, step=400, **{'training/low_actor/actor_loss': str(success)})
            logged['validation/value/value_loss'] = '0.61' if (name, seed) == ('long', 1) else '0.6'
            with open(os.path.join(run, 'train.csv'), 'w', newline='') as f:
                csv.writer(f).writerows([list(logged), list(logged.values())])
    aggregate.main([str(tmp_path / 'runs'), f'--out_dir={tmp_path}', '--table=table2'])
    on_off, long_on, long_off = md_section((tmp_path / 'table2.md').read_text(), 'Paired by seed')[1:]
    assert on_off[2:4] == ['0,1', '+10.0, +20.0']
    # mean 15.0, sd 7.07 (ddof=1), t_{0.975, 1} = 12.706: 15.0 +- 63.5; the bootstrap of two values is their range
    assert on_off[4:6] == ['15.0 [-48.5, 78.5] (no detectable difference)', '15.0 [10.0, 20.0]']
    # one task, 2 episodes: seed 0 at 0.6 / 0.5, seed 1 at 0.4 / 0.2 -> sqrt((0.245 + 0.2) / 2) = 47.2 points
    assert on_off[6:] == ['47.2', 'novelty, value'] and long_on[7] == long_off[7] == 'novelty'


def test_long_table_shows_what_the_low_actor_receives_over_the_runs_that_logged_it(tmp_path):
    received = {'step': 400, 'training/low_actor/adv_corr': 0.9, 'training/low_actor/sign_flip': 0.125,
                'training/low_actor/cross_var_share': 0.25}
    for seed in (0, 1):
        make_run(str(tmp_path / 'runs'), f'hiql__sd{seed}', seed, [0.0, 0.5], [1, 400], preset='cpu_long')
        run = make_run(str(tmp_path / 'runs'), f'dream__sd{seed}', seed, [0.0, 0.4], [1, 400], agent=DREAM_CONFIG,
                       mode='decoupled', preset='cpu_long')
        with open(os.path.join(run, 'train.csv'), 'w', newline='') as f:  # seed 1 ran before the metrics existed
            csv.writer(f).writerows([list(received), list(received.values())] if seed == 0 else [['step'], [400]])
    aggregate.main([str(tmp_path / 'runs'), f'--out_dir={tmp_path}', '--table=long'])
    assert md_section((tmp_path / 'long.md').read_text(), 'What the low-level policy receives')[1:] == [
        [TASK, 'DreamHIQL', '1 of 2', '400', '0.900 ± 0.000', '0.125 ± 0.000', '0.250 ± 0.000']]
