"""Every entry point answers bad input in one line (utils/flag_rules.py, utils/validation.py).

Property tests (hypothesis, derandomised: the same examples on every run): flag values drawn from a
mix of valid, boundary and invalid values of the right and wrong types are accepted exactly when the
rule's declared bounds (``Rule.bounds``: the factory's kind, ends and options; a definition written
here for the few hand-made rules) allow them, and otherwise rejected with exactly one line naming the
flag and the value; end to end, each script started with a drawn bad value exits with code 2 and one
``error:`` line, no traceback. Also: every flag of every script has a rule or a stated reason not to,
and docs/errors.md's "Flag values" section is the tables' own rendering.
"""

import math
import os
import re
import subprocess
import sys
import uuid

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tests.helpers import fast_subprocess_env
from utils import flag_rules
from utils.validation import UserError, check_flags

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RULES = [(script, prefix, name, rule) for script, (_, tables) in flag_rules.ENTRY_POINTS.items()
         for prefix, table in tables for name, rule in table.items()]

BOUNDARY = [0, -1, 1, 2, 5, 6, 16, 64, 65, 99, 100, 2 ** 32 - 1, 2 ** 32, 0.0, 1.0, -0.0, 1e-9, 0.5, 1.5,
            float('nan'), float('inf'), -float('inf'), True, False, None, '', '.', '..', 'a/b', '/proc/none/x',
            'navigate', 'path', 'pointmaze-medium-navigate-v0', 'pointmaze-medium-v0', 'antmaze-giant-v0',
            'nope-maze-navigate-v0', 'online-ant-xy-v0', 'HGCDataset', 'hiql', 'cpu', ['cpu'], ['cpu', 'paper'],
            ['huge'], [], (256, 256), (0,), (), (2.5,), '/tmp', 'results', ['/tmp'], ['/nonexistent']]
