"""DreamHIQL's mechanism on datasets built for it: novelty ratio, warm-up, data separation, sizes."""

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.dream_hiql import DreamHIQLAgent, get_config, mix_values
from agents.dream_hiql import low_actor_batch as dreamhiql_low_actor_batch

# The data and training-loop modules are imported inside the tests that use them, so that the closed-form
# checks of Eqs. 16-18 at the end of this file (hand-made batches) do not depend on them.


def tiny_config(**overrides):
    c = get_config()
    c.batch_size = 128
    c.actor_hidden_dims = (32, 32)
    c.value_hidden_dims = (32, 32)
    c.novelty_hidden_dims = (64, 64)
    c.subgoal_steps = 3
    c.warmup_steps = 10
    c.lr = 1e-3
    for k, v in overrides.items():
        c[k] = v
    return c


def region_dataset(rng, low, high, num_episodes=40, length=11):
    """Episodes whose states are uniform on x in [low, high) (y = 0)."""
    from utils.datasets import Dataset, to_layout
    n = num_episodes * length
    obs = np.zeros((n, 2), np.float32)
    obs[:, 0] = rng.uniform(low, high, n)
    terminals = np.zeros(n, bool)
    terminals[length - 1::length] = True
    actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    return Dataset(to_layout(dict(observations=obs, actions=actions, terminals=terminals)))


@pytest.fixture(scope='module')
def two_regions():
    rng = np.random.default_rng(0)
    return region_dataset(rng, 0.0, 2.0, 200), region_dataset(rng, 1.0, 3.0, 200)  # overlap on [1, 2)


def make_agent(high, config, seed=0):
    return DreamHIQLAgent.create(seed, high['observations'][:1], high['actions'][:1], config)


def dual_batch(high, low, config, seed=0):
    from tests.helpers import batch_drawer
    return batch_drawer(config, high, low)(seed)


@pytest.mark.e2e  # 3000 full updates: a training run's worth, so in the long tier with the subprocess runs
def test_novelty_ratio_converges_to_targets_and_density_ratio(two_regions):
    from utils.datasets import DualSampler, device_arrays
    from utils.train_loop import fused_updates
    high, low = two_regions
    config = tiny_config(a_plus=0.5, a_minus=0.0)
    agent = make_agent(high, config)
    data = jax.device_put(dict(high=device_arrays(high), low=device_arrays(low)))
    agent, info, _ = fused_updates(agent, data, jax.random.PRNGKey(0), 0, 3000, DualSampler(config), config.batch_size)
    probe = lambda a, b: agent.novelty(jnp.stack([jnp.linspace(a, b, 50), jnp.zeros(50)], -1))  # noqa: E731
    only_high, both, only_low = probe(0.1, 0.9), probe(1.2, 1.8), probe(2.1, 2.9)
    assert abs(float(only_high.mean()) - 0.0) < 0.05, only_high.mean()
    assert abs(float(both.mean()) - 0.25) < 0.05, both.mean()  # equal densities: (A_minus + A_plus) / 2
    assert abs(float(only_low.mean()) - 0.5) < 0.05, only_low.mean()


def test_warmup_uses_exploit_advantage_exactly_then_the_mix(two_regions):
    high, low = two_regions
    config = tiny_config(warmup_steps=5)
    agent = make_agent(high, config)
    batch = dual_batch(high, low, config)
    s, s1, w = batch['observations'], batch['next_observations'], batch['low_actor_goals']
    exploit = agent.mean_value(s1, w) - agent.mean_value(s, w)
    mixed = (mix_values(agent.novelty(s1), agent.mean_value(s1, w), agent.mean_value(s1, w, prefix='explore_'))
             - mix_values(agent.novelty(s), agent.mean_value(s, w), agent.mean_value(s, w, prefix='explore_')))
    assert not np.allclose(exploit, mixed)
    for step, expected in ((1, exploit), (5, exploit), (6, mixed), (100, mixed)):
        at_step = agent.replace(network=agent.network.replace(step=jnp.asarray(step, jnp.int32)))
        adv, info = at_step.low_actor_advantage(batch)
        np.testing.assert_array_equal(adv, expected) if step <= 5 else np.testing.assert_allclose(adv, expected,
                                                                                                  rtol=1e-6, atol=1e-7)
        assert float(info['in_warmup']) == float(step <= 5)


