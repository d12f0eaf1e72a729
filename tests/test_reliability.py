"""Bad input gets one clear line and exit code 2; faults lose nothing; a killed run resumes exactly."""

import os
import pickle
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from data_gen.generate_locomaze import generate
from tests.helpers import fast_subprocess_env, toy_rows
from utils.log_utils import read_csv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAME = 'pointmaze-medium-navigate-v0'
ENV = fast_subprocess_env(os.path.join(os.environ.get('TMPDIR', '/tmp'), 'dreamhiql-test-jax-cache'))


@pytest.fixture(scope='module')
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp('data')
    generate('pointmaze-medium-v0', 'navigate', 0.5, 6, 101, seed=0, save_path=str(d / f'{NAME}.npz'), progress=False)
    return d


def main_cmd(*args):
    return [sys.executable, os.path.join(ROOT, 'main.py'), '--preset=tiny', '--progress=false', '--eval_tasks=1',
            '--eval_episodes=1', *args]


def run(*args, timeout=600):
    return subprocess.run(main_cmd(*args), cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=ENV)


def assert_user_error(proc, *fragments):
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    assert 'Traceback' not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    message = lines[-1]
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def write_bad(path, **changes):
    rows = toy_rows([50, 50])
    rows.update(changes)
    rows = {k: v for k, v in rows.items() if v is not None}
    np.savez(path, **rows)
    return str(path)


BAD_FILES = {
    'missing_keys': (dict(actions=None), 'lacks keys'),
    'wrong_shape': (dict(actions=np.zeros(100, np.float32)), 'expected (N, obs_dim)'),
    'length_mismatch': (dict(terminals=np.r_[np.zeros(98, bool), [True]]), 'same length'),
    'wrong_dtype': (dict(observations=np.array([['a', 'b']] * 100)), 'dtype'),
    'nan': (dict(observations=np.where(np.arange(200).reshape(100, 2) == 77, np.nan, 1.0).astype(np.float32)),
            'NaN or inf (first at row 38)'),
    'no_final_terminal': (dict(terminals=np.r_[np.zeros(49, bool), [True], np.zeros(50, bool)]),
                          'does not end with a terminal'),
    'empty': (dict(observations=np.zeros((0, 2), np.float32), actions=np.zeros((0, 2), np.float32),
                   terminals=np.zeros(0, bool)), 'is empty'),
    'obs_dim': (dict(observations=np.zeros((100, 3), np.float32)), 'expects 2 and 2'),
}


@pytest.mark.parametrize('case', sorted(BAD_FILES))
def test_bad_dataset_files(case, tmp_path):
    changes, fragment = BAD_FILES[case]
    path = write_bad(tmp_path / f'{NAME}.npz', **changes)
    assert_user_error(run(f'--dataset_path={path}', f'--save_dir={tmp_path}'), fragment)


def test_truncated_file(data_dir, tmp_path):
    data = open(data_dir / f'{NAME}.npz', 'rb').read()
    path = tmp_path / f'{NAME}.npz'
    path.write_bytes(data[: len(data) // 2])
    assert_user_error(run(f'--dataset_path={path}', f'--save_dir={tmp_path}'), 'corrupted or truncated',
                      'generate_locomaze.py')


def test_suboptimal_shape_mismatch(data_dir, tmp_path):
    bad = write_bad(tmp_path / 'low.npz', observations=np.zeros((100, 3), np.float32))
    assert_user_error(run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', '--agent=agents/dream_hiql.py',
                          f'--suboptimal_dataset_path={bad}'), 'dim 3')


FLAG_CASES = {
    'eval_episodes': (['--eval_episodes=0'], '--eval_episodes must be > 0'),
    'train_steps': (['--train_steps=-5'], '--train_steps must be > 0'),
    'subgoal_steps': (['--agent.subgoal_steps=0'], '--agent.subgoal_steps must be > 0'),
    'batch_size': (['--agent.batch_size=-1'], '--agent.batch_size must be > 0'),
    'probabilities': (['--agent.value_p_curgoal=0.5'], 'must sum to 1'),
    'a_plus': (['--agent=agents/dream_hiql.py', '--agent.a_plus=0.0', '--suboptimal_dataset_name=' + NAME],
               'a_plus (0.0) must be greater'),
    'negative_transitions': (['--suboptimal_dataset_name=' + NAME, '--suboptimal_transitions=-3'],
                             '--suboptimal_transitions must be > 0'),
    'negative_ratio': (['--suboptimal_dataset_name=' + NAME, '--suboptimal_ratio=-0.5'],
                       '--suboptimal_ratio must be > 0'),
    'too_many': (['--suboptimal_dataset_name=' + NAME, '--suboptimal_transitions=999999'], 'holds only'),
    'preset': (['--preset=huge'], 'Unknown --preset'),
    'no_d_low': (['--agent=agents/dream_hiql.py'],
                 'pointmaze-medium-navigate_noise30-v0.npz does not exist; make it with: python '
                 'data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 --dataset_type=navigate --noise=30'),
    'warmup': (['--agent=agents/dream_hiql.py', '--agent.warmup_steps=-1', '--suboptimal_dataset_name=' + NAME],
               'warmup_steps must be >= 0'),
}


@pytest.mark.parametrize('case', sorted(FLAG_CASES))
def test_out_of_range_values(case, data_dir, tmp_path):
    args, fragment = FLAG_CASES[case]
    assert_user_error(run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *args), fragment)


