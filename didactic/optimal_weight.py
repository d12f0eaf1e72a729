"""Lemma 1 (paper Sec. 4.5, Eqs. 7-11; derivation in App. A.2, Eqs. 19-26): optimal linear mixing.

Two estimators of one value V*:  V_high with bias b_high = c1/sqrt(n1) and variance
eps2_high = d1/n1, V_low with b_low = c2/sqrt(n2) and eps2_low = d2/n2 (Eqs. 8-9). The mix
V_w = w V_high + (1 - w) V_low (Eq. 6) has (independent errors)

    MSE(w) = (w b_high + (1 - w) b_low)^2 + w^2 eps2_high + (1 - w)^2 eps2_low        (Eq. 7)

This script computes
  * the minimiser of Eq. 7 in closed form, derived again here from Eq. 7 (``w_star``),
  * the paper's printed closed form Eq. 10 and its p-form Eq. 11 (``w_star_paper_eq10/11``),
  * a numerical minimiser of Eq. 7 that never uses a closed form (dense grid, then bisection on
    the sign of a finite-difference slope),
  * a Monte-Carlo check: simulated estimators built from n1 and n2 noisy samples
    (V_high = V* + c1/sqrt(n1) + mean of n1 draws of N(0, d1), likewise V_low), the empirical
    MSE(w) and its numerical minimiser,
and writes a table and ``optimal_weight.png`` (w* against p = n1/n2).

Finding (checked by tests/test_didactic.py): the paper's Eq. 10 is NOT the minimiser of Eq. 7.
Setting dMSE/dw = 0 (the paper's own Eq. 22/23 is right) and collecting terms gives

    w* = (b_low^2 - b_high b_low + eps2_low) / ((b_high - b_low)^2 + eps2_high + eps2_low)
       = (c2^2/n2 - c1 c2/sqrt(n1 n2) + d2/n2)
         / (c1^2/n1 - 2 c1 c2/sqrt(n1 n2) + c2^2/n2 + d1/n1 + d2/n2)

whereas the paper's Eq. 24-25 drop the cross term -2 c1 c2/sqrt(n1 n2) in the denominator and
flip the sign of the bias terms in the numerator. The two agree only when b_low = 0 (e.g. no bias
at all). In p-form (divide by 1/n2, p = n1/n2):

    w* = (c2^2 - c1 c2/sqrt(p) + d2) / (c1^2/p - 2 c1 c2/sqrt(p) + c2^2 + d1/p + d2)

Decisions where the paper is silent: the Lemma minimises over all real w (so w* may leave
[0, 1]); Eq. 6 restricts w to [0, 1], so we also report the constrained minimiser, which for a
convex quadratic is clip(w*, 0, 1). The Monte-Carlo errors of the two estimators are independent.
"""

import os

from absl import app
from absl import flags
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from utils.files import save_figure

FLAGS = flags.FLAGS


# ----------------------------------------------------------------------------- the model (Eqs. 7-9)

def bias_variance_terms(n1, n2, c1, c2, d1, d2):
    """Eqs. 8-9: (b_high, b_low, eps2_high, eps2_low) from sample counts and constants."""
    return c1 / np.sqrt(n1), c2 / np.sqrt(n2), d1 / n1, d2 / n2


def mse_of_weight(w, b_high, b_low, eps2_high, eps2_low):
    """Eq. 7: MSE of w V_high + (1 - w) V_low with independent errors."""
    w = np.asarray(w, dtype=np.float64)
    return (w * b_high + (1.0 - w) * b_low) ** 2 + w ** 2 * eps2_high + (1.0 - w) ** 2 * eps2_low


# ----------------------------------------------------------------------------- closed forms

def w_star_from_terms(b_high, b_low, eps2_high, eps2_low):
    """Vertex of the quadratic Eq. 7 (our derivation; see module docstring)."""
    return (b_low ** 2 - b_high * b_low + eps2_low) / ((b_high - b_low) ** 2 + eps2_high + eps2_low)


