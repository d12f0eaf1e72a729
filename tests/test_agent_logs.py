"""The numbers behind HIQL's and DreamHIQL's logged actor metrics, by hand; where each actor loss sends its
gradient (with and without ``low_actor_rep_grad``); and acting's clip to [-1, 1] when the mean leaves it."""

import flax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.test_agent_contract import tiny_agent, update_batch
from tests.test_hiql import np_distribution, np_phi


def test_what_the_low_actor_receives_by_hand():
    """Pearson correlation of A_mix with A_exploit, the share of sign flips and the cross term's share of A_mix's
    variance, against numpy's own correlation and variance."""
    from agents.dream_hiql import received_advantage_stats
    adv, exploit = np.array([1.0, -2.0, 0.5, 3.0, -0.5]), np.array([0.5, -1.0, -0.5, 2.0, 0.25])
    cross = np.array([0.1, 0.0, -0.2, 0.3, 0.05])
    stats = received_advantage_stats(*(jnp.asarray(x, jnp.float32) for x in (adv, exploit, cross)))
    assert float(stats['adv_corr']) == pytest.approx(np.corrcoef(adv, exploit)[0, 1], rel=1e-6)
    assert float(stats['sign_flip']) == pytest.approx(2 / 5)  # rows 2 and 4 change sign
    assert float(stats['cross_var_share']) == pytest.approx(np.var(cross) / np.var(adv), rel=1e-6)
    # a constant advantage gives finite numbers (a NaN would stop the run as diverged)
    flat = received_advantage_stats(jnp.ones(5), jnp.asarray(exploit, jnp.float32), jnp.zeros(5))
    assert float(flat['adv_corr']) == 0.0 and float(flat['cross_var_share']) == 0.0
    assert float(flat['sign_flip']) == pytest.approx(2 / 5)


def learned_std(agent):
    """``agent`` with non-unit actor stds (as ``const_std=False`` would learn them)."""
    params = dict(agent.network.params)
    for name, size in (('modules_low_actor', 2), ('modules_high_actor', 3)):
        params[name] = dict(params[name], log_stds=jnp.linspace(-0.5, 0.4, size, dtype=jnp.float32))
    return agent.replace(network=agent.network.replace(params=params))


@pytest.mark.parametrize('which', ['low', 'high'])
def test_the_actor_metrics_mse_and_std_by_hand(which):
    from agents.hiql import HIQLAgent
    agent = learned_std(tiny_agent(HIQLAgent, const_std=False))
    batch = update_batch(4)
    s = batch['observations']
    if which == 'low':
        mean, std = np_distribution(agent, 'low_actor', s, np_phi(agent, s, batch['low_actor_goals']))
        target = np.asarray(batch['actions'], np.float64)
        _, info = agent.low_actor_loss(batch, agent.network.params)
    else:
        mean, std = np_distribution(agent, 'high_actor', s, batch['high_actor_goals'])
        target = np.asarray(np_phi(agent, s, batch['high_actor_targets']), np.float64)
        _, info = agent.high_actor_loss(batch, agent.network.params)
    assert float(info['mse']) == pytest.approx(np.mean((mean - target) ** 2), rel=1e-5)
    assert float(info['std']) == pytest.approx(np.mean(std), rel=1e-5)
    assert np.unique(np.round(std, 6)).size > 1  # per-dimension stds differ, so a wrong reduction shows


def test_the_low_actor_logs_both_values_at_s_t():
    from tests.test_dream_hiql import closed_form_terms
    agent = tiny_agent()
    batch = update_batch(5)
    e, e1, x, x1, _, _ = closed_form_terms(agent, batch)
    _, info = agent.low_actor_advantage(batch)
    assert float(info['v_exploit_mean']) == pytest.approx(e.mean(), rel=1e-5, abs=1e-6)
    assert float(info['v_explore_mean']) == pytest.approx(x.mean(), rel=1e-5, abs=1e-6)
    assert abs(e.mean() - e1.mean()) > 1e-4 and abs(x.mean() - x1.mean()) > 1e-4  # s_{t+1} would show


@pytest.mark.parametrize('rep_grad', [False, True])
@pytest.mark.parametrize('agent_name', ['hiql', 'dream_hiql'])
def test_each_actor_loss_trains_its_actor_and_phi_only_if_asked(agent_name, rep_grad):
    """AWR weights are constants (stop-gradient advantages), the high actor's target phi(s, s_{t+k}) is frozen,
    and the low actor's phi(s, w) input passes gradient to phi only with ``low_actor_rep_grad``."""
    from agents.dream_hiql import DreamHIQLAgent
    from agents.hiql import HIQLAgent
    from tests.test_dream_hiql import nonzero_modules
    agent = tiny_agent(HIQLAgent if agent_name == 'hiql' else DreamHIQLAgent, low_actor_rep_grad=rep_grad)
    batch = update_batch(6, suboptimal=agent_name == 'dream_hiql')

    @jax.jit
    def grads(params):
        return (jax.grad(lambda p: agent.low_actor_loss(batch, p)[0])(params),
                jax.grad(lambda p: agent.high_actor_loss(batch, p)[0])(params))
    low, high = grads(agent.network.params)
    assert nonzero_modules(low) == ({'modules_low_actor', 'modules_goal_rep'} if rep_grad else {'modules_low_actor'})
    assert nonzero_modules(high) == {'modules_high_actor'}


def test_acting_clips_a_mean_beyond_one():
    """A low actor whose mean leaves [-1, 1] acts at the clipped mean, and its samples stay inside too."""
    from agents.hiql import HIQLAgent
    agent = tiny_agent(HIQLAgent)
    params = flax.core.unfreeze(agent.network.params)
    params['modules_low_actor']['mean_net'] = jax.tree_util.tree_map(lambda p: 300.0 * p,
                                                                     params['modules_low_actor']['mean_net'])
    agent = agent.replace(network=agent.network.replace(params=params))
    rng = np.random.default_rng(7)
    s, g = (rng.normal(size=(32, 4)).astype(np.float32) for _ in range(2))
    mean_h, _ = np_distribution(agent, 'high_actor', s, g)
    z = (mean_h / np.linalg.norm(mean_h, axis=-1, keepdims=True) * np.sqrt(3)).astype(np.float32)
    mean_l, _ = np_distribution(agent, 'low_actor', s, z)
    assert (mean_l > 1).any() and (mean_l < -1).any() and (np.abs(mean_l) < 1).any()
    actions = np.asarray(agent.sample_actions(s, g, seed=jax.random.PRNGKey(0), temperature=0.0))
    np.testing.assert_allclose(actions, np.clip(mean_l, -1, 1), rtol=1e-5, atol=1e-6)
    sampled = np.asarray(agent.sample_actions(s, g, seed=jax.random.PRNGKey(1), temperature=1.0))
    assert np.abs(sampled).max() <= 1.0 and (np.abs(sampled) == 1.0).any()
