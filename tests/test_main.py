"""main.py end to end on a tiny generated dataset: run inside the test process through main.py's own parser,
checks and ``main`` (the fast tier), and through the real command line where the process boundary is the point
(exit codes, XLA's default optimisation level; the ``e2e`` marker)."""

import json
import os
import subprocess
from importlib import metadata

import numpy as np
import pytest

from tests import helpers
from tests.helpers import default_xla_subprocess_env, fast_subprocess_env, run_files
from utils.log_utils import read_csv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CACHE_ROOT = os.environ.get('TMPDIR', '/tmp')
ENV = fast_subprocess_env(os.path.join(CACHE_ROOT, 'dreamhiql-test-jax-cache'))
# XLA's default optimisation level (the code real runs execute), for the determinism check.
DEFAULT_XLA_ENV = default_xla_subprocess_env(os.path.join(CACHE_ROOT, 'dreamhiql-test-jax-cache-default-xla'))
DATASET = 'pointmaze-medium-navigate-v0'  # in tests/conftest.py's pointmaze_pair_dir


@pytest.fixture(scope='module')
def dataset_dir(pointmaze_pair_dir):
    """Both tiny pointmaze-medium datasets (tests/conftest.py)."""
    return str(pointmaze_pair_dir)


def git_head():
    """This checkout's 7-digit commit, with ``-dirty`` when tracked files differ from it, as git's
    plumbing prints them ('unknown' outside a git checkout)."""
    def git(*args):
        return subprocess.run(['git', '-C', ROOT, *args], capture_output=True, text=True)
    head = git('rev-parse', '--short=7', 'HEAD')
    if head.returncode != 0:
        return 'unknown'
    dirty = git('status', '--porcelain', '--untracked-files=no').stdout.strip()
    return head.stdout.strip() + ('-dirty' if dirty else '')


TINY = ('--preset=tiny', '--progress=false', '--eval_tasks=2', '--eval_episodes=1')


def run_main(*args, check=True, env=None):
    """main.py with the tiny preset and two evaluation tasks: in this process, or a subprocess given ``env``."""
    return helpers.run_main(*args, tiny=TINY, env=env, check=check)


def without_time_columns(rows):
    return [{k: v for k, v in r.items() if not k.startswith('time/')} for r in rows]


@pytest.fixture(scope='module')
def two_runs(dataset_dir, tmp_path_factory):
    save_dir = str(tmp_path_factory.mktemp('exp'))
    outs = [run_main(f'--dataset_dir={dataset_dir}', f'--save_dir={save_dir}', f'--run_name=run{i}', '--seed=1')
            for i in range(2)]
    return save_dir, outs


def test_end_to_end_writes_run_directory(two_runs):
    save_dir, outs = two_runs
    run_dir = os.path.join(save_dir, 'Debug', 'run0')
    assert {'flags.json', 'train.csv', 'eval.csv'} <= set(os.listdir(run_dir))
    assert len(run_files(run_dir, 'params_40.*')) == 1  # the step-40 checkpoint, whatever its format
    flags = json.load(open(os.path.join(run_dir, 'flags.json')))
    assert flags['agent']['agent_name'] == 'hiql' and flags['agent']['batch_size'] == 32  # tiny preset applied
    assert flags['flags']['train_steps'] == 40 and flags['flags']['seed'] == 1
    train = read_csv(os.path.join(run_dir, 'train.csv'))
    assert [r['step'] for r in train] == [10, 20, 30, 40]
    evals = read_csv(os.path.join(run_dir, 'eval.csv'))
    assert [r['step'] for r in evals] == [1, 20, 40]
    assert 'evaluation/overall_success' in evals[0] and 'evaluation/task2_success' in evals[0]
    assert 'overall' in outs[0].stdout and 'task1' in outs[0].stdout
    [entry] = json.load(open(os.path.join(run_dir, 'environment.json')))  # one start, nothing resumed
    assert entry['start_step'] == 0 and entry['packages']['jax'] == metadata.version('jax')
    assert entry['commit'] == git_head() and entry['backend'] == 'cpu'


