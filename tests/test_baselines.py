"""The bundled baselines (GCBC, GCIVL, GCIQL, QRL, CRL) and HIQL: smoke runs and hand-computed mathematics.

Agents are built with hidden dims (32, 32), batch 16, on a 4 x 12-row toy dataset; one agent per
name is created and updated once per test session (compilation dominates the run time).
"""

import importlib
import os
import subprocess

import flax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents import agents as REGISTRY
from utils.datasets import to_layout
from tests.helpers import toy_rows
from utils.datasets import Dataset, SAMPLERS, device_arrays
from utils.losses import (awr_weights, binary_cross_entropy_with_logits, contrastive_bce_loss, contrastive_logits,
                          interval_union_length, interval_union_length_sorted, iqe_components, iqe_distance,
                          mrn_distance, qrl_value_and_dual_losses)

JIT = [lambda f: f, jax.jit]
NAMES = ['gcbc', 'gcivl', 'gciql', 'qrl', 'crl', 'hiql']
BATCH = 16
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOG_2PI = np.log(2 * np.pi)


# --- shared tiny agents ------------------------------------------------------------------------


def small_config(name, **overrides):
    config = importlib.import_module(f'agents.{name}').get_config()
    config.batch_size = BATCH
    config.actor_hidden_dims = (32, 32)
    if 'value_hidden_dims' in config:
        config.value_hidden_dims = (32, 32)
    if 'latent_dim' in config:
        config.latent_dim = 16
    config.update(overrides)
    return config


@pytest.fixture(scope='module')
def toy_dataset():
    return Dataset(to_layout(toy_rows([12, 12, 12, 12])))


def sample(dataset, config, seed):
    """One batch of the project's sampler, drawn eagerly (each call has its own config), as numpy arrays (the hand
    computations below run in numpy)."""
    batch = SAMPLERS[config.dataset_class](config).sample(BATCH, jax.random.PRNGKey(seed), device_arrays(dataset))
    return jax.tree_util.tree_map(np.asarray, batch)


_CACHE = {}


def trained(name, dataset, num_updates=3, **overrides):
    """(agent after ``num_updates`` updates, last info, a fresh batch), built once per configuration."""
    key = (name, tuple(sorted(overrides.items())))
    if key not in _CACHE:
        config = small_config(name, **overrides)
        batch = sample(dataset, config, 0)
        agent = REGISTRY[config.agent_name].create(0, batch['observations'][:1], batch['actions'][:1], config)
        info = {}
        for i in range(num_updates):
            agent, info = agent.update(sample(dataset, config, 1 + i))
        _CACHE[key] = (agent, info, sample(dataset, config, 100))
    return _CACHE[key]


def actor_goals(batch):
    return batch['actor_goals'] if 'actor_goals' in batch else batch['high_actor_goals']


def with_config(agent, **changes):
    return agent.replace(config=flax.core.FrozenDict({**agent.config, **changes}))


def gaussian_log_prob_std1(actions, mean):
    """log N(a; mean, I), written out (all GCRL actors have constant std 1)."""
    return np.sum(-0.5 * (np.asarray(actions) - np.asarray(mean)) ** 2 - 0.5 * LOG_2PI, axis=-1)


# --- smoke: every agent ------------------------------------------------------------------------


@pytest.mark.parametrize('name', NAMES)
def test_agent_creates_updates_and_acts(name, toy_dataset):
    agent, info, batch = trained(name, toy_dataset)
    assert REGISTRY[name] is type(agent)
    assert int(agent.network.step) == 4  # starts at 1, three updates
    losses = {k: float(v) for k, v in info.items() if k.endswith('loss')}
    assert losses and all(np.isfinite(v) for v in losses.values()), losses
    goals = actor_goals(batch)
    for temperature in (0.0, 1.0):
        actions = np.asarray(agent.sample_actions(batch['observations'], goals, seed=jax.random.PRNGKey(3),
                                                  temperature=temperature))
        assert actions.shape == batch['actions'].shape
        assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)


