"""QRL: quasimetric reinforcement learning, with OGBench's losses and defaults.

Paper: Wang, Torralba, Isola and Zhang, "Optimal Goal-Reaching Reinforcement Learning via
Quasimetric Learning" (ICML 2023, https://arxiv.org/abs/2304.01203), with the IQE quasimetric
(Wang and Isola, ICLR 2022) or MRN (Liu et al., 2022), as the QRL baseline of OGBench (Park et al.,
ICLR 2025). Reference implementation: OGBench ``impls/agents/qrl.py``.

What it learns
  * A shared encoder phi and a quasimetric d(s, g) = d_phi(phi(s), phi(g)) (V = -d). IQE
    (default): phi's ``latent_dim`` outputs form groups of ``dim_per_component`` = 8; each group's
    component is the length of the union of the intervals [x_j, y_j] (x from s, y from g, empty
    where x_j >= y_j); d = sigmoid(a) * mean_c + (1 - sigmoid(a)) * max_c with a learned scalar a
    (init 0). MRN: Euclidean distance on the first half plus max relu difference on the second.
  * Value objective (``value_goals`` are random dataset states, positives the next observation):
    maximise the shaped distance of random pairs, 100 * softplus(5 - d(s, g_rand) / 100), subject
    to relu(d(s, s') - 1)^2 <= eps on transitions, with a multiplier lam = exp(log lam) (init 1):
    L = neg + sg(lam) * pos + lam * (eps - sg(pos)). The same Adam trains phi, a and log lam.
  * ``actor_loss='ddpgbc'`` (default): a residual latent dynamics model z' = phi(s) + f([phi(s); a]),
    trained with mean_b[(d_phi(phi(s'), z') + d_phi(z', phi(s'))) / 2] (gradients into f, phi and a).
    The actor maximises q = -d_phi(phi(s) + f([phi(s); â]), phi(g)) with â = clip(policy mean, -1, 1)
    (phi, f, d frozen; gradient through â), normalised by sg(mean|q|), plus alpha * BC.
    ``actor_loss='awr'``: weights min(exp(alpha * (d(s, g) - d(s', g))), 100); no dynamics model.

Differences from the QRL paper, all inherited from OGBench (kept for parity)
  * The policy is extracted by DDPG+BC through the latent dynamics (or AWR) with a behaviour-cloning
    term weighted by alpha, not by the paper's policy optimisation on the learned Q.
  * The dual variable is a log-parameterised scalar trained by the same Adam step as everything
    else; the shaping constants (100, 5) and the symmetric dynamics loss are OGBench's.
  * ``discount`` is unused: the value has no bootstrapping, and with ``value_p_trajgoal = 0`` the
    geometric goal sampler is never used, so the benchmark's discount override is a no-op.
  * No target networks.

Logged metrics
  ``value/value_loss`` (neg + sg(lam) pos), ``value/dual_loss``, ``value/neg_loss``, ``value/pos_loss``
  (the constraint violation), ``value/d_neg_mean|max|min`` (distance to random goals),
  ``value/d_pos_mean|max|min`` (distance to the next state), ``value/lam``, ``value/iqe_mix`` (IQE only,
  sigmoid(a)); ``dynamics/dynamics_loss`` (ddpgbc); ``actor/actor_loss``, ``actor/bc_log_prob``,
  ``actor/mse``, ``actor/std``, with ddpgbc ``actor/q_loss``, ``actor/bc_loss``, ``actor/q_mean``,
  ``actor/q_abs_mean``, with awr ``actor/adv``; ``grad/*`` gradient statistics.
"""

from typing import Any

import flax
import jax
import jax.numpy as jnp
import ml_collections
import optax

from agents.config_bounds import ACTOR_CHOICE, SHARED, check_config

from utils.flax_utils import ModuleDict, TrainState, gradient_step, nonpytree_field, sample_clipped, sum_losses
from utils.losses import awr_weights, ddpgbc_actor_loss, qrl_value_and_dual_losses
from utils.flag_defs import Bounds
from utils.networks import GCActor, GCIQEValue, GCMRNValue, LatentDynamics, LogParam


def _stats(prefix, x):
    return {f'{prefix}_mean': x.mean(), f'{prefix}_max': x.max(), f'{prefix}_min': x.min()}


