"""The ``--agent`` flag: an ml_collections config file with ``--agent.KEY=VALUE`` overrides, read once.

ml_collections reads the file when the flag is defined (the default file) or parsed (one named by
``--agent=``); a missing file, a file without ``get_config()`` and an unknown ``--agent.KEY`` would each
end in its traceback. Here each is one ``error:`` line naming the fix (exit code 2), and
:func:`overridden_keys` tells a preset which entries the command line set, from the flag itself.
"""

import difflib
import os
import sys

from absl import flags
from ml_collections import config_flags

from utils.validation import fail, one_line_flags_parser


def _unknown_key_line(argv, path):
    """The unknown-key line: the first ``--agent.KEY`` of ``argv`` that ``path``'s config lacks, the nearest
    entry and the file's entries (the file is read again only on this error path)."""
    given = [arg.split('=', 1)[0][len('--agent.'):] for arg in argv if arg.startswith('--agent.')]
    try:
        known = sorted(config_flags.config_flags._LoadConfigModule('agent_entries', path).get_config())
    except Exception:  # noqa: BLE001 (the listing is a courtesy; the line names the key either way)
        known = None
    unknown = [key for key in given if known is None or key.split('.', 1)[0] not in known] or given or ['?']
    key = unknown[0].split('.', 1)[0]
    near = difflib.get_close_matches(key, known or [], n=1, cutoff=0.8)
    return (f'--agent.{key}: {path} has no config entry {key!r}' + (f' (did you mean {near[0]!r}?)' if near else '')
            + f"; known entries: {', '.join(known) if known else f'see get_config() in {path}'}.")


def _agent_file_line(path, error):
    if not os.path.exists(path):
        return f'--agent={path}: no such agent config file (choose one of agents/*.py, e.g. --agent=agents/hiql.py).'
    cause = ' '.join(str(error.__cause__ or error).split())[:300]
    return (f'--agent={path} could not be read as an agent config ({cause}); an agent file defines get_config() '
            '(see agents/hiql.py).')


def define_agent_flag(default, flag_values=flags.FLAGS):
    """``--agent`` (default ``default``); an unknown ``--agent.KEY`` of the default file is one line here."""
    try:
        config_flags.DEFINE_config_file('agent', default, lock_config=False, flag_values=flag_values)
    except (KeyError, AttributeError):
        fail(_unknown_key_line(sys.argv, default))
    except Exception as e:  # noqa: BLE001 (the default file itself fails to load)
        fail(_agent_file_line(default, e))


def _named_file(argv, flag_values):
    """The file ``--agent`` names in ``argv`` (its default when none): only for the line of a failed parse, when
    ml_collections has not recorded it."""
    path = flag_values['agent'].default_as_str.strip("'")
    for i, arg in enumerate(argv):
        if arg.startswith('--agent='):
            path = arg.split('=', 1)[1]
        elif arg == '--agent' and i + 1 < len(argv):
            path = argv[i + 1]
    return path


def parse_flags(argv, flag_values=flags.FLAGS):
    """absl's parse (each bad value one line, utils.validation), then the agent file loaded, its problems one line."""
    try:
        args = one_line_flags_parser(argv)
    except (KeyError, AttributeError) as e:  # --agent.KEY that the named file lacks, or no get_config at all
        path = _named_file(argv, flag_values)
        fail(_agent_file_line(path, e) if 'get_config' in str(e) else _unknown_key_line(argv, path))
    except Exception as e:  # noqa: BLE001 (the named file is not Python, or defines no get_config)
        fail(_agent_file_line(_named_file(argv, flag_values), e))
    try:
        flag_values.agent.get('agent_name')  # a file that failed to load raises on first use
    except Exception as e:  # noqa: BLE001
        fail(_agent_file_line(flag_values['agent'].config_filename, e))
    return args


def overridden_keys(flag_values=flags.FLAGS):
    """The top-level config entries set on the command line (``--agent.KEY=...``)."""
    return {key.split('.', 1)[0] for key in config_flags.get_override_values(flag_values['agent'])}