EXPECTED_DEFAULTS = {
    'gcbc': dict(value_p_trajgoal=1.0, value_geom_sample=False, gc_negative=True),
    'gcivl': dict(alpha=10.0, expectile=0.9, tau=0.005, discount=0.99, value_p_curgoal=0.2, value_p_trajgoal=0.5,
                  value_p_randomgoal=0.3, value_geom_sample=True, gc_negative=True),
    'gciql': dict(alpha=0.3, expectile=0.9, tau=0.005, actor_loss='ddpgbc', value_p_curgoal=0.2, value_p_trajgoal=0.5,
                  value_p_randomgoal=0.3, value_geom_sample=True, gc_negative=True),
    'qrl': dict(alpha=0.003, eps=0.05, latent_dim=512, quasimetric_type='iqe', dim_per_component=8,
                actor_loss='ddpgbc', value_p_curgoal=0.0, value_p_trajgoal=0.0, value_p_randomgoal=1.0,
                gc_negative=False),
    'crl': dict(alpha=0.1, latent_dim=512, actor_loss='ddpgbc', value_p_curgoal=0.0, value_p_trajgoal=1.0,
                value_p_randomgoal=0.0, value_geom_sample=True, gc_negative=False),
}
SAMPLER_KEYS = ['dataset_class', 'discount', 'value_p_curgoal', 'value_p_trajgoal', 'value_p_randomgoal',
                'value_geom_sample', 'actor_p_curgoal', 'actor_p_trajgoal', 'actor_p_randomgoal', 'actor_geom_sample',
                'gc_negative', 'p_aug', 'frame_stack']


@pytest.mark.parametrize('name', sorted(EXPECTED_DEFAULTS))
def test_configs_have_ogbench_defaults(name):
    config = importlib.import_module(f'agents.{name}').get_config()
    assert config.agent_name == name and config.dataset_class == 'GCDataset'
    assert set(SAMPLER_KEYS) <= set(config.keys())
    assert config.lr == 3e-4 and config.batch_size == 1024 and tuple(config.actor_hidden_dims) == (512, 512, 512)
    assert config.const_std is True
    assert (config.actor_p_curgoal, config.actor_p_trajgoal, config.actor_p_randomgoal) == (0.0, 1.0, 0.0)
    assert config.actor_geom_sample is False
    for key, value in EXPECTED_DEFAULTS[name].items():
        assert config[key] == value, key


# --- QRL: IQE / MRN quasimetrics and the dual term, by hand --------------------------------------


@pytest.mark.parametrize('wrap', JIT)
def test_interval_union_length_by_hand(wrap):
    f = wrap(interval_union_length)
    # [0, 2] u [1, 1.5] u [3, 4] u (empty: 2 > 1) = [0, 2] u [3, 4] -> 3
    assert float(f(jnp.array([0.0, 1.0, 3.0, 2.0]), jnp.array([2.0, 1.5, 4.0, 1.0]))) == pytest.approx(3.0)
    # chained overlaps in unsorted order: [1, 1.5] u [0.5, 2] u [0, 1] = [0, 2] -> 2
    assert float(f(jnp.array([1.0, 0.5, 0.0]), jnp.array([1.5, 2.0, 1.0]))) == pytest.approx(2.0)
    # touching intervals [0, 1] u [1, 3] -> 3; all empty -> 0
    assert float(f(jnp.array([1.0, 0.0]), jnp.array([3.0, 1.0]))) == pytest.approx(3.0)
    assert float(f(jnp.array([3.0, 2.0, 5.0]), jnp.array([1.0, 2.0, 4.0]))) == pytest.approx(0.0)
    # nested: [0, 4] contains [1, 2] and [2.5, 3] -> 4
    assert float(f(jnp.array([1.0, 0.0, 2.5]), jnp.array([2.0, 4.0, 3.0]))) == pytest.approx(4.0)


def _union_length_reference(starts, ends):
    total, reach = 0.0, -np.inf
    for s, e in sorted(zip(starts, ends)):
        e = max(e, s)
        total += max(0.0, e - max(s, reach))
        reach = max(reach, e)
    return total


def test_interval_union_length_matches_a_merge_on_random_intervals_with_ties():
    rng = np.random.default_rng(0)
    starts = rng.integers(0, 5, (200, 8)).astype(np.float32) / 2  # coarse grid: many tied starts
    ends = starts + rng.integers(-2, 5, (200, 8)).astype(np.float32) / 2
    got = np.asarray(jax.jit(interval_union_length)(jnp.asarray(starts), jnp.asarray(ends)))
    want = [_union_length_reference(s, e) for s, e in zip(starts, ends)]
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


