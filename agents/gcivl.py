"""GCIVL: goal-conditioned implicit V-learning (action-free IQL value + AWR), with OGBench's losses and defaults.

Paper: IQL, Kostrikov, Nair and Levine, "Offline Reinforcement Learning with Implicit Q-Learning"
(ICLR 2022, https://arxiv.org/abs/2110.06169), in the goal-conditioned, action-free form that
OGBench (Park et al., ICLR 2025) calls GCIVL; the value is the one HIQL uses (Park et al., 2023).
Reference implementation: OGBench ``impls/agents/gcivl.py``.

What it learns
  * V(s, g): an ensemble of two MLPs on ``[s; g]`` with Polyak targets V̄. With g = ``value_goals``,
    bootstrap y = r + gamma * m * min_k V̄_k(s', g), advantage A = y - mean_k V̄_k(s, g) and
    per-member targets y_k = r + gamma * m * V̄_k(s', g),
    L_V = sum_k mean_b[ |tau - 1(A < 0)| (y_k - V_k(s, g))^2 ], expectile tau = 0.9.
  * pi(a | s, g): AWR with g = ``actor_goals``, advantage V(s', g) - V(s, g) (mean of the two
    online members, no gradient), weights exp(alpha * A) capped at 100.

Differences from the IQL paper, all inherited from OGBench (kept for parity)
  * No Q function: the expectile regression is applied to the one-sample target r + gamma V(s')
    (IQL fits V to Q(s, a), which this action-free variant replaces by the observed transition; this
    is optimistic in stochastic environments).
  * The expectile weight's sign comes from the *target* network (min bootstrap vs mean baseline),
    while each online member regresses its own target (a double-Q-like decoupling).
  * The AWR advantage omits the reward term (V(s') - V(s)); weights are capped at 100.
  * Targets follow the pre-step online parameters (a one-step lag); one Adam over the sum of losses.

Logged metrics
  ``value/value_loss``, ``value/advantage_mean`` (expectile advantage A), ``value/v_mean|max|min``
  (mean of the two online members); ``actor/actor_loss``, ``actor/adv`` (mean AWR advantage),
  ``actor/bc_log_prob``, ``actor/mse`` (mean squared error of the mean action), ``actor/std``;
  ``grad/*`` gradient statistics.
"""

from typing import Any

import flax
import jax
import jax.numpy as jnp
import ml_collections
import optax

from agents.config_bounds import EXPECTILE, SHARED, check_config

from utils.flax_utils import ModuleDict, TrainState, gradient_step, nonpytree_field, sample_clipped, sum_losses
from utils.losses import awr_weights, iql_value_loss
from utils.flag_defs import Bounds
from utils.networks import GCActor, GCValue