def w_star(n1, n2, c1, c2, d1, d2):
    """Correct Lemma 1 in the (n1, n2) form: the minimiser of Eq. 7 over the reals."""
    return w_star_from_terms(*bias_variance_terms(n1, n2, c1, c2, d1, d2))


def w_star_p(p, c1, c2, d1, d2):
    """Correct Lemma 1 in the p = n1/n2 form (depends on n1, n2 only through p)."""
    p = np.asarray(p, dtype=np.float64)
    cross = c1 * c2 / np.sqrt(p)
    return (c2 ** 2 - cross + d2) / (c1 ** 2 / p - 2.0 * cross + c2 ** 2 + d1 / p + d2)


def w_star_paper_eq10(n1, n2, c1, c2, d1, d2):
    """The paper's Eq. 10 (= Eq. 25) exactly as printed."""
    root = np.sqrt(n1 * n2)
    num = c1 * c2 / root - c2 ** 2 / n2 + d2 / n2
    den = c1 ** 2 / n1 + c2 ** 2 / n2 + d1 / n1 + d2 / n2
    return num / den


def w_star_paper_eq11(p, c1, c2, d1, d2):
    """The paper's Eq. 11 exactly as printed (p-form of its Eq. 10)."""
    p = np.asarray(p, dtype=np.float64)
    return (c1 * c2 / np.sqrt(p) - c2 ** 2 + d2) / (c1 ** 2 / p + c2 ** 2 + d1 / p + d2)


# ----------------------------------------------------------------------------- numerical minimiser

def numerical_minimiser(f, lo=-2.0, hi=3.0, num_grid=2001, max_widen=30, slope_h=1e-3,
                        tol=1e-13, constrained=False):
    """Minimise a 1-D convex function f without any closed form.

    A dense grid locates the minimising cell (widening the interval while the best grid point is
    on its border, unless `constrained`, which keeps [lo, hi]); bisection on the sign of the
    central finite-difference slope then refines it. Slope signs are used rather than comparing
    f values (golden-section) because near a minimum f differs from f(w*) by O((w - w*)^2), which
    floating point resolves only to ~1e-8 in w, while the slope resolves to ~1e-13.
    """
    f_vec = np.vectorize(lambda x: float(f(x)))
    for _ in range(max_widen):
        grid = np.linspace(lo, hi, num_grid)
        values = f_vec(grid)
        i = int(np.argmin(values))
        if constrained or 0 < i < num_grid - 1:
            break
        centre, half = 0.5 * (lo + hi), 2.0 * (hi - lo)
        lo, hi = centre - half, centre + half
    else:
        raise RuntimeError('no interior minimum found; is f convex with a finite minimiser?')
    left, right = grid[max(i - 1, 0)], grid[min(i + 1, num_grid - 1)]
    h = slope_h * max(1.0, right - left)

    def slope(x):
        return (float(f(x + h)) - float(f(x - h))) / (2.0 * h)

    if constrained and i == 0 and slope(grid[0]) >= 0.0:
        return float(grid[0])
    if constrained and i == num_grid - 1 and slope(grid[-1]) <= 0.0:
        return float(grid[-1])
    for _ in range(200):
        if right - left <= tol:
            break
        mid = 0.5 * (left + right)
        if slope(mid) > 0.0:
            right = mid
        else:
            left = mid
    return 0.5 * (left + right)


def numerical_w_star(n1, n2, c1, c2, d1, d2, constrained=False):
    """Numerical minimiser of Eq. 7 (over R, or over [0, 1] if constrained)."""
    terms = bias_variance_terms(n1, n2, c1, c2, d1, d2)
    lo, hi = (0.0, 1.0) if constrained else (-2.0, 3.0)
    return numerical_minimiser(lambda w: mse_of_weight(w, *terms), lo, hi, constrained=constrained)


