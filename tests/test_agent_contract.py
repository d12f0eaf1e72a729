"""HIQL's and DreamHIQL's contract with the rest of the project: every default as OGBench's and the spec's, the
parameter tree each config builds, the names of the logged metrics (the results layer reads them by name), the
value loss against Eq. 1 written out in numpy, and acting (the subgoal the high level proposes, the action the
low level takes on it). Each check compares against numbers written here, not against the agent's own code."""

import flax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents import dream_hiql, hiql
from tests.test_hiql import apart, hand_batch, np_distribution, np_phi

HIQL_DEFAULTS = dict(
    agent_name='hiql', lr=3e-4, batch_size=1024, actor_hidden_dims=(512, 512, 512),
    value_hidden_dims=(512, 512, 512), layer_norm=True, discount=0.99, tau=0.005, expectile=0.7, low_alpha=3.0,
    high_alpha=3.0, subgoal_steps=25, rep_dim=10, low_actor_rep_grad=False, const_std=True, discrete=False,
    encoder=None, dataset_class='HGCDataset', value_p_curgoal=0.2, value_p_trajgoal=0.5, value_p_randomgoal=0.3,
    value_geom_sample=True, actor_p_curgoal=0.0, actor_p_trajgoal=1.0, actor_p_randomgoal=0.0,
    actor_geom_sample=False, gc_negative=True, p_aug=0.0, frame_stack=None)
# method.md: A_minus 0, A_plus 0.5, R's network like the others, warm-up of one pass over D_high (filled in from
# the data), D_low batches of the D_high size, and the mechanism switches at the paper's method.
DREAM_DEFAULTS = dict(
    HIQL_DEFAULTS, agent_name='dream_hiql', decoupled_datasets=True, a_minus=0.0, a_plus=0.5,
    novelty_hidden_dims=(512, 512, 512), warmup_steps=None, suboptimal_batch_size=None, mix='value',
    novelty='learned', novelty_constant=0.5, novelty_input='state', low_actor_data='high')


@pytest.mark.parametrize('module,expected', [(hiql, HIQL_DEFAULTS), (dream_hiql, DREAM_DEFAULTS)],
                         ids=['hiql', 'dream_hiql'])
def test_every_default_is_ogbenchs_and_the_specs(module, expected):
    config = module.get_config().to_dict()
    assert set(config) == set(expected)
    for key, value in expected.items():
        got = tuple(config[key]) if isinstance(value, tuple) else config[key]
        assert got == value and type(got) is type(value), (key, got, value)


# --- the parameter tree -----------------------------------------------------------------------------------


def tiny_agent(cls=dream_hiql.DreamHIQLAgent, obs_dim=4, act_dim=2, seed=0, lead=(1,), **overrides):
    """An agent with tiny networks, built from zero examples of shape ``(*lead, obs_dim)`` and
    ``(*lead, act_dim)`` (main.py passes a batch of one); ``overrides`` set config entries."""
    config = (dream_hiql if cls is dream_hiql.DreamHIQLAgent else hiql).get_config()
    config.actor_hidden_dims, config.value_hidden_dims, config.rep_dim = (8,), (6,), 3
    if cls is dream_hiql.DreamHIQLAgent:
        config.novelty_hidden_dims, config.warmup_steps = (5,), 0
    for key, value in overrides.items():
        config[key] = value
    return cls.create(seed, np.zeros((*lead, obs_dim), np.float32), np.zeros((*lead, act_dim), np.float32), config)


def dense(n_in, n_out, ensemble=()):
    return {'kernel': (*ensemble, n_in, n_out), 'bias': (*ensemble, n_out)}


def layer_norm(n, ensemble=()):
    return {'scale': (*ensemble, n), 'bias': (*ensemble, n)}


def phi_tree(obs_dim):
    """phi: [s; g] (2 obs_dim) -> 6 -> LayerNorm -> rep_dim 3, then the length normalisation (no parameters)."""
    return {'layers_0': {'Dense_0': dense(2 * obs_dim, 6), 'LayerNorm_0': layer_norm(6), 'Dense_1': dense(6, 3)}}


