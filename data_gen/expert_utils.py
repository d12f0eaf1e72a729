"""Pieces shared by ``train_expert.py`` and ``generate_locomaze.py`` (no absl flags here, so both import it).

* :class:`ReplayBuffer`: a numpy ring buffer of transitions, sampled with an explicit Generator.
* :func:`create_expert` / :func:`load_expert`: a SAC agent from a config, or from a checkpoint
  directory (its ``flags.json`` gives the agent config, ``params_<step>.msgpack`` the parameters; an
  older ``params_<step>.pkl`` only with ``allow_pickle=True``). OGBench's own expert directories
  (``main_sac.py``) load too, recognised by their ``flags.json`` (``data_gen/ogbench_layout.py``).
* :func:`expert_input`: the expert's input ``[state_ob[2:]; d]`` (body state without x-y, then the
  commanded or oracle unit direction), identical in training and in maze collection.
* :func:`evaluate_expert`: deterministic (temperature 0) episodes on the online task, run in lockstep.
"""

import json
import os

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np

from agents.sac import SACAgent, get_config as sac_default_config
from data_gen import ogbench_layout
from data_gen.online_envs import FELL_HEIGHT, head_height, is_humanoid, make_online_env
from utils.flax_utils import CheckpointError, restore_agent

# Maze env prefix -> the online task its expert is trained on.
EXPERT_TASKS = {'antmaze': 'online-ant-xy-v0', 'humanoidmaze': 'online-humanoid-xy-v0'}
BODY_DIMS = {'online-ant-xy-v0': (29, 8), 'online-humanoid-xy-v0': (69, 21)}  # (expert input dim, action dim)


class ReplayBuffer:
    """Fixed-capacity ring buffer with OGBench's batch keys; float32 storage.

    Keys: ``observations`` (C, obs_dim), ``actions`` (C, act_dim), ``rewards`` (C,), ``masks`` (C,)
    (1 - terminated: time-limit truncation keeps 1), ``next_observations`` (C, obs_dim). The oldest
    transition is overwritten once ``size == capacity``.
    """

    def __init__(self, capacity, obs_dim, act_dim):
        self.capacity = int(capacity)
        self.data = dict(
            observations=np.zeros((self.capacity, obs_dim), np.float32),
            actions=np.zeros((self.capacity, act_dim), np.float32),
            rewards=np.zeros((self.capacity,), np.float32),
            masks=np.zeros((self.capacity,), np.float32),
            next_observations=np.zeros((self.capacity, obs_dim), np.float32),
        )
        self.size = 0
        self.pointer = 0

    def add(self, observation, action, reward, mask, next_observation):
        i = self.pointer
        self.data['observations'][i] = observation
        self.data['actions'][i] = action
        self.data['rewards'][i] = reward
        self.data['masks'][i] = mask
        self.data['next_observations'][i] = next_observation
        self.pointer = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng, batch_size):
        """Uniform indices (with replacement) from ``rng``, a ``np.random.Generator``."""
        idx = rng.integers(0, self.size, size=batch_size)
        return {k: v[idx] for k, v in self.data.items()}

    def state_dict(self):
        """The filled part only (a 400k-step ant buffer is ~110 MB, not the 270 MB of a full one)."""
        return dict(capacity=self.capacity, size=self.size, pointer=self.pointer,
                    data={k: v[:self.size].copy() for k, v in self.data.items()})

    @classmethod
    def from_state_dict(cls, state):
        obs_dim = state['data']['observations'].shape[1]
        act_dim = state['data']['actions'].shape[1]
        buf = cls(state['capacity'], obs_dim, act_dim)
        for k, v in state['data'].items():
            buf.data[k][:len(v)] = v
        buf.size, buf.pointer = int(state['size']), int(state['pointer'])
        return buf


# --- expert agents ----------------------------------------------------------------------------------


