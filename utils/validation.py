"""Input checks at the edge of every entry point: each problem the user can fix is one line, exit code 2.

:class:`UserError` carries such a line and :func:`fail` prints it as ``error: ...``; internal bugs keep their
traceback. Flag values are checked where each flag is defined (utils/flag_defs.py); absl's and argparse's
parse errors (a value out of range, a word for a number, an unknown flag) become the same one line here.
docs/errors.md lists the cases."""

import argparse
import sys


class UserError(Exception):
    """A problem with the command line or the inputs; reported as one line, exit code 2."""


WRITE_FAILED = 4  # exit code of a write that failed (a full disk): nothing under a final name is half-written


def fail(message, code=2):
    print(f'error: {message}', file=sys.stderr)
    sys.exit(code)


def _one_line(text):
    return ' '.join(str(text).split())


def one_line_flags_parser(argv):
    """absl's flag parsing, with a bad value or an unknown flag reported as one ``error:`` line, exit 2."""
    from absl import flags

    try:
        return flags.FLAGS(argv)
    except flags.Error as e:
        fail(f'{_one_line(e)} (see --help).')


def run_absl(main):
    """``app.run(main)`` where flag parse errors (values outside their declared bounds included), a
    :class:`UserError` and a ``SystemExit(message)`` raised inside ``main`` all end as one ``error:`` line
    and exit code 2."""
    from absl import app

    app.run(lambda argv: one_line_errors(main, argv), flags_parser=one_line_flags_parser)


def run_cli(main):
    """Run an argparse entry point's ``main()``: a :class:`UserError` or ``SystemExit(message)`` becomes one
    ``error:`` line and exit code 2; a numeric exit code passes through."""
    code = one_line_errors(main)
    sys.exit(code if isinstance(code, int) else 0)


def one_line_errors(fn, *args):
    """``fn(*args)``, with a :class:`UserError` or the data_gen and tools convention ``SystemExit('what is
    wrong and the fix')`` ending as one ``error:`` line and exit code 2, and a failed write
    (``utils.files.WriteError``: a full disk) as one line and exit code 4."""
    from utils.files import WriteError

    try:
        return fn(*args)
    except UserError as e:
        fail(str(e))
    except WriteError as e:
        fail(str(e), code=WRITE_FAILED)
    except SystemExit as e:
        if isinstance(e.code, str):
            fail(_one_line(e.code).removeprefix('error: '))
        raise


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse whose usage errors are one ``error:`` line (exit 2) instead of a usage block."""

    def error(self, message):
        fail(f'{self.prog}: {_one_line(message)} (see --help).')