def test_warmup_zero_mixes_from_the_first_update(two_regions):
    high, low = two_regions
    agent = make_agent(high, tiny_config(warmup_steps=0))
    assert int(agent.network.step) == 1 and not bool(agent.in_warmup())
    _, info = agent.update(dual_batch(high, low, tiny_config(warmup_steps=0)))
    assert float(info['low_actor/in_warmup']) == 0.0


def test_policy_losses_see_only_d_high(two_regions):
    high, low = two_regions
    config = tiny_config(warmup_steps=0)
    agent = make_agent(high, config)
    batch = dual_batch(high, low, config)
    other = dict(batch, suboptimal=dual_batch(high, low, config, seed=1)['suboptimal'])
    params = agent.network.params
    for loss in (agent.low_actor_loss, agent.high_actor_loss):
        np.testing.assert_array_equal(loss(batch, params)[0], loss(other, params)[0])
    changed_high = dict(batch, actions=batch['actions'][::-1])
    assert not np.allclose(agent.low_actor_loss(batch, params)[0], agent.low_actor_loss(changed_high, params)[0])


def nonzero_modules(grads):
    return {name for name, g in grads.items()
            if any(float(jnp.abs(x).max()) > 0 for x in jax.tree_util.tree_leaves(g))}


def test_value_gradients_stay_in_their_own_networks(two_regions):
    high, low = two_regions
    config = tiny_config(warmup_steps=0)  # the warm-up plays no part here; this config's update is compiled once
    agent = make_agent(high, config)
    batch = dual_batch(high, low, config)

    @jax.jit  # one compiled program for the three gradients (eager is slow)
    def grads(params):
        return (jax.grad(lambda p: agent.value_loss(batch, p)[0])(params),
                jax.grad(lambda p: agent.value_loss(batch['suboptimal'], p, prefix='explore_')[0])(params),
                jax.grad(lambda p: agent.novelty_loss(batch, p)[0])(params))
    exploit, explore, novelty = grads(agent.network.params)
    assert nonzero_modules(exploit) == {'modules_goal_rep', 'modules_value'}
    assert nonzero_modules(explore) == {'modules_explore_goal_rep', 'modules_explore_value'}
    assert nonzero_modules(novelty) == {'modules_novelty'}
    # And one full update moves V_explore's parameters only through its own loss: its targets follow it.
    new_agent, info = agent.update(batch)
    assert all(np.isfinite(float(v)) for v in info.values())
    for name in ('modules_explore_value', 'modules_value', 'modules_novelty'):
        assert not np.allclose(jax.tree_util.tree_leaves(params_of(agent, name))[0],
                               jax.tree_util.tree_leaves(params_of(new_agent, name))[0])


def params_of(agent, name):
    return agent.network.params[name]


def test_a_plus_must_exceed_a_minus(two_regions):
    high, _ = two_regions
    with pytest.raises(ValueError, match='a_plus'):
        make_agent(high, tiny_config(a_plus=0.0, a_minus=0.0))


def test_take_episodes_gives_whole_episodes_and_is_seeded():
    from utils.datasets import take_episodes
    rng = np.random.default_rng(0)
    d = region_dataset(rng, 0, 1, num_episodes=30, length=11)  # 10 transitions per episode
    subset, chosen = take_episodes(d, 70, seed=3)
    assert subset.num_transitions() == 70 and len(chosen) == 7
    again, chosen_again = take_episodes(d, 70, seed=3)
    np.testing.assert_array_equal(chosen, chosen_again)
    np.testing.assert_array_equal(subset['observations'], again['observations'])
    other, chosen_other = take_episodes(d, 70, seed=4)
    assert set(chosen) != set(chosen_other)
    # Whole episodes: every chosen episode is a contiguous block of 11 stored rows ending on a final state.
    assert subset['valids'].reshape(7, 11)[:, -1].sum() == 0 and subset['valids'].reshape(7, 11)[:, :-1].all()
    assert take_episodes(d, 75, seed=3)[0].num_transitions() == 80  # rounds up to whole episodes
    with pytest.raises(ValueError, match='holds only'):
        take_episodes(d, 10_000, seed=0)


