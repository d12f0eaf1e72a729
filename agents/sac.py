"""SAC: soft actor-critic (Haarnoja et al., 2018), as OGBench uses it to train its locomotion experts.

Paper: https://arxiv.org/abs/1812.05905 (SAC with a learned temperature). Reference implementation:
OGBench ``impls/agents/sac.py``. It is an *online, non-goal-conditioned* agent: the observation is
whatever the environment returns (for the experts, the body state without x-y plus a commanded
direction, see ``data_gen/online_envs.py``) and ``goals`` is unused. It is therefore not registered
in ``agents/__init__.py``; ``data_gen/train_expert.py`` and ``data_gen/generate_locomaze.py`` import it
directly.

What it learns (batch keys ``observations``, ``actions``, ``rewards``, ``masks``, ``next_observations``)
  * Q_1, Q_2 on ``[s; a]`` (one 2-member ensemble, LayerNorm per ``layer_norm``) with Polyak targets
    Q̄: with a' ~ pi(. | s') and its log-probability l',
    y = r + gamma * m * (Q̄'(s', a') - alpha * l'), Q̄' = min_k Q̄_k (``min_q``) or the mean;
    L_Q = mean over both members and the batch of (Q_k(s, a) - y)^2.
  * pi(a | s): a tanh-squashed Gaussian with state-dependent log-std (clipped to [-5, 2]) and both
    output layers initialised with scale 0.01 (no LayerNorm in the actor, whatever ``layer_norm``
    says). With a reparameterised sample ã ~ pi(. | s) and log-probability l,
    L_pi = mean_b[ alpha * l - Q(s, ã) ], Q = min_k Q_k or the mean (critic and alpha frozen).
  * The entropy coefficient alpha = exp(log alpha), log alpha initialised at 0:
    L_alpha = alpha * (H - H_target), H = -mean_b sg(l), H_target = ``target_entropy`` or, when that
    is unset, -``target_entropy_multiplier`` * action_dim (-0.5 * |A|; filled in by ``create``).
  * One Adam over L_Q + L_pi + L_alpha; then the target critic moves towards the *pre-step* online
    critic with rate ``tau`` (OGBench's one-step lag, ``utils.flax_utils.target_update``).

Differences from the paper (Haarnoja et al. 2018b; all inherited from OGBench, kept for parity)
  * The two critic losses are averaged; the paper trains each Q on its own loss (a sum). Only the
    critic's parameters see this loss and Adam rescales per parameter, so the factor 1/2 matters
    little.
  * One Adam with one learning rate (1e-4) for critic, actor and temperature, instead of three
    optimisers at 3e-4.
  * Target entropy -0.5 * |A| (the paper: -|A|); ``min_q=False`` (the humanoid expert) replaces the
    clipped double-Q minimum by the mean of the two critics.
  * The target critic lags one step (Polyak towards the pre-step online critic).

SimBa switches (not OGBench's; off by default, so OGBench's parameter tree and numbers are unchanged)
  * ``critic_blocks`` / ``actor_blocks`` > 0 replace the critic's / actor's MLP by SimBa's residual
    network (Lee et al., 2025, ``utils.networks.ResidualMLP``) of width ``value_hidden_dims[0]`` /
    ``actor_hidden_dims[0]``: embedding, pre-LayerNorm blocks with a 4x inner width, final LayerNorm.
  * ``obs_norm``: every network sees (s - mean) / std, clipped to +-10, with mean and std of the
    random-action warm-up buffer (set once by ``with_obs_stats`` when updates start, then frozen; kept in
    the parameters as ``modules_obs_norm``). SimBa keeps running statistics instead; frozen ones keep
    a checkpoint's actions independent of the buffer it was trained on.

Interface note: ``alpha_loss`` takes the actor loss's (stop-gradient) log-probabilities instead of
``(batch, grad_params, rng)``, so the actor is evaluated once per update rather than twice.

Logged metrics
  ``critic/critic_loss``, ``critic/q_mean|max|min`` (mean of the two online members on buffer
  actions); ``actor/actor_loss``, ``actor/entropy`` (-mean log pi of the sampled actions, nats),
  ``actor/q`` (the Q term), ``actor/std`` (mean pre-tanh std); ``alpha/alpha``, ``alpha/alpha_loss``,
  ``alpha/entropy_gap`` (H - H_target); ``grad/*`` gradient statistics.
"""

