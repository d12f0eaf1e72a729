"""Train and evaluate an offline goal-conditioned agent (OGBench's ``impls/main.py`` interface).

    python main.py --env_name=pointmaze-medium-navigate-v0 --agent=agents/hiql.py --preset=cpu

Flags keep OGBench's names; ``--agent`` is an ml_collections config file (``--agent.KEY=VALUE``
overrides any entry). A run writes ``flags.json`` (the full resolved config), ``train.csv``,
``eval.csv``, checkpoints ``params_<step>.pkl`` every ``save_interval`` and a rolling
``checkpoint.pkl`` (for ``--resume``) to ``<save_dir>/<run_group>/<run_name>``.

``--num_seeds=N`` trains seeds ``seed .. seed+N-1`` as one vmapped agent in one process and writes
one run directory per seed, as N separate runs would.
"""

import dataclasses
import os
import pickle
import signal
import sys
import time

import flax
import jax
import numpy as np
import tqdm
from absl import app, flags, logging
from ml_collections import config_flags

from agents import agents
from envs.env_utils import DEFAULT_DATASET_DIR, DatasetError
from utils.data_setup import build_training_data
from utils.evaluation import evaluate_all_tasks
from utils.flax_utils import atomic_write_bytes, restore_agent, save_agent
from utils.log_utils import CsvLogger, read_csv, write_json
from utils.presets import apply_preset, explicit_agent_keys
from utils.train_loop import (chunk_boundaries, fused_updates, fused_updates_seeds, host_update_steps, sample_batch,
                              to_host_metrics)

FLAGS = flags.FLAGS


def fail(message, code=2):
    print(f'error: {message}', file=sys.stderr)
    sys.exit(code)


def precheck_agent_flags(argv):
    """Catch a missing agent file or an unknown ``--agent.KEY`` before absl prints a traceback for it."""
    path = 'agents/hiql.py'
    for i, arg in enumerate(argv):
        if arg.startswith('--agent='):
            path = arg.split('=', 1)[1]
        elif arg == '--agent' and i + 1 < len(argv):
            path = argv[i + 1]
    if not os.path.exists(path):
        fail(f'--agent={path}: no such agent config file (choose one of agents/*.py, e.g. --agent=agents/hiql.py).')
    import importlib.util
    spec = importlib.util.spec_from_file_location('_agent_config_check', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, 'get_config'):
        fail(f'--agent={path} has no get_config(); an agent file ends with one (see agents/hiql.py).')
    known = set(module.get_config().keys())
    for key in sorted(explicit_agent_keys(argv)):
        if key not in known:
            fail(f'--agent.{key}: {path} has no config entry {key!r}; known entries: {", ".join(sorted(known))}.')


# The agent config flag reads its file and --agent.KEY overrides as soon as it is defined, so a bad
# file or key is caught here, before absl would print a traceback for it.
if __name__ == '__main__':
    precheck_agent_flags(sys.argv[1:])


# --- flags (OGBench names first, then this project's additions) ---------------------------------
_ABSL_FLAGS = set(FLAGS)
flags.DEFINE_string('run_group', 'Debug', 'Run group (a sub-directory of save_dir).')
flags.DEFINE_integer('seed', 0, 'Random seed.')
flags.DEFINE_string('env_name', 'pointmaze-medium-navigate-v0', 'Dataset name (OGBench naming).')
flags.DEFINE_string('save_dir', 'exp/', 'Root directory of run directories.')
flags.DEFINE_string('restore_path', None, 'Run directory to restore the agent from.')
flags.DEFINE_integer('restore_epoch', None, 'Checkpoint step to restore.')
flags.DEFINE_integer('train_steps', 1_000_000, 'Number of gradient updates.')
flags.DEFINE_integer('log_interval', 5_000, 'Logging interval (train and validation metrics).')
flags.DEFINE_integer('eval_interval', 100_000, 'Evaluation interval (also evaluates after step 1).')
flags.DEFINE_integer('save_interval', 1_000_000, 'Checkpoint interval.')
flags.DEFINE_integer('eval_tasks', None, 'Number of evaluation tasks (None for all 5).')
flags.DEFINE_integer('eval_episodes', 20, 'Episodes per task (the benchmark uses 50).')
flags.DEFINE_float('eval_temperature', 0, 'Actor temperature at evaluation.')
flags.DEFINE_float('eval_gaussian', None, 'Std of extra Gaussian action noise at evaluation.')
flags.DEFINE_integer('video_episodes', 0, 'Accepted for OGBench compatibility; videos are not rendered.')
flags.DEFINE_string('dataset_dir', DEFAULT_DATASET_DIR, 'Directory holding <env_name>.npz files.')
flags.DEFINE_string('dataset_path', None, 'Explicit path of the training .npz (overrides dataset_dir).')
flags.DEFINE_string('suboptimal_dataset_name', None,
                    'Noisy dataset D_low by name from dataset_dir, e.g. pointmaze-medium-navigate_noise30-v0 '
                    '(a two-dataset agent such as DreamHIQL reads its maze\'s noisy dataset when unset).')
