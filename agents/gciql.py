"""GCIQL: goal-conditioned implicit Q-learning (IQL with Q and V), with OGBench's losses and defaults.

Paper: IQL, Kostrikov, Nair and Levine, "Offline Reinforcement Learning with Implicit Q-Learning"
(ICLR 2022, https://arxiv.org/abs/2110.06169), goal-conditioned as the GCIQL baseline of OGBench
(Park et al., ICLR 2025). Reference implementation: OGBench ``impls/agents/gciql.py``.

What it learns (g = ``value_goals`` for V and Q, ``actor_goals`` for the actor)
  * V(s, g), one MLP: L_V = mean_b[ |tau - 1(u < 0)| u^2 ], u = min_k Q̄_k(s, g, a) - V(s, g),
    against the *target* critic, expectile tau = 0.9.
  * Q_1, Q_2 (an ensemble on ``[s; g; a]``) with Polyak targets Q̄:
    L_Q = mean_b[ (Q_1 - y)^2 + (Q_2 - y)^2 ], y = r + gamma * m * V(s', g) with the *online* V
    (no gradient; there is no target V).
  * pi(a | s, g), ``actor_loss='ddpgbc'`` (default): with mu the policy mean and
    â = clip(mu, -1, 1) (a clipped sample if ``const_std`` is False),
    q = min_k Q_k(s, g, â) (critic frozen, gradient through â),
    L_pi = -mean_b(q) / sg(mean_b|q| + 1e-6) - alpha * mean_b log pi(a | s, g).
    ``actor_loss='awr'``: weights min(exp(alpha * (min_k Q_k(s, g, a) - V(s, g))), 100).

Differences from the IQL paper, all inherited from OGBench (kept for parity)
  * As in IQL's own code, V regresses towards the target critic and Q bootstraps from the online V
    (there is no target V); the two critic losses are *summed* (not averaged) over the members.
  * The default actor is DDPG+BC (Fujimoto and Gu, 2021) with OGBench's normalisation of the Q
    term by sg(mean|Q|) and the BC term weighted by alpha, instead of IQL's AWR extraction
    (available as ``actor_loss='awr'``, weights capped at 100).
  * Targets follow the pre-step online parameters (a one-step lag); one Adam over the sum of losses.

Logged metrics
  ``value/value_loss``, ``value/v_mean|max|min``; ``critic/critic_loss``, ``critic/q_mean|max|min``
  (mean of the two online members on dataset actions); ``actor/actor_loss``, ``actor/bc_log_prob``,
  ``actor/mse`` (mean squared error of the mean action), ``actor/std``; with ddpgbc also
  ``actor/q_loss`` (normalised Q term), ``actor/bc_loss`` (alpha-weighted BC term), ``actor/q_mean``,
  ``actor/q_abs_mean`` (the normaliser); with awr ``actor/adv``; ``grad/*`` gradient statistics.
"""

from typing import Any

import flax
import jax
import jax.numpy as jnp
import ml_collections
import optax

from agents.config_bounds import ACTOR_CHOICE, EXPECTILE, SHARED, check_config

from utils.flax_utils import ModuleDict, TrainState, gradient_step, nonpytree_field, sample_clipped, sum_losses
from utils.losses import awr_weights, ddpgbc_actor_loss, expectile_loss
from utils.flag_defs import Bounds
from utils.networks import GCActor, GCValue


