"""Tests of the didactic examples (didactic/): Lemma 1, the 1-D random walk, the 2-D example.

All settings are small (the whole file runs in a few seconds on one core) and every random draw
comes from a seeded np.random.default_rng, so the tests are deterministic.
"""

import os
import subprocess
import sys

import matplotlib.image as mimage
import numpy as np
import pytest

from didactic import optimal_weight as ow
from didactic import random_walk_1d as rw
from didactic import value_estimation_2d as v2
from tests.helpers import saved_figures

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def random_constants(rng):
    """n1, n2, c1, c2, d1, d2 drawn from a broad range (biases of either sign)."""
    n1, n2 = (int(x) for x in rng.integers(5, 2000, 2))
    c1, c2 = rng.uniform(-2.0, 2.0, 2)
    d1, d2 = rng.uniform(0.1, 3.0, 2)
    return n1, n2, c1, c2, d1, d2


# ----------------------------------------------------------------------------- Lemma 1

@pytest.mark.parametrize('draw', range(8))
def test_w_star_equals_numerical_minimiser(draw):
    consts = random_constants(np.random.default_rng(100 + draw))
    closed = ow.w_star(*consts)
    numerical = ow.numerical_w_star(*consts)
    assert abs(closed - numerical) < 1e-6
    n1, n2 = consts[:2]
    assert abs(ow.w_star_p(n1 / n2, *consts[2:]) - closed) < 1e-10  # p-form = (n1, n2)-form
    # Over [0, 1] (Eq. 6) the convex quadratic's minimiser is the clipped vertex.
    assert abs(ow.numerical_w_star(*consts, constrained=True) - np.clip(closed, 0, 1)) < 1e-6


def test_numerical_minimiser_is_generic():
    # A non-quadratic convex function whose minimum lies outside the first search interval.
    assert abs(ow.numerical_minimiser(lambda w: np.cosh(w - 12.5)) - 12.5) < 1e-6
    assert ow.numerical_minimiser(lambda w: (w - 5.0) ** 2, 0.0, 1.0, constrained=True) == 1.0


def test_paper_eq10_is_not_the_minimiser_of_eq7():
    # Symmetric estimators (same n, c, d): by symmetry the optimum is 0.5; the printed Eq. 10
    # gives d / (2 (c^2 + d)) = 0.25.
    assert ow.numerical_w_star(100, 100, 1.0, 1.0, 1.0, 1.0) == pytest.approx(0.5, abs=1e-9)
    assert ow.w_star_paper_eq10(100, 100, 1.0, 1.0, 1.0, 1.0) == pytest.approx(0.25)
    # The printed form coincides with the minimiser when the low-quality bias is zero.
    rng = np.random.default_rng(7)
    for _ in range(5):
        n1, n2, c1, _, d1, d2 = random_constants(rng)
        assert ow.w_star_paper_eq10(n1, n2, c1, 0.0, d1, d2) == pytest.approx(
            ow.numerical_w_star(n1, n2, c1, 0.0, d1, d2), abs=1e-6)


def test_simulated_estimators_have_the_lemmas_bias_and_variance():
    rng = np.random.default_rng(3)
    n1, n2, c1, c2, d1, d2 = 40, 160, 0.8, 2.0, 1.5, 3.0
    v_high, v_low = ow.simulate_estimators(rng, n1, n2, c1, c2, d1, d2, 20000)
    b_high, b_low, e_high, e_low = ow.bias_variance_terms(n1, n2, c1, c2, d1, d2)
    assert abs(v_high.mean() - b_high) < 4 * np.sqrt(e_high / v_high.size)
    assert abs(v_low.mean() - b_low) < 4 * np.sqrt(e_low / v_low.size)
    assert v_high.var() == pytest.approx(e_high, rel=0.05)
    assert v_low.var() == pytest.approx(e_low, rel=0.05)


def test_monte_carlo_mse_is_lowest_at_w_star():
    rng = np.random.default_rng(11)
    # Constants with w* well away from 0, 0.5 and 1 so that a wrong w* would show.
    # (Eq. 7 puts the MSE at w = 0, 0.5, 1 about 10 standard errors above the MSE at w*.)
    n1, n2, c1, c2, d1, d2 = 100, 100, 0.3, 1.0, 1.0, 1.0
    w_opt = ow.w_star(n1, n2, c1, c2, d1, d2)
    assert min(abs(w_opt - w) for w in (0.0, 0.5, 1.0)) > 0.15
    v_high, v_low = ow.simulate_estimators(rng, n1, n2, c1, c2, d1, d2, 20000)
    mse_opt, se_opt = ow.monte_carlo_mse(v_high, v_low, w_opt)
    for w in (0.0, 0.5, 1.0):
        assert mse_opt <= ow.monte_carlo_mse(v_high, v_low, w)[0] + se_opt
    # The Monte-Carlo MSE agrees with Eq. 7 at w*, and its own argmin is close to w*.
    terms = ow.bias_variance_terms(n1, n2, c1, c2, d1, d2)
    assert abs(mse_opt - ow.mse_of_weight(w_opt, *terms)) < 3 * se_opt
    assert abs(ow.monte_carlo_w_star(v_high, v_low) - w_opt) < 0.05


