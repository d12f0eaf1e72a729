"""Direction-conditioned online locomotion tasks on which the maze experts are trained (OGBench's ``-xy`` envs).

    env = make_online_env('online-ant-xy-v0', seed=0)   # or 'online-humanoid-xy-v0'

The installed ``ogbench`` package registers the *base* bodies ``online-ant-v0`` (ant without x-y
in the observation, 27 dims, time limit 1000, terminates when the torso height leaves [0.2, 1.0])
and ``online-humanoid-v0`` (DMC humanoid without x-y, 67 dims, time limit 1000, never terminates)
when ``ogbench.online_locomotion`` is imported (plain ``import ogbench`` does not import it), but it
registers no ``-xy`` ids. This module builds them (OGBench facts 8.3):

  * a unit direction z ~ N(0, I_2) / |.| is drawn at reset and redrawn every ``resample_interval``
    steps (100 ant, 200 humanoid) and appended to the observation (29 / 69 dims);
  * ant reward: (xy_{t+1} - xy_t) . z, the torso's displacement along z per 0.1 s step;
  * humanoid reward: stand * (1 + 100 (xy_{t+1} - xy_t) . z), stand = standing * upright, with
    standing = tolerance(head height, >= 1.4, margin 0.35, gaussian, 0.1 at the margin) and
    upright = tolerance(torso z-axis z-component, >= 0.9, margin 1.9, linear, 0 at the margin).

The first ``obs_dim - 2`` entries of the observation are the maze env's observation without its
first two entries (x, y) for the same body state (``tests/test_experts.py`` checks it), so an expert
trained here acts in a maze on ``[maze_obs[2:]; d]`` with d the oracle direction.

Training option (not OGBench's): ``fall_height`` > 0 ends a humanoid episode (``terminated``) once
the head drops below that height; evaluation keeps OGBench's never-terminating episodes and counts
falls instead (:func:`head_height`). Not recommended: the body starts in the air with a random
orientation and its head is below 1 m within 10-18 steps of every reset (``bench/humanoid_reset.py``),
so a training episode ends during its first fall, before getting up can be learned.

Difference from OGBench: the direction comes from an explicit ``np.random.Generator`` seeded by
``make_online_env`` (OGBench draws it from numpy's global RNG), and :func:`get_env_state` /
:func:`set_env_state` capture the complete simulator, time-limit and RNG state so that a
training run can be checkpointed and resumed bit-for-bit.
"""

import gymnasium
import mujoco
import numpy as np

from envs.env_utils import ONLINE_ENVS  # name: (registered base id, resample interval, reward)
MJ_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # time, qpos, qvel, act, ctrl, applied forces, warm start


def _tolerance_gaussian(x, lower, margin, value_at_margin=0.1):
    """1 for x >= lower, else a Gaussian in the distance below ``lower``, ``value_at_margin`` at ``margin``."""
    if x >= lower:
        return 1.0
    d = (lower - x) / margin
    return float(value_at_margin ** (d**2))  # = exp(-0.5 (d * sqrt(-2 ln v))^2), DMC's gaussian sigmoid


def _tolerance_linear(x, lower, margin):
    """1 for x >= lower, else 1 - (lower - x) / margin, floored at 0 (reaches 0 at ``margin`` below)."""
    if x >= lower:
        return 1.0
    return float(max(0.0, 1.0 - (lower - x) / margin))


FELL_HEIGHT = 1.0  # head height (m) below which an evaluation counts the humanoid as fallen (standing: ~1.5)


def is_humanoid(env_name):
    """Whether the online task ``env_name`` is the humanoid's (the body whose episodes never end on their own)."""
    return ONLINE_ENVS[env_name][2] == 'humanoid'


def head_height(env):
    """The humanoid's head height (m): about 1.5 standing, below 1 once it has fallen."""
    return float(env.unwrapped.data.xpos[2, 2])


def torso_upright(env):
    """The z-component of the humanoid torso's z-axis (``xmat[torso, zz]``): 1 upright, -1 upside down."""
    return float(env.unwrapped.data.xmat[1, 8])


UPRIGHT = 0.9  # the stand reward's upright term is 1 from this torso_upright up (DMC's bound)


def humanoid_stand_reward(env):
    """standing * upright of the DMC humanoid (head height ``xpos[head, z]``, :func:`torso_upright`)."""
    standing = _tolerance_gaussian(head_height(env), 1.4, 1.4 / 4)
    upright = _tolerance_linear(torso_upright(env), UPRIGHT, 1.9)
    return standing * upright