def test_size_flags():
    from utils.data_setup import suboptimal_request
    rng = np.random.default_rng(0)
    high = region_dataset(rng, 0, 1, num_episodes=10, length=11)  # 100 transitions
    assert suboptimal_request(high, ratio=0.5) == 50
    assert suboptimal_request(high, transitions=30) == 30
    assert suboptimal_request(high) is None
    # a size <= 0 and both flags at once are refused where main.py defines them (tests/test_reliability.py)


# --- mechanism switches (beyond the paper; the defaults above are the paper's method) ------------


def padded(dataset, extra, seed):
    """``dataset`` with ``extra`` random observation entries after (x, y), as a locomotion maze's joints."""
    from utils.datasets import Dataset, to_layout
    rng = np.random.default_rng(seed)
    obs = dataset['observations']
    more = rng.normal(size=(len(obs), extra)).astype(np.float32)
    terminals = np.zeros(len(obs), bool)
    terminals[dataset.traj_ends] = True
    return Dataset(to_layout(dict(observations=np.concatenate([obs, more], 1), actions=dataset['actions'],
                                  terminals=terminals)))


def parts(agent, batch):
    """The four values and the network's R at s_t and s_{t+1} of the low actor's batch, as numpy arrays."""
    s, s1, w = batch['observations'], batch['next_observations'], batch['low_actor_goals']
    e, e1 = np.asarray(agent.mean_value(s, w)), np.asarray(agent.mean_value(s1, w))
    x, x1 = np.asarray(agent.mean_value(s, w, prefix='explore_')), np.asarray(agent.mean_value(s1, w, prefix='explore_'))
    return e, e1, x, x1, np.asarray(agent.novelty(s)), np.asarray(agent.novelty(s1))


def test_mix_advantage_is_one_weight_per_transition(two_regions):
    """mix='advantage': (1 - R(s_t)) (E' - E) + R(s_t) (X' - X), computed by hand from the four values."""
    high, low = two_regions
    for mix in ('value', 'advantage'):
        config = tiny_config(warmup_steps=0, mix=mix)
        agent = make_agent(high, config)
        batch = dual_batch(high, low, config)
        adv, _ = agent.low_actor_advantage(batch)
        e, e1, x, x1, r, r1 = parts(agent, batch)
        by_hand = mix_advantage(e, e1, x, x1, r) if mix == 'advantage' else eq_16_18(e, e1, x, x1, r, r1)
        np.testing.assert_allclose(np.asarray(adv), by_hand, rtol=1e-5, atol=1e-6)
    # the two forms differ by the cross term (R(s_{t+1}) - R(s_t)) (X' - E'), which is not zero here
    cross = (r1 - r) * (x1 - e1)
    assert np.abs(cross).max() > 1e-4


def test_constant_novelty_is_the_fixed_weight_mix(two_regions):
    high, low = two_regions
    config = tiny_config(warmup_steps=0, novelty='constant', novelty_constant=0.3)
    agent = make_agent(high, config)
    batch = dual_batch(high, low, config)
    adv, info = agent.low_actor_advantage(batch)
    e, e1, x, x1, r, _ = parts(agent, batch)
    np.testing.assert_allclose(np.asarray(adv), 0.7 * (e1 - e) + 0.3 * (x1 - x), rtol=1e-5, atol=1e-6)
    assert float(info['r_mean']) == pytest.approx(0.3)
    assert not np.allclose(r, 0.3)  # the network itself still exists (and trains) beside the constant
    with pytest.raises(ValueError, match='novelty_constant'):
        make_agent(high, tiny_config(novelty='constant', novelty_constant=1.5))


