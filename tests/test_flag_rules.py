"""Every entry point refuses exactly the values outside the bounds declared where its flags are defined.

Property tests (hypothesis, derandomised: the same examples on every run). For every checked flag of every
entry point (tools/flag_docs.py finds them: absl flags' ``flag.bounds``, argparse ``type=`` functions'
``.bounds``, agents' ``CONFIG_BOUNDS``), values drawn inside, at and just outside each declared end, and of
the wrong type, go through the script's own checking (absl parsing its flags, argparse's type, the agent's
``check_config``). The verdict expected is computed here from the declared ends, options and kinds (plus
the few rules on several values, written out here), never by the checking code. A refusal is one line
naming the flag. End to end, each script started with a drawn bad value exits with code 2 and one
``error:`` line. Also: every flag has bounds or a stated reason not to, and docs/errors.md's "Flag values"
section is the declared bounds' own rendering.
"""

import math
import os
import re
import subprocess
import sys
import uuid

import pytest
from absl import flags
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from envs.env_utils import registered_env_ids
from tests.helpers import fast_subprocess_env
from tools import flag_docs
from utils.flag_defs import STRING_KINDS
from utils.validation import UserError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPTS = [*flag_docs.ABSL_SCRIPTS, *flag_docs.ARGPARSE_SCRIPTS]
ENTRIES = [(script, prefix, name, b) for script in SCRIPTS
           for (prefix, name), b in flag_docs.declared_bounds(script).items()]
MAIN_PY = os.path.join(ROOT, 'main.py')
AGENT_CLASSES = {**flag_docs.agent_classes('main.py'), **flag_docs.agent_classes('data_gen/train_expert.py')}

# Flags each script needs besides the drawn one so that a parse can succeed (required flags, companions).
BASE_ARGS = {
    'data_gen/generate_locomaze.py': ['--save_path=/tmp/never/written.npz'],
    'data_gen/report.py': [f'--dataset_paths={MAIN_PY}'],
    'tools/plot_maps.py': [f'--run_dir={ROOT}'],
}
COMPANIONS = {('main.py', 'restore_path'): ['--restore_epoch=0']}


# --- the verdict the declared bounds give, computed without the checking code ----------------------------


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


def _in_ends(v, b):
    if type(v) not in ((int,) if b.kind == 'integer' else (int, float)) or (type(v) is float and not math.isfinite(v)):
        return False  # bools, strings, nan and the infinities are no numbers here
    above = b.low is None or (v > b.low if b.low_open else v >= b.low)
    below = b.high is None or (v < b.high if b.high_open else v <= b.high)
    return above and below


def _dataset_env(v):
    """OGBench's dataset -> environment rule (drop the type token), written out: None if ``v`` is no such name."""
    parts = v.split('-')
    return '-'.join(parts[:-2] + parts[-1:]) if len(parts) >= 4 and parts[-1].startswith('v') else None


def _expanded(v):
    return os.path.abspath(os.path.expanduser(v))


KIND_VERDICT = {
    'integer': _in_ends, 'number': _in_ends,
    'one_of': lambda v, b: any(type(v) is type(o) and v == o for o in b.options),
    'list_of': lambda v, b: isinstance(v, (list, tuple)) and len(v) > 0 and all(
        type(x) is str and x in b.options for x in v),
    'dims': lambda v, b: isinstance(v, tuple) and len(v) > 0 and all(type(x) is int and x > 0 for x in v),
    'name': lambda v, b: v not in ('', '.', '..') and '/' not in v and '\0' not in v,
    'existing_dir': lambda v, b: os.path.isdir(os.path.expanduser(v)),
    'writable_dir': lambda v, b: v != '' and _can_create_in(v),
    'writable_file': lambda v, b: v != '' and not os.path.isdir(_expanded(v)) and _can_create_in(
        os.path.dirname(_expanded(v))),
    'directory': lambda v, b: v != '' and not os.path.isfile(os.path.expanduser(v)),
}
# The 'custom' kinds: what their words say, written out.
CUSTOM = {
    ('main.py', 'env_name'): lambda v: _dataset_env(v) is not None and _dataset_env(v) in registered_env_ids(),
    ('data_gen/generate_locomaze.py', 'env_name'): lambda v: (
        v.split('-')[0] in ('pointmaze', 'antmaze', 'humanoidmaze') and v in registered_env_ids()),
    ('data_gen/report.py', 'dataset_paths'): lambda v: 1 <= len(v) <= 2 and all(
        os.path.isfile(os.path.expanduser(p)) for p in v),
}


