"""Collect an OGBench-format locomotion-maze dataset with a noisy oracle (OGBench's pipeline, our code).

    python data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 --dataset_type=navigate \
        --noise=0.5 --num_episodes=1000 --max_episode_steps=1001 \
        --save_path=~/.ogbench/data/pointmaze-medium-navigate-v0.npz

Collection, per episode (OGBench ``data_gen_scripts/generate_locomaze.py``):
  * start in a uniformly random free cell; the goal is a uniformly random vertex cell (navigate,
    path, explore) or a cell at BFS distance exactly 4 (stitch; the start cell if there is none);
  * each step the oracle direction d is the unit vector towards the BFS subgoal cell's centre
    (explore: a random unit vector redrawn every 10 steps); the point body acts with a = d, ant and
    humanoid with a = expert([state obs without x-y; d]), the deterministic (temperature 0) action
    of a SAC expert trained by ``data_gen/train_expert.py`` (``--restore_path``, ``--restore_epoch``;
    its ``params_<step>.msgpack``, or a pickle ``params_<step>.pkl`` only with ``--allow_pickle``);
  * noise: a <- clip(a + N(0, noise^2), -1, 1), per dimension;
  * navigate: each time the goal is reached a new vertex goal is drawn;
  * exactly ``max_episode_steps`` rows per episode, ``terminals`` True on the last one.
``num_episodes + num_episodes // 10`` episodes are run; the last 10 % go to ``<save_path>-val.npz``.

Differences from OGBench: our cell choices and action noise come from one ``np.random.Generator``
seeded by ``--seed``, and the environment's own numpy-global draws (reset jitter, teleports) are
seeded from it too, so the same seed gives the same file (OGBench's generator is unseeded).
Files are written atomically (temporary file, then rename).
"""

import io
import json
import os
import sys

if __package__ in (None, ''):  # allow `python data_gen/generate_locomaze.py` from the repo root
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np
import tqdm
from absl import flags

from envs.env_utils import make_env, registered_env_ids
from envs.maze_utils import MazeOracle, ScopedNumpyRNG, bfs_distances, free_cells, vertex_cells
from utils import flag_defs as fd
from utils.files import atomic_write_bytes, sweep_temporaries
from utils.flax_utils import CheckpointError, load_state, save_state
from utils.validation import run_absl

DATASET_TYPES = ('navigate', 'stitch', 'explore', 'path')
EXPLORE_RESAMPLE_STEPS = 10
STITCH_DISTANCE = 4


def pick_goal_cell(rng, dataset_type, init_ij, maze_map, vertices):
    if dataset_type == 'stitch':
        dist = bfs_distances(maze_map, init_ij)
        candidates = [tuple(c) for c in zip(*np.nonzero(dist == STITCH_DISTANCE))]
        return candidates[rng.integers(len(candidates))] if candidates else init_ij
    return vertices[rng.integers(len(vertices))]


def point_policy(ob, direction):
    """The point body's oracle action is the direction itself."""
    return direction


CHECKPOINT_SUFFIXES = ('.msgpack', '.pkl')  # what utils.flax_utils.restore_agent reads, in its order


def latest_epoch(restore_path):
    """The largest N of the ``params_<N>.msgpack`` (or pickle ``params_<N>.pkl``) files in ``restore_path``.

    None if there are none.
    """
    steps = []
    for f in os.listdir(restore_path):
        for suffix in CHECKPOINT_SUFFIXES:
            if f.startswith('params_') and f.endswith(suffix) and f[len('params_'):-len(suffix)].isdigit():
                steps.append(int(f[len('params_'):-len(suffix)]))
    return max(steps) if steps else None


def checkpoint_file(restore_path, epoch):
    """The file ``restore_agent`` reads for ``epoch``: the msgpack one if it is there, else the pickle one."""
    msgpack_file = os.path.join(restore_path, f'params_{epoch}.msgpack')
    return msgpack_file if os.path.exists(msgpack_file) else os.path.join(restore_path, f'params_{epoch}.pkl')


class ExpertPolicy:
    """A SAC locomotion expert steered by the oracle: a = tanh(mean(pi([state_ob[2:]; d]))) (temperature 0).

    The input is the maze env's *state* observation without x-y (read from the env, as OGBench does,
    so it is also right for pixel envs and after a teleport) followed by the unit direction d: the
    layout ``data_gen/train_expert.py`` trains on.
    """

    def __init__(self, agent, env):
        import jax

        self.agent = agent
        self.unwrapped = env.unwrapped
        self.key = jax.random.PRNGKey(0)  # unused at temperature 0

    def __call__(self, ob, direction):
        from data_gen.expert_utils import expert_input

        x = expert_input(self.unwrapped.get_ob(ob_type='states'), direction)
        return np.asarray(self.agent.sample_actions(x, seed=self.key, temperature=0.0))


