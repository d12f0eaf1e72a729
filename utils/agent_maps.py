"""Maps of what an agent learned, drawn from the agent itself: V, R(s), dataset densities, paths.

``main.py --plot_maps`` calls :func:`plot_maps_at_eval` after every evaluation (task 1, into the
run directory); ``tools/plot_maps.py`` draws the same maps from a run's saved checkpoint. The
pictures and the choice of observations at grid points are described in ``tools/plot_maps.py``.
"""

import functools
import json
import os
import sys

import jax
import jax.numpy as jnp
import matplotlib.colors as mcolors
import numpy as np

from utils.datasets import load_dataset, take_episodes
from utils.evaluation import evaluate
from utils.maze_plots import MazeGeometry, maze_grid, plot_map_groups, plot_paths
from utils.files import save_figure

EXPLORE = 'explore_'  # DreamHIQL's explore value prefix (agents/dream_hiql.py)
CHUNK = 4096  # grid points per network call


def read_run(run_dir):
    path = os.path.join(run_dir, 'flags.json')
    if not os.path.exists(path):
        raise FileNotFoundError(f'{run_dir} holds no flags.json; give a main.py run directory.')
    with open(path) as f:
        return json.load(f)


# --- data: densities and templates -------------------------------------------------------------


@functools.lru_cache(maxsize=4)
def dataset_observations(path, num_transitions=None, seed=0):
    """Observations of a dataset file (the D_low subset the run used when ``num_transitions`` is set)."""
    dataset = load_dataset(path)
    if num_transitions is not None:
        dataset, _ = take_episodes(dataset, int(num_transitions), int(seed))
    return dataset['observations']


def run_datasets(run_info):
    """{'D_high': observations, 'D_low': observations or absent} from flags.json's data entries."""
    data, run_flags = run_info.get('data', {}), run_info.get('flags', {})
    out = {}
    if data.get('train_path') and os.path.exists(data['train_path']):
        out['D_high'] = dataset_observations(data['train_path'])
    if data.get('suboptimal_path') and os.path.exists(data['suboptimal_path']):
        out['D_low'] = dataset_observations(data['suboptimal_path'], data.get('suboptimal_requested_transitions'),
                                            run_flags.get('suboptimal_seed', 0))
    return out


def grid_observations(grid_xy, ob_dim, states=None):
    """Observations at the grid points (module docstring): x-y itself, or the x-y-nearest state with x-y replaced."""
    grid_xy = np.asarray(grid_xy, np.float32)
    if ob_dim == 2:
        return grid_xy
    if states is None:
        raise ValueError(f'Observations of dim {ob_dim} need dataset states to fill in everything but x-y.')
    from scipy.spatial import cKDTree

    _, nearest = cKDTree(states[:, :2]).query(grid_xy)
    obs = np.array(states[nearest], dtype=np.float32)
    obs[:, :2] = grid_xy
    return obs


# --- the agent on the grid ---------------------------------------------------------------------


@jax.jit
def _value_maps(agent, observations, goals):
    out = {'V': agent.mean_value(observations, goals)}
    if hasattr(agent, 'novelty'):
        r = agent.novelty(observations)
        out['V_explore'] = agent.mean_value(observations, goals, prefix=EXPLORE)
        out['R'] = r
        out['V_mix'] = (1 - r) * out['V'] + r * out['V_explore']
    return out


@jax.jit
def _novelty_map(agent, observations):
    return agent.novelty(observations)


def agent_maps(agent, observations, goal):
    """Per-point arrays: 'V' (and for DreamHIQL 'V_explore', 'V_mix', 'R'); only 'R' for a value-less agent."""
    chunks = []
    for start in range(0, len(observations), CHUNK):
        obs = jnp.asarray(observations[start:start + CHUNK])
        if hasattr(agent, 'mean_value'):
            goals = jnp.broadcast_to(jnp.asarray(goal, jnp.float32), obs.shape)
            chunks.append(jax.device_get(_value_maps(agent, obs, goals)))
        elif hasattr(agent, 'novelty'):
            chunks.append({'R': jax.device_get(_novelty_map(agent, obs))})
        else:
            chunks.append({})
    return {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}


# --- pictures ----------------------------------------------------------------------------------


