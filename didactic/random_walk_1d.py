"""1-D random-walk value estimation (paper App. A.1, Fig. 7).

2n+1 states s in {-n, ..., n}, every one with the same true value V. A policy is a random walk
that starts at the centre (s = 0) and steps right with probability p (left with 1 - p); a walk
lasts at most 2n steps and stops as soon as it hits an end (s = -n or s = n). N independent walks
are run for each of two policies, p1 (the "better" policy, default mostly to the right) and p2
(swept). Every visit to a state observes V + N(0, sigma^2); a state's estimate is the mean of its
observations. The combined estimate takes, state by state, the estimate of the policy that visited
that state more often. Output: the MSE over all 2n+1 states of each policy's estimate and of the
combined one, averaged over Monte-Carlo repeats, for every p2.

Decisions where the paper is silent (it gives no numbers for n, N, sigma, p1, p2 either; the
defaults below are ours):
  * "Visit" includes the start state at t = 0 and the end state that stops a walk; a state
    visited k times (also by revisits within one walk) gets k independent observations.
  * "Unvisited states are assigned a random noise value": a state no walk of a policy visited gets
    one draw of the noise alone, N(0, sigma^2), i.e. an estimate that carries no information about
    V. Its expected squared error is V^2 + sigma^2, versus sigma^2 / k after k visits; so V must
    be non-zero for coverage to matter (default V = 1).
  * Ties in visit counts (including 0 vs 0) go to policy 1; selection uses counts only, never the
    observations, so the combination is not biased by the noise.
  * All randomness comes from one np.random.default_rng(seed); the p2 values share no draws.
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


def simulate_walks(rng, n, num_walks, p, num_repeats=1):
    """Positions of `num_repeats` x `num_walks` walks and the mask of steps actually taken.

    Returns (positions, valid), both of shape (num_repeats, num_walks, 2n+1): positions[..., t] is
    the state after t steps (t = 0 is the centre); valid is False after the walk hit an end.
    """
    steps = np.where(rng.random((num_repeats, num_walks, 2 * n)) < p, 1, -1)
    start = np.zeros((num_repeats, num_walks, 1), dtype=steps.dtype)
    positions = np.concatenate([start, np.cumsum(steps, axis=-1)], axis=-1)
    hit = np.abs(positions) >= n
    # First time an end is hit; walks that never hit one run all 2n steps.
    t_stop = np.where(hit.any(axis=-1), hit.argmax(axis=-1), 2 * n)
    valid = np.arange(2 * n + 1) <= t_stop[..., None]
    return positions, valid


def visit_counts(positions, valid, n):
    """Visits per state, shape (num_repeats, 2n+1); index i is state i - n."""
    num_repeats = positions.shape[0]
    flat = (np.arange(num_repeats)[:, None, None] * (2 * n + 1) + positions + n)[valid]
    return np.bincount(flat, minlength=num_repeats * (2 * n + 1)).reshape(num_repeats, 2 * n + 1)


def estimate_values(rng, positions, valid, n, v_true, sigma):
    """Per-state mean of the noisy observations, noise-only values where unvisited.

    Returns (estimates, counts), both of shape (num_repeats, 2n+1).
    """
    num_repeats = positions.shape[0]
    flat = (np.arange(num_repeats)[:, None, None] * (2 * n + 1) + positions + n)[valid]
    observations = v_true + sigma * rng.standard_normal(flat.size)
    size = num_repeats * (2 * n + 1)
    counts = np.bincount(flat, minlength=size).reshape(num_repeats, -1)
    sums = np.bincount(flat, weights=observations, minlength=size).reshape(num_repeats, -1)
    unvisited_guess = sigma * rng.standard_normal(counts.shape)
    estimates = np.where(counts > 0, sums / np.maximum(counts, 1), unvisited_guess)
    return estimates, counts


def combine_estimates(est1, counts1, est2, counts2):
    """Per state, the estimate of the policy that visited it more (ties -> policy 1)."""
    return np.where(counts2 > counts1, est2, est1)


def mse_over_states(estimates, v_true):
    """MSE over states, one number per repeat."""
    return np.mean((estimates - v_true) ** 2, axis=-1)


def mse_for_setting(rng, n, num_walks, sigma, p1, p2, v_true=1.0, num_repeats=100):
    """Mean and standard error over repeats of the three MSEs, plus mean visit counts."""
    est = {}
    for name, p in [('policy1', p1), ('policy2', p2)]:
        positions, valid = simulate_walks(rng, n, num_walks, p, num_repeats)
        est[name] = estimate_values(rng, positions, valid, n, v_true, sigma)
    combined = combine_estimates(*est['policy1'], *est['policy2'])
    per_repeat = {'policy1': mse_over_states(est['policy1'][0], v_true),
                  'policy2': mse_over_states(est['policy2'][0], v_true),
                  'combined': mse_over_states(combined, v_true)}
    # Paired differences (same repeats): a sharper test of "combined < each policy".
    per_repeat['comb_minus_1'] = per_repeat['combined'] - per_repeat['policy1']
    per_repeat['comb_minus_2'] = per_repeat['combined'] - per_repeat['policy2']
    out = {}
    for name, m in per_repeat.items():
        out[name] = float(m.mean())
        out[name + '_se'] = float(m.std(ddof=1) / np.sqrt(m.size)) if m.size > 1 else 0.0
    out['counts1'] = est['policy1'][1].mean(axis=0)
    out['counts2'] = est['policy2'][1].mean(axis=0)
    return out


def sweep_p2(rng, n, num_walks, sigma, p1, p2_values, v_true, num_repeats):
    """mse_for_setting for every p2 (fresh draws each)."""
    return [dict(p2=p2, **mse_for_setting(rng, n, num_walks, sigma, p1, p2, v_true, num_repeats))
            for p2 in p2_values]


def format_table(rows, p1):
    """Plain-text table: MSE +- s.e. per p2, paired differences, and the lowest of the three."""
    keys = ['policy1', 'policy2', 'combined', 'comb_minus_1', 'comb_minus_2']
    titles = [f'policy 1 (p1={p1:g})', 'policy 2', 'combined', 'combined - pol. 1',
              'combined - pol. 2']
    head = f"{'p2':>5} | " + ' | '.join(f'{t:>19}' for t in titles) + ' | lowest'
    lines = [head, '-' * len(head)]
    for r in rows:
        best = min(['policy1', 'policy2', 'combined'], key=lambda k: r[k])
        cells = [f"{r[k]:.4f} +- {r[k + '_se']:.4f}" for k in keys]
        lines.append(f"{r['p2']:5.2f} | " + ' | '.join(f'{c:>19}' for c in cells) + f' | {best}')
    return '\n'.join(lines)


def plot_sweep(path, rows, n, num_walks, sigma, p1, v_true, num_repeats):
    """Fig. 7 analogue: MSE against p2; right, mean visit counts per state."""
    p2s = np.array([r['p2'] for r in rows])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    labels = {'policy1': f'policy 1 (p1 = {p1:g})', 'policy2': 'policy 2 (p2)',
              'combined': 'combined (more-visits policy per state)'}
    for k, (name, label) in enumerate(labels.items()):
        ax.errorbar(p2s, [r[name] for r in rows], yerr=[r[name + '_se'] for r in rows],
                    marker='o', ms=4, capsize=2, color=f'C{k}', label=label)
    ax.axvline(p1, color='gray', ls=':', lw=1)
    ax.set_xlabel('p2 (right-probability of policy 2)')
    ax.set_ylabel('MSE over states')
    ax.set_title(f'1-D random walk: n={n} ({2 * n + 1} states), N={num_walks}, sigma={sigma:g}, '
                 f'V={v_true:g}, {num_repeats} repeats', fontsize=9)
    ax.legend(fontsize=8)

    ax = axes[1]
    states = np.arange(-n, n + 1)
    ax.plot(states, rows[0]['counts1'], 'k', lw=2, label=f'policy 1, p1 = {p1:g}')
    picks = sorted({0, len(rows) // 2, len(rows) - 1})
    for j, i in enumerate(picks):
        ax.plot(states, rows[i]['counts2'], color=f'C{j + 3}',
                label=f"policy 2, p2 = {rows[i]['p2']:g}")
    ax.set_yscale('symlog', linthresh=1.0)
    ax.set_xlabel('state')
    ax.set_ylabel(f'mean visits per state ({num_walks} walks)')
    ax.set_title('coverage of each policy', fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def run(n, num_walks, sigma, v_true, p1, p2_values, num_repeats, seed, out_dir):
    """Sweep, print the table, write random_walk_1d.png; returns (rows, [png path])."""
    rng = np.random.default_rng(seed)
    rows = sweep_p2(rng, n, num_walks, sigma, p1, p2_values, v_true, num_repeats)
    print(f'1-D random walk: n={n}, N={num_walks}, sigma={sigma:g}, V={v_true:g}, p1={p1:g}, '
          f'{num_repeats} repeats, seed {seed}')
    print(format_table(rows, p1))
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, 'random_walk_1d.png')
    plot_sweep(path, rows, n, num_walks, sigma, p1, v_true, num_repeats)
    print(f'wrote {path}')
    return rows, [path]


def define_flags():
    """Defines the absl flags; called only when run as a script, so that the modules can be
    imported side by side (and next to main.py's flags) without a DuplicateFlagError."""
    flags.DEFINE_integer('n', 10, 'Half-width of the chain: states -n..n (2n+1 states).')
    flags.DEFINE_integer('N', 20, 'Number of walks per policy.')
    flags.DEFINE_float('sigma', 1.0, 'Std of the observation noise V + N(0, sigma^2).')
    flags.DEFINE_float('V', 1.0, 'Constant true value of every state.')
    flags.DEFINE_float('p1', 0.8, 'Right-probability of policy 1 (the better, goal-directed one).')
    flags.DEFINE_list('p2_values', [f'{0.05 * k:.2f}' for k in range(1, 20)],
                      'Right-probabilities of policy 2 to sweep.')
    flags.DEFINE_integer('num_repeats', 5000, 'Monte-Carlo repeats averaged per p2.')
    flags.DEFINE_integer('seed', 0, 'Seed of np.random.default_rng.')
    flags.DEFINE_string('out_dir', 'results/didactic', 'Where the PNG goes.')


def main(argv):
    del argv
    run(FLAGS.n, FLAGS.N, FLAGS.sigma, FLAGS.V, FLAGS.p1, [float(p) for p in FLAGS.p2_values],
        FLAGS.num_repeats, FLAGS.seed, FLAGS.out_dir)


if __name__ == '__main__':
    define_flags()
    app.run(main)