VALUES = st.one_of(
    st.sampled_from(BOUNDARY),
    st.integers(-2 ** 40, 2 ** 40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.lists(st.text(max_size=8), max_size=3),
    st.tuples(st.integers(-3, 600)),
    st.booleans(),
)


# --- the verdict a rule's declared bounds give, computed without calling the rule ---------------------


def _can_create_in(path):
    """Whether a directory can be made at ``path``'s nearest existing ancestor (tried: permission bits can lie)."""
    path = os.path.abspath(os.path.expanduser(path))
    while not os.path.lexists(path):
        path = os.path.dirname(path)
    if not os.path.isdir(path):
        return False
    probe = os.path.join(path, f'.oracle-{uuid.uuid4().hex}')
    try:
        os.mkdir(probe)
    except OSError:
        return False
    os.rmdir(probe)
    return True


def _in_interval(v, b):
    if type(v) not in (int, float) or not math.isfinite(v):  # bools, strings, nan and inf are no numbers here
        return False
    above = b['low'] is None or (v > b['low'] if b['low_open'] else v >= b['low'])
    below = b['high'] is None or (v < b['high'] if b['high_open'] else v <= b['high'])
    return above and below


def _registered(env_id):
    return env_id in flag_rules._env_ids()


def _dataset_env(v):
    """OGBench's dataset -> environment rule (drop the type token), written out: None if ``v`` is no such name."""
    parts = v.split('-')
    return '-'.join(parts[:-2] + parts[-1:]) if len(parts) >= 4 and parts[-1].startswith('v') else None


def _online_envs():
    from envs.env_utils import ONLINE_ENVS
    return ONLINE_ENVS


def _is_str(v):
    return type(v) is str


# What each factory's bounds allow. A string kind's flag is parsed by absl as a string, so it is judged on
# strings only (name_part's test lets a list through, which no parser hands over).
DECLARED = {
    'integer': lambda v, b: type(v) is int and v >= b['low'] and (b['high'] is None or v <= b['high']),
    'number': lambda v, b: _in_interval(v, b),
    'one_of': lambda v, b: any(type(v) is type(o) and v == o for o in b['options']),
    'list_of': lambda v, b: (isinstance(v, (list, tuple)) and len(v) > 0
                             and all(_is_str(x) and x in b['options'] for x in v)),
    'name': lambda v, b: v not in ('', '.', '..') and '/' not in v and '\0' not in v if _is_str(v) else None,
    'existing_dir': lambda v, b: _is_str(v) and os.path.isdir(os.path.expanduser(v)),
    'writable_dir': lambda v, b: _is_str(v) and v != '' and _can_create_in(v),
    'writable_file': lambda v, b: (_is_str(v) and v != '' and not os.path.isdir(os.path.expanduser(v))
                                   and _can_create_in(os.path.dirname(os.path.abspath(os.path.expanduser(v))))),
}


def hidden_dims(v):
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(type(x) is int and x > 0 for x in v)


# The rules made by hand in utils/flag_rules.py (no factory, so no bounds): their "allowed" text, written out.
HAND_MADE = {
    ('main.py', 'env_name'): lambda v: _is_str(v) and _dataset_env(v) is not None and _registered(_dataset_env(v)),
    ('main.py', 'dataset_dir'): lambda v: _is_str(v) and v != '' and not os.path.isfile(os.path.expanduser(v)),
    ('main.py', 'actor_hidden_dims'): hidden_dims,
    ('main.py', 'value_hidden_dims'): hidden_dims,
    ('main.py', 'novelty_hidden_dims'): hidden_dims,
    ('data_gen/generate_locomaze.py', 'env_name'): lambda v: (_is_str(v) and v.split('-')[0] in flag_rules.MAZE_BODIES
                                                             and _registered(v)),
    ('data_gen/train_expert.py', 'env_name'): lambda v: _is_str(v) and v in _online_envs(),
    ('data_gen/report.py', 'dataset_paths'): lambda v: (isinstance(v, (list, tuple)) and 1 <= len(v) <= 2 and all(
        _is_str(p) and os.path.isfile(os.path.expanduser(p)) for p in v)),
    # positional arguments: argparse hands over a list of strings
    ('tools/aggregate.py', 'roots'): lambda v: (all(_is_str(p) and os.path.isdir(p) for p in v) and len(v) > 0
                                               if isinstance(v, (list, tuple)) else None),
}


def declared_verdict(script, name, rule, value):
    """True/False: whether ``value`` is inside the rule's declared bounds; None where they do not say."""
    if value is None:
        return rule.optional
    if rule.bounds is None:
        return HAND_MADE[script, name](value)
    return DECLARED[rule.bounds['kind']](value, rule.bounds)


def test_every_rule_has_declared_bounds_or_a_hand_written_definition():
    for script, _, name, rule in RULES:
        assert (rule.bounds is None) == ((script, name) in HAND_MADE), (script, name)
        assert rule.bounds is None or rule.bounds['kind'] in DECLARED, (script, name, rule.bounds)


@settings(max_examples=1500, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(entry=st.sampled_from(RULES), value=VALUES)
def test_every_rule_accepts_or_answers_in_one_line(entry, value, tmp_path_factory):
    script, prefix, name, rule = entry
    os.chdir(tmp_path_factory.getbasetemp())  # relative paths drawn as values resolve in a scratch directory
    try:
        expected = declared_verdict(script, name, rule, value)
        try:
            check_flags({name: value}, {name: rule}, prefix)
        except UserError as e:
            message = str(e)
            assert expected in (False, None), (script, name, value, message)
            # docs/errors.md's form: --FLAG must be ALLOWED (got VALUE); FIX.
            fix = f'; {rule.fix}' if rule.fix else ''
            assert message == f'{prefix}{name} must be {rule.allowed} (got {value!r}){fix}.', message
            assert '\n' not in message
        else:
            assert expected in (True, None), (script, name, value)
    finally:
        os.chdir(ROOT)


def at_the_ends(rule):
    """Values on, just inside and just outside each declared end of ``rule`` (and its options)."""
    b = rule.bounds or {}
    if b.get('kind') in ('integer', 'number'):
        ends = [e for e in (b['low'], b['high']) if e is not None]
        step = 1 if b['kind'] == 'integer' else 1e-9
        return [x for e in ends for x in (e - step, e, e + step, float(e), e - 0.5, e + 0.5)] + [True, False]
    if b.get('kind') in ('one_of', 'list_of'):
        options = list(b['options'])
        return options + [[o] for o in options] + [options, options[0] + 'x', [options[0] + 'x'], '', []]
    if b.get('kind') == 'name':
        return ['ok', '', '.', '..', 'a/b', 'a\0b', '...']
    if rule.bounds is None:  # the hand-made rules: values on either side of each of their definitions
        main_py = os.path.join(ROOT, 'main.py')
        return ['pointmaze-medium-navigate-v0', 'antmaze-large-navigate_noise2-v0', 'pointmaze-medium-v0',
                'antmaze-giant-v0', 'cube-single-v0', 'nope-maze-navigate-v0', 'online-ant-xy-v0', 'online-x-v0',
                '', '.', ROOT, main_py, [main_py], [main_py, main_py], [main_py] * 3, [ROOT], [ROOT, main_py], [],
                (1,), (512, 512), (0,), (512, 0), (-1,), (), [2], (2.0,), (True,)]
    return []


def test_every_rule_at_its_declared_ends():
    """Each rule judged on its own ends (a flipped ``<`` or a moved end shows here, whatever the draw)."""
    checked = 0
    for script, prefix, name, rule in RULES:
        for value in at_the_ends(rule):
            expected = declared_verdict(script, name, rule, value)
            if expected is None:
                continue
            assert rule.ok(value) == expected, (script, name, rule.allowed, value)
            if not expected:
                with pytest.raises(UserError) as e:
                    check_flags({name: value}, {name: rule}, prefix)
                assert f'{prefix}{name} must be {rule.allowed} (got {value!r})' in str(e.value)
            checked += 1
    assert checked > 500


def test_rules_on_hand_picked_values():
    main, agent, gen = flag_rules.MAIN, flag_rules.AGENT, flag_rules.GENERATE
    assert main['train_steps'].ok(1) and not main['train_steps'].ok(0) and not main['train_steps'].ok(True)
    assert main['seed'].ok(0) and main['seed'].ok(2 ** 32 - 1) and not main['seed'].ok(2 ** 32)
    assert main['env_name'].ok('antmaze-large-navigate_noise2-v0') and not main['env_name'].ok('nope-maze-navigate-v0')
    assert not main['env_name'].ok('pointmaze')  # no <type>-v0 part: not a dataset name
    assert main['eval_tasks'].ok(None) and main['eval_tasks'].ok(5) and not main['eval_tasks'].ok(6)
    assert agent['discount'].ok(1.0) and not agent['discount'].ok(0.0) and not agent['discount'].ok(float('nan'))
    assert agent['expectile'].ok(0.7) and not agent['expectile'].ok(1.0)
    assert agent['value_hidden_dims'].ok((512, 512)) and not agent['value_hidden_dims'].ok(())
    assert not agent['value_hidden_dims'].ok((512, 0))
    assert gen['dataset_type'].ok('stitch') and not gen['dataset_type'].ok('random')
    assert gen['save_path'].ok('/tmp/x/y.npz') and not gen['save_path'].ok('/tmp') and not gen['save_path'].ok(None)
    assert not main['save_dir'].ok('/proc/none/x')  # permission bits say yes, the file system says no
    with pytest.raises(UserError, match=r'^--train_steps must be > 0 \(got -5\)\.$'):
        check_flags({'train_steps': -5}, main)


def test_datasets_that_cannot_fit_stop_with_the_estimate(monkeypatch):
    from utils import data_setup, validation
    from utils.datasets import Dataset, to_layout

    rows = np.zeros((1001, 2), np.float32)
    terminals = np.zeros(1001, bool)
    terminals[-1] = True
    high = Dataset(to_layout(dict(observations=rows, actions=rows, terminals=terminals)))
    d = data_setup.Datasets(high, None, None, None, {})
    needed = data_setup.device_bytes(d, batch_size=256)
    # 1000 valid rows of 2 + 2 float32 and a terminal, the stored final row, two int32 indices, a few batches
    assert needed == high['observations'].nbytes + high['actions'].nbytes + high['terminals'].nbytes \
        + 8 * high.size + 64 * 256 * 8
    monkeypatch.setattr(validation, 'available_device_bytes', lambda: (needed - 1, 'gpu'))
    with pytest.raises(UserError, match=r'^The datasets need about 0\.00 GiB on the gpu device but only 0\.00 GiB is '
                                        r'free; use fewer'):
        validation.check_fits(needed, 'The datasets', 'use fewer D_low transitions')
    monkeypatch.setattr(validation, 'available_device_bytes', lambda: (needed, 'gpu'))
    validation.check_fits(needed, 'The datasets', 'use fewer D_low transitions')  # fits exactly: no error


# --- every flag has a rule or a reason ----------------------------------------------------------------

ABSL_FLAG = re.compile(r"flags\.DEFINE_(\w+)\(\s*'(\w+)'")
ARGPARSE_FLAG = re.compile(r"add_argument\(\s*'-{0,2}(\w+)'(.*)")
# Checked by the parser itself (booleans, enums, argparse choices) or by main.py's agent-file precheck.
UNCHECKED_KINDS = ('bool', 'enum', 'config_file')


def defined_flags(script):
    """{flag name: kind} of the flags a script defines, read from its source."""
    found = {}
    for line in open(os.path.join(ROOT, script)):
        if m := ABSL_FLAG.search(line):
            found[m.group(2)] = m.group(1)
        elif m := ARGPARSE_FLAG.search(line):
            rest = m.group(2)
            found[m.group(1)] = 'bool' if "'store_true'" in rest else 'enum' if 'choices=' in rest else 'argparse'
    return found


@pytest.mark.parametrize('script', sorted(flag_rules.ENTRY_POINTS))
def test_every_flag_has_a_rule_or_a_reason(script):
    ruled = {name for prefix, table in flag_rules.ENTRY_POINTS[script][1] if prefix in ('--', '') for name in table}
    unruled = flag_rules.UNRULED.get(script, {})
    flags = defined_flags(script)
    assert flags, script
    missing = sorted(n for n, kind in flags.items() if kind not in UNCHECKED_KINDS and n not in ruled | set(unruled))
    assert not missing, f'{script}: flags without a rule in utils/flag_rules.py or a reason in UNRULED: {missing}'
    stale = sorted((ruled | set(unruled)) - set(flags))
    assert not stale, f'{script}: rules for flags it does not define: {stale}'


def test_agent_rules_name_entries_the_agents_have():
    import importlib

    keys = set()
    for name in ('hiql', 'dream_hiql', 'gcbc', 'gcivl', 'gciql', 'qrl', 'crl'):
        keys |= set(importlib.import_module(f'agents.{name}').get_config())
    assert not set(flag_rules.AGENT) - keys


def test_errors_md_lists_the_rules():
    _, block = flag_rules.current_doc()
    assert block == flag_rules.markdown(), 'docs/errors.md is out of date: python -m utils.flag_rules --write'


# --- end to end: a drawn bad value, one line, exit 2 -----------------------------------------------------

COMMANDS = {  # script -> argv prefix (interpreter added; run from the repository root)
    'main.py': ['main.py'],
    'data_gen/generate_locomaze.py': ['data_gen/generate_locomaze.py', '--save_path=/tmp/never/written.npz'],
    'data_gen/train_expert.py': ['data_gen/train_expert.py', '--save_dir=/tmp/never_expert'],
    'data_gen/report.py': ['data_gen/report.py'],
    'tools/plot_maps.py': ['tools/plot_maps.py'],
    'bench/bench.py': ['bench/bench.py'],
    'bench/device_check.py': ['bench/device_check.py'],
    'tools/aggregate.py': ['-m', 'tools.aggregate', ROOT],
    'tools/sweep.py': ['-m', 'tools.sweep', '--experiment=x', '--cell=a --agent=agents/hiql.py', '--dry_run'],
}
BAD_TEXT = ['-1', '0', 'abc', '1e309', 'nan', '', '/proc/none/x', '99999999999999999999', '-0.5', '2.5', '7']


def parsed(text):
    """The value a flag parser would hand over for ``text`` (int, then float, else the text)."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def one_error_line(proc):
    lines = [line for line in proc.stderr.splitlines() if line.strip() and not re.match(r'^[IWE]\d{4} ', line)]
    return proc.returncode == 2 and 'Traceback' not in proc.stderr and len(lines) == 1 and lines[0].startswith('error:')


def bad_flag(script):
    """(flag, value text) pairs that the script's rules reject (or that do not parse as the flag's type)."""
    entries = [(prefix, name, rule) for prefix, table in flag_rules.ENTRY_POINTS[script][1]
               for name, rule in table.items() if prefix]
    return st.tuples(st.sampled_from(entries), st.sampled_from(BAD_TEXT))


# main.py's case stays in the fast tier: the guard of the exit-code wiring; the other scripts' in the e2e tier.
@pytest.mark.parametrize('script', [s if s == 'main.py' else pytest.param(s, marks=pytest.mark.e2e)
                                    for s in sorted(COMMANDS)])
def test_a_bad_value_ends_in_one_line_and_exit_2(script, tmp_path):
    @settings(max_examples=3, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])
    @given(case=bad_flag(script))
    def check(case):
        (prefix, name, rule), text = case
        # Rejected both as the text a string flag receives and as the number a numeric flag parses it to, so
        # the run can only stop at its checks (an accepted value would start real work).
        assume(not rule.ok(text) and not rule.ok(parsed(text)))
        arg = f'{prefix}{name}={text}'
        proc = subprocess.run([sys.executable, *COMMANDS[script], arg], cwd=ROOT, capture_output=True, text=True,
                              timeout=300, env=fast_subprocess_env(tmp_path / "jax_cache"))
        assert one_error_line(proc), (arg, proc.returncode, proc.stderr[-3000:])

    check()


@pytest.mark.e2e
def test_device_check_script_passes_a_bad_value_through_in_one_line(tmp_path):
    proc = subprocess.run(['bash', os.path.join(ROOT, 'scripts', 'device_check.sh'), '--train_budget_s=-1'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=fast_subprocess_env(tmp_path / "jax_cache"))
    assert one_error_line(proc), (proc.returncode, proc.stderr[-3000:])
    assert '--train_budget_s must be > 0 (got -1.0)' in proc.stderr
