"""Shared test helpers: tiny hand-made datasets whose observations encode their own row index, subprocess
environments, checkpoint readers, and main.py run inside the test process."""

import os

import numpy as np


def toy_rows(episode_lengths, obs_dim=2, act_dim=2, seed=0):
    """Stored rows of episodes of the given lengths; observation[i] = (i, episode id, 0, ...)."""
    rng = np.random.default_rng(seed)
    n = int(sum(episode_lengths))
    obs = np.zeros((n, obs_dim), np.float32)
    obs[:, 0] = np.arange(n)
    obs[:, 1] = np.repeat(np.arange(len(episode_lengths)), episode_lengths)
    terminals = np.zeros(n, bool)
    terminals[np.cumsum(episode_lengths) - 1] = True
    actions = rng.uniform(-1, 1, (n, act_dim)).astype(np.float32)
    return dict(observations=obs, actions=actions, terminals=terminals,
                qpos=obs.copy(), qvel=np.zeros_like(obs))


def write_npz(path, rows):
    np.savez_compressed(path, **rows)
    return str(path)


def fast_subprocess_env(cache_dir):
    """Environment for test subprocesses of main.py: a shared JAX compilation cache and XLA's cheapest CPU
    optimisation level. Each subprocess starts JAX afresh and compiles the same small networks, which is
    most of its time; these runs check behaviour (files, messages, equal results between two runs under
    the same settings), not speed."""
    import os
    return dict(os.environ, JAX_COMPILATION_CACHE_DIR=str(cache_dir), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS='0',
                JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES='0',
                XLA_FLAGS=' '.join([os.environ.get('XLA_FLAGS', ''), '--xla_backend_optimization_level=0',
                                    '--xla_llvm_disable_expensive_passes=true']).strip())


def default_xla_subprocess_env(cache_dir):
    """Like :func:`fast_subprocess_env` but at XLA's default optimisation level: the ``XLA_FLAGS`` of this
    environment without the two cheap-compilation overrides, for the runs that check that determinism and
    resumption also hold with the optimised code real runs execute."""
    import os
    env = fast_subprocess_env(cache_dir)
    kept = [flag for flag in os.environ.get('XLA_FLAGS', '').split()
            if not flag.startswith(('--xla_backend_optimization_level', '--xla_llvm_disable_expensive_passes'))]
    env['XLA_FLAGS'] = ' '.join(kept)
    return env


def run_files(run_dir, pattern):
    """The files of ``run_dir`` matching ``pattern`` (e.g. ``checkpoint.*``), without temporary ones, so that a
    test does not depend on the checkpoint files' extension."""
    import glob
    import os
    return sorted(p for p in glob.glob(os.path.join(str(run_dir), pattern)) if '.tmp' not in os.path.basename(p))


def read_run_file(path):
    """A checkpoint written by main.py, as a dict: pickle files by their header, anything else as msgpack. A
    msgpack map that keeps its meta data as a JSON string and the agent as nested msgpack bytes (the rolling
    checkpoint) comes back flattened, as ``{**meta, 'agent': agent state dict}``."""
    import json
    import pickle

    import flax.serialization
    with open(path, 'rb') as f:
        data = f.read()
    if len(data) > 1 and data[0] == 0x80 and 2 <= data[1] <= 5:
        return pickle.loads(data)
    state = flax.serialization.msgpack_restore(data)
    if isinstance(state, dict) and isinstance(state.get('meta'), str):
        agent = state.get('agent')
        return dict(json.loads(state['meta']),
                    agent=flax.serialization.msgpack_restore(agent) if isinstance(agent, bytes) else agent)
    return state


def checkpoint_state(run_dir, pattern='checkpoint.*'):
    """The one rolling checkpoint of ``run_dir``, read with :func:`read_run_file`."""
    (path,) = run_files(run_dir, pattern)
    return read_run_file(path)


def agent_params(state):
    """The network parameters of a checkpoint dict (the agent's state dict sits under ``agent`` in some formats)."""
    return state.get('agent', state)['network']['params']


def batch_drawer(config, high, low=None, batch_size=None):
    """``draw(seed) -> batch``: the project's one sampler (utils.datasets) over ``high``, or over ``high`` and
    ``low`` side by side (DualSampler) when ``low`` is given; jitted once, so a loop of draws compiles once."""
    import jax

    from utils.datasets import SAMPLERS, DualSampler, device_arrays
    from utils.train_loop import sample_batch
    if low is None:
        sampler, data = SAMPLERS[config['dataset_class']](config), device_arrays(high)
    else:
        sampler, data = DualSampler(config), dict(high=device_arrays(high), low=device_arrays(low))
    data, size = jax.device_put(data), batch_size or config['batch_size']
    return lambda seed: sample_batch(jax.random.PRNGKey(seed), data, sampler, size)