def declared_verdict(script, name, b, v):
    """Whether ``v`` (the value the parser hands over) is inside ``b``, the declared bounds."""
    if v is None:
        return b.optional
    if b.kind == 'custom':
        return CUSTOM[script, name.partition('@')[0]](v)
    if b.kind in STRING_KINDS and type(v) is not str:
        return False
    return KIND_VERDICT[b.kind](v, b)


def as_parsed(b, text):
    """What a flag parser makes of ``text`` for a flag of ``b``'s kind (int, float, a list, or the text);
    None where it is not of that type."""
    if b.kind in ('integer', 'number'):
        try:
            return (int if b.kind == 'integer' else float)(text)
        except ValueError:
            return None
    if b.kind == 'list_of' or b.kind == 'custom' and 'files' in b.words:
        return [s.strip() for s in text.split(',')] if text else []
    return text


# --- drawn values -----------------------------------------------------------------------------------------


def at_the_ends(b):
    """Values on, just inside and just outside each declared end (and each option) of ``b``."""
    if b.kind in ('integer', 'number'):
        step = 1 if b.kind == 'integer' else 1e-9
        ends = [e for e in (b.low, b.high) if e is not None] or [0]
        return [x for e in ends for x in (e - step, e, e + step, float(e), e - 0.5, e + 0.5)] + [True, 1.0]
    if b.kind in ('one_of', 'list_of'):
        options = list(b.options)
        return options + [[o] for o in options] + [options, options[0] + 'x', [options[0] + 'x'], '', []]
    return ['ok', '', '.', '..', 'a/b', '/proc/none/x', '/tmp', ROOT, MAIN_PY, [MAIN_PY], [MAIN_PY] * 3, [ROOT],
            'pointmaze-medium-navigate-v0', 'antmaze-large-navigate_noise2-v0', 'pointmaze-medium-v0',
            'antmaze-giant-v0', 'nope-maze-navigate-v0', 'cube-single-v0', (1,), (512, 512), (0,), (512, 0), (-1,), (),
            (2.0,), (True,)]


GENERIC = st.one_of(st.integers(-2 ** 40, 2 ** 40), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(alphabet='0123456789-+.eEnaif/tmp_', max_size=10), st.booleans(),
                    st.tuples(st.integers(-3, 600)), st.sampled_from([2 ** 31 - 1, 2 ** 31, 2 ** 32 - 1, 2 ** 32]))


def values_for(b):
    return st.one_of(st.sampled_from(at_the_ends(b)), GENERIC)


def as_text(v):
    return ','.join(map(str, v)) if isinstance(v, list) else str(v)


# --- the scripts' own checking ------------------------------------------------------------------------------


def absl_refusal(script, name, text):
    """None if ``script``'s absl flags accept ``--name=text``, else the one-line message of the refusal."""
    fv = flag_docs.script_flags(script)
    fv.unparse_flags()
    try:
        fv(['prog', *BASE_ARGS.get(script, []), *COMPANIONS.get((script, name), []), f'--{name}={text}'])
    except flags.Error as e:
        return str(e)
    finally:
        fv.unparse_flags()
    return None