# ----------------------------------------------------------------------------- Monte-Carlo check

def simulate_estimators(rng, n1, n2, c1, c2, d1, d2, num_trials, v_true=0.0, chunk=2000):
    """Draw `num_trials` independent pairs (V_high, V_low) with the Lemma's structure.

    Each estimator is the mean of its n samples of N(0, d) noise around V*, shifted by its bias
    c/sqrt(n): so its bias is c/sqrt(n) and its variance d/n exactly as in Eqs. 8-9.
    """
    n1, n2 = int(n1), int(n2)
    v_high, v_low = [], []
    for start in range(0, num_trials, chunk):
        m = min(chunk, num_trials - start)
        noise_high = rng.normal(0.0, np.sqrt(d1), (m, n1)).mean(axis=1)
        noise_low = rng.normal(0.0, np.sqrt(d2), (m, n2)).mean(axis=1)
        v_high.append(v_true + c1 / np.sqrt(n1) + noise_high)
        v_low.append(v_true + c2 / np.sqrt(n2) + noise_low)
    return np.concatenate(v_high), np.concatenate(v_low)


def monte_carlo_mse(v_high, v_low, w, v_true=0.0):
    """Empirical MSE of the w-mix and its standard error over the trials."""
    sq = (w * v_high + (1.0 - w) * v_low - v_true) ** 2
    return float(sq.mean()), float(sq.std(ddof=1) / np.sqrt(sq.size))


def monte_carlo_w_star(v_high, v_low, v_true=0.0):
    """Numerical minimiser of the empirical MSE(w) (a different quadratic from Eq. 7's)."""
    return numerical_minimiser(lambda w: monte_carlo_mse(v_high, v_low, w, v_true)[0])


def table_row(rng, p, n2, c1, c2, d1, d2, num_trials):
    """Closed forms, numerical and Monte-Carlo minimisers and MSEs for one p."""
    n1 = max(1, int(round(p * n2)))
    terms = bias_variance_terms(n1, n2, c1, c2, d1, d2)
    row = dict(p=n1 / n2, n1=n1, n2=n2,
               w_closed=w_star(n1, n2, c1, c2, d1, d2),
               w_closed_p=float(w_star_p(n1 / n2, c1, c2, d1, d2)),
               w_paper=w_star_paper_eq10(n1, n2, c1, c2, d1, d2),
               w_numerical=numerical_w_star(n1, n2, c1, c2, d1, d2),
               w_numerical_01=numerical_w_star(n1, n2, c1, c2, d1, d2, constrained=True))
    v_high, v_low = simulate_estimators(rng, n1, n2, c1, c2, d1, d2, num_trials)
    row['w_mc'] = monte_carlo_w_star(v_high, v_low)
    for name, w in [('star', row['w_closed']), ('paper', row['w_paper']), ('0', 0.0),
                    ('half', 0.5), ('1', 1.0)]:
        row['mse_exact_' + name] = float(mse_of_weight(w, *terms))
        row['mse_mc_' + name], row['se_mc_' + name] = monte_carlo_mse(v_high, v_low, w)
    return row


