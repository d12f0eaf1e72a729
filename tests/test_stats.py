"""tools/stats.py against answers known in closed form or by exact enumeration of the bootstrap distribution.

Each test can fail when the bootstrap is wrong: no resampling gives a zero-width interval, resampling
without replacement gives the point, pooling the tasks' strata changes the two-task interval, and
swapping X and Y flips the probability of improvement; and the vectorised resamples must give rliable's own
digits, to the last bit.
"""

import itertools
import math

import numpy as np
import pytest
from rliable import metrics

from tools import render, stats

REPS = 10_000


def exact_mean_quantiles(values, q=(0.025, 0.975)):
    """Exact quantiles of the bootstrap distribution of the mean of n draws with replacement from ``values``.

    Enumerates the multisets of indices (compositions of n) with their multinomial probabilities.
    """
    values = np.asarray(values, float)
    n = len(values)
    atoms = {}
    for combo in itertools.combinations_with_replacement(range(n), n):
        counts = np.bincount(combo, minlength=n)
        prob = math.factorial(n) / np.prod([math.factorial(c) for c in counts]) / n**n
        mean = round(float(counts @ values) / n, 12)
        atoms[mean] = atoms.get(mean, 0.0) + prob
    xs = np.array(sorted(atoms))
    cdf = np.cumsum([atoms[x] for x in xs])
    return [float(xs[np.searchsorted(cdf, p)]) for p in q]


def test_one_seed_has_no_interval():
    est = stats.interval([0.42])
    assert (est.point, est.lo, est.hi) == (0.42, 0.42, 0.42)


def test_three_seeds_interval_is_min_max():
    """Each all-equal resample has probability 1/27 > 2.5 %, so the percentile interval is [min, max]."""
    est = stats.interval([0.6, 0.5, 0.6])
    assert est.point == pytest.approx(17 / 30)
    assert (est.lo, est.hi) == (0.5, 0.6)
    assert est.text() == '56.7 [50.0, 60.0]'


def test_eight_seeds_match_exact_enumeration():
    values = [0.0, 0.1, 0.2, 0.3, 0.5, 0.6, 0.8, 1.0]
    lo, hi = exact_mean_quantiles(values)
    est = stats.interval(values, reps=REPS)
    assert est.point == pytest.approx(np.mean(values))
    # Monte Carlo error of a 10k-resample percentile here is about 0.003; the atoms are 0.0125 apart.
    assert est.lo == pytest.approx(lo, abs=0.02) and est.hi == pytest.approx(hi, abs=0.02)
    assert hi - lo > 0.3  # a real interval, not a point


def test_stratified_over_tasks():
    """Task A's runs are all 0.5 and task B's are 0, 0.3, 0.9: the mean over tasks is (0.5 + mean_B) / 2, so its
    interval is (0.5 + [0, 0.9]) / 2 = [0.25, 0.7]. Pooling A's and B's runs in one stratum would instead allow
    resamples like (0.5, 0.5, 0.5 | 0.5, 0.5, 0.5) and give a different lower bound."""
    scores = np.array([[0.5, 0.0], [0.5, 0.3], [0.5, 0.9]])
    est = stats.interval(scores)
    assert est.point == pytest.approx(0.45)
    assert (est.lo, est.hi) == pytest.approx((0.25, 0.7))


def test_iqm_trims_a_quarter_each_side():
    values = [0.0, 0.1, 0.2, 0.3, 0.5, 0.6, 0.8, 1.0]  # trims 2 each side: mean of 0.2, 0.3, 0.5, 0.6
    assert stats.interval(values, 'iqm').point == pytest.approx(0.4)
    with pytest.raises(ValueError, match='unknown metric'):
        stats.interval(values, 'median')


def test_probability_of_improvement_closed_form_matches_rliable():
    rng = np.random.default_rng(0)
    for _ in range(100):
        nx, ny, tasks = rng.integers(1, 9), rng.integers(1, 9), rng.integers(1, 4)
        x, y = rng.integers(0, 5, (nx, tasks)) / 4, rng.integers(0, 5, (ny, tasks)) / 4  # many ties
        assert stats.probability_of_improvement(x, y) == pytest.approx(metrics.probability_of_improvement(x, y))


def test_improvement_interval_by_enumeration():
    """X = (1, 2), Y = (1.5, 1.5): resamples of X are (1,1), (1,2), (2,1), (2,2), each 1/4, giving P = 0, 0.5,
    0.5, 1; so the point is 0.5 and the 95 % interval [0, 1]: no detectable difference."""
    est = stats.improvement([1.0, 2.0], [1.5, 1.5])
    assert (est.point, est.lo, est.hi) == (0.5, 0.0, 1.0)
    assert 'no detectable difference' in render.improvement_text(est, 2)


