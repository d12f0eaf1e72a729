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
