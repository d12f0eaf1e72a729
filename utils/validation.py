"""Input checks at the edge of ``main.py``: every problem the user can fix is one line, exit code 2.

:class:`UserError` carries such a line; :func:`fail` prints it as ``error: ...`` on stderr and
exits. Internal bugs are not caught here and keep their traceback. ``docs/errors.md`` lists the cases.
"""

import importlib.util
import os
import sys


class UserError(Exception):
    """A problem with the command line or the inputs; reported as one line, exit code 2."""


def fail(message, code=2):
    print(f'error: {message}', file=sys.stderr)
    sys.exit(code)


def agent_file_from_argv(argv, default='agents/hiql.py'):
    path = default
    for i, arg in enumerate(argv):
        if arg.startswith('--agent='):
            path = arg.split('=', 1)[1]
        elif arg == '--agent' and i + 1 < len(argv):
            path = argv[i + 1]
    return path


def precheck_agent_flags(argv, explicit_keys):
    """Catch a missing agent file or an unknown ``--agent.KEY`` before absl prints a traceback for it.

    ``explicit_keys``: the ``--agent.KEY`` names given on the command line.
    """
    path = agent_file_from_argv(argv)
    if not os.path.exists(path):
        fail(f'--agent={path}: no such agent config file (choose one of agents/*.py, e.g. --agent=agents/hiql.py).')
    spec = importlib.util.spec_from_file_location('_agent_config_check', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, 'get_config'):
        fail(f'--agent={path} has no get_config(); an agent file ends with one (see agents/hiql.py).')
    known = set(module.get_config().keys())
    for key in sorted(explicit_keys):
        if key not in known:
            fail(f'--agent.{key}: {path} has no config entry {key!r}; known entries: {", ".join(sorted(known))}.')


POSITIVE_RUN_FLAGS = ('train_steps', 'log_interval', 'eval_interval', 'save_interval', 'eval_episodes',
                      'eval_num_envs', 'num_seeds')


def check_run_flags(flags):
    for name in POSITIVE_RUN_FLAGS:
        if getattr(flags, name) <= 0:
            raise UserError(f'--{name} must be > 0 (got {getattr(flags, name)}).')
    if flags.eval_tasks is not None and flags.eval_tasks <= 0:
        raise UserError(f'--eval_tasks must be > 0 (got {flags.eval_tasks}).')
    if flags.resume and flags.overwrite:
        raise UserError('--resume continues a run and --overwrite restarts it: pass only one.')
    if flags.num_seeds > 1 and flags.sampler == 'host':
        raise UserError('--num_seeds > 1 needs --sampler=device.')


# Entries many agents share, with their valid ranges; an agent's own entries are its check_config's job.
SHARED_CONFIG_CHECKS = (('batch_size', lambda v: v > 0, '> 0'), ('lr', lambda v: v > 0, '> 0'),
                        ('discount', lambda v: 0 < v <= 1, 'in (0, 1]'), ('subgoal_steps', lambda v: v > 0, '> 0'),
                        ('expectile', lambda v: 0 < v < 1, 'in (0, 1)'), ('tau', lambda v: 0 < v <= 1, 'in (0, 1]'))


def check_agent_config(config, registry, agent_file):
    """The agent is registered, shared entries are in range, and the agent's own ``check_config`` (if it
    has one) accepts the config; returns the agent class."""
    if config.get('agent_name') not in registry:
        raise UserError(f"Agent config {agent_file} names agent_name={config.get('agent_name')!r}, "
                        f'which is not registered in agents/__init__.py ({sorted(registry)}).')
    for key, ok, what in SHARED_CONFIG_CHECKS:
        if key in config and config[key] is not None and not ok(config[key]):
            raise UserError(f'--agent.{key} must be {what} (got {config[key]}).')
    agent_class = registry[config.agent_name]
    if hasattr(agent_class, 'check_config'):
        try:
            agent_class.check_config(config)
        except ValueError as e:
            raise UserError(str(e)) from None
    return agent_class