# ----------------------------------------------------------------------------- 1-D random walk

def test_walks_stop_at_the_ends_and_stay_inside():
    rng = np.random.default_rng(0)
    n = 6
    positions, valid = rw.simulate_walks(rng, n, 50, 0.5, num_repeats=4)
    assert positions.shape == valid.shape == (4, 50, 2 * n + 1)
    assert np.all(np.abs(positions[valid]) <= n)
    assert np.all(positions[..., 0] == 0) and np.all(valid[..., 0])
    # A walk is valid up to and including its first arrival at an end, and not after.
    for walk, mask in zip(positions.reshape(-1, 2 * n + 1), valid.reshape(-1, 2 * n + 1)):
        at_end = np.abs(walk) == n
        t_last = np.argmax(at_end) if at_end.any() else 2 * n
        np.testing.assert_array_equal(mask, np.arange(2 * n + 1) <= t_last)
    # p = 1: straight to the right end in n steps, one visit to each of states 0..n.
    positions, valid = rw.simulate_walks(rng, n, 3, 1.0)
    counts = rw.visit_counts(positions, valid, n)[0]
    np.testing.assert_array_equal(counts, [0] * n + [3] * (n + 1))


def test_estimates_and_combination():
    rng = np.random.default_rng(1)
    n = 5
    positions, valid = rw.simulate_walks(rng, n, 200, 1.0)  # states 0..n, 200 visits each
    est, counts = rw.estimate_values(np.random.default_rng(2), positions, valid, n, v_true=3.0, sigma=1.0)
    np.testing.assert_array_equal(counts[0], [0] * n + [200] * (n + 1))
    assert np.all(np.abs(est[0, n:] - 3.0) < 4.0 / np.sqrt(200))   # means of observations
    # Unvisited states get noise-only guesses that do not see V: the same draws with V = 10 leave them
    # unchanged and move every visited state's mean by exactly 10 - 3.
    est10, _ = rw.estimate_values(np.random.default_rng(2), positions, valid, n, v_true=10.0, sigma=1.0)
    np.testing.assert_array_equal(est10[0, :n], est[0, :n])
    np.testing.assert_allclose(est10[0, n:] - est[0, n:], 7.0, rtol=1e-9)
    combined = rw.combine_estimates(np.array([1.0, 2.0, 3.0]), np.array([5, 0, 2]),
                                    np.array([9.0, 8.0, 7.0]), np.array([1, 4, 2]))
    np.testing.assert_array_equal(combined, [1.0, 8.0, 3.0])    # more visits wins, ties -> 1


@pytest.mark.parametrize('p2', [0.3, 0.5, 0.8])
def test_combined_mse_below_both_policies(p2):
    # The default setting of random_walk_1d (n=10, N=20, sigma=1, V=1, p1=0.8; the paper gives
    # no numbers), with fewer repeats.
    rng = np.random.default_rng(21)
    out = rw.mse_for_setting(rng, n=10, num_walks=20, sigma=1.0, p1=0.8, p2=p2, v_true=1.0,
                             num_repeats=2000)
    assert out['combined'] < out['policy1'] and out['combined'] < out['policy2']
    for key in ('comb_minus_1', 'comb_minus_2'):  # paired, same repeats
        assert out[key] + 2 * out[key + '_se'] < 0.0


def test_each_estimator_mse_shrinks_as_N_grows():
    rng = np.random.default_rng(5)
    mses = [rw.mse_for_setting(rng, n=10, num_walks=num_walks, sigma=1.0, p1=0.8, p2=0.4,
                               v_true=1.0, num_repeats=1000) for num_walks in (2, 10, 50)]
    for key in ('policy1', 'policy2', 'combined'):
        values = [m[key] for m in mses]
        ses = [m[key + '_se'] for m in mses]
        for small, large, se_small, se_large in zip(values, values[1:], ses, ses[1:]):
            assert large + 2 * se_large < small - 2 * se_small, (key, values)


# ----------------------------------------------------------------------------- 2-D example

def test_ground_truth_is_zero_in_goal_and_decreases_away():
    truth = v2.ground_truth_values(10, np.array([5.0, 5.0]), 1.0, 0.9)
    assert truth[4, 4] == truth[5, 5] == 0.0
    assert truth[0, 0] < truth[2, 2] < truth[4, 4]
    assert truth.min() >= -1.0 / (1.0 - 0.9)


