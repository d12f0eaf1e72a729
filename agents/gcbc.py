"""GCBC: goal-conditioned behavioural cloning, with OGBench's loss and defaults.

Paper: goal-conditioned supervised learning / behavioural cloning with hindsight relabelling
(Lynch et al., 2019, "Learning Latent Plans from Play"; Ghosh et al., 2021, "Learning to Reach Goals
via Iterated Supervised Learning"), as the GCBC baseline of OGBench (Park et al., ICLR 2025,
https://arxiv.org/abs/2410.20092). Reference implementation: OGBench ``impls/agents/gcbc.py``.

What it learns
  A Gaussian policy pi(a | s, g) (constant std 1, no tanh) maximising the log-likelihood of the
  dataset action, with the goal g = ``actor_goals``: a uniformly drawn future state of the same
  trajectory (OGBench's default). With std 1 this is the mean-squared error of the mean action plus
  a constant. There is no value function; ``discount`` only parameterises the (unused) geometric
  value-goal sampler and the ``value_*`` sampler keys are present for interface parity.

Differences from the papers
  * Single-step relabelling with OGBench's goal mixture (no iterated data collection as in GCSL; no
    latent plans as in Play-LMP); one actor, Adam, 1M steps, as in OGBench.

Logged metrics (``actor/``)
  ``actor_loss`` (negative mean log-likelihood), ``bc_log_prob`` (its negative),
  ``mse`` (mean squared error of the mean action), ``std`` (mean policy std); ``grad/*`` gradient
  statistics.
"""

from typing import Any

import flax
import jax
import jax.numpy as jnp
import ml_collections
import optax

from agents.config_bounds import SHARED, check_config

from utils.flax_utils import ModuleDict, TrainState, gradient_step, nonpytree_field, sample_clipped, sum_losses
from utils.networks import GCActor


class GCBCAgent(flax.struct.PyTreeNode):
    """Goal-conditioned behavioural cloning agent (OGBench interface)."""

    rng: Any
    network: Any
    config: Any = nonpytree_field()

    @classmethod
    def check_config(cls, config):
        """``config`` inside CONFIG_BOUNDS (declared beside get_config below): a one-line ValueError naming the fix."""
        check_config(config, CONFIG_BOUNDS)

    # --- loss ----------------------------------------------------------------------------------

    def actor_loss(self, batch, grad_params, rng=None):
        """-mean_b log pi(a | s, g) with g = ``actor_goals``."""
        dist = self.network.select('actor')(batch['observations'], batch['actor_goals'], params=grad_params)
        log_prob = dist.log_prob(batch['actions'])
        loss = -log_prob.mean()
        return loss, {'actor_loss': loss, 'bc_log_prob': log_prob.mean(),
                      'mse': jnp.mean((dist.mode() - batch['actions']) ** 2), 'std': jnp.mean(dist.scale)}

    # --- update --------------------------------------------------------------------------------

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """The actor loss alone; ``info`` is namespaced as actor/."""
        rng = self.rng if rng is None else rng
        return sum_losses([('actor', self.actor_loss)], batch, grad_params, rng)

    @jax.jit
    def update(self, batch):
        """One gradient step on ``total_loss``; a pure function of (agent, batch) -> (agent, info)."""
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
        actor = GCActor(hidden_dims=config['actor_hidden_dims'], action_dim=ex_actions.shape[-1],
                        state_dependent_std=False, const_std=config['const_std'])
        network_def = ModuleDict(dict(actor=actor))
        params = network_def.init(init_rng, actor=(ex_observations, ex_observations))['params']
        network = TrainState.create(network_def, params, optax.adam(learning_rate=config['lr']))
        return cls(rng, network=network, config=flax.core.FrozenDict(**config))


CONFIG_BOUNDS = SHARED  # the values each get_config() entry may hold


def get_config():
    config = ml_collections.ConfigDict(
        dict(
            agent_name='gcbc',  # Agent name (the key in agents/__init__.py).
            lr=3e-4,  # Learning rate of Adam.
            batch_size=1024,  # Batch size.
            actor_hidden_dims=(512, 512, 512),  # Hidden sizes of the actor.
            discount=0.99,  # Discount (only the geometric goal-offset parameter; unused with these goal keys).
            const_std=True,  # Constant (1) actor standard deviation.
            discrete=False,  # Discrete actions (not supported by this implementation; kept for config parity).
            encoder=ml_collections.config_dict.placeholder(str),  # Pixel encoder (unused for state tasks).
            # Dataset hyperparameters (read by the samplers, see utils/datasets.py).
            dataset_class='GCDataset',  # Sampler class.
            value_p_curgoal=0.0,  # Value goals: probability of the current state (unused: no value).
            value_p_trajgoal=1.0,  # Value goals: probability of a future state of the trajectory (unused).
            value_p_randomgoal=0.0,  # Value goals: probability of a random dataset state (unused).
            value_geom_sample=False,  # Value goals: geometric (True) or uniform future offsets (unused).
            actor_p_curgoal=0.0,  # Actor goals: probability of the current state.
            actor_p_trajgoal=1.0,  # Actor goals: probability of a future state of the same trajectory.
            actor_p_randomgoal=0.0,  # Actor goals: probability of a random dataset state.
            actor_geom_sample=False,  # Actor goals: geometric (True) or uniform future offsets.
            gc_negative=True,  # Rewards in {-1, 0} (True) or {0, 1} (unused: GCBC has no rewards).
            p_aug=0.0,  # Image augmentation probability (pixels only; unused here).
            frame_stack=ml_collections.config_dict.placeholder(int),  # Frame stacking (unused here).
        )
    )
    return config