import functools
from typing import Any

import flax
import jax
import jax.numpy as jnp
import ml_collections
import optax

from agents.config_bounds import SHARED, check_config
from utils.flag_defs import Bounds
from utils.flax_utils import ModuleDict, TrainState, gradient_step, nonpytree_field
from utils.networks import GCActor, GCValue, LogParam, ObsNorm

OBS_CLIP = 10.0  # normalised inputs are clipped to +-10 std (states far outside the warm-up buffer's)


def resolve_target_entropy(config, action_dim):
    """``target_entropy`` if set, else -``target_entropy_multiplier`` * action_dim (OGBench: -0.5 |A|)."""
    if config.get('target_entropy') is not None:
        return float(config['target_entropy'])
    return -float(config['target_entropy_multiplier']) * action_dim


class SACAgent(flax.struct.PyTreeNode):
    """Soft actor-critic agent (OGBench interface; ``goals`` arguments are accepted and ignored)."""

    rng: Any
    network: Any
    config: Any = nonpytree_field()

    @classmethod
    def check_config(cls, config):
        """``config`` inside CONFIG_BOUNDS (declared beside get_config below): a one-line ValueError naming the fix."""
        check_config(config, CONFIG_BOUNDS, log_std_range_ordered)

    def _inputs(self, observations):
        """The networks' input: the observation, normalised by the frozen buffer statistics with ``obs_norm``."""
        if not self.config['obs_norm']:
            return observations
        return jnp.clip(self.network.select('obs_norm')(observations), -OBS_CLIP, OBS_CLIP)

    def with_obs_stats(self, observations):
        """The agent with ``obs_norm``'s mean and std set from ``observations`` (N, obs_dim), e.g. the random-action
        warm-up buffer; the std is floored at 1e-2 so near-constant inputs are not blown up."""
        observations = jnp.asarray(observations, jnp.float32)
        stats = {'mean': observations.mean(axis=0), 'std': jnp.maximum(observations.std(axis=0), 1e-2)}
        params = dict(self.network.params)
        params['modules_obs_norm'] = stats
        return self.replace(network=self.network.replace(params=params))

    def _reduce_q(self, qs):
        """min over the two members (``min_q``) or their mean; ``qs`` has the members on axis 0."""
        return qs.min(axis=0) if self.config['min_q'] else qs.mean(axis=0)

    # --- critic ----------------------------------------------------------------------------

    def critic_loss(self, batch, grad_params, rng):
        """Soft Bellman regression of both members towards the target-critic backup."""
        observations, next_observations = self._inputs(batch['observations']), self._inputs(batch['next_observations'])
        next_dist = self.network.select('actor')(next_observations)
        next_actions, next_log_probs = next_dist.sample_and_log_prob(seed=rng)
        next_q = self._reduce_q(self.network.select('target_critic')(next_observations, None, next_actions))
        alpha = self.network.select('alpha')()  # frozen here
        target = batch['rewards'] + self.config['discount'] * batch['masks'] * next_q
        if self.config['backup_entropy']:
            target = target - self.config['discount'] * batch['masks'] * alpha * next_log_probs
        qs = self.network.select('critic')(observations, None, batch['actions'], params=grad_params)
        loss = jnp.mean((qs - target[None]) ** 2)  # mean over members and batch
        q = qs.mean(axis=0)
        return loss, {'critic_loss': loss, 'q_mean': q.mean(), 'q_max': q.max(), 'q_min': q.min()}

    # --- actor and temperature ---------------------------------------------------------------

    def actor_loss(self, batch, grad_params, rng):
        """Reparameterised soft policy improvement through the frozen critic; alpha frozen."""
        observations = self._inputs(batch['observations'])
        dist = self.network.select('actor')(observations, params=grad_params)
        actions, log_probs = dist.sample_and_log_prob(seed=rng)
        q = self._reduce_q(self.network.select('critic')(observations, None, actions))
        alpha = self.network.select('alpha')()
        loss = jnp.mean(alpha * log_probs - q)
        return loss, {'actor_loss': loss, 'entropy': -log_probs.mean(), 'q': q.mean(), 'std': dist.scale.mean(),
                      'log_probs': jax.lax.stop_gradient(log_probs)}

    def alpha_loss(self, log_probs, grad_params):
        """alpha * (H - H_target) with H = -mean sg(log pi): alpha falls when entropy is above target."""
        alpha = self.network.select('alpha')(params=grad_params)
        entropy_gap = -jnp.mean(log_probs) - self.config['target_entropy']
        loss = alpha * entropy_gap
        return loss, {'alpha_loss': loss, 'alpha': alpha, 'entropy_gap': entropy_gap}

    # --- update ------------------------------------------------------------------------------

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """L_Q + L_pi + L_alpha; ``info`` is namespaced as critic/, actor/, alpha/."""
        rng = self.rng if rng is None else rng
        critic_rng, actor_rng = jax.random.split(rng)
        critic_loss, critic_info = self.critic_loss(batch, grad_params, critic_rng)
        actor_loss, actor_info = self.actor_loss(batch, grad_params, actor_rng)
        log_probs = actor_info.pop('log_probs')
        alpha_loss, alpha_info = self.alpha_loss(log_probs, grad_params)
        info = {}
        for prefix, part in (('critic', critic_info), ('actor', actor_info), ('alpha', alpha_info)):
            info.update({f'{prefix}/{k}': v for k, v in part.items()})
        return critic_loss + actor_loss + alpha_loss, info

    @jax.jit
    def update(self, batch):
        """One gradient step on ``total_loss``, then the Polyak update of the target critic (pre-step online)."""
        return gradient_step(self, batch, target_modules=('critic',))

    # --- acting ------------------------------------------------------------------------------

    @jax.jit
    def sample_actions(self, observations, goals=None, seed=None, temperature=1.0):
        """tanh(mean + temperature * std * noise), clipped to [-1, 1]; temperature 0 gives tanh(mean)."""
        dist = self.network.select('actor')(self._inputs(observations), temperature=temperature)
        return jnp.clip(dist.sample(seed=seed), -1, 1)

    # --- construction ------------------------------------------------------------------------

    @classmethod
    def create(cls, seed, ex_observations, ex_actions, config):
        """``seed``: an int or a PRNG key. Fills ``target_entropy`` (when unset) from the action dimension."""
        cls.check_config(config)
        rng = jax.random.PRNGKey(seed) if isinstance(seed, int) else seed
        rng, init_rng = jax.random.split(rng)
        action_dim = ex_actions.shape[-1]
        config = dict(config)
        config['target_entropy'] = resolve_target_entropy(config, action_dim)
        network_def, tx = _network_and_optimizer(tuple(sorted(config.items())), action_dim)
        ex_sa = (ex_observations, None, ex_actions)
        examples = dict(critic=ex_sa, target_critic=ex_sa, actor=(ex_observations,), alpha=())
        if config['obs_norm']:
            examples['obs_norm'] = (ex_observations,)
        params = network_def.init(init_rng, **examples)['params']
        params['modules_target_critic'] = params['modules_critic']  # the target starts as an exact copy
        network = TrainState.create(network_def, params, tx)
        return cls(rng, network=network, config=flax.core.FrozenDict(**config))


