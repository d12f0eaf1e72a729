"""The reduction: DreamHIQL without its mix is HIQL.

With ``novelty=constant`` and ``novelty_constant=0`` (V_mix = V_exploit), DreamHIQL's update must change
HIQL's networks (goal representation, value, target value, both actors) exactly as ``agents/hiql.py``'s
update does on the same D_high batch, while V_explore and R train beside them. With the learned R, the
same update may differ from HIQL's in the low-level actor only.

Bit for bit, not to a tolerance: both agents are built from one seed, and Flax derives each module's
initial parameters from the seed and the module's name, so HIQL's modules start identical in both. One
Adam over the summed losses updates each parameter from its own gradient and moments only (no global
norm clipping), and no HIQL loss reads a DreamHIQL module, so XLA computes the same numbers in both
programs. Two updates on two different batches carry the optimiser's moments into the comparison.

The mutants at the end are the bugs these tests exist to catch; each must make them fail.
"""

import jax
import numpy as np
import pytest

from agents.dream_hiql import EXPLORE, DreamHIQLAgent
from agents.hiql import HIQLAgent
from agents.hiql import get_config as hiql_config
from tests.test_dream_hiql import dual_batch, region_dataset, tiny_config

HIQL_MODULES = ('modules_goal_rep', 'modules_value', 'modules_target_value', 'modules_low_actor',
                'modules_high_actor')
DREAM_ONLY = ('modules_explore_goal_rep', 'modules_explore_value', 'modules_target_explore_value',
              'modules_novelty')
R_ZERO = dict(novelty='constant', novelty_constant=0.0)


@pytest.fixture(scope='module')
def data():
    rng = np.random.default_rng(0)
    return region_dataset(rng, 0.0, 2.0, 200), region_dataset(rng, 1.0, 3.0, 200)  # D_high, D_low


def hiql_twin(dream_config):
    """HIQL's config with every HIQL entry as in ``dream_config``."""
    config = hiql_config()
    for key in config:
        if key != 'agent_name':
            config[key] = dream_config[key]
    return config


