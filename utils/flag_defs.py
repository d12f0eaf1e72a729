"""Flags defined with the values they allow, checked by absl itself (before any data is read): closed ends
are ``lower_bound`` / ``upper_bound``, choices ``DEFINE_enum``, open ends, finiteness, lists and paths a
validator. Each flag keeps its declared :class:`Bounds` as ``flag.bounds`` (read by tools/flag_docs.py and
tests/test_flag_rules.py); agents' config entries and argparse values (:func:`arg_type`) use them too."""

import argparse
import dataclasses
import math
import os
import tempfile
from typing import Any, Callable

from absl import flags

INT32_MAX = 2 ** 31 - 1  # step counters, batch sizes and row indices are int32 inside jitted code
SEED_MAX = 2 ** 32 - 1  # numpy's and JAX's seeds: a non-negative 32-bit integer


def creatable(path):
    """A directory that exists and is writable, or whose nearest existing parent is one. Tried for real (a
    temporary directory made and removed there), since permission bits say yes on read-only file systems."""
    path = os.path.abspath(os.path.expanduser(path))
    while not os.path.exists(path):
        path = os.path.dirname(path)
    if not os.path.isdir(path):
        return False
    try:
        os.rmdir(tempfile.mkdtemp(prefix='.write-check-', dir=path))
    except OSError:
        return False
    return True


# kind -> (whether a value is allowed, the words for what is); 'integer' and 'number' are Bounds' own.
KINDS = dict(
    one_of=(lambda v, b: v in b.options, lambda b: f"one of {', '.join(b.options)}"),
    list_of=(lambda v, b: len(v) > 0 and all(x in b.options for x in v),
             lambda b: f"a comma-separated list of {', '.join(b.options)}"),
    dims=(lambda v, b: isinstance(v, (tuple, list)) and len(v) > 0 and all(type(x) is int and x > 0 for x in v),
          lambda b: 'a non-empty tuple of integers > 0'),
    existing_dir=(lambda v, b: os.path.isdir(os.path.expanduser(v)), lambda b: 'an existing directory'),
    writable_dir=(lambda v, b: v != '' and creatable(v), lambda b: 'a writable directory (created if missing)'),
    writable_file=(lambda v, b: v != '' and not os.path.isdir(os.path.expanduser(v))
                   and creatable(os.path.dirname(os.path.abspath(os.path.expanduser(v)))),
                   lambda b: 'a file path in a writable directory'),
    directory=(lambda v, b: v != '' and not os.path.isfile(os.path.expanduser(v)),
               lambda b: 'a directory (not a file)'),
    name=(lambda v, b: v not in ('', '.', '..') and '/' not in v and '\0' not in v,
          lambda b: 'a non-empty name without "/"'),
    custom=(lambda v, b: b.test(v), lambda b: b.words),
)
STRING_KINDS = ('existing_dir', 'writable_dir', 'writable_file', 'directory', 'name')


@dataclasses.dataclass(frozen=True)
class Bounds:
    """A value's allowed range: ``kind`` 'integer' or 'number' (finite; ``low``/``high``, None for no end,
    each end closed unless ``*_open``) or a key of :data:`KINDS` ('custom': ``test`` and ``words``)."""
    kind: str
    low: Any = None
    high: Any = None
    low_open: bool = False
    high_open: bool = False
    options: tuple = ()
    optional: bool = False  # None (a flag's "unset") is allowed too
    fix: str = ''
    test: Callable = None
    words: str = ''

    @property
    def allowed(self):
        if self.kind not in ('integer', 'number'):
            return KINDS[self.kind][1](self)
        low, high = (f'{e:g}' if isinstance(e, float) else e for e in (self.low, self.high))
        if self.low is not None and self.high is not None:
            if self.kind == 'integer':
                return f'in {low}..{high}'
            return f"in {'(' if self.low_open else '['}{low}, {high}{')' if self.high_open else ']'}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {low}"
        return f"{'<' if self.high_open else '<='} {high}" if self.high is not None else 'a finite number'

    def contains(self, v):
        if v is None:
            return self.optional
        if self.kind in ('integer', 'number'):
            if type(v) not in ((int,) if self.kind == 'integer' else (int, float)) or not math.isfinite(v * 0):
                return False  # bools are no numbers; v * 0 is nan only for nan and the infinities (any int: 0)
            above = self.low is None or (v > self.low if self.low_open else v >= self.low)
            return above and (self.high is None or (v < self.high if self.high_open else v <= self.high))
        return (self.kind not in STRING_KINDS or isinstance(v, str)) and bool(KINDS[self.kind][0](v, self))

    def message(self):
        return f"must be {self.allowed}{'; ' + self.fix if self.fix else ''}"