class MainResult:
    """What a main.py run left behind: its exit code and its printed output."""

    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run_main_in_process(argv):
    """``python main.py ARGV`` inside this process, through the same parser, checks and ``main`` as the command
    line: a :class:`MainResult` with the exit code (0, or what ``sys.exit`` was given) and the captured output.

    The test process also holds absl flags of other entry points (the generator's ``--env_name``, ...), which
    main.py defines too; they are set aside while main.py's own flags are defined and parsed, then put back, so
    both kinds of test share one process. It is cheaper than a subprocess: no interpreter start and no imports;
    programs compiled by an earlier run come from the on-disk compilation cache tests/conftest.py sets up."""
    import contextlib
    import importlib
    import io
    import signal
    import sys

    from absl import flags

    names = _project_flag_names(flags.FLAGS)
    set_aside = {name: flags.FLAGS[name] for name in names}
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGINT)}
    for name in names:
        delattr(flags.FLAGS, name)
    out, err, code = io.StringIO(), io.StringIO(), 0
    old_argv, old_cwd = sys.argv, os.getcwd()
    try:
        # As ``python main.py``: main.py's flags are defined (the agent config flag reads sys.argv when it is
        # defined), then parsed.
        sys.argv = [os.path.join(REPO_ROOT, 'main.py'), *argv]
        sys.modules.pop('agent_config', None)  # ml_collections loads --agent's file into this module, keeping old names
        os.chdir(REPO_ROOT)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main = importlib.reload(sys.modules['main']) if 'main' in sys.modules else importlib.import_module('main')
                main.parse_flags(sys.argv)
                main.main([])
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        sys.argv = old_argv
        os.chdir(old_cwd)
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        for name in _project_flag_names(flags.FLAGS):
            delattr(flags.FLAGS, name)
        for name, flag in set_aside.items():
            flags.FLAGS[name] = flag
    return MainResult(code, out.getvalue(), err.getvalue())


REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


_ABSL_OWN_FLAGS = []


def _project_flag_names(flag_values):
    """The flags defined by this project's modules, not by absl itself (logging, --flagfile, --help...).
    absl's own are read once, from the modules that defined them, before any flag was set aside and put back
    (a flag put back is registered without its module)."""
    if not _ABSL_OWN_FLAGS:
        _ABSL_OWN_FLAGS.extend(name for name in flag_values
                               if flag_values.find_module_defining_flag(name, default='').startswith('absl.'))
    return [name for name in flag_values if name not in _ABSL_OWN_FLAGS]


# --- main.py in tests ------------------------------------------------------------------------------

TINY_MAIN_FLAGS = ('--preset=tiny', '--progress=false', '--eval_tasks=1', '--eval_episodes=1')


def main_command(*args, tiny=TINY_MAIN_FLAGS):
    import sys
    return [sys.executable, os.path.join(REPO_ROOT, 'main.py'), *tiny, *args]


def run_main(*args, tiny=TINY_MAIN_FLAGS, env=None, check=False, timeout=600):
    """main.py with the tiny preset (``tiny``: the flags put first): in this process unless ``env`` is given,
    then as a subprocess with that environment (e.g. :func:`fast_subprocess_env`). ``check``: fail the test
    with the run's output unless it exits with 0."""
    import subprocess
    if env is None:
        proc = run_main_in_process([*tiny, *args])
    else:
        proc = subprocess.run(main_command(*args, tiny=tiny), cwd=REPO_ROOT, capture_output=True, text=True,
                              timeout=timeout, env=env)
    if check and proc.returncode != 0:
        raise AssertionError(f'main.py failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}')
    return proc


def assert_user_error(proc, *fragments):
    """docs/errors.md: exit code 2, no traceback, and the message is one line starting with 'error:' that
    holds every fragment."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    assert 'Traceback' not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    message = lines[-1]
    assert message.startswith('error: ') and [line for line in lines if 'error:' in line] == [message], lines
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def saved_figures():
    """A context manager: every matplotlib figure saved inside the block (``Figure.savefig``, which ``pyplot``'s
    savefig calls too), as {file name: Figure}; the files are written as before. A test reads the plotted data
    back from the Figure, so a picture with the wrong data fails even though a PNG of the usual size exists."""
    import contextlib

    from matplotlib.figure import Figure

    @contextlib.contextmanager
    def recording():
        saved, original = {}, Figure.savefig

        def savefig(fig, fname, *args, **kwargs):
            from utils.files import TEMPORARY_RE  # a figure written atomically is saved to <name>.tmp.<pid> first
            saved[TEMPORARY_RE.sub('', os.path.basename(os.fspath(fname)))] = fig
            return original(fig, fname, *args, **kwargs)

        Figure.savefig = savefig
        try:
            yield saved
        finally:
            Figure.savefig = original

    return recording()


class StraightAtGoal:
    """A deterministic stand-in policy that walks straight at the goal's position: on pointmaze-medium it
    reaches task 1's goal in under 200 steps and fails tasks whose straight line meets a wall."""

    def sample_actions(self, observations, goals, seed=None, temperature=0.0):
        d = np.asarray(goals)[:, :2] - np.asarray(observations)[:, :2]
        return np.clip(d / (np.linalg.norm(d, axis=1, keepdims=True) + 1e-6), -1, 1)