def test_improvement_direction_and_exact_three_by_three():
    x, y = [0.2, 0.5, 0.8], [0.1, 0.4, 0.6]
    # exact bootstrap distribution: every resample of X (27) x every resample of Y (27), equally likely
    draws = [stats.probability_of_improvement(np.array(a)[:, None], np.array(b)[:, None])
             for a in itertools.product(x, repeat=3) for b in itertools.product(y, repeat=3)]
    lo, hi = np.quantile(draws, [0.025, 0.975], method='inverted_cdf')
    # The atoms are k/9. P(P <= 0) = 2.06 % and P(P <= 1/9) = 3.29 % put the 2.5 % quantile inside the atom 1/9,
    # 0.44 points (about three Monte Carlo standard deviations at 10k resamples) from its lower edge; the 97.5 %
    # quantile lies deep in the atom 1 (mass 14 %). So 10k resamples (seed 0) land on the exact bounds.
    assert (lo, hi) == (pytest.approx(1 / 9), 1.0)
    assert np.mean(np.isclose(draws, 0)) == pytest.approx(5 / 243) and np.mean(np.array(draws) <= 1 / 9 + 1e-9) \
        == pytest.approx(8 / 243)
    est = stats.improvement(x, y, reps=REPS)
    assert est.point == pytest.approx(6 / 9)  # pairs with x > y: 0.2>0.1, 0.5>0.1, 0.5>0.4, 0.8>all three
    assert (est.lo, est.hi) == (pytest.approx(1 / 9, abs=1e-12), 1.0)  # a 90 % interval would start at 2/9
    swapped = stats.improvement(y, x, reps=REPS)
    assert swapped.point == pytest.approx(1 - est.point)
    assert (swapped.lo, swapped.hi) == (0.0, pytest.approx(8 / 9, abs=1e-12))  # P(Y > X) = 1 - P(X > Y) per resample
    better = stats.improvement([0.7, 0.8, 0.9], [0.1, 0.2, 0.3])
    assert (better.point, better.lo, better.hi) == (1.0, 1.0, 1.0) and 'better' in render.improvement_text(better, 3)


def test_same_seed_same_digits_and_global_rng_untouched():
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    values = [0.03, 0.17, 0.29, 0.41, 0.52, 0.66, 0.78, 0.95]  # dense atoms: another seed moves a bound
    a = stats.interval(values, reps=2000)
    b = stats.interval(values, reps=2000)
    assert a == b
    assert np.random.random() == before  # the caller's global stream continues where it was
    assert stats.interval(values, reps=2000, seed=1) != a


def test_seeds_to_detect():
    # d = 0.1, pooled variance 0.01 (ddof=1): n = 2 * (1.95996 + 0.84162)^2 * 0.01 / 0.01 = 15.7 -> 16
    x, y = [0.5, 0.6, 0.7], [0.4, 0.5, 0.6]
    assert stats.seeds_to_detect(x, y) == 16
    assert stats.seeds_to_detect([0.5, 0.5], [0.5, 0.5]) == math.inf
    assert stats.seeds_to_detect([0.5], [0.4, 0.3]) is None


def test_t_interval_closed_form():
    # differences 0.1, 0.2, 0.3: mean 0.2, sd 0.1 (ddof=1), t_{0.975, 2} = 4.302653 -> half width 0.248414
    est = stats.t_interval([0.1, 0.2, 0.3])
    assert est.point == pytest.approx(0.2)
    assert (est.lo, est.hi) == (pytest.approx(0.2 - 0.248414, abs=1e-6), pytest.approx(0.2 + 0.248414, abs=1e-6))
    assert stats.t_interval([0.05, 0.05]) == stats.Estimate(0.05, 0.05, 0.05)  # no spread, no width
    assert stats.interval([0.1, 0.2, 0.3]).hi < est.hi  # the bootstrap's range is narrower at three seeds
    with pytest.raises(ValueError, match='at least two values'):
        stats.t_interval([0.1])




def rliable_estimate(data, func):
    from rliable import library as rly
    with stats.seeded_global_numpy(0):
        point, ci = rly.get_interval_estimates({'x': data}, lambda *s: np.array([func(*s)]), reps=2000)
    return stats.Estimate(float(point['x'][0]), float(ci['x'][0, 0]), float(ci['x'][1, 0]))


@pytest.mark.parametrize('shape', [(3, 1), (8, 1), (3, 4), (5, 3), (8, 2)])
def test_intervals_are_rliables_to_the_last_bit(shape):
    """The same global-RNG draws as rliable's StratifiedBootstrap, in one call: every digit equal."""
    scores = np.round(np.random.default_rng(sum(shape)).random(shape), 3)
    assert stats.interval(scores, reps=2000) == rliable_estimate(scores, metrics.aggregate_mean)
    assert stats.interval(scores, 'iqm', reps=2000) == rliable_estimate(scores, metrics.aggregate_iqm)


@pytest.mark.parametrize('nx,ny,tasks', [(3, 3, 1), (3, 3, 4), (8, 3, 1), (3, 5, 2)])
def test_improvement_is_rliables_to_the_last_bit(nx, ny, tasks):
    """Equal run counts share one draw per resample; unequal ones are drawn call by call, as rliable does."""
    rng = np.random.default_rng(nx * ny + tasks)
    x, y = np.round(rng.random((nx, tasks)), 2), np.round(rng.random((ny, tasks)), 2)
    assert stats.improvement(x, y, reps=2000) == rliable_estimate([x, y], metrics.probability_of_improvement)


def test_exact_mann_whitney_p():
    """Three runs against three, X all above: 1 of the C(6, 3) = 20 orderings is as extreme each way, p = 2/20."""
    assert stats.exact_p([0.7, 0.8, 0.9], [0.1, 0.2, 0.3]) == pytest.approx(0.1)
    assert stats.exact_p([0.5], [0.1, 0.2]) is None
