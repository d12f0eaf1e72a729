"""From dataset names and an agent config to an environment's datasets, a sampler and device-resident data.

Two steps. :func:`load_datasets` reads the files its arguments name (D_high, its validation split,
D_low) and checks them against the environment; :func:`assemble` is pure: from an agent config and
those datasets to samplers and device arrays (``bench/`` and the tests call it on data they make).
Both are driven by the agent's config only (``main.py`` never looks at the agent's name):
``config.dataset_class`` picks the sampler, and a suboptimal dataset (``--suboptimal_dataset_path``
or ``--suboptimal_dataset_name``) is used in one of two ways:

* the agent config sets ``decoupled_datasets=True`` (DreamHIQL): D_high and D_low stay apart and
  each batch holds one sample of each (``utils.datasets.DualSampler``);
* otherwise (every baseline): D_low is appended to D_high and the agent sees one merged dataset
  (Table 3's "Baseline (HIQL)").

Without a suboptimal dataset every baseline trains on D_high alone. An agent that asks for two
datasets reads, when neither flag names one, the paper's D_low of the same maze
(``pointmaze-medium-navigate-v0`` -> ``pointmaze-medium-navigate_noise30-v0``, noise 2 for ant and
humanoid; ``envs.env_utils.suboptimal_dataset_name``), so ``python main.py
--agent=agents/dream_hiql.py`` runs as it is; a missing file is an error naming the command that
makes it, and ``flags.json`` records the name read (``data.suboptimal_dataset_name``).
``--suboptimal_transitions`` (a count) or ``--suboptimal_ratio`` (|D_low| / |D_high|) take whole
episodes of D_low in an order seeded by ``--suboptimal_seed``.
"""

import dataclasses
import os
from typing import Any

import jax

from envs.env_utils import DatasetError, dataset_paths, generate_command, suboptimal_dataset_name
from utils.datasets import SAMPLERS, DualSampler, concatenate_datasets, device_arrays, load_dataset, take_episodes
from utils.validation import UserError


@dataclasses.dataclass
class Datasets:
    """What the flags name, read and checked: D_high, its validation split, and D_low (None when unused)."""
    high: Any  # utils.datasets.Dataset, the main (near-expert) dataset
    val: Any  # its -val split, or None
    low: Any  # the suboptimal dataset D_low, or None
    low_val: Any  # D_low's -val split, or None
    summary: dict  # sizes and paths, written to flags.json


@dataclasses.dataclass
class TrainingData:
    """What the training loop needs: the sampler, the device arrays it samples from, the config."""
    sampler: Any  # sample(batch_size, key, data) -> batch, pure (utils.datasets)
    data: Any  # device arrays for ``sampler``
    val_data: Any  # device arrays of the validation split, or None
    agent_config: Any  # the agent config, completed with data-derived values
    summary: dict  # sizes, paths and how the datasets were combined, written to flags.json


def check_env_shapes(env, dataset, what):
    ob_dim, act_dim = env.observation_space.shape[-1], env.action_space.shape[-1]
    if dataset['observations'].shape[-1] != ob_dim or dataset['actions'].shape[-1] != act_dim:
        raise DatasetError(
            f"{what} has observations of dim {dataset['observations'].shape[-1]} and actions of dim "
            f"{dataset['actions'].shape[-1]}, but the environment expects {ob_dim} and {act_dim}; "
            'check that the dataset belongs to --env_name.')


def make_sampler(config):
    name = config.dataset_class
    if name not in SAMPLERS:
        raise ValueError(f'Unknown dataset_class={name!r} in the agent config; choose one of {sorted(SAMPLERS)}.')
    return SAMPLERS[name](config)


def suboptimal_request(high, transitions=None, ratio=None):
    """The number of D_low transitions asked for (None = all of them): a count, or ``ratio`` x |D_high|.
    main.py's flag definitions hold the ranges (> 0) and that only one of the two is given."""
    if transitions is not None:
        return int(transitions)
    if ratio is not None:
        return int(round(ratio * high.num_transitions()))
    return None


