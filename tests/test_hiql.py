"""HIQL: finite losses, learning on tiny data, checkpoint round trip, fused loop == single steps."""

import jax
import jax.numpy as jnp
import numpy as np

from agents.hiql import HIQLAgent, get_config
from envs.env_utils import to_layout
from tests.helpers import toy_rows
from utils.datasets import Dataset, HGCDataset, JaxHGCSampler, device_arrays
from utils.flax_utils import restore_agent, save_agent
from utils.train_loop import fused_updates, step_key


def tiny_config():
    c = get_config()
    c.batch_size = 64
    c.actor_hidden_dims = (32, 32)
    c.value_hidden_dims = (32, 32)
    c.subgoal_steps = 3
    return c


def tiny_setup(seed=0):
    rows = toy_rows([20] * 10)
    rows['observations'] = rows['observations'] / 100.0  # keep inputs O(1)
    dataset = Dataset(to_layout(rows))
    config = tiny_config()
    agent = HIQLAgent.create(seed, dataset['observations'][:1], dataset['actions'][:1], config)
    return dataset, config, agent


def test_update_gives_finite_losses_and_value_loss_decreases():
    dataset, config, agent = tiny_setup()
    sampler = HGCDataset(dataset, config)
    rng = np.random.default_rng(0)
    losses = []
    for _ in range(300):
        agent, info = agent.update(sampler.sample(config.batch_size, rng))
        assert all(np.isfinite(float(v)) for v in info.values())
        losses.append(float(info['value/value_loss']))
    assert np.mean(losses[-20:]) < 0.5 * np.mean(losses[:20]), (np.mean(losses[:20]), np.mean(losses[-20:]))
    assert int(agent.network.step) == 301


def test_actions_shape_range_and_determinism():
    dataset, _, agent = tiny_setup()
    obs = jnp.asarray(dataset['observations'][:7])
    a1 = agent.sample_actions(obs, obs[::-1], seed=jax.random.PRNGKey(0), temperature=0.0)
    a2 = agent.sample_actions(obs, obs[::-1], seed=jax.random.PRNGKey(1), temperature=0.0)
    assert a1.shape == (7, 2) and np.all(np.abs(np.asarray(a1)) <= 1)
    np.testing.assert_array_equal(a1, a2)  # temperature 0: the seed does not matter
    a3 = agent.sample_actions(obs, obs[::-1], seed=jax.random.PRNGKey(1), temperature=1.0)
    assert not np.allclose(a1, a3)


def test_checkpoint_round_trip_gives_identical_actions(tmp_path):
    dataset, config, agent = tiny_setup()
    sampler = HGCDataset(dataset, config)
    rng = np.random.default_rng(0)
    for _ in range(5):
        agent, _ = agent.update(sampler.sample(config.batch_size, rng))
    save_agent(agent, str(tmp_path), 5)
    fresh = tiny_setup(seed=123)[2]
    restored = restore_agent(fresh, str(tmp_path), 5)
    obs = jnp.asarray(dataset['observations'][:9])
    for temperature in (0.0, 1.0):
        np.testing.assert_array_equal(
            agent.sample_actions(obs, obs[::-1], seed=jax.random.PRNGKey(3), temperature=temperature),
            restored.sample_actions(obs, obs[::-1], seed=jax.random.PRNGKey(3), temperature=temperature))
    assert int(restored.network.step) == int(agent.network.step)


def test_fused_loop_equals_single_steps_with_the_same_keys():
    dataset, config, agent = tiny_setup()
    sampler, data, key = JaxHGCSampler(config), jax.device_put(device_arrays(dataset)), jax.random.PRNGKey(7)
    fused, _, _ = fused_updates(agent, data, key, 0, 6, sampler, config.batch_size)
    single = agent
    for step in range(1, 7):
        single, _ = single.update(sampler.sample(step_key(key, step), data, config.batch_size))
    for a, b in zip(jax.tree_util.tree_leaves(fused.network.params), jax.tree_util.tree_leaves(single.network.params)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    # Chunking does not change the result: 2 + 4 fused steps == 6 fused steps.
    two, _, _ = fused_updates(agent, data, key, 0, 2, sampler, config.batch_size)
    six, _, _ = fused_updates(two, data, key, 2, 4, sampler, config.batch_size)
    for a, b in zip(jax.tree_util.tree_leaves(fused.network.params), jax.tree_util.tree_leaves(six.network.params)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)


def test_target_network_shares_phi_and_lags_one_step():
    dataset, config, agent = tiny_setup()
    params = agent.network.params
    assert 'modules_goal_rep' in params and 'modules_target_goal_rep' not in params
    sampler = HGCDataset(dataset, config)
    new_agent, _ = agent.update(sampler.sample(config.batch_size, np.random.default_rng(0)))
    tau = config.tau
    expected = jax.tree_util.tree_map(lambda p, t: tau * p + (1 - tau) * t, params['modules_value'],
                                      params['modules_target_value'])
    for a, b in zip(jax.tree_util.tree_leaves(expected),
                    jax.tree_util.tree_leaves(new_agent.network.params['modules_target_value'])):
        np.testing.assert_allclose(a, b, rtol=1e-6)