def value_tree(obs_dim):
    """Two members, each on [s; phi] (obs_dim + 3) -> 6 -> LayerNorm -> 1."""
    two = (2,)
    return {'value_net': {'Dense_0': dense(obs_dim + 3, 6, two), 'LayerNorm_0': layer_norm(6, two),
                          'Dense_1': dense(6, 1, two)}}


def actor_tree(n_in, n_out):
    """One hidden layer of 8, no LayerNorm, a mean head; a constant std has no parameters."""
    return {'actor_net': {'Dense_0': dense(n_in, 8)}, 'mean_net': dense(8, n_out)}


def hiql_tree(obs_dim, act_dim):
    return {'modules_goal_rep': phi_tree(obs_dim), 'modules_value': value_tree(obs_dim),
            'modules_target_value': value_tree(obs_dim), 'modules_low_actor': actor_tree(obs_dim + 3, act_dim),
            'modules_high_actor': actor_tree(2 * obs_dim, 3)}


def shapes(params):
    return jax.tree_util.tree_map(np.shape, flax.core.unfreeze(params))


def test_hiql_builds_ogbenchs_tree_with_the_targets_as_copies():
    agent = tiny_agent(hiql.HIQLAgent, obs_dim=4, act_dim=2)
    params = agent.network.params
    assert shapes(params) == hiql_tree(4, 2)
    assert jax.tree_util.tree_all(jax.tree_util.tree_map(np.array_equal, params['modules_target_value'],
                                                         params['modules_value']))
    assert agent.target_updates() == ('value',)
    # a learned std adds one log-std per output to each actor
    learned = tiny_agent(hiql.HIQLAgent, obs_dim=4, act_dim=2, const_std=False).network.params
    assert learned['modules_low_actor']['log_stds'].shape == (2,)
    assert learned['modules_high_actor']['log_stds'].shape == (3,)


@pytest.mark.parametrize('novelty_input,r_inputs', [('state', 5), ('xy', 2)])
def test_dreamhiql_adds_the_explore_value_and_r_to_hiqls_tree(novelty_input, r_inputs):
    agent = tiny_agent(obs_dim=5, act_dim=3, novelty_input=novelty_input)
    params = agent.network.params
    expected = dict(hiql_tree(5, 3), modules_explore_goal_rep=phi_tree(5), modules_explore_value=value_tree(5),
                    modules_target_explore_value=value_tree(5),
                    modules_novelty={'MLP_0': {'Dense_0': dense(r_inputs, 5), 'LayerNorm_0': layer_norm(5),
                                               'Dense_1': dense(5, 1)}})
    assert shapes(params) == expected
    for online in ('value', 'explore_value'):
        assert jax.tree_util.tree_all(jax.tree_util.tree_map(np.array_equal, params[f'modules_target_{online}'],
                                                             params[f'modules_{online}']))
    # the two values start apart: each module has its own initialisation
    assert not np.array_equal(params['modules_goal_rep']['layers_0']['Dense_0']['kernel'],
                              params['modules_explore_goal_rep']['layers_0']['Dense_0']['kernel'])
    assert agent.target_updates() == ('value', 'explore_value')


# --- the logged metrics: names the results layer reads ------------------------------------------------------


HIQL_METRICS = {'grad/max', 'grad/min', 'grad/norm', 'value/advantage_mean', 'value/v_max', 'value/v_mean',
                'value/v_min', 'value/value_loss', *(f'{level}_actor/{k}' for level in ('low', 'high')
                                                     for k in ('actor_loss', 'adv', 'bc_log_prob', 'mse', 'std'))}
DREAM_METRICS = HIQL_METRICS | {
    'explore_value/advantage_mean', 'explore_value/v_max', 'explore_value/v_mean', 'explore_value/v_min',
    'explore_value/value_loss', 'novelty/loss', 'novelty/r_high', 'novelty/r_low', 'low_actor/adv_corr',
    'low_actor/adv_exploit', 'low_actor/adv_mix', 'low_actor/cross_var_share', 'low_actor/explore_share',
    'low_actor/in_warmup', 'low_actor/r_mean', 'low_actor/sign_flip', 'low_actor/v_exploit_mean',
    'low_actor/v_explore_mean'}


