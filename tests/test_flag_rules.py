"""Every entry point answers bad input in one line (utils/flag_rules.py, utils/validation.py).

Property tests (hypothesis, derandomised: the same examples on every run): flag values drawn from a
mix of valid, boundary and invalid values of the right and wrong types are either accepted by their
rule or rejected with exactly one line naming the flag; end to end, each script started with a
drawn bad value exits with code 2 and one ``error:`` line, no traceback. Also: every flag of every
script has a rule or a stated reason not to, and docs/errors.md's "Flag values" section is the
tables' own rendering.
"""

import os
import re
import subprocess
import sys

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


@settings(max_examples=1500, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(entry=st.sampled_from(RULES), value=VALUES)
def test_every_rule_accepts_or_answers_in_one_line(entry, value, tmp_path_factory):
    script, prefix, name, rule = entry
    os.chdir(tmp_path_factory.getbasetemp())  # relative paths drawn as values resolve in a scratch directory
    try:
        accepted = rule.ok(value)
        assert isinstance(accepted, bool)
        try:
            check_flags({name: value}, {name: rule}, prefix)
        except UserError as e:
            message = str(e)
            assert not accepted
            assert '\n' not in message and message.startswith(f'{prefix}{name} must be '), message
        else:
            assert accepted
    finally:
        os.chdir(ROOT)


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


@pytest.mark.parametrize('script', sorted(COMMANDS))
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


def test_device_check_script_passes_a_bad_value_through_in_one_line(tmp_path):
    proc = subprocess.run(['bash', os.path.join(ROOT, 'scripts', 'device_check.sh'), '--train_budget_s=-1'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=fast_subprocess_env(tmp_path / "jax_cache"))
    assert one_error_line(proc), (proc.returncode, proc.stderr[-3000:])
    assert '--train_budget_s must be > 0 (got -1.0)' in proc.stderr
