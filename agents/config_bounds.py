"""The one way an agent's config is checked, and the entries every agent shares with the values they allow.

Each agent file declares ``CONFIG_BOUNDS`` beside its ``get_config()``: :data:`SHARED` plus its own
entries. Its ``check_config`` classmethod calls :func:`check_config` with them (and any rule between
entries); main.py calls it before any data is read, and ``create`` calls it again, so an agent built by
hand refuses the same configs. Each refusal is one ValueError line naming the entry and the fix.
"""

from utils.flag_defs import INT32_MAX, Bounds, check_entries

GOAL_MIXTURE_TOL = 1e-6

PROBABILITY = Bounds('number', 0, 1)

SHARED = dict(
    batch_size=Bounds('integer', 1, INT32_MAX),  # row indices of a batch are int32 in the jitted sampler
    lr=Bounds('number', 0, low_open=True),
    # The samplers draw geometric goal offsets with p = 1 - discount: p = 0 (discount 1) has no offset.
    discount=Bounds('number', 0, 1, high_open=True),
    actor_hidden_dims=Bounds('dims', fix='e.g. --agent.actor_hidden_dims="(256, 256)"'),
    value_hidden_dims=Bounds('dims', fix='e.g. --agent.value_hidden_dims="(256, 256)"'),
    dataset_class=Bounds('one_of', options=('GCDataset', 'HGCDataset')),
    p_aug=PROBABILITY,
    **{f'{who}_p_{goal}': PROBABILITY for who in ('value', 'actor') for goal in ('curgoal', 'trajgoal', 'randomgoal')},
)

# The IQL-style agents (HIQL, GCIVL, GCIQL): an expectile of 0 or 1 weighs one side of the residual by 0.
EXPECTILE = dict(expectile=Bounds('number', 0, 1, low_open=True, high_open=True),
                 tau=Bounds('number', 0, 1, low_open=True))  # a Polyak rate of 0 never moves the target
ACTOR_CHOICE = dict(actor_loss=Bounds('one_of', options=('ddpgbc', 'awr')))


def check_goal_mixture(config, prefix):
    total = config[f'{prefix}_p_curgoal'] + config[f'{prefix}_p_trajgoal'] + config[f'{prefix}_p_randomgoal']
    if abs(total - 1.0) > GOAL_MIXTURE_TOL:
        raise ValueError(f'{prefix}_p_curgoal + {prefix}_p_trajgoal + {prefix}_p_randomgoal must sum to 1 (got {total}).')


def check_config(config, bounds, *rules):
    """No option the agents keep only for OGBench's config parity (discrete actions, pixel encoders), each
    entry of ``config`` inside ``bounds``, each goal mixture summing to 1, then each ``rule(config)`` (which
    raises its own ValueError)."""
    if config.get('discrete') or config.get('encoder') is not None:
        raise ValueError(f"--agent.discrete={config.get('discrete')} / --agent.encoder={config.get('encoder')}: this "
                         'implementation supports continuous actions and state observations only; leave '
                         '--agent.discrete=False and --agent.encoder unset.')
    check_entries(config, bounds)
    for prefix in ('value', 'actor'):
        if f'{prefix}_p_curgoal' in config:
            check_goal_mixture(config, prefix)
    for rule in rules:
        rule(config)
