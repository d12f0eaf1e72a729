"""Input checks at the edge of every entry point: each problem the user can fix is one line, exit code 2.

:class:`UserError` carries such a line; :func:`fail` prints it as ``error: ...`` on stderr and
exits. Internal bugs are not caught here and keep their traceback. ``docs/errors.md`` lists the cases.

Flag values are checked by :class:`Rule` tables (``utils/flag_rules.py``, one per entry point):
:func:`check_flags` raises a :class:`UserError` naming the flag, the value, what is allowed and how
to fix it. :func:`one_line_flags_parser` and :class:`OneLineArgumentParser` turn absl's and
argparse's own parse errors (a word where a number belongs, an unknown flag) into the same one
line, and :func:`run_absl` wires both into an absl ``main``.
"""

import argparse
import dataclasses
import importlib.util
import os
import sys
from typing import Any, Callable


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


def available_device_bytes():
    """(bytes free on JAX's default device, its name): the accelerator's free memory, or the host's
    available memory on CPU; (None, name) when it cannot be told."""
    import jax

    device = jax.devices()[0]
    try:
        stats = device.memory_stats() or {}
    except Exception:  # noqa: BLE001 (backends without memory statistics)
        stats = {}
    if 'bytes_limit' in stats:
        return stats['bytes_limit'] - stats.get('bytes_in_use', 0), device.platform
    try:
        with open('/proc/meminfo') as f:
            info = dict(line.split(':', 1) for line in f)
        return int(info['MemAvailable'].split()[0]) * 1024, device.platform
    except (OSError, KeyError, ValueError):
        return None, device.platform


def check_fits(needed, what, fix):
    """Stop before allocating ``needed`` bytes that the device cannot hold (the estimate and the free memory named)."""
    free, platform = available_device_bytes()
    if free is not None and needed > free:
        raise UserError(f'{what} need about {needed / 2**30:.2f} GiB on the {platform} device but only '
                        f'{free / 2**30:.2f} GiB is free; {fix}.')


# --- flag rules ---------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Rule:
    """What one flag's value must be: ``test(value)`` is true for an allowed value (a TypeError or
    ValueError inside it counts as false); ``allowed`` says it in words; ``fix`` how to get there.
    ``bounds``: what the factory below was asked for (kind, ends, options), kept so that a test can
    judge values against the declared bounds without calling ``test``."""
    test: Callable[[Any], bool]
    allowed: str
    fix: str = ''
    optional: bool = False  # None (the flag's "unset") is allowed too
    bounds: Any = dataclasses.field(default=None, compare=False)

    def ok(self, value):
        if value is None:
            return self.optional
        try:
            return bool(self.test(value))
        except (TypeError, ValueError, OverflowError):
            return False


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and v == v and abs(v) != float('inf')


def is_integer(v):
    return isinstance(v, int) and not isinstance(v, bool)


def integer_at_least(low, fix='', optional=False, high=None):
    """An integer (not a bool) >= ``low`` (and <= ``high``): '> 0' for low=1, 'in low..high' with a high end."""
    allowed = f'in {low}..{high}' if high is not None else ('> 0' if low == 1 else f'>= {low}')
    return Rule(lambda v: is_integer(v) and v >= low and (high is None or v <= high), allowed, fix, optional,
                dict(kind='integer', low=low, high=high))


def positive_int(fix='', optional=False, high=None):
    return integer_at_least(1, fix, optional, high)


SEED_MAX = 2 ** 32 - 1  # numpy's and JAX's seeds: a non-negative 32-bit integer


def seed_rule():
    return integer_at_least(0, high=SEED_MAX)


def number_in(low=None, high=None, low_open=False, high_open=False, fix='', optional=False):
    """A finite number in the interval (``None`` ends are unbounded): 'in (0, 1]', '> 0', '>= 0', ..."""
    def test(v):
        if not _number(v):
            return False
        if low is not None and (v <= low if low_open else v < low):
            return False
        return not (high is not None and (v >= high if high_open else v > high))
    if low is not None and high is not None:
        allowed = f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    elif low is not None:
        allowed = f"{'>' if low_open else '>='} {low:g}"
    else:
        allowed = f"{'<' if high_open else '<='} {high:g}"
    return Rule(test, allowed, fix, optional,
                dict(kind='number', low=low, high=high, low_open=low_open, high_open=high_open))


def one_of(options, fix='', optional=False):
    options = tuple(options)
    return Rule(lambda v: v in options, f"one of {', '.join(map(str, options))}", fix, optional,
                dict(kind='one_of', options=options))