def format_table(rows):
    """Two plain-text tables: the weights, then the MSEs (exact Eq. 7 and Monte-Carlo +- s.e.)."""
    head = (f"{'p':>6} {'n1':>5} {'n2':>4} | {'w* ours':>9} {'w* p-form':>9} {'numerical':>9} "
            f"{'MC argmin':>9} {'w*[0,1]':>8} | {'paper Eq10':>10}")
    lines = ['Weights', head, '-' * len(head)]
    for r in rows:
        # round(x, 5) + 0.0 prints a weight of -1e-17 as 0.00000 rather than -0.00000.
        w = {k: round(float(r[k]), 5) + 0.0 for k in
             ('w_closed', 'w_closed_p', 'w_numerical', 'w_mc', 'w_numerical_01', 'w_paper')}
        lines.append(f"{r['p']:6.3g} {r['n1']:5d} {r['n2']:4d} | {w['w_closed']:9.5f} "
                     f"{w['w_closed_p']:9.5f} {w['w_numerical']:9.5f} {w['w_mc']:9.5f} "
                     f"{w['w_numerical_01']:8.5f} | {w['w_paper']:10.5f}")
    names = [('star', 'w*'), ('paper', 'w paper'), ('0', 'w=0'), ('half', 'w=0.5'), ('1', 'w=1')]
    head2 = f"{'p':>6} | " + ' | '.join(f'{label:>25}' for _, label in names)
    lines += ['', 'MSE: exact Eq. 7 / Monte-Carlo +- s.e.', head2, '-' * len(head2)]
    for r in rows:
        cells = [f"{r['mse_exact_' + k]:.5f}/{r['mse_mc_' + k]:.5f}+-{r['se_mc_' + k]:.5f}"
                 for k, _ in names]
        lines.append(f"{r['p']:6.3g} | " + ' | '.join(f'{c:>25}' for c in cells))
    return '\n'.join(lines)


# ----------------------------------------------------------------------------- plot

def plot_w_star(path, rng, c1, c2, d1, d2, n2, p_min, p_max, num_plot_p, num_trials):
    """Left: w*(p) (ours vs paper Eq. 11, numerical and MC markers). Right: MSE(w) at p = 4."""
    ps = np.geomspace(p_min, p_max, num_plot_p)
    marker_ps = np.geomspace(p_min, p_max, 9)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    ax = axes[0]
    settings = [(c1, c2, d1, d2, 'flags'), (0.0, 0.0, d1, d2, 'no bias'),
                (2 * c1, 2 * c2, d1, d2, '2x bias')]
    for k, (a1, a2, e1, e2, label) in enumerate(settings):
        colour = f'C{k}'
        name = f'c=({a1:g},{a2:g}) d=({e1:g},{e2:g}) [{label}]'
        ax.plot(ps, w_star_p(ps, a1, a2, e1, e2), color=colour,
                label=f'w* (Eq. 7 minimiser), {name}')
        ax.plot(ps, w_star_paper_eq11(ps, a1, a2, e1, e2), color=colour, ls='--', alpha=0.8,
                label='paper Eq. 11 as printed' + (' (= ours when c=0)' if a1 == a2 == 0 else ''))
        numeric = [numerical_w_star(p * n2, n2, a1, a2, e1, e2) for p in marker_ps]
        ax.plot(marker_ps, numeric, 'o', color=colour, mfc='none', ms=8)
        if k == 0:  # Monte-Carlo markers only for the flag constants (they cost the most)
            mc = []
            for p in marker_ps:
                n1 = max(1, int(round(p * n2)))
                mc.append(monte_carlo_w_star(*simulate_estimators(rng, n1, n2, a1, a2, e1, e2,
                                                                  num_trials)))
            ax.plot(marker_ps, mc, 'x', color='k', ms=7,
                    label='Monte-Carlo argmin (flag constants)')
    ax.plot([], [], 'o', color='gray', mfc='none', label='numerical minimiser of Eq. 7')
    ax.axhline(0.0, color='gray', lw=0.5)
    ax.axhline(1.0, color='gray', lw=0.5)
    ax.set_xscale('log')
    ax.set_xlabel('p = n1 / n2 (high-quality / low-quality samples)')
    ax.set_ylabel('optimal weight on V_high')
    ax.set_title('Lemma 1: w* against p')
    ax.legend(fontsize=6.5, loc='upper left')

    ax = axes[1]
    p_show = 4.0
    n1 = int(round(p_show * n2))
    terms = bias_variance_terms(n1, n2, c1, c2, d1, d2)
    ws = np.linspace(-0.5, 1.5, 201)
    ax.plot(ws, mse_of_weight(ws, *terms), 'k', label='Eq. 7')
    v_high, v_low = simulate_estimators(rng, n1, n2, c1, c2, d1, d2, num_trials)
    w_mc = np.linspace(-0.5, 1.5, 17)
    stats = np.array([monte_carlo_mse(v_high, v_low, w) for w in w_mc])
    ax.errorbar(w_mc, stats[:, 0], yerr=stats[:, 1], fmt='.', color='C3',
                label='Monte-Carlo +- s.e.')
    w_ours, w_paper = w_star(n1, n2, c1, c2, d1, d2), w_star_paper_eq10(n1, n2, c1, c2, d1, d2)
    ax.axvline(w_ours, color='C0', label=f'w* ours = {w_ours:.3f}')
    ax.axvline(w_paper, color='C0', ls='--', label=f'paper Eq. 10 = {w_paper:.3f}')
    ax.set_xlabel('w')
    ax.set_ylabel('MSE(w)')
    ax.set_title(f'MSE(w) at p = {p_show:g} (n1={n1}, n2={n2}, c=({c1:g},{c2:g}), '
                 f'd=({d1:g},{d2:g}))', fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def run(c1, c2, d1, d2, n2, p_values, num_trials, p_min, p_max, num_plot_p, seed, out_dir):
    """Table + figure; returns (rows, list of written PNG paths)."""
    rng = np.random.default_rng(seed)
    rows = [table_row(rng, p, n2, c1, c2, d1, d2, num_trials) for p in p_values]
    print(f'Lemma 1 check, c1={c1:g} c2={c2:g} d1={d1:g} d2={d2:g}, {num_trials} MC trials/row, '
          f'seed {seed}')
    print(format_table(rows))
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, 'optimal_weight.png')
    plot_w_star(path, rng, c1, c2, d1, d2, n2, p_min, p_max, num_plot_p, num_trials)
    print(f'wrote {path}')
    return rows, [path]


