"""Tiny hand-made datasets whose observations encode their own row index (shared by the tests)."""

import numpy as np


def toy_rows(episode_lengths, obs_dim=2, act_dim=2, seed=0):
    """Stored rows of episodes of the given lengths; observation[i] = (i, episode id, 0, ...)."""
    rng = np.random.default_rng(seed)
    n = int(sum(episode_lengths))
    obs = np.zeros((n, obs_dim), np.float32)
    obs[:, 0] = np.arange(n)
    obs[:, 1] = np.repeat(np.arange(len(episode_lengths)), episode_lengths)
    terminals = np.zeros(n, bool)
    terminals[np.cumsum(episode_lengths) - 1] = True
    actions = rng.uniform(-1, 1, (n, act_dim)).astype(np.float32)
    return dict(observations=obs, actions=actions, terminals=terminals,
                qpos=obs.copy(), qvel=np.zeros_like(obs))


def write_npz(path, rows):
    np.savez_compressed(path, **rows)
    return str(path)


def fast_subprocess_env(cache_dir):
    """Environment for test subprocesses of main.py: a shared JAX compilation cache and XLA's cheapest CPU
    optimisation level. Each subprocess starts JAX afresh and compiles the same small networks, which is
    most of its time; these runs check behaviour (files, messages, equal results between two runs under
    the same settings), not speed."""
    import os
    return dict(os.environ, JAX_COMPILATION_CACHE_DIR=str(cache_dir), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS='0',
                JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES='0',
                XLA_FLAGS=' '.join([os.environ.get('XLA_FLAGS', ''), '--xla_backend_optimization_level=0',
                                    '--xla_llvm_disable_expensive_passes=true']).strip())
