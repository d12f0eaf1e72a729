"""The run directory's life cycle: its name, one process at a time (a lock), refusing to mix two runs,
the record a resume is checked against, the rolling checkpoint that ``--resume`` continues from, and
stop requests (SIGTERM / SIGINT) that end a run at a safe point.

A run directory ``<save_dir>/<run_group>/<run_name>`` holds ``flags.json``, ``train.csv``,
``eval.csv``, ``params_<step>.msgpack``, the rolling ``checkpoint.msgpack`` and, while a process
trains in it, ``run.lock``. Both checkpoints are msgpack in one envelope with a checksum
(``utils.flax_utils``), which cannot run code when opened.

The lock is an advisory ``flock`` on ``run.lock``, which holds the owner's pid, host and start time:
the kernel drops it when its process dies, however it dies, so a lock left by a killed run is taken
over (and said so) and never needs a human. It needs a filesystem with working ``flock`` (local
disks and NFS do).
"""

import fcntl
import json
import os
import signal
import socket
import sys
import time

from utils.files import sweep_temporaries
from utils.validation import UserError

# The checkpoint code (JAX, flax) is imported where it is used, so that tools/ can read these names
# without loading JAX.

ROLLING_CHECKPOINT = 'checkpoint.msgpack'


def run_dir_for(save_dir, run_group, run_name, env_name, agent_name, seed, num_seeds):
    """``<save_dir>/<run_group>/<name>``: ``run_name`` (suffixed by the seed when one process trains
    several), or ``<env_name>_<agent_name>_sd<seed>``."""
    if run_name is None:
        name = f'{env_name}_{agent_name}_sd{seed:03d}'
    else:
        name = run_name if num_seeds == 1 else f'{run_name}_sd{seed:03d}'
    return os.path.join(save_dir, run_group, name)


LOCK = 'run.lock'
_HELD = {}  # run_dir -> the open file descriptor that holds its lock


def _read_owner(fd):
    os.lseek(fd, 0, os.SEEK_SET)
    try:
        return json.loads(os.read(fd, 4096).decode() or 'null')
    except (ValueError, UnicodeDecodeError):
        return None


def _owner_text(owner):
    if not isinstance(owner, dict):
        return 'another process'
    return f"process {owner.get('pid')} on {owner.get('host')} (started {owner.get('started')})"


def lock(run_dir):
    """Hold ``run_dir``'s lock until :func:`unlock` or the process ends; a second process refuses at once."""
    if run_dir in _HELD:
        return
    os.makedirs(run_dir, exist_ok=True)
    path = os.path.join(run_dir, LOCK)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        owner = _read_owner(fd)
        os.close(fd)
        raise UserError(f'Run directory {run_dir} is in use by {_owner_text(owner)}; wait for it to end, or give '
                        'this run another --run_name.') from None
    previous = _read_owner(fd)
    if previous:
        print(f'Note: took over {path} from {_owner_text(previous)}, which ended without releasing it.',
              file=sys.stderr)
    me = dict(pid=os.getpid(), host=socket.gethostname(), started=time.strftime('%Y-%m-%d %H:%M:%S'))
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(me).encode(), 0)
    os.fsync(fd)
    _HELD[run_dir] = fd


def unlock(run_dir):
    """Release the lock (an empty ``run.lock`` left behind says the run ended cleanly)."""
    fd = _HELD.pop(run_dir, None)
    if fd is not None:
        os.ftruncate(fd, 0)
        os.close(fd)


def unlock_all():
    for run_dir in list(_HELD):
        unlock(run_dir)


def prepare(run_dir, overwrite, resume):
    """Lock the directory, sweep what killed writes left, and refuse to mix two runs unless told how
    (resume or overwrite). Returns whether there is a checkpoint to resume from; ``--resume`` without one
    starts from step 0 and says so."""
    lock(run_dir)
    sweep_temporaries(run_dir)
    exists = os.path.exists(os.path.join(run_dir, 'flags.json'))
    if exists and not (overwrite or resume):
        raise UserError(f'Run directory {run_dir} already holds a run; pass --resume to continue it, '
                        '--run_name=NEW_NAME for a new one, or --overwrite to restart it.')
    resuming = resume and has_checkpoint(run_dir)
    if resume and not resuming and os.path.exists(os.path.join(run_dir, 'checkpoint.pkl')):
        raise UserError(f'Run directory {run_dir} has no {ROLLING_CHECKPOINT} to resume from, only an older '
                        "version's checkpoint.pkl; pass --overwrite to restart it.")
    if resume and not resuming and exists:
        print(f'Note: {run_dir} has no {ROLLING_CHECKPOINT} yet (the run stopped before its first one); '
              'starting it from step 0.', file=sys.stderr)
    if overwrite or (resume and not resuming):
        for name in ('train.csv', 'eval.csv', ROLLING_CHECKPOINT):
            if os.path.exists(os.path.join(run_dir, name)):
                os.remove(os.path.join(run_dir, name))
    return resuming


