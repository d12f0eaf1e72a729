"""DreamHIQL: HIQL that learns from a near-expert dataset D_high and a very noisy dataset D_low together.

Paper: "DreamExplorations: leveraging suboptimal noisy trajectories in offline RL" (Sections 4.6-5.3,
Algorithm 1). Builds on this project's ``agents/hiql.py`` (OGBench's HIQL). The spec, which settles
the paper's open points, is restated here:

  * Decoupled values (Eqs. 13-14). V_exploit = HIQL's value (ensemble of two, target network,
    expectile loss, goal representation phi_exploit) trained only on D_high batches, goals
    relabelled inside D_high. V_explore = a second value of the same architecture with its own
    parameters, target network and goal representation phi_explore, trained only on D_low batches
    (``batch['suboptimal']``), goals relabelled inside D_low.
  * Novelty ratio (Eq. 15). R(s) = sigmoid(MLP(s)) on the state alone, trained with
    mean_{D_high}(R(s) - A_minus)^2 + mean_{D_low}(R(s) - A_plus)^2. With equal batch sizes its
    minimiser is (p_h(s) A_minus + p_l(s) A_plus) / (p_h(s) + p_l(s)).
  * Mixed value (Eqs. 16-18), for the low-level advantage only:
    V_mix(s, g) = (1 - R(s)) V_exploit(s, g) + R(s) V_explore(s, g), with R evaluated at the state the
    value is evaluated at; A_l = V_mix(s_{t+1}, s_{t+k}) - V_mix(s_t, s_{t+k}). R and both values are
    frozen inside the policy losses. The low-level policy trains on D_high transitions only and is
    conditioned on phi_exploit(s_t, s_{t+k}).
  * High-level policy: unchanged HIQL, on D_high with V_exploit's advantage, predicting phi_exploit.
  * Warm-up (Sec. 5.3, Table 2): for the first ``warmup_steps`` updates V_mix = V_exploit. Default
    (``None``): one pass over D_high, ceil(|D_high| / batch_size), filled in by :meth:`complete_config`
    and written to ``flags.json``; 0 turns warm-up off. Values and R train from step 1 throughout.

Differences from the paper: none intended beyond HIQL's own OGBench details (see agents/hiql.py).
Where the paper is silent we chose: R's MLP has ``novelty_hidden_dims`` (default three layers of
512 like the other networks) with LayerNorm, its loss joins the single summed Adam objective like
every other loss; the D_low batch has the D_high batch size unless ``suboptimal_batch_size`` is set;
the warm-up counter is the update counter (``TrainState.step``), so a restored run continues it.

Mechanism switches (beyond the paper; the defaults are the paper's method, and each alternative
answers one question about where its effect comes from):
  ``mix``: ``value`` (default, Eqs. 16-18) mixes the values, so A_mix contains the cross term
    (R(s_{t+1}) - R(s_t)) (V_explore - V_exploit); ``advantage`` mixes the advantages with one weight
    per transition, (1 - R(s_t)) A_exploit + R(s_t) A_explore, with no cross term.
  ``novelty``: ``learned`` (default, Eq. 15's network) or ``constant``: R(s) = ``novelty_constant`` for
    every state in the mix. The network still trains and is logged (``novelty/*``), so the runs say
    what R would have been.
  ``novelty_input``: ``state`` (default, the whole observation) or ``xy``: R reads only the agent's
    maze position, the observation's first two entries (x, y) in every locomotion maze (PointMaze,
    AntMaze, HumanoidMaze), so it cannot tell a noisy gait from an expert one at the same place.
  ``low_actor_data``: ``high`` (default: D_high transitions only) or ``both``: the low-level policy
    also trains on the D_low batch's transitions (subgoals s_{t+k} inside D_low), with the same
    mixed advantage; the D_low sampler then adds HIQL's actor goals to its batch.

Logged metrics (besides HIQL's ``value/*``, ``low_actor/*``, ``high_actor/*``, which refer to
V_exploit and the two policies):
  ``explore_value/*``: V_explore's loss and value statistics on D_low batches;
  ``novelty/loss``, ``novelty/r_high`` and ``novelty/r_low`` (mean R on D_high and D_low states);
  ``low_actor/r_mean`` (mean R at the low actor's states), ``low_actor/explore_share`` (share of the
  mixed advantage's magnitude that comes from the V_explore terms, mean |R' X' - R X| over
  mean |(1-R') E' - (1-R) E| + mean |R' X' - R X|), ``low_actor/v_exploit_mean``,
  ``low_actor/v_explore_mean``, ``low_actor/adv_exploit``, ``low_actor/adv_mix``,
  ``low_actor/in_warmup`` (1 while the low-level advantage is V_exploit's), and what the low actor
  receives against V_exploit's advantage on the same D_high transitions: ``low_actor/adv_corr``
  (Pearson correlation), ``low_actor/sign_flip`` (share of transitions whose signs differ) and
  ``low_actor/cross_var_share`` (variance of Eq. 18's cross term (R(s_{t+1}) - R(s_t))
  (V_explore - V_exploit)(s_{t+1}) over the received advantage's variance).
"""