class GCIVLAgent(flax.struct.PyTreeNode):
    """Goal-conditioned implicit V-learning agent (OGBench interface)."""

    rng: Any
    network: Any
    config: Any = nonpytree_field()

    @classmethod
    def check_config(cls, config):
        """``config`` inside CONFIG_BOUNDS (declared beside get_config below): a one-line ValueError naming the fix."""
        check_config(config, CONFIG_BOUNDS)

    # --- value ---------------------------------------------------------------------------------

    def value_loss(self, batch, grad_params, rng=None):
        """Action-free IQL expectile loss of the two value members on ``value_goals``."""
        obs, next_obs, goals = batch['observations'], batch['next_observations'], batch['value_goals']
        next_v1_t, next_v2_t = self.network.select('target_value')(next_obs, goals)
        v1_t, v2_t = self.network.select('target_value')(obs, goals)
        v1, v2 = self.network.select('value')(obs, goals, params=grad_params)
        loss, adv, _ = iql_value_loss(batch['rewards'], batch['masks'], self.config['discount'], next_v1_t, next_v2_t,
                                      v1_t, v2_t, v1, v2, self.config['expectile'])
        v = (v1 + v2) / 2
        return loss, {'value_loss': loss, 'advantage_mean': adv.mean(), 'v_mean': v.mean(), 'v_max': v.max(),
                      'v_min': v.min()}

    def mean_value(self, observations, goals):
        """Mean of the two online members, without gradient."""
        v1, v2 = self.network.select('value')(observations, goals)
        return (v1 + v2) / 2

    # --- policy --------------------------------------------------------------------------------

    def actor_loss(self, batch, grad_params, rng=None):
        """AWR with advantage V(s', g) - V(s, g) on ``actor_goals``."""
        obs, goals = batch['observations'], batch['actor_goals']
        adv = self.mean_value(batch['next_observations'], goals) - self.mean_value(obs, goals)
        weights = awr_weights(adv, self.config['alpha'])
        dist = self.network.select('actor')(obs, goals, params=grad_params)
        log_prob = dist.log_prob(batch['actions'])
        loss = -(weights * log_prob).mean()
        return loss, {'actor_loss': loss, 'adv': adv.mean(), 'bc_log_prob': log_prob.mean(),
                      'mse': jnp.mean((dist.mode() - batch['actions']) ** 2), 'std': jnp.mean(dist.scale)}

    # --- update --------------------------------------------------------------------------------

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """Value loss + actor loss; ``info`` is namespaced as value/, actor/."""
        rng = self.rng if rng is None else rng
        return sum_losses([('value', self.value_loss), ('actor', self.actor_loss)], batch, grad_params, rng)

    @jax.jit
    def update(self, batch):
        """One gradient step on ``total_loss``, then the Polyak update of the target value (pre-step online)."""
        return gradient_step(self, batch, target_modules=('value',))

    # --- acting --------------------------------------------------------------------------------

    @jax.jit
    def sample_actions(self, observations, goals=None, seed=None, temperature=1.0):
        """Sample pi(. | s, g) with its std scaled by ``temperature`` (0: the mean), clipped to [-1, 1]."""
        return sample_clipped(self.network, observations, goals, seed, temperature)

    # --- construction --------------------------------------------------------------------------

    @classmethod
    def create(cls, seed, ex_observations, ex_actions, config):
        """``seed``: an int or a PRNG key (so construction can be vmapped over seeds)."""
        cls.check_config(config)
        rng = jax.random.PRNGKey(seed) if isinstance(seed, int) else seed
        rng, init_rng = jax.random.split(rng)
        value = GCValue(hidden_dims=config['value_hidden_dims'], layer_norm=config['layer_norm'], ensemble=True)
        actor = GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=ex_actions.shape[-1],
                        state_dependent_std=False, const_std=config['const_std'])
        network_def = ModuleDict(dict(value=value, target_value=value.clone(), actor=actor))
        ex = (ex_observations, ex_observations)
        params = network_def.init(init_rng, value=ex, target_value=ex, actor=ex)['params']
        params['modules_target_value'] = params['modules_value']  # the target starts as an exact copy
        network = TrainState.create(network_def, params, optax.adam(learning_rate=config['lr']))
        return cls(rng, network=network, config=flax.core.FrozenDict(**config))


# The values each get_config() entry may hold (AWR weights are capped at 100, so any alpha >= 0 is defined).
CONFIG_BOUNDS = dict(SHARED, **EXPECTILE, alpha=Bounds('number', 0))


def get_config():
    config = ml_collections.ConfigDict(
        dict(
            agent_name='gcivl',  # Agent name (the key in agents/__init__.py).
            lr=3e-4,  # Learning rate of the single Adam optimiser.
            batch_size=1024,  # Batch size.
            actor_hidden_dims=(512, 512, 512),  # Hidden sizes of the actor.
            value_hidden_dims=(512, 512, 512),  # Hidden sizes of each value member.
            layer_norm=True,  # LayerNorm in the value MLPs.
            discount=0.99,  # Discount; also the geometric goal-offset parameter.
            tau=0.005,  # Polyak rate of the target value.
            expectile=0.9,  # IQL expectile.
            alpha=10.0,  # AWR inverse temperature.
            const_std=True,  # Constant (1) actor standard deviation.
            discrete=False,  # Discrete actions (not supported by this implementation; kept for config parity).
            encoder=ml_collections.config_dict.placeholder(str),  # Pixel encoder (unused for state tasks).
            # Dataset hyperparameters (read by the samplers, see utils/datasets.py).
            dataset_class='GCDataset',  # Sampler class.
            value_p_curgoal=0.2,  # Value goals: probability of the current state.
            value_p_trajgoal=0.5,  # Value goals: probability of a future state of the same trajectory.
            value_p_randomgoal=0.3,  # Value goals: probability of a random dataset state.
            value_geom_sample=True,  # Value goals: geometric (True) or uniform future offsets.
            actor_p_curgoal=0.0,  # Actor goals: probability of the current state.
            actor_p_trajgoal=1.0,  # Actor goals: probability of a future state of the same trajectory.
            actor_p_randomgoal=0.0,  # Actor goals: probability of a random dataset state.
            actor_geom_sample=False,  # Actor goals: geometric (True) or uniform future offsets.
            gc_negative=True,  # Rewards in {-1, 0} (True) or {0, 1}.
            p_aug=0.0,  # Image augmentation probability (pixels only; unused here).
            frame_stack=ml_collections.config_dict.placeholder(int),  # Frame stacking (unused here).
        )
    )
    return config