def make_body_policy(env_name, restore_path=None, restore_epoch=None, env=None, allow_pickle=False):
    """Map (observation, oracle direction) -> action before noise, for the env's body.

    Point: the direction itself. Ant / humanoid: the SAC expert in ``restore_path`` (its config from
    ``flags.json``, parameters from ``params_<restore_epoch>.msgpack``; the latest one if the epoch is None),
    which must have been trained on the matching online task (``online-ant-xy-v0`` / ``online-humanoid-xy-v0``).
    A pickle ``params_<restore_epoch>.pkl`` is opened only with ``allow_pickle=True`` (pickles can run code).
    """
    if env_name.startswith('pointmaze'):
        return point_policy
    from data_gen.expert_utils import EXPERT_TASKS, load_expert  # jax/flax only for bodies with an expert

    parts = env_name.split('-')
    body = parts[1] if parts[0] == 'visual' else parts[0]
    if body not in EXPERT_TASKS:
        raise SystemExit(f'No oracle policy for {env_name}: only pointmaze, antmaze and humanoidmaze are supported.')
    task = EXPERT_TASKS[body]
    short = task.split('-')[1]
    train_cmd = f'bash data_gen/commands.sh expert_{short}'  # writes experts/<short> (data_gen/README.md)
    if env is None:
        raise ValueError('make_body_policy needs the maze env for ant and humanoid bodies.')
    if restore_path is None:
        raise SystemExit(f'Collecting {env_name} needs a locomotion expert: pass --restore_path (a directory written '
                         f'by `{train_cmd}`) and --restore_epoch.')
    restore_path = os.path.expanduser(restore_path)
    if not os.path.isdir(restore_path):
        raise SystemExit(f'--restore_path={restore_path} is not a directory; train an expert with `{train_cmd}`.')
    if restore_epoch is None:
        restore_epoch = latest_epoch(restore_path)
        if restore_epoch is None:
            raise SystemExit(f'No params_<step>.msgpack in {restore_path}.')
        print(f'Using the latest expert checkpoint: {checkpoint_file(restore_path, restore_epoch)}')
    try:
        agent, expert_flags = load_expert(restore_path, restore_epoch, allow_pickle=allow_pickle)
    except (FileNotFoundError, CheckpointError) as e:
        raise SystemExit(str(e)) from None
    if expert_flags['flags']['env_name'] != task:
        raise SystemExit(f"The expert in {restore_path} was trained on {expert_flags['flags']['env_name']}, but "
                         f'{env_name} needs one trained on {task}.')
    expected = len(env.unwrapped.get_ob(ob_type='states'))  # state obs: x-y + body; the expert sees body + d
    got = expert_flags.get('dims', {}).get('obs_dim')
    if got is not None and got != expected:
        raise SystemExit(f'Expert input dimension {got} does not match {env_name}: its state observation has '
                         f'{expected} entries, so the expert needs {expected} - 2 (x-y) + 2 (direction).')
    return ExpertPolicy(agent, env)


def collect_episode(env, oracle, policy, rng, dataset_type, noise, max_episode_steps, free, vertices):
    """One episode of exactly ``max_episode_steps`` rows; returns (arrays dict, goals reached)."""
    u = env.unwrapped
    init_ij = free[rng.integers(len(free))]
    goal_ij = pick_goal_cell(rng, dataset_type, init_ij, u.maze_map, vertices)
    ob, _ = env.reset(options=dict(task_info=dict(init_ij=init_ij, goal_ij=goal_ij)))
    rows = {k: [] for k in ('observations', 'actions', 'terminals', 'qpos', 'qvel')}
    reached = 0
    direction = None
    for t in range(max_episode_steps):
        if dataset_type == 'explore':
            if t % EXPLORE_RESAMPLE_STEPS == 0:
                direction = rng.standard_normal(2)
                direction = direction / (np.linalg.norm(direction) + 1e-6)
        else:
            direction = oracle.direction(u.get_xy(), u.cur_goal_xy)
        action = np.asarray(policy(ob, direction), dtype=np.float64)
        action = np.clip(action + rng.normal(0.0, noise, size=action.shape), -1.0, 1.0)
        rows['qpos'].append(u.data.qpos.copy())
        rows['qvel'].append(u.data.qvel.copy())
        next_ob, _, _, _, info = env.step(action)
        rows['observations'].append(ob)
        rows['actions'].append(action)
        rows['terminals'].append(t == max_episode_steps - 1)
        if info['success'] and dataset_type != 'explore':
            reached += 1
            if dataset_type == 'navigate':
                goal_ij = vertices[rng.integers(len(vertices))]
                u.set_goal(goal_ij=goal_ij)
        ob = next_ob
    arrays = {k: np.asarray(v) for k, v in rows.items()}
    return arrays, reached