def test_constant_novelty_holds_through_real_updates(two_regions):
    """novelty='constant' through real updates: each update's low actor reads the fixed-weight mix of the values it
    was computed with (logged R, advantage and explore share), and afterwards the mix still uses the constant at
    every state. The network is left to its own loss (the docstring: it still trains and is logged): update for
    update its parameters are those of a 'learned' run on the same batches, so the constant neither freezes it nor
    feeds it."""
    high, low = two_regions
    config = tiny_config(warmup_steps=0, novelty='constant', novelty_constant=0.3)
    agent, learned = make_agent(high, config), make_agent(high, tiny_config(warmup_steps=0))
    start = agent.network.params['modules_novelty']
    for seed in range(2):
        batch = dual_batch(high, low, config, seed=seed)
        e, e1, x, x1, _, _ = parts(agent, batch)  # the values this update's loss reads (pre-step parameters)
        agent, info = agent.update(batch)
        learned, learned_info = learned.update(batch)
        adv = 0.7 * (e1 - e) + 0.3 * (x1 - x)
        assert float(info['low_actor/r_mean']) == pytest.approx(0.3, abs=1e-6)  # a float32 mean of 0.3s
        np.testing.assert_allclose(float(info['low_actor/adv_mix']), adv.mean(), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(float(info['low_actor/adv']), adv.mean(), rtol=1e-5, atol=1e-6)
        explore, exploit = np.abs(0.3 * (x1 - x)).mean(), np.abs(0.7 * (e1 - e)).mean()
        np.testing.assert_allclose(float(info['low_actor/explore_share']), explore / (exploit + explore), rtol=1e-5)
        np.testing.assert_allclose(float(info['novelty/loss']), float(learned_info['novelty/loss']), rtol=1e-6)
        jax.tree_util.tree_map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7),
                               agent.network.params['modules_novelty'], learned.network.params['modules_novelty'])
    assert int(agent.network.step) == 3
    moved = jax.tree_util.tree_map(lambda a, b: float(jnp.abs(a - b).max()), start,
                                   agent.network.params['modules_novelty'])
    assert max(jax.tree_util.tree_leaves(moved)) > 1e-4  # the network trained
    probe = jnp.asarray(np.random.default_rng(3).uniform(-5, 5, (64, 2)), jnp.float32)  # in and outside the data
    np.testing.assert_array_equal(agent.mixing_weight(probe), np.full(64, 0.3, np.float32))
    assert not np.allclose(agent.novelty(probe), 0.3)
    adv, _ = agent.low_actor_advantage(batch)
    e, e1, x, x1, _, _ = parts(agent, batch)
    np.testing.assert_allclose(np.asarray(adv), 0.7 * (e1 - e) + 0.3 * (x1 - x), rtol=1e-5, atol=1e-6)


def test_novelty_input_xy_reads_only_the_position(two_regions):
    high, low = (padded(d, 3, seed) for d, seed in zip(two_regions, (1, 2)))
    obs = jnp.asarray(high['observations'][:64])
    moved = obs.at[:, 2:].add(5.0)  # same (x, y), other "joints"
    xy = make_agent(high, tiny_config(novelty_input='xy'))
    np.testing.assert_array_equal(xy.novelty(obs), xy.novelty(moved))
    assert xy.network.params['modules_novelty']['MLP_0']['Dense_0']['kernel'].shape[0] == 2
    state = make_agent(high, tiny_config())
    assert state.network.params['modules_novelty']['MLP_0']['Dense_0']['kernel'].shape[0] == 5
    assert not np.allclose(state.novelty(obs), state.novelty(moved))
    loss, _ = xy.novelty_loss(dual_batch(high, low, tiny_config(novelty_input='xy')), xy.network.params)
    assert np.isfinite(float(loss))