def test_unknown_agent_file_and_config_key(data_dir, tmp_path):
    for args, fragment in ((['--agent=agents/nope.py'], 'nope.py'), (['--agent.no_such_key=3'], 'no_such_key')):
        proc = run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *args)
        assert proc.returncode != 0 and fragment in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr


# --- faults ------------------------------------------------------------------------------------


def final_params(run_dir, step):
    with open(os.path.join(run_dir, f'params_{step}.pkl'), 'rb') as f:
        return pickle.load(f)['agent']['network']['params']


def assert_same_tree(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same_tree(a[k], b[k])
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


LONG = ['--train_steps=400', '--log_interval=20', '--eval_interval=200', '--save_interval=400', '--seed=4']


def test_killed_run_resumes_to_identical_parameters(data_dir, tmp_path):
    common = [f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *LONG]
    reference = run(*common, '--run_name=ref')
    assert reference.returncode == 0, reference.stderr[-3000:]
    run_dir = tmp_path / 'Debug' / 'killed'
    proc = subprocess.Popen(main_cmd(*common, '--run_name=killed'), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=ENV)
    deadline = time.time() + 300
    while time.time() < deadline:  # wait until a few checkpoints exist, then kill between two of them
        if (run_dir / 'train.csv').exists() and len(read_csv(str(run_dir / 'train.csv'))) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stopped_at = pickle.load(open(run_dir / 'checkpoint.pkl', 'rb'))['step']
    assert 0 < stopped_at < 400
    resumed = run(*common, '--run_name=killed', '--resume')
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert f'Resuming from step {stopped_at}' in resumed.stdout
    assert_same_tree(final_params(tmp_path / 'Debug' / 'ref', 400), final_params(run_dir, 400))
    steps = [r['step'] for r in read_csv(str(run_dir / 'eval.csv'))]
    assert steps == [1, 200, 400]
    train_steps = [r['step'] for r in read_csv(str(run_dir / 'train.csv'))]
    assert train_steps == list(range(20, 401, 20))
    times = [r['time/train_time'] for r in read_csv(str(run_dir / 'train.csv'))]
    assert all(a < b for a, b in zip(times, times[1:])), times  # counts on from the killed session's time
    ref_rows = read_csv(str(tmp_path / 'Debug' / 'ref' / 'eval.csv'))
    got_rows = read_csv(str(run_dir / 'eval.csv'))
    strip = lambda rows: [{k: v for k, v in r.items() if not k.startswith('time/')} for r in rows]  # noqa: E731
    assert strip(ref_rows) == strip(got_rows)


def test_sigterm_saves_and_exits_cleanly(data_dir, tmp_path):
    run_dir = tmp_path / 'Debug' / 'term'
    proc = subprocess.Popen(main_cmd(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *LONG, '--run_name=term'),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    deadline = time.time() + 300
    while time.time() < deadline and not ((run_dir / 'train.csv').exists()
                                          and len(read_csv(str(run_dir / 'train.csv'))) >= 2):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert 'Traceback' not in err and '--resume' in err
    step = pickle.load(open(run_dir / 'checkpoint.pkl', 'rb'))['step']
    assert step == read_csv(str(run_dir / 'train.csv'))[-1]['step']


def test_nan_loss_stops_with_step_and_loss_named(data_dir, tmp_path):
    proc = run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', '--run_name=nan', '--agent.lr=1e30',
               '--train_steps=40', '--log_interval=10')
    assert proc.returncode == 3, (proc.stdout[-2000:], proc.stderr[-2000:])
    message = proc.stderr.strip().splitlines()[-1]
    assert 'non-finite loss at step' in message and 'training' not in message.split('(')[0]
    assert 'value_loss' in message or 'actor_loss' in message or 'grad' in message, message
    bad_step = int(message.split('non-finite loss at step ')[1].split()[0])
    checkpoint = pickle.load(open(tmp_path / 'Debug' / 'nan' / 'checkpoint.pkl', 'rb'))  # intact and loadable
    assert checkpoint['step'] < bad_step