def save_npz(path, arrays):
    """``np.savez_compressed`` through a temporary file and a rename (a kill leaves the old file or none)."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def to_file_arrays(episodes):
    cat = {k: np.concatenate([e[k] for e in episodes]) for k in episodes[0]}
    return dict(
        observations=cat['observations'].astype(np.float32),
        actions=cat['actions'].astype(np.float32),
        terminals=cat['terminals'].astype(bool),
        qpos=cat['qpos'].astype(np.float32),
        qvel=cat['qvel'].astype(np.float32),
    )


def rng_states(rng, env_rng, env):
    """Every RNG state of a collection, JSON-able (the legacy global state's key array as a list)."""
    u = env.unwrapped
    name, keys, pos, has_gauss, cached = env_rng.state
    return dict(rng=rng.bit_generator.state, env_global=[name, keys.tolist(), pos, has_gauss, cached],
                env_np_random=u.np_random.bit_generator.state, action_space=u.action_space.np_random.bit_generator.state)


PARTIAL_FORMAT = 'partial-collection'


def save_partial(path, settings, episodes, reached, rng, env_rng, env):
    """Episodes so far (their arrays, dtypes kept) and every RNG state, atomically: a killed collection
    continues exactly. msgpack in the checkpoint envelope (utils.flax_utils.save_state), no pickle."""
    meta = dict(settings=settings, reached=reached, rngs=rng_states(rng, env_rng, env))
    save_state(path, dict(episodes=episodes), meta, PARTIAL_FORMAT)


def resume_partial(path, settings, rng, env_rng, env):
    """Continue from ``path`` if it holds a collection with the same settings; else start empty."""
    if not os.path.exists(path):
        return [], []
    try:
        tree, state = load_state(path, PARTIAL_FORMAT)
    except CheckpointError as e:
        raise SystemExit(f'{e} Delete it to start the collection over.') from None
    if state['settings'] != json.loads(json.dumps(settings)):  # as stored: JSON
        raise SystemExit(f'{path} holds a partial collection with other settings ({state["settings"]}); delete it to '
                         'start over.')
    u = env.unwrapped
    rng.bit_generator.state = state['rngs']['rng']
    name, keys, pos, has_gauss, cached = state['rngs']['env_global']
    env_rng.state = (name, np.asarray(keys, np.uint32), pos, has_gauss, cached)
    u.np_random.bit_generator.state = state['rngs']['env_np_random']
    u.action_space.np_random.bit_generator.state = state['rngs']['action_space']
    episodes = list(tree['episodes'])
    print(f"Resuming the collection from {path}: {len(episodes)} episodes done.")
    return episodes, state['reached']


def generate(env_name, dataset_type, noise, num_episodes, max_episode_steps, seed, save_path,
             restore_path=None, restore_epoch=None, progress=True, checkpoint_every=100, allow_pickle=False):
    """Collect and save train and val files; returns a summary dict.

    Every ``checkpoint_every`` episodes the collection so far and all RNG states are saved to
    ``<save_path>.partial.msgpack``; running the same command again continues from there and writes the
    same files as an uninterrupted run. ``allow_pickle`` lets a pickle expert checkpoint be opened
    (it changes which files may be read, never the collected data).
    """
    if dataset_type not in DATASET_TYPES:
        raise SystemExit(f'--dataset_type must be one of {DATASET_TYPES}, got {dataset_type!r}.')
    if num_episodes <= 0 or max_episode_steps < 2 or noise < 0:
        raise SystemExit('--num_episodes must be > 0, --max_episode_steps >= 2 and --noise >= 0.')
    save_path = os.path.expanduser(save_path)
    if not save_path.endswith('.npz'):
        raise SystemExit(f'--save_path must end with .npz (got {save_path!r}).')
    os.makedirs(os.path.dirname(os.path.abspath(save_path)), exist_ok=True)
    # what a killed or failed write of this file's collection left (its other files are left alone)
    sweep_temporaries(os.path.dirname(os.path.abspath(save_path)), prefix=os.path.basename(save_path)[:-len('.npz')])

    env = make_env(env_name, terminate_at_goal=False, max_episode_steps=max_episode_steps)
    oracle = MazeOracle.from_env(env)
    policy = make_body_policy(env_name, restore_path, restore_epoch, env=env, allow_pickle=allow_pickle)
    maze_map = env.unwrapped.maze_map
    free, vertices = free_cells(maze_map), vertex_cells(maze_map)

    rng = np.random.default_rng(seed)
    env_rng = ScopedNumpyRNG(int(rng.integers(2**31)))
    env.reset(seed=int(rng.integers(2**31)))
    env.action_space.seed(int(rng.integers(2**31)))

    total = num_episodes + num_episodes // 10
    settings = dict(env_name=env_name, dataset_type=dataset_type, noise=noise, num_episodes=num_episodes,
                    max_episode_steps=max_episode_steps, seed=seed, restore_path=restore_path,
                    restore_epoch=restore_epoch)
    partial_path = save_path + '.partial.msgpack'
    episodes, reached = resume_partial(partial_path, settings, rng, env_rng, env)
    bar = tqdm.trange(total, desc=f'{env_name} {dataset_type} noise={noise:g}', disable=not progress,
                      initial=len(episodes))
    for i in range(len(episodes), total):
        with env_rng.active():
            arrays, n = collect_episode(env, oracle, policy, rng, dataset_type, noise, max_episode_steps, free,
                                        vertices)
        episodes.append(arrays)
        reached.append(n)
        bar.update(1)
        if checkpoint_every and (i + 1) % checkpoint_every == 0 and i + 1 < total:
            save_partial(partial_path, settings, episodes, reached, rng, env_rng, env)
    bar.close()

    train, val = to_file_arrays(episodes[:num_episodes]), None
    save_npz(save_path, train)
    val_path = save_path.replace('.npz', '-val.npz')
    if num_episodes // 10 > 0:
        val = to_file_arrays(episodes[num_episodes:])
        save_npz(val_path, val)
    reached = np.asarray(reached[:num_episodes])
    if os.path.exists(partial_path):
        os.remove(partial_path)  # the finished files replace the partial collection
    summary = dict(
        save_path=save_path, val_path=val_path if val is not None else None,
        transitions=int(len(train['observations']) - num_episodes), rows=int(len(train['observations'])),
        episodes=num_episodes, success_share=float(np.mean(reached > 0)), goals_per_episode=float(reached.mean()),
    )
    return summary


FLAGS = flags.FLAGS
MAZE_BODIES = ('pointmaze', 'antmaze', 'humanoidmaze')  # the bodies with an oracle policy for collection


def is_maze_env(env_id):
    return env_id.split('-')[0] in MAZE_BODIES and env_id in registered_env_ids()


fd.text('env_name', 'pointmaze-medium-v0', 'Environment id, e.g. pointmaze-large-v0.', 'custom', test=is_maze_env,
        words=f"a registered {', '.join(MAZE_BODIES)} environment id",
        fix='e.g. pointmaze-medium-v0 or antmaze-large-v0')
fd.choice('dataset_type', 'navigate', DATASET_TYPES, 'navigate, stitch, explore or path.')
fd.text('restore_path', None, 'Expert directory written by data_gen/train_expert.py (ant: experts/ant, '
        'humanoid: experts/humanoid); unused for pointmaze.', 'existing_dir',
        fix='the expert directory, e.g. experts/ant')
fd.integer('restore_epoch', None, 'Expert checkpoint step (params_<step>.msgpack; ant 400000, humanoid '
           '40000000); default: the latest in --restore_path.', 0)
flags.DEFINE_bool('allow_pickle', False, 'Also open an expert saved as a pickle (params_<step>.pkl, from older runs '
                  'or OGBench) when there is no params_<step>.msgpack. Opening a pickle can run arbitrary code: '
                  'pass this only for files you trust.')
fd.text('save_path', None, 'Output .npz path (the val file goes beside it as <name>-val.npz).', 'writable_file',
        optional=False, fix='e.g. --save_path=~/.ogbench/data/pointmaze-medium-navigate-v0.npz')
fd.number('noise', 0.2, 'Std of the Gaussian action noise (0.5 point / 0.2 ant for near-expert data).', 0)
fd.integer('num_episodes', 1000, 'Number of training episodes (10% more are collected for val).', 1)
fd.integer('max_episode_steps', 1001, 'Stored rows per episode.', 2)  # a transition needs two rows
fd.integer('seed', 0, 'Seed of every random choice of the collection.', 0, fd.SEED_MAX)
fd.integer('checkpoint_every', 100, 'Save the partial collection every N episodes (0: never); a rerun '
           'of the same command continues from it.', 0)


def main(_):
    s = generate(FLAGS.env_name, FLAGS.dataset_type, FLAGS.noise, FLAGS.num_episodes, FLAGS.max_episode_steps,
                 FLAGS.seed, FLAGS.save_path, FLAGS.restore_path, FLAGS.restore_epoch,
                 checkpoint_every=FLAGS.checkpoint_every, allow_pickle=FLAGS.allow_pickle)
    print(f"Wrote {s['save_path']}: {s['episodes']} episodes, {s['rows']} rows, {s['transitions']} transitions; "
          f"episodes reaching a goal: {100 * s['success_share']:.1f}%, goals reached per episode: "
          f"{s['goals_per_episode']:.2f}")
    if s['val_path']:
        print(f"Wrote {s['val_path']}")


if __name__ == '__main__':
    run_absl(main)