flags.DEFINE_string('suboptimal_dataset_path', None, 'Explicit path of the noisy dataset D_low.')
flags.DEFINE_integer('suboptimal_transitions', None, 'Use this many D_low transitions (whole episodes).')
flags.DEFINE_float('suboptimal_ratio', None, 'Use |D_low| = ratio * |D_high| transitions (whole episodes).')
flags.DEFINE_integer('suboptimal_seed', 0, 'Seed of the episode order that picks the D_low subset.')
flags.DEFINE_string('preset', 'none', 'Run preset: none (paper defaults), cpu, tiny (utils/presets.py).')
flags.DEFINE_enum('sampler', 'device', ['device', 'host'],
                  'device: data on the device, all updates between two log points in one jitted loop; host: '
                  'numpy batches, one jitted update per step (the reference loop).')
flags.DEFINE_integer('num_seeds', 1, 'Train seeds seed..seed+N-1 as one vmapped agent (one run dir per seed).')
flags.DEFINE_string('run_name', None, 'Run directory name (default <env_name>_<agent_name>_sd<seed>).')
flags.DEFINE_bool('overwrite', False, 'Allow writing into an existing run directory (starts from scratch).')
flags.DEFINE_bool('resume', False, 'Continue a stopped run from its rolling checkpoint (logs are kept, not duplicated).')
flags.DEFINE_integer('eval_num_envs', 50, 'Environment instances run in lockstep at evaluation (1 = sequential).')
flags.DEFINE_bool('enable_wandb', False, 'Also log to Weights & Biases (needs `pip install wandb` and a login).')
flags.DEFINE_bool('progress', True, 'Show a progress bar.')
flags.DEFINE_bool('plot_maps', False, 'After each evaluation, draw task 1 maps (value, novelty/density, paths) as '
                  'PNGs into the run directory (tools/plot_maps.py).')

config_flags.DEFINE_config_file('agent', 'agents/hiql.py', lock_config=False)
RUN_FLAG_NAMES = sorted(set(FLAGS) - _ABSL_FLAGS - {'agent'})
ROLLING_CHECKPOINT = 'checkpoint.pkl'


class UserError(Exception):
    """A problem with the command line or the inputs; reported as one line, exit code 2."""


# --- validation (do not change: every user error is one line naming the fix) --------------------


def validate_run_flags():
    positive = ('train_steps', 'log_interval', 'eval_interval', 'save_interval', 'eval_episodes', 'eval_num_envs',
                'num_seeds')
    for name in positive:
        if FLAGS[name].value <= 0:
            raise UserError(f'--{name} must be > 0 (got {FLAGS[name].value}).')
    if FLAGS.eval_tasks is not None and FLAGS.eval_tasks <= 0:
        raise UserError(f'--eval_tasks must be > 0 (got {FLAGS.eval_tasks}).')
    if FLAGS.resume and FLAGS.overwrite:
        raise UserError('--resume continues a run and --overwrite restarts it: pass only one.')
    if FLAGS.num_seeds > 1 and FLAGS.sampler == 'host':
        raise UserError('--num_seeds > 1 needs --sampler=device.')