def define_flags():
    """Defines the absl flags; called only when run as a script, so that the modules can be
    imported side by side (and next to main.py's flags) without a DuplicateFlagError."""
    flags.DEFINE_float('c1', 1.0, 'Bias constant of the high-quality estimator (Eq. 8).')
    flags.DEFINE_float('c2', 1.0, 'Bias constant of the low-quality estimator (Eq. 8).')
    flags.DEFINE_float('d1', 1.0, 'Variance constant of the high-quality estimator (Eq. 9).')
    flags.DEFINE_float('d2', 1.0, 'Variance constant of the low-quality estimator (Eq. 9).')
    flags.DEFINE_integer('n2', 100, 'Sample count of the low-quality estimator; n1 = p * n2.')
    flags.DEFINE_list('p_values', ['0.1', '0.25', '0.5', '1', '2', '4', '10', '30'],
                      'Ratios p = n1/n2 for the printed table.')
    flags.DEFINE_integer('num_trials', 20000, 'Monte-Carlo draws of the two estimators per row.')
    flags.DEFINE_float('p_min', 0.01, 'Smallest p on the w*(p) plot.')
    flags.DEFINE_float('p_max', 100.0, 'Largest p on the w*(p) plot.')
    flags.DEFINE_integer('num_plot_p', 200, 'Number of p values on the w*(p) curves.')
    flags.DEFINE_integer('seed', 0, 'Seed of np.random.default_rng.')
    flags.DEFINE_string('out_dir', 'results/didactic', 'Where the PNG goes.')


def main(argv):
    del argv
    run(FLAGS.c1, FLAGS.c2, FLAGS.d1, FLAGS.d2, FLAGS.n2, [float(p) for p in FLAGS.p_values],
        FLAGS.num_trials, FLAGS.p_min, FLAGS.p_max, FLAGS.num_plot_p, FLAGS.seed, FLAGS.out_dir)


if __name__ == '__main__':
    define_flags()
    app.run(main)