@functools.lru_cache(maxsize=8)
def _network_and_optimizer(config_items, action_dim):
    """The module tree and the optimiser for a config, built once per (config, action_dim).

    They sit in the agent's static (non-pytree) fields, which jax.jit compares by identity; sharing
    them lets every agent of one config reuse the compiled ``update`` / ``sample_actions`` (several
    agents per process: resumed runs, tests, loading an expert next to a training run).
    """
    config = dict(config_items)
    critic = GCValue(hidden_dims=config['value_hidden_dims'], layer_norm=config['layer_norm'], ensemble=True,
                     residual_blocks=config['critic_blocks'])
    actor = GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=action_dim,
                    log_std_min=config['log_std_min'], log_std_max=config['log_std_max'],
                    tanh_squash=config['tanh_squash'], state_dependent_std=config['state_dependent_std'],
                    const_std=False, final_fc_init_scale=config['actor_fc_scale'], layer_norm=False,
                    residual_blocks=config['actor_blocks'])
    alpha = LogParam(init_value=config['init_temperature'])
    modules = dict(critic=critic, target_critic=critic.clone(), actor=actor, alpha=alpha)
    if config['obs_norm']:
        modules['obs_norm'] = ObsNorm()
    network_def = ModuleDict(modules)
    return network_def, optax.adam(learning_rate=config['lr'])


