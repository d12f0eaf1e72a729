"""The data layer: dataset files, the :class:`Dataset` they load into, and goal-conditioned samplers
(OGBench semantics), one JAX implementation of each, used by every training path.

Stored layout (what :func:`load_dataset` returns)
-------------------------------------------------
Episodes are concatenated row by row. Two layouts, as in OGBench:

* **compact** (used for training): every stored row is kept; ``valids[i] = 0`` on the final stored
  state of each episode (it has no action with a successor), and each episode carries *two*
  terminal flags, on its last valid transition and on its final state. The next observation of
  valid row ``i`` is row ``i + 1``.
* **regular**: the final row of each episode is dropped, ``next_observations`` is stored, and the
  terminal flag sits on the last transition only.

Worked example, two episodes of 3 stored rows ``a0 a1 a2 | b0 b1 b2``::

    compact  observations a0 a1 a2 b0 b1 b2    regular  observations       a0 a1 b0 b1
             terminals     0  1  1  0  1  1             next_observations  a1 a2 b1 b2
             valids        1  1  0  1  1  0             terminals           0  1  0  1

Derived index arrays (both layouts): ``valid_idxs`` (rows that may be sampled) and ``traj_ends``
(``traj_ends[i]`` = the first terminal row ``>= i``, i.e. the episode's last valid transition).
So the final stored state of an episode is never a sampled state and never a goal.

Batch keys (batch axis first; ``obs_dim``/``act_dim`` from the data; float32 unless stated)
-----------------------------------------------------------------------------------------
==========================  ============  ===================================================
key                         shape         meaning
==========================  ============  ===================================================
``observations``            (B, obs_dim)  s_t, a valid row
``next_observations``       (B, obs_dim)  s_{t+1}
``actions``                 (B, act_dim)  a_t
``terminals``               (B,)          terminal flag of row t
``value_goals``             (B, obs_dim)  goal for the value loss (mixture of current /
                                          future-in-trajectory / random goals)
``rewards``                 (B,)          ``success - 1`` (``gc_negative``) or ``success``,
                                          success = (goal index == t)
``masks``                   (B,)          ``1 - success``
``actor_goals``             (B, obs_dim)  goal for the flat actor loss (GCDataset only)
``low_actor_goals``         (B, obs_dim)  s_{min(t+k, end)} (HGCDataset only)
``high_actor_goals``        (B, obs_dim)  goal of the high-level actor (HGCDataset only)
``high_actor_targets``      (B, obs_dim)  s_{min(t+k, goal)}: the subgoal it should predict
==========================  ============  ===================================================

Config keys read by the samplers: ``discount``, ``value_p_curgoal``, ``value_p_trajgoal``,
``value_p_randomgoal``, ``value_geom_sample``, ``actor_p_curgoal``, ``actor_p_trajgoal``,
``actor_p_randomgoal``, ``actor_geom_sample``, ``gc_negative``, and ``subgoal_steps``
(HGCDataset). Like OGBench, HGCDataset reads only ``actor_p_randomgoal`` of the actor mixture.

One sampler per kind, in JAX: ``GCSampler`` and ``HGCSampler`` (``config.dataset_class`` keeps OGBench's
names ``GCDataset`` / ``HGCDataset``) and ``DualSampler`` for two datasets. ``sample(batch_size, key, data)``
is pure, with ``data`` the device arrays (:func:`device_arrays`); the jitted training loop calls it once per
update, and ``--sampler=host`` calls the same function through ``utils.train_loop.sample_batch``, one
dispatch per batch, with the same keys.
"""

import os
import zipfile
import zlib

import numpy as np

import jax
import jax.numpy as jnp

from envs.env_utils import (DEFAULT_DATASET_DIR, DatasetError, dataset_paths, env_name_from_dataset,  # noqa: F401
                            generate_command, make_env)

REQUIRED_KEYS = ('observations', 'actions', 'terminals')


# --- stored arrays ----------------------------------------------------------------------------


class Dataset(dict):
    """A dict of equally long numpy arrays with the derived index arrays of the module docstring."""

    def __init__(self, arrays):
        super().__init__({k: np.asarray(v) for k, v in arrays.items()})
        self.size = len(self['observations'])
        if 'valids' in self:
            self.valid_idxs = np.nonzero(self['valids'] > 0)[0]
        else:
            self.valid_idxs = np.arange(self.size)
        self.terminal_locs = np.nonzero(self['terminals'] > 0)[0]
        if len(self.terminal_locs) == 0 or self.terminal_locs[-1] != self.size - 1:
            raise ValueError('Dataset must end with a terminal row (the last row of the last episode).')
        self.traj_ends = self.terminal_locs[np.searchsorted(self.terminal_locs, np.arange(self.size))]
        self.compact = 'next_observations' not in self

    def next_observations(self, idxs):
        if self.compact:
            return self['observations'][np.minimum(idxs + 1, self.size - 1)]
        return self['next_observations'][idxs]

    def num_transitions(self):
        return len(self.valid_idxs)


