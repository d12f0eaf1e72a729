"""A SIGKILL in the middle of a checkpoint write leaves the previous checkpoint intact.

Two writers, each in a child process that writes version after version until the test kills it while a
write is half done: ``utils.run_dir.save_rolling`` on a real HIQL agent at the default network sizes, the
call main.py makes for its rolling ``checkpoint.msgpack``, and ``utils.files.atomic_write_bytes`` on a
large pickle (the writer behind the agent checkpoints and the generated dataset files). Either way the
file at the checkpoint's path must still be the last complete version, byte for byte (and, for the rolling
checkpoint, load back through ``utils.run_dir.load_rolling``), and the cut-short write must have stayed in
its temporary file.
"""

import os
import pickle
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAYLOAD_BYTES = 64 * 2**20  # large enough that one write takes many milliseconds


def content(version, size):
    """Version ``version`` of the checkpoint: a pickled dict whose payload is ``size`` bytes of version % 251."""
    return pickle.dumps({'version': version, 'payload': np.full(size, version % 251, np.uint8)}, protocol=4)


# The writer: the same versions 0, 1, 2, ... one after the other, each with the project's atomic writer.
CHILD = """
import sys

from tests.test_checkpoint_kill import content
from utils.files import atomic_write_bytes

path, size = sys.argv[1], int(sys.argv[2])
version = 0
while True:
    atomic_write_bytes(path, content(version, size))
    version += 1
"""


def partly_written(paths, full_size):
    """Whether one of ``paths`` exists with some but not all of a checkpoint's bytes."""
    for p in paths:
        try:
            if 0 < os.stat(p).st_size < full_size:
                return True
        except FileNotFoundError:
            pass
    return False


def kill_mid_write(child, args, path, full_size, timeout=300):
    """Start the writer ``child`` (Python code run with ``args``) and SIGKILL it while a write is half done (its
    temporary file, or the checkpoint itself for a writer that is not atomic, holds part of a version). Returns
    the temporary file's path, and whether the kill landed inside a write (False when the write finished between
    the last look and the kill)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, os.environ.get('PYTHONPATH', '')]).rstrip(os.pathsep))
    proc = subprocess.Popen([sys.executable, '-c', child, *args], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    tmp = f'{path}.tmp.{proc.pid}'  # atomic_write_bytes's temporary file
    deadline = time.time() + timeout
    try:
        while time.time() < deadline:
            # Version 0 is complete once the checkpoint exists in full; then wait for a later write to be half done.
            if os.path.exists(path) and partly_written([tmp, path], full_size):
                proc.send_signal(signal.SIGKILL)
                break
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        else:
            raise AssertionError('the writer never got half-way through a write')
    finally:
        proc.kill()
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    return tmp, partly_written([tmp, path], full_size)


def killed_inside_a_write(child, args, path, full_size, directory):
    """:func:`kill_mid_write` until a kill lands inside a write (five tries, each from an empty directory)."""
    for _ in range(5):
        tmp, inside_a_write = kill_mid_write(child, args, path, full_size)
        if inside_a_write:
            return tmp
        for name in os.listdir(directory):
            os.remove(os.path.join(directory, name))
    raise AssertionError('no kill landed inside a write in five tries')


@pytest.mark.e2e  # the atomic writer on a synthetic file (the real rolling-checkpoint save: the next test)
def test_sigkill_during_a_checkpoint_write_keeps_the_previous_file(tmp_path):
    path = str(tmp_path / 'checkpoint.pkl')
    full_size = len(content(0, PAYLOAD_BYTES))
    tmp = killed_inside_a_write(CHILD, [path, str(PAYLOAD_BYTES)], path, full_size, tmp_path)
    with open(path, 'rb') as f:
        data = f.read()
    state = pickle.loads(data)  # loads ...
    version = state['version']
    assert data == content(version, PAYLOAD_BYTES)  # ... and is a complete version, byte for byte
    assert state['payload'].shape == (PAYLOAD_BYTES,) and np.all(state['payload'] == version % 251)
    # The killed write was the next version, cut short in its temporary file; it replaced nothing.
    with open(tmp, 'rb') as f:
        partial = f.read()
    assert 0 < len(partial) < full_size
    assert partial == content(version + 1, PAYLOAD_BYTES)[:len(partial)]
    assert sorted(os.listdir(tmp_path)) == sorted(['checkpoint.pkl', os.path.basename(tmp)])


# --- the rolling checkpoint, written the way main.py writes it ------------------------------------


def rolling_agent():
    """HIQL at its default sizes (three layers of 512): a rolling checkpoint of about 45 MB."""
    import jax.numpy as jnp

    from agents.hiql import HIQLAgent, get_config
    return HIQLAgent.create(0, jnp.zeros((1, 2)), jnp.zeros((1, 2)), get_config())


def rolling_meta(version):
    """What version ``version`` saves besides the agent: its step and the training seconds."""
    return dict(step=version, train_time=float(version))


ROLLING_CHILD = """
import sys

from tests.test_checkpoint_kill import rolling_agent, rolling_meta
from utils import run_dir as rundir

agent, version = rolling_agent(), 0
while True:
    rundir.save_rolling(agent, sys.argv[1], **rolling_meta(version))
    version += 1
"""


@pytest.mark.e2e  # a child process killed mid-write; the fast tier resumes after the real save in-process
def test_sigkill_during_main_py_s_rolling_checkpoint_keeps_the_previous_one(tmp_path):
    import jax

    from utils import run_dir as rundir

    agent = rolling_agent()  # the child's agent: same seed, same parameters
    run_dir = tmp_path / 'run'
    os.makedirs(run_dir)
    path = str(run_dir / rundir.ROLLING_CHECKPOINT)

    def version_bytes(version):
        """The bytes save_rolling writes for ``version`` (written here to a directory of their own)."""
        other = tmp_path / f'reference_{version}'
        os.makedirs(other, exist_ok=True)
        rundir.save_rolling(agent, str(other), **rolling_meta(version))
        with open(other / rundir.ROLLING_CHECKPOINT, 'rb') as f:
            return f.read()

    # the versions differ in a few bytes of meta data only: a write is partial well below any version's size
    full_size = len(version_bytes(0)) - 4096
    tmp = killed_inside_a_write(ROLLING_CHILD, [str(run_dir)], path, full_size, run_dir)
    restored, meta = rundir.load_rolling(agent, str(run_dir))  # loads: its checksum matches its contents
    version = meta['step']
    assert meta == dict(step=version, train_time=float(version))
    with open(path, 'rb') as f:
        assert f.read() == version_bytes(version)  # a complete version, byte for byte
    params = (restored.network.params, agent.network.params)
    assert all(np.array_equal(a, b) for a, b in zip(*(jax.tree_util.tree_leaves(p) for p in params)))
    # the killed write was the next version, cut short in its temporary file; it replaced nothing
    with open(tmp, 'rb') as f:
        partial = f.read()
    assert 0 < len(partial) < full_size
    assert partial == version_bytes(version + 1)[:len(partial)]
    assert sorted(os.listdir(run_dir)) == sorted([rundir.ROLLING_CHECKPOINT, os.path.basename(tmp)])