def log_std_range_ordered(config):
    if not config['log_std_min'] < config['log_std_max']:
        raise ValueError(f"--agent.log_std_min ({config['log_std_min']}) must be below --agent.log_std_max "
                         f"({config['log_std_max']}).")


# The values each get_config() entry may hold. Online, with no goal sampler, a discount of 1 is defined (the
# critic bootstraps through terminal masks).
CONFIG_BOUNDS = dict(SHARED, discount=Bounds('number', 0, 1), tau=Bounds('number', 0, 1, low_open=True),
                     actor_fc_scale=Bounds('number', 0, low_open=True), log_std_min=Bounds('number'),
                     log_std_max=Bounds('number'), target_entropy=Bounds('number', optional=True),
                     target_entropy_multiplier=Bounds('number'), critic_blocks=Bounds('integer', 0, 16),
                     actor_blocks=Bounds('integer', 0, 16), init_temperature=Bounds('number', 0, low_open=True))


def get_config():
    config = ml_collections.ConfigDict(
        dict(
            agent_name='sac',  # Agent name (not in agents/__init__.py: SAC only trains data-collection experts).
            lr=1e-4,  # Learning rate of the single Adam optimiser (critic, actor and alpha).
            batch_size=256,  # Batch size.
            actor_hidden_dims=(256, 256),  # Actor hidden sizes.
            value_hidden_dims=(256, 256),  # Critic hidden sizes (humanoid expert: (1024, 1024, 1024)).
            layer_norm=False,  # LayerNorm in the critic only; the actor never has one (humanoid expert: True).
            discount=0.99,  # Discount.
            tau=0.005,  # Polyak rate of the target critic.
            tanh_squash=True,  # Squash actor samples with tanh (log-prob change-of-variables included).
            state_dependent_std=True,  # Log-std from a head on the actor's features (not a free vector).
            actor_fc_scale=0.01,  # Init scale of the actor's mean and log-std output layers.
            log_std_min=-5.0,  # Lower clip of the actor's log-std.
            log_std_max=2.0,  # Upper clip of the actor's log-std.
            min_q=True,  # Min (True) or mean (False) of the two critics in targets and actor (humanoid: False).
            backup_entropy=True,  # Subtract gamma * m * alpha * log pi(a'|s') in the critic target.
            init_temperature=1.0,  # alpha at initialisation (OGBench: 1; SimBa: 0.01).
            target_entropy=ml_collections.config_dict.placeholder(float),  # Entropy target; None: set by create.
            target_entropy_multiplier=0.5,  # target_entropy = -multiplier * action_dim when unset.
            # SimBa switches (not OGBench's; 0 / False is OGBench's SAC). Blocks > 0: a residual network of width
            # value_hidden_dims[0] (actor: actor_hidden_dims[0]) with that many pre-LayerNorm blocks.
            critic_blocks=0,  # Residual blocks of the critic (0: the MLP of value_hidden_dims).
            actor_blocks=0,  # Residual blocks of the actor (0: the MLP of actor_hidden_dims).
            obs_norm=False,  # Normalise inputs by mean/std of the random-action warm-up buffer, frozen after it.
        )
    )
    return config