def validate_agent_config(config):
    if config.get('agent_name') not in agents:
        raise UserError(f"Agent config {FLAGS['agent'].config_filename} names agent_name={config.get('agent_name')!r}, "
                        f'which is not registered in agents/__init__.py ({sorted(agents)}).')
    checks = [('batch_size', lambda v: v > 0, '> 0'), ('lr', lambda v: v > 0, '> 0'),
              ('discount', lambda v: 0 < v <= 1, 'in (0, 1]'), ('subgoal_steps', lambda v: v > 0, '> 0'),
              ('expectile', lambda v: 0 < v < 1, 'in (0, 1)'), ('tau', lambda v: 0 < v <= 1, 'in (0, 1]')]
    for key, ok, what in checks:
        if key in config and config[key] is not None and not ok(config[key]):
            raise UserError(f'--agent.{key} must be {what} (got {config[key]}).')
    if 'warmup_steps' in config and config.warmup_steps is not None and config.warmup_steps < 0:
        raise UserError(f'--agent.warmup_steps must be >= 0 (got {config.warmup_steps}).')
    if 'a_plus' in config and not config.a_plus > config.a_minus:
        raise UserError(f'--agent.a_plus ({config.a_plus}) must be greater than --agent.a_minus ({config.a_minus}).')


# --- run directories --------------------------------------------------------------------------


def run_dir_for(config, seed):
    if FLAGS.run_name is None:
        name = f'{FLAGS.env_name}_{config.agent_name}_sd{seed:03d}'
    else:
        name = FLAGS.run_name if FLAGS.num_seeds == 1 else f'{FLAGS.run_name}_sd{seed:03d}'
    return os.path.join(FLAGS.save_dir, FLAGS.run_group, name)


def prepare_run_dir(run_dir):
    """Refuse to mix two runs in one directory unless told how (resume or overwrite)."""
    exists = os.path.exists(os.path.join(run_dir, 'flags.json'))
    if exists and not (FLAGS.overwrite or FLAGS.resume):
        raise UserError(f'Run directory {run_dir} already holds a run; pass --resume to continue it, '
                        '--run_name=NEW_NAME for a new one, or --overwrite to restart it.')
    if FLAGS.resume and not os.path.exists(os.path.join(run_dir, ROLLING_CHECKPOINT)):
        if exists:
            raise UserError(f'Run directory {run_dir} has no {ROLLING_CHECKPOINT} to resume from; pass --overwrite '
                            'to restart it.')
        return  # nothing to resume: start fresh
    os.makedirs(run_dir, exist_ok=True)
    if FLAGS.overwrite:
        for name in ('train.csv', 'eval.csv', ROLLING_CHECKPOINT):
            if os.path.exists(os.path.join(run_dir, name)):
                os.remove(os.path.join(run_dir, name))


def save_rolling(agent, run_dir, step, host_rng, train_time):
    """One atomic file with everything a killed run needs to continue exactly: agent, step, host RNG, and
    the training time so far (so that a resumed run's ``time/train_time`` keeps counting from there)."""
    state = dict(agent=flax.serialization.to_state_dict(jax.device_get(agent)), step=int(step),
                 host_rng=host_rng.bit_generator.state if host_rng is not None else None,
                 train_time=float(train_time))
    atomic_write_bytes(os.path.join(run_dir, ROLLING_CHECKPOINT), pickle.dumps(state))


def load_rolling(agent, run_dir):
    path = os.path.join(run_dir, ROLLING_CHECKPOINT)
    try:
        with open(path, 'rb') as f:
            state = pickle.load(f)
        return flax.serialization.from_state_dict(agent, state['agent']), state
    except (pickle.UnpicklingError, EOFError, KeyError, ValueError) as e:
        raise UserError(f'{path} is unreadable ({type(e).__name__}); pass --overwrite to restart the run.') from None


# --- logging helpers ----------------------------------------------------------------------------


class WandbLogger:
    def __init__(self, enabled, run_dir, config):
        self.run = None
        if enabled:
            try:
                import wandb
            except ImportError:
                raise UserError('--enable_wandb needs the wandb package: pip install wandb') from None
            self.run = wandb.init(project='dreamhiql', group=FLAGS.run_group, name=os.path.basename(run_dir),
                                  config=config, dir=run_dir)

    def log(self, metrics, step):
        if self.run is not None:
            self.run.log(metrics, step=step)