def argparse_refusal(script, prefix, name, v):
    """None if ``script``'s argparse parser accepts the value (with its required arguments), else its one line."""
    import contextlib
    import io

    module = flag_docs.importlib.import_module(script[:-3].replace('/', '.'))
    args = [*map(as_text, v)] if prefix == '' else [f'--{name}={as_text(v)}']  # a positional list: one per item
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            module.make_parser().parse_args(REQUIRED_ARGS[script](prefix) + args)
        except SystemExit:
            return err.getvalue().strip()
    return None


# What the argparse scripts need besides the drawn value (by the drawn value's prefix: '' for a positional one).
REQUIRED_ARGS = {
    'tools/sweep.py': lambda prefix: ['--experiment=x'],
    'tools/aggregate.py': lambda prefix: ['--out_dir=/tmp/never/aggregated'] + ([ROOT] if prefix else []),
}


def agent_refusal(agent, key, v):
    """(the value the config holds, None if ``agent``'s check_config accepts its default config with ``key`` set
    to ``v``, else the message); 'type' where the config refuses a value of another type (ml_collections' typed
    entries, as its flag parser does; it also turns an int or a bool given for a float entry into a float)."""
    config = flag_docs.importlib.import_module(f'agents.{agent}').get_config()
    try:
        config[key] = v
    except (TypeError, ValueError):
        return v, 'type'
    try:
        AGENT_CLASSES[agent].check_config(config)
    except (ValueError, UserError) as e:
        return config[key], str(e)
    return config[key], None


def agent_rules_hold(agent, key, v):
    """The rules on several entries at once, written out: goal mixtures sum to 1, DreamHIQL's a_minus < a_plus,
    IQE's latent_dim a multiple of dim_per_component, SAC's log_std_min < log_std_max."""
    config = flag_docs.importlib.import_module(f'agents.{agent}').get_config().to_dict()
    config[key] = v
    for who in ('value', 'actor'):
        if f'{who}_p_curgoal' in config:
            total = sum(config[f'{who}_p_{g}'] for g in ('curgoal', 'trajgoal', 'randomgoal'))
            if abs(total - 1) > 1e-6:
                return False
    if agent == 'dream_hiql' and not config['a_plus'] > config['a_minus']:
        return False
    if agent == 'sac' and not config['log_std_min'] < config['log_std_max']:
        return False
    return not (agent == 'qrl' and config['quasimetric_type'] == 'iqe'
                and config['latent_dim'] % config['dim_per_component'])


class NotJudged(Exception):
    """A value no parser would hand over to this check (another type, a NUL byte): nothing to judge."""


def require(condition):
    if not condition:
        raise NotJudged


def judge(entry, v):
    """(expected verdict, refusal message or None) for the value ``v`` drawn for ``entry``."""
    script, prefix, name, b = entry
    if prefix == '--agent.':
        key, _, agent = name.partition('@')
        v, refusal = agent_refusal(agent, key, v)
        require(refusal != 'type')  # refused by the config's types: nothing for the bounds to say
        return declared_verdict(script, name, b, v) and agent_rules_hold(agent, key, v), refusal
    if script in flag_docs.ARGPARSE_SCRIPTS:
        if prefix == '':
            require(isinstance(v, list))  # argparse hands positional arguments over as a list
        refusal = argparse_refusal(script, prefix, name, v)
        if prefix == '':  # a positional list, each item judged by the bounds (argparse: at least one)
            items = [as_parsed(b, as_text(x)) for x in v]
            return (len(items) > 0 and all(declared_verdict(script, name, b, x) for x in items)
                    if b.kind != 'custom' else declared_verdict(script, name, b, v)), refusal
        return declared_verdict(script, name, b, as_parsed(b, as_text(v))), refusal
    text = as_text(v)
    require('\0' not in text)  # no command line holds one
    parsed = as_parsed(b, text)
    expected = parsed is not None and declared_verdict(script, name, b, parsed)
    if expected and (script, name) == ('main.py', 'num_seeds'):  # seeds seed..seed+N-1 (seed 0 here) are 32-bit
        expected = parsed - 1 <= 2 ** 32 - 1
    if expected and script == 'data_gen/train_expert.py' and name in ('buffer_size', 'start_training'):
        expected = parsed <= 1_000_000 if name == 'start_training' else parsed >= 10_000  # the other's default
    if expected and (script, name) == ('data_gen/train_expert.py', 'fall_height'):  # the default env is the ant's
        expected = parsed == 0
    return expected, absl_refusal(script, name, text)