def test_low_actor_data_both_trains_on_d_low_rows(two_regions):
    high, low = two_regions
    config = tiny_config(warmup_steps=0, low_actor_data='both')
    agent = make_agent(high, config)
    batch = dual_batch(high, low, config)
    sub = batch['suboptimal']
    assert 'low_actor_goals' in sub  # the D_low sampler adds the actor goals under 'both'
    merged = dreamhiql_low_actor_batch(batch)
    n = config.batch_size
    assert merged['observations'].shape[0] == 2 * n
    np.testing.assert_array_equal(merged['observations'][n:], sub['observations'])
    assert float(jnp.max(merged['observations'][n:, 0])) > 2.0  # D_low's own region (x in [1, 3))
    # the low actor's loss now moves with the D_low actions, and with the default it does not
    other = dict(batch, suboptimal=dict(sub, actions=sub['actions'][::-1]))
    params = agent.network.params
    assert not np.allclose(agent.low_actor_loss(batch, params)[0], agent.low_actor_loss(other, params)[0])
    default = make_agent(high, tiny_config(warmup_steps=0))
    np.testing.assert_array_equal(default.low_actor_loss(batch, default.network.params)[0],
                                  default.low_actor_loss(other, default.network.params)[0])
    # (the device sampler's D_low rows, and an update's loss over both halves: the next test)


def marked_rows(episode_lengths, mark, seed):
    """Episodes whose observation is (stored row index, episode id, ``mark``): every sampled row names its origin."""
    from tests.helpers import toy_rows
    from utils.datasets import Dataset, to_layout
    rows = toy_rows(episode_lengths, obs_dim=3, seed=seed)
    rows['observations'][:, 2] = mark
    return Dataset(to_layout(rows)), np.repeat(np.cumsum(episode_lengths), episode_lengths) - 2


def check_low_actor_rows(sub, last_valid, k):
    """D_low rows with their own subgoals: s_t a transition of D_low, s_{t+1} its next row and the goal
    s_{min(t+k, last transition of its episode)} of the same episode (the final stored state is never one)."""
    obs, nxt, goals = (np.asarray(sub[key]) for key in ('observations', 'next_observations', 'low_actor_goals'))
    assert (obs[:, 2] == 1).all() and (nxt[:, 2] == 1).all() and (goals[:, 2] == 1).all()  # all from D_low
    t = obs[:, 0].astype(int)
    assert (t <= last_valid[t]).all()  # a transition, not an episode's final stored state
    np.testing.assert_array_equal(nxt[:, 0], t + 1)
    expected = np.minimum(t + k, last_valid[t])
    np.testing.assert_array_equal(goals[:, 0], expected)
    np.testing.assert_array_equal(goals[:, 1], obs[:, 1])  # inside its own episode
    assert (expected < t + k).any() and (expected == t + k).any()  # both sides of the clamp were drawn


def test_low_actor_data_both_takes_d_low_subgoals_from_d_low(two_regions):
    """low_actor_data='both': the low actor's batch is D_high's rows then D_low's, each with its own subgoal
    s_{min(t+k, end)} from its own dataset, and the low actor's loss (the one total_loss, and so
    an update, takes) is the mean over both halves: the D_high half's loss and the D_low half's, each as the
    default agent computes it on that half."""
    high, high_last = marked_rows([6, 9, 12, 7, 10] * 4, mark=0, seed=0)
    low, low_last = marked_rows([8, 11, 7, 10, 9] * 4, mark=1, seed=1)
    config = tiny_config(warmup_steps=0, low_actor_data='both', subgoal_steps=3)
    n, k = config.batch_size, config.subgoal_steps
    batch = dual_batch(high, low, config)
    check_low_actor_rows(batch['suboptimal'], low_last, k)
    check_low_actor_rows(dual_batch(high, low, config, seed=1)['suboptimal'], low_last, k)
    # D_high's rows keep D_high's subgoals
    t = np.asarray(batch['observations'][:, 0]).astype(int)
    assert (np.asarray(batch['observations'][:, 2]) == 0).all()
    np.testing.assert_array_equal(np.asarray(batch['low_actor_goals'][:, 0]), np.minimum(t + k, high_last[t]))

    merged = dreamhiql_low_actor_batch(batch)
    for key in ('observations', 'next_observations', 'actions', 'low_actor_goals'):
        np.testing.assert_array_equal(merged[key][:n], batch[key])
        np.testing.assert_array_equal(merged[key][n:], batch['suboptimal'][key])
    agent = DreamHIQLAgent.create(0, high['observations'][:1], high['actions'][:1], config)
    default = agent.replace(config=agent.config.copy({'low_actor_data': 'high'}))
    params = agent.network.params
    on_high = default.low_actor_loss(batch, params)[0]
    on_low = default.low_actor_loss(dict(batch, **{key: batch['suboptimal'][key] for key in merged}), params)[0]
    loss, _ = agent.low_actor_loss(batch, params)
    np.testing.assert_allclose(float(loss), (on_high + on_low) / 2, rtol=1e-5)
    assert abs(float(on_high - on_low)) > 1e-3  # the two halves differ, so a missing half would show


