"""Atomic writes and checksums, the one place files are written (standard library only).

Every file the project writes (checkpoints, CSV and JSON logs, datasets, tables, figures, copied run
logs) goes to a temporary file beside its target, is flushed to disk and is then renamed over it, so a
kill or a power cut leaves the previous file or none, never half of one; only a child process's live
output log (:func:`open_log`) is written as it comes. tests/test_layers.py finds any other writer. A
write that fails (a full disk, a lost mount) removes its temporary file and raises :class:`WriteError`,
one line naming the file (and, for a full disk, the space it needed and what is free);
:func:`sweep_temporaries` removes those that a killed process left.
Checksums are sha256 hex digests.
"""

import contextlib
import errno
import hashlib
import os
import re
import shutil

TEMPORARY_RE = re.compile(r'\.tmp\.(\d+)$')  # what temporary_path appends: .tmp.<pid>
NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


class WriteError(OSError):
    """A file could not be written; the message is one line naming it and what to do."""


def _size_text(n):
    for unit in ('bytes', 'KiB', 'MiB', 'GiB', 'TiB'):
        if n < 1024 or unit == 'TiB':
            return f'{n:.0f} {unit}' if unit == 'bytes' else f'{n:.1f} {unit}'
        n /= 1024


def write_failure(path, error, size=None):
    """The one-line :class:`WriteError` for ``error`` raised while writing ``path`` (``size``: bytes it needed)."""
    if getattr(error, 'errno', None) in NO_SPACE:
        try:
            free = f'{_size_text(shutil.disk_usage(os.path.dirname(os.path.abspath(path))).free)} free'
        except OSError:
            free = 'free space unknown'
        needed = f'it needs {_size_text(size)}, ' if size is not None else ''
        return WriteError(getattr(error, 'errno', None), f'No space left to write {path} ({needed}{free}); free '
                          'some space and run the same command again (a training run continues with --resume).')
    return WriteError(getattr(error, 'errno', None), f'Could not write {path} ({error.strerror or error}).')


def _remove_quietly(path):
    with contextlib.suppress(OSError):
        os.remove(path)


def temporary_path(path):
    """The temporary file :func:`atomic_output` writes before the rename: beside ``path``, named by the process."""
    return f'{path}.tmp.{os.getpid()}'


def _fsync(path):
    """Flush a written file's blocks to disk, so that the rename never points at data still in a cache."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_output(path, sync=True):
    """Yield a temporary path beside ``path``; on leaving, flush it to disk (unless the writer did, ``sync=False``)
    and rename it to ``path``. Anything that writes to a path (``open``, ``fig.savefig``, ``shutil.copyfile``) can
    write through it."""
    tmp = temporary_path(path)
    try:
        yield tmp
        if sync:
            _fsync(tmp)
        os.replace(tmp, path)
    except BaseException as e:
        _remove_quietly(tmp)
        if isinstance(e, OSError) and not isinstance(e, WriteError):
            raise write_failure(path, e) from None
        raise


def _write_synced(path, data, mode, newline=None):
    """``data`` into the temporary file of ``path``, flushed to disk; a failure names ``len(data)``."""
    with atomic_output(path, sync=False) as tmp:
        try:
            with open(tmp, mode, **({} if 'b' in mode else {'newline': newline})) as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
        except OSError as e:
            raise write_failure(path, e, len(data) if isinstance(data, bytes) else len(data.encode())) from None


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` through a temporary file (flushed to disk) and a rename."""
    _write_synced(path, data, 'wb')


def write_text_atomic(path, text, newline=None):
    """Write ``text`` to ``path`` through :func:`atomic_output`. ``newline=''`` keeps line ends as they are
    (CSV text from the ``csv`` module)."""
    _write_synced(path, text, 'w', newline)


def save_figure(fig, path, **savefig_kwargs):
    """A matplotlib figure written atomically, in the format its file name ends with (``.png``, ``.pdf``)."""
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format=os.path.splitext(path)[1][1:] or 'png', **savefig_kwargs)


def copy_file(source, path):
    """``source``'s bytes to ``path``, atomically."""
    with atomic_output(path) as tmp:
        shutil.copyfile(source, tmp)


def open_log(path, mode='a'):
    """A log file for a child process's output as it comes: the one writer that cannot be atomic (its output
    has no end to wait for); appended by default, so a restarted job keeps what its earlier attempts printed."""
    return open(path, mode)


def sha256_bytes(data):
    return hashlib.sha256(data).hexdigest()


def sha256_file(path):
    """The sha256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def sweep_temporaries(directory, prefix=''):
    """Remove the temporary files (``<name>.tmp.<pid>``, names starting with ``prefix``) in ``directory``
    that no live process of this machine is writing; returns the paths removed."""
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        match = TEMPORARY_RE.search(name)
        if match and name.startswith(prefix) and not _alive(int(match.group(1))):
            path = os.path.join(directory, name)
            _remove_quietly(path)
            removed.append(path)
    return removed