from typing import Optional

import flax.linen as nn
import jax
import jax.numpy as jnp
import ml_collections
import numpy as np

from agents.hiql import CONFIG_BOUNDS as HIQL_BOUNDS
from agents.hiql import HIQLAgent, goal_rep_module
from agents.hiql import get_config as hiql_config
from agents.config_bounds import PROBABILITY, check_config
from utils.flag_defs import INT32_MAX, Bounds
from utils.networks import GCValue, MLP

EXPLORE = 'explore_'


class NoveltyNetwork(nn.Module):
    """R(s) in [0, 1]: sigmoid of an MLP on the state alone (its first ``input_dims`` entries, if set)."""

    hidden_dims: tuple
    layer_norm: bool = True
    input_dims: Optional[int] = None

    @nn.compact
    def __call__(self, observations):
        if self.input_dims is not None:
            observations = observations[..., :self.input_dims]
        logits = MLP((*self.hidden_dims, 1), activate_final=False, layer_norm=self.layer_norm)(observations)
        return jax.nn.sigmoid(logits.squeeze(-1))


def novelty_loss(r_high, r_low, a_minus, a_plus):
    """Paper Eq. 15: mean (R - A_minus)^2 on D_high states + mean (R - A_plus)^2 on D_low states."""
    return jnp.mean((r_high - a_minus) ** 2) + jnp.mean((r_low - a_plus) ** 2)


def mix_values(r, v_exploit, v_explore):
    """Paper Eq. 16."""
    return (1 - r) * v_exploit + r * v_explore


def received_advantage_stats(adv, adv_exploit, cross):
    """What the low-level policy receives, against HIQL's advantage on the same transitions: Pearson
    correlation, share of transitions whose signs differ, and the cross term's share of the variance."""
    centred, centred_exploit = adv - adv.mean(), adv_exploit - adv_exploit.mean()
    var, var_exploit = jnp.mean(centred ** 2), jnp.mean(centred_exploit ** 2)
    # the epsilons keep a constant advantage finite (a NaN metric would stop the run as diverged)
    corr = jnp.mean(centred * centred_exploit) / jnp.sqrt(var * var_exploit + 1e-20)
    return {'adv_corr': corr, 'sign_flip': jnp.mean(jnp.sign(adv) != jnp.sign(adv_exploit)),
            'cross_var_share': jnp.var(cross) / (var + 1e-12)}


SWITCHES = dict(mix=('value', 'advantage'), novelty=('learned', 'constant'), novelty_input=('state', 'xy'),
                low_actor_data=('high', 'both'))
LOW_ACTOR_KEYS = ('observations', 'next_observations', 'actions', 'low_actor_goals')
XY = 2  # entries of the observation that hold the agent's (x, y) position in every locomotion maze


def low_actor_batch(batch):
    """The low actor's transitions with the D_low batch's appended (``low_actor_data='both'``)."""
    return {k: jnp.concatenate([batch[k], batch['suboptimal'][k]]) for k in LOW_ACTOR_KEYS}