# --- dataset files (OGBench's .npz layout; every problem is one DatasetError line) --------------


def _read_npz(path, dataset_name):
    if not os.path.exists(path):
        raise DatasetError(f'Dataset file {path} does not exist; make it with: {generate_command(dataset_name, path)}')
    try:
        with np.load(path) as f:
            missing = [k for k in REQUIRED_KEYS if k not in f.files]
            if missing:
                raise DatasetError(f'Dataset file {path} lacks keys {missing}; regenerate it with: '
                                   f'{generate_command(dataset_name, path)}')
            return {k: f[k] for k in f.files}
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as e:
        if isinstance(e, DatasetError):
            raise
        raise DatasetError(f'Dataset file {path} is corrupted or truncated ({type(e).__name__}: {e}); '
                           f'regenerate it with: {generate_command(dataset_name, path)}') from None


def to_layout(raw, compact_dataset=True, add_info=False, ob_dtype=np.float32):
    """OGBench's ``load_dataset`` transform from the stored rows to the compact or regular layout."""
    out = dict(
        observations=raw['observations'].astype(ob_dtype, copy=False),
        actions=raw['actions'].astype(np.float32, copy=False),
    )
    file_terminals = raw['terminals'].astype(np.float32)
    info_keys = [k for k in ('qpos', 'qvel') if add_info and k in raw]
    for k in info_keys:
        out[k] = raw[k].astype(np.float32, copy=False)
    if compact_dataset:
        out['valids'] = 1.0 - file_terminals
        terminals = np.concatenate([file_terminals[1:], [1.0]]).astype(np.float32)
        out['terminals'] = np.minimum(file_terminals + terminals, 1.0)
        return out
    keep = file_terminals == 0
    regular = {k: v[keep] for k, v in out.items()}
    # Next observation of kept row i is row i + 1; the terminal moves onto the last transition.
    regular['next_observations'] = out['observations'][np.nonzero(keep)[0] + 1]
    regular['terminals'] = np.concatenate([file_terminals[1:], [1.0]])[keep].astype(np.float32)
    return regular


def check_arrays(raw, path, dataset_name):
    """Shapes, dtypes and values of the stored arrays; every problem is one DatasetError line."""
    fix = f'regenerate it with: {generate_command(dataset_name, path)}'
    obs, actions, terminals = raw['observations'], raw['actions'], raw['terminals']
    if len(obs) == 0:
        raise DatasetError(f'Dataset file {path} is empty; {fix}')
    if obs.ndim < 2 or actions.ndim != 2 or terminals.ndim != 1:
        raise DatasetError(f'Dataset file {path} has observations of shape {obs.shape}, actions {actions.shape} '
                           f'and terminals {terminals.shape}; expected (N, obs_dim), (N, act_dim) and (N,). {fix}')
    if not (len(obs) == len(actions) == len(terminals)):
        raise DatasetError(f'Dataset file {path} has {len(obs)} observations, {len(actions)} actions and '
                           f'{len(terminals)} terminals; they must have the same length. {fix}')
    for key, array in (('observations', obs), ('actions', actions)):
        if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
            raise DatasetError(f'Dataset file {path}: {key} has dtype {array.dtype}, expected a numeric type. {fix}')
        if np.issubdtype(array.dtype, np.floating) and not np.all(np.isfinite(array)):
            bad = int(np.argmax(~np.all(np.isfinite(array.reshape(len(array), -1)), axis=1)))
            raise DatasetError(f'Dataset file {path}: {key} contains NaN or inf (first at row {bad}). {fix}')
    if not (terminals.dtype == bool or np.issubdtype(terminals.dtype, np.number)):
        raise DatasetError(f'Dataset file {path}: terminals has dtype {terminals.dtype}, expected bool. {fix}')
    if not terminals[-1]:
        raise DatasetError(f'Dataset file {path} does not end with a terminal (the last episode is cut); {fix}')


def load_dataset(path, dataset_name='pointmaze-medium-navigate-v0', compact_dataset=True, add_info=False):
    """Read one ``.npz`` file into a :class:`Dataset` (compact layout by default)."""
    raw = _read_npz(path, dataset_name)
    check_arrays(raw, path, dataset_name)
    return Dataset(to_layout(raw, compact_dataset=compact_dataset, add_info=add_info))