def test_interval_union_length_gradient_by_hand():
    # [0, 2] u [1, 3] = [0, 3]: only the leftmost start (-1) and the rightmost end (+1) matter.
    g_s, g_e = jax.grad(interval_union_length, argnums=(0, 1))(jnp.array([0.0, 1.0]), jnp.array([2.0, 3.0]))
    np.testing.assert_allclose(g_s, [-1.0, 0.0])
    np.testing.assert_allclose(g_e, [0.0, 1.0])


def test_interval_union_length_values_and_gradients_match_sorting_on_iqe_shapes():
    rng = np.random.default_rng(1)
    x, y = (jnp.asarray(rng.normal(size=(64, 16, 8)), jnp.float32) for _ in range(2))
    weights = jnp.asarray(rng.uniform(size=(64, 16)), jnp.float32)  # so each output has its own cotangent
    got = jax.value_and_grad(lambda a, b: jnp.sum(weights * interval_union_length(a, b)), argnums=(0, 1))(x, y)
    want = jax.value_and_grad(lambda a, b: jnp.sum(weights * interval_union_length_sorted(a, b)), argnums=(0, 1))(x, y)
    np.testing.assert_allclose(got[0], want[0], rtol=1e-6)
    for g, w in zip(got[1], want[1]):
        np.testing.assert_allclose(g, w, rtol=1e-6, atol=1e-7)
        assert float(jnp.abs(g).sum()) > 0


@pytest.mark.parametrize('jit', [False, True])
def test_iqe_distance_by_hand(jit):
    comps = jax.jit(iqe_components, static_argnums=2) if jit else iqe_components
    d = jax.jit(iqe_distance, static_argnums=2) if jit else iqe_distance
    x = jnp.array([0.0, 1.0, 5.0, 5.0])
    y = jnp.array([2.0, 3.0, 4.0, 6.0])
    # components of 2: {[0,2], [1,3]} -> 3 ; {empty, [5,6]} -> 1
    np.testing.assert_allclose(comps(x, y, 2), [3.0, 1.0])
    assert float(d(x, y, 2, 0.5)) == pytest.approx(0.5 * 2.0 + 0.5 * 3.0)  # mean 2, max 3
    assert float(d(x, y, 2, 1.0)) == pytest.approx(2.0)
    assert float(d(x, y, 2, 0.0)) == pytest.approx(3.0)
    # Asymmetric: d(y, x): {empty, empty} -> 0 ; {[4,5], empty} -> 1 ; 0.5 * 0.5 + 0.5 * 1
    assert float(d(y, x, 2, 0.5)) == pytest.approx(0.75)
    assert float(d(x, x, 2, 0.5)) == pytest.approx(0.0)
    # Batched over leading axes.
    np.testing.assert_allclose(d(jnp.stack([x, y]), jnp.stack([y, x]), 2, 0.5), [2.5, 0.75], rtol=1e-6)


def test_iqe_value_network_matches_hand_formula():
    from utils.networks import GCIQEValue
    net = GCIQEValue(hidden_dims=(8,), latent_dim=4, dim_per_component=2)
    params = net.init(jax.random.PRNGKey(0), jnp.zeros((1, 3)), jnp.zeros((1, 3)))
    assert float(params['params']['alpha']) == 0.0  # mix sigmoid(0) = 0.5
    x, y = jnp.array([[0.0, 1.0, 5.0, 5.0]]), jnp.array([[2.0, 3.0, 4.0, 6.0]])
    np.testing.assert_allclose(net.apply(params, x, y, is_phi=True), [2.5], rtol=1e-6)
    d, phi_s, phi_g = net.apply(params, jnp.ones((2, 3)), jnp.zeros((2, 3)), info=True)
    np.testing.assert_allclose(d, iqe_distance(phi_s, phi_g, 2, 0.5), rtol=1e-6)


@pytest.mark.parametrize('wrap', JIT)
def test_mrn_distance_by_hand(wrap):
    x, y = jnp.array([0.0, 0.0, 1.0, 3.0]), jnp.array([3.0, 4.0, 0.0, 5.0])
    # symmetric half: |(0,0) - (3,4)| = 5 ; asymmetric half: max relu((1,3) - (0,5)) = 1
    assert float(wrap(mrn_distance)(x, y)) == pytest.approx(6.0)
    assert float(wrap(mrn_distance)(y, x)) == pytest.approx(7.0)  # 5 + max relu((-1, 2))
    assert float(wrap(mrn_distance)(x, x)) == pytest.approx(1e-6, abs=1e-6)  # sqrt(1e-12) floor