def assert_identical_logs(save_dir, names):
    logs = [read_csv(os.path.join(save_dir, 'Debug', name, 'train.csv')) for name in names]
    assert len(logs[0]) > 0 and without_time_columns(logs[0]) == without_time_columns(logs[1])
    evals = [read_csv(os.path.join(save_dir, 'Debug', name, 'eval.csv')) for name in names]
    assert len(evals[0]) > 0 and without_time_columns(evals[0]) == without_time_columns(evals[1])


def test_same_seed_gives_identical_logs(two_runs):
    assert_identical_logs(two_runs[0], ['run0', 'run1'])


@pytest.mark.e2e
def test_same_seed_gives_identical_logs_at_default_xla_optimisation(dataset_dir, tmp_path):
    """The same check with XLA's default optimisation level (the other runs here use the cheapest one)."""
    assert 'optimization_level' not in DEFAULT_XLA_ENV['XLA_FLAGS'] and 'optimization_level' in ENV['XLA_FLAGS']
    for name in ('opt0', 'opt1'):
        run_main(f'--dataset_dir={dataset_dir}', f'--save_dir={tmp_path}', f'--run_name={name}', '--seed=1',
                 '--train_steps=20', '--eval_tasks=1', '--eval_episodes=1', env=DEFAULT_XLA_ENV)
    assert_identical_logs(str(tmp_path), ['opt0', 'opt1'])


@pytest.mark.e2e  # two vmapped seeds compile their own program; tests/test_fast_paths.py checks the same in-process
def test_num_seeds_writes_one_run_dir_per_seed_matching_single_runs(two_runs, dataset_dir, tmp_path):
    proc = run_main(f'--dataset_dir={dataset_dir}', f'--save_dir={tmp_path}', '--run_name=multi', '--seed=1',
                    '--num_seeds=2')
    assert 'vmapped seeds are slower' in proc.stderr  # the CPU note
    dirs = sorted(os.listdir(os.path.join(str(tmp_path), 'Debug')))
    assert dirs == ['multi_sd001', 'multi_sd002']
    for d, seed in zip(dirs, (1, 2)):
        flags = json.load(open(os.path.join(str(tmp_path), 'Debug', d, 'flags.json')))
        assert flags['flags']['seed'] == seed
    save_dir, _ = two_runs  # seed 1 trained alone
    single = without_time_columns(read_csv(os.path.join(save_dir, 'Debug', 'run0', 'train.csv')))
    vmapped = without_time_columns(read_csv(os.path.join(str(tmp_path), 'Debug', 'multi_sd001', 'train.csv')))
    assert [r['step'] for r in vmapped] == [r['step'] for r in single]
    for a, b in zip(single, vmapped):
        for key in a:
            np.testing.assert_allclose(b[key], a[key], rtol=1e-3, atol=1e-4, err_msg=key)


@pytest.mark.e2e  # two runs of their own; the preset rule is unit-tested (tests/test_datasets.py)
def test_explicit_override_beats_preset_and_host_sampler_trains_on_the_same_batches(dataset_dir, tmp_path):
    """--sampler=host calls the device path's sampler with the same keys, one dispatch a step: the same batches,
    so the same losses up to the float rounding of a fused loop against single steps."""
    common = (f'--dataset_path={dataset_dir}/{DATASET}.npz', f'--save_dir={tmp_path}', '--agent.batch_size=16',
              '--train_steps=12')
    run_main(*common, '--run_name=r', '--sampler=host')
    run_main(*common, '--run_name=device')
    flags = json.load(open(tmp_path / 'Debug' / 'r' / 'flags.json'))
    assert flags['agent']['batch_size'] == 16 and flags['flags']['train_steps'] == 12
    host, device = (read_csv(str(tmp_path / 'Debug' / name / 'train.csv')) for name in ('r', 'device'))
    assert [r['step'] for r in host] == [10, 12]
    for a, b in zip(host, device):
        for key in (k for k in a if k.startswith(('training/', 'validation/')) and 'grad/' not in k):
            assert float(a[key]) == pytest.approx(float(b[key]), rel=1e-3, abs=1e-5), key