def test_shortest_path_values_dominate_monte_carlo():
    # The in-data shortest path from a cell is never longer than an observed path, so its value
    # is >= every Monte-Carlo return sample of that cell.
    rng = np.random.default_rng(2)
    goal = np.array([7.0, 7.0])
    traj = v2.simulate_trajectories(rng, 30, 10.0, 10, goal, 1.0, 200)
    v_mc, n_mc = v2.mc_estimate(*traj, 10, 0.95)
    v_sp, n_sp = v2.shortest_path_estimate(*traj, 10, 0.95)
    both = n_mc > 0
    assert both.any()
    assert np.all(n_sp[both] >= n_mc[both])
    assert np.all(v_sp[both] >= v_mc[both] - 1e-12)
    truth = v2.ground_truth_values(10, goal, 1.0, 0.95)
    # A step crosses at most one cell per axis, so no in-data path beats the optimal value.
    assert np.all(v_sp[n_sp > 0] <= truth[n_sp > 0] + 1e-9)


def test_noise_free_expert_is_optimal():
    rng = np.random.default_rng(4)
    goal = np.array([8.0, 3.0])
    positions, t_end, reached = v2.simulate_trajectories(rng, 10, 0.0, 12, goal, 1.0, 50)
    assert reached.all()
    cheb = np.abs(positions[:, 0] - goal).max(axis=1)
    np.testing.assert_array_equal(t_end, np.ceil(np.maximum(cheb - 1.0, 0.0)))


def test_count_weighted_combination():
    rng = np.random.default_rng(0)
    v_e, n_e = np.array([[1.0, np.nan, np.nan]]), np.array([[3, 0, 0]])
    v_s, n_s = np.array([[5.0, 2.0, np.nan]]), np.array([[1, 4, 0]])
    out = v2.combine_by_counts(rng, v_e, n_e, v_s, n_s, gamma=0.9)
    assert out[0, 0] == pytest.approx(2.0) and out[0, 1] == pytest.approx(2.0)
    assert -10.0 <= out[0, 2] <= 0.0


# ----------------------------------------------------------------------------- the figures' data

# Each script at small settings: the command line's flags and the same settings for its run().
V2_CONFIG = dict(grid_size=6, goal=(4.0, 4.0), goal_radius=1.0, expert_noise=1.0, suboptimal_noise=10.0,
                 num_expert=3, num_suboptimal=3, horizon=15, gamma=0.95)
SCRIPTS = {
    'didactic.optimal_weight': (
        ['--p_values=0.5,2', '--num_trials=200', '--num_plot_p=20', '--n2=20'],
        lambda out: ow.run(1.0, 1.0, 1.0, 1.0, 20, [0.5, 2.0], 200, 0.01, 100.0, 20, 0, out),
        ['optimal_weight.png']),
    'didactic.random_walk_1d': (
        ['--n=4', '--N=3', '--p2_values=0.2,0.8', '--num_repeats=5'],
        lambda out: rw.run(4, 3, 1.0, 1.0, 0.8, [0.2, 0.8], 5, 0, out),
        ['random_walk_1d.png']),
    'didactic.value_estimation_2d': (
        ['--grid_size=6', '--goal_x=4', '--goal_y=4', '--num_expert=3', '--num_suboptimal=3', '--horizon=15',
         '--num_repeats=2'],
        lambda out: v2.run(V2_CONFIG, ['mc', 'shortest_path'], 2, 0, out),
        ['value_estimation_2d_mc.png', 'value_estimation_2d_shortest_path.png']),
}


def labelled(ax, prefix):
    return [line for line in ax.get_lines() if line.get_label().startswith(prefix)]