def test_unknown_switch_value_is_refused(two_regions):
    high, _ = two_regions
    for key, value in (('mix', 'values'), ('novelty', 'fixed'), ('novelty_input', 'pos'), ('low_actor_data', 'all')):
        with pytest.raises(ValueError, match=f"--agent.{key} must be one of .* \\(got '{value}'\\)"):
            make_agent(high, tiny_config(**{key: value}))


# --- Eqs. 16-18 and explore_share against closed forms written in this file ------------------------


def hand_low_batch(seed, batch_size=32, obs_dim=2):
    """The keys the low-level advantage reads, drawn at random (no sampler involved)."""
    rng = np.random.default_rng(seed)
    draw = lambda: rng.normal(size=(batch_size, obs_dim)).astype(np.float32)  # noqa: E731
    return dict(observations=draw(), next_observations=draw(), low_actor_goals=draw())


@pytest.fixture(scope='module')
def small_dream_agent():
    c = tiny_config(warmup_steps=0)
    c.actor_hidden_dims, c.value_hidden_dims, c.novelty_hidden_dims, c.rep_dim = (16, 16), (16, 16), (16, 16), 4
    obs = hand_low_batch(0)['observations']
    return DreamHIQLAgent.create(0, obs[:1], obs[:1, :2], c)


def np_value_of(agent, s, g, explore):
    """Mean over the ensemble of V(s, g) = MLP([s; phi(s, g)]), each value with its own phi, as float64."""
    prefix = 'explore_' if explore else ''
    rep = agent.network.select(f'{prefix}goal_rep')(jnp.concatenate([s, g], axis=-1))
    return np.asarray(agent.network.select(f'{prefix}value')(s, rep), np.float64).mean(axis=0)


def closed_form_terms(agent, batch):
    s, s1, w = batch['observations'], batch['next_observations'], batch['low_actor_goals']
    e, e1 = np_value_of(agent, s, w, False), np_value_of(agent, s1, w, False)
    x, x1 = np_value_of(agent, s, w, True), np_value_of(agent, s1, w, True)
    r = np.asarray(agent.network.select('novelty')(s), np.float64)
    r1 = np.asarray(agent.network.select('novelty')(s1), np.float64)
    return e, e1, x, x1, r, r1


def eq_16_18(e, e1, x, x1, r, r1):
    """A_l = V_mix(s_{t+1}, w) - V_mix(s_t, w), V_mix(s, g) = (1 - R(s)) V_exploit(s, g) + R(s) V_explore(s, g)."""
    return ((1 - r1) * e1 + r1 * x1) - ((1 - r) * e + r * x)


def mix_advantage(e, e1, x, x1, r):
    """mix='advantage': A_l = (1 - R(s_t)) (E' - E) + R(s_t) (X' - X), one weight per transition (no cross term)."""
    return (1 - r) * (e1 - e) + r * (x1 - x)


def share_of_explore(e, e1, x, x1, r, r1):
    """The docstring's explore_share: mean |R' X' - R X| / (mean |(1-R') E' - (1-R) E| + mean |R' X' - R X|)."""
    explore = np.mean(np.abs(r1 * x1 - r * x))
    exploit = np.mean(np.abs((1 - r1) * e1 - (1 - r) * e))
    return explore / (exploit + explore)


