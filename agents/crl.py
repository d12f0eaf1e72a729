"""CRL: contrastive reinforcement learning, with OGBench's losses and defaults.

Paper: Eysenbach, Zhang, Levine and Salakhutdinov, "Contrastive Learning as Goal-Conditioned
Reinforcement Learning" (NeurIPS 2022, https://arxiv.org/abs/2206.07568), as the CRL baseline of
OGBench (Park et al., ICLR 2025). Reference implementation: OGBench ``impls/agents/crl.py``.

What it learns
  * A bilinear critic, an ensemble of two: logit_e(s, a, g) = <phi_e([s; a]), psi_e(g)> / sqrt(latent_dim).
    With ``value_goals`` = geometric future states of the same trajectory (mean offset 1/(1 - gamma)),
    the B x B matrix L_e[i, j] = logit_e(s_i, a_i, g_j) has positives on the diagonal and negatives
    (the other rows' goals) elsewhere; the loss is the binary cross-entropy with label 1(i = j),
    averaged over all B^2 entries and both members (no row softmax).
  * ``actor_loss='ddpgbc'`` (default): q = min_e logit_e(s, â, g) with â = clip(policy mean, -1, 1)
    (critic frozen, gradient through â); L_pi = -mean_b(q) / sg(mean_b|q| + 1e-6) - alpha * BC.
    ``actor_loss='awr'``: a second, single bilinear V(s, g) (phi on s only) trained with the same
    contrastive loss; weights min(exp(alpha * (min_e logit_e(s, a, g) - V(s, g))), 100).

Differences from the CRL paper, all inherited from OGBench (kept for parity)
  * The critic's raw logit serves as Q, as in the paper's actor objective (exp(logit) is the critic's
    estimate of the discounted occupancy ratio); OGBench's first version maximised
    log(max(exp(logit), 1e-6)), the same except for that floor. The actor is DDPG+BC: the Q term is
    normalised by sg(mean|Q|) and a behaviour-cloning term weighted by alpha is added for the
    offline setting.
  * The binary (NCE) cross-entropy is averaged over all B^2 pairs; two critics with the min over
    members in the actor; LayerNorm MLPs with 512-d embeddings; no target networks; one Adam over
    the sum of losses.

Logged metrics
  ``critic/contrastive_loss``, ``critic/logits_pos`` (mean diagonal logit), ``critic/logits_neg``
  (mean off-diagonal logit), ``critic/logits`` (mean of all), ``critic/binary_accuracy`` (fraction of
  entries with sign(logit) matching the label), ``critic/categorical_accuracy`` (fraction of rows whose
  largest logit is the diagonal); with awr the same under ``value/``; ``actor/actor_loss``,
  ``actor/bc_log_prob``, ``actor/mse``, ``actor/std``, with ddpgbc ``actor/q_loss``, ``actor/bc_loss``,
  ``actor/q_mean``, ``actor/q_abs_mean``, with awr ``actor/adv``; ``grad/*`` gradient statistics.
"""

from typing import Any

import flax
import jax
import jax.numpy as jnp
import ml_collections
import optax

from agents.config_bounds import ACTOR_CHOICE, SHARED, check_config

from utils.flax_utils import ModuleDict, TrainState, gradient_step, nonpytree_field, sample_clipped, sum_losses
from utils.losses import awr_weights, contrastive_bce_loss, contrastive_logits, ddpgbc_actor_loss
from utils.flag_defs import Bounds
from utils.networks import GCActor, GCBilinearValue