class DreamHIQLAgent(HIQLAgent):
    """HIQL with decoupled exploit/explore values mixed by a learned novelty ratio (OGBench interface)."""

    # --- losses --------------------------------------------------------------------------------

    def novelty(self, observations, params=None):
        """R(s) of the novelty network (on the whole state, or its maze position with ``novelty_input='xy'``)."""
        return self.network.select('novelty')(observations, params=params)

    def mixing_weight(self, observations):
        """The R(s) the low-level advantage uses: the network's, or ``novelty_constant`` everywhere."""
        if self.config['novelty'] == 'constant':
            return jnp.full(observations.shape[:-1], self.config['novelty_constant'], jnp.float32)
        return self.novelty(observations)

    def novelty_loss(self, batch, grad_params):
        r_high = self.novelty(batch['observations'], params=grad_params)
        r_low = self.novelty(batch['suboptimal']['observations'], params=grad_params)
        loss = novelty_loss(r_high, r_low, self.config['a_minus'], self.config['a_plus'])
        return loss, {'loss': loss, 'r_high': r_high.mean(), 'r_low': r_low.mean()}

    def in_warmup(self):
        """True during updates 1..warmup_steps (``network.step`` is the number of the current update)."""
        return self.network.step <= self.config['warmup_steps']

    def low_actor_advantage(self, batch):
        """V_mix(s_{t+1}, w) - V_mix(s_t, w) on D_high transitions; V_exploit's advantage during warm-up."""
        s_t, s_tp1, w = batch['observations'], batch['next_observations'], batch['low_actor_goals']
        exploit_t, exploit_tp1 = self.mean_value(s_t, w), self.mean_value(s_tp1, w)
        explore_t, explore_tp1 = self.mean_value(s_t, w, prefix=EXPLORE), self.mean_value(s_tp1, w, prefix=EXPLORE)
        r_t = self.mixing_weight(s_t)
        # mix='advantage': one weight per transition (R at s_t on both sides), so no cross term
        r_tp1 = r_t if self.config['mix'] == 'advantage' else self.mixing_weight(s_tp1)
        adv_exploit = exploit_tp1 - exploit_t
        adv_mix = mix_values(r_tp1, exploit_tp1, explore_tp1) - mix_values(r_t, exploit_t, explore_t)
        warm = self.in_warmup()
        adv = jnp.where(warm, adv_exploit, adv_mix)
        # Eq. 18's cross term (R(s_{t+1}) - R(s_t)) (V_explore - V_exploit)(s_{t+1}): what mixing the values
        # adds to mixing the advantages with R(s_t); zero under mix='advantage' and during warm-up.
        cross = jnp.where(warm, 0.0, (r_tp1 - r_t) * (explore_tp1 - exploit_tp1))
        exploit_part = jnp.abs((1 - r_tp1) * exploit_tp1 - (1 - r_t) * exploit_t).mean()
        explore_part = jnp.abs(r_tp1 * explore_tp1 - r_t * explore_t).mean()
        info = {'r_mean': r_t.mean(), 'explore_share': explore_part / (exploit_part + explore_part + 1e-12),
                'v_exploit_mean': exploit_t.mean(), 'v_explore_mean': explore_t.mean(),
                'adv_exploit': adv_exploit.mean(), 'adv_mix': adv_mix.mean(), 'in_warmup': warm.astype(jnp.float32),
                **received_advantage_stats(adv, adv_exploit, cross)}
        return jax.lax.stop_gradient(adv), info

    def low_actor_loss(self, batch, grad_params):
        if self.config['low_actor_data'] == 'both':
            batch = low_actor_batch(batch)
        return super().low_actor_loss(batch, grad_params)

    @jax.jit
    def total_loss(self, batch, grad_params, rng=None):
        """V_exploit (D_high) + V_explore (D_low) + novelty + low actor (D_high) + high actor (D_high)."""
        parts = {
            'value': self.value_loss(batch, grad_params),
            'explore_value': self.value_loss(batch['suboptimal'], grad_params, prefix=EXPLORE),
            'novelty': self.novelty_loss(batch, grad_params),
            'low_actor': self.low_actor_loss(batch, grad_params),
            'high_actor': self.high_actor_loss(batch, grad_params),
        }
        info = {f'{name}/{k}': v for name, (_, part) in parts.items() for k, v in part.items()}
        return sum(loss for loss, _ in parts.values()), info

    def target_updates(self):
        return ('value', f'{EXPLORE}value')

    # --- construction --------------------------------------------------------------------------

    @classmethod
    def network_defs(cls, config, action_dim):
        defs = super().network_defs(config, action_dim)
        explore_value = GCValue(hidden_dims=config['value_hidden_dims'], layer_norm=config['layer_norm'], ensemble=True)
        defs.update({
            f'{EXPLORE}goal_rep': goal_rep_module(config),
            f'{EXPLORE}value': explore_value,
            f'target_{EXPLORE}value': explore_value.clone(),
            'novelty': NoveltyNetwork(hidden_dims=tuple(config['novelty_hidden_dims']), layer_norm=config['layer_norm'],
                                      input_dims=XY if config['novelty_input'] == 'xy' else None),
        })
        return defs

    @classmethod
    def example_inputs(cls, ex_observations, ex_goal_reps):
        inputs = super().example_inputs(ex_observations, ex_goal_reps)
        inputs.update({
            f'{EXPLORE}goal_rep': inputs['goal_rep'],
            f'{EXPLORE}value': inputs['value'],
            f'target_{EXPLORE}value': inputs['target_value'],
            'novelty': (ex_observations,),
        })
        return inputs

    @classmethod
    def check_config(cls, config):
        """HIQL's entries and DreamHIQL's own in range, and a_minus < a_plus (the mix's ramp goes upwards).
        ``warmup_steps=None`` passes: ``create`` refuses it unfilled. main.py calls this before reading data."""
        check_config(config, CONFIG_BOUNDS, ramp_goes_up)

    @staticmethod
    def complete_config(config, high):
        """The data-derived default: warm-up of one pass over D_high, ceil(|D_high| / batch_size)."""
        if config.get('warmup_steps') is None:
            config.warmup_steps = int(np.ceil(high.num_transitions() / config.batch_size))
        return config

    @classmethod
    def create(cls, seed, ex_observations, ex_actions, config):
        cls.check_config(config)
        if config.get('warmup_steps') is None:
            raise ValueError('warmup_steps is unset: main.py fills it from the dataset size (one pass over D_high, '
                             'DreamHIQLAgent.complete_config); pass --agent.warmup_steps=N when building the agent '
                             'by hand.')
        return super().create(seed, ex_observations, ex_actions, config)