def check_optimal_weight(figs, rows):
    """Left: w*(p) of each setting (Eq. 7's minimiser and paper Eq. 11) on the p grid, and the numerical
    minimiser at the marker p; right: Eq. 7's MSE(w) at p = 4 and the two w* lines."""
    left, right = figs['optimal_weight.png'].axes[:2]
    ps, marker_ps = np.geomspace(0.01, 100.0, 20), np.geomspace(0.01, 100.0, 9)
    settings = [(1.0, 1.0, 1.0, 1.0), (0.0, 0.0, 1.0, 1.0), (2.0, 2.0, 1.0, 1.0)]
    ours, paper = labelled(left, 'w* (Eq. 7 minimiser)'), labelled(left, 'paper Eq. 11')
    markers = [line for line in left.get_lines() if line.get_marker() == 'o' and len(line.get_xdata())]
    assert len(ours) == len(paper) == len(markers) == 3
    for consts, a, b, m in zip(settings, ours, paper, markers):
        np.testing.assert_allclose(a.get_xdata(), ps)
        np.testing.assert_allclose(a.get_ydata(), ow.w_star_p(ps, *consts), rtol=1e-12)
        np.testing.assert_allclose(b.get_ydata(), ow.w_star_paper_eq11(ps, *consts), rtol=1e-12)
        np.testing.assert_allclose(m.get_xdata(), marker_ps)
        np.testing.assert_allclose(m.get_ydata(), [ow.numerical_w_star(p * 20, 20, *consts) for p in marker_ps])
    (mse,) = labelled(right, 'Eq. 7')
    ws = np.linspace(-0.5, 1.5, 201)
    np.testing.assert_allclose(mse.get_xdata(), ws)
    np.testing.assert_allclose(mse.get_ydata(), ow.mse_of_weight(ws, *ow.bias_variance_terms(80, 20, 1, 1, 1, 1)))
    (w_line,) = labelled(right, 'w* ours')
    np.testing.assert_allclose(w_line.get_xdata(), [ow.w_star(80, 20, 1, 1, 1, 1)] * 2)
    (eq10,) = labelled(right, 'paper Eq. 10')
    np.testing.assert_allclose(eq10.get_xdata(), [ow.w_star_paper_eq10(80, 20, 1, 1, 1, 1)] * 2)


def check_random_walk(figs, rows):
    """Left: each estimator's MSE +- s.e. against p2, as the returned rows hold them; right: the visit counts."""
    left, right = figs['random_walk_1d.png'].axes[:2]
    assert len(left.containers) == 3
    for container, name in zip(left.containers, ('policy1', 'policy2', 'combined')):
        line = container.lines[0]
        np.testing.assert_allclose(np.asarray(line.get_xdata(), float), [r['p2'] for r in rows])
        np.testing.assert_allclose(np.asarray(line.get_ydata(), float), [r[name] for r in rows])
        bar = container.lines[2][0].get_segments()  # the error bars: from m - se to m + se
        np.testing.assert_allclose([seg[1, 1] - seg[0, 1] for seg in bar], [2 * r[name + '_se'] for r in rows])
    lines = right.get_lines()
    np.testing.assert_allclose(lines[0].get_xdata(), np.arange(-4, 5))
    np.testing.assert_allclose(lines[0].get_ydata(), rows[0]['counts1'])
    np.testing.assert_allclose([line.get_ydata() for line in lines[1:]], [r['counts2'] for r in rows])


def check_value_2d(figs, per_repeat):
    """The ground-truth map, each map's MSE in its title against what is drawn, and the MSE bars."""
    truth = v2.ground_truth_values(6, np.array(V2_CONFIG['goal']), 1.0, 0.95)
    for name in ('mc', 'shortest_path'):
        fig = figs[f'value_estimation_2d_{name}.png']
        maps = fig.axes[:4]
        np.testing.assert_array_equal(maps[0].images[0].get_array(), truth.T)
        for ax in maps[1:]:
            drawn = np.asarray(ax.images[0].get_array()).T
            assert drawn.shape == truth.shape
            assert f'MSE {v2.mse(drawn, truth):.2f} (repeat 0)' in ax.get_title()
        (bars,) = [ax for ax in fig.axes if ax.patches]
        heights = [patch.get_height() for patch in bars.patches]
        np.testing.assert_allclose(heights, [per_repeat[name][k].mean() for k in ('expert', 'suboptimal',
                                                                                   'combined')])


CHECKS = {'didactic.optimal_weight': check_optimal_weight, 'didactic.random_walk_1d': check_random_walk,
          'didactic.value_estimation_2d': check_value_2d}


@pytest.mark.parametrize('module', sorted(SCRIPTS))
def test_figures_plot_what_the_scripts_computed(tmp_path, module):
    _, run, pngs = SCRIPTS[module]
    with saved_figures() as figs:
        result, paths = run(str(tmp_path))
    assert sorted(figs) == sorted(pngs) and paths == [str(tmp_path / p) for p in pngs]
    CHECKS[module](figs, result)


# ----------------------------------------------------------------------------- smoke: the scripts

@pytest.mark.parametrize('module', sorted(SCRIPTS))
@pytest.mark.e2e
def test_script_runs_end_to_end(tmp_path, module):
    """The command line draws the same pictures as run() with the same settings (whose data the test above
    checks), pixel for pixel."""
    flags, run, pngs = SCRIPTS[module]
    env = dict(os.environ, MPLBACKEND='Agg')
    result = subprocess.run([sys.executable, '-m', module, f'--out_dir={tmp_path / "cli"}', *flags],
                            cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    with saved_figures() as figs:
        values, _ = run(str(tmp_path / 'here'))
    CHECKS[module](figs, values)
    for name in pngs:
        np.testing.assert_array_equal(mimage.imread(tmp_path / 'cli' / name), mimage.imread(tmp_path / 'here' / name))