def make_env_and_datasets(dataset_name, dataset_dir=DEFAULT_DATASET_DIR, dataset_path=None, compact_dataset=True,
                          env_only=False, add_info=False, **env_kwargs):
    """OGBench-style ``(env, train_dataset, val_dataset)``; ``val_dataset`` is None if no ``-val`` file exists."""
    env = make_env(env_name_from_dataset(dataset_name), **env_kwargs)
    if env_only:
        return env
    train_path, val_path = dataset_paths(dataset_name, dataset_dir, dataset_path)
    train = load_dataset(train_path, dataset_name, compact_dataset, add_info)
    val = load_dataset(val_path, dataset_name, compact_dataset, add_info) if os.path.exists(val_path) else None
    return env, train, val


# --- goal relabelling (one implementation: pure JAX, run on the device inside the jitted loop) ---------


def _future_in_trajectory(idxs, ends, geom_offsets, uniform, geom_sample):
    """Future index in the same trajectory: geometric offset >= 1, or OGBench's rounded uniform on (i, end]."""
    if geom_sample:
        return jnp.minimum(idxs + geom_offsets, ends)
    lo = jnp.minimum(idxs + 1, ends)
    return jnp.round(lo * uniform + ends * (1 - uniform)).astype(idxs.dtype)


def _mix_goals(idxs, traj_goals, random_goals, u_traj, u_cur, p_cur, p_traj):
    """OGBench's mixture: trajectory vs random goal, then the current state with probability p_cur."""
    if p_cur == 1.0:
        return idxs
    goals = jnp.where(u_traj < p_traj / (1.0 - p_cur), traj_goals, random_goals)
    return jnp.where(u_cur < p_cur, idxs, goals)


def device_arrays(dataset):
    """The arrays a sampler needs, as a dict to put on the device (``jax.device_put``)."""
    arrays = dict(
        observations=dataset['observations'],
        actions=dataset['actions'],
        terminals=dataset['terminals'].astype(np.float32),
        valid_idxs=dataset.valid_idxs.astype(np.int32),
        traj_ends=dataset.traj_ends.astype(np.int32),
    )
    if not dataset.compact:
        arrays['next_observations'] = dataset['next_observations']
    return arrays


class GCSampler:
    """Flat goal-conditioned sampler (OGBench's ``GCDataset``): ``sample(batch_size, key, data)`` is pure and
    jittable.

    ``data`` is :func:`device_arrays` of the dataset (an argument, not a closure, so a 1M-row
    dataset is not baked into the compiled program as a constant).
    """

    hierarchical = False

    def __init__(self, config):
        self.config = config  # checked by the agent's check_config (agents/config_bounds.py)

    @staticmethod
    def _random_idxs(key, data, n):
        valid = data['valid_idxs']
        return valid[jax.random.randint(key, (n,), 0, valid.shape[0])]

    def _sample_goals(self, key, data, idxs, geom_sample, p_cur, p_traj):
        k_geo, k_uni, k_rand, k_traj, k_cur = jax.random.split(key, 5)
        n = idxs.shape[0]
        traj = _future_in_trajectory(
            idxs, data['traj_ends'][idxs],
            jax.random.geometric(k_geo, 1 - self.config['discount'], (n,)).astype(idxs.dtype),
            jax.random.uniform(k_uni, (n,)), geom_sample)
        return _mix_goals(idxs, traj, self._random_idxs(k_rand, data, n),
                          jax.random.uniform(k_traj, (n,)), jax.random.uniform(k_cur, (n,)), p_cur, p_traj)

    def _goals(self, key, data, idxs, prefix):
        c = self.config
        return self._sample_goals(key, data, idxs, c[f'{prefix}_geom_sample'], c[f'{prefix}_p_curgoal'],
                                  c[f'{prefix}_p_trajgoal'])

    def _base_batch(self, key, data, batch_size):
        k_idx, k_goal = jax.random.split(key)
        idxs = self._random_idxs(k_idx, data, batch_size)
        obs = data['observations']
        if 'next_observations' in data:
            next_obs = data['next_observations'][idxs]
        else:
            next_obs = obs[jnp.minimum(idxs + 1, obs.shape[0] - 1)]
        batch = dict(observations=obs[idxs], next_observations=next_obs, actions=data['actions'][idxs],
                     terminals=data['terminals'][idxs])
        goal_idxs = self._goals(k_goal, data, idxs, 'value')
        success = (idxs == goal_idxs).astype(jnp.float32)
        batch['value_goals'] = obs[goal_idxs]
        batch['masks'] = 1.0 - success
        batch['rewards'] = success - 1.0 if self.config['gc_negative'] else success
        return idxs, batch

    def sample(self, batch_size, key, data):
        k_base, k_actor = jax.random.split(key)
        idxs, batch = self._base_batch(k_base, data, batch_size)
        batch['actor_goals'] = data['observations'][self._goals(k_actor, data, idxs, 'actor')]
        return batch


