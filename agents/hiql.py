"""HIQL: Hierarchical Implicit Q-Learning (Park et al., NeurIPS 2023), with OGBench's losses and defaults.

Paper: https://arxiv.org/abs/2307.11949. Reference implementation: OGBench ``impls/agents/hiql.py``.

What it learns
  * V(s, g) = MLP([s; phi(s, g)]), an ensemble of two, trained with the action-free IQL expectile
    loss (expectile 0.7). phi(s, g) is a length-normalised (norm sqrt(rep_dim)) representation of
    the *concatenation* of state and goal, trained only through the online value.
  * High-level policy pi_h(z | s, g): a Gaussian over the representation space, trained by AWR with
    advantage V(s_{t+k}, g) - V(s_t, g) to predict phi(s_t, s_{t+k}) (a frozen target).
  * Low-level policy pi_l(a | s, z): trained by AWR with advantage V(s_{t+1}, w) - V(s_t, w) for the
    subgoal w = s_{t+k}, conditioned on z = phi(s_t, w) (stop-gradient unless ``low_actor_rep_grad``).

Differences from the paper, all inherited from OGBench's implementation (kept for parity):
  * The target value shares the online phi; only the value MLPs are Polyak-averaged, and the target
    moves towards the pre-step online parameters (a one-step lag).
  * Advantages omit the reward term (V(s') - V(s)), and AWR weights are capped at 100.
  * One Adam optimises the sum of the three losses.

Implementation note: phi is computed by an explicit call to the ``goal_rep`` module and passed to
the value and actor modules as their goal input. This makes the single shared set of phi parameters
visible in the code (OGBench reaches the same sharing through Flax module binding).

Logged metrics
  ``value/value_loss``, ``value/advantage_mean`` (the expectile advantage), ``value/v_mean|max|min``;
  ``low_actor/actor_loss``, ``low_actor/adv``, ``low_actor/bc_log_prob``, ``low_actor/mse`` (mean squared
  error of the mean action); ``high_actor/*`` the same for the subgoal representation;
  ``grad/*`` gradient statistics.
"""

from typing import Any

import flax
import flax.linen as nn
import jax
import jax.numpy as jnp
import ml_collections
import optax

from agents.config_bounds import EXPECTILE, SHARED, check_config

from utils.flax_utils import ModuleDict, TrainState, gradient_step, nonpytree_field
from utils.losses import awr_weights, iql_value_loss
from utils.flag_defs import INT32_MAX, Bounds
from utils.networks import GCActor, GCValue, LengthNormalize, MLP, length_normalize


def goal_rep_module(config):
    """phi: [s; g] -> R^rep_dim on the sphere of radius sqrt(rep_dim)."""
    return nn.Sequential([
        MLP((*config['value_hidden_dims'], config['rep_dim']), activate_final=False, layer_norm=config['layer_norm']),
        LengthNormalize(),
    ])