def ramp_goes_up(config):
    if not config['a_plus'] > config['a_minus']:
        raise ValueError(f"--agent.a_plus ({config['a_plus']}) must be greater than --agent.a_minus "
                         f"({config['a_minus']}).")


# The values each get_config() entry may hold: HIQL's, and DreamHIQL's own.
CONFIG_BOUNDS = dict(
    HIQL_BOUNDS, a_minus=PROBABILITY, a_plus=PROBABILITY, novelty_constant=PROBABILITY,
    novelty_hidden_dims=Bounds('dims', fix='e.g. --agent.novelty_hidden_dims="(256, 256)"'),
    # None: one pass over D_high, filled in by complete_config once the data is known
    warmup_steps=Bounds('integer', 0, INT32_MAX, optional=True),
    suboptimal_batch_size=Bounds('integer', 1, INT32_MAX, optional=True),
    **{key: Bounds('one_of', options=allowed) for key, allowed in SWITCHES.items()})


def get_config():
    config = hiql_config()  # every HIQL entry, with HIQL's defaults (see agents/hiql.py)
    config.agent_name = 'dream_hiql'  # Agent name (the key in agents/__init__.py).
    config.decoupled_datasets = True  # Feed D_high and D_low separately (batch['suboptimal'] holds D_low).
    config.a_minus = 0.0  # Novelty target A_minus for D_high states (paper: always 0).
    config.a_plus = 0.5  # Novelty target A_plus for D_low states (paper's robust choice; Fig. 3 sweeps 0.1-1.0).
    config.novelty_hidden_dims = (512, 512, 512)  # Hidden sizes of the novelty network R(s).
    # Updates during which V_mix = V_exploit; None = one pass over D_high (ceil(|D_high| / batch_size)); 0 = off.
    config.warmup_steps = ml_collections.config_dict.placeholder(int)
    config.suboptimal_batch_size = ml_collections.config_dict.placeholder(int)  # D_low batch size (None = batch_size).
    # Mechanism switches (module docstring); the defaults are the paper's method.
    config.mix = 'value'  # value: mix V_exploit and V_explore (Eqs. 16-18); advantage: mix the two advantages.
    config.novelty = 'learned'  # learned: R(s) from the novelty network; constant: R(s) = novelty_constant.
    config.novelty_constant = 0.5  # The fixed R of novelty='constant', in [0, 1].
    config.novelty_input = 'state'  # state: R reads the whole observation; xy: only its first two entries (x, y).
    config.low_actor_data = 'high'  # high: low actor on D_high transitions; both: on D_high and D_low.
    return config
