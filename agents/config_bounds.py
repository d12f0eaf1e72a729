"""The agent config entries every agent shares, with the values their mathematics allows.

An agent's ``CONFIG_BOUNDS`` starts from :data:`SHARED` and adds or narrows its own entries; its
``check_config`` (called by main.py before any data is read) judges ``--agent.KEY`` overrides
against them and against the goal mixtures' sum.
"""

from utils.datasets import check_goal_mixture
from utils.flag_defs import INT32_MAX, Bounds, check_entries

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


def check_config(cls, config):
    """Each entry of ``config`` inside ``cls.CONFIG_BOUNDS``, each goal mixture summing to 1, and no option the
    agents keep only for OGBench's config parity (a ValueError naming the entry, the value and what is allowed);
    agents use it as their ``check_config`` classmethod."""
    if config.get('discrete') or config.get('encoder') is not None:
        raise ValueError(f"--agent.discrete={config.get('discrete')} / --agent.encoder={config.get('encoder')}: this "
                         'implementation supports continuous actions and state observations only; leave '
                         '--agent.discrete=False and --agent.encoder unset.')
    check_entries(config, cls.CONFIG_BOUNDS)
    for prefix in ('value', 'actor'):
        if f'{prefix}_p_curgoal' in config:
            check_goal_mixture(config, prefix)