class GCIQLAgent(flax.struct.PyTreeNode):
    """Goal-conditioned implicit Q-learning agent (OGBench interface)."""

    rng: Any
    network: Any
    config: Any = nonpytree_field()

    @classmethod
    def check_config(cls, config):
        """``config`` inside CONFIG_BOUNDS (declared beside get_config below): a one-line ValueError naming the fix."""
        check_config(config, CONFIG_BOUNDS)

    # --- value and critic ----------------------------------------------------------------------

    def value_loss(self, batch, grad_params, rng=None):
        """Expectile regression of V(s, g) towards min_k Q̄_k(s, g, a) (target critic)."""
        obs, goals = batch['observations'], batch['value_goals']
        q1_t, q2_t = self.network.select('target_critic')(obs, goals, batch['actions'])
        q_t = jnp.minimum(q1_t, q2_t)
        v = self.network.select('value')(obs, goals, params=grad_params)
        loss = expectile_loss(q_t - v, q_t - v, self.config['expectile'])
        return loss, {'value_loss': loss, 'v_mean': v.mean(), 'v_max': v.max(), 'v_min': v.min()}

    def critic_loss(self, batch, grad_params, rng=None):
        """Both Q members regress to r + gamma * m * V(s', g) (online V, no gradient); losses summed."""
        goals = batch['value_goals']
        next_v = self.network.select('value')(batch['next_observations'], goals)
        target = batch['rewards'] + self.config['discount'] * batch['masks'] * next_v
        q1, q2 = self.network.select('critic')(batch['observations'], goals, batch['actions'], params=grad_params)
        loss = jnp.mean((q1 - target) ** 2 + (q2 - target) ** 2)
        q = (q1 + q2) / 2
        return loss, {'critic_loss': loss, 'q_mean': q.mean(), 'q_max': q.max(), 'q_min': q.min()}

    # --- policy --------------------------------------------------------------------------------

    def actor_loss(self, batch, grad_params, rng=None):
        """DDPG+BC (default) or AWR on ``actor_goals``."""
        obs, goals, actions = batch['observations'], batch['actor_goals'], batch['actions']
        dist = self.network.select('actor')(obs, goals, params=grad_params)
        log_prob = dist.log_prob(actions)
        info = {'bc_log_prob': log_prob.mean(), 'mse': jnp.mean((dist.mode() - actions) ** 2),
                'std': jnp.mean(dist.scale)}
        if self.config['actor_loss'] == 'awr':
            q1, q2 = self.network.select('critic')(obs, goals, actions)
            adv = jnp.minimum(q1, q2) - self.network.select('value')(obs, goals)
            weights = awr_weights(adv, self.config['alpha'])
            loss = -(weights * log_prob).mean()
            info.update(actor_loss=loss, adv=adv.mean())
            return loss, info
        if self.config['actor_loss'] != 'ddpgbc':
            raise ValueError(f"Unknown actor_loss={self.config['actor_loss']!r}; choose 'ddpgbc' or 'awr'.")
        policy_actions = dist.mode() if self.config['const_std'] else dist.sample(seed=rng)
        policy_actions = jnp.clip(policy_actions, -1, 1)
        q1, q2 = self.network.select('critic')(obs, goals, policy_actions)  # frozen critic, gradient through actions
        q = jnp.minimum(q1, q2)
        loss, q_loss, bc_loss = ddpgbc_actor_loss(q, log_prob, self.config['alpha'])
        info.update(actor_loss=loss, q_loss=q_loss, bc_loss=bc_loss, q_mean=q.mean(), q_abs_mean=jnp.abs(q).mean())
        return loss, info

    # --- update --------------------------------------------------------------------------------

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """Value + critic + actor losses; ``info`` is namespaced as value/, critic/, actor/."""
        rng = self.rng if rng is None else rng
        parts = [('value', self.value_loss), ('critic', self.critic_loss), ('actor', self.actor_loss)]
        return sum_losses(parts, batch, grad_params, rng)

    @jax.jit
    def update(self, batch):
        """One gradient step on ``total_loss``, then the Polyak update of the target critic (pre-step online)."""
        return gradient_step(self, batch, target_modules=('critic',))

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
        value = GCValue(hidden_dims=config['value_hidden_dims'], layer_norm=config['layer_norm'], ensemble=False)
        critic = GCValue(hidden_dims=config['value_hidden_dims'], layer_norm=config['layer_norm'], ensemble=True)
        actor = GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=ex_actions.shape[-1],
                        state_dependent_std=False, const_std=config['const_std'])
        network_def = ModuleDict(dict(value=value, critic=critic, target_critic=critic.clone(), actor=actor))
        ex_sg, ex_sga = (ex_observations, ex_observations), (ex_observations, ex_observations, ex_actions)
        params = network_def.init(init_rng, value=ex_sg, critic=ex_sga, target_critic=ex_sga, actor=ex_sg)['params']
        params['modules_target_critic'] = params['modules_critic']  # the target starts as an exact copy
        network = TrainState.create(network_def, params, optax.adam(learning_rate=config['lr']))
        return cls(rng, network=network, config=flax.core.FrozenDict(**config))


CONFIG_BOUNDS = dict(SHARED, **EXPECTILE, **ACTOR_CHOICE, alpha=Bounds('number', 0))  # what each entry may hold


def get_config():
    config = ml_collections.ConfigDict(
        dict(
            agent_name='gciql',  # Agent name (the key in agents/__init__.py).
            lr=3e-4,  # Learning rate of the single Adam optimiser.
            batch_size=1024,  # Batch size.
            actor_hidden_dims=(512, 512, 512),  # Hidden sizes of the actor.
            value_hidden_dims=(512, 512, 512),  # Hidden sizes of V and of each Q member.
            layer_norm=True,  # LayerNorm in the value and critic MLPs.
            discount=0.99,  # Discount; also the geometric goal-offset parameter.
            tau=0.005,  # Polyak rate of the target critic.
            expectile=0.9,  # IQL expectile.
            actor_loss='ddpgbc',  # Actor loss: 'ddpgbc' (DDPG+BC) or 'awr'.
            alpha=0.3,  # DDPG+BC: weight of the BC term; AWR: inverse temperature.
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
