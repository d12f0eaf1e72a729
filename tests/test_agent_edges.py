"""Checks of HIQL and DreamHIQL the other tests lacked until the mutation survey (docs/mutation.md) showed it:
what the low actor receives, from the agent's own batch with a learned R; leading batch shapes other than
(B, obs_dim); construction from examples of any leading shape and from a PRNG key."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.dream_hiql import DreamHIQLAgent
from agents.hiql import HIQLAgent
from tests.test_agent_contract import tiny_agent


@pytest.mark.parametrize('novelty', ['learned', 'constant'])
def test_r_is_one_number_per_state_for_any_leading_shape(novelty):
    agent = tiny_agent(novelty=novelty, novelty_constant=0.25)
    states = jnp.asarray(np.random.default_rng(0).normal(size=(2, 3, 4)), jnp.float32)
    r = agent.mixing_weight(states)
    assert r.shape == (2, 3) and r.dtype == jnp.float32
    np.testing.assert_array_equal(r.reshape(6), agent.mixing_weight(states.reshape(6, 4)))
    if novelty == 'constant':
        np.testing.assert_array_equal(r, np.full((2, 3), 0.25, np.float32))


@pytest.mark.parametrize('mix', ['value', 'advantage'])
def test_the_received_advantage_metrics_of_an_agent_by_hand(mix):
    """With a learned R: adv_corr, sign_flip and cross_var_share of A_mix against A_exploit, the cross term
    (R(s_{t+1}) - R(s_t)) (V_explore - V_exploit)(s_{t+1}) of Eq. 18 under mix='value' and none under 'advantage'."""
    from tests.test_agent_contract import update_batch
    from tests.test_dream_hiql import closed_form_terms, eq_16_18, mix_advantage
    agent = tiny_agent(mix=mix)
    batch = update_batch(8)
    e, e1, x, x1, r, r1 = closed_form_terms(agent, batch)
    if mix == 'value':
        adv, cross = eq_16_18(e, e1, x, x1, r, r1), (r1 - r) * (x1 - e1)
    else:
        adv, cross = mix_advantage(e, e1, x, x1, r), np.zeros_like(r)
    exploit = e1 - e
    _, info = agent.low_actor_advantage(batch)
    assert float(info['adv_corr']) == pytest.approx(np.corrcoef(adv, exploit)[0, 1], rel=1e-4)
    assert float(info['sign_flip']) == pytest.approx(np.mean(np.sign(adv) != np.sign(exploit)))
    assert float(info['cross_var_share']) == pytest.approx(np.var(cross) / np.var(adv), rel=1e-4, abs=1e-7)
    if mix == 'value':
        assert np.var(cross) > 1e-3 * np.var(adv)  # the cross term is there to be measured


def test_a_constant_received_advantage_keeps_every_share_finite_and_non_negative():
    """A constant A_mix whose cross term still varies (the other terms cancel it): the epsilons keep the
    correlation at 0 and the cross term's share of the variance finite and positive."""
    from agents.dream_hiql import received_advantage_stats
    cross = jnp.asarray([0.1, -0.1, 0.2, 0.0], jnp.float32)
    stats = received_advantage_stats(jnp.full(4, 0.5), jnp.asarray([1.0, -1.0, 0.5, 0.0]), cross)
    assert float(stats['adv_corr']) == 0.0
    share = float(stats['cross_var_share'])
    assert np.isfinite(share) and share == pytest.approx(float(jnp.var(cross)) / 1e-12, rel=1e-3)


def test_the_value_calls_default_to_v_exploits_online_networks():
    """goal_rep, value and mean_value without a prefix are HIQL's own (V_exploit's) networks, online unless
    target=True: what agent_maps and OGBench-style callers read."""
    from tests.test_agent_contract import apart, np_members
    agent = apart(tiny_agent(), 'modules_target_value')
    rng = np.random.default_rng(9)
    s, g = (rng.normal(size=(5, 4)).astype(np.float32) for _ in range(2))
    np.testing.assert_allclose(np.asarray(agent.value(s, g)), np_members(agent, 'value', 'goal_rep', s, g), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(agent.value(s, g, target=True)),
                               np_members(agent, 'target_value', 'goal_rep', s, g), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(agent.mean_value(s, g)),
                               np_members(agent, 'value', 'goal_rep', s, g).mean(axis=0), rtol=1e-6)
    phi = agent.network.select('goal_rep')(jnp.concatenate([s, g], axis=-1))
    np.testing.assert_array_equal(np.asarray(agent.goal_rep(s, g)), np.asarray(phi))


