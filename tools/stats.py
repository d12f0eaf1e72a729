"""Interval estimates over seeds (rliable, Agarwal et al., 2021): what a comparison can claim.

Scores are per-seed success rates in [0, 1] as rliable's ``(num_runs, num_tasks)`` matrices. Every interval is
rliable's 95 % percentile interval of its stratified bootstrap (runs resampled within each task). rliable draws
each resample's indices from numpy's global RNG in a Python loop, 10k resamples in about 0.5 s; :func:`_resamples`
makes the very same draws in one call (seeded, the global state restored after) and the estimates are computed
on all resamples at once, so the digits are rliable's (``tests/test_stats.py`` checks them against it).
"""

import contextlib
import dataclasses
import math

import numpy as np
from scipy import stats as st

REPS = 10_000  # bootstrap resamples per estimate (rliable's default is 50k; tools.aggregate --reps sets it)
CONFIDENCE = 0.95


@contextlib.contextmanager
def seeded_global_numpy(seed):
    """numpy's global RNG seeded with ``seed`` inside the block (rliable draws from it), its state back after."""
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


def matrix(scores):
    scores = np.asarray(scores, dtype=float)
    scores = scores[:, None] if scores.ndim == 1 else scores  # the runs of one task
    if scores.ndim != 2 or min(scores.shape) < 1:
        raise ValueError(f'scores must be (num_runs, num_tasks) with at least one of each, got shape {scores.shape}')
    return scores


def _resamples(arrays, reps, seed):
    """Each array resampled ``reps`` times as rliable does: ``(reps, runs, tasks)`` each."""
    shapes = [a.shape for a in arrays]
    if len({r for r, _ in shapes}) > 1:  # different run counts: draw the stream rliable draws, call by call
        with seeded_global_numpy(seed):
            idx = [[np.random.choice(r, (r, t), replace=True) for r, t in shapes] for _ in range(reps)]
        return [a[np.array([i[k] for i in idx]), np.arange(a.shape[1])] for k, a in enumerate(arrays)]
    with seeded_global_numpy(seed):
        flat = np.random.choice(shapes[0][0], (reps, sum(r * t for r, t in shapes)), replace=True)
    out, start = [], 0
    for a in arrays:
        idx = flat[:, start:start + a.size].reshape(reps, *a.shape)
        out.append(a[idx, np.arange(a.shape[1])])
        start += a.size
    return out


def _mean(x):  # rliable's aggregate_mean (the mean of the per-task means), over the last two axes
    return x.mean(axis=-2).mean(axis=-1)


def _iqm(x):
    """rliable's aggregate_iqm (scipy's trim_mean, 25 %) of each resample: the partition vectorised, each row's
    mean taken alone (a reduction along the rows would sum them in another order)."""
    flat = x.reshape(-1, x.shape[-2] * x.shape[-1])
    cut = int(0.25 * flat.shape[1])
    middle = np.partition(flat, (cut, flat.shape[1] - cut - 1), axis=1)[:, cut:flat.shape[1] - cut]
    values = np.array([np.mean(row) for row in middle])
    return values[0] if x.ndim == 2 else values


def probability_of_improvement(x, y):
    """rliable's P(X > Y) in closed form (per task the share of (X run, Y run) pairs with X above, ties one half;
    then the mean over tasks), over the last two axes."""
    above = (x[..., :, None, :] > y[..., None, :, :]).mean(axis=(-3, -2))
    ties = (x[..., :, None, :] == y[..., None, :, :]).mean(axis=(-3, -2))
    return (above + 0.5 * ties).mean(axis=-1)


def _estimate(func, arrays, reps, seed):
    values = func(*_resamples(arrays, reps, seed))
    lo, hi = np.percentile(values, [100 * (1 - CONFIDENCE) / 2, 100 * (1 + CONFIDENCE) / 2])
    return Estimate(float(func(*arrays)), float(lo), float(hi))


def interval(scores, metric='mean', reps=REPS, seed=0):
    """The ``metric`` ('mean' or 'iqm', the 25 % trimmed mean) over runs and tasks, with its interval."""
    funcs = dict(mean=_mean, iqm=_iqm)
    if metric not in funcs:
        raise ValueError(f'unknown metric {metric!r} (choose from {", ".join(funcs)})')
    return _estimate(funcs[metric], [matrix(scores)], reps, seed)


def improvement(x, y, reps=REPS, seed=0):
    """P(X > Y) averaged over tasks, with its interval (runs of X and of Y resampled independently per task)."""
    x, y = matrix(x), matrix(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f'X and Y must have the same tasks, got {x.shape[1]} and {y.shape[1]}')
    return _estimate(probability_of_improvement, [x, y], reps, seed)


def t_interval(x, confidence=CONFIDENCE):
    """The mean of paired differences ``x`` with its Student t interval (``ddof=1``): at a handful of seeds a
    percentile bootstrap's interval lies within the values' range, the t interval widens honestly."""
    x = np.asarray(x, float).ravel()
    if len(x) < 2:
        raise ValueError(f'a t interval needs at least two values, got {len(x)}')
    mean = float(x.mean())
    half = float(st.t.ppf((1 + confidence) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return Estimate(mean, mean - half, mean + half)


def exact_p(x, y):
    """The two-sided exact Mann-Whitney U p-value of X against Y (scipy; None under two runs an arm)."""
    if min(len(x), len(y)) < 2:
        return None
    return float(st.mannwhitneyu(x, y, alternative='two-sided', method='exact').pvalue)


def seeds_to_detect(x, y, alpha=0.05, power=0.8):
    """Seeds per arm a two-sided two-sample t-test would need to detect the measured mean difference (normal
    approximation, pooled ddof=1 variance; ``inf`` for equal means, None under two runs an arm): a planning figure."""
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    if len(x) < 2 or len(y) < 2:
        return None
    d = float(np.mean(x) - np.mean(y))
    if d == 0:
        return math.inf
    pooled = ((len(x) - 1) * np.var(x, ddof=1) + (len(y) - 1) * np.var(y, ddof=1)) / (len(x) + len(y) - 2)
    z = st.norm.ppf(1 - alpha / 2) + st.norm.ppf(power)
    return max(2, math.ceil(2 * z * z * pooled / (d * d)))
