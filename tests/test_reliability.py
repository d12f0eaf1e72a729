"""Bad input gets one clear line and exit code 2; faults lose nothing; a killed run resumes exactly.

main.py runs inside the test process (``run``: its own parser, checks and ``main``, output captured) for
the checks of what it says and writes; signals, SIGKILL and exit codes of the process itself go through
the real command line (``run(..., env=...)`` and ``Popen``; the ``e2e`` marker)."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.helpers import (agent_params, assert_user_error, checkpoint_state, default_xla_subprocess_env,
                           fast_subprocess_env, main_command, read_run_file, run_files, run_main, toy_rows, write_npz)
from utils.log_utils import read_csv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAME = 'pointmaze-medium-navigate-v0'
CACHE_ROOT = os.environ.get('TMPDIR', '/tmp')
ENV = fast_subprocess_env(os.path.join(CACHE_ROOT, 'dreamhiql-test-jax-cache'))
# XLA's default optimisation level (the code real runs execute), for the determinism and resume checks.
DEFAULT_XLA_ENV = default_xla_subprocess_env(os.path.join(CACHE_ROOT, 'dreamhiql-test-jax-cache-default-xla'))


@pytest.fixture(scope='module')
def data_dir(pointmaze_dir):
    """The tiny near-expert pointmaze-medium file alone (tests/conftest.py): its noisy dataset is missing."""
    return pointmaze_dir


def run(*args, timeout=600, env=None):
    """main.py with the tiny preset, in this process; as a subprocess with the environment ``env``."""
    return run_main(*args, env=env, timeout=timeout)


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
    'eval_episodes': (['--eval_episodes=0'],
                      'flag --eval_episodes=0: 0 is not an integer in the range [1, 2147483647]'),
    'train_steps': (['--train_steps=-5'], 'flag --train_steps=-5: -5 is not an integer in the range [1, 2147483647]'),
    'subgoal_steps': (['--agent.subgoal_steps=0'], '--agent.subgoal_steps must be in 1..2147483647 (got 0).'),
    'batch_size': (['--agent.batch_size=-1'], '--agent.batch_size must be in 1..2147483647 (got -1).'),
    'probabilities': (['--agent.value_p_curgoal=0.5'], 'must sum to 1'),
    'a_plus': (['--agent=agents/dream_hiql.py', '--agent.a_plus=0.0', '--suboptimal_dataset_name=' + NAME],
               'a_plus (0.0) must be greater'),
    'negative_transitions': (['--suboptimal_dataset_name=' + NAME, '--suboptimal_transitions=-3'],
                             'flag --suboptimal_transitions=-3: -3 is not a positive integer'),
    'negative_ratio': (['--suboptimal_dataset_name=' + NAME, '--suboptimal_ratio=-0.5'],
                       'flag --suboptimal_ratio=-0.5: must be > 0'),
    'too_many': (['--suboptimal_dataset_name=' + NAME, '--suboptimal_transitions=999999'], 'holds only'),
    'both_size_flags': (['--suboptimal_dataset_name=' + NAME, '--suboptimal_transitions=10', '--suboptimal_ratio=0.5'],
                        'At most one of (suboptimal_transitions, suboptimal_ratio) must have a value other than None.'),
    'preset': (['--preset=huge'], 'flag --preset=huge: value should be one of <cpu|cpu_long|none|tiny>'),
    'no_d_low': (['--agent=agents/dream_hiql.py'],
                 'pointmaze-medium-navigate_noise30-v0.npz does not exist; make it with: python '
                 'data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 --dataset_type=navigate --noise=30'),
    'warmup': (['--agent=agents/dream_hiql.py', '--agent.warmup_steps=-1', '--suboptimal_dataset_name=' + NAME],
               '--agent.warmup_steps must be in 0..2147483647 (got -1).'),
    'discount': (['--agent.discount=1.5'], '--agent.discount must be in [0, 1) (got 1.5).'),
    'expectile': (['--agent.expectile=1'], '--agent.expectile must be in (0, 1) (got 1'),
    'resume_and_overwrite': (['--resume', '--overwrite'],
                             'flags resume=True, overwrite=True: At most one of (resume, overwrite) must be True.'),
    'discount_of_one': (['--agent.discount=1'], '--agent.discount must be in [0, 1) (got 1.0).'),
    'seeds_past_32_bits': (['--seed=4294967295', '--num_seeds=2'], '--seed + --num_seeds - 1 must be <= 4294967295'),
    'restore_without_epoch': (['--restore_path=/tmp'], '--restore_path needs --restore_epoch=STEP'),
    # Refused before any data is read: DreamHIQL without its noisy file would otherwise stop at the data.
    'discrete_dream_hiql': (['--agent=agents/dream_hiql.py', '--agent.discrete=True'],
                            '--agent.discrete=True / --agent.encoder=None: this implementation supports continuous '
                            'actions and state observations only'),
    'encoder_hiql': (['--agent.encoder=impala_small'], '--agent.encoder=impala_small: this implementation supports'),
    'num_seeds_on_host_sampler': (['--num_seeds=2', '--sampler=host'],
                                  'flags num_seeds=2, sampler=host: --num_seeds > 1 needs --sampler=device'),
}


@pytest.mark.parametrize('case', sorted(FLAG_CASES))
def test_out_of_range_values(case, data_dir, tmp_path):
    args, fragment = FLAG_CASES[case]
    assert_user_error(run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *args), fragment)


def test_unknown_agent_file_and_config_key(data_dir, tmp_path):
    for args, fragments in ((['--agent=agents/nope.py'], ['--agent=agents/nope.py: no such agent config file']),
                            (['--agent.no_such_key=3'],
                             ['--agent.no_such_key: agents/hiql.py has no config entry', "'no_such_key'"]),
                            (['--agent=agents/gcbc.py', '--agent.novelty_hidden_dims=(8,)'],
                             ['--agent.novelty_hidden_dims: agents/gcbc.py has no config entry']),
                            (['--agent.lr=1e-3', '--agent.batch_sise=8'],
                             ["--agent.batch_sise: agents/hiql.py has no config entry 'batch_sise' (did you mean "
                              "'batch_size'?); known entries: actor_geom_sample,"]),
                            (['--agent=README.md'], ['--agent=README.md could not be read as an agent config (',
                                                     'an agent file defines get_config()']),
                            (['--agent=agents/__init__.py'], ["has no attribute 'get_config'"])):
        assert_user_error(run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *args), *fragments)


def test_unregistered_agent_name(data_dir, tmp_path):
    config_file = tmp_path / 'unregistered_agent.py'
    config_file.write_text('from agents.hiql import get_config as hiql_config\n\n\n'
                           'def get_config():\n    config = hiql_config()\n'
                           "    config.agent_name = 'not_an_agent'\n    return config\n")
    proc = run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', f'--agent={config_file}')
    assert_user_error(proc, f"Agent config {config_file} names agent_name='not_an_agent', which is not registered "
                            'in agents/__init__.py')


def test_two_dataset_agent_on_a_dataset_without_a_default_noisy_one(tmp_path):
    # cube-single-v0 (a manipulation task, outside the maze bodies): 28-D observations, 5-D actions.
    name = 'cube-single-play-v0'
    path = write_npz(tmp_path / f'{name}.npz', toy_rows([50, 50], obs_dim=28, act_dim=5))
    proc = run(f'--env_name={name}', f'--dataset_path={path}', f'--save_dir={tmp_path}', '--agent=agents/dream_hiql.py')
    assert_user_error(proc, f'dream_hiql trains on two datasets and {name} has no default noisy one: pass '
                            '--suboptimal_dataset_name or --suboptimal_dataset_path.')


# The other entry points of docs/errors.md with a one-line error: (command, exit code, message).
OTHER_ENTRY_POINTS = {
    'bench_scale': ([os.path.join(ROOT, 'bench', 'bench.py'), '--scales=huge'], 2,
                    "error: flag --scales=['huge']: must be a comma-separated list of cpu, paper, tiny (see --help)."),
    'aggregate_reps': (['-m', 'tools.aggregate', '{tmp}', '--out_dir={tmp}/out', '--reps=10'], 2,
                       'error: python -m tools.aggregate: argument --reps: must be >= 100; the default is 10000 (got 10) (see --help).'),
}


@pytest.mark.parametrize('case', sorted(OTHER_ENTRY_POINTS))
@pytest.mark.e2e
def test_other_entry_points_print_one_error_line(case, tmp_path):
    args, code, message = OTHER_ENTRY_POINTS[case]
    args = [arg.replace('{tmp}', str(tmp_path)) for arg in args]
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == code and 'Traceback' not in proc.stderr, (proc.returncode, proc.stderr[-2000:])
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    assert lines[-1].startswith(message) and [line for line in lines if 'error:' in line] == [lines[-1]], lines


# --- faults ------------------------------------------------------------------------------------


def final_params(run_dir, step):
    (path,) = run_files(run_dir, f'params_{step}.*')
    return agent_params(read_run_file(path))


def assert_same_tree(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same_tree(a[k], b[k])
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def long_run_flags(train_steps):
    return [f'--train_steps={train_steps}', '--log_interval=20', f'--eval_interval={train_steps // 2}',
            f'--save_interval={train_steps}', '--seed=4']


LONG = long_run_flags(400)


def checkpoint_step(run_dir):
    return int(checkpoint_state(run_dir)['step'])


# The cheap XLA level that the other subprocess tests use, and XLA's default level (fewer steps: it compiles
# longer), at which real runs execute.
@pytest.mark.e2e
@pytest.mark.parametrize('xla,train_steps', [('fast', 400), ('default', 200)])
def test_killed_run_resumes_to_identical_parameters(data_dir, tmp_path, xla, train_steps):
    env = ENV if xla == 'fast' else DEFAULT_XLA_ENV
    assert ('--xla_backend_optimization_level=0' in env['XLA_FLAGS']) == (xla == 'fast')
    common = [f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *long_run_flags(train_steps)]
    reference = run(*common, '--run_name=ref', env=env)
    assert reference.returncode == 0, reference.stderr[-3000:]
    run_dir = tmp_path / 'Debug' / 'killed'
    proc = subprocess.Popen(main_command(*common, '--run_name=killed'), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)
    deadline = time.time() + 300
    while time.time() < deadline:  # wait until a few checkpoints exist, then kill between two of them
        if (run_dir / 'train.csv').exists() and len(read_csv(str(run_dir / 'train.csv'))) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    stopped_at = checkpoint_step(run_dir)
    assert 0 < stopped_at < train_steps
    resumed = run(*common, '--run_name=killed', '--resume', env=env)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert f'Resuming from step {stopped_at}' in resumed.stdout
    entries = json.load(open(run_dir / 'environment.json'))  # the first start and the resume, each recorded
    assert [e['start_step'] for e in entries] == [0, stopped_at]
    assert_same_tree(final_params(tmp_path / 'Debug' / 'ref', train_steps), final_params(run_dir, train_steps))
    steps = [r['step'] for r in read_csv(str(run_dir / 'eval.csv'))]
    assert steps == [1, train_steps // 2, train_steps]
    train_steps_logged = [r['step'] for r in read_csv(str(run_dir / 'train.csv'))]
    assert train_steps_logged == list(range(20, train_steps + 1, 20))
    times = [r['time/train_time'] for r in read_csv(str(run_dir / 'train.csv'))]
    assert all(a < b for a, b in zip(times, times[1:])), times  # counts on from the killed session's time
    ref_rows = read_csv(str(tmp_path / 'Debug' / 'ref' / 'eval.csv'))
    got_rows = read_csv(str(run_dir / 'eval.csv'))
    strip = lambda rows: [{k: v for k, v in r.items() if not k.startswith('time/')} for r in rows]  # noqa: E731
    assert strip(ref_rows) == strip(got_rows)


class Killed(BaseException):
    """Stands for SIGKILL inside the test process: not an Exception, so nothing in main.py catches it."""


def test_run_stopped_after_a_checkpoint_resumes_to_identical_parameters(data_dir, tmp_path, monkeypatch):
    """In this process, the path the SIGKILL test reaches through a subprocess: the run dies right after
    the real rolling-checkpoint save of step 100 wrote its file; ``--resume`` continues from that file and
    ends with the parameters and evaluations of a run that was never stopped."""
    from utils import run_dir as rundir

    train_steps = 200
    common = [f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *long_run_flags(train_steps)]
    reference = run(*common, '--run_name=ref')
    assert reference.returncode == 0, reference.stderr[-3000:]
    save_rolling = rundir.save_rolling

    def save_then_die(agent, run_dir, step, *args):
        save_rolling(agent, run_dir, step, *args)
        if step == 100:
            raise Killed
    monkeypatch.setattr(rundir, 'save_rolling', save_then_die)
    with pytest.raises(Killed):
        run(*common, '--run_name=killed')
    monkeypatch.setattr(rundir, 'save_rolling', save_rolling)
    run_dir = tmp_path / 'Debug' / 'killed'
    assert checkpoint_step(run_dir) == 100 and not run_files(run_dir, f'params_{train_steps}.*')
    resumed = run(*common, '--run_name=killed', '--resume')
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert 'Resuming from step 100' in resumed.stdout
    assert_same_tree(final_params(tmp_path / 'Debug' / 'ref', train_steps), final_params(run_dir, train_steps))
    strip = lambda rows: [{k: v for k, v in r.items() if not k.startswith('time/')} for r in rows]  # noqa: E731
    for log in ('eval.csv', 'train.csv'):
        assert strip(read_csv(str(run_dir / log))) == strip(read_csv(str(tmp_path / 'Debug' / 'ref' / log))), log


def wait_for_train_rows(run_dir, rows, poll_s, timeout_s=300):
    """Until the run has logged ``rows`` train.csv rows (or ``timeout_s`` passed)."""
    deadline = time.time() + timeout_s
    while time.time() < deadline and not ((run_dir / 'train.csv').exists()
                                          and len(read_csv(str(run_dir / 'train.csv'))) >= rows):
        time.sleep(poll_s)


@pytest.mark.e2e
def test_sigterm_saves_and_exits_cleanly(data_dir, tmp_path):
    run_dir = tmp_path / 'Debug' / 'term'
    proc = subprocess.Popen(main_command(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', *LONG, '--run_name=term'),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    wait_for_train_rows(run_dir, 2, poll_s=0.05)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert 'Traceback' not in err and '--resume' in err
    step = checkpoint_step(run_dir)
    assert step == read_csv(str(run_dir / 'train.csv'))[-1]['step']


def test_nan_loss_stops_with_step_and_loss_named(data_dir, tmp_path):
    proc = run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', '--run_name=nan', '--agent.lr=1e30',
               '--train_steps=40', '--log_interval=10')
    assert proc.returncode == 3, (proc.stdout[-2000:], proc.stderr[-2000:])
    message = proc.stderr.strip().splitlines()[-1]
    assert 'non-finite loss at step' in message and 'training' not in message.split('(')[0]
    assert 'value_loss' in message or 'actor_loss' in message or 'grad' in message, message
    bad_step = int(message.split('non-finite loss at step ')[1].split()[0])
    assert checkpoint_step(tmp_path / 'Debug' / 'nan') < bad_step  # intact and loadable


def test_unreadable_checkpoint_on_resume(data_dir, tmp_path):
    common = [f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', '--run_name=broken', '--train_steps=10',
              '--log_interval=10', '--eval_interval=10', '--save_interval=10']
    first = run(*common)
    assert first.returncode == 0, first.stderr[-3000:]
    (path,) = run_files(tmp_path / 'Debug' / 'broken', 'checkpoint.*')  # the rolling checkpoint, whatever its format
    data = open(path, 'rb').read()
    for broken in (data[:len(data) // 2], b'\x00not a checkpoint\xff' * 50):  # truncated; not a checkpoint at all
        with open(path, 'wb') as f:
            f.write(broken)
        assert_user_error(run(*common, '--resume'), path, 'unreadable', 'pass --overwrite to restart the run')


@pytest.mark.e2e
def test_second_signal_exits_at_once_without_a_checkpoint(data_dir, tmp_path):
    """docs/errors.md: a second SIGTERM exits as soon as Python sees it, without finishing the chunk or writing a
    checkpoint. The signals arrive during the evaluation at step 20 (many short calls, so Python sees each one
    promptly; five sequential episodes of up to 1000 steps take seconds): the train.csv row of step 20 is
    written just before that evaluation starts, and the rolling checkpoint is then still the one of step 1."""
    run_dir = tmp_path / 'Debug' / 'twice'
    proc = subprocess.Popen(main_command(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', '--run_name=twice',
                                     '--train_steps=400', '--log_interval=20', '--eval_interval=20',
                                     '--save_interval=400', '--eval_episodes=5', '--eval_num_envs=1'),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    wait_for_train_rows(run_dir, 1, poll_s=0.01)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)  # long enough for Python to run the first handler, so that the second is a second call
    proc.send_signal(signal.SIGTERM)
    sent = time.time()
    _, err = proc.communicate(timeout=120)
    waited = time.time() - sent
    assert proc.returncode in (128 + signal.SIGTERM, -signal.SIGTERM), (proc.returncode, err[-2000:])
    assert 'Traceback' not in err, err[-3000:]
    assert 'checkpoint saved' not in err, err[-2000:]  # the first signal's orderly stop did not happen
    assert [r['step'] for r in read_csv(str(run_dir / 'eval.csv'))] == [1]  # step 20's evaluation was cut short
    assert checkpoint_step(run_dir) == 1  # nothing was written after the second signal; the last file loads
    assert waited < 30, waited


def test_resume_with_nothing_to_resume_starts_a_fresh_run(data_dir, tmp_path):
    """--resume on a run directory that does not exist yet starts the run (sweeps pass --resume to every cell)."""
    proc = run(f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', '--run_name=fresh', '--train_steps=2',
               '--log_interval=1', '--eval_interval=2', '--save_interval=2', '--resume')
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert 'Resuming' not in proc.stdout
    assert [r['step'] for r in read_csv(tmp_path / 'Debug' / 'fresh' / 'eval.csv')] == [1, 2]


def test_an_older_pickle_checkpoint_is_not_resumed(data_dir, tmp_path):
    """A run directory whose rolling checkpoint is an older version's pickled checkpoint.pkl: --resume (with or
    without --allow_pickle, which is for OGBench's params files) names the missing checkpoint.msgpack."""
    import json
    import pickle

    from flax.serialization import msgpack_restore

    common = [f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', '--run_name=old', '--train_steps=2',
              '--log_interval=2', '--eval_interval=2', '--save_interval=2']
    first = run(*common)
    assert first.returncode == 0, first.stderr[-3000:]
    run_dir = tmp_path / 'Debug' / 'old'
    new_path = run_dir / 'checkpoint.msgpack'
    payload = msgpack_restore(new_path.read_bytes())  # rewritten in the older pickle layout
    (run_dir / 'checkpoint.pkl').write_bytes(pickle.dumps(dict(agent=msgpack_restore(payload['agent']),
                                                               **json.loads(payload['meta']))))
    new_path.unlink()
    for extra in ((), ('--allow_pickle',)):
        assert_user_error(run(*common, '--resume', *extra), str(run_dir), 'no checkpoint.msgpack',
                          '--overwrite')
