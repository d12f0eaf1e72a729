"""The fast paths compute what the reference paths compute: vmapped seeds, lockstep evaluation."""

import jax
import numpy as np
import pytest

from agents.hiql import HIQLAgent
from envs.env_utils import make_env
from tests.helpers import StraightAtGoal
from tests.test_hiql import tiny_setup
from utils.datasets import HGCSampler, device_arrays
from utils.evaluation import evaluate
from utils.train_loop import fused_updates, fused_updates_seeds


@pytest.mark.e2e  # three fused loops compiled (two single seeds, one vmapped): a training run's worth of compiling
def test_vmapped_two_seed_run_matches_two_single_seed_runs():
    dataset, config, _ = tiny_setup()
    sampler, data = HGCSampler(config), jax.device_put(device_arrays(dataset))
    ex_obs, ex_act = dataset['observations'][:1], dataset['actions'][:1]
    singles = []
    for seed in (3, 4):
        agent = HIQLAgent.create(jax.random.PRNGKey(seed), ex_obs, ex_act, config)
        singles.append(fused_updates(agent, data, jax.random.PRNGKey(100 + seed), 0, 8, sampler, config.batch_size)[0])
    agents = [HIQLAgent.create(jax.random.PRNGKey(seed), ex_obs, ex_act, config) for seed in (3, 4)]
    treedef = jax.tree_util.tree_structure(agents[0])
    stacked = jax.tree_util.tree_unflatten(treedef, [np.stack(x) for x in
                                                     zip(*[jax.tree_util.tree_leaves(a) for a in agents])])
    keys = np.stack([jax.random.PRNGKey(103), jax.random.PRNGKey(104)])
    vmapped, _, bad = fused_updates_seeds(stacked, data, keys, 0, 8, sampler, config.batch_size)
    assert np.all(np.asarray(bad) == 0)
    for i, single in enumerate(singles):
        for a, b in zip(jax.tree_util.tree_leaves(single.network.params), jax.tree_util.tree_leaves(vmapped.network.params)):
            np.testing.assert_allclose(a, np.asarray(b)[i], rtol=2e-4, atol=2e-5)


def test_batched_evaluation_equals_sequential_for_a_deterministic_policy():
    for env_name, task_id in (('pointmaze-medium-v0', 3), ('pointmaze-teleport-v0', 3)):
        envs = [make_env(env_name) for _ in range(2)]
        batched = evaluate(StraightAtGoal(), envs, task_id, num_episodes=3, seed=1)  # waves of 2 and 1 episodes
        sequential = evaluate(StraightAtGoal(), envs[:1], task_id, num_episodes=3, seed=1)
        assert batched == sequential, (env_name, batched, sequential)
        assert 0 < batched['episode_length'] <= 1000