class DirectionWrapper(gymnasium.Wrapper):
    """Append a commanded unit direction z to the observation and reward displacement along it."""

    def __init__(self, env, resample_interval, reward_type, seed=0, fall_height=0.0):
        super().__init__(env)
        self.fall_height = fall_height  # > 0: terminate once the head is below it (humanoid training only)
        self.resample_interval = resample_interval
        self.reward_type = reward_type
        self.direction_rng = np.random.default_rng(seed)
        self.z = self._draw()
        self.num_steps = 0
        base = env.observation_space.shape[0]
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (base + 2,), np.float64)

    def _draw(self):
        z = self.direction_rng.standard_normal(2)
        return z / np.linalg.norm(z)

    def reset(self, **kwargs):
        ob, info = self.env.reset(**kwargs)
        self.z = self._draw()
        self.num_steps = 0
        return np.concatenate([ob, self.z]), info

    def step(self, action):
        xy = self.unwrapped.data.qpos[:2].copy()
        ob, _, terminated, truncated, info = self.env.step(action)
        next_xy = self.unwrapped.data.qpos[:2].copy()
        displacement = float((next_xy - xy) @ self.z)
        if self.reward_type == 'displacement':
            reward = displacement
        else:
            reward = humanoid_stand_reward(self.env) * (1.0 + 100.0 * displacement)
        if self.fall_height > 0 and head_height(self.env) < self.fall_height:
            terminated = True
        info = dict(info, xy=next_xy, direction=self.z.copy(), displacement=displacement)
        self.num_steps += 1
        if self.num_steps % self.resample_interval == 0:
            self.z = self._draw()
        return np.concatenate([ob, self.z]), reward, terminated, truncated, info


def repeat_step(env, action, repeat):
    """Apply ``action`` for up to ``repeat`` env steps (fewer when the episode ends first).

    Returns (ob, summed reward, terminated, truncated, summed displacement, env steps taken): one agent
    step of an action-repeat run (``train_expert.py --action_repeat``; 1 is OGBench's every-step control).
    """
    reward, displacement = 0.0, 0.0
    for n in range(1, repeat + 1):
        ob, r, terminated, truncated, info = env.step(action)
        reward += float(r)
        displacement += info['displacement']
        if terminated or truncated:
            break
    return ob, reward, terminated, truncated, displacement, n


def make_online_env(env_name, seed=0, max_episode_steps=1000, fall_height=0.0):
    """``online-ant-xy-v0`` or ``online-humanoid-xy-v0`` with every random source seeded from ``seed``.

    ``max_episode_steps`` is the time limit (OGBench's registrations: 1000; tests use shorter episodes).
    ``fall_height`` > 0 (humanoid only) terminates an episode once the head is below it.
    """
    if env_name not in ONLINE_ENVS:
        raise ValueError(f'Unknown online env {env_name!r}; choose one of {sorted(ONLINE_ENVS)}.')
    import ogbench.online_locomotion  # noqa: F401  (registers online-ant-v0 and online-humanoid-v0)

    base_id, interval, reward_type = ONLINE_ENVS[env_name]
    if fall_height > 0 and not is_humanoid(env_name):
        raise ValueError(f'fall_height is a humanoid option; {env_name} terminates on its own when the ant falls.')
    seeds = np.random.SeedSequence(seed).generate_state(3)
    env = DirectionWrapper(gymnasium.make(base_id, max_episode_steps=max_episode_steps), interval, reward_type,
                           seed=int(seeds[0]), fall_height=fall_height)
    env.reset(seed=int(seeds[1]))  # seeds the body's own np_random (reset noise)
    env.action_space.seed(int(seeds[2]))
    return env


# --- checkpointing (do not change: the resume format of data_gen/train_expert.py) -------------------


def _time_limit(env):
    while env is not None:
        if isinstance(env, gymnasium.wrappers.TimeLimit):
            return env
        env = getattr(env, 'env', None)
    return None


def get_env_state(env):
    """Everything that determines the env's future given the actions: physics, step counters, RNG states."""
    u = env.unwrapped
    physics = np.empty(mujoco.mj_stateSize(u.model, MJ_STATE))
    mujoco.mj_getState(u.model, u.data, physics, MJ_STATE)
    limit = _time_limit(env)
    return dict(
        physics=physics,
        elapsed_steps=None if limit is None else limit._elapsed_steps,
        z=env.z.copy(), num_steps=env.num_steps,
        direction_rng=env.direction_rng.bit_generator.state,
        body_rng=u.np_random.bit_generator.state,
    )


def set_env_state(env, state):
    """Inverse of :func:`get_env_state` (call it on an env made by :func:`make_online_env` and reset once)."""
    u = env.unwrapped
    mujoco.mj_setState(u.model, u.data, state['physics'], MJ_STATE)
    mujoco.mj_forward(u.model, u.data)
    limit = _time_limit(env)
    if limit is not None:
        limit._elapsed_steps = state['elapsed_steps']
    env.z = state['z'].copy()
    env.num_steps = state['num_steps']
    env.direction_rng.bit_generator.state = state['direction_rng']
    u.np_random.bit_generator.state = state['body_rng']