def test_mixed_advantage_is_eq_16_18_in_closed_form(small_dream_agent):
    agent, batch = small_dream_agent, hand_low_batch(1)
    e, e1, x, x1, r, r1 = closed_form_terms(agent, batch)
    # R spans most of (0, 1) and differs between s_t and s_{t+1}, so each slip below changes the result.
    assert r.min() < 0.3 and r.max() > 0.7 and np.abs(r1 - r).mean() > 0.1, (r, r1)
    adv, info = agent.low_actor_advantage(batch)
    expected = eq_16_18(e, e1, x, x1, r, r1)
    np.testing.assert_allclose(np.asarray(adv), expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(float(info['adv_mix']), expected.mean(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(float(info['adv_exploit']), (e1 - e).mean(), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(float(info['r_mean']), r.mean(), rtol=1e-5)
    np.testing.assert_allclose(float(info['explore_share']), share_of_explore(e, e1, x, x1, r, r1), rtol=1e-5)
    assert float(info['in_warmup']) == 0.0
    slips = {
        'R and 1 - R swapped': eq_16_18(e, e1, x, x1, 1 - r, 1 - r1),
        'R(s_t) on both sides': eq_16_18(e, e1, x, x1, r, r),
        'R(s_{t+1}) on both sides': eq_16_18(e, e1, x, x1, r1, r1),
        'R of the other state': eq_16_18(e, e1, x, x1, r1, r),
        'exploit and explore swapped': eq_16_18(x, x1, e, e1, r, r1),
    }
    for name, wrong in slips.items():
        assert np.abs(wrong - expected).max() > 1e-2, name


class TableAgent(DreamHIQLAgent):
    """DreamHIQL whose values and R are looked up by hand: state i (observation[0] = i) has
    V_exploit = E[i] and R = R[i], and V_explore = X[i], for any goal."""

    def mean_value(self, observations, goals, prefix=''):
        table = jnp.asarray(HAND_X if prefix == 'explore_' else HAND_E, jnp.float32)
        return table[observations[:, 0].astype(jnp.int32)]

    def mixing_weight(self, observations):
        return jnp.asarray(HAND_R, jnp.float32)[observations[:, 0].astype(jnp.int32)]


# Two transitions, 0 -> 1 and 2 -> 3.
HAND_E = [1.0, 2.0, 0.5, 0.5]
HAND_X = [0.0, 4.0, 1.0, -1.0]
HAND_R = [0.2, 0.6, 0.5, 0.9]


def test_explore_share_and_advantage_on_a_hand_made_case(small_dream_agent):
    agent = TableAgent(rng=small_dream_agent.rng, network=small_dream_agent.network, config=small_dream_agent.config)
    obs = lambda ids: jnp.asarray([[i, 0.0] for i in ids], jnp.float32)  # noqa: E731
    batch = dict(observations=obs([0, 2]), next_observations=obs([1, 3]), low_actor_goals=obs([0, 0]))
    adv, info = agent.low_actor_advantage(batch)
    # Transition 0 -> 1: V_mix(1) = 0.4 * 2 + 0.6 * 4 = 3.2, V_mix(0) = 0.8 * 1 + 0.2 * 0 = 0.8, A = 2.4.
    # Transition 2 -> 3: V_mix(3) = 0.1 * 0.5 + 0.9 * (-1) = -0.85, V_mix(2) = 0.5 * 0.5 + 0.5 * 1 = 0.75, A = -1.6.
    np.testing.assert_allclose(np.asarray(adv), [2.4, -1.6], rtol=1e-6)
    # Exploit terms |(1-R')E' - (1-R)E|: |0.8 - 0.8| = 0 and |0.05 - 0.25| = 0.2, mean 0.1.
    # Explore terms |R'X' - RX|: |2.4 - 0| = 2.4 and |-0.9 - 0.5| = 1.4, mean 1.9. Share 1.9 / 2.0.
    assert float(info['explore_share']) == pytest.approx(0.95, rel=1e-6)
    assert float(info['r_mean']) == pytest.approx(0.35, rel=1e-6)
    assert float(info['adv_exploit']) == pytest.approx(np.mean([2.0 - 1.0, 0.5 - 0.5]), abs=1e-7)
    # The closed forms of this file give the same numbers, and with R and 1 - R swapped they would give
    # A = (2.6, -0.4) and a share of 1.1 / 1.7.
    terms = [np.asarray(t, np.float64)[idx] for t in (HAND_E, HAND_X, HAND_R) for idx in ([0, 2], [1, 3])]
    e, e1, x, x1, r, r1 = terms
    np.testing.assert_allclose(eq_16_18(e, e1, x, x1, r, r1), [2.4, -1.6], rtol=1e-12)
    assert share_of_explore(e, e1, x, x1, r, r1) == pytest.approx(0.95, rel=1e-12)
    np.testing.assert_allclose(eq_16_18(e, e1, x, x1, 1 - r, 1 - r1), [2.6, -0.4], rtol=1e-12)
    assert share_of_explore(e, e1, x, x1, 1 - r, 1 - r1) == pytest.approx(1.1 / 1.7, rel=1e-12)
    # R = 0 everywhere: nothing comes from V_explore; R = 1 everywhere: everything does.
    for r, share in ((0.0, 0.0), (1.0, 1.0)):
        constant = agent.replace(config=agent.config.copy({'novelty': 'constant', 'novelty_constant': r}))
        constant = TableConstantR(rng=constant.rng, network=constant.network, config=constant.config)
        _, info = constant.low_actor_advantage(batch)
        assert float(info['explore_share']) == pytest.approx(share, abs=1e-6)


class TableConstantR(TableAgent):
    """The table's values with the agent's own constant R (``novelty='constant'``)."""

    mixing_weight = DreamHIQLAgent.mixing_weight


def test_explore_share_under_mix_advantage_on_the_hand_made_case(small_dream_agent):
    """mix='advantage' weighs both sides of a transition by R(s_t), so explore_share is
    mean |R (X' - X)| / (mean |(1 - R) (E' - E)| + mean |R (X' - X)|)."""
    agent = TableAgent(rng=small_dream_agent.rng, network=small_dream_agent.network,
                       config=small_dream_agent.config.copy({'mix': 'advantage'}))
    obs = lambda ids: jnp.asarray([[i, 0.0] for i in ids], jnp.float32)  # noqa: E731
    batch = dict(observations=obs([0, 2]), next_observations=obs([1, 3]), low_actor_goals=obs([0, 0]))
    adv, info = agent.low_actor_advantage(batch)
    # 0 -> 1: R = 0.2, E' - E = 1, X' - X = 4: A = 0.8 * 1 + 0.2 * 4 = 1.6; exploit term 0.8, explore term 0.8.
    # 2 -> 3: R = 0.5, E' - E = 0, X' - X = -2: A = 0.5 * 0 + 0.5 * (-2) = -1.0; exploit term 0, explore term 1.0.
    np.testing.assert_allclose(np.asarray(adv), [1.6, -1.0], rtol=1e-6)
    assert float(info['explore_share']) == pytest.approx(0.9 / 1.3, rel=1e-6)  # 9/13; 'value' gives 0.95 here
    assert float(info['adv_mix']) == pytest.approx(0.3, rel=1e-6)
    assert float(info['r_mean']) == pytest.approx(0.35, rel=1e-6)


def test_the_warm_up_defaults_to_one_pass_over_d_high():
    """``complete_config``: warmup_steps = ceil(|D_high| / batch_size) when unset; a given value is kept."""
    high = types.SimpleNamespace(num_transitions=lambda: 1000)
    config = get_config()
    config.batch_size, config.warmup_steps = 256, None
    assert DreamHIQLAgent.complete_config(config, high).warmup_steps == 4  # 1000 / 256 = 3.9
    config.batch_size, config.warmup_steps = 250, None
    assert DreamHIQLAgent.complete_config(config, high).warmup_steps == 4  # 1000 / 250 = 4 exactly
    config.warmup_steps = 7
    assert DreamHIQLAgent.complete_config(config, high).warmup_steps == 7
