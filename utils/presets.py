"""Named run presets: documented overrides for machines smaller than the paper's GPU.

A preset sets agent config entries and run flags *only where the command line does not*: an
explicit ``--agent.batch_size=...`` or ``--train_steps=...`` always wins. The resolved values are
written to the run's ``flags.json``. Agent defaults stay the paper's (``--preset=none``).

* ``cpu``: the documented small setting of every committed CPU result (README, "Training"); a HIQL
  run on pointmaze-medium takes about 10 minutes on 2 idle cores; evaluation as the benchmark (50 episodes).
* ``cpu_long``: the ``cpu`` preset trained five times longer (250k updates, an evaluation every 25k): how
  the comparison moves with training length; an AntMaze cell takes about 3-4 hours two at a time.
* ``tiny``: seconds-long smoke runs for tests and CI; it learns nothing useful.
"""

from utils.agent_flag import overridden_keys

PRESETS = {
    'none': dict(agent={}, run={}),
    'cpu': dict(
        agent=dict(batch_size=256, actor_hidden_dims=(256, 256), value_hidden_dims=(256, 256),
                   novelty_hidden_dims=(256, 256)),
        run=dict(train_steps=50_000, log_interval=1_000, eval_interval=25_000, save_interval=50_000,
                 eval_episodes=50),
    ),
    'tiny': dict(
        agent=dict(batch_size=32, actor_hidden_dims=(32, 32), value_hidden_dims=(32, 32),
                   novelty_hidden_dims=(32, 32)),
        run=dict(train_steps=40, log_interval=10, eval_interval=20, save_interval=40, eval_episodes=2),
    ),
}

# The CPU preset's networks and evaluation, trained five times longer.
PRESETS['cpu_long'] = dict(agent=dict(PRESETS['cpu']['agent']),
                           run=dict(PRESETS['cpu']['run'], train_steps=250_000, save_interval=250_000))


def apply_agent_preset(name, config, explicit=()):
    """Set preset ``name``'s agent entries that ``config`` has and ``explicit`` does not name, in place.

    Returns ``{key: value}`` of what it set. Agents without a given entry (e.g. no novelty network)
    keep their config as it is. Checks ``name`` first, so ``apply_preset`` fails before touching a flag.
    """
    if name not in PRESETS:
        raise ValueError(f'Unknown --preset={name!r}; choose one of {sorted(PRESETS)}.')
    changed = {}
    for key, value in PRESETS[name]['agent'].items():
        if key not in explicit and key in config:
            config[key] = value
            changed[key] = value
    return changed


def apply_preset(name, config, flag_values):
    """Apply preset ``name`` in place to the agent ``config`` and the absl ``flag_values`` (entries and flags the
    command line sets are kept); returns what changed."""
    changed = {f'agent.{k}': v for k, v in apply_agent_preset(name, config, overridden_keys(flag_values)).items()}
    for key, value in PRESETS[name]['run'].items():
        if not flag_values[key].present:
            flag_values[key].value = value
            changed[key] = value
    return changed