class QRLAgent(flax.struct.PyTreeNode):
    """Quasimetric RL agent (OGBench interface)."""

    rng: Any
    network: Any
    config: Any = nonpytree_field()

    @classmethod
    def check_config(cls, config):
        """``config`` inside CONFIG_BOUNDS (declared beside get_config below): a one-line ValueError naming the fix."""
        check_config(config, CONFIG_BOUNDS, iqe_components_divide)

    # --- value ---------------------------------------------------------------------------------

    def value_loss(self, batch, grad_params, rng=None):
        """Constrained quasimetric objective plus the dual term (returned together: one loss)."""
        value = self.network.select('value')
        d_neg = value(batch['observations'], batch['value_goals'], params=grad_params)
        d_pos = value(batch['observations'], batch['next_observations'], params=grad_params)
        lam = self.network.select('lam')(params=grad_params)
        value_loss, dual_loss, neg, pos = qrl_value_and_dual_losses(d_neg, d_pos, lam, self.config['eps'])
        info = {'value_loss': value_loss, 'dual_loss': dual_loss, 'neg_loss': neg, 'pos_loss': pos, 'lam': lam,
                **_stats('d_neg', d_neg), **_stats('d_pos', d_pos)}
        if self.config['quasimetric_type'] == 'iqe':
            info['iqe_mix'] = jax.nn.sigmoid(self.network.params['modules_value']['alpha'])
        return value_loss + dual_loss, info

    def dynamics_loss(self, batch, grad_params, rng=None):
        """Symmetrised quasimetric between the predicted and the encoded next latent (trains f, phi, a)."""
        value = self.network.select('value')
        _, phi_s, phi_next = value(batch['observations'], batch['next_observations'], info=True, params=grad_params)
        pred_next = self.network.select('dynamics')(phi_s, batch['actions'], params=grad_params)
        d_fwd = value(phi_next, pred_next, is_phi=True, params=grad_params)
        d_bwd = value(pred_next, phi_next, is_phi=True, params=grad_params)
        loss = jnp.mean((d_fwd + d_bwd) / 2)
        return loss, {'dynamics_loss': loss}

    # --- policy --------------------------------------------------------------------------------

    def actor_loss(self, batch, grad_params, rng=None):
        """DDPG+BC through the latent dynamics (default) or AWR on ``actor_goals``."""
        obs, goals, actions = batch['observations'], batch['actor_goals'], batch['actions']
        value = self.network.select('value')
        dist = self.network.select('actor')(obs, goals, params=grad_params)
        log_prob = dist.log_prob(actions)
        info = {'bc_log_prob': log_prob.mean(), 'mse': jnp.mean((dist.mode() - actions) ** 2),
                'std': jnp.mean(dist.scale)}
        if self.config['actor_loss'] == 'awr':
            adv = value(obs, goals) - value(batch['next_observations'], goals)  # V(s', g) - V(s, g), V = -d
            weights = awr_weights(adv, self.config['alpha'])
            loss = -(weights * log_prob).mean()
            info.update(actor_loss=loss, adv=adv.mean())
            return loss, info
        if self.config['actor_loss'] != 'ddpgbc':
            raise ValueError(f"Unknown actor_loss={self.config['actor_loss']!r}; choose 'ddpgbc' or 'awr'.")
        policy_actions = dist.mode() if self.config['const_std'] else dist.sample(seed=rng)
        policy_actions = jnp.clip(policy_actions, -1, 1)
        _, phi_s, phi_g = value(obs, goals, info=True)  # frozen encoder
        pred_next = self.network.select('dynamics')(phi_s, policy_actions)  # frozen model, gradient through actions
        q = -value(pred_next, phi_g, is_phi=True)
        loss, q_loss, bc_loss = ddpgbc_actor_loss(q, log_prob, self.config['alpha'])
        info.update(actor_loss=loss, q_loss=q_loss, bc_loss=bc_loss, q_mean=q.mean(), q_abs_mean=jnp.abs(q).mean())
        return loss, info

    # --- update --------------------------------------------------------------------------------

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """Value (+ dual) + dynamics (ddpgbc only) + actor; ``info`` namespaced as value/, dynamics/, actor/."""
        rng = self.rng if rng is None else rng
        parts = [('value', self.value_loss)]
        if self.config['actor_loss'] == 'ddpgbc':
            parts.append(('dynamics', self.dynamics_loss))
        parts.append(('actor', self.actor_loss))
        return sum_losses(parts, batch, grad_params, rng)

    @jax.jit
    def update(self, batch):
        """One gradient step on ``total_loss`` (no target networks)."""
        return gradient_step(self, batch, target_modules=())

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
        if config['quasimetric_type'] == 'iqe':
            value = GCIQEValue(hidden_dims=config['value_hidden_dims'], latent_dim=config['latent_dim'],
                               dim_per_component=config['dim_per_component'], layer_norm=config['layer_norm'])
        elif config['quasimetric_type'] == 'mrn':
            value = GCMRNValue(hidden_dims=config['value_hidden_dims'], latent_dim=config['latent_dim'],
                               layer_norm=config['layer_norm'])
        else:
            raise ValueError(f"Unknown quasimetric_type={config['quasimetric_type']!r}; choose 'iqe' or 'mrn'.")
        modules = dict(value=value, lam=LogParam(init_value=1.0),
                       actor=GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=ex_actions.shape[-1],
                                     state_dependent_std=False, const_std=config['const_std']))
        ex = dict(value=(ex_observations, ex_observations), lam=(), actor=(ex_observations, ex_observations))
        if config['actor_loss'] == 'ddpgbc':
            modules['dynamics'] = LatentDynamics(hidden_dims=config['value_hidden_dims'],
                                                 latent_dim=config['latent_dim'], layer_norm=config['layer_norm'])
            ex['dynamics'] = (jnp.zeros((*ex_observations.shape[:-1], config['latent_dim'])), ex_actions)
        network_def = ModuleDict(modules)
        params = network_def.init(init_rng, **ex)['params']
        network = TrainState.create(network_def, params, optax.adam(learning_rate=config['lr']))
        return cls(rng, network=network, config=flax.core.FrozenDict(**config))