class HIQLAgent(flax.struct.PyTreeNode):
    """Hierarchical implicit Q-learning agent (OGBench interface)."""

    rng: Any
    network: Any
    config: Any = nonpytree_field()

    @classmethod
    def check_config(cls, config):
        """``config`` inside CONFIG_BOUNDS (declared beside get_config below): a one-line ValueError naming the fix."""
        check_config(config, CONFIG_BOUNDS)

    # --- value -----------------------------------------------------------------------------

    def goal_rep(self, observations, goals, params=None, prefix=''):
        return self.network.select(f'{prefix}goal_rep')(jnp.concatenate([observations, goals], axis=-1), params=params)

    def value(self, observations, goals, params=None, target=False, prefix=''):
        """Both ensemble members of V(s, g) (online or target MLP; phi is always the online one)."""
        reps = self.goal_rep(observations, goals, params=params, prefix=prefix)
        name = f'target_{prefix}value' if target else f'{prefix}value'
        return self.network.select(name)(observations, reps, params=params)

    def value_loss(self, batch, grad_params, prefix=''):
        """IQL expectile loss of V on ``value_goals`` (paper Eq. 1)."""
        next_v1_t, next_v2_t = self.value(batch['next_observations'], batch['value_goals'], target=True, prefix=prefix)
        v1_t, v2_t = self.value(batch['observations'], batch['value_goals'], target=True, prefix=prefix)
        v1, v2 = self.value(batch['observations'], batch['value_goals'], params=grad_params, prefix=prefix)
        loss, adv, _ = iql_value_loss(batch['rewards'], batch['masks'], self.config['discount'], next_v1_t, next_v2_t,
                                      v1_t, v2_t, v1, v2, self.config['expectile'])
        v = (v1 + v2) / 2
        return loss, {'value_loss': loss, 'advantage_mean': adv.mean(), 'v_mean': v.mean(), 'v_max': v.max(),
                      'v_min': v.min()}

    def mean_value(self, observations, goals, prefix=''):
        v1, v2 = self.value(observations, goals, prefix=prefix)
        return (v1 + v2) / 2

    # --- policies ----------------------------------------------------------------------------

    def low_actor_advantage(self, batch):
        """V(s_{t+1}, w) - V(s_t, w) for the subgoal w (paper Eq. 3); DreamHIQL overrides this."""
        goals = batch['low_actor_goals']
        return self.mean_value(batch['next_observations'], goals) - self.mean_value(batch['observations'], goals), {}

    def low_actor_loss(self, batch, grad_params):
        """AWR for pi_l(a | s, phi(s, w))."""
        adv, extra = self.low_actor_advantage(batch)
        weights = awr_weights(jax.lax.stop_gradient(adv), self.config['low_alpha'])
        reps = self.low_actor_reps(batch, grad_params)
        dist = self.network.select('low_actor')(batch['observations'], reps, params=grad_params)
        log_prob = dist.log_prob(batch['actions'])
        loss = -(weights * log_prob).mean()
        info = {'actor_loss': loss, 'adv': adv.mean(), 'bc_log_prob': log_prob.mean(),
                'mse': jnp.mean((dist.mode() - batch['actions']) ** 2), 'std': jnp.mean(dist.scale)}
        info.update(extra)
        return loss, info

    def low_actor_reps(self, batch, grad_params):
        reps = self.goal_rep(batch['observations'], batch['low_actor_goals'], params=grad_params)
        return reps if self.config['low_actor_rep_grad'] else jax.lax.stop_gradient(reps)

    def high_actor_loss(self, batch, grad_params):
        """AWR for pi_h(phi(s, s_{t+k}) | s, g) with advantage V(s_{t+k}, g) - V(s_t, g) (paper Eq. 2)."""
        goals = batch['high_actor_goals']
        adv = self.mean_value(batch['high_actor_targets'], goals) - self.mean_value(batch['observations'], goals)
        weights = awr_weights(adv, self.config['high_alpha'])
        dist = self.network.select('high_actor')(batch['observations'], goals, params=grad_params)
        targets = self.goal_rep(batch['observations'], batch['high_actor_targets'])  # frozen phi
        log_prob = dist.log_prob(targets)
        loss = -(weights * log_prob).mean()
        return loss, {'actor_loss': loss, 'adv': adv.mean(), 'bc_log_prob': log_prob.mean(),
                      'mse': jnp.mean((dist.mode() - targets) ** 2), 'std': jnp.mean(dist.scale)}

    # --- update ------------------------------------------------------------------------------

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """Sum of the three losses; ``info`` is namespaced as value/, low_actor/, high_actor/."""
        info = {}
        value_loss, value_info = self.value_loss(batch, grad_params)
        low_loss, low_info = self.low_actor_loss(batch, grad_params)
        high_loss, high_info = self.high_actor_loss(batch, grad_params)
        for prefix, part in (('value', value_info), ('low_actor', low_info), ('high_actor', high_info)):
            info.update({f'{prefix}/{k}': v for k, v in part.items()})
        return value_loss + low_loss + high_loss, info

    def target_updates(self):
        """Names of the modules whose targets follow them (Polyak, ``tau``)."""
        return ('value',)

    @jax.jit
    def update(self, batch):
        """One gradient step on ``total_loss``; a pure function of (agent, batch) -> (agent, info)."""
        return gradient_step(self, batch, target_modules=self.target_updates())

    # --- acting ------------------------------------------------------------------------------

    def subgoal_reps(self, observations, goals, high_seed, temperature):
        """The high level's proposal phi(s, w), renormalised to sqrt(rep_dim)."""
        high_dist = self.network.select('high_actor')(observations, goals, temperature=temperature)
        return length_normalize(high_dist.sample(seed=high_seed), jnp.sqrt(self.config['rep_dim']))

    @jax.jit
    def sample_actions(self, observations, goals=None, seed=None, temperature=1.0):
        """High level proposes a representation; low level acts on it."""
        high_seed, low_seed = jax.random.split(seed)
        reps = self.subgoal_reps(observations, goals, high_seed, temperature)
        low_dist = self.network.select('low_actor')(observations, reps, temperature=temperature)
        return jnp.clip(low_dist.sample(seed=low_seed), -1, 1)

    @jax.jit
    def pick_subgoals(self, observations, goals, candidates, seed=None, temperature=1.0):
        """Per observation, the index of the candidate state w whose phi(s, w) is nearest (largest dot product)
        to the representation that ``sample_actions`` with the same ``seed`` proposes: where the high level
        is heading, as a state (evaluation videos draw it). ``candidates``: (C, obs_dim)."""
        reps = self.subgoal_reps(observations, goals, jax.random.split(seed)[0], temperature)  # (B, d)
        pairs = jnp.broadcast_to(observations[:, None], (*observations.shape[:1], *candidates.shape))
        candidate_reps = self.goal_rep(pairs, jnp.broadcast_to(candidates, pairs.shape))  # (B, C, d)
        return jnp.argmax(jnp.einsum('bd,bcd->bc', reps, candidate_reps), axis=-1)

    # --- construction ------------------------------------------------------------------------

    @classmethod
    def network_defs(cls, config, action_dim):
        """HIQL's modules by name (DreamHIQL adds its own to these)."""
        value = GCValue(hidden_dims=config['value_hidden_dims'], layer_norm=config['layer_norm'], ensemble=True)
        return {
            'goal_rep': goal_rep_module(config),
            'value': value,
            'target_value': value.clone(),
            'low_actor': GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=action_dim,
                                 state_dependent_std=False, const_std=config['const_std']),
            'high_actor': GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=config['rep_dim'],
                                  state_dependent_std=False, const_std=config['const_std']),
        }

    @classmethod
    def example_inputs(cls, ex_observations, ex_goal_reps):
        """One example input per module of :meth:`network_defs`, for ``init``."""
        ex_concat = jnp.concatenate([ex_observations, ex_observations], axis=-1)
        return {
            'goal_rep': (ex_concat,),
            'value': (ex_observations, ex_goal_reps),
            'target_value': (ex_observations, ex_goal_reps),
            'low_actor': (ex_observations, ex_goal_reps),
            'high_actor': (ex_observations, ex_observations),
        }

    @classmethod
    def create(cls, seed, ex_observations, ex_actions, config):
        """``seed``: an int or a PRNG key (so construction can be vmapped over seeds)."""
        cls.check_config(config)
        rng = jax.random.PRNGKey(seed) if isinstance(seed, int) else seed
        rng, init_rng = jax.random.split(rng)
        ex_goal_reps = jnp.zeros((*ex_observations.shape[:-1], config['rep_dim']))
        network_def = ModuleDict(cls.network_defs(config, ex_actions.shape[-1]))
        params = network_def.init(init_rng, **cls.example_inputs(ex_observations, ex_goal_reps))['params']
        # Targets start as exact copies of their online networks.
        for key in list(params):
            if key.startswith('modules_') and key.replace('modules_', 'modules_target_', 1) in params:
                params[key.replace('modules_', 'modules_target_', 1)] = params[key]
        network = TrainState.create(network_def, params, optax.adam(learning_rate=config['lr']))
        return cls(rng, network=network, config=flax.core.FrozenDict(**config))


