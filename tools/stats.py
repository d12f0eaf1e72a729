"""Interval estimates over seeds with ``rliable`` (Agarwal et al., 2021): what a comparison can claim.

Scores are per-seed success rates in [0, 1] arranged as rliable's ``(num_runs, num_tasks)`` matrices; each
estimate has a 95 % percentile interval from rliable's stratified bootstrap (runs resampled within each task):
:func:`interval` (the mean or the interquartile mean over runs and tasks; for n <= 3 runs of one task the IQM
is the mean), :func:`improvement` (the probability of improvement P(X > Y), averaged over tasks; 0.5 is no
difference) and :func:`profile` (the share of runs above each threshold). For two arms run at the same seeds,
:func:`t_interval` gives the mean per-seed difference with its Student t interval.

rliable draws its bootstrap indices from numpy's global RNG: every estimate seeds it (``seed``, default 0) and
restores its previous state afterwards, so a rebuild has the same intervals to the last digit.
"""

import contextlib
import dataclasses
import math

import numpy as np

REPS = 10_000  # bootstrap resamples per estimate (rliable's default is 50k; tools.aggregate --reps sets it)
PROFILE_REPS = 2_000  # resamples of a performance profile's band (51 thresholds each: slower per resample)
CONFIDENCE = 0.95


@contextlib.contextmanager
def seeded_global_numpy(seed):
    """numpy's global RNG seeded with ``seed`` inside the block, its previous state back after it."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


@dataclasses.dataclass(frozen=True)
class Estimate:
    point: float
    lo: float
    hi: float

    def text(self, scale=100.0, digits=1):
        """``57.1 [54.0, 59.6]`` (scaled to %, by default)."""
        f = f'{{:.{digits}f}}'
        return f'{f.format(scale * self.point)} [{f.format(scale * self.lo)}, {f.format(scale * self.hi)}]'

    def covers(self, value):
        return self.lo <= value <= self.hi


def _matrix(scores):
    scores = np.asarray(scores, dtype=float)
    if scores.ndim == 1:  # the runs of one task
        scores = scores[:, None]
    if scores.ndim != 2 or scores.shape[0] < 1 or scores.shape[1] < 1:
        raise ValueError(f'scores must be (num_runs, num_tasks) with at least one of each, got shape {scores.shape}')
    return scores


def _aggregate(metric):
    from rliable import metrics
    funcs = dict(mean=metrics.aggregate_mean, iqm=metrics.aggregate_iqm)
    if metric not in funcs:
        raise ValueError(f'unknown metric {metric!r} (choose from {", ".join(funcs)})')
    return funcs[metric]


def interval(scores, metric='mean', reps=REPS, seed=0):
    """The ``metric`` ('mean' or 'iqm') over runs and tasks of ``scores``, with its 95 % stratified-bootstrap
    interval."""
    from rliable import library as rly
    scores, func = _matrix(scores), _aggregate(metric)
    with seeded_global_numpy(seed):
        points, cis = rly.get_interval_estimates({'x': scores}, lambda s: np.array([func(s)]), reps=reps,
                                                 confidence_interval_size=CONFIDENCE)
    return Estimate(float(points['x'][0]), float(cis['x'][0, 0]), float(cis['x'][1, 0]))


def probability_of_improvement(x, y):
    """rliable's ``metrics.probability_of_improvement`` in closed form, vectorised over the runs of each task: per
    task, the share of (run of X, run of Y) pairs with X above Y, ties one half (scipy's Mann-Whitney U / (n_x n_y)),
    then the mean over tasks; same numbers (``tests/test_stats.py``), ten times faster in the bootstrap."""
    above = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(above + 0.5 * ties))


def improvement(x, y, reps=REPS, seed=0):
    """P(X > Y) averaged over tasks, with its 95 % interval (runs of X and of Y resampled independently per task)."""
    from rliable import library as rly
    x, y = _matrix(x), _matrix(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f'X and Y must have the same tasks, got {x.shape[1]} and {y.shape[1]}')
    func = lambda a, b: np.array([probability_of_improvement(a, b)])  # noqa: E731
    with seeded_global_numpy(seed):
        points, cis = rly.get_interval_estimates({'x,y': [x, y]}, func, reps=reps,
                                                 confidence_interval_size=CONFIDENCE)
    return Estimate(float(points['x,y'][0]), float(cis['x,y'][0, 0]), float(cis['x,y'][1, 0]))


def t_interval(x, confidence=CONFIDENCE):
    """The mean of ``x`` with its Student t interval (``ddof=1``), for a mean of paired differences over seeds: at a
    handful of seeds a percentile bootstrap's interval lies within the values' range, the t interval widens honestly."""
    from scipy import stats as st
    x = np.asarray(x, float).ravel()
    if len(x) < 2:
        raise ValueError(f'a t interval needs at least two values, got {len(x)}')
    mean = float(x.mean())
    half = float(st.t.ppf((1 + confidence) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return Estimate(mean, mean - half, mean + half)


def profile(scores, taus, reps=None, seed=0):
    """(share of runs x tasks with score > tau, lower, upper) for each tau: a performance profile with its band
    (``reps`` resamples, default :data:`PROFILE_REPS`)."""
    from rliable import library as rly
    reps = PROFILE_REPS if reps is None else reps
    with seeded_global_numpy(seed):
        prof, cis = rly.create_performance_profile({'x': _matrix(scores)}, np.asarray(taus, float), reps=reps,
                                                   confidence_interval_size=CONFIDENCE)
    return prof['x'], cis['x'][0], cis['x'][1]


def improvement_text(est):
    """``P(X>Y) 0.78 [0.44, 1.00]``, and whether the interval rules out 'no difference'."""
    verdict = 'no detectable difference' if est.covers(0.5) else ('better' if est.lo > 0.5 else 'worse')
    return f'{est.point:.2f} [{est.lo:.2f}, {est.hi:.2f}] ({verdict})'


def seeds_to_detect(x, y, alpha=0.05, power=0.8):
    """Seeds per arm a two-sided two-sample t-test would need to detect the measured mean difference (normal
    approximation with the pooled ddof=1 variance; ``inf`` for equal means, None under two runs an arm): a planning
    figure, not a test result."""
    from scipy import stats as st
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    if len(x) < 2 or len(y) < 2:
        return None
    d = float(np.mean(x) - np.mean(y))
    pooled = ((len(x) - 1) * np.var(x, ddof=1) + (len(y) - 1) * np.var(y, ddof=1)) / (len(x) + len(y) - 2)
    if d == 0:
        return math.inf
    z = st.norm.ppf(1 - alpha / 2) + st.norm.ppf(power)
    return max(2, math.ceil(2 * z * z * pooled / (d * d)))
