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


def default_xla_subprocess_env(cache_dir):
    """Like :func:`fast_subprocess_env` but at XLA's default optimisation level: the ``XLA_FLAGS`` of this
    environment without the two cheap-compilation overrides, for the runs that check that determinism and
    resumption also hold with the optimised code real runs execute."""
    import os
    env = fast_subprocess_env(cache_dir)
    kept = [flag for flag in os.environ.get('XLA_FLAGS', '').split()
            if not flag.startswith(('--xla_backend_optimization_level', '--xla_llvm_disable_expensive_passes'))]
    env['XLA_FLAGS'] = ' '.join(kept)
    return env


def run_files(run_dir, pattern):
    """The files of ``run_dir`` matching ``pattern`` (e.g. ``checkpoint.*``), without temporary ones, so that a
    test does not depend on the checkpoint files' extension."""
    import glob
    import os
    return sorted(p for p in glob.glob(os.path.join(str(run_dir), pattern)) if '.tmp' not in os.path.basename(p))


def read_run_file(path):
    """A checkpoint written by main.py, as a dict: pickle files by their header, anything else as msgpack. A
    msgpack map that keeps its meta data as a JSON string and the agent as nested msgpack bytes (the rolling
    checkpoint) comes back flattened, as ``{**meta, 'agent': agent state dict}``."""
    import json
    import pickle

    import flax.serialization
    with open(path, 'rb') as f:
        data = f.read()
    if len(data) > 1 and data[0] == 0x80 and 2 <= data[1] <= 5:
        return pickle.loads(data)
    state = flax.serialization.msgpack_restore(data)
    if isinstance(state, dict) and isinstance(state.get('meta'), str):
        agent = state.get('agent')
        return dict(json.loads(state['meta']),
                    agent=flax.serialization.msgpack_restore(agent) if isinstance(agent, bytes) else agent)
    return state


def checkpoint_state(run_dir, pattern='checkpoint.*'):
    """The one rolling checkpoint of ``run_dir``, read with :func:`read_run_file`."""
    (path,) = run_files(run_dir, pattern)
    return read_run_file(path)


def agent_params(state):
    """The network parameters of a checkpoint dict (the agent's state dict sits under ``agent`` in some formats)."""
    return state.get('agent', state)['network']['params']