@pytest.mark.parametrize('wrap', JIT)
def test_qrl_value_and_dual_losses_by_hand(wrap):
    d_neg, d_pos, lam, eps = jnp.array([0.0, 500.0]), jnp.array([0.5, 2.0, 3.0]), 2.0, 0.05
    value, dual, neg, pos = wrap(qrl_value_and_dual_losses)(d_neg, d_pos, lam, eps)
    softplus = lambda z: np.log1p(np.exp(z))
    expected_neg = (100 * softplus(5.0) + 100 * softplus(0.0)) / 2  # 5 - 0/100 and 5 - 500/100
    expected_pos = (0.0 + 1.0 + 4.0) / 3  # relu(d - 1)^2 = 0, 1, 4
    assert float(neg) == pytest.approx(expected_neg, rel=1e-6)
    assert float(pos) == pytest.approx(expected_pos, rel=1e-6)
    assert float(value) == pytest.approx(expected_neg + 2.0 * expected_pos, rel=1e-6)
    assert float(dual) == pytest.approx(2.0 * (0.05 - expected_pos), rel=1e-6)
    # Gradients: lam only through the dual term (eps - pos); d_pos only through sg(lam) * pos.
    total = lambda dp, l: sum(qrl_value_and_dual_losses(d_neg, dp, l, eps)[:2])
    g_dpos, g_lam = wrap(jax.grad(total, argnums=(0, 1)))(d_pos, lam)
    assert float(g_lam) == pytest.approx(0.05 - expected_pos, rel=1e-6)
    np.testing.assert_allclose(g_dpos, [0.0, 2.0 * 2 * 1.0 / 3, 2.0 * 2 * 2.0 / 3], rtol=1e-6)


def test_qrl_agent_dual_gradient_and_losses(toy_dataset):
    agent, _, batch = trained('qrl', toy_dataset)
    params = agent.network.params
    loss, info = agent.value_loss(batch, params)
    value = agent.network.select('value')
    d_neg = np.asarray(value(batch['observations'], batch['value_goals']))
    d_pos = np.asarray(value(batch['observations'], batch['next_observations']))
    lam = float(np.exp(params['modules_lam']['log_value']))
    neg = np.mean(100 * np.log1p(np.exp(5 - d_neg / 100)))
    pos = np.mean(np.maximum(d_pos - 1, 0) ** 2)
    assert float(info['neg_loss']) == pytest.approx(neg, rel=1e-5)
    assert float(info['pos_loss']) == pytest.approx(pos, rel=1e-4, abs=1e-7)
    assert float(loss) == pytest.approx(neg + lam * pos + lam * (0.05 - pos), rel=1e-5)
    # d loss / d log(lam) = lam * (eps - pos): the value term sees lam only through a stop-gradient.
    with_log_lam = lambda log_lam: {**params, 'modules_lam': {'log_value': log_lam}}
    grad = jax.jit(jax.grad(lambda log_lam: agent.value_loss(batch, with_log_lam(log_lam))[0]))
    assert float(grad(params['modules_lam']['log_value'])) == pytest.approx(lam * (0.05 - pos), rel=1e-4)
    # Value goals are random states, and the value keys never use the reward convention.
    assert agent.config['value_p_randomgoal'] == 1.0


def test_qrl_ddpgbc_actor_and_dynamics_by_hand(toy_dataset):
    agent, _, batch = trained('qrl', toy_dataset)
    obs, goals, actions = batch['observations'], batch['actor_goals'], batch['actions']
    value, dynamics = agent.network.select('value'), agent.network.select('dynamics')
    mean = np.asarray(agent.network.select('actor')(obs, goals).loc)
    _, phi_s, phi_g = value(obs, goals, info=True)
    q = -np.asarray(value(dynamics(phi_s, np.clip(mean, -1, 1)), phi_g, is_phi=True))
    log_prob = gaussian_log_prob_std1(actions, mean)
    expected = -q.mean() / (np.abs(q).mean() + 1e-6) - agent.config['alpha'] * log_prob.mean()
    loss, _ = agent.actor_loss(batch, agent.network.params)
    assert float(loss) == pytest.approx(expected, rel=1e-5)
    # Dynamics: symmetrised quasimetric between phi(s') and phi(s) + f([phi(s); a]).
    _, phi_s, phi_next = value(obs, batch['next_observations'], info=True)
    pred = dynamics(phi_s, actions)
    sym = (np.asarray(value(phi_next, pred, is_phi=True)) + np.asarray(value(pred, phi_next, is_phi=True))) / 2
    assert float(agent.dynamics_loss(batch, agent.network.params)[0]) == pytest.approx(sym.mean(), rel=1e-5)