class HGCSampler(GCSampler):
    """Hierarchical sampler (OGBench's ``HGCDataset``): adds HIQL's low- and high-level goal keys."""

    hierarchical = True

    def sample(self, batch_size, key, data):
        c = self.config
        k_base, k_geo, k_uni, k_pick, k_rand = jax.random.split(key, 5)
        idxs, batch = self._base_batch(k_base, data, batch_size)
        obs, ends, k = data['observations'], data['traj_ends'][idxs], c['subgoal_steps']
        batch['low_actor_goals'] = obs[jnp.minimum(idxs + k, ends)]
        high_traj = _future_in_trajectory(
            idxs, ends, jax.random.geometric(k_geo, 1 - c['discount'], (batch_size,)).astype(idxs.dtype),
            jax.random.uniform(k_uni, (batch_size,)), c['actor_geom_sample'])
        pick_random = jax.random.uniform(k_pick, (batch_size,)) < c['actor_p_randomgoal']
        high_goals = jnp.where(pick_random, self._random_idxs(k_rand, data, batch_size), high_traj)
        high_targets = jnp.where(pick_random, jnp.minimum(idxs + k, ends), jnp.minimum(idxs + k, high_traj))
        batch['high_actor_goals'] = obs[high_goals]
        batch['high_actor_targets'] = obs[high_targets]
        return batch


# --- two datasets (DreamHIQL) ------------------------------------------------------------------


def low_actor_on_low(config):
    """Whether the agent's low-level actor also trains on D_low (DreamHIQL's ``low_actor_data='both'``)."""
    return config.get('low_actor_data') == 'both'


class DualSampler:
    """D_high and D_low sampled side by side for agents whose config sets ``decoupled_datasets``.

    ``data`` is ``{'high': device_arrays(D_high), 'low': device_arrays(D_low)}``. The batch is the
    primary sampler's batch from D_high (all of its usual keys) plus ``batch['suboptimal']``: a
    flat (GCSampler) batch from D_low (goals relabelled inside D_low) of ``suboptimal_batch_size`` rows,
    with the primary sampler's actor goals too when the agent's low actor trains on D_low
    (``low_actor_data='both'``).
    """

    def __init__(self, config):
        self.config = config
        self.high = SAMPLERS[config['dataset_class']](config)
        self.low = SAMPLERS[config['dataset_class']](config) if low_actor_on_low(config) else GCSampler(config)
        self.hierarchical = self.high.hierarchical

    def low_batch_size(self, batch_size):
        return self.config.get('suboptimal_batch_size') or batch_size

    def sample(self, batch_size, key, data):
        k_high, k_low = jax.random.split(key)
        batch = self.high.sample(batch_size, k_high, data['high'])
        batch['suboptimal'] = self.low.sample(self.low_batch_size(batch_size), k_low, data['low'])
        return batch


def concatenate_datasets(first, second):
    """Rows of ``second`` after those of ``first``; episodes stay intact (each keeps its terminals)."""
    keys = sorted(set(first) & set(second))
    return Dataset({k: np.concatenate([first[k], second[k]]) for k in keys})


def episode_bounds(dataset):
    """(start, end) row ranges of the stored episodes (end exclusive), in the dataset's layout."""
    if dataset.compact:
        ends = np.nonzero(dataset['valids'] == 0)[0] + 1  # each episode ends on its final state
    else:
        ends = dataset.terminal_locs + 1
    starts = np.concatenate([[0], ends[:-1]])
    return np.stack([starts, ends], axis=1)


def take_episodes(dataset, num_transitions, seed):
    """Whole episodes in a seeded random order until they hold at least ``num_transitions`` transitions."""
    bounds = episode_bounds(dataset)
    order = np.random.default_rng(seed).permutation(len(bounds))
    per_episode = bounds[:, 1] - bounds[:, 0] - (1 if dataset.compact else 0)
    total = np.cumsum(per_episode[order])
    if num_transitions > total[-1]:
        raise ValueError(f'Asked for {num_transitions} suboptimal transitions but the dataset holds only '
                         f'{int(total[-1])}; lower --suboptimal_transitions / --suboptimal_ratio or generate more.')
    count = int(np.searchsorted(total, num_transitions) + 1)
    chosen = np.sort(order[:count])  # keep the file's order of the chosen episodes
    rows = np.concatenate([np.arange(*bounds[i]) for i in chosen])
    return Dataset({k: v[rows] for k, v in dataset.items()}), chosen


SAMPLERS = dict(GCDataset=GCSampler, HGCDataset=HGCSampler)  # config.dataset_class (OGBench's names) -> sampler
