"""From run flags and an agent config to an environment, samplers and device-resident data.

One place decides how the datasets reach the agent, driven by the agent's config only (``main.py``
never looks at the agent's name): ``config.dataset_class`` picks the sampler.
"""

import dataclasses
from typing import Any, Callable

import jax
import numpy as np

from envs.env_utils import DatasetError, dataset_paths, env_name_from_dataset, load_dataset, make_env
from utils.datasets import JAX_SAMPLERS, NUMPY_SAMPLERS, device_arrays


@dataclasses.dataclass
class TrainingData:
    env: Any  # the first evaluation environment
    make_env: Callable[[], Any]  # more instances of it (lockstep evaluation)
    sampler: Any  # JAX sampler: sample(key, data, batch_size) -> batch
    host_sampler: Any  # numpy sampler over the same data: sample(batch_size, rng) -> batch
    data: Any  # device arrays for ``sampler``
    val_data: Any  # device arrays of the validation split, or None
    agent_config: Any  # the agent config, possibly completed with data-derived values
    summary: dict  # sizes and paths, written to flags.json


def check_env_shapes(env, dataset, what):
    ob_dim, act_dim = env.observation_space.shape[-1], env.action_space.shape[-1]
    if dataset['observations'].shape[-1] != ob_dim or dataset['actions'].shape[-1] != act_dim:
        raise DatasetError(
            f"{what} has observations of dim {dataset['observations'].shape[-1]} and actions of dim "
            f"{dataset['actions'].shape[-1]}, but the environment expects {ob_dim} and {act_dim}; "
            'check that the dataset belongs to --env_name.')


def make_samplers(config):
    name = config.dataset_class
    if name not in JAX_SAMPLERS:
        raise ValueError(f'Unknown dataset_class={name!r} in the agent config; choose one of {sorted(JAX_SAMPLERS)}.')
    return JAX_SAMPLERS[name](config), NUMPY_SAMPLERS[name]


def build_training_data(flags, config):
    dataset_name = flags.env_name
    env_name = env_name_from_dataset(dataset_name)
    env = make_env(env_name)
    train_path, val_path = dataset_paths(dataset_name, flags.dataset_dir, flags.dataset_path)
    train = load_dataset(train_path, dataset_name)
    check_env_shapes(env, train, train_path)
    val = None
    try:
        val = load_dataset(val_path, dataset_name)
    except DatasetError:
        val = None  # validation losses are optional, as in OGBench's use of the val split
    sampler, host_sampler_class = make_samplers(config)
    summary = dict(train_path=train_path, val_path=val_path if val is not None else None,
                   train_transitions=int(train.num_transitions()),
                   train_episodes=int(np.sum(train['terminals'] > 0) // (2 if train.compact else 1)))
    return TrainingData(
        env=env, make_env=lambda: make_env(env_name), sampler=sampler,
        host_sampler=host_sampler_class(train, config),
        data=jax.device_put(device_arrays(train)),
        val_data=None if val is None else jax.device_put(device_arrays(val)),
        agent_config=config, summary=summary)