# --- CRL: contrastive logits and BCE, by hand -----------------------------------------------------


@pytest.mark.parametrize('wrap', JIT)
def test_contrastive_logits_and_bce_by_hand(wrap):
    phi = jnp.array([[1.0, 0.0], [0.0, 2.0]])
    psi = jnp.array([[1.0, 1.0], [0.0, -1.0]])
    logits = wrap(contrastive_logits)(phi, psi)
    r2 = np.sqrt(2.0)
    np.testing.assert_allclose(logits, [[1 / r2, 0.0], [2 / r2, -2 / r2]], rtol=1e-6)
    softplus = lambda z: np.log1p(np.exp(z))
    # label 1 on the diagonal: -log sigmoid(l) = softplus(-l); label 0 elsewhere: softplus(l)
    expected = (softplus(-1 / r2) + softplus(0.0) + softplus(2 / r2) + softplus(2 / r2)) / 4
    assert float(wrap(contrastive_bce_loss)(logits)) == pytest.approx(expected, rel=1e-6)
    # Leading (ensemble) axes are averaged too.
    both = jnp.stack([logits, jnp.zeros((2, 2))])
    assert float(wrap(contrastive_bce_loss)(both)) == pytest.approx((expected + np.log(2.0)) / 2, rel=1e-6)
    # The elementwise BCE is stable for large logits.
    big = binary_cross_entropy_with_logits(jnp.array([100.0, -100.0]), jnp.array([0.0, 1.0]))
    np.testing.assert_allclose(big, [100.0, 100.0], rtol=1e-6)


def test_crl_agent_critic_and_actor_by_hand(toy_dataset):
    agent, _, batch = trained('crl', toy_dataset)
    obs, actions = batch['observations'], batch['actions']
    _, phi, psi = agent.network.select('critic')(obs, batch['value_goals'], actions=actions, info=True)
    phi, psi = np.asarray(phi), np.asarray(psi)
    assert phi.shape == (2, BATCH, 16)  # both ensemble members
    logits = np.einsum('eik,ejk->eij', phi, psi) / np.sqrt(16)
    labels = np.eye(BATCH)
    bce = -(labels * np.log(1 / (1 + np.exp(-logits))) + (1 - labels) * np.log(1 / (1 + np.exp(logits))))
    loss, info = agent.critic_loss(batch, agent.network.params)
    assert float(loss) == pytest.approx(bce.mean(), rel=1e-5)
    assert float(info['logits_pos']) == pytest.approx(np.mean(np.diagonal(logits, axis1=1, axis2=2)), rel=1e-4,
                                                      abs=1e-6)
    # DDPG+BC on the raw logits (min over members) at the clipped mean action.
    goals = batch['actor_goals']
    mean = np.asarray(agent.network.select('actor')(obs, goals).loc)
    q = np.min(np.asarray(agent.network.select('critic')(obs, goals, actions=np.clip(mean, -1, 1))), axis=0)
    expected = -q.mean() / (np.abs(q).mean() + 1e-6) - agent.config['alpha'] * gaussian_log_prob_std1(actions,
                                                                                                      mean).mean()
    assert float(agent.actor_loss(batch, agent.network.params)[0]) == pytest.approx(expected, rel=1e-5)


# --- GCIQL: Q and V losses, DDPG+BC and AWR, by hand --------------------------------------------


def test_gciql_value_and_critic_losses_by_hand(toy_dataset):
    agent, _, batch = trained('gciql', toy_dataset)
    obs, goals, actions = batch['observations'], batch['value_goals'], batch['actions']
    critic, target_critic = agent.network.select('critic'), agent.network.select('target_critic')
    value = agent.network.select('value')
    tq = np.min(np.asarray(target_critic(obs, goals, actions)), axis=0)
    u = tq - np.asarray(value(obs, goals))
    expected_v = np.mean(np.where(u >= 0, 0.9, 0.1) * u**2)
    assert float(agent.value_loss(batch, agent.network.params)[0]) == pytest.approx(expected_v, rel=1e-5)
    # The value regresses towards the *target* critic: the online critic gives another number.
    oq = np.min(np.asarray(critic(obs, goals, actions)), axis=0)
    assert not np.allclose(tq, oq)
    # Critic: both members towards r + gamma * m * V(s', g) (online V), summed over members.
    y = batch['rewards'] + 0.99 * batch['masks'] * np.asarray(value(batch['next_observations'], goals))
    q1, q2 = np.asarray(critic(obs, goals, actions))
    expected_q = np.mean((q1 - y) ** 2 + (q2 - y) ** 2)
    assert float(agent.critic_loss(batch, agent.network.params)[0]) == pytest.approx(expected_q, rel=1e-5)


