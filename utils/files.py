"""Atomic writes and checksums, the one place files are written (standard library only).

Every file the project writes (checkpoints, CSV and JSON logs, datasets, tables, figures, copied run
logs) goes to a temporary file beside its target and is then renamed over it, so a kill leaves the
previous file or none, never half of one. Checksums are sha256 hex digests.
"""

import contextlib
import hashlib
import os


def temporary_path(path):
    """The temporary file :func:`atomic_output` writes before the rename: beside ``path``, named by the process."""
    return f'{path}.tmp.{os.getpid()}'


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path``; on leaving, rename it to ``path``. Anything that writes to a
    path (``open``, ``fig.savefig``, ``shutil.copyfile``) can write through it."""
    tmp = temporary_path(path)
    yield tmp
    os.replace(tmp, path)


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` through a temporary file (flushed to disk) and a rename."""
    with atomic_output(path) as tmp:
        with open(tmp, 'wb') as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def write_text_atomic(path, text, newline=None):
    """Write ``text`` to ``path`` through :func:`atomic_output`. ``newline=''`` keeps line ends as they are
    (CSV text from the ``csv`` module)."""
    with atomic_output(path) as tmp:
        with open(tmp, 'w', newline=newline) as f:
            f.write(text)


def sha256_bytes(data):
    return hashlib.sha256(data).hexdigest()


def sha256_file(path):
    """The sha256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()
