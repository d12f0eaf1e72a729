"""2-D goal-conditioned value estimation, expert vs suboptimal data (paper Sec. 4.2, Fig. 2).

An open square plane [0, L]^2, cut into L x L unit cells, with one goal g. A trajectory starts at
a uniformly random point and, at each step, takes a = clip(u + noise * N(0, I), -1, 1) with
u = clip(g - x, -1, 1) the step straight to the goal (per-axis clipping as in OGBench's point
collector), then x <- clip(x + a, 0, L). It stops when it reaches the goal region
{x : max|x - g| <= goal_radius} or after `horizon` steps. Expert trajectories use noise 1.0,
suboptimal ones noise 10.0 (the paper's values; with noise 10 the clipped action is close to a
uniform random step, as in the project's data generation). Reward is -1 per step until the goal
(OGBench's gc_negative), discount gamma.

Ground truth (our choice; the paper does not say): the optimal value at each cell centre,
V*(x) = -(1 - gamma^d(x)) / (1 - gamma) with d(x) = ceil(max(0, max|x - g| - goal_radius)) the
fewest steps to the goal region (each step moves at most 1 along each axis).

Estimators, each computed from one set of trajectories (flag --estimators, both by default):
  * ``mc`` (Monte-Carlo, the default reading of "values learned from trajectories"): every visit
    at time t of a trajectory that reaches the goal at time T gives one return sample
    -(1 - gamma^(T - t)) / (1 - gamma) for its cell; the estimate is the mean per cell. A
    trajectory that never reaches the goal gives no sample (the return to g is never observed;
    this is also what hindsight goal relabelling sees). This estimates the *behaviour* policy's
    value, so noisy data is biased (b_action != 0 in the paper's Eq. 4).
  * ``shortest_path``: the value of the shortest path to the goal inside the data's cell graph
    (nodes = cells, edges = observed transitions between cells, stitched across trajectories),
    i.e. the tau -> 1 limit of the paper's action-free expectile value learning (Eq. 1). This is
    the estimator for which the paper's Sec. 4.3 premise b_action = 0 holds. Visited cells with
    no in-data path to the goal get the never-reaching value -1 / (1 - gamma).
A cell an estimator has no sample for (mc: no return sample; shortest_path: never visited) gets a
random value, uniform on the value range [-1 / (1 - gamma), 0] (the 2-D analogue of App. A.1's
"random noise value").

Combination (Sec. 4.2, "weighted estimation of both based on the visit counts"): per cell,
(n_e V_e + n_s V_s) / (n_e + n_s), with n the number of samples behind each estimate (mc: return
samples; shortest_path: visits); a random value where both are 0. The visit-difference map
shows all visits, expert minus suboptimal (red = expert visited more, blue = suboptimal more).
MSE is over all L x L cells, averaged over --num_repeats independent datasets; the maps show
repeat 0.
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

ESTIMATORS = ('mc', 'shortest_path')


# ----------------------------------------------------------------------------- environment

def in_goal(x, goal, goal_radius):
    """Whether points x (..., 2) lie in the square goal region."""
    return np.abs(x - goal).max(axis=-1) <= goal_radius


def simulate_trajectories(rng, num, noise, grid_size, goal, goal_radius, horizon):
    """Noisy goal-directed trajectories from uniform starts.

    Returns (positions, t_end, reached): positions (num, horizon+1, 2); a trajectory's valid
    steps are 0..t_end[i]; reached[i] says whether positions[i, t_end[i]] is in the goal region.
    """
    positions = np.empty((num, horizon + 1, 2))
    positions[:, 0] = rng.uniform(0.0, grid_size, (num, 2))
    for t in range(horizon):
        x = positions[:, t]
        direction = np.clip(goal - x, -1.0, 1.0)
        action = np.clip(direction + noise * rng.standard_normal((num, 2)), -1.0, 1.0)
        # Upper bound just below L keeps every point inside the last cell.
        positions[:, t + 1] = np.clip(x + action, 0.0, np.nextafter(grid_size, 0.0))
    at_goal = in_goal(positions, goal, goal_radius)
    reached = at_goal.any(axis=1)
    t_end = np.where(reached, at_goal.argmax(axis=1), horizon)
    return positions, t_end, reached


def cell_index(positions, grid_size):
    """Flat cell index i * L + j of points (..., 2)."""
    ij = np.floor(positions).astype(np.int64)
    return ij[..., 0] * grid_size + ij[..., 1]


def valid_mask(t_end, horizon):
    """(num, horizon+1) mask of the steps a trajectory actually took."""
    return np.arange(horizon + 1) <= t_end[:, None]


def ground_truth_values(grid_size, goal, goal_radius, gamma):
    """Optimal discounted value at every cell centre, shape (L, L), index [i, j] = (x, y)."""
    centres = np.arange(grid_size) + 0.5
    cx, cy = np.meshgrid(centres, centres, indexing='ij')
    cheb = np.maximum(np.abs(cx - goal[0]), np.abs(cy - goal[1]))
    steps = np.ceil(np.maximum(cheb - goal_radius, 0.0))
    return -(1.0 - gamma ** steps) / (1.0 - gamma)


# ----------------------------------------------------------------------------- estimators

def visit_counts(positions, t_end, grid_size):
    """All visits per cell, shape (L, L)."""
    idx = cell_index(positions, grid_size)[valid_mask(t_end, positions.shape[1] - 1)]
    return np.bincount(idx, minlength=grid_size ** 2).reshape(grid_size, grid_size)


def mc_estimate(positions, t_end, reached, grid_size, gamma):
    """Mean discounted return to the goal per cell (mc), and the number of return samples."""
    horizon = positions.shape[1] - 1
    mask = valid_mask(t_end, horizon) & reached[:, None]
    steps_left = t_end[:, None] - np.arange(horizon + 1)
    returns = -(1.0 - gamma ** steps_left) / (1.0 - gamma)
    idx = cell_index(positions, grid_size)[mask]
    counts = np.bincount(idx, minlength=grid_size ** 2)
    sums = np.bincount(idx, weights=returns[mask], minlength=grid_size ** 2)
    values = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    return values.reshape(grid_size, grid_size), counts.reshape(grid_size, grid_size)


def shortest_path_estimate(positions, t_end, reached, grid_size, gamma):
    """Value of the shortest in-data path to the goal per cell, and the visit counts.

    Distances solve D(c) = min over observed transitions c -> c' of 1 + D(c'), with D = 0 in
    cells where a trajectory stood in the goal region (Bellman-Ford, vectorised over edges).
    """
    horizon = positions.shape[1] - 1
    idx = cell_index(positions, grid_size)
    mask = valid_mask(t_end, horizon)
    step_mask = mask[:, 1:]  # transition t -> t+1 exists iff step t+1 was taken
    src, dst = idx[:, :-1][step_mask], idx[:, 1:][step_mask]
    moves = src != dst
    src, dst = src[moves], dst[moves]
    size = grid_size ** 2
    dist = np.full(size, np.inf)
    dist[idx[reached, t_end[reached]]] = 0.0
    for _ in range(size):
        candidate = np.full(size, np.inf)
        np.minimum.at(candidate, src, dist[dst] + 1.0)
        new = np.minimum(dist, candidate)
        if np.array_equal(new, dist):
            break
        dist = new
    counts = np.bincount(idx[mask], minlength=size)
    # gamma ** inf = 0: no in-data path means the never-reaching value -1 / (1 - gamma).
    values = np.where(counts > 0, -(1.0 - gamma ** dist) / (1.0 - gamma), np.nan)
    return values.reshape(grid_size, grid_size), counts.reshape(grid_size, grid_size)


def estimate(name, positions, t_end, reached, grid_size, gamma):
    """Dispatch to one estimator; returns (values with NaN where no sample, sample counts)."""
    if name == 'mc':
        return mc_estimate(positions, t_end, reached, grid_size, gamma)
    if name == 'shortest_path':
        return shortest_path_estimate(positions, t_end, reached, grid_size, gamma)
    raise ValueError(f'unknown estimator {name!r}; choose from {ESTIMATORS}')


def fill_unsampled(rng, values, gamma):
    """Replace NaN (no sample) by a uniform random value on [-1 / (1 - gamma), 0]."""
    guess = rng.uniform(-1.0 / (1.0 - gamma), 0.0, values.shape)
    return np.where(np.isnan(values), guess, values)


def combine_by_counts(rng, values_e, counts_e, values_s, counts_s, gamma):
    """Visit-count-weighted mean of the two estimates; random where neither has a sample."""
    total = counts_e + counts_s
    weighted = (counts_e * np.nan_to_num(values_e) + counts_s * np.nan_to_num(values_s))
    combined = np.where(total > 0, weighted / np.maximum(total, 1), np.nan)
    return fill_unsampled(rng, combined, gamma)


def mse(values, truth):
    return float(np.mean((values - truth) ** 2))


# ----------------------------------------------------------------------------- one dataset, many

def one_repeat(rng, cfg, estimators):
    """Draw one expert and one suboptimal dataset; evaluate every estimator on them."""
    goal = np.array(cfg['goal'])
    common = (cfg['grid_size'], goal, cfg['goal_radius'], cfg['horizon'])
    expert = simulate_trajectories(rng, cfg['num_expert'], cfg['expert_noise'], *common)
    subopt = simulate_trajectories(rng, cfg['num_suboptimal'], cfg['suboptimal_noise'], *common)
    truth = ground_truth_values(cfg['grid_size'], goal, cfg['goal_radius'], cfg['gamma'])
    out = {'truth': truth, 'expert_traj': expert, 'subopt_traj': subopt,
           'visits_e': visit_counts(expert[0], expert[1], cfg['grid_size']),
           'visits_s': visit_counts(subopt[0], subopt[1], cfg['grid_size'])}
    for name in estimators:
        v_e, n_e = estimate(name, *expert, cfg['grid_size'], cfg['gamma'])
        v_s, n_s = estimate(name, *subopt, cfg['grid_size'], cfg['gamma'])
        maps = {'expert': fill_unsampled(rng, v_e, cfg['gamma']),
                'suboptimal': fill_unsampled(rng, v_s, cfg['gamma']),
                'combined': combine_by_counts(rng, v_e, n_e, v_s, n_s, cfg['gamma'])}
        out[name] = {'maps': maps, 'counts_e': n_e, 'counts_s': n_s,
                     'mse': {k: mse(v, truth) for k, v in maps.items()},
                     'coverage_e': float((n_e > 0).mean()), 'coverage_s': float((n_s > 0).mean())}
    return out


def run_repeats(rng, cfg, estimators, num_repeats):
    """Per estimator: per-repeat MSEs and coverages (arrays), plus repeat 0 for the figures."""
    first, per_repeat = None, {name: {} for name in estimators}
    for r in range(num_repeats):
        out = one_repeat(rng, cfg, estimators)
        first = out if r == 0 else first
        for name in estimators:
            rec = per_repeat[name]
            for key in ('expert', 'suboptimal', 'combined'):
                rec.setdefault(key, []).append(out[name]['mse'][key])
            for key in ('coverage_e', 'coverage_s'):
                rec.setdefault(key, []).append(out[name][key])
    per_repeat = {n: {k: np.array(v) for k, v in rec.items()} for n, rec in per_repeat.items()}
    return per_repeat, first


def mean_se(x):
    return float(np.mean(x)), (float(np.std(x, ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0)


def format_table(per_repeat, estimators):
    """MSE +- s.e. per estimator and data source, paired differences, and coverage."""
    head = (f"{'estimator':>13} | {'expert':>15} | {'suboptimal':>15} | {'combined':>15} | "
            f"{'comb - expert':>15} | {'comb - subopt':>15} | {'coverage e/s':>12} | lowest")
    lines = [head, '-' * len(head)]
    for name in estimators:
        rec = per_repeat[name]
        cells = [mean_se(rec[k]) for k in ('expert', 'suboptimal', 'combined')]
        cells.append(mean_se(rec['combined'] - rec['expert']))
        cells.append(mean_se(rec['combined'] - rec['suboptimal']))
        best = min(('expert', 'suboptimal', 'combined'), key=lambda k: rec[k].mean())
        text = ' | '.join(f'{m:7.3f} +- {s:5.3f}' for m, s in cells)
        cov = f"{rec['coverage_e'].mean():.2f}/{rec['coverage_s'].mean():.2f}"
        lines.append(f'{name:>13} | {text} | {cov:>12} | {best}')
    return '\n'.join(lines)


# ----------------------------------------------------------------------------- figure

def plot_estimator(path, name, first, rec, cfg):
    """Fig. 2 analogue: four value maps (shared scale), MSE bars, visit-difference map."""
    goal, size, vmin = cfg['goal'], cfg['grid_size'], -1.0 / (1.0 - cfg['gamma'])
    fig = plt.figure(figsize=(16, 6.6), layout='constrained')
    grid = fig.add_gridspec(2, 4, width_ratios=[1, 1, 1.1, 1.6])
    maps = [('Ground Truth', first['truth']), ('Expert Dataset', first[name]['maps']['expert']),
            ('Suboptimal Dataset', first[name]['maps']['suboptimal']),
            ('Combined Value Function', first[name]['maps']['combined'])]
    extent = (0, size, 0, size)
    for k, (title, values) in enumerate(maps):
        ax = fig.add_subplot(grid[k // 2, k % 2])
        image = ax.imshow(values.T, origin='lower', extent=extent, vmin=vmin, vmax=0.0,
                          cmap='viridis')
        ax.plot(*goal, 'o', color='lime', ms=9, mec='k')
        if k > 0:
            ax.set_title(f"{title}\nMSE {mse(values, first['truth']):.2f} (repeat 0)", fontsize=9)
        else:
            ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(image, ax=fig.axes[:4], shrink=0.9, label='V(s, g)')

    ax = fig.add_subplot(grid[:, 2])
    keys = ['expert', 'suboptimal', 'combined']
    stats = [mean_se(rec[k]) for k in keys]
    ax.bar(['Expert', 'Suboptimal', 'Combined'], [m for m, _ in stats],
           yerr=[s for _, s in stats], capsize=4, color=['C3', 'C0', 'C2'])
    for i, (m, s) in enumerate(stats):
        ax.text(i, m + s, f'{m:.2f}', ha='center', va='bottom', fontsize=9)
    ax.set_ylabel(f"MSE to ground truth (mean +- s.e., {len(rec['expert'])} datasets)")
    ax.set_title(f'estimator: {name}', fontsize=10)

    ax = fig.add_subplot(grid[:, 3])
    diff = (first['visits_e'] - first['visits_s']).astype(float)
    lim = max(1.0, float(np.abs(diff).max()))
    image = ax.imshow(diff.T, origin='lower', extent=extent, cmap='bwr', vmin=-lim, vmax=lim)
    ax.plot(*goal, 'o', color='lime', ms=9, mec='k')
    ax.set_title('visits: expert - suboptimal\n(red = expert more, blue = suboptimal more)',
                 fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.colorbar(image, ax=ax, shrink=0.7, label='visit-count difference')
    fig.suptitle(f"2-D value estimation: {size}x{size} plane, noise {cfg['expert_noise']:g} vs "
                 f"{cfg['suboptimal_noise']:g}, {cfg['num_expert']} vs {cfg['num_suboptimal']} "
                 f"trajectories, horizon {cfg['horizon']}, gamma {cfg['gamma']:g}", fontsize=11)
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def run(cfg, estimators, num_repeats, seed, out_dir):
    """Repeats, table, one PNG per estimator; returns (per_repeat, list of PNG paths)."""
    for name in estimators:
        if name not in ESTIMATORS:
            raise ValueError(f'unknown estimator {name!r}; choose from {ESTIMATORS}')
    rng = np.random.default_rng(seed)
    per_repeat, first = run_repeats(rng, cfg, estimators, num_repeats)
    print(f"2-D value estimation: L={cfg['grid_size']}, goal={tuple(cfg['goal'])}, "
          f"noise {cfg['expert_noise']:g}/{cfg['suboptimal_noise']:g}, "
          f"{cfg['num_expert']}/{cfg['num_suboptimal']} trajectories, horizon {cfg['horizon']}, "
          f"gamma {cfg['gamma']:g}, {num_repeats} repeats, seed {seed}")
    print(format_table(per_repeat, estimators))
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name in estimators:
        path = os.path.join(out_dir, f'value_estimation_2d_{name}.png')
        plot_estimator(path, name, first, per_repeat[name], cfg)
        print(f'wrote {path}')
        paths.append(path)
    return per_repeat, paths


def config_from_flags():
    return dict(grid_size=FLAGS.grid_size, goal=(FLAGS.goal_x, FLAGS.goal_y),
                goal_radius=FLAGS.goal_radius, expert_noise=FLAGS.expert_noise,
                suboptimal_noise=FLAGS.suboptimal_noise, num_expert=FLAGS.num_expert,
                num_suboptimal=FLAGS.num_suboptimal, horizon=FLAGS.horizon, gamma=FLAGS.gamma)


def define_flags():
    """Defines the absl flags; called only when run as a script, so that the modules can be
    imported side by side (and next to main.py's flags) without a DuplicateFlagError."""
    flags.DEFINE_integer('grid_size', 20, 'Side L of the square plane, in unit cells.')
    flags.DEFINE_float('goal_x', 15.0, 'Goal position, x.')
    flags.DEFINE_float('goal_y', 15.0, 'Goal position, y.')
    flags.DEFINE_float('goal_radius', 1.0, 'Goal region: Chebyshev distance to the goal <= this.')
    flags.DEFINE_float('expert_noise', 1.0, 'Action noise std of the expert trajectories.')
    flags.DEFINE_float('suboptimal_noise', 10.0, 'Action noise std of the suboptimal trajectories.')
    flags.DEFINE_integer('num_expert', 20, 'Number of expert trajectories.')
    flags.DEFINE_integer('num_suboptimal', 20, 'Number of suboptimal trajectories.')
    flags.DEFINE_integer('horizon', 100, 'Maximum steps per trajectory.')
    flags.DEFINE_float('gamma', 0.95, 'Discount factor.')
    flags.DEFINE_list('estimators', ['mc', 'shortest_path'], 'Value estimators to run.')
    flags.DEFINE_integer('num_repeats', 100, 'Independent datasets to average the MSE over.')
    flags.DEFINE_integer('seed', 0, 'Seed of np.random.default_rng.')
    flags.DEFINE_string('out_dir', 'results/didactic', 'Where the PNGs go.')


def main(argv):
    del argv
    run(config_from_flags(), FLAGS.estimators, FLAGS.num_repeats, FLAGS.seed, FLAGS.out_dir)


if __name__ == '__main__':
    define_flags()
    app.run(main)