def test_gciql_ddpgbc_actor_by_hand(toy_dataset):
    agent, _, batch = trained('gciql', toy_dataset)
    obs, goals, actions = batch['observations'], batch['actor_goals'], batch['actions']
    mean = np.asarray(agent.network.select('actor')(obs, goals).loc)
    q = np.min(np.asarray(agent.network.select('critic')(obs, goals, np.clip(mean, -1, 1))), axis=0)
    log_prob = gaussian_log_prob_std1(actions, mean)
    q_term = -q.mean() / (np.abs(q).mean() + 1e-6)
    bc_term = -0.3 * log_prob.mean()  # alpha weighs the BC term, not the Q term
    loss, info = agent.actor_loss(batch, agent.network.params)
    assert float(info['q_loss']) == pytest.approx(q_term, rel=1e-5)
    assert float(info['bc_loss']) == pytest.approx(bc_term, rel=1e-5)
    assert float(loss) == pytest.approx(q_term + bc_term, rel=1e-5)


def test_gciql_awr_actor_by_hand(toy_dataset):
    agent, _, batch = trained('gciql', toy_dataset)
    agent = with_config(agent, actor_loss='awr', alpha=50.0)
    obs, goals, actions = batch['observations'], batch['actor_goals'], batch['actions']
    q = np.min(np.asarray(agent.network.select('critic')(obs, goals, actions)), axis=0)
    adv = q - np.asarray(agent.network.select('value')(obs, goals))
    weights = np.minimum(np.exp(50.0 * adv), 100.0)
    mean = np.asarray(agent.network.select('actor')(obs, goals).loc)
    expected = -np.mean(weights * gaussian_log_prob_std1(actions, mean))
    assert float(agent.actor_loss(batch, agent.network.params)[0]) == pytest.approx(expected, rel=1e-5)


# --- GCIVL: expectile weights from the target, AWR weights capped at 100 ------------------------


def test_gcivl_value_loss_uses_target_weights(toy_dataset):
    agent, _, batch = trained('gcivl', toy_dataset)
    obs, next_obs, goals = batch['observations'], batch['next_observations'], batch['value_goals']
    value, target = agent.network.select('value'), agent.network.select('target_value')
    nv1_t, nv2_t = np.asarray(target(next_obs, goals))
    v1_t, v2_t = np.asarray(target(obs, goals))
    v1, v2 = np.asarray(value(obs, goals))
    r, m = batch['rewards'], batch['masks']
    adv = r + 0.99 * m * np.minimum(nv1_t, nv2_t) - (v1_t + v2_t) / 2
    w = np.where(adv >= 0, 0.9, 0.1)
    expected = np.mean(w * (r + 0.99 * m * nv1_t - v1) ** 2) + np.mean(w * (r + 0.99 * m * nv2_t - v2) ** 2)
    assert float(agent.value_loss(batch, agent.network.params)[0]) == pytest.approx(expected, rel=1e-5)


def test_gcivl_awr_weights_capped_at_100(toy_dataset):
    agent, _, batch = trained('gcivl', toy_dataset)
    agent = with_config(agent, alpha=1e4)  # large enough that some weights hit the cap
    obs, goals, actions = batch['observations'], batch['actor_goals'], batch['actions']
    v = lambda s: np.mean(np.asarray(agent.network.select('value')(s, goals)), axis=0)
    adv = v(batch['next_observations']) - v(obs)  # no reward term
    with np.errstate(over='ignore'):
        weights = np.minimum(np.exp(1e4 * adv), 100.0)
    assert np.any(weights == 100.0) and np.all(weights <= 100.0)
    mean = np.asarray(agent.network.select('actor')(obs, goals).loc)
    expected = -np.mean(weights * gaussian_log_prob_std1(actions, mean))
    assert float(agent.actor_loss(batch, agent.network.params)[0]) == pytest.approx(expected, rel=1e-5)
    # (XLA flushes float32 subnormals to zero; numpy keeps them: below the smallest normal number both are 0)
    np.testing.assert_allclose(awr_weights(jnp.asarray(adv, jnp.float32), 1e4), weights, rtol=1e-5,
                               atol=np.finfo(np.float32).tiny)