def value_batch(seed, batch_size=16, obs_dim=4):
    """The keys a value loss reads, at random; rewards in {-1, 0} with masks 1 - success, as the samplers give."""
    rng = np.random.default_rng(seed)
    draw = lambda *shape: rng.normal(size=shape).astype(np.float32)  # noqa: E731
    success = rng.random(batch_size) < 0.3
    return dict(observations=draw(batch_size, obs_dim), next_observations=draw(batch_size, obs_dim),
                value_goals=draw(batch_size, obs_dim), rewards=success.astype(np.float32) - 1.0,
                masks=1.0 - success.astype(np.float32))


def update_batch(seed, obs_dim=4, act_dim=2, suboptimal=True):
    """Every key an update reads, at random; with a D_low half under ``suboptimal`` (DreamHIQL's batch)."""
    batch = dict(hand_batch(seed, obs_dim=obs_dim, act_dim=act_dim), **value_batch(seed + 100, obs_dim=obs_dim))
    if suboptimal:
        batch['suboptimal'] = dict(hand_batch(seed + 1, obs_dim=obs_dim, act_dim=act_dim),
                                   **value_batch(seed + 101, obs_dim=obs_dim))
    return batch


@pytest.mark.parametrize('cls,expected', [(hiql.HIQLAgent, HIQL_METRICS),
                                          (dream_hiql.DreamHIQLAgent, DREAM_METRICS)], ids=['hiql', 'dream_hiql'])
def test_an_update_logs_exactly_the_documented_metrics(cls, expected):
    agent = tiny_agent(cls)
    _, info = agent.update(update_batch(0, suboptimal=cls is dream_hiql.DreamHIQLAgent))
    assert set(info) == expected


def test_dreamhiql_logs_r_on_each_dataset_and_the_novelty_loss():
    agent = tiny_agent()
    batch = update_batch(0)
    r_high = np.asarray(agent.novelty(batch['observations']), np.float64)
    r_low = np.asarray(agent.novelty(batch['suboptimal']['observations']), np.float64)
    _, info = agent.update(batch)
    assert float(info['novelty/r_high']) == pytest.approx(r_high.mean(), rel=1e-5)
    assert float(info['novelty/r_low']) == pytest.approx(r_low.mean(), rel=1e-5)
    assert float(info['novelty/loss']) == pytest.approx(np.mean(r_high ** 2) + np.mean((r_low - 0.5) ** 2), rel=1e-5)


# --- Eq. 1 in numpy, for V_exploit and V_explore ------------------------------------------------------------


def np_members(agent, module, phi_module, s, g):
    """Both members of MLP([s; phi(s, g)]) as float64, (2, B)."""
    rep = agent.network.select(phi_module)(jnp.concatenate([jnp.asarray(s), jnp.asarray(g)], axis=-1))
    return np.asarray(agent.network.select(module)(s, rep), np.float64)


def np_value_loss(agent, batch, prefix, expectile=0.7, discount=0.99):
    """Eq. 1 as OGBench computes it: the expectile weight |tau - 1(adv < 0)| from the target advantage
    r + gamma m min_k V_t,k(s', g) - mean_k V_t,k(s, g); each online member regresses r + gamma m V_t,k(s', g)."""
    phi, s, s1, g = f'{prefix}goal_rep', batch['observations'], batch['next_observations'], batch['value_goals']
    next_t = np_members(agent, f'target_{prefix}value', phi, s1, g)
    now_t = np_members(agent, f'target_{prefix}value', phi, s, g)
    online = np_members(agent, f'{prefix}value', phi, s, g)
    r, m = np.asarray(batch['rewards'], np.float64), np.asarray(batch['masks'], np.float64)
    adv = r + discount * m * next_t.min(axis=0) - now_t.mean(axis=0)
    weight = np.abs(expectile - (adv < 0))
    loss = sum(np.mean(weight * (r + discount * m * next_t[k] - online[k]) ** 2) for k in range(2))
    return loss, adv, online.mean(axis=0)