@settings(max_examples=2000, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data())
def test_every_entry_point_refuses_exactly_what_its_bounds_exclude(data, tmp_path_factory):
    entry = data.draw(st.sampled_from(ENTRIES), label='entry')
    value = data.draw(values_for(entry[3]), label='value')
    os.chdir(tmp_path_factory.getbasetemp())  # relative paths drawn as values resolve in a scratch directory
    try:
        expected, refusal = judge(entry, value)
    except NotJudged:
        assume(False)
    finally:
        os.chdir(ROOT)
    script, prefix, name, _ = entry
    assert (refusal is None) == expected, (script, prefix, name, value, refusal)
    if refusal is not None:
        assert '\n' not in refusal and name.partition('@')[0] in refusal, refusal


def test_every_entry_point_at_its_declared_ends():
    """Each flag judged on its own ends and options (a flipped ``<`` or a moved end shows here, whatever the draw)."""
    checked = 0
    for entry in ENTRIES:
        for value in at_the_ends(entry[3]):
            try:
                expected, refusal = judge(entry, value)
            except NotJudged:
                continue
            assert (refusal is None) == expected, (entry[0], entry[1], entry[2], value, refusal)
            checked += 1
    assert checked > 1000


def test_bounds_on_hand_picked_values():
    main = flag_docs.script_flags('main.py')
    assert main['seed'].bounds.high == 2 ** 32 - 1 and main['train_steps'].bounds.low == 1
    assert absl_refusal('main.py', 'seed', '4294967295') is None and absl_refusal('main.py', 'seed', '4294967296')
    assert absl_refusal('main.py', 'eval_tasks', '6') and absl_refusal('main.py', 'eval_temperature', 'nan')
    assert absl_refusal('main.py', 'save_dir', '/proc/none/x')  # permission bits say yes, the file system says no
    assert agent_refusal('hiql', 'discount', 0.99)[1] is None and agent_refusal('hiql', 'discount', 1.0)[1]
    assert agent_refusal('hiql', 'expectile', 1.0)[1] and agent_refusal('gcbc', 'batch_size', 2 ** 31)[1]
    assert agent_refusal('hiql', 'value_p_curgoal', 0.5)[1] == ('value_p_curgoal + value_p_trajgoal + '
                                                                'value_p_randomgoal must sum to 1 (got 1.3).')
    assert agent_refusal('qrl', 'latent_dim', 12)[1]  # IQE groups of 8
    assert absl_refusal('main.py', 'train_steps', '-5') == 'flag --train_steps=-5: -5 is not an integer in the range ' \
                                                          '[1, 2147483647]'
    assert absl_refusal('main.py', 'eval_gaussian', '-0.5') == ('flag --eval_gaussian=-0.5: -0.5 is not a '
                                                                'non-negative number')


def test_combinations_are_refused_at_parse():
    def parse(*args):
        fv = flag_docs.script_flags('main.py')
        fv.unparse_flags()
        try:
            fv(['prog', *args])
        except flags.Error as e:
            return str(e)
        finally:
            fv.unparse_flags()
    assert 'At most one of (resume, overwrite)' in parse('--resume', '--overwrite')
    assert '--num_seeds > 1 needs --sampler=device' in parse('--num_seeds=2', '--sampler=host')
    assert parse('--num_seeds=2') is None and parse('--restore_path=/tmp', '--restore_epoch=3') is None
    assert '--restore_path needs --restore_epoch' in parse('--restore_path=/tmp')
    assert 'must be <= 4294967295' in parse('--seed=4294967294', '--num_seeds=3')
    assert 'At most one of (suboptimal_transitions' in parse('--suboptimal_transitions=3', '--suboptimal_ratio=0.5')