def test_target_update_uses_pre_step_online_params(toy_dataset):
    agent, _, batch = trained('gciql', toy_dataset)
    new_agent, _ = agent.update(batch)
    old, new = agent.network.params, new_agent.network.params
    leaf = lambda p, name: np.asarray(jax.tree_util.tree_leaves(p[name])[0])
    expected = 0.005 * leaf(old, 'modules_critic') + 0.995 * leaf(old, 'modules_target_critic')
    np.testing.assert_allclose(leaf(new, 'modules_target_critic'), expected, rtol=1e-6, atol=1e-7)
    assert not np.allclose(leaf(new, 'modules_critic'), leaf(old, 'modules_critic'))


# --- variants ---------------------------------------------------------------------------------


@pytest.mark.parametrize('name, overrides, parts', [
    ('crl', dict(actor_loss='awr'), ('critic', 'value', 'actor')),
    ('qrl', dict(actor_loss='awr', quasimetric_type='mrn'), ('value', 'actor')),
])
def test_awr_variants(name, overrides, parts, toy_dataset):
    """The awr variants build the modules they need (CRL: a separate V; QRL: no dynamics) and give finite losses."""
    config = small_config(name, **overrides)
    batch = sample(toy_dataset, config, 0)
    agent = REGISTRY[name].create(0, batch['observations'][:1], batch['actions'][:1], config)
    modules = {k.replace('modules_', '', 1) for k in agent.network.params}
    assert modules == set(parts) | ({'lam'} if name == 'qrl' else set())
    for part in parts:
        loss, info = getattr(agent, f'{part}_loss')(batch, agent.network.params)
        assert np.isfinite(float(loss)), part
    assert 'adv' in info


# --- scripts/hyperparameters.sh ---------------------------------------------------------------


def run_script(*args, **env):
    out = subprocess.run(['bash', os.path.join(REPO, 'scripts', 'hyperparameters.sh'), *args], check=True,
                         capture_output=True, text=True, env={**os.environ, 'DRY_RUN': '1', **env})
    return out.stdout.strip().splitlines()


@pytest.mark.e2e
def test_hyperparameters_script_dry_run():
    lines = run_script('0 1')
    assert len(lines) == 2 * 8 * 7  # seeds x tasks x agents
    assert all(line.startswith('python main.py ') and '--eval_episodes=50' in line for line in lines)
    assert sum('--seed=1' in line for line in lines) == 56
    assert not any('--preset' in line for line in lines)

    def cell(env, agent, seed=0):
        (line,) = [l for l in lines if f'--env_name={env} ' in l and f'--agent=agents/{agent}.py ' in l
                   and l.endswith(f'--seed={seed}')]
        return line.split()

    assert not any(a.startswith('--agent.') for a in cell('antmaze-giant-navigate-v0', 'gcbc'))  # GCBC: none
    giant = cell('antmaze-giant-navigate-v0', 'gciql')
    assert '--agent.alpha=0.3' in giant and '--agent.discount=0.995' in giant
    assert '--agent.alpha=0.0003' in cell('pointmaze-teleport-navigate-v0', 'qrl')
    assert '--agent.discount=0.995' not in cell('antmaze-large-navigate-v0', 'crl')
    hum = cell('humanoidmaze-medium-navigate-v0', 'hiql', seed=1)
    assert {'--agent.subgoal_steps=100', '--agent.discount=0.995', '--agent.high_alpha=3.0'} <= set(hum)
    dream = cell('humanoidmaze-giant-navigate-v0', 'dream_hiql')
    assert '--suboptimal_dataset_name=humanoidmaze-giant-navigate_noise2-v0' in dream
    assert '--agent.subgoal_steps=100' in dream
    assert ('--suboptimal_dataset_name=pointmaze-teleport-navigate_noise30-v0'
            in cell('pointmaze-teleport-navigate-v0', 'dream_hiql'))
    # Seeds from the environment, and the CPU scale.
    cpu = run_script(SEEDS='3', SCALE='cpu')
    assert len(cpu) == 56 and all(l.endswith('--seed=3 --preset=cpu') for l in cpu)