def _tuples(value):
    """JSON turns tuples into lists; the agent config must stay hashable (it is static under jit)."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return value


def sac_config(overrides=None):
    """SAC's ``get_config()`` with ``overrides`` (e.g. a checkpoint's stored agent config) applied."""
    config = sac_default_config()
    for k, v in (overrides or {}).items():
        if k not in config:
            raise ValueError(f'Unknown SAC config key {k!r} in the expert config.')
        config[k] = _tuples(v)
    return config


def create_expert(config, obs_dim, act_dim, seed=0):
    """A fresh SAC agent for inputs of ``obs_dim`` and actions of ``act_dim``."""
    config = ml_collections.ConfigDict(dict(config)) if not isinstance(config, ml_collections.ConfigDict) else config
    return SACAgent.create(seed, jnp.zeros((1, obs_dim)), jnp.zeros((1, act_dim)), config)


def read_flags_json(restore_path):
    path = os.path.join(os.path.expanduser(restore_path), 'flags.json')
    if not os.path.exists(path):
        raise FileNotFoundError(f'No flags.json in {restore_path}: an expert directory is written by '
                                'data_gen/train_expert.py (--save_dir) or by OGBench\'s main_sac.py.')
    with open(path) as f:
        try:
            return json.load(f)
        except json.JSONDecodeError as e:
            raise CheckpointError(f'{path} is not valid JSON ({e.msg}, line {e.lineno}).') from None


def load_expert(restore_path, restore_epoch, allow_pickle=False):
    """(agent, flags dict) from ``<restore_path>/flags.json`` and ``<restore_path>/params_<restore_epoch>.msgpack``.

    A pickle ``params_<restore_epoch>.pkl`` (older runs, OGBench) is read only with ``allow_pickle=True``
    (see ``utils.flax_utils.restore_agent``): opening a pickle can run code. A directory of OGBench's
    ``main_sac.py`` is recognised by its ``flags.json`` and returned with that file mapped to this
    project's layout (``{agent, dims, flags}``); its parameters need no mapping.
    """
    restore_path = os.path.expanduser(restore_path)
    flags = read_flags_json(restore_path)
    flags_path = os.path.join(restore_path, 'flags.json')
    if ogbench_layout.layout_of(flags, flags_path) == 'ogbench':
        flags = ogbench_layout.project_flags(flags, flags_path, BODY_DIMS)
    try:
        config = sac_config(flags['agent'])
    except ValueError as e:
        raise CheckpointError(f'{flags_path}: {e}') from None
    env_name = flags['flags']['env_name']
    obs_dim, act_dim = flags.get('dims', {}).get('obs_dim'), flags.get('dims', {}).get('act_dim')
    if obs_dim is None:
        if env_name not in BODY_DIMS:
            raise CheckpointError(f'{flags_path} records no dims and its env_name {env_name!r} is not one of '
                                  f'{sorted(BODY_DIMS)}.')
        obs_dim, act_dim = BODY_DIMS[env_name]
    agent = create_expert(config, obs_dim, act_dim, seed=0)
    agent = restore_agent(agent, restore_path, restore_epoch, allow_pickle=allow_pickle)
    return agent, flags


def expert_input(state_ob, direction):
    """``[state_ob[2:]; direction]``: the maze state observation without x-y, then the unit direction."""
    return np.concatenate([np.asarray(state_ob)[2:], np.asarray(direction)])


# --- evaluation -------------------------------------------------------------------------------------


def evaluate_expert(agent, env_name, num_episodes, seed, max_episode_steps=1000, envs=None, action_repeat=1):
    """Deterministic episodes (temperature 0) on the online task, all ``num_episodes`` envs in lockstep.

    Returns ``evaluation/episode_return``, ``evaluation/episode_length``,
    ``evaluation/displacement_per_step`` (mean over episodes of the per-step displacement along the
    commanded direction, metres per control step; the ant's reward is exactly this),
    ``evaluation/speed`` (the same divided by the control step, m/s) and
    ``evaluation/terminated`` (share of episodes that ended early: the ant fell over) and, for the
    humanoid (whose episodes never end early) three posture shares, head height against ``FELL_HEIGHT``:
    ``evaluation/fell`` (episodes whose head was below it at some step: every reset drops the body from the
    air, so 1 unless it lands on its feet), ``evaluation/fell_after_up`` (episodes whose head, once back
    above it after being below, went below it again: a fall after getting up) and
    ``evaluation/standing_share`` (the share of all steps with the head above it).
    ``action_repeat`` > 1 holds each action for that many env steps (as an expert trained with it acted).
    """
    if envs is None:
        envs = [make_online_env(env_name, seed=seed * 100_003 + i, max_episode_steps=max_episode_steps)
                for i in range(num_episodes)]
    obs = np.stack([env.reset()[0] for env in envs])
    active = np.ones(len(envs), bool)
    returns, lengths, displacement = (np.zeros(len(envs)) for _ in range(3))
    terminated_any = np.zeros(len(envs), bool)
    humanoid = is_humanoid(env_name)
    fell, up_again, fell_after_up = (np.zeros(len(envs), bool) for _ in range(3))
    standing_steps = np.zeros(len(envs))
    key = jax.random.PRNGKey(0)  # unused at temperature 0
    t = 0
    while active.any():
        if t % action_repeat == 0:  # the envs run in lockstep, so one counter serves them all
            actions = np.asarray(agent.sample_actions(obs, seed=key, temperature=0.0))
        t += 1
        for i in np.nonzero(active)[0]:
            ob, reward, terminated, truncated, info = envs[i].step(actions[i])
            obs[i] = ob
            returns[i] += reward
            lengths[i] += 1
            displacement[i] += info['displacement']
            if humanoid:
                up = head_height(envs[i]) >= FELL_HEIGHT
                fell_after_up[i] |= up_again[i] and not up
                up_again[i] |= fell[i] and up
                fell[i] |= not up
                standing_steps[i] += up
            if terminated or truncated:
                active[i] = False
                terminated_any[i] = terminated
    dt = envs[0].unwrapped.dt
    per_step = displacement / np.maximum(lengths, 1)
    metrics = {
        'evaluation/episode_return': float(returns.mean()),
        'evaluation/episode_length': float(lengths.mean()),
        'evaluation/displacement_per_step': float(per_step.mean()),
        'evaluation/speed': float(per_step.mean() / dt),
        'evaluation/terminated': float(terminated_any.mean()),
    }
    if humanoid:
        metrics.update({'evaluation/fell': float(fell.mean()), 'evaluation/fell_after_up': float(fell_after_up.mean()),
                        'evaluation/standing_share': float((standing_steps / np.maximum(lengths, 1)).mean())})
    return metrics