@pytest.mark.parametrize('prefix', ['', 'explore_'])
def test_the_value_loss_is_eq_1_by_hand(prefix):
    agent = apart(tiny_agent(), 'modules_target_value', 'modules_target_explore_value')
    batch = value_batch(3)
    loss, info = agent.value_loss(batch, agent.network.params, prefix=prefix)
    expected, adv, v = np_value_loss(agent, batch, prefix)
    assert (adv < 0).any() and (adv > 0).any()  # both expectile weights are used
    assert float(loss) == pytest.approx(expected, rel=1e-5)
    assert float(info['value_loss']) == pytest.approx(expected, rel=1e-5)
    assert float(info['advantage_mean']) == pytest.approx(adv.mean(), rel=1e-4, abs=1e-6)
    for key, stat in (('v_mean', v.mean()), ('v_max', v.max()), ('v_min', v.min())):
        assert float(info[key]) == pytest.approx(stat, rel=1e-5, abs=1e-6), key
    # the other value's networks give another loss, so reading the wrong value would show
    other = np_value_loss(agent, batch, 'explore_' if prefix == '' else '')[0]
    assert abs(other - expected) > 1e-3 * expected


# --- acting --------------------------------------------------------------------------------------------------


def test_acting_follows_the_renormalised_high_level_mean_at_temperature_zero():
    """sample_actions(temperature=0): z = mu_h(s, g) / |mu_h| * sqrt(rep_dim), a = clip(mu_l(s, z), -1, 1)."""
    agent = tiny_agent(hiql.HIQLAgent, obs_dim=4, act_dim=2)
    rng = np.random.default_rng(5)
    s, g = (rng.normal(size=(6, 4)).astype(np.float32) for _ in range(2))
    mean_h, _ = np_distribution(agent, 'high_actor', s, g)
    z = mean_h / np.linalg.norm(mean_h, axis=-1, keepdims=True) * np.sqrt(3)
    mean_l, _ = np_distribution(agent, 'low_actor', s, z.astype(np.float32))
    actions = agent.sample_actions(s, g, seed=jax.random.PRNGKey(0), temperature=0.0)
    np.testing.assert_allclose(np.asarray(actions), np.clip(mean_l, -1, 1), rtol=1e-5, atol=1e-6)
    # the subgoal the videos draw: the candidate w whose phi(s, w) is nearest that z
    candidates = rng.normal(size=(9, 4)).astype(np.float32)
    picked = agent.pick_subgoals(s, g, candidates, seed=jax.random.PRNGKey(0), temperature=0.0)
    reps = np.stack([np.asarray(np_phi(agent, np.repeat(s[i:i + 1], 9, 0), candidates)) for i in range(6)])
    np.testing.assert_array_equal(np.asarray(picked), np.argmax(np.einsum('bd,bcd->bc', z, reps), axis=-1))


# --- Eq. 15 with both targets away from 0 -------------------------------------------------------------------


def test_eq_15_with_a_nonzero_a_minus_by_hand():
    """(R - A_minus)^2 on D_high plus (R - A_plus)^2 on D_low with A_minus = 0.1, A_plus = 0.6:
    mean(0.1^2, 0.3^2) + mean(0.5^2, 0.3^2) = 0.05 + 0.17 (A_minus = 0 elsewhere would hide a sign slip)."""
    r_high, r_low = jnp.array([0.2, 0.4]), jnp.array([0.1, 0.9])
    assert float(dream_hiql.novelty_loss(r_high, r_low, 0.1, 0.6)) == pytest.approx(0.22, rel=1e-6)
    agent = tiny_agent(a_minus=0.1, a_plus=0.6)
    batch = update_batch(2)
    high = np.asarray(agent.novelty(batch['observations']), np.float64)
    low = np.asarray(agent.novelty(batch['suboptimal']['observations']), np.float64)
    loss, _ = agent.novelty_loss(batch, agent.network.params)
    assert float(loss) == pytest.approx(np.mean((high - 0.1) ** 2) + np.mean((low - 0.6) ** 2), rel=1e-5)