def modules_with_layer_norm(agent):
    return {name for name, tree in agent.network.params.items()
            if any('LayerNorm' in jax.tree_util.keystr(path) for path, _ in jax.tree_util.tree_flatten_with_path(tree)[0])}


def test_layer_norm_off_reaches_every_value_side_network():
    """layer_norm=False: phi, both values (online and target) and R without LayerNorm; the actors never had it."""
    assert modules_with_layer_norm(tiny_agent(layer_norm=False)) == set()
    default = tiny_agent()
    assert modules_with_layer_norm(default) == set(default.network.params) - {'modules_low_actor', 'modules_high_actor'}


def test_an_unfilled_warm_up_is_refused_naming_the_fix():
    from agents.dream_hiql import get_config
    config = get_config()
    config.actor_hidden_dims = config.value_hidden_dims = config.novelty_hidden_dims = (4,)
    message = ('warmup_steps is unset: main.py fills it from the dataset size (one pass over D_high, '
               'DreamHIQLAgent.complete_config); pass --agent.warmup_steps=N when building the agent by hand.')
    with pytest.raises(ValueError) as error:
        DreamHIQLAgent.create(0, np.zeros((1, 2), np.float32), np.zeros((1, 2), np.float32), config)
    assert str(error.value) == message


@pytest.mark.parametrize('agent_name', ['hiql', 'dream_hiql'])
def test_the_unset_entries_are_typed_so_the_command_line_parses_them(agent_name):
    """Entries that default to None are ml_collections placeholders of their type: ``--agent.warmup_steps=5``
    parses as an int, where a bare None field could not say which type its flag has."""
    import importlib
    config = importlib.import_module(f'agents.{agent_name}').get_config()
    typed = dict(encoder=str, frame_stack=int)
    if agent_name == 'dream_hiql':
        typed.update(warmup_steps=int, suboptimal_batch_size=int)
    for key, kind in typed.items():
        assert config[key] is None and config.get_type(key) is kind, key


def assert_same_params(a, b):
    jax.tree_util.tree_map(np.testing.assert_array_equal, a.network.params, b.network.params)


@pytest.mark.parametrize('cls', [HIQLAgent, DreamHIQLAgent], ids=['hiql', 'dream_hiql'])
def test_create_needs_only_the_examples_last_axis(cls):
    """The examples fix the input widths only: one unbatched row, a batch of one (what main.py passes) and a
    batch of four build the same parameters (a concatenation or a shape read on another axis would not)."""
    batch_of_one = tiny_agent(cls)
    assert_same_params(tiny_agent(cls, lead=()), batch_of_one)
    assert_same_params(tiny_agent(cls, lead=(4,)), batch_of_one)
    assert batch_of_one.network.params['modules_low_actor']['mean_net']['kernel'].shape[-1] == 2


@pytest.mark.parametrize('cls', [HIQLAgent, DreamHIQLAgent], ids=['hiql', 'dream_hiql'])
def test_create_takes_a_prng_key_as_its_seed(cls):
    """A key is used as given (what --num_seeds vmaps over), and the int seed n is the key PRNGKey(n)."""
    assert_same_params(tiny_agent(cls, seed=jax.random.PRNGKey(3)), tiny_agent(cls, seed=3))
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    both = jax.vmap(lambda k: tiny_agent(cls, seed=k).network.params)(keys)
    second = tiny_agent(cls, seed=keys[1]).network.params
    jax.tree_util.tree_map(lambda x, y: np.testing.assert_allclose(x[1], y, rtol=1e-6, atol=1e-7), both, second)