def test_the_agent_file_is_read_once(dataset_dir, tmp_path):
    """ml_collections reads --agent's file; nothing else executes it a second time (no precheck, no preset)."""
    counter = tmp_path / 'reads.txt'
    agent_file = tmp_path / 'counting_hiql.py'
    agent_file.write_text(f'open({str(counter)!r}, "a").write("read\\n")\nfrom agents.hiql import get_config\n')
    proc = run_main(f'--agent={agent_file}', '--agent.batch_size=8', '--preset=cpu', f'--dataset_dir={tmp_path}',
                    f'--save_dir={tmp_path}', check=False)
    assert proc.returncode == 2 and 'does not exist; make it with' in proc.stderr  # the run got as far as the data
    assert counter.read_text() == 'read\n'


def test_missing_dataset_names_the_generate_command(tmp_path):
    """Through the real command line: the one-line error and exit code 2 of the process itself."""
    proc = run_main(f'--dataset_dir={tmp_path}', f'--save_dir={tmp_path}', check=False, env=ENV)
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('error: ') and 'does not exist' in err[0]
    assert 'python data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 --dataset_type=navigate' in err[0]
    assert 'Traceback' not in proc.stderr


def test_existing_run_directory_is_not_overwritten(two_runs, dataset_dir):
    save_dir, _ = two_runs
    proc = run_main(f'--dataset_dir={dataset_dir}', f'--save_dir={save_dir}', '--run_name=run0', '--seed=1',
                    check=False)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr, proc.stderr
    message = proc.stderr.strip().splitlines()[-1]
    run_dir = os.path.join(save_dir, 'Debug', 'run0')
    assert message == (f'error: Run directory {run_dir} already holds a run; pass --resume to continue it, '
                       '--run_name=NEW_NAME for a new one, or --overwrite to restart it.'), message


@pytest.fixture(scope='module')
def noisy_path(dataset_dir):
    return os.path.join(dataset_dir, 'pointmaze-medium-navigate_noise30-v0.npz')


def test_dream_hiql_decoupled_end_to_end(dataset_dir, noisy_path, tmp_path):
    """A two-dataset agent given no D_low flag reads its maze's noisy dataset (the paper's D_low) beside D_high."""
    run_main(f'--dataset_dir={dataset_dir}', f'--save_dir={tmp_path}', '--run_name=d', '--agent=agents/dream_hiql.py',
             '--suboptimal_transitions=300')
    flags = json.load(open(tmp_path / 'Debug' / 'd' / 'flags.json'))
    assert flags['data']['mode'] == 'decoupled' and flags['data']['suboptimal_transitions'] == 300
    assert flags['data']['suboptimal_path'] == noisy_path
    assert flags['data']['suboptimal_dataset_name'] == 'pointmaze-medium-navigate_noise30-v0'
    assert flags['agent']['warmup_steps'] == 1000 // 32 + 1  # one pass over D_high (1000 transitions, batch 32)
    rows = read_csv(str(tmp_path / 'Debug' / 'd' / 'train.csv'))
    row = rows[-1]
    for key in ('novelty/r_high', 'novelty/r_low', 'low_actor/explore_share', 'low_actor/in_warmup',
                'explore_value/value_loss', 'low_actor/v_explore_mean'):
        assert f'training/{key}' in row
    # Warm-up covers updates 1..32: on at steps 10-30, off at step 40.
    assert [r['training/low_actor/in_warmup'] for r in rows] == [1.0, 1.0, 1.0, 0.0]


@pytest.mark.e2e  # a run of its own; the merge itself is unit-tested (tests/test_datasets.py)
def test_baseline_with_suboptimal_dataset_trains_on_the_merge(dataset_dir, noisy_path, tmp_path):
    run_main(f'--dataset_dir={dataset_dir}', f'--save_dir={tmp_path}', '--run_name=m',
             f'--suboptimal_dataset_path={noisy_path}', '--suboptimal_ratio=0.5', '--train_steps=10')
    data = json.load(open(tmp_path / 'Debug' / 'm' / 'flags.json'))['data']
    assert data['mode'] == 'merged' and data['merged_transitions'] == 1000 + 500