# The values each get_config() entry may hold (AWR weights exp(alpha * A) are capped at 100, so any alpha >= 0 is
# defined).
CONFIG_BOUNDS = dict(SHARED, **EXPECTILE, high_alpha=Bounds('number', 0), low_alpha=Bounds('number', 0),
                     subgoal_steps=Bounds('integer', 1, INT32_MAX), rep_dim=Bounds('integer', 1))


def get_config():
    config = ml_collections.ConfigDict(
        dict(
            agent_name='hiql',  # Agent name (the key in agents/__init__.py).
            lr=3e-4,  # Learning rate of the single Adam optimiser.
            batch_size=1024,  # Batch size.
            actor_hidden_dims=(512, 512, 512),  # Hidden sizes of both actors.
            value_hidden_dims=(512, 512, 512),  # Hidden sizes of the value and of phi.
            layer_norm=True,  # LayerNorm in the value and phi MLPs.
            discount=0.99,  # Discount; also the geometric goal-offset parameter.
            tau=0.005,  # Polyak rate of the target value.
            expectile=0.7,  # IQL expectile.
            low_alpha=3.0,  # AWR inverse temperature of the low-level actor.
            high_alpha=3.0,  # AWR inverse temperature of the high-level actor.
            subgoal_steps=25,  # Subgoal horizon k.
            rep_dim=10,  # Dimension of the goal representation phi.
            low_actor_rep_grad=False,  # Let the low actor's loss train phi (True for pixels in OGBench).
            const_std=True,  # Constant (1) actor standard deviation.
            discrete=False,  # Discrete actions (not supported by this implementation; kept for config parity).
            encoder=ml_collections.config_dict.placeholder(str),  # Pixel encoder (unused for state tasks).
            # Dataset hyperparameters (read by the samplers, see utils/datasets.py).
            dataset_class='HGCDataset',  # Sampler class.
            value_p_curgoal=0.2,  # Value goals: probability of the current state.
            value_p_trajgoal=0.5,  # Value goals: probability of a future state of the same trajectory.
            value_p_randomgoal=0.3,  # Value goals: probability of a random dataset state.
            value_geom_sample=True,  # Value goals: geometric (True) or uniform future offsets.
            actor_p_curgoal=0.0,  # Actor goals: current state (ignored by HGCDataset, as in OGBench).
            actor_p_trajgoal=1.0,  # Actor goals: future state (ignored by HGCDataset, as in OGBench).
            actor_p_randomgoal=0.0,  # High-level actor goals: probability of a random dataset state.
            actor_geom_sample=False,  # Actor goals: geometric (True) or uniform future offsets.
            gc_negative=True,  # Rewards in {-1, 0} (True) or {0, 1}.
            p_aug=0.0,  # Image augmentation probability (pixels only; unused here).
            frame_stack=ml_collections.config_dict.placeholder(int),  # Frame stacking (unused here).
        )
    )
    return config
