"""Environments and dataset files: OGBench names, OGBench's `.npz` layout, locally generated data.

Nothing is downloaded: a dataset is read from ``<dataset_dir>/<name>.npz`` (OGBench's default
directory ``~/.ogbench/data`` unless ``--dataset_dir`` says otherwise) or from an explicit path,
and a missing file is an error that names the ``data_gen`` command that makes it.
"""

import os
import shlex
import zipfile
import zlib

import numpy as np

from utils.datasets import Dataset

DEFAULT_DATASET_DIR = '~/.ogbench/data'
REQUIRED_KEYS = ('observations', 'actions', 'terminals')
# Noise of OGBench's near-expert `navigate` data, by body (paper: 0.5 point, 0.2 ant/humanoid).
DEFAULT_NOISE = dict(pointmaze=0.5, antmaze=0.2, humanoidmaze=0.2)
# Noise of the paper's suboptimal D_low, by body (paper: 30 point, 2.0 ant/humanoid).
SUBOPTIMAL_NOISE = dict(pointmaze=30.0, antmaze=2.0, humanoidmaze=2.0)
# Locomotion experts the collection needs (data_gen/train_expert.py makes them): (checkpoint dir, step).
EXPERTS = dict(antmaze=('experts/ant', 400_000), humanoidmaze=('experts/humanoid', 40_000_000))


def navigate_size(body, maze):
    """OGBench's navigate dataset sizes: (train episodes, stored rows per episode)."""
    if body == 'humanoidmaze':
        return (1000, 4001) if maze == 'giant' else (1000, 2001)
    return (500, 2001) if maze == 'giant' else (1000, 1001)


class DatasetError(ValueError):
    """A dataset file is missing or malformed; the message says how to fix it."""


def env_name_from_dataset(dataset_name):
    """``antmaze-large-navigate-v0`` -> ``antmaze-large-v0``: OGBench's rule, drop the second-to-last token.

    Noise-tagged names keep the tag inside the type token (``pointmaze-medium-navigate_noise30-v0``),
    so the same rule, and OGBench's own loader, still find the environment.
    """
    parts = dataset_name.split('-')
    if len(parts) < 4 or not parts[-1].startswith('v'):
        raise DatasetError(f'Cannot parse dataset name {dataset_name!r}: expected <env>-<maze>-<type>-v0, '
                           'e.g. pointmaze-medium-navigate-v0.')
    return '-'.join(parts[:-2] + parts[-1:])


def parse_dataset_type(dataset_name):
    """(dataset type, noise or None) from the type token: ``navigate_noise30`` -> ('navigate', 30.0)."""
    token = dataset_name.split('-')[-2]
    dataset_type, _, tag = token.partition('_noise')
    return dataset_type, (float(tag) if tag else None)


def dataset_name_for(env_name, dataset_type, noise=None):
    """Inverse of the two parsers above; ``noise=None`` gives OGBench's plain name."""
    prefix, version = env_name.rsplit('-', 1)
    token = dataset_type if noise is None else f'{dataset_type}_noise{noise:g}'
    return f'{prefix}-{token}-{version}'


def suboptimal_dataset_name(dataset_name):
    """The paper's noisy D_low beside a near-expert dataset: ``pointmaze-medium-navigate-v0`` ->
    ``pointmaze-medium-navigate_noise30-v0`` (None for a body without a D_low noise level)."""
    env_name = env_name_from_dataset(dataset_name)
    body = env_name.split('-')[0]
    if body not in SUBOPTIMAL_NOISE:
        return None
    return dataset_name_for(env_name, parse_dataset_type(dataset_name)[0], SUBOPTIMAL_NOISE[body])


def generate_command(dataset_name, save_path):
    """The ``data_gen`` command that writes ``save_path`` for ``dataset_name`` (named in errors)."""
    env_name = env_name_from_dataset(dataset_name)
    body, maze = env_name.split('-')[:2]
    dataset_type, noise = parse_dataset_type(dataset_name)
    if noise is None:
        noise = DEFAULT_NOISE.get(body, 0.2)
    episodes, length = navigate_size(body, maze)
    expert = ''
    if body in EXPERTS:
        expert = f' --restore_path={EXPERTS[body][0]} --restore_epoch={EXPERTS[body][1]}'
    return (f'python data_gen/generate_locomaze.py --env_name={env_name} --dataset_type={dataset_type} '
            f'--noise={noise:g} --num_episodes={episodes} --max_episode_steps={length}{expert} '
            f'--save_path={shlex.quote(save_path)}')


def dataset_paths(dataset_name, dataset_dir=DEFAULT_DATASET_DIR, dataset_path=None):
    """(train path, val path) by OGBench's rules: ``<dir>/<name>.npz`` or an explicit path."""
    if dataset_path is None:
        dataset_path = os.path.join(os.path.expanduser(dataset_dir), f'{dataset_name}.npz')
    return dataset_path, dataset_path.replace('.npz', '-val.npz')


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
    """Read one ``.npz`` file into a :class:`utils.datasets.Dataset` (compact layout by default)."""
    raw = _read_npz(path, dataset_name)
    check_arrays(raw, path, dataset_name)
    return Dataset(to_layout(raw, compact_dataset=compact_dataset, add_info=add_info))


def make_env(env_name, **env_kwargs):
    """An OGBench environment by id (``pointmaze-medium-v0``); registering the ids needs ``import ogbench``."""
    import gymnasium
    import ogbench  # noqa: F401  (registers the environment ids)

    return gymnasium.make(env_name, **env_kwargs)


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
