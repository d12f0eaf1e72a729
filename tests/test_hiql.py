"""HIQL: finite losses, learning on tiny data, checkpoint round trip, fused loop == single steps, and the two
actor losses against the paper's formulas computed by hand."""

import flax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.hiql import HIQLAgent, get_config
from tests.helpers import batch_drawer, toy_rows
from utils.flax_utils import restore_agent, save_agent

# The data and training-loop modules are imported inside the tests that sample batches from a dataset, so
# that the loss checks at the end of this file (hand-made batches) do not depend on them.


def tiny_config():
    c = get_config()
    c.batch_size = 64
    c.actor_hidden_dims = (32, 32)
    c.value_hidden_dims = (32, 32)
    c.subgoal_steps = 3
    return c


def tiny_setup(seed=0):
    from utils.datasets import Dataset, to_layout
    rows = toy_rows([20] * 10)
    rows['observations'] = rows['observations'] / 100.0  # keep inputs O(1)
    dataset = Dataset(to_layout(rows))
    config = tiny_config()
    agent = HIQLAgent.create(seed, dataset['observations'][:1], dataset['actions'][:1], config)
    return dataset, config, agent


def test_update_gives_finite_losses_and_value_loss_decreases():
    dataset, config, agent = tiny_setup()
    draw = batch_drawer(config, dataset)
    losses = []
    for i in range(300):
        agent, info = agent.update(draw(i))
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
    draw = batch_drawer(config, dataset)
    for i in range(5):
        agent, _ = agent.update(draw(i))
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
    from utils.datasets import HGCSampler, device_arrays
    from utils.train_loop import fused_updates, step_key
    dataset, config, agent = tiny_setup()
    sampler, data, key = HGCSampler(config), jax.device_put(device_arrays(dataset)), jax.random.PRNGKey(7)
    fused, _, _ = fused_updates(agent, data, key, 0, 6, sampler, config.batch_size)
    single = agent
    for step in range(1, 7):
        single, _ = single.update(sampler.sample(config.batch_size, step_key(key, step), data))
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
    new_agent, _ = agent.update(batch_drawer(config, dataset)(0))
    tau = config.tau
    expected = jax.tree_util.tree_map(lambda p, t: tau * p + (1 - tau) * t, params['modules_value'],
                                      params['modules_target_value'])
    for a, b in zip(jax.tree_util.tree_leaves(expected),
                    jax.tree_util.tree_leaves(new_agent.network.params['modules_target_value'])):
        np.testing.assert_allclose(a, b, rtol=1e-6)


# --- the two actor losses against formulas written out in numpy -------------------------------------


def hand_batch(seed, batch_size=16, obs_dim=3, act_dim=2):
    """The batch keys the two actor losses read, drawn at random (no sampler involved)."""
    rng = np.random.default_rng(seed)
    draw = lambda *shape: rng.normal(size=shape).astype(np.float32)  # noqa: E731
    return dict(observations=draw(batch_size, obs_dim), next_observations=draw(batch_size, obs_dim),
                actions=np.clip(draw(batch_size, act_dim), -1, 1), low_actor_goals=draw(batch_size, obs_dim),
                high_actor_goals=draw(batch_size, obs_dim), high_actor_targets=draw(batch_size, obs_dim))


def apart(agent, *modules):
    """``agent`` with each named target value moved away from its online network (so a swap shows)."""
    params = dict(agent.network.params)
    for name in modules:
        params[name] = jax.tree_util.tree_map(lambda p: 0.5 * p + 0.1, params[name])
    return agent.replace(network=agent.network.replace(params=params))


@pytest.fixture(scope='module')
def loss_agent():
    """A tiny HIQL agent with learned (non-unit) actor standard deviations and a target value that differs
    from the online one, so that a loss using the wrong std or the wrong value network shows."""
    c = get_config()
    c.actor_hidden_dims, c.value_hidden_dims, c.rep_dim, c.const_std = (16, 16), (16, 16), 4, False
    batch = hand_batch(0)
    agent = apart(HIQLAgent.create(0, batch['observations'][:1], batch['actions'][:1], c), 'modules_target_value')
    params = dict(agent.network.params)
    for name, log_stds in (('modules_low_actor', [-0.5, 0.3]), ('modules_high_actor', [0.2, -0.4, 0.1, -0.2])):
        params[name] = dict(params[name], log_stds=jnp.asarray(log_stds, jnp.float32))
    return agent.replace(network=agent.network.replace(params=params))


def np_phi(agent, s, g):
    return agent.network.select('goal_rep')(jnp.concatenate([jnp.asarray(s), jnp.asarray(g)], axis=-1))