def declare(name, bounds, validate=True, flag_values=flags.FLAGS):
    """Record ``bounds`` on the defined flag ``name``; with ``validate``, absl checks its value against them."""
    flag_values[name].bounds = bounds
    if validate:
        flags.register_validator(name, bounds.contains, message=bounds.message(), flag_values=flag_values)


def integer(name, default, help, low=None, high=None, fix='', flag_values=flags.FLAGS):
    """An integer flag in ``low..high`` (closed: absl's own bounds); unset allowed if the default is None."""
    flags.DEFINE_integer(name, default, help, lower_bound=low, upper_bound=high, flag_values=flag_values)
    declare(name, Bounds('integer', low, high, optional=default is None, fix=fix), False, flag_values)


def number(name, default, help, low=None, high=None, low_open=False, high_open=False, fix='', flag_values=flags.FLAGS):
    """A finite float flag; closed ends are absl's bounds, open ends and finiteness a validator."""
    flags.DEFINE_float(name, default, help, lower_bound=None if low_open else low,
                       upper_bound=None if high_open else high, flag_values=flag_values)
    declare(name, Bounds('number', low, high, low_open, high_open, optional=default is None, fix=fix), True,
            flag_values)


def choice(name, default, options, help, flag_values=flags.FLAGS):
    flags.DEFINE_enum(name, default, list(options), help, flag_values=flag_values)
    declare(name, Bounds('one_of', options=tuple(options)), False, flag_values)


def items(name, default, options, help, flag_values=flags.FLAGS):  # a non-empty list of some of ``options``
    flags.DEFINE_list(name, default, help, flag_values=flag_values)
    declare(name, Bounds('list_of', options=tuple(options)), True, flag_values)


def text(name, default, help, kind, fix='', optional=None, test=None, words='', flag_values=flags.FLAGS):
    """A string flag of ``kind`` (a :data:`KINDS` key); unset allowed if the default is None, unless ``optional``."""
    flags.DEFINE_string(name, default, help, flag_values=flag_values)
    optional = default is None if optional is None else optional
    declare(name, Bounds(kind, optional=optional, fix=fix, test=test, words=words), True, flag_values)


def check_entries(config, table, prefix='--agent.'):
    """Raise a ValueError for the first entry of ``config`` outside its bounds in ``table`` (key -> Bounds)."""
    for key, bounds in table.items():
        if key in config and not bounds.contains(config[key]):
            raise ValueError(f"{prefix}{key} must be {bounds.allowed} (got {config[key]!r}){'; ' * bool(bounds.fix)}"
                             f'{bounds.fix}.')


def arg_type(kind, fix='', **ends):
    """An argparse ``type=``: the text cast (int for 'integer', float for 'number') and judged by its bounds
    (kept as ``.bounds``), so that a bad value is argparse's one-line usage error naming it."""
    bounds, cast = Bounds(kind, fix=fix, **ends), {'integer': int, 'number': float}.get(kind, str)

    def parse(text):
        try:
            value = cast(text)
        except ValueError:
            value = None  # not of the type: refused below, as an unset value is
        if value is None or not bounds.contains(value):
            raise argparse.ArgumentTypeError(f'{bounds.message()} (got {text})')
        return value
    parse.bounds = bounds
    return parse