class CRLAgent(flax.struct.PyTreeNode):
    """Contrastive RL agent (OGBench interface)."""

    rng: Any
    network: Any
    config: Any = nonpytree_field()

    @classmethod
    def check_config(cls, config):
        """``config`` inside CONFIG_BOUNDS (declared beside get_config below): a one-line ValueError naming the fix."""
        check_config(config, CONFIG_BOUNDS)

    # --- critic --------------------------------------------------------------------------------

    def contrastive_loss(self, batch, grad_params, module_name='critic'):
        """B x B binary NCE of ``critic`` (on [s; a]) or ``value`` (on s) against ``value_goals``."""
        actions = batch['actions'] if module_name == 'critic' else None
        _, phi, psi = self.network.select(module_name)(batch['observations'], batch['value_goals'], actions=actions,
                                                       info=True, params=grad_params)
        if phi.ndim == 2:  # the single V has no ensemble axis
            phi, psi = phi[None], psi[None]
        logits = contrastive_logits(phi, psi)  # (E, B, B)
        loss = contrastive_bce_loss(logits)
        eye = jnp.eye(logits.shape[-1])
        diag = jnp.diagonal(logits, axis1=-2, axis2=-1)
        info = {
            'contrastive_loss': loss,
            'logits_pos': diag.mean(),
            'logits_neg': jnp.sum(logits * (1 - eye)) / (logits.shape[0] * logits.shape[-1] * (logits.shape[-1] - 1)),
            'logits': logits.mean(),
            'binary_accuracy': jnp.mean((logits > 0) == (eye > 0)),
            'categorical_accuracy': jnp.mean(jnp.argmax(logits, axis=-1) == jnp.arange(logits.shape[-1])),
        }
        return loss, info

    def critic_loss(self, batch, grad_params, rng=None):
        return self.contrastive_loss(batch, grad_params, 'critic')

    def value_loss(self, batch, grad_params, rng=None):
        """The action-free V's contrastive loss (``actor_loss='awr'`` only)."""
        return self.contrastive_loss(batch, grad_params, 'value')

    # --- policy --------------------------------------------------------------------------------

    def actor_loss(self, batch, grad_params, rng=None):
        """DDPG+BC on the min logit (default) or AWR with advantage min_e logit_e(s, a, g) - V(s, g)."""
        obs, goals, actions = batch['observations'], batch['actor_goals'], batch['actions']
        dist = self.network.select('actor')(obs, goals, params=grad_params)
        log_prob = dist.log_prob(actions)
        info = {'bc_log_prob': log_prob.mean(), 'mse': jnp.mean((dist.mode() - actions) ** 2),
                'std': jnp.mean(dist.scale)}
        if self.config['actor_loss'] == 'awr':
            q1, q2 = self.network.select('critic')(obs, goals, actions=actions)
            adv = jnp.minimum(q1, q2) - self.network.select('value')(obs, goals)
            weights = awr_weights(adv, self.config['alpha'])
            loss = -(weights * log_prob).mean()
            info.update(actor_loss=loss, adv=adv.mean())
            return loss, info
        if self.config['actor_loss'] != 'ddpgbc':
            raise ValueError(f"Unknown actor_loss={self.config['actor_loss']!r}; choose 'ddpgbc' or 'awr'.")
        policy_actions = dist.mode() if self.config['const_std'] else dist.sample(seed=rng)
        policy_actions = jnp.clip(policy_actions, -1, 1)
        q1, q2 = self.network.select('critic')(obs, goals, actions=policy_actions)  # frozen critic
        q = jnp.minimum(q1, q2)
        loss, q_loss, bc_loss = ddpgbc_actor_loss(q, log_prob, self.config['alpha'])
        info.update(actor_loss=loss, q_loss=q_loss, bc_loss=bc_loss, q_mean=q.mean(), q_abs_mean=jnp.abs(q).mean())
        return loss, info

    # --- update --------------------------------------------------------------------------------

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """Critic (+ value for awr) + actor; ``info`` namespaced as critic/, value/, actor/."""
        rng = self.rng if rng is None else rng
        parts = [('critic', self.critic_loss)]
        if self.config['actor_loss'] == 'awr':
            parts.append(('value', self.value_loss))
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
        bilinear = dict(hidden_dims=config['value_hidden_dims'], latent_dim=config['latent_dim'],
                        layer_norm=config['layer_norm'])
        modules = dict(critic=GCBilinearValue(**bilinear, ensemble=True),
                       actor=GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=ex_actions.shape[-1],
                                     state_dependent_std=False, const_std=config['const_std']))
        ex = dict(critic=(ex_observations, ex_observations, ex_actions), actor=(ex_observations, ex_observations))
        if config['actor_loss'] == 'awr':
            modules['value'] = GCBilinearValue(**bilinear, ensemble=False)
            ex['value'] = (ex_observations, ex_observations)
        network_def = ModuleDict(modules)
        params = network_def.init(init_rng, **ex)['params']
        network = TrainState.create(network_def, params, optax.adam(learning_rate=config['lr']))
        return cls(rng, network=network, config=flax.core.FrozenDict(**config))


CONFIG_BOUNDS = dict(SHARED, **ACTOR_CHOICE, alpha=Bounds('number', 0), latent_dim=Bounds('integer', 1))


def get_config():
    config = ml_collections.ConfigDict(
        dict(
            agent_name='crl',  # Agent name (the key in agents/__init__.py).
            lr=3e-4,  # Learning rate of the single Adam optimiser.
            batch_size=1024,  # Batch size (also the number of contrastive candidates per row).
            actor_hidden_dims=(512, 512, 512),  # Hidden sizes of the actor.
            value_hidden_dims=(512, 512, 512),  # Hidden sizes of phi and psi (critic and, for awr, V).
            latent_dim=512,  # Dimension of the phi / psi embeddings.
            layer_norm=True,  # LayerNorm in phi and psi.
            discount=0.99,  # Discount (only the geometric goal-offset parameter: mean offset 1 / (1 - discount)).
            actor_loss='ddpgbc',  # Actor loss: 'ddpgbc' (DDPG+BC) or 'awr' (adds a contrastive V).
            alpha=0.1,  # DDPG+BC: weight of the BC term; AWR: inverse temperature.
            const_std=True,  # Constant (1) actor standard deviation.
            discrete=False,  # Discrete actions (not supported by this implementation; kept for config parity).
            encoder=ml_collections.config_dict.placeholder(str),  # Pixel encoder (unused for state tasks).
            # Dataset hyperparameters (read by the samplers, see utils/datasets.py).
            dataset_class='GCDataset',  # Sampler class.
            value_p_curgoal=0.0,  # Value goals: probability of the current state.
            value_p_trajgoal=1.0,  # Value goals: probability of a future state of the same trajectory (CRL: always).
            value_p_randomgoal=0.0,  # Value goals: probability of a random dataset state.
            value_geom_sample=True,  # Value goals: geometric (True) or uniform future offsets.
            actor_p_curgoal=0.0,  # Actor goals: probability of the current state.
            actor_p_trajgoal=1.0,  # Actor goals: probability of a future state of the same trajectory.
            actor_p_randomgoal=0.0,  # Actor goals: probability of a random dataset state.
            actor_geom_sample=False,  # Actor goals: geometric (True) or uniform future offsets.
            gc_negative=False,  # Rewards in {-1, 0} (True) or {0, 1} (unused: CRL uses no rewards).
            p_aug=0.0,  # Image augmentation probability (pixels only; unused here).
            frame_stack=ml_collections.config_dict.placeholder(int),  # Frame stacking (unused here).
        )
    )
    return config
