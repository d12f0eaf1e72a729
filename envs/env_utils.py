"""Environments and dataset names: OGBench ids, the paper's noise levels, file paths, ``make_env``.

Names only (no numpy, no JAX): reading and checking the ``.npz`` files is ``utils.datasets``'s job.
Nothing is downloaded: a dataset lives at ``<dataset_dir>/<name>.npz`` (OGBench's default
directory ``~/.ogbench/data`` unless ``--dataset_dir`` says otherwise) or at an explicit path, and
:func:`generate_command` names the ``data_gen`` command that makes a missing one.
"""

import functools
import os
import shlex

DEFAULT_DATASET_DIR = '~/.ogbench/data'
# Noise of OGBench's near-expert `navigate` data, by body (paper: 0.5 point, 0.2 ant/humanoid).
DEFAULT_NOISE = dict(pointmaze=0.5, antmaze=0.2, humanoidmaze=0.2)
# Noise of the paper's suboptimal D_low, by body (paper: 30 point, 2.0 ant/humanoid).
SUBOPTIMAL_NOISE = dict(pointmaze=30.0, antmaze=2.0, humanoidmaze=2.0)
# Locomotion experts the collection needs (data_gen/train_expert.py makes them): (checkpoint dir, step).
EXPERTS = dict(antmaze=('experts/ant', 400_000), humanoidmaze=('experts/humanoid', 40_000_000))
# The direction-conditioned online tasks the experts train on (data_gen/online_envs.py builds them):
# name -> (registered base id, direction resample interval, reward).
ONLINE_ENVS = {
    'online-ant-xy-v0': ('online-ant-v0', 100, 'displacement'),
    'online-humanoid-xy-v0': ('online-humanoid-v0', 200, 'humanoid'),
}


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


@functools.lru_cache(maxsize=1)
def registered_env_ids():
    """Every registered environment id (gymnasium's registry, with OGBench's ids)."""
    import gymnasium
    import ogbench  # noqa: F401  (registers OGBench's environment ids)

    return frozenset(gymnasium.envs.registry)


def is_registered_dataset(name):
    """Whether ``name`` is a dataset name (<env>-<maze>-<type>-v0) of a registered environment."""
    try:
        return env_name_from_dataset(name) in registered_env_ids()
    except DatasetError:
        return False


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


def make_env(env_name, **env_kwargs):
    """An OGBench environment by id (``pointmaze-medium-v0``); registering the ids needs ``import ogbench``."""
    import gymnasium
    import ogbench  # noqa: F401  (registers the environment ids)

    return gymnasium.make(env_name, **env_kwargs)
