"""Pictures of what a run's agent learned: top-down maze maps (PNG) for one evaluation task.

    python -m tools.plot_maps --run_dir=exp/probe/pointmaze-medium-navigate-v0_hiql_sd000 --task_id=1 \\
        --out_dir=results/maps

(``python tools/plot_maps.py ...`` works too.) ``--step`` picks ``params_<step>.msgpack`` (default: the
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

``main.py --plot_maps`` draws the same maps after every evaluation (task 1, into the run directory)
with ``utils.agent_maps.plot_maps_at_eval``, where the map code lives; this file is its command line.
"""


import glob
import os
import re
import sys

if __package__ in (None, ''):  # run as ``python tools/plot_maps.py``: make the repository importable
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax
import ml_collections
import numpy as np
from absl import flags

from agents import agents
from envs.env_utils import env_name_from_dataset, make_env
from utils.agent_maps import grid_observations, make_maps, read_run  # noqa: F401  (grid_observations: tests)
from utils import flag_defs as fd
from utils.flax_utils import restore_agent
from utils.validation import run_absl


# --- the run: checkpoint, agent ----------------------------------------------------------------


def checkpoint_steps(run_dir):
    """Steps of the run's ``params_<step>.msgpack`` (or older ``.pkl``) checkpoints, ascending."""
    steps = {int(m.group(1)) for p in glob.glob(os.path.join(run_dir, 'params_*'))
             if (m := re.fullmatch(r'params_(\d+)\.(msgpack|pkl)', os.path.basename(p)))}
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


def load_agent(run_dir, run_info, env, step=None, allow_pickle=False):
    """(agent restored from ``params_<step>.msgpack``, step); ``step=None`` = the latest checkpoint."""
    if step is None:
        steps = checkpoint_steps(run_dir)
        if not steps:
            raise FileNotFoundError(f'{run_dir} holds no params_<step>.msgpack checkpoint.')
        step = steps[-1]
    return restore_agent(build_agent(run_info, env), run_dir, step, allow_pickle), int(step)


# --- command line ------------------------------------------------------------------------------


def define_flags():
    fd.text('run_dir', None, 'A main.py run directory (holds flags.json and params_<step>.msgpack).', 'existing_dir',
            optional=False, fix='a main.py run directory (holds flags.json)')
    fd.integer('step', None, 'Checkpoint step (default: the latest params_<step>.msgpack).', 0)
    flags.DEFINE_bool('allow_pickle', False, 'Also open a run\'s older params_<step>.pkl checkpoints (pickle can run '
                      'code when opened: only for runs you trust).')
    fd.integer('task_id', 1, 'Evaluation task (1-5).', 1, 5)
    fd.text('out_dir', None, 'Where the PNGs go (default: the run directory).', 'writable_dir')
    fd.integer('grid_per_cell', 8, 'Grid points per maze-cell side.', 1, 64)  # per_cell^2 value calls per cell
    fd.integer('eval_episodes', None, "Episodes to draw (default: the run's --eval_episodes).", 1)


def main(_):
    f = flags.FLAGS
    try:
        run_info = read_run(f.run_dir)
        env_name = env_name_from_dataset(run_info['flags']['env_name'])
        num_episodes = f.eval_episodes or run_info['flags'].get('eval_episodes', 20)
        num_envs = max(1, min(num_episodes, run_info['flags'].get('eval_num_envs', 50)))
        envs = [make_env(env_name) for _ in range(num_envs)]
        agent, step = load_agent(f.run_dir, run_info, envs[0], f.step, f.allow_pickle)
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
    run_absl(main)