def make_maps(agent, envs, run_info, step, task_id=1, out_dir='.', prefix='maps', grid_per_cell=8, num_episodes=None):
    """Write the value, novelty-or-density and paths PNGs of one task; returns their paths."""
    run_flags = run_info.get('flags', {})
    config = run_info['agent']
    env = envs[0]
    u = env.unwrapped
    if not 1 <= task_id <= u.num_tasks:
        raise ValueError(f'--task_id must be in 1..{u.num_tasks} (got {task_id}).')
    num_episodes = num_episodes or run_flags.get('eval_episodes', 20)
    name = f"{config['agent_name']} on {run_flags.get('env_name', '?')}, step {step}"
    task = u.task_infos[task_id - 1]
    geometry = MazeGeometry.from_env(env)
    grid = maze_grid(geometry, grid_per_cell)
    datasets = run_datasets(run_info)
    os.makedirs(out_dir, exist_ok=True)

    episodes = []
    evaluate(agent, envs, task_id, num_episodes, seed=run_flags.get('seed', 0),
             temperature=run_flags.get('eval_temperature', 0.0), eval_gaussian=run_flags.get('eval_gaussian'),
             trajectories=episodes)
    goal = episodes[0]['goal']
    goal_xy, start_xy = goal[:2], np.asarray(task['init_xy'])
    ob_dim = env.observation_space.shape[-1]
    maps = agent_maps(agent, grid_observations(grid.xy, ob_dim, datasets.get('D_high')), goal)

    def path_for(picture):
        return os.path.join(out_dir, f'{prefix}_step{step}_task{task_id}_{picture}.png')

    written = []

    def save(fig, picture):
        save_figure(fig, path_for(picture), dpi=110)
        written.append(path_for(picture))

    marks = dict(goal_xy=goal_xy, start_xy=start_xy)
    goal_text = f"task {task_id}'s goal (star) from its start (circle)"
    if 'V_explore' in maps:
        warm = config.get('warmup_steps') or 0
        mix = 'V_mix = (1-R) V_exploit + R V_explore' + (f' (policy uses V_exploit until step {warm})'
                                                          if step <= warm else '')
        panels = [('V_exploit(s, g)', grid.image(maps['V'])), ('V_explore(s, g)', grid.image(maps['V_explore'])),
                  (mix, grid.image(maps['V_mix']))]
        save(plot_map_groups(geometry, [dict(panels=panels, label='value (shared scale)')],
                             f'{name}: values towards {goal_text}', **marks), 'value')
    elif 'V' in maps:
        save(plot_map_groups(geometry, [dict(panels=[('V(s, g)', grid.image(maps['V']))], label='value')],
                             f'{name}:\nV(s, g) towards {goal_text}', **marks), 'value')

    square = f'{grid.pixel_size:g} x {grid.pixel_size:g} square'
    density_panels = [(f"{k} visit density ({len(v):,} states)", grid.density(np.asarray(v)[:, :2]))
                      for k, v in datasets.items()]
    density_group = dict(panels=density_panels, log=True, cmap='Blues', label=f'share of states per {square} (log)')
    if 'R' in maps:
        a_minus, a_plus = config.get('a_minus', 0.0), config.get('a_plus', 1.0)
        novelty_group = dict(panels=[('novelty ratio R(s)', grid.image(maps['R']))], cmap='plasma',
                             norm=mcolors.Normalize(a_minus, a_plus), extend='both',
                             label=f'R(s), from A_minus={a_minus:g} (D_high) to A_plus={a_plus:g} (D_low)')
        groups = [novelty_group] + ([density_group] if density_panels else [])
        save(plot_map_groups(geometry, groups, f'{name}: novelty ratio R(s) and the visit densities of its '
                             'two datasets', **marks), 'novelty')
    elif density_panels:
        save(plot_map_groups(geometry, [density_group], f'{name}:\ntraining data visit density', **marks), 'density')

    reached = sum(ep['success'] > 0 for ep in episodes)
    paths = [dict(xy=ep['observations'][:, :2], success=ep['success'] > 0) for ep in episodes]
    save(plot_paths(geometry, paths, f'{name}:\ntask {task_id}, {len(episodes)} evaluation episodes, '
                    f'{reached} reached the goal', goal_xy=goal_xy), 'paths')
    return written


def plot_maps_at_eval(agent, envs, run_dir, step):
    """``main.py --plot_maps``: task 1's maps of ``agent`` at ``step`` into ``run_dir`` (reads its flags.json).

    A failure (say, a dataset file moved away) is reported as one warning line and training goes on:
    pictures are not worth a lost run.
    """
    try:
        return make_maps(agent, envs, read_run(run_dir), step, task_id=1, out_dir=run_dir, prefix='maps')
    except Exception as e:  # noqa: BLE001 (deliberately broad, see above)
        print(f'warning: --plot_maps failed at step {step} ({type(e).__name__}: {e}); training continues.',
              file=sys.stderr)
        return []