def leaves_equal(a, b):
    return all(np.array_equal(x, y) for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


def batches(data, config, updates=2):
    high, low = data
    return [dual_batch(high, low, config, seed=seed) for seed in range(updates)]


@pytest.fixture(scope='module')
def hiql_run(data):
    """HIQL from seed 0 after two updates on the D_high halves of :func:`batches` (the same for every test:
    DreamHIQL's own entries do not reach HIQL's config). Returns (agent, the last update's info)."""
    high, _ = data
    config = tiny_config(warmup_steps=0)
    hiql = HIQLAgent.create(0, high['observations'][:1], high['actions'][:1], hiql_twin(config))
    for batch in batches(data, config):
        hiql, info = hiql.update({k: v for k, v in batch.items() if k != 'suboptimal'})
    return hiql, info


def train_beside(data, hiql_run, dream_cls=DreamHIQLAgent, **overrides):
    """DreamHIQL from the seed of ``hiql_run``, updated on the same batches (with their D_low halves).
    Returns (hiql, dream, dream's starting agent, (HIQL's last info, DreamHIQL's last info))."""
    high, _ = data
    config = tiny_config(warmup_steps=0, **overrides)  # no warm-up: the mix itself is what is tested
    hiql, hiql_info = hiql_run
    dream = start = dream_cls.create(0, high['observations'][:1], high['actions'][:1], config)
    fresh_hiql = HIQLAgent.create(0, high['observations'][:1], high['actions'][:1], hiql_twin(config))
    assert all(leaves_equal(fresh_hiql.network.params[m], dream.network.params[m]) for m in HIQL_MODULES)
    for batch in batches(data, config):
        dream, dream_info = dream.update(batch)
    return hiql, dream, start, (hiql_info, dream_info)


def differing_hiql_modules(hiql, dream):
    return {m for m in HIQL_MODULES if not leaves_equal(hiql.network.params[m], dream.network.params[m])}


def test_without_its_mix_dreamhiql_trains_hiqls_networks_as_hiql_does(data, hiql_run):
    hiql, dream, start, (hiql_info, dream_info) = train_beside(data, hiql_run, **R_ZERO)
    assert differing_hiql_modules(hiql, dream) == set()
    # the same losses were logged, and V_explore and R trained beside HIQL's networks
    for key, value in hiql_info.items():
        if not key.startswith('grad/'):  # gradient statistics cover every module, DreamHIQL's too
            assert np.array_equal(value, dream_info[key]), key
    assert float(dream_info['low_actor/adv_corr']) == pytest.approx(1.0, abs=1e-6)
    assert float(dream_info['low_actor/sign_flip']) == 0.0 and float(dream_info['low_actor/cross_var_share']) == 0.0
    for module in DREAM_ONLY:
        assert not leaves_equal(start.network.params[module], dream.network.params[module]), module


def test_with_the_learned_r_only_the_low_actor_differs_from_hiql(data, hiql_run):
    hiql, dream, _, (_, dream_info) = train_beside(data, hiql_run)
    assert differing_hiql_modules(hiql, dream) == {'modules_low_actor'}
    assert float(dream_info['low_actor/adv_corr']) < 1 - 1e-4  # the mix did change the low actor's advantage


# --- mutants: a V_explore, R or D_low term reaching a HIQL loss ----------------------------------------------


class ExploitValueOnLowData(DreamHIQLAgent):
    """D_low reaches HIQL's value loss: V_exploit fit on the D_low batch."""

    def value_loss(self, batch, grad_params, prefix=''):
        return super().value_loss(batch['suboptimal'] if prefix == '' else batch, grad_params, prefix=prefix)


class SharedGoalRep(DreamHIQLAgent):
    """V_explore's loss reaches HIQL's goal representation: one phi for both values."""

    def goal_rep(self, observations, goals, params=None, prefix=''):
        return super().goal_rep(observations, goals, params=params)


class ExploreInHighActor(DreamHIQLAgent):
    """V_explore reaches the high-level actor's advantage (a tenth of it)."""

    def high_actor_loss(self, batch, grad_params):
        exploit_only = self.mean_value

        def leaky(observations, goals, prefix=''):
            return 0.9 * exploit_only(observations, goals) + 0.1 * exploit_only(observations, goals, prefix=EXPLORE)
        object.__setattr__(self, 'mean_value', leaky)  # this call only: the agent is a frozen dataclass
        try:
            return super().high_actor_loss(batch, grad_params)
        finally:
            object.__delattr__(self, 'mean_value')


class LearnedRDespiteConstant(DreamHIQLAgent):
    """R reaches the low actor although novelty='constant' asks for a fixed weight."""

    def mixing_weight(self, observations):
        return self.novelty(observations)


@pytest.mark.parametrize('mutant,caught_in', [
    (ExploitValueOnLowData, {'modules_goal_rep', 'modules_value', 'modules_target_value'}),
    (SharedGoalRep, {'modules_goal_rep'}),
    (ExploreInHighActor, {'modules_high_actor'}),
    (LearnedRDespiteConstant, {'modules_low_actor'}),
])
def test_the_reduction_test_catches_each_leak(data, hiql_run, mutant, caught_in):
    hiql, dream, _, _ = train_beside(data, hiql_run, dream_cls=mutant, **R_ZERO)
    differing = differing_hiql_modules(hiql, dream)
    assert caught_in <= differing, differing


# --- which batch each loss reads, through update() -----------------------------------------------------------


def perturbed(batch, half):
    """The batch with the observations of one half (``'high'``: D_high's, ``'low'``: batch['suboptimal']) moved."""
    if half == 'low':
        low = dict(batch['suboptimal'])
        low['observations'] = low['observations'] + 0.25
        return dict(batch, suboptimal=low)
    return dict(batch, observations=batch['observations'] + 0.25)


def test_each_loss_reads_the_batch_it_must_through_update(data):
    """V_exploit, the goal representation and both actors read only D_high; V_explore only D_low; R both."""
    high, low = data
    config = tiny_config(warmup_steps=0)
    agent = DreamHIQLAgent.create(0, high['observations'][:1], high['actions'][:1], config)
    batch = dual_batch(high, low, config)
    reference, _ = agent.update(batch)
    for half, unchanged, changed in (
            ('low', HIQL_MODULES, ('modules_explore_goal_rep', 'modules_explore_value', 'modules_novelty')),
            ('high', ('modules_explore_goal_rep', 'modules_explore_value', 'modules_target_explore_value'),
             ('modules_goal_rep', 'modules_value', 'modules_low_actor', 'modules_high_actor', 'modules_novelty'))):
        moved, _ = agent.update(perturbed(batch, half))
        for module in unchanged:
            assert leaves_equal(reference.network.params[module], moved.network.params[module]), (half, module)
        for module in changed:
            assert not leaves_equal(reference.network.params[module], moved.network.params[module]), (half, module)


def test_eq_15_by_hand_and_the_direction_it_pushes_r():
    """(R - A_minus)^2 averaged on D_high states plus (R - A_plus)^2 on D_low states, A_minus = 0, A_plus = 0.5:
    mean(0.2^2, 0.4^2) + mean((0.1 - 0.5)^2, (0.9 - 0.5)^2) = 0.10 + 0.16. Its gradient lowers R on D_high
    states and moves it towards 0.5 on D_low states."""
    import jax.numpy as jnp

    from agents.dream_hiql import novelty_loss
    r_high, r_low = jnp.array([0.2, 0.4]), jnp.array([0.1, 0.9])
    assert float(novelty_loss(r_high, r_low, 0.0, 0.5)) == pytest.approx(0.26, rel=1e-6)
    g_high, g_low = jax.grad(novelty_loss, argnums=(0, 1))(r_high, r_low, 0.0, 0.5)
    np.testing.assert_allclose(g_high, [0.2, 0.4], rtol=1e-6)  # 2 (R - 0) / 2: descent lowers R
    np.testing.assert_allclose(g_low, [-0.4, 0.4], rtol=1e-6)  # 2 (R - 0.5) / 2: towards A_plus from both sides


def test_the_agents_novelty_loss_is_eq_15_on_its_two_batches(data):
    high, low = data
    config = tiny_config(warmup_steps=0, a_plus=0.7)
    agent = DreamHIQLAgent.create(0, high['observations'][:1], high['actions'][:1], config)
    batch = dual_batch(high, low, config)
    r_high = np.asarray(agent.novelty(batch['observations']), np.float64)
    r_low = np.asarray(agent.novelty(batch['suboptimal']['observations']), np.float64)
    loss, _ = agent.novelty_loss(batch, agent.network.params)
    assert float(loss) == pytest.approx(np.mean(r_high ** 2) + np.mean((r_low - 0.7) ** 2), rel=1e-5)
