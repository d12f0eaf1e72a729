"""Faults a cluster job meets: a full disk, two processes on one run directory, a resume with other settings,
a resume before the first checkpoint, and data too thin for the sampler. Each ends in one line or in a
correct continuation (docs/errors.md)."""

import errno
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import assert_user_error, run_main, toy_rows, write_npz
from utils import files
from utils.log_utils import read_csv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAME = 'pointmaze-medium-navigate-v0'
NOISY = 'pointmaze-medium-navigate_noise30-v0'


@pytest.fixture(scope='module')
def data_dir(pointmaze_dir):
    return pointmaze_dir


def common(data_dir, tmp_path, name, steps=20):
    return [f'--dataset_dir={data_dir}', f'--save_dir={tmp_path}', f'--run_name={name}', f'--train_steps={steps}',
            '--log_interval=10', '--eval_interval=10', f'--save_interval={steps}']


def temporaries(run_dir):
    return [n for n in os.listdir(run_dir) if files.TEMPORARY_RE.search(n)]


def steps_of(run_dir, log):
    return [r['step'] for r in read_csv(str(run_dir / log))]


# --- a full disk ---------------------------------------------------------------------------------------------


def full_disk_on(monkeypatch, name, nth):
    """Make the ``nth`` flush to disk of a temporary file of ``name`` fail with ENOSPC (its bytes are written)."""
    real_fsync, seen = os.fsync, []

    def fsync(fd):
        target = os.readlink(f'/proc/self/fd/{fd}')
        if os.path.basename(target).startswith(f'{name}.tmp.'):
            seen.append(target)
            if len(seen) == nth:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_fsync(fd)
    monkeypatch.setattr(files.os, 'fsync', fsync)


@pytest.mark.parametrize('name, nth, resumes_at', [
    ('checkpoint.msgpack', 2, 1),  # the rolling checkpoint of step 10 (the 2nd): the one of step 1 stays
    ('params_20.msgpack', 1, 10),  # the final params: written before the rolling checkpoint of step 20
])
def test_full_disk_is_one_line_leaves_no_temporary_and_resume_continues(data_dir, tmp_path, monkeypatch, name, nth,
                                                                       resumes_at):
    args = common(data_dir, tmp_path, 'full')
    full_disk_on(monkeypatch, name, nth)
    proc = run_main(*args)
    assert proc.returncode == 4, (proc.returncode, proc.stderr[-2000:])
    lines = [line for line in proc.stderr.splitlines() if line.startswith('error:')]
    assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr[-2000:]
    run_dir = tmp_path / 'Debug' / 'full'
    assert f'No space left to write {run_dir / name}' in lines[0] and 'it needs' in lines[0] and 'free' in lines[0]
    assert '--resume' in lines[0]
    assert temporaries(run_dir) == []
    monkeypatch.undo()  # space is back
    resumed = run_main(*args, '--resume')
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f'Resuming from step {resumes_at}' in resumed.stdout
    assert steps_of(run_dir, 'eval.csv') == [1, 10, 20] and os.path.exists(run_dir / 'params_20.msgpack')