def list_of(options, fix=''):
    """A non-empty comma-separated list (absl DEFINE_list) whose items are all in ``options``."""
    options = tuple(options)
    return Rule(lambda v: len(v) > 0 and all(x in options for x in v),
                f"a comma-separated list of {', '.join(options)}", fix, bounds=dict(kind='list_of', options=options))


def existing_dir(fix='', optional=False):
    return Rule(lambda v: os.path.isdir(os.path.expanduser(v)), 'an existing directory', fix, optional,
                dict(kind='existing_dir'))


def _creatable(path):
    """A directory that exists and is writable, or whose nearest existing parent is one. Tried for real (a
    temporary directory made and removed there), since permission bits say yes on read-only file systems."""
    import tempfile

    path = os.path.abspath(os.path.expanduser(path))
    while not os.path.exists(path):
        parent = os.path.dirname(path)
        if parent == path:
            return False
        path = parent
    if not os.path.isdir(path):
        return False
    try:
        os.rmdir(tempfile.mkdtemp(prefix='.write-check-', dir=path))
    except OSError:
        return False
    return True


def writable_dir(fix='', optional=False):
    return Rule(lambda v: v != '' and _creatable(v), 'a writable directory (created if missing)', fix, optional,
                dict(kind='writable_dir'))


def writable_file(fix='', optional=False):
    """An output file: not a directory, and its directory writable or creatable."""
    def test(v):
        path = os.path.abspath(os.path.expanduser(v))
        return v != '' and not os.path.isdir(path) and _creatable(os.path.dirname(path))
    return Rule(test, 'a file path in a writable directory', fix, optional, dict(kind='writable_file'))


def name_part(fix='', optional=False):
    """A run group or run name: one non-empty path component."""
    return Rule(lambda v: v not in ('', '.', '..') and '/' not in v and '\0' not in v,
                'a non-empty name without "/"', fix, optional, dict(kind='name'))


def check_flags(values, rules, prefix='--'):
    """Raise a :class:`UserError` for the first value in ``values`` (flag name -> value) that its rule rejects:
    ``--NAME must be ALLOWED (got VALUE); FIX.``"""
    for name, rule in rules.items():
        if name in values and not rule.ok(values[name]):
            fix = f'; {rule.fix}' if rule.fix else ''
            raise UserError(f'{prefix}{name} must be {rule.allowed} (got {values[name]!r}){fix}.')


def absl_values(flag_values, names):
    return {n: flag_values[n].value for n in names if n in flag_values}


# --- parse errors as one line -------------------------------------------------------------------


def _one_line(text):
    return ' '.join(str(text).split())


def one_line_flags_parser(argv):
    """absl's flag parsing, with a bad value or an unknown flag reported as one ``error:`` line, exit 2."""
    from absl import flags

    try:
        return flags.FLAGS(argv)
    except flags.Error as e:
        fail(f'{_one_line(e)} (see --help).')


def run_absl(main, rules=None):
    """``app.run(main)`` where flag parse errors, ``rules`` (flag -> Rule, checked before ``main``), a
    :class:`UserError` and a ``SystemExit(message)`` raised inside ``main`` all end as one ``error:`` line
    and exit code 2."""
    from absl import app, flags

    def checked_main(argv):
        if rules:
            check_flags(absl_values(flags.FLAGS, rules), rules)
        return main(argv)

    app.run(lambda argv: _one_line_errors(checked_main, argv), flags_parser=one_line_flags_parser)


def run_cli(main):
    """Run an argparse entry point's ``main()``: a :class:`UserError` or ``SystemExit(message)`` becomes one
    ``error:`` line and exit code 2; a numeric exit code passes through."""
    code = _one_line_errors(main)
    sys.exit(code if isinstance(code, int) else 0)


def _one_line_errors(fn, *args):
    """``fn(*args)``, with a :class:`UserError` or the data_gen and tools convention ``SystemExit('what is
    wrong and the fix')`` ending as one ``error:`` line and exit code 2."""
    try:
        return fn(*args)
    except UserError as e:
        fail(str(e))
    except SystemExit as e:
        if isinstance(e.code, str):
            fail(_one_line(e.code).removeprefix('error: '))
        raise


def check_args(values, *tables):
    """:func:`check_flags` over ``(prefix, rules)`` tables (``utils.flag_rules.ENTRY_POINTS``' shape), raising
    the tools' ``SystemExit('error: ...')`` so that in-process callers of their ``main`` see it as their other
    input errors."""
    try:
        for prefix, rules in tables:
            check_flags(values, rules, prefix)
    except UserError as e:
        raise SystemExit(f'error: {e}') from None


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse whose usage errors are one ``error:`` line (exit 2) instead of a usage block."""

    def error(self, message):
        fail(f'{self.prog}: {_one_line(message)} (see --help).')
