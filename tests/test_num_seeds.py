"""``--num_seeds=2`` where it matters most, DreamHIQL: its dual sampler (a D_high batch and a D_low batch per
seed) under vmap gives each seed what a single-seed run gives it, and a two-seed run that dies right after
its rolling checkpoints resumes to the numbers of a run that never stopped. main.py runs inside the test
process; the end-to-end tier, since each vmapped DreamHIQL compiles a program of its own."""

import jax
import numpy as np
import pytest

from tests.helpers import run_main
from tests.test_reliability import Killed, assert_same_tree, final_params
from utils.log_utils import read_csv

pytestmark = pytest.mark.e2e
STEPS = 40


def flags(data_dir, save_dir, *extra):
    return [f'--dataset_dir={data_dir}', f'--save_dir={save_dir}', '--agent=agents/dream_hiql.py',
            '--suboptimal_transitions=300', f'--train_steps={STEPS}', '--log_interval=10',
            f'--eval_interval={STEPS // 2}', f'--save_interval={STEPS}', *extra]


def run(*args):
    proc = run_main(*args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def logs(run_dir, name):
    return [{k: v for k, v in r.items() if not k.startswith('time/')} for r in read_csv(str(run_dir / name))]


def test_two_vmapped_dream_hiql_seeds_match_two_single_seed_runs(pointmaze_pair_dir, tmp_path):
    for seed in (1, 2):
        run(*flags(pointmaze_pair_dir, tmp_path, f'--seed={seed}', f'--run_name=single{seed}'))
    run(*flags(pointmaze_pair_dir, tmp_path, '--seed=1', '--num_seeds=2', '--run_name=multi'))
    for seed in (1, 2):
        single, vmapped = tmp_path / 'Debug' / f'single{seed}', tmp_path / 'Debug' / f'multi_sd{seed:03d}'
        for name in ('train.csv', 'eval.csv'):
            a, b = logs(single, name), logs(vmapped, name)
            assert [r['step'] for r in a] == [r['step'] for r in b] and a[0].keys() == b[0].keys(), name
            for row_a, row_b in zip(a, b):
                for key in row_a:  # vmapped and single programs differ in float rounding only
                    np.testing.assert_allclose(row_b[key], row_a[key], rtol=1e-3, atol=1e-4, err_msg=f'{name} {key}')
        params = [final_params(d, STEPS) for d in (single, vmapped)]
        assert params[0].keys() == params[1].keys()
        # Every module, DreamHIQL's V_explore and R(s) included. The vmapped program rounds differently, and where
        # a gradient is near zero its sign can flip, so Adam moves that parameter a step (lr 3e-4) the other way:
        # a few parameters differ by a step or two. Another batch (a seed's D_high or D_low draws mixed up) would
        # move most parameters apart.
        for name in params[0]:
            x, y = (np.concatenate([np.ravel(leaf) for leaf in jax.tree_util.tree_leaves(p[name])]) for p in params)
            apart = np.abs(y - x) > 1e-4 + 1e-3 * np.abs(x)
            assert apart.mean() <= 0.02 and np.abs(y - x).max() < 2e-3, (name, apart.mean(), np.abs(y - x).max())
    # the two seeds are two different runs, not one copied twice
    assert logs(tmp_path / 'Debug' / 'multi_sd001', 'train.csv') != logs(tmp_path / 'Debug' / 'multi_sd002', 'train.csv')


def test_killed_two_seed_run_resumes_to_the_numbers_of_an_unstopped_one(pointmaze_pair_dir, tmp_path, monkeypatch):
    from utils import run_dir as rundir
    run(*flags(pointmaze_pair_dir, tmp_path, '--seed=1', '--num_seeds=2', '--run_name=ref'))
    save_rolling, saved = rundir.save_rolling, []

    def save_then_die(agent, run_dir, step, *args):  # dies once both seeds' checkpoints of step 20 are written
        save_rolling(agent, run_dir, step, *args)
        saved.append(step)
        if saved.count(STEPS // 2) == 2:
            raise Killed
    monkeypatch.setattr(rundir, 'save_rolling', save_then_die)
    with pytest.raises(Killed):
        run_main(*flags(pointmaze_pair_dir, tmp_path, '--seed=1', '--num_seeds=2', '--run_name=killed'))
    monkeypatch.setattr(rundir, 'save_rolling', save_rolling)
    resumed = run(*flags(pointmaze_pair_dir, tmp_path, '--seed=1', '--num_seeds=2', '--run_name=killed', '--resume'))
    assert f'Resuming from step {STEPS // 2}' in resumed.stdout
    for seed in (1, 2):
        ref, killed = tmp_path / 'Debug' / f'ref_sd{seed:03d}', tmp_path / 'Debug' / f'killed_sd{seed:03d}'
        assert_same_tree(final_params(ref, STEPS), final_params(killed, STEPS))
        for name in ('train.csv', 'eval.csv'):
            assert logs(killed, name) == logs(ref, name), (seed, name)