def test_datasets_that_cannot_fit_stop_with_the_estimate(monkeypatch):
    import numpy as np

    from utils import data_setup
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
    monkeypatch.setattr(data_setup, 'available_device_bytes', lambda: (needed - 1, 'gpu'))
    with pytest.raises(UserError, match=r'^The datasets need about 0\.00 GiB on the gpu device but only 0\.00 GiB is '
                                        r'free; use fewer'):
        data_setup.check_fits(needed, 'The datasets', 'use fewer D_low transitions')
    monkeypatch.setattr(data_setup, 'available_device_bytes', lambda: (needed, 'gpu'))
    data_setup.check_fits(needed, 'The datasets', 'use fewer D_low transitions')  # fits exactly: no error


# --- every flag has bounds or a reason -----------------------------------------------------------------------

ABSL_FLAG = re.compile(r"(?:flags\.DEFINE_(\w+)|fd\.(\w+))\(\s*'(\w+)'")
ARGPARSE_FLAG = re.compile(r"add_argument\(\s*'-{0,2}(\w+)'(.*)")
# Checked by the parser itself (booleans, enums, argparse choices) or, for the agent file, by utils/agent_flag.py.
UNCHECKED_KINDS = ('bool', 'enum', 'config_file', 'choice')
# Flags without declared bounds, and why: free text, or checked where their value is used (one line too).
NO_BOUNDS = {
    'main.py': dict(
        dataset_path='read by the dataset loader: a missing or malformed file names the command that makes it',
        suboptimal_dataset_name='read by the dataset loader (same errors as --env_name\'s file)',
        suboptimal_dataset_path='read by the dataset loader (same errors as --dataset_path)'),
    'data_gen/report.py': dict(dataset_names='names parsed by the report: a name of no maze is one error line'),
    'bench/device_check.py': dict(commit='free text, only written into the report'),
    'tools/aggregate.py': dict(
        table='parse_tables: "unknown --table ...; choose from ..."',
        seeds='parse_seeds: "--seeds must be comma-separated integers ..."'),
    'tools/sweep.py': dict(
        experiment='free text: the run group name', cell='parse_cell: one error line naming the bad cell',
        paper_tasks='normalize_task: an unknown task is one error line', cpu_tasks='as --paper_tasks',
        tasks='as --paper_tasks', variants='select_variants: an unknown name is one error line listing the known ones',
        seeds='"seeds" must be integers: one error line', shard='parse_shard: "SHARD must be i/n ..."',
        ray_address='Ray reports a bad address; a missing Ray is one error line', python='the interpreter to run',
        extra_args='passed to main.py, which checks them', dry_run_cmd='tests only'),
}


def defined_flags(script):
    """{flag name: kind} of the flags a script defines, read from its source."""
    found = {}
    for line in open(os.path.join(ROOT, script)):
        if m := ABSL_FLAG.search(line):
            found[m.group(3)] = m.group(1) or m.group(2)
        elif m := ARGPARSE_FLAG.search(line):
            rest = m.group(2)
            found[m.group(1)] = 'bool' if "'store_true'" in rest else 'enum' if 'choices=' in rest else 'argparse'
    return found


@pytest.mark.parametrize('script', SCRIPTS)
def test_every_flag_has_bounds_or_a_reason(script):
    bounded = {name for (prefix, name) in flag_docs.declared_bounds(script) if prefix in ('--', '')}
    reasons = NO_BOUNDS.get(script, {})
    defined = defined_flags(script)
    assert defined, script
    missing = sorted(n for n, kind in defined.items()
                     if kind not in UNCHECKED_KINDS and n not in bounded | set(reasons))
    assert not missing, f'{script}: flags without declared bounds or a reason in NO_BOUNDS: {missing}'
    stale = sorted((bounded | set(reasons)) - set(defined))
    assert not stale, f'{script}: bounds or reasons for flags it does not define: {stale}'


