"""OGBench's evaluation protocol, run in lockstep over many environment instances.

For each of the environment's tasks (ids 1..5), ``num_episodes`` episodes: reset with
``options={'task_id': k}``, goal = ``info['goal']`` (a full observation), act with
``agent.sample_actions`` at ``temperature`` until the goal is reached (``terminated``) or the time
limit; success = the final step's ``info['success']``. ``evaluation/overall_success`` is the mean
of the per-task success rates.

Speed: the episodes of a task run side by side in ``num_envs`` environment instances with one
batched policy call per step (``num_envs=1`` is the sequential reference). Each episode owns its
reset seed and its numpy-global RNG state (see ``envs.maze_utils.ScopedNumpyRNG``), so an episode
sees the same environment randomness whether it runs alone or beside others: with a deterministic
policy, batched and sequential evaluation give identical results.

Recording (optional, for plots): pass a list as ``trajectories`` to :func:`run_episodes` or
:func:`evaluate` and one dict per episode is appended to it, in episode order: ``episode`` (its
id), ``observations`` (float32, (length + 1, obs_dim): the reset observation, then one per step),
``goal`` (the goal observation), ``success`` and ``length``. Without it nothing is kept.

Videos (optional): pass a ``utils.videos.Recorder`` as ``recorder`` to :func:`run_episodes` and the
episodes are reset with OGBench's ``render_goal`` and rendered as they run; rendering draws no random
numbers and changes no state, so a recorded episode is the same episode.
"""

import collections

import jax
import numpy as np

from envs.maze_utils import ScopedNumpyRNG


# The per-step action key, compiled once: eager fold_in dispatches several primitives, about 1 ms a step,
# which was most of a short evaluation's time; the compiled one gives the same bits.
_step_key = jax.jit(jax.random.fold_in)


def episode_seed(seed, task_id, episode):
    return int(np.random.SeedSequence([seed, task_id, episode]).generate_state(1)[0] % (2**31))


def _reset(env, seed, task_id, render_goal):
    rng = ScopedNumpyRNG(seed)
    env.unwrapped.action_space.seed(seed)
    options = dict(task_id=task_id, render_goal=True) if render_goal else dict(task_id=task_id)
    with rng.active():  # rendering the goal draws no random numbers: a rendered episode is the same episode
        ob, info = env.reset(seed=seed, options=options)
    return rng, ob, info['goal'], info.get('goal_rendered')


def run_episodes(agent, envs, task_id, episode_ids, seed, temperature, eval_gaussian=None, trajectories=None,
                 recorder=None):
    """Run one wave of episodes (one per env instance) in lockstep; returns per-episode results.

    ``trajectories``: None, or a list to which each episode's record is appended (module docstring).
    ``recorder``: None, or a ``utils.videos.Recorder`` that renders the episodes (evaluation videos).
    """
    n = len(episode_ids)
    rngs, obs, goals = [], [], []
    for i, (env, ep) in enumerate(zip(envs[:n], episode_ids)):
        rng, ob, goal, goal_frame = _reset(env, episode_seed(seed, task_id, ep), task_id, recorder is not None)
        rngs.append(rng), obs.append(ob), goals.append(goal)
        if recorder is not None:
            recorder.begin(i, goal_frame)
    obs, goals = np.asarray(obs, dtype=np.float32), np.asarray(goals, dtype=np.float32)
    active = np.ones(n, dtype=bool)
    success = np.zeros(n)
    length = np.zeros(n, dtype=np.int64)
    noise_rng = np.random.default_rng([seed, task_id, int(episode_ids[0])])
    key = jax.random.PRNGKey(episode_seed(seed, task_id, int(episode_ids[0])))
    teleports = getattr(envs[0].unwrapped, '_teleport_info', None) is not None
    paths = None if trajectories is None else [[ob.copy()] for ob in obs]
    t = 0
    while active.any():
        step_key = _step_key(key, t)
        actions = np.asarray(agent.sample_actions(obs, goals, seed=step_key, temperature=temperature))
        subgoals = None if recorder is None else recorder.subgoals(agent, obs, goals, step_key, temperature)
        if eval_gaussian is not None:
            actions = np.clip(actions + noise_rng.normal(0, eval_gaussian, actions.shape), -1, 1)
        for i in np.nonzero(active)[0]:
            if teleports:  # only teleport mazes draw from numpy's global RNG while stepping
                with rngs[i].active():
                    ob, _, terminated, truncated, info = envs[i].step(actions[i])
            else:
                ob, _, terminated, truncated, info = envs[i].step(actions[i])
            obs[i] = ob
            length[i] += 1
            if paths is not None:
                paths[i].append(obs[i].copy())
            if terminated or truncated:
                active[i] = False
                success[i] = info['success']
            if recorder is not None:
                recorder.after_step(i, envs[i], length[i], not active[i], subgoals)
        t += 1
    if paths is not None:
        for i, ep in enumerate(episode_ids):
            trajectories.append(dict(episode=int(ep), observations=np.stack(paths[i]), goal=goals[i].copy(),
                                     success=float(success[i]), length=int(length[i])))
    return success, length


def evaluate(agent, envs, task_id, num_episodes, seed=0, temperature=0.0, eval_gaussian=None, trajectories=None):
    """Success rate and mean episode length over ``num_episodes`` episodes of ``task_id``.

    ``trajectories``: None, or a list that receives every episode's record (module docstring).
    """
    results = collections.defaultdict(list)
    for start in range(0, num_episodes, len(envs)):
        ids = np.arange(start, min(start + len(envs), num_episodes))
        success, length = run_episodes(agent, envs, task_id, ids, seed, temperature, eval_gaussian, trajectories)
        results['success'].extend(success)
        results['episode_length'].extend(length)
    return {k: float(np.mean(v)) for k, v in results.items()}


def evaluate_all_tasks(agent, envs, num_episodes, seed=0, temperature=0.0, eval_tasks=None, eval_gaussian=None):
    """Per-task and overall metrics with OGBench's names (``evaluation/task1_success``, ...)."""
    u = envs[0].unwrapped
    task_ids = eval_tasks or list(range(1, u.num_tasks + 1))
    metrics, overall = {}, []
    for task_id in task_ids:
        name = u.task_infos[task_id - 1]['task_name']
        info = evaluate(agent, envs, task_id, num_episodes, seed, temperature, eval_gaussian)
        for k, v in info.items():
            metrics[f'evaluation/{name}_{k}'] = v
        overall.append(info['success'])
    metrics['evaluation/overall_success'] = float(np.mean(overall))
    return metrics
