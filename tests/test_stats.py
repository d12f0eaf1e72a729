"""tools/stats.py against answers known in closed form or by exact enumeration of the bootstrap distribution.

Each test can fail when the bootstrap is wrong: no resampling gives a zero-width interval, resampling
without replacement gives the point, pooling the tasks' strata changes the two-task interval, and
swapping X and Y flips the probability of improvement.
"""

import itertools
import math

import numpy as np
import pytest
from rliable import metrics

from tools import stats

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
    assert 'no detectable difference' in stats.improvement_text(est)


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
    assert (better.point, better.lo, better.hi) == (1.0, 1.0, 1.0) and 'better' in stats.improvement_text(better)


def exact_profile_band(scores, taus):
    """(lowest, highest) share of runs above each tau over every stratified resample (runs within each task)."""
    runs, tasks = scores.shape
    shares = []
    for picks in itertools.product(itertools.product(range(runs), repeat=runs), repeat=tasks):
        resample = np.stack([scores[list(p), t] for t, p in enumerate(picks)], axis=1)
        shares.append([(resample > tau).mean() for tau in taus])
    return np.min(shares, axis=0), np.max(shares, axis=0)


def test_profile_point_is_share_above_tau():
    """Two runs of two tasks: 4 x 4 equally likely resamples, each of mass 1/16 > 2.5 %, so the 95 % band is
    exactly the lowest and highest share over them. Task 1 (0.1, 0.3) moves the share at tau = 0.2, task 2
    (0.5, 0.9) at tau = 0.6; at tau = 0.3 and 0.4 no resample changes it (a resampling of tasks would)."""
    scores = np.array([[0.1, 0.5], [0.3, 0.9]])
    taus = [0.0, 0.2, 0.3, 0.4, 0.6, 0.95]
    prof, lo, hi = stats.profile(scores, taus)
    assert list(prof) == [1.0, 0.75, 0.5, 0.5, 0.25, 0.0]  # strictly above: 0.3 is not above tau = 0.3
    band = exact_profile_band(scores, taus)
    np.testing.assert_array_equal(band[0], [1.0, 0.5, 0.5, 0.5, 0.0, 0.0])
    np.testing.assert_array_equal(band[1], [1.0, 1.0, 0.5, 0.5, 0.5, 0.0])
    np.testing.assert_array_equal(lo, band[0])
    np.testing.assert_array_equal(hi, band[1])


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


class Cell:
    """A stand-in for ``tools.tables.Group``: the per-seed scores and what the over-tasks rows read of them."""

    def __init__(self, scores):
        self.scores, self.n, self.mean = np.array(scores, float), len(scores), float(np.mean(scores))

    def seed_scores(self):
        return dict(enumerate(self.scores))


def test_one_seed_arms_get_no_verdict_and_leave_the_over_tasks_row():
    """With one seed in an arm the bootstrap has nothing to resample: no 'better'/'worse', and such a task is
    left out of the estimate over tasks (which would otherwise cut every task to one seed)."""
    from tools import tables

    x = {('maze-a', 'cpu'): Cell([0.6, 0.7, 0.8]), ('maze-b', 'cpu'): Cell([0.5, 0.6, 0.7]),
         ('maze-c', 'cpu'): Cell([0.9])}
    y = {('maze-a', 'cpu'): Cell([0.1, 0.2, 0.3]), ('maze-b', 'cpu'): Cell([0.1, 0.2, 0.3]),
         ('maze-c', 'cpu'): Cell([0.1])}
    columns = [('X', x), ('Y', y)]
    md, out = tables._improvement_rows(columns, [('X', 'Y')], [('cpu', 'maze')],
                                       tables._task_improvements(columns, [('X', 'Y')]))
    # Every X seed beats every Y seed in maze-a and maze-b: P(X > Y) = 1 in every resample, so [1.00, 1.00];
    # the over-tasks row is over those two (mean difference (50 + 40) / 2).
    assert md == [['X vs Y', 'maze-a (cpu)', '3, 3', '+50.0', '1.00 [1.00, 1.00] (better)', '2'],
                  ['X vs Y', 'maze-b (cpu)', '3, 3', '+40.0', '1.00 [1.00, 1.00] (better)', '2'],
                  ['X vs Y', 'maze-c (cpu)', '1, 1', '+80.0', '1.00 (one seed in an arm: no interval, no verdict)',
                   '—'],
                  ['X vs Y', 'all 2 maze tasks (cpu)', '3, 3', '+45.0', '1.00 [1.00, 1.00] (better)', '—']]
    assert [row[3] for row in out] == ['maze-a', 'maze-b', 'maze-c', '2 maze tasks']
    assert [row[8:11] for row in out] == [['1', '1', '1']] * 2 + [['1', '', '']] + [['1', '1', '1']]  # point, lo, hi


def test_estimates_over_tasks_stay_within_a_suite():
    """A pointmaze and an antmaze task are never averaged together: one over-tasks row per suite, each over
    its own tasks; the pointmaze row's mean is the mean of its two tasks' runs (0.5 and 0.3), not 0.9's."""
    from tools import tables

    x = {('pointmaze-a', 'cpu'): Cell([0.5, 0.5]), ('pointmaze-b', 'cpu'): Cell([0.3, 0.3]),
         ('antmaze-a', 'cpu'): Cell([0.9, 0.9])}
    assert tables.scopes_of([('X', x)]) == [('cpu', 'antmaze'), ('cpu', 'pointmaze')]
    md, _ = tables._aggregate_rows([('X', x)], tables.scopes_of([('X', x)]))
    assert [row[:5] for row in md] == [['X', 'antmaze', 'cpu', 1, '0,1'], ['X', 'pointmaze', 'cpu', 2, '0,1']]
    # every resample of constant runs is the runs: zero-width intervals, the IQM of two equal values the same
    assert [row[5:] for row in md] == [['90.0 [90.0, 90.0]'] * 2, ['40.0 [40.0, 40.0]'] * 2]


def test_one_seed_prints_no_interval():
    """From one seed the bootstrap has nothing to resample: cells and over-tasks rows show the point alone,
    as the caption says, while two seeds show their interval."""
    from tools import tables

    one = {('pointmaze-a', 'cpu'): Cell([0.5]), ('pointmaze-b', 'cpu'): Cell([0.3])}
    md, out = tables._aggregate_rows([('X', one)], tables.scopes_of([('X', one)]))
    assert md[0][4:] == ['0', '40.0', '40.0']
    assert out[0][8:14] == ['40', '', '', '40', '', '']  # CSV: the point, no bounds
    two = {('pointmaze-a', 'cpu'): Cell([0.5, 0.7])}
    md, _ = tables._aggregate_rows([('X', two)], tables.scopes_of([('X', two)]))
    # resamples of (0.5, 0.7): both 0.5 or both 0.7 with probability 1/4 each, so the band is [50, 70]
    assert md[0][5:] == ['60.0 [50.0, 70.0]'] * 2
