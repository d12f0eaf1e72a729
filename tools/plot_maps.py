"""Pictures of what a run's agent learned: top-down maze maps (PNG) for one evaluation task.

    python -m tools.plot_maps --run_dir=exp/probe/pointmaze-medium-navigate-v0_hiql_sd000 --task_id=1 \\
        --out_dir=results/maps

(``python tools/plot_maps.py ...`` works too.) ``--step`` picks ``params_<step>.pkl`` (default: the
latest), ``--grid_per_cell`` the grid resolution (points per cell side), ``--eval_episodes`` how
many evaluation episodes to draw (default: the run's own ``--eval_episodes``). Files, named
``<prefix>_step<step>_task<k>_<picture>.png`` with prefix ``maps`` inside the run directory and the
run directory's name elsewhere:

* ``value``: V(s, g) over the free cells for the task's goal observation g (gold star; the task's
  start cell is the white circle). An agent with a novelty network (DreamHIQL) gets three panels
  on one colour scale: V_exploit, V_explore and V_mix = (1 - R(s)) V_exploit + R(s) V_explore
  (the value its low-level advantage uses after warm-up). Agents without ``mean_value`` (GCBC,
  GCIQL, QRL, CRL) get no value picture.
* ``novelty`` (agents with ``novelty(observations)``, i.e. DreamHIQL): R(s) on the scale
  [A_minus, A_plus], beside the visit densities of D_high and D_low on one log scale.
  ``density`` (every other agent): the D_high density (and D_low's, if the run had one).
  Densities are the share of the dataset's states in each grid square, from the files in
  flags.json (``data.train_path``, ``data.suboptimal_path``; the D_low subset is the one the run
  used, re-drawn with ``take_episodes`` from ``data.suboptimal_requested_transitions`` and
  ``flags.suboptimal_seed``).
* ``paths``: the x-y paths of the task's evaluation episodes, green if they reached the goal, red
  if not. They are the run's own evaluation episodes: episodes are seeded by (run seed, task,
  episode) (``utils.evaluation``), so with the run's temperature (0 = deterministic) the re-run
  reproduces them exactly.

The agent is rebuilt from flags.json: config ``flags.json['agent']``, class
``agents.agents[agent_name]``, example shapes from the environment, then
``utils.flax_utils.restore_agent``. The goal g is the goal observation of the task's episode 0.

Observations at grid points. PointMaze: the observation is the x-y position, so the grid points
are the observations. Locomotion bodies (AntMaze: 29 numbers, HumanoidMaze: 69; x-y are the first
two in every body): the grid point's x-y replace the x-y of the D_high state that is nearest in
x-y (a k-d tree over all D_high states), so joint angles, velocities and the rest are those of a
real state seen near that point. The maps therefore show V and R for the posture of one nearby
dataset state, not an average over postures.

``main.py --plot_maps`` calls :func:`plot_maps_at_eval` after every evaluation (task 1, into the
run directory).
"""

import functools
import glob
import json
import os
import re
import sys

if __package__ in (None, ''):  # run as ``python tools/plot_maps.py``: make the repository importable
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import jax.numpy as jnp
import matplotlib.colors as mcolors
import ml_collections
import numpy as np
from absl import app, flags

from agents import agents
from envs.env_utils import env_name_from_dataset, load_dataset, make_env
from utils.datasets import take_episodes
from utils.evaluation import evaluate
from utils.flax_utils import restore_agent
from utils.maze_plots import MazeGeometry, maze_grid, plot_map_groups, plot_paths

EXPLORE = 'explore_'  # DreamHIQL's explore value prefix (agents/dream_hiql.py)
CHUNK = 4096  # grid points per network call


# --- the run: flags.json, checkpoint, agent ----------------------------------------------------


def read_run(run_dir):
    path = os.path.join(run_dir, 'flags.json')
    if not os.path.exists(path):
        raise FileNotFoundError(f'{run_dir} holds no flags.json; --run_dir must be a main.py run directory.')
    with open(path) as f:
        return json.load(f)


def checkpoint_steps(run_dir):
    steps = [int(m.group(1)) for p in glob.glob(os.path.join(run_dir, 'params_*.pkl'))
             if (m := re.fullmatch(r'params_(\d+)\.pkl', os.path.basename(p)))]
    return sorted(steps)


def tuples(value):
    """JSON lists back to tuples (hidden sizes), so the frozen agent config stays hashable under jit."""
    if isinstance(value, dict):
        return {k: tuples(v) for k, v in value.items()}
    if isinstance(value, list):
        return tuple(tuples(v) for v in value)
    return value


def build_agent(run_info, env):
    """The structure of an agent of the run's class and config, shaped by the environment's spaces.

    ``jax.eval_shape`` traces ``create`` without running it: the leaves are shapes only, which is all
    ``restore_agent`` needs (it puts the checkpoint's arrays in their place), and nothing is
    initialised or compiled.
    """
    config = ml_collections.ConfigDict(tuples(run_info['agent']))
    ex_observations = np.zeros((1, env.observation_space.shape[-1]), np.float32)
    ex_actions = np.zeros((1, env.action_space.shape[-1]), np.float32)
    return jax.eval_shape(lambda: agents[config.agent_name].create(0, ex_observations, ex_actions, config))


def load_agent(run_dir, run_info, env, step=None):
    """(agent restored from ``params_<step>.pkl``, step); ``step=None`` = the latest checkpoint."""
    if step is None:
        steps = checkpoint_steps(run_dir)
        if not steps:
            raise FileNotFoundError(f'{run_dir} holds no params_<step>.pkl checkpoint.')
        step = steps[-1]
    return restore_agent(build_agent(run_info, env), run_dir, step), int(step)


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
        fig.savefig(path_for(picture), dpi=110)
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


# --- command line ------------------------------------------------------------------------------


def define_flags():
    flags.DEFINE_string('run_dir', None, 'A main.py run directory (holds flags.json and params_<step>.pkl).')
    flags.DEFINE_integer('step', None, 'Checkpoint step (default: the latest params_<step>.pkl).')
    flags.DEFINE_integer('task_id', 1, 'Evaluation task (1-5).')
    flags.DEFINE_string('out_dir', None, 'Where the PNGs go (default: the run directory).')
    flags.DEFINE_integer('grid_per_cell', 8, 'Grid points per maze-cell side.')
    flags.DEFINE_integer('eval_episodes', None, "Episodes to draw (default: the run's --eval_episodes).")
    flags.mark_flag_as_required('run_dir')


def main(_):
    f = flags.FLAGS
    try:
        run_info = read_run(f.run_dir)
        env_name = env_name_from_dataset(run_info['flags']['env_name'])
        num_episodes = f.eval_episodes or run_info['flags'].get('eval_episodes', 20)
        num_envs = max(1, min(num_episodes, run_info['flags'].get('eval_num_envs', 50)))
        envs = [make_env(env_name) for _ in range(num_envs)]
        agent, step = load_agent(f.run_dir, run_info, envs[0], f.step)
        out_dir = f.out_dir or f.run_dir
        same = os.path.abspath(out_dir) == os.path.abspath(f.run_dir)
        prefix = 'maps' if same else os.path.basename(os.path.normpath(f.run_dir))
        written = make_maps(agent, envs, run_info, step, f.task_id, out_dir, prefix, f.grid_per_cell, num_episodes)
    except (FileNotFoundError, ValueError) as e:
        print(f'error: {e}', file=sys.stderr)
        sys.exit(2)
    for path in written:
        print(path)


if __name__ == '__main__':
    define_flags()
    app.run(main)