def iqe_components_divide(config):
    """IQE splits phi into groups of dim_per_component."""
    if config['quasimetric_type'] == 'iqe' and config['latent_dim'] % config['dim_per_component']:
        raise ValueError(f"--agent.latent_dim ({config['latent_dim']}) must be a multiple of "
                         f"--agent.dim_per_component ({config['dim_per_component']}): IQE splits phi into groups.")


# The values each get_config() entry may hold; eps is the tolerance of the constraint relu(d - 1)^2 <= eps: at 0
# the multiplier grows without end.
CONFIG_BOUNDS = dict(SHARED, **ACTOR_CHOICE, alpha=Bounds('number', 0), latent_dim=Bounds('integer', 1),
                     dim_per_component=Bounds('integer', 1), eps=Bounds('number', 0, low_open=True),
                     quasimetric_type=Bounds('one_of', options=('iqe', 'mrn')))


def get_config():
    config = ml_collections.ConfigDict(
        dict(
            agent_name='qrl',  # Agent name (the key in agents/__init__.py).
            lr=3e-4,  # Learning rate of the single Adam optimiser (also trains log lam and the IQE mix).
            batch_size=1024,  # Batch size.
            actor_hidden_dims=(512, 512, 512),  # Hidden sizes of the actor.
            value_hidden_dims=(512, 512, 512),  # Hidden sizes of the encoder phi and of the latent dynamics.
            quasimetric_type='iqe',  # Quasimetric: 'iqe' or 'mrn'.
            latent_dim=512,  # Latent dimension of phi (and of the dynamics model).
            dim_per_component=8,  # IQE coordinates per component (fixed at 8 inside OGBench's value network).
            layer_norm=True,  # LayerNorm in phi and in the dynamics MLP.
            discount=0.99,  # Discount (unused by QRL's losses; only the geometric goal-offset parameter).
            eps=0.05,  # Tolerance of the transition constraint mean relu(d(s, s') - 1)^2 <= eps.
            actor_loss='ddpgbc',  # Actor loss: 'ddpgbc' (through the latent dynamics) or 'awr'.
            alpha=0.003,  # DDPG+BC: weight of the BC term; AWR: inverse temperature.
            const_std=True,  # Constant (1) actor standard deviation.
            discrete=False,  # Discrete actions (not supported by this implementation; kept for config parity).
            encoder=ml_collections.config_dict.placeholder(str),  # Pixel encoder (unused for state tasks).
            # Dataset hyperparameters (read by the samplers, see utils/datasets.py).
            dataset_class='GCDataset',  # Sampler class.
            value_p_curgoal=0.0,  # Value goals: probability of the current state.
            value_p_trajgoal=0.0,  # Value goals: probability of a future state of the same trajectory.
            value_p_randomgoal=1.0,  # Value goals: probability of a random dataset state (QRL: always).
            value_geom_sample=True,  # Value goals: geometric (True) or uniform future offsets (unused here).
            actor_p_curgoal=0.0,  # Actor goals: probability of the current state.
            actor_p_trajgoal=1.0,  # Actor goals: probability of a future state of the same trajectory.
            actor_p_randomgoal=0.0,  # Actor goals: probability of a random dataset state.
            actor_geom_sample=False,  # Actor goals: geometric (True) or uniform future offsets.
            gc_negative=False,  # Rewards in {-1, 0} (True) or {0, 1} (unused: QRL uses no rewards).
            p_aug=0.0,  # Image augmentation probability (pixels only; unused here).
            frame_stack=ml_collections.config_dict.placeholder(int),  # Frame stacking (unused here).
        )
    )
    return config