def check_enough(dataset, path, dataset_name, needed, what, fix):
    """Refuse a dataset with fewer transitions than ``needed`` (one batch), naming the command that makes a
    full one. Subgoals and value goals are clamped to each episode's end (as OGBench's samplers do), so a
    short episode is usable; only the count of transitions can be too small."""
    n = int(dataset.num_transitions())
    if n < needed:
        held = 'no transitions' if n == 0 else f'only {n} transition{"s" * (n != 1)}'
        raise DatasetError(f'{what} {path} holds {held} ({dataset.size} rows), fewer than the {needed} one batch '
                           f'draws from; {fix}, or make a full file with: {generate_command(dataset_name, path)}')


def load_suboptimal(env, high, dataset_name, dataset_dir, name=None, path=None, transitions=None, ratio=None,
                    seed=0, default_name=None, needed=1):
    """D_low by ``name`` (in ``dataset_dir``) or ``path`` (``default_name`` when neither is given), cut to the
    requested size (``transitions`` or ``ratio``, whole episodes in an order seeded by ``seed``); it must hold
    at least ``needed`` transitions. ``dataset_name`` is D_high's, for the generate command of errors."""
    if name is None and path is None:
        name = default_name
        if name is None:  # no D_low, not even a default one
            if transitions is not None or ratio is not None:
                raise ValueError('--suboptimal_transitions / --suboptimal_ratio need --suboptimal_dataset_name or '
                                 '--suboptimal_dataset_path.')
            return None, None, {}
    if name is None:  # a path: name the paper's noisy dataset of the maze in the generate command of errors
        name = suboptimal_dataset_name(dataset_name) or dataset_name
    low_path, _ = dataset_paths(name, dataset_dir, path)
    low = load_dataset(low_path, name)
    check_env_shapes(env, low, low_path)
    if low['observations'].shape[1:] != high['observations'].shape[1:] or \
            low['actions'].shape[1:] != high['actions'].shape[1:]:
        raise DatasetError(f"Suboptimal dataset {low_path} has observation/action shapes "
                           f"{low['observations'].shape[1:]}/{low['actions'].shape[1:]} but the main dataset has "
                           f"{high['observations'].shape[1:]}/{high['actions'].shape[1:]}; both must come from "
                           'the same environment.')
    available = low.num_transitions()
    requested = suboptimal_request(high, transitions, ratio)
    episodes = None
    if requested is not None:
        low, episodes = take_episodes(low, requested, seed)
    check_enough(low, low_path, name, needed, 'The suboptimal dataset',
                 'ask for more of it (--suboptimal_transitions / --suboptimal_ratio)' if requested is not None
                 else 'use a larger file')
    low_val_path = low_path.replace('.npz', '-val.npz')
    low_val = load_dataset(low_val_path, name) if os.path.exists(low_val_path) else None
    summary = dict(suboptimal_path=low_path, suboptimal_dataset_name=name if path is None else None,
                   suboptimal_available_transitions=int(available),
                   suboptimal_requested_transitions=requested, suboptimal_transitions=int(low.num_transitions()),
                   suboptimal_episodes=int(len(episodes)) if episodes is not None else None)
    return low, low_val, summary


def load_datasets(env, config, dataset_name, dataset_dir, dataset_path=None, suboptimal_name=None,
                  suboptimal_path=None, suboptimal_transitions=None, suboptimal_ratio=None, suboptimal_seed=0):
    """Read and check the datasets for the environment ``env``: D_high ``dataset_name`` (in ``dataset_dir``, or
    at ``dataset_path``), its -val split, and D_low as :func:`load_suboptimal` reads it. An agent whose config
    sets ``decoupled_datasets`` trains on D_high and D_low apart and reads its maze's default noisy dataset
    when neither ``suboptimal_name`` nor ``suboptimal_path`` is given."""
    two_datasets = bool(config.get('decoupled_datasets', False))
    train_path, val_path = dataset_paths(dataset_name, dataset_dir, dataset_path)
    high = load_dataset(train_path, dataset_name)
    check_env_shapes(env, high, train_path)
    check_enough(high, train_path, dataset_name, config.batch_size, 'The dataset', 'lower --agent.batch_size')
    try:
        val = load_dataset(val_path, dataset_name)
    except DatasetError:
        val = None  # validation losses are optional, as in OGBench's use of the val split
    # a decoupled D_low feeds batches of its own; a merged one must add at least one transition
    low_batch = (config.get('suboptimal_batch_size') or config.batch_size) if two_datasets else 1
    low, low_val, low_summary = load_suboptimal(
        env, high, dataset_name, dataset_dir, suboptimal_name, suboptimal_path, suboptimal_transitions,
        suboptimal_ratio, suboptimal_seed, suboptimal_dataset_name(dataset_name) if two_datasets else None,
        needed=low_batch)
    if two_datasets and low is None:
        raise ValueError(f'{config.agent_name} trains on two datasets and {dataset_name} has no default noisy '
                         'one: pass --suboptimal_dataset_name or --suboptimal_dataset_path.')
    summary = dict(train_path=train_path, val_path=val_path if val is not None else None,
                   train_transitions=int(high.num_transitions()), **low_summary)
    return Datasets(high, val, low, low_val, summary)


