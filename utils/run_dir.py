"""The run directory's life cycle: its name, refusing to mix two runs, the rolling checkpoint that
``--resume`` continues from, and stop requests (SIGTERM / SIGINT) that end a run at a safe point.

A run directory ``<save_dir>/<run_group>/<run_name>`` holds ``flags.json``, ``train.csv``,
``eval.csv``, ``params_<step>.msgpack`` and the rolling ``checkpoint.msgpack``. Both checkpoints are
msgpack in one envelope with a checksum (``utils.flax_utils``), which cannot run code when opened.
"""

import os
import signal
import sys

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


def prepare(run_dir, overwrite, resume):
    """Refuse to mix two runs in one directory unless told how (resume or overwrite)."""
    exists = os.path.exists(os.path.join(run_dir, 'flags.json'))
    if exists and not (overwrite or resume):
        raise UserError(f'Run directory {run_dir} already holds a run; pass --resume to continue it, '
                        '--run_name=NEW_NAME for a new one, or --overwrite to restart it.')
    if resume and not has_checkpoint(run_dir):
        if exists:
            raise UserError(f'Run directory {run_dir} has no {ROLLING_CHECKPOINT} to resume from; pass --overwrite '
                            'to restart it.')
        os.makedirs(run_dir, exist_ok=True)
        return  # nothing to resume: start fresh
    os.makedirs(run_dir, exist_ok=True)
    if overwrite:
        for name in ('train.csv', 'eval.csv', ROLLING_CHECKPOINT):
            if os.path.exists(os.path.join(run_dir, name)):
                os.remove(os.path.join(run_dir, name))


def checkpoint_path(run_dir):
    """The rolling checkpoint a resume reads."""
    return os.path.join(run_dir, ROLLING_CHECKPOINT)


def has_checkpoint(run_dir):
    return os.path.exists(checkpoint_path(run_dir))


def save_rolling(agent, run_dir, step, host_rng, train_time):
    """One atomic file with everything a killed run needs to continue exactly: agent, step, host RNG, and
    the training time so far (so that a resumed run's ``time/train_time`` keeps counting from there)."""
    from utils.flax_utils import save_checkpoint

    meta = dict(step=int(step), host_rng=host_rng.bit_generator.state if host_rng is not None else None,
                train_time=float(train_time))
    save_checkpoint(os.path.join(run_dir, ROLLING_CHECKPOINT), agent, meta)


def load_rolling(agent, run_dir):
    """(agent restored from the rolling checkpoint, its meta dict with step, host_rng, train_time)."""
    from utils.flax_utils import CheckpointError, load_checkpoint

    path = checkpoint_path(run_dir)
    try:
        return load_checkpoint(path, agent)
    except CheckpointError as e:
        raise UserError(f'{path} is unreadable ({e}); pass --overwrite to restart the run.') from None


def resume(seed_agents, run_dirs):
    """Every seed from its rolling checkpoint: (agents, step, training seconds so far, host RNG state or None)."""
    agents, states = [], []
    for agent, run_dir in zip(seed_agents, run_dirs):
        agent, state = load_rolling(agent, run_dir)
        agents.append(agent)
        states.append(state)
    if len({s['step'] for s in states}) != 1:
        raise UserError(f'The seeds of this run stopped at different steps {[s["step"] for s in states]}; '
                        'resume them one by one with --num_seeds=1.')
    # train_time is absent in checkpoints written before it was kept.
    return agents, states[0]['step'], states[0].get('train_time', 0.0), states[0]['host_rng']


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