def print_eval_table(run_dir, metrics, step):
    rows = sorted(k for k in metrics if k.endswith('_success') and 'overall' not in k)
    print(f'\n{run_dir}: evaluation at step {step} (success rate, {FLAGS.eval_episodes} episodes per task)')
    for k in rows:
        print(f"  {k.split('/')[1].replace('_success', ''):<8} {100 * metrics[k]:6.1f}%")
    print(f"  {'overall':<8} {100 * metrics['evaluation/overall_success']:6.1f}%")


def _task_ids():
    return None if FLAGS.eval_tasks is None else list(range(1, FLAGS.eval_tasks + 1))


def stack_seeds(seed_agents):
    """One agent whose leaves carry a leading seed axis (static fields such as the optimiser come from the first)."""
    treedef = jax.tree_util.tree_structure(seed_agents[0])
    leaves = [jax.tree_util.tree_leaves(a) for a in seed_agents]
    return jax.tree_util.tree_unflatten(treedef, [np.stack(x) for x in zip(*leaves)])


def seed_slice(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


class StopRequest:
    """SIGTERM / SIGINT ask the loop to checkpoint and exit after the current chunk."""

    def __init__(self):
        self.signum = None
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        if self.signum is not None:  # a second signal: stop now
            sys.exit(128 + signum)
        self.signum = signum


# --- main -------------------------------------------------------------------------------------


@dataclasses.dataclass
class Run:
    """Everything built before the first update, for the seeds this process trains."""
    agent_class: type
    seeds: list  # FLAGS.seed .. FLAGS.seed + num_seeds - 1
    run_dirs: list  # one per seed
    data: object  # utils.data_setup.TrainingData: datasets, samplers, environment, resolved agent config
    keys: list  # per seed: PRNG keys for (batch sampling, validation batches, agent init)
    seed_agents: list  # per seed, restored or resumed where asked
    start_step: int
    start_train_time: float  # training seconds of the sessions before a resume
    host_rng: np.random.Generator  # --sampler=host's batch RNG

    @property
    def vmapped(self):
        return len(self.seeds) > 1

    def seed_view(self, tree, i):
        """Seed ``i``'s slice of a (possibly vmapped) agent or metrics tree."""
        return seed_slice(tree, i) if self.vmapped else tree


def setup(config):
    """Validate, build data and agents, restore or resume; everything before the first update."""
    validate_run_flags()
    validate_agent_config(config)
    if FLAGS.num_seeds > 1 and jax.default_backend() == 'cpu':
        print(f'Note: on CPU, {FLAGS.num_seeds} vmapped seeds are slower than running them one after another '
              '(0.5-0.7x measured on 2 cores; results/profile_cpu.md); --num_seeds pays on a GPU.', file=sys.stderr)
    agent_class = agents[config.agent_name]
    seeds = [FLAGS.seed + i for i in range(FLAGS.num_seeds)]
    run_dirs = [run_dir_for(config, s) for s in seeds]
    for run_dir in run_dirs:
        prepare_run_dir(run_dir)
    try:
        data = build_training_data(FLAGS, config)
    except (DatasetError, ValueError) as e:
        raise UserError(str(e)) from None
    example = sample_batch(jax.random.PRNGKey(0), data.data, data.sampler, 1)

    keys = [jax.random.split(jax.random.PRNGKey(s), 3) for s in seeds]  # data, validation, agent
    try:
        seed_agents = [agent_class.create(k[2], example['observations'], example['actions'], data.agent_config)
                       for k in keys]
    except ValueError as e:
        raise UserError(str(e)) from None
    if FLAGS.restore_path is not None:
        try:
            seed_agents = [restore_agent(a, FLAGS.restore_path, FLAGS.restore_epoch) for a in seed_agents]
        except FileNotFoundError as e:
            raise UserError(str(e)) from None
    run = Run(agent_class, seeds, run_dirs, data, keys, seed_agents, start_step=0, start_train_time=0.0,
              host_rng=np.random.default_rng(FLAGS.seed))
    if FLAGS.resume and os.path.exists(os.path.join(run_dirs[0], ROLLING_CHECKPOINT)):
        resume(run)
    return run


def resume(run):
    """Continue every seed from its rolling checkpoint (agents, step, training time, host RNG)."""
    states = []
    for i, run_dir in enumerate(run.run_dirs):
        run.seed_agents[i], state = load_rolling(run.seed_agents[i], run_dir)
        states.append(state)
    if len({s['step'] for s in states}) != 1:
        raise UserError(f'The seeds of this run stopped at different steps {[s["step"] for s in states]}; '
                        'resume them one by one with --num_seeds=1.')
    run.start_step = states[0]['step']
    run.start_train_time = states[0].get('train_time', 0.0)  # absent in checkpoints written before it was kept
    if states[0]['host_rng'] is not None:
        run.host_rng.bit_generator.state = states[0]['host_rng']
    print(f'Resuming from step {run.start_step}.')


def update_chunk(run, agent, data_keys, step, num_steps):
    """``num_steps`` updates from ``step``: (new agent, last update's metrics, per-seed first non-finite step)."""
    data, batch_size = run.data, run.data.agent_config.batch_size
    if FLAGS.sampler == 'host':
        return host_update_steps(agent, data.host_sampler, batch_size, run.host_rng, step, num_steps)
    if run.vmapped:
        return fused_updates_seeds(agent, data.data, data_keys, step, num_steps, data.sampler, batch_size)
    return fused_updates(agent, data.data, data_keys, step, num_steps, data.sampler, batch_size)


def fail_non_finite(run, info, bad):
    """Stop with the first seed whose loss went non-finite in this chunk; its checkpoint is untouched."""
    i = int(np.argmax(bad > 0))
    metrics = to_host_metrics(run.seed_view(info, i))
    names = ', '.join(f'{k}={v}' for k, v in metrics.items() if not np.isfinite(v))
    last = os.path.join(run.run_dirs[i], ROLLING_CHECKPOINT)
    fail(f'non-finite loss at step {int(bad[i])} of seed {run.seeds[i]} ({names}); nothing of this chunk was '
         f'saved, the last good checkpoint is {last if os.path.exists(last) else "(none yet)"}.', code=3)


def train_metrics(run, i, seed_agent, info, step, num_steps, chunk_time, train_time):
    """Seed ``i``'s train.csv row: the last update's losses, a validation batch's, and timings."""
    metrics = {f'training/{k}': v for k, v in to_host_metrics(run.seed_view(info, i)).items()}
    if run.data.val_data is not None:
        val_key = run.keys[i][1]
        val_batch = sample_batch(jax.random.fold_in(val_key, step), run.data.val_data, run.data.sampler,
                                 run.data.agent_config.batch_size)
        _, val_info = seed_agent.total_loss(val_batch, grad_params=None)
        metrics.update({f'validation/{k}': v for k, v in to_host_metrics(val_info).items()})
    metrics['time/updates_per_sec'] = num_steps / max(chunk_time, 1e-9)
    metrics['time/train_time'] = train_time
    return metrics


def eval_metrics(run, i, seed_agent, eval_envs):
    """Seed ``i``'s eval.csv row: success per task and overall, and the evaluation's seconds."""
    t0 = time.time()
    metrics = evaluate_all_tasks(seed_agent, eval_envs, FLAGS.eval_episodes, seed=run.seeds[i],
                                 temperature=FLAGS.eval_temperature, eval_tasks=_task_ids(),
                                 eval_gaussian=FLAGS.eval_gaussian)
    metrics['time/eval_time'] = time.time() - t0
    return metrics


def main(_):
    logging.set_verbosity(logging.WARNING)
    config = FLAGS.agent
    try:
        try:
            preset_changes = apply_preset(FLAGS.preset, config, FLAGS, sys.argv)
        except ValueError as e:
            raise UserError(str(e)) from None
        run = setup(config)
        resolved = [dict(flags={**{k: FLAGS[k].value for k in RUN_FLAG_NAMES}, 'seed': s},
                         agent=run.data.agent_config.to_dict(), agent_file=FLAGS['agent'].config_filename,
                         preset_changes=preset_changes, data=run.data.summary, seeds_in_process=run.seeds)
                    for s in run.seeds]
        wandb_loggers = [WandbLogger(FLAGS.enable_wandb, d, r) for d, r in zip(run.run_dirs, resolved)]
    except UserError as e:
        fail(str(e))
    for run_dir, r in zip(run.run_dirs, resolved):
        write_json(os.path.join(run_dir, 'flags.json'), r)
    print(f"Run director{'ies' if run.vmapped else 'y'}: {', '.join(run.run_dirs)}")
    print(f'Data: {run.data.summary}')

    train_loggers = [CsvLogger(os.path.join(d, 'train.csv')) for d in run.run_dirs]
    eval_loggers = [CsvLogger(os.path.join(d, 'eval.csv')) for d in run.run_dirs]
    for logger in train_loggers + eval_loggers:
        logger.truncate_after(run.start_step)  # a resumed run logs each step once
    eval_envs = [run.data.env] + [run.data.make_env()
                                  for _ in range(min(FLAGS.eval_num_envs, FLAGS.eval_episodes) - 1)]
    agent = stack_seeds(run.seed_agents) if run.vmapped else run.seed_agents[0]
    data_keys = np.stack([k[0] for k in run.keys]) if run.vmapped else run.keys[0][0]
    stop = StopRequest()

    # --- training loop (do not change: logging / eval / checkpoint cadence of OGBench) ---
    boundaries = [b for b in chunk_boundaries(FLAGS.train_steps, FLAGS.log_interval, FLAGS.eval_interval,
                                              FLAGS.save_interval) if b > run.start_step]
    step, train_time, last_eval = run.start_step, run.start_train_time, {}  # train_time: over all sessions
    bar = tqdm.tqdm(total=FLAGS.train_steps, initial=run.start_step, disable=not FLAGS.progress, dynamic_ncols=True)
    for end in boundaries:
        num_steps = end - step
        t0 = time.time()
        new_agent, info, bad = update_chunk(run, agent, data_keys, step, num_steps)
        info, bad = jax.device_get(info), np.atleast_1d(np.asarray(bad))
        chunk_time = time.time() - t0
        if bad.any():
            fail_non_finite(run, info, bad)
        agent, step = new_agent, end
        train_time += chunk_time
        bar.update(num_steps)

        for i, run_dir in enumerate(run.run_dirs):
            seed_agent = run.seed_view(agent, i)
            if step % FLAGS.log_interval == 0 or step == FLAGS.train_steps:
                metrics = train_metrics(run, i, seed_agent, info, step, num_steps, chunk_time, train_time)
                train_loggers[i].log(metrics, step)
                wandb_loggers[i].log(metrics, step)
            if step == 1 or step % FLAGS.eval_interval == 0 or step == FLAGS.train_steps:
                metrics = eval_metrics(run, i, seed_agent, eval_envs)
                eval_loggers[i].log(metrics, step)
                if FLAGS.plot_maps:  # opt-in pictures; imported here so runs without it never load matplotlib
                    from tools.plot_maps import plot_maps_at_eval
                    plot_maps_at_eval(seed_agent, eval_envs, run_dir, step)
                wandb_loggers[i].log(metrics, step)
                last_eval[i] = (step, metrics)
                bar.set_postfix(success=f"{metrics['evaluation/overall_success']:.3f}")
            if step % FLAGS.save_interval == 0 or step == FLAGS.train_steps:
                save_agent(seed_agent, run_dir, step)
            save_rolling(seed_agent, run_dir, step, run.host_rng if FLAGS.sampler == 'host' else None, train_time)
        if stop.signum is not None and step < FLAGS.train_steps:
            bar.close()
            print(f'Stopped by signal {stop.signum} at step {step}; checkpoint saved. Continue with the same command '
                  'plus --resume.', file=sys.stderr)
            sys.exit(128 + stop.signum)
    bar.close()
    report(run, step, train_time, last_eval, bool(boundaries))


def report(run, step, train_time, last_eval, trained):
    """The session's update rate, then each seed's final evaluation table."""
    if trained:
        done = step - run.start_step
        session_time = train_time - run.start_train_time
        rate = done / max(session_time, 1e-9)
        print(f'Trained {done} steps in {session_time:.1f} s ({rate:.1f} updates/s'
              + (f', {len(run.seeds)} seeds: {len(run.seeds) * rate:.1f} seed-updates/s' if run.vmapped else '')
              + ', evaluation excluded).')
    for i, run_dir in enumerate(run.run_dirs):
        if i in last_eval:
            print_eval_table(run_dir, last_eval[i][1], last_eval[i][0])
        elif os.path.exists(os.path.join(run_dir, 'eval.csv')):
            print(f'{run_dir}: already finished at step {read_csv(os.path.join(run_dir, "eval.csv"))[-1]["step"]}.')


if __name__ == '__main__':
    app.run(main)