def test_write_failure_other_than_space_names_the_file(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError(errno.EIO, os.strerror(errno.EIO))
    monkeypatch.setattr(files.os, 'fsync', refuse)
    with pytest.raises(files.WriteError, match=f'Could not write {tmp_path / "x.json"} \\(Input/output error\\)'):
        files.write_text_atomic(str(tmp_path / 'x.json'), '{}')
    assert os.listdir(tmp_path) == []


def dead_pid():
    proc = subprocess.Popen([sys.executable, '-c', 'pass'])
    proc.wait()
    return proc.pid  # ended and reaped: no live process has it (until the system reuses it)


def test_leftover_temporaries_are_swept_at_start_and_live_ones_kept(data_dir, tmp_path):
    run_dir = tmp_path / 'Debug' / 'sweep'
    run_dir.mkdir(parents=True)
    sleeper = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
    try:
        dead, live = f'checkpoint.msgpack.tmp.{dead_pid()}', f'train.csv.tmp.{sleeper.pid}'
        for name in (dead, live):
            (run_dir / name).write_bytes(b'half a file')
        proc = run_main(*common(data_dir, tmp_path, 'sweep', steps=2), '--resume')
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert temporaries(run_dir) == [live]
    finally:
        sleeper.kill()
    # the generator's own leftovers: only its file's, beside other files
    (tmp_path / f'{NAME}.npz.partial.msgpack.tmp.{dead_pid()}').write_bytes(b'x')
    (tmp_path / f'{NOISY}.npz.tmp.{dead_pid()}').write_bytes(b'x')
    removed = files.sweep_temporaries(str(tmp_path), prefix=NAME)
    assert [os.path.basename(p) for p in removed] == [f'{NAME}.npz.partial.msgpack.tmp.{removed[0].split(".")[-1]}']


# --- one process per run directory ---------------------------------------------------------------------------


def hold_lock(run_dir):
    """Another process that takes ``run_dir``'s lock and keeps it until killed."""
    code = (f'import sys, time; sys.path.insert(0, {ROOT!r}); from utils import run_dir; '
            f'run_dir.lock({str(run_dir)!r}); print("locked", flush=True); time.sleep(120)')
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'locked'
    return proc


def test_a_second_process_on_a_run_directory_refuses_and_a_dead_ones_lock_is_taken_over(data_dir, tmp_path):
    import socket
    run_dir = tmp_path / 'Debug' / 'shared'
    owner = hold_lock(run_dir)
    try:
        proc = run_main(*common(data_dir, tmp_path, 'shared', steps=2), '--seed=1')
        assert_user_error(proc, f'Run directory {run_dir} is in use by process {owner.pid} on {socket.gethostname()}',
                          '--run_name')
        assert not (run_dir / 'flags.json').exists()
    finally:
        owner.kill()
        owner.wait()
    proc = run_main(*common(data_dir, tmp_path, 'shared', steps=2), '--seed=1')
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f'took over {run_dir / "run.lock"} from process {owner.pid}' in proc.stderr
    assert (run_dir / 'run.lock').read_text() == ''  # released when the run ended


# --- what a resume may change --------------------------------------------------------------------------------


@pytest.fixture
def stopped_run(data_dir, tmp_path):
    """A run trained to step 10 of its flags (log and evaluation every 10)."""
    args = common(data_dir, tmp_path, 'r', steps=10)
    proc = run_main(*args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return args, tmp_path / 'Debug' / 'r'


def test_resume_with_other_settings_refuses_naming_the_keys(stopped_run, tmp_path):
    args, run_dir = stopped_run
    before = (run_dir / 'flags.json').read_bytes()
    other_file = tmp_path / 'my_hiql.py'
    other_file.write_text(open(os.path.join(ROOT, 'agents', 'hiql.py')).read())  # the same agent, shapes included
    for extra, named in ((['--agent.batch_size=16'], 'agent.batch_size (32 -> 16)'),
                         (['--agent.lr=0.001'], 'agent.lr (0.0003 -> 0.001)'),
                         (['--seed=3'], 'seed (0 -> 3)'),
                         (['--eval_episodes=3'], 'eval_episodes (1 -> 3)'),
                         ([f'--agent={other_file}'], 'agent_file')):
        proc = run_main(*args, '--train_steps=20', '--resume', *extra)
        assert_user_error(proc, f'--resume of {run_dir} with other settings than it was trained with', named)
        assert 'unreadable' not in proc.stderr and 'train_steps' not in proc.stderr.split('with:')[-1].split(';')[0]
    assert (run_dir / 'flags.json').read_bytes() == before


def test_resume_may_lengthen_a_run_and_each_start_is_recorded(stopped_run, tmp_path, data_dir):
    args, run_dir = stopped_run
    proc = run_main(*args, '--train_steps=20', '--eval_interval=20', '--resume')
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'Resuming from step 10' in proc.stdout and steps_of(run_dir, 'eval.csv') == [1, 10, 20]
    record = json.loads((run_dir / 'flags.json').read_text())
    assert record['flags']['train_steps'] == 20
    assert [s['step'] for s in record['starts']] == [0, 10]
    assert record['starts'][1]['changed'] == {'eval_interval': [10, 20], 'train_steps': [10, 20]}
    # a resume of the finished run leaves every file as it is
    files_before = {n: (run_dir / n).read_bytes() for n in os.listdir(run_dir) if n != 'run.lock'}
    again = run_main(*args, '--train_steps=20', '--eval_interval=20', '--resume')
    assert again.returncode == 0, again.stderr[-2000:]
    assert f'{run_dir}: already finished at step 20' in again.stdout
    assert {n: (run_dir / n).read_bytes() for n in os.listdir(run_dir) if n != 'run.lock'} == files_before


class Killed(BaseException):
    """Stands for SIGKILL inside the test process."""


def test_resume_before_the_first_checkpoint_starts_from_step_0(data_dir, tmp_path, monkeypatch):
    from utils import run_dir as rundir

    def die(*args, **kwargs):
        raise Killed
    monkeypatch.setattr(rundir, 'save_rolling', die)  # killed while writing the first rolling checkpoint
    args = common(data_dir, tmp_path, 'early', steps=10)
    with pytest.raises(Killed):
        run_main(*args)
    monkeypatch.undo()
    run_dir = tmp_path / 'Debug' / 'early'
    assert (run_dir / 'flags.json').exists() and not (run_dir / 'checkpoint.msgpack').exists()
    proc = run_main(*args, '--resume')
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f'{run_dir} has no checkpoint.msgpack yet' in proc.stderr and 'starting it from step 0' in proc.stderr
    assert steps_of(run_dir, 'eval.csv') == [1, 10] and steps_of(run_dir, 'train.csv') == [10]


# --- data too thin for the sampler ---------------------------------------------------------------------------


@pytest.fixture
def one_row(tmp_path):
    """A noisy dataset of a single stored row: an episode with no transition."""
    return write_npz(tmp_path / 'one_row.npz', toy_rows([1]))


@pytest.mark.parametrize('agent', ['agents/dream_hiql.py', 'agents/hiql.py'])
def test_a_noisy_dataset_without_transitions_is_refused(data_dir, tmp_path, one_row, agent):
    proc = run_main(*common(data_dir, tmp_path, 'thin', steps=2), f'--agent={agent}',
                    f'--suboptimal_dataset_path={one_row}')
    assert_user_error(proc, f'The suboptimal dataset {one_row} holds no transitions (1 rows)',
                      '--env_name=pointmaze-medium-v0', '--noise=30')  # the noisy dataset's command


def test_a_noisy_dataset_smaller_than_its_batch_is_refused_under_dreamhiql(data_dir, tmp_path):
    path = write_npz(tmp_path / 'short.npz', toy_rows([6, 6]))  # 10 transitions, batches of 32
    proc = run_main(*common(data_dir, tmp_path, 'thin', steps=2), '--agent=agents/dream_hiql.py',
                    f'--suboptimal_dataset_path={path}')
    assert_user_error(proc, 'holds only 10 transitions (12 rows), fewer than the 32 one batch draws from')
    merged = run_main(*common(data_dir, tmp_path, 'merged', steps=2), f'--suboptimal_dataset_path={path}')
    assert merged.returncode == 0, merged.stderr[-2000:]  # merged, 10 transitions are 10 more


def test_a_main_dataset_smaller_than_a_batch_is_refused(tmp_path):
    write_npz(tmp_path / f'{NAME}.npz', toy_rows([6, 6]))
    proc = run_main(*common(tmp_path, tmp_path, 'small', steps=2))
    assert_user_error(proc, 'holds only 10 transitions', 'lower --agent.batch_size', '--noise=0.5')


def test_an_empty_noisy_file_names_the_noisy_command(data_dir, tmp_path):
    empty = tmp_path / 'empty.npz'
    np.savez(empty, observations=np.zeros((0, 2), np.float32), actions=np.zeros((0, 2), np.float32),
             terminals=np.zeros(0, bool))
    proc = run_main(*common(data_dir, tmp_path, 'empty', steps=2), '--agent=agents/dream_hiql.py',
                    f'--suboptimal_dataset_path={empty}')
    assert_user_error(proc, f'Dataset file {empty} is empty', '--noise=30')