# --- the run's record (flags.json) and what a resume may change -----------------------------------------

# Flags that change neither what is trained nor how it is scored: how long, how often to log, where files are.
RESUMABLE_FLAGS = frozenset({'train_steps', 'log_interval', 'eval_interval', 'save_interval', 'progress',
                             'enable_wandb', 'plot_maps', 'video_episodes', 'video_frame_skip', 'resume', 'overwrite',
                             'num_seeds', 'save_dir', 'dataset_dir', 'dataset_path', 'suboptimal_dataset_path'})


def _comparable(record):
    """What must be equal for a resume to continue the same run: the agent config and file, the seed and every
    other flag, and the data (file names and sizes, not their directories)."""
    flat = {f'agent.{k}': v for k, v in record.get('agent', {}).items()}
    flat.update({k: v for k, v in record.get('flags', {}).items() if k not in RESUMABLE_FLAGS})
    flat['agent_file'] = os.path.normpath(record['agent_file']) if record.get('agent_file') else None
    for key, value in record.get('data', {}).items():
        flat[f'data.{key}'] = os.path.basename(value) if key.endswith('_path') and value else value
    return json.loads(json.dumps(flat, default=str))  # tuples as lists, as read back from flags.json


def record_differences(old, new):
    """``key (old -> new)`` for each entry a resume may not change, sorted."""
    a, b = _comparable(old), _comparable(new)
    return [f'{k} ({a.get(k)!r} -> {b.get(k)!r})' for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]


def read_record(run_dir):
    try:
        with open(os.path.join(run_dir, 'flags.json')) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def check_resume(run_dir, new):
    """Refuse to continue ``run_dir`` with settings other than those that produced it (one line, the keys)."""
    old = read_record(run_dir)
    if old is None:
        raise UserError(f'{run_dir}/flags.json is missing or unreadable, so nothing says what the checkpoint was '
                        'trained with; pass --overwrite to restart the run.')
    differences = record_differences(old, new)
    if differences:
        raise UserError(f'--resume of {run_dir} with other settings than it was trained with: '
                        f'{", ".join(differences)}; resume with its own settings (its flags.json), or start another '
                        'run (--run_name=NEW_NAME) or this one again (--overwrite).')


def appended_record(run_dir, new, start_step, resuming):
    """``new`` with the run's ``starts``: every earlier start, then this one (its step, time, and the
    resumable flags it changed)."""
    old = read_record(run_dir) if resuming else None
    starts = list(old.get('starts', [])) if old else []
    start = dict(step=int(start_step), started=time.strftime('%Y-%m-%d %H:%M:%S'))
    if old:
        before, after = old.get('flags', {}), new['flags']
        start['changed'] = {k: [before.get(k), after[k]] for k in sorted(RESUMABLE_FLAGS & set(after))
                            if k not in ('resume', 'overwrite') and before.get(k) != after[k]}
    return dict(new, starts=starts + [start])


def checkpoint_path(run_dir):
    """The rolling checkpoint a resume reads."""
    return os.path.join(run_dir, ROLLING_CHECKPOINT)


def has_checkpoint(run_dir):
    return os.path.exists(checkpoint_path(run_dir))


def save_rolling(agent, run_dir, step, train_time):
    """One atomic file with everything a killed run needs to continue exactly: the agent (its own PRNG key
    included; batch keys are folded from the seed and the step), the step, and the training time so far (so
    that a resumed run's ``time/train_time`` keeps counting from there)."""
    from utils.flax_utils import save_checkpoint

    meta = dict(step=int(step), train_time=float(train_time))
    save_checkpoint(os.path.join(run_dir, ROLLING_CHECKPOINT), agent, meta)


def load_rolling(agent, run_dir):
    """(agent restored from the rolling checkpoint, its meta dict with step and train_time)."""
    from utils.flax_utils import CheckpointError, load_checkpoint

    path = checkpoint_path(run_dir)
    try:
        return load_checkpoint(path, agent)
    except CheckpointError as e:
        raise UserError(f'{str(e).rstrip(".")}; pass --overwrite to restart the run.') from None


def resume(seed_agents, run_dirs):
    """Every seed from its rolling checkpoint: (agents, step, training seconds so far)."""
    agents, states = [], []
    for agent, run_dir in zip(seed_agents, run_dirs):
        agent, state = load_rolling(agent, run_dir)
        agents.append(agent)
        states.append(state)
    if len({s['step'] for s in states}) != 1:
        raise UserError(f'The seeds of this run stopped at different steps {[s["step"] for s in states]}; '
                        'resume them one by one with --num_seeds=1.')
    # train_time is absent in checkpoints written before it was kept.
    return agents, states[0]['step'], states[0].get('train_time', 0.0)


class StopRequest:
    """SIGTERM / SIGINT ask the loop to checkpoint and exit after the current chunk; a second one exits now."""

    def __init__(self):
        self.signum = None
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        if self.signum is not None:  # a second signal: stop now
            sys.exit(128 + signum)
        self.signum = signum
