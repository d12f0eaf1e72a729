"""A SIGKILL in the middle of a checkpoint write leaves the previous checkpoint intact.

A child process writes a large checkpoint over and over with ``utils.flax_utils.atomic_write_bytes`` (the
writer behind the agent checkpoints and the generated dataset files); the test kills it while a write is
half done and checks that the file at the checkpoint's path is still the last complete version, byte for
byte, and that the cut-short write stayed in its temporary file.
"""

import os
import pickle
import signal
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAYLOAD_BYTES = 64 * 2**20  # large enough that one write takes many milliseconds


def content(version, size):
    """Version ``version`` of the checkpoint: a pickled dict whose payload is ``size`` bytes of version % 251."""
    return pickle.dumps({'version': version, 'payload': np.full(size, version % 251, np.uint8)}, protocol=4)


# The writer: the same versions 0, 1, 2, ... one after the other, each with the project's atomic writer.
CHILD = """
import sys

from tests.test_checkpoint_kill import content
from utils.flax_utils import atomic_write_bytes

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


def kill_mid_write(path, full_size, timeout=120):
    """Start a writer and SIGKILL it while a write is half done (its temporary file, or the checkpoint itself
    for a writer that is not atomic, holds part of a version). Returns the temporary file's path, and whether
    the kill landed inside a write (False when the write finished between the last look and the kill)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, os.environ.get('PYTHONPATH', '')]).rstrip(os.pathsep))
    proc = subprocess.Popen([sys.executable, '-c', CHILD, path, str(PAYLOAD_BYTES)], cwd=ROOT, env=env,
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


def test_sigkill_during_a_checkpoint_write_keeps_the_previous_file(tmp_path):
    path = str(tmp_path / 'checkpoint.pkl')
    full_size = len(content(0, PAYLOAD_BYTES))
    for _ in range(5):
        tmp, inside_a_write = kill_mid_write(path, full_size)
        if inside_a_write:
            break
        for name in os.listdir(tmp_path):  # start the next try from an empty directory
            os.remove(tmp_path / name)
    assert inside_a_write, 'no kill landed inside a write in five tries'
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