def device_bytes(datasets, batch_size):
    """Bytes the training data will take on the device (the arrays of ``device_arrays`` for D_high, D_low and
    the validation splits, plus a few batches), estimated from the numpy arrays before anything is copied."""
    total = 0
    for d in (datasets.high, datasets.low, datasets.val, datasets.low_val):
        if d is not None:
            total += sum(d[k].nbytes for k in ('observations', 'actions', 'terminals', 'next_observations') if k in d)
            total += 8 * d.size  # valid_idxs and traj_ends, int32 each
    row = datasets.high['observations'][0].nbytes
    return total + 64 * batch_size * row  # a batch holds about ten observation-sized arrays; a few are alive


def assemble(config, high, low=None, val=None, low_val=None, summary=None, complete_config=None):
    """Samplers and device arrays for ``config`` (pure: no files, no flags).

    ``config.decoupled_datasets`` keeps D_high and D_low apart (one batch of each per update);
    otherwise D_low, when given, is appended to D_high. ``complete_config(config, high)`` is the
    agent's hook for data-derived defaults (DreamHIQL's warm-up length), applied to the dataset
    its high-level losses see.
    """
    summary = dict(summary or {})
    complete = complete_config or (lambda c, _: c)
    if config.get('decoupled_datasets', False):
        if low is None:
            raise ValueError(f'{config.agent_name} trains on two datasets: pass D_low.')
        config = complete(config, high)
        summary.update(mode='decoupled', warmup_steps=config.get('warmup_steps'))
        data = dict(high=device_arrays(high), low=device_arrays(low))
        sampler = DualSampler(config)
        # V_explore's validation loss uses D_low's own -val file when there is one.
        val_data = None if val is None else dict(high=device_arrays(val),
                                                 low=device_arrays(low if low_val is None else low_val))
    else:
        if low is not None:
            high = concatenate_datasets(high, low)
            summary.update(mode='merged', merged_transitions=int(high.num_transitions()))
        else:
            summary.update(mode='single')
        config = complete(config, high)
        sampler = make_sampler(config)
        data = device_arrays(high)
        val_data = None if val is None else device_arrays(val)
    return TrainingData(sampler=sampler, data=jax.device_put(data),
                        val_data=None if val_data is None else jax.device_put(val_data), agent_config=config,
                        summary=summary)


def available_device_bytes():
    """(bytes free on JAX's default device, its name): the accelerator's free memory, or the host's
    available memory on CPU; (None, name) when it cannot be told."""
    device = jax.devices()[0]
    try:
        stats = device.memory_stats() or {}
    except Exception:  # noqa: BLE001 (backends without memory statistics)
        stats = {}
    if 'bytes_limit' in stats:
        return stats['bytes_limit'] - stats.get('bytes_in_use', 0), device.platform
    try:
        with open('/proc/meminfo') as f:
            info = dict(line.split(':', 1) for line in f)
        return int(info['MemAvailable'].split()[0]) * 1024, device.platform
    except (OSError, KeyError, ValueError):
        return None, device.platform


def check_fits(needed, what, fix):
    """Stop before allocating ``needed`` bytes that the device cannot hold (the estimate and the free memory named)."""
    free, platform = available_device_bytes()
    if free is not None and needed > free:
        raise UserError(f'{what} need about {needed / 2**30:.2f} GiB on the {platform} device but only '
                        f'{free / 2**30:.2f} GiB is free; {fix}.')

