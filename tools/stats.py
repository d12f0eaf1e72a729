"""Interval estimates over seeds with ``rliable`` (Agarwal et al., 2021): what a comparison can claim.

Scores are per-seed success rates in [0, 1] as rliable's ``(num_runs, num_tasks)`` matrices; every estimate has a
95 % percentile interval of rliable's stratified bootstrap (runs resampled within each task). rliable draws from
numpy's global RNG: each estimate seeds it (``seed``) and restores its state after, so a rebuild gives the same
digits.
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

    def text(self):
        """``57.1 [54.0, 59.6]`` (in %)."""
        return f'{100 * self.point:.1f} [{100 * self.lo:.1f}, {100 * self.hi:.1f}]'

    def covers(self, value):
        return self.lo <= value <= self.hi


def _matrix(scores):
    scores = np.asarray(scores, dtype=float)
    scores = scores[:, None] if scores.ndim == 1 else scores  # the runs of one task
    if scores.ndim != 2 or scores.shape[0] < 1 or scores.shape[1] < 1:
        raise ValueError(f'scores must be (num_runs, num_tasks) with at least one of each, got shape {scores.shape}')
    return scores


def _bootstrap(data, func, reps, seed):
    """rliable's point estimate and 95 % interval of ``func(*data)``."""
    from rliable import library as rly
    with seeded_global_numpy(seed):
        points, cis = rly.get_interval_estimates({'x': data}, lambda *s: np.array([func(*s)]), reps=reps,
                                                 confidence_interval_size=CONFIDENCE)
    return Estimate(float(points['x'][0]), float(cis['x'][0, 0]), float(cis['x'][1, 0]))


def interval(scores, metric='mean', reps=REPS, seed=0):
    """The ``metric`` ('mean' or 'iqm', the 25 % trimmed mean) over runs and tasks, with its interval."""
    from rliable import metrics
    funcs = dict(mean=metrics.aggregate_mean, iqm=metrics.aggregate_iqm)
    if metric not in funcs:
        raise ValueError(f'unknown metric {metric!r} (choose from {", ".join(funcs)})')
    return _bootstrap(_matrix(scores), funcs[metric], reps, seed)


def probability_of_improvement(x, y):
    """rliable's ``metrics.probability_of_improvement`` in closed form (per task the share of (X run, Y run) pairs
    with X above, ties one half; then the mean over tasks), ten times faster in the bootstrap."""
    above = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(above + 0.5 * ties))


def improvement(x, y, reps=REPS, seed=0):
    """P(X > Y) averaged over tasks, with its interval (runs of X and of Y resampled independently per task)."""
    x, y = _matrix(x), _matrix(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f'X and Y must have the same tasks, got {x.shape[1]} and {y.shape[1]}')
    return _bootstrap([x, y], probability_of_improvement, reps, seed)


def t_interval(x, confidence=CONFIDENCE):
    """The mean of paired differences ``x`` with its Student t interval (``ddof=1``): at a handful of seeds a
    percentile bootstrap's interval lies within the values' range, the t interval widens honestly."""
    from scipy import stats as st
    x = np.asarray(x, float).ravel()
    if len(x) < 2:
        raise ValueError(f'a t interval needs at least two values, got {len(x)}')
    mean = float(x.mean())
    half = float(st.t.ppf((1 + confidence) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return Estimate(mean, mean - half, mean + half)


def profile(scores, taus, reps=None, seed=0):
    """(share of runs x tasks with score > tau, lower, upper) for each tau: a performance profile with its band."""
    from rliable import library as rly
    with seeded_global_numpy(seed):
        prof, cis = rly.create_performance_profile({'x': _matrix(scores)}, np.asarray(taus, float),
                                                   reps=PROFILE_REPS if reps is None else reps,
                                                   confidence_interval_size=CONFIDENCE)
    return prof['x'], cis['x'][0], cis['x'][1]


def improvement_text(est):
    """``0.78 [0.44, 1.00] (verdict)``: whether the interval rules out 'no difference' (0.5)."""
    verdict = 'no detectable difference' if est.covers(0.5) else ('better' if est.lo > 0.5 else 'worse')
    return f'{est.point:.2f} [{est.lo:.2f}, {est.hi:.2f}] ({verdict})'


def seeds_to_detect(x, y, alpha=0.05, power=0.8):
    """Seeds per arm a two-sided two-sample t-test would need to detect the measured mean difference (normal
    approximation, pooled ddof=1 variance; ``inf`` for equal means, None under two runs an arm): a planning figure."""
    from scipy import stats as st
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    if len(x) < 2 or len(y) < 2:
        return None
    d = float(np.mean(x) - np.mean(y))
    if d == 0:
        return math.inf
    pooled = ((len(x) - 1) * np.var(x, ddof=1) + (len(y) - 1) * np.var(y, ddof=1)) / (len(x) + len(y) - 2)
    z = st.norm.ppf(1 - alpha / 2) + st.norm.ppf(power)
    return max(2, math.ceil(2 * z * z * pooled / (d * d)))