def test_every_agent_entry_has_bounds_or_is_a_switch():
    """An agent's numeric, tuple and string entries all have bounds; booleans and unset placeholders need none."""
    for name, cls in AGENT_CLASSES.items():
        module = flag_docs.importlib.import_module(cls.__module__)
        config = module.get_config()
        unbounded = sorted(k for k, v in config.items() if k not in module.CONFIG_BOUNDS and k != 'agent_name'
                           and v is not None and type(v) is not bool)
        assert not unbounded, (name, unbounded)


def test_errors_md_lists_the_declared_bounds():
    text = open(flag_docs.DOC_PATH).read()
    start, end = text.index(flag_docs.BEGIN), text.index(flag_docs.END) + len(flag_docs.END)
    assert text[start:end] == flag_docs.markdown(), 'docs/errors.md is out of date: python -m tools.flag_docs --write'


# --- end to end: a drawn bad value, one line, exit 2 ---------------------------------------------------------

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
BAD_TEXT = ['-1', '0', 'abc', '1e309', 'nan', '', '/proc/none/x', '99999999999999999999', '-0.5', '2.5', '7', '1.0']


def one_error_line(proc):
    lines = [line for line in proc.stderr.splitlines() if line.strip() and not re.match(r'^[IWE]\d{4} ', line)]
    return proc.returncode == 2 and 'Traceback' not in proc.stderr and len(lines) == 1 and lines[0].startswith('error:')


def outside(script, prefix, name, b, text):
    """Whether ``text`` for this flag is outside its declared bounds (so the run can only stop at its checks)."""
    if prefix == '--agent.':
        try:
            v = eval(text, {})  # noqa: S307 (ml_collections reads an override as a Python literal)
        except Exception:  # noqa: BLE001
            return True
        return not declared_verdict(script, name, b, v)
    parsed = as_parsed(b, text)
    return parsed is None or not declared_verdict(script, name, b, parsed)


# main.py's case stays in the fast tier: the guard of the exit-code wiring; the other scripts' in the e2e tier.
@pytest.mark.parametrize('script', [s if s == 'main.py' else pytest.param(s, marks=pytest.mark.e2e)
                                    for s in sorted(COMMANDS)])
def test_a_bad_value_ends_in_one_line_and_exit_2(script, tmp_path):
    entries = [(p, n, b) for (p, n), b in flag_docs.declared_bounds(script).items() if p]

    @settings(max_examples=3, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])
    @given(case=st.tuples(st.sampled_from(entries), st.sampled_from(BAD_TEXT)))
    def check(case):
        (prefix, name, b), text = case
        assume(outside(script, prefix, name, b, text))
        arg = f'{prefix}{name.partition("@")[0]}={text}'
        extra = ['--agent=agents/' + name.partition('@')[2] + '.py'] if prefix == '--agent.' else []
        proc = subprocess.run([sys.executable, *COMMANDS[script], *extra, arg], cwd=ROOT, capture_output=True,
                              text=True, timeout=300, env=fast_subprocess_env(tmp_path / 'jax_cache'))
        assert one_error_line(proc), (arg, proc.returncode, proc.stderr[-3000:])

    check()


@pytest.mark.e2e
def test_device_check_script_passes_a_bad_value_through_in_one_line(tmp_path):
    proc = subprocess.run(['bash', os.path.join(ROOT, 'scripts', 'device_check.sh'), '--train_budget_s=-1'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env=fast_subprocess_env(tmp_path / 'jax_cache'))
    assert one_error_line(proc), (proc.returncode, proc.stderr[-3000:])
    assert 'flag --train_budget_s=-1.0: must be > 0' in proc.stderr