def np_value(agent, s, g, module='value'):
    """Mean over the two ensemble members of V(s, g) = MLP([s; phi(s, g)]), as float64 numpy."""
    return np.asarray(agent.network.select(module)(s, np_phi(agent, s, g)), np.float64).mean(axis=0)


def np_gaussian_log_prob(x, mean, std):
    z = (np.asarray(x, np.float64) - mean) / std
    return np.sum(-0.5 * z**2 - np.log(std) - 0.5 * np.log(2 * np.pi), axis=-1)


def np_awr_loss(adv, alpha, log_prob, max_weight=100.0):
    weights = np.minimum(np.exp(alpha * adv), max_weight)
    return -np.mean(weights * log_prob)


def np_distribution(agent, module, s, g):
    dist = agent.network.select(module)(s, g)
    return np.asarray(dist.loc, np.float64), np.asarray(dist.scale, np.float64)


def np_low_actor_loss(agent, batch, alpha, sign=1.0, value='value', max_weight=100.0, unit_std=False):
    """HIQL Eq. 3: advantage V(s_{t+1}, w) - V(s_t, w) with the online value, AWR weights
    min(exp(alpha * adv), 100), log-prob of a_t under pi_l(. | s_t, phi(s_t, w))."""
    s, s1, w, a = batch['observations'], batch['next_observations'], batch['low_actor_goals'], batch['actions']
    adv = sign * (np_value(agent, s1, w, value) - np_value(agent, s, w, value))
    mean, std = np_distribution(agent, 'low_actor', s, np_phi(agent, s, w))
    log_prob = np_gaussian_log_prob(a, mean, np.ones_like(std) if unit_std else std)
    return np_awr_loss(adv, alpha, log_prob, max_weight), adv, log_prob


def np_high_actor_loss(agent, batch, alpha, sign=1.0, value='value', max_weight=100.0, unit_std=False):
    """HIQL Eq. 2: advantage V(s_{t+k}, g) - V(s_t, g), log-prob of phi(s_t, s_{t+k}) under pi_h(. | s_t, g)."""
    s, g, target = batch['observations'], batch['high_actor_goals'], batch['high_actor_targets']
    adv = sign * (np_value(agent, target, g, value) - np_value(agent, s, g, value))
    mean, std = np_distribution(agent, 'high_actor', s, g)
    log_prob = np_gaussian_log_prob(np_phi(agent, s, target), mean, np.ones_like(std) if unit_std else std)
    return np_awr_loss(adv, alpha, log_prob, max_weight), adv, log_prob


def alpha_that_clips_some(adv):
    """An inverse temperature at which the largest advantage's weight is capped at 100 and others are not."""
    assert adv.max() > 0, adv
    return float(1.5 * np.log(100.0) / adv.max())


@pytest.mark.parametrize('which', ['low', 'high'])
def test_actor_loss_equals_the_formula_by_hand(loss_agent, which):
    batch = hand_batch(1)
    by_hand = np_low_actor_loss if which == 'low' else np_high_actor_loss
    _, adv, _ = by_hand(loss_agent, batch, alpha=1.0)
    alpha = alpha_that_clips_some(adv)
    weights = np.exp(alpha * adv)
    assert (weights > 100).any() and (weights < 100).any()  # the cap binds on some rows only
    agent = loss_agent.replace(config=flax.core.FrozenDict({**loss_agent.config, f'{which}_alpha': alpha}))
    loss_fn = agent.low_actor_loss if which == 'low' else agent.high_actor_loss
    loss, info = loss_fn(batch, agent.network.params)
    expected, adv, log_prob = by_hand(agent, batch, alpha)
    np.testing.assert_allclose(float(loss), expected, rtol=1e-5)
    np.testing.assert_allclose(float(info['actor_loss']), expected, rtol=1e-5)
    np.testing.assert_allclose(float(info['adv']), adv.mean(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(float(info['bc_log_prob']), log_prob.mean(), rtol=1e-5)
    # Each of these slips in the formula moves the loss far beyond the tolerance above, so the check
    # would catch the same slip in the agent.
    slips = dict(flipped_advantage=dict(sign=-1.0), other_alpha=dict(alpha=2 * alpha),
                 no_weight_cap=dict(max_weight=np.inf), target_value=dict(value='target_value'),
                 unit_std=dict(unit_std=True))
    for name, change in slips.items():
        wrong = by_hand(agent, batch, **dict(dict(alpha=alpha), **change))[0]
        assert abs(wrong - expected) > 1e-3 * abs(expected), (name, wrong, expected)
