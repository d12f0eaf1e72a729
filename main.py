"""Train and evaluate an offline goal-conditioned agent (OGBench's ``impls/main.py`` interface).

    python main.py --env_name=pointmaze-medium-navigate-v0 --agent=agents/hiql.py --preset=cpu

Flags keep OGBench's names; ``--agent`` is an ml_collections config file (``--agent.KEY=VALUE``
overrides any entry). A run writes ``flags.json`` (the full resolved config), ``train.csv``,
``eval.csv``, ``environment.json`` (commit, package versions and device of each start,
``utils/environment.py``), checkpoints ``params_<step>.msgpack`` every ``save_interval`` and a rolling
``checkpoint.msgpack`` (for ``--resume``) to ``<save_dir>/<run_group>/<run_name>`` (``utils/run_dir.py``).

``--num_seeds=N`` trains seeds ``seed .. seed+N-1`` as one vmapped agent in one process and writes
one run directory per seed, as N separate runs would.
"""

import dataclasses
import os
import sys
import time

import jax
import numpy as np
import tqdm
from absl import app, flags, logging
from ml_collections import config_flags

from agents import agents
from envs.env_utils import DEFAULT_DATASET_DIR, DatasetError, env_name_from_dataset, is_registered_dataset, make_env
from utils import flag_defs as fd
from utils import run_dir as rundir
from utils.data_setup import assemble, check_fits, device_bytes, load_datasets
from utils.environment import describe as describe_environment
from utils.environment import record as record_environment
from utils.evaluation import evaluate_all_tasks
from utils.flag_defs import INT32_MAX, SEED_MAX
from utils.flax_utils import restore_agent, save_agent
from utils.log_utils import CsvLogger, WandbLogger, print_eval_table, read_csv, write_json
from utils.presets import PRESETS, apply_preset, explicit_agent_keys, precheck_agent_flags
from utils.train_loop import (chunk_boundaries, fused_updates, fused_updates_seeds, host_update_steps, sample_batch,
                              seed_slice, stack_seeds, to_host_metrics)
from utils.validation import UserError, fail, one_line_errors, one_line_flags_parser

FLAGS = flags.FLAGS

# The agent config flag reads its file and --agent.KEY overrides as soon as it is defined, so a bad
# file or key is caught here, before absl would print a traceback for it.
if __name__ == '__main__':
    precheck_agent_flags(sys.argv[1:], explicit_agent_keys(sys.argv[1:]))

# --- flags (OGBench names first, then this project's additions) ---------------------------------
_ABSL_FLAGS = set(FLAGS)
fd.text('run_group', 'Debug', 'Run group (a sub-directory of save_dir).', 'name')
fd.integer('seed', 0, 'Random seed.', 0, SEED_MAX)
fd.text('env_name', 'pointmaze-medium-navigate-v0', 'Dataset name (OGBench naming).', 'custom',
        test=is_registered_dataset, words='a dataset name of a registered environment',
        fix='e.g. pointmaze-medium-navigate-v0 (OGBench naming: <body>-<maze>-<type>-v0)')
fd.text('save_dir', 'exp/', 'Root directory of run directories.', 'writable_dir')
fd.text('restore_path', None, 'Run directory to restore the agent from.', 'existing_dir',
        fix='a run directory that holds params_<step>.msgpack')
fd.integer('restore_epoch', None, 'Checkpoint step to restore.', 0)
flags.DEFINE_bool('allow_pickle', False, 'Also open OGBench\'s pickle params_<step>.pkl under --restore_path; '
                  'unpickling can run code, so only for files you trust.')
# Step counts and intervals stay int32: the jitted loops count steps in int32.
fd.integer('train_steps', 1_000_000, 'Number of gradient updates.', 1, INT32_MAX)
fd.integer('log_interval', 5_000, 'Logging interval (train and validation metrics).', 1, INT32_MAX)
fd.integer('eval_interval', 100_000, 'Evaluation interval (also evaluates after step 1).', 1, INT32_MAX)
fd.integer('save_interval', 1_000_000, 'Checkpoint interval.', 1, INT32_MAX)
fd.integer('eval_tasks', None, 'Number of evaluation tasks (None for all 5).', 1, 5,
           fix='every OGBench maze has 5 evaluation tasks')
fd.integer('eval_episodes', 20, 'Episodes per task (the benchmark uses 50).', 1, INT32_MAX)
fd.number('eval_temperature', 0, 'Actor temperature at evaluation.', 0)
fd.number('eval_gaussian', None, 'Std of extra Gaussian action noise at evaluation.', 0)
fd.integer('video_episodes', 0, 'Rendered episodes per task at each evaluation, left out of the scores, into '
           '<run_dir>/videos/ (utils/videos.py). OGBench defaults to 1; 0 here, as rendering on CPU costs '
           'minutes per evaluation (results/render_cpu.md).', 0)
fd.integer('video_frame_skip', 3, 'Render every N-th step of a video episode (and its last).', 1)
fd.text('dataset_dir', DEFAULT_DATASET_DIR, 'Directory holding <env_name>.npz files.', 'directory')
flags.DEFINE_string('dataset_path', None, 'Explicit path of the training .npz (overrides dataset_dir).')
flags.DEFINE_string('suboptimal_dataset_name', None,
                    'Noisy dataset D_low by name from dataset_dir, e.g. pointmaze-medium-navigate_noise30-v0 '
                    '(a two-dataset agent such as DreamHIQL reads its maze\'s noisy dataset when unset).')
flags.DEFINE_string('suboptimal_dataset_path', None, 'Explicit path of the noisy dataset D_low.')
fd.integer('suboptimal_transitions', None, 'Use this many D_low transitions (whole episodes).', 1)
fd.number('suboptimal_ratio', None, 'Use |D_low| = ratio * |D_high| transitions (whole episodes).', 0, low_open=True)
fd.integer('suboptimal_seed', 0, 'Seed of the episode order that picks the D_low subset.', 0, SEED_MAX)
fd.choice('preset', 'none', sorted(PRESETS),
          'Run preset: none (paper defaults), cpu, cpu_long, tiny (utils/presets.py).')
flags.DEFINE_enum('sampler', 'device', ['device', 'host'],
                  'device: data on the device, all updates between two log points in one jitted loop; host: '
                  'numpy batches, one jitted update per step (the reference loop).')
fd.integer('num_seeds', 1, 'Train seeds seed..seed+N-1 as one vmapped agent (one run dir per seed).', 1)
fd.text('run_name', None, 'Run directory name (default <env_name>_<agent_name>_sd<seed>).', 'name')
flags.DEFINE_bool('overwrite', False, 'Allow writing into an existing run directory (starts from scratch).')
flags.DEFINE_bool('resume', False, 'Continue a stopped run from its rolling checkpoint (logs are kept, not duplicated).')
# Each environment instance holds its own MuJoCo model and data; beyond a few hundred, lockstep
# evaluation gains nothing and the instances can exhaust host memory.
fd.integer('eval_num_envs', 50, 'Environment instances run in lockstep at evaluation (1 = sequential).', 1, 512,
           fix='50 (the default) fills the batched policy call')
flags.DEFINE_bool('enable_wandb', False, 'Also log to Weights & Biases (needs `pip install wandb` and a login).')
flags.DEFINE_bool('progress', True, 'Show a progress bar.')
flags.DEFINE_bool('plot_maps', False, 'After each evaluation, draw task 1 maps (value, novelty/density, paths) as '
                  'PNGs into the run directory (utils/agent_maps.py).')


# Combinations, checked with the values at parse time.
flags.mark_bool_flags_as_mutual_exclusive(['resume', 'overwrite'])  # continue a run, or restart it: not both
flags.mark_flags_as_mutual_exclusive(['suboptimal_transitions', 'suboptimal_ratio'])  # two ways to size D_low
flags.register_multi_flags_validator(['num_seeds', 'sampler'],
                                     lambda f: f['num_seeds'] == 1 or f['sampler'] == 'device',
                                     '--num_seeds > 1 needs --sampler=device')
flags.register_multi_flags_validator(['restore_path', 'restore_epoch'],
                                     lambda f: f['restore_path'] is None or f['restore_epoch'] is not None,
                                     '--restore_path needs --restore_epoch=STEP, the step of the params_<STEP>.msgpack')
flags.register_multi_flags_validator(['seed', 'num_seeds'], lambda f: f['seed'] + f['num_seeds'] - 1 <= SEED_MAX,
                                     f'--seed + --num_seeds - 1 must be <= {SEED_MAX} (each seed is a 32-bit seed)')

config_flags.DEFINE_config_file('agent', 'agents/hiql.py', lock_config=False)
RUN_FLAG_NAMES = sorted(set(FLAGS) - _ABSL_FLAGS - {'agent'})


@dataclasses.dataclass
class Run:
    """Everything built before the first update, for the seeds this process trains."""
    seeds: list  # FLAGS.seed .. FLAGS.seed + num_seeds - 1
    run_dirs: list  # one per seed
    env_name: str  # the environment id of FLAGS.env_name's dataset
    env: object  # the first evaluation environment
    data: object  # utils.data_setup.TrainingData: twin samplers, device arrays, resolved agent config
    keys: list  # per seed: PRNG keys for (batch sampling, validation batches, agent init)
    seed_agents: list  # per seed, restored or resumed where asked
    start_step: int = 0
    start_train_time: float = 0.0  # training seconds of the sessions before a resume
    resuming: bool = False  # --resume found a rolling checkpoint to continue from
    host_rng: np.random.Generator = None  # --sampler=host's batch RNG

    @property
    def vmapped(self):
        return len(self.seeds) > 1

    def seed_view(self, tree, i):
        """Seed ``i``'s slice of a (possibly vmapped) agent or metrics tree."""
        return seed_slice(tree, i) if self.vmapped else tree


def checked_agent_class(config, agent_file):
    """The registered class of ``config.agent_name``, once its own ``check_config`` accepts the entries."""
    if config.get('agent_name') not in agents:
        raise UserError(f"Agent config {agent_file} names agent_name={config.get('agent_name')!r}, "
                        f'which is not registered in agents/__init__.py ({sorted(agents)}).')
    try:
        agents[config.agent_name].check_config(config)
    except ValueError as e:
        raise UserError(str(e)) from None
    return agents[config.agent_name]


def setup(config):
    """Validate, build data and agents, restore or resume; everything before the first update."""
    agent_class = checked_agent_class(config, FLAGS['agent'].config_filename)
    if FLAGS.num_seeds > 1 and jax.default_backend() == 'cpu':
        print(f'Note: on CPU, {FLAGS.num_seeds} vmapped seeds are slower than running them one after another '
              '(0.5-0.7x measured on 2 cores; results/profile_cpu.md); --num_seeds pays on a GPU.', file=sys.stderr)
    seeds = [FLAGS.seed + i for i in range(FLAGS.num_seeds)]
    run_dirs = [rundir.run_dir_for(FLAGS.save_dir, FLAGS.run_group, FLAGS.run_name, FLAGS.env_name, config.agent_name,
                                   s, FLAGS.num_seeds) for s in seeds]
    resuming = [rundir.prepare(run_dir, FLAGS.overwrite, FLAGS.resume) for run_dir in run_dirs]
    try:
        env_name = env_name_from_dataset(FLAGS.env_name)
        env = make_env(env_name)
        d = load_datasets(FLAGS, env, config)
        check_fits(device_bytes(d, config.batch_size), 'The datasets',
                   'use fewer D_low transitions (--suboptimal_ratio / --suboptimal_transitions) or a larger device')
        data = assemble(config, d.high, d.low, d.val, d.low_val, d.summary,
                        complete_config=getattr(agent_class, 'complete_config', None))
    except (DatasetError, ValueError) as e:
        raise UserError(str(e)) from None
    example = sample_batch(jax.random.PRNGKey(0), data.data, data.jax_sampler, 1)

    keys = [jax.random.split(jax.random.PRNGKey(s), 3) for s in seeds]  # data, validation, agent
    try:
        seed_agents = [agent_class.create(k[2], example['observations'], example['actions'], data.agent_config)
                       for k in keys]
        if FLAGS.restore_path is not None:
            seed_agents = [restore_agent(a, FLAGS.restore_path, FLAGS.restore_epoch, FLAGS.allow_pickle)
                           for a in seed_agents]
    except (FileNotFoundError, ValueError) as e:
        raise UserError(str(e)) from None
    run = Run(seeds, run_dirs, env_name, env, data, keys, seed_agents, host_rng=np.random.default_rng(FLAGS.seed))
    run.resuming = resuming[0]
    return run


def resume_if_asked(run, records):
    """Continue from the rolling checkpoints, once each run's record says the same settings trained it."""
    if not run.resuming:
        return
    for run_dir, record in zip(run.run_dirs, records):
        rundir.check_resume(run_dir, record)
    run.seed_agents, run.start_step, run.start_train_time, host_rng = rundir.resume(run.seed_agents, run.run_dirs)
    if host_rng is not None:
        run.host_rng.bit_generator.state = host_rng
    if run.start_step < FLAGS.train_steps:
        print(f'Resuming from step {run.start_step}.')


def update_chunk(run, agent, data_keys, step, num_steps):
    """``num_steps`` updates from ``step``: (new agent, last update's metrics, per-seed first non-finite step)."""
    data, batch_size = run.data, run.data.agent_config.batch_size
    if FLAGS.sampler == 'host':
        return host_update_steps(agent, data.numpy_sampler, batch_size, run.host_rng, step, num_steps)
    update = fused_updates_seeds if run.vmapped else fused_updates
    return update(agent, data.data, data_keys, step, num_steps, data.jax_sampler, batch_size)


def fail_non_finite(run, info, bad):
    """Stop with the first seed whose loss went non-finite in this chunk; its checkpoint is untouched."""
    i = int(np.argmax(bad > 0))
    metrics = to_host_metrics(run.seed_view(info, i))
    names = ', '.join(f'{k}={v}' for k, v in metrics.items() if not np.isfinite(v))
    last = rundir.checkpoint_path(run.run_dirs[i])
    fail(f'non-finite loss at step {int(bad[i])} of seed {run.seeds[i]} ({names}); nothing of this chunk was '
         f'saved, the last good checkpoint is {last if os.path.exists(last) else "(none yet)"}.', code=3)


def train_metrics(run, i, seed_agent, info, num_steps, chunk_time, train_time, step):
    """Seed ``i``'s train.csv row: the last update's losses, a validation batch's, and timings."""
    metrics = {f'training/{k}': v for k, v in to_host_metrics(run.seed_view(info, i)).items()}
    if run.data.val_data is not None:
        val_batch = sample_batch(jax.random.fold_in(run.keys[i][1], step), run.data.val_data, run.data.jax_sampler,
                                 run.data.agent_config.batch_size)
        _, val_info = seed_agent.total_loss(val_batch, grad_params=None)
        metrics.update({f'validation/{k}': v for k, v in to_host_metrics(val_info).items()})
    metrics['time/updates_per_sec'] = num_steps / max(chunk_time, 1e-9)
    metrics['time/train_time'] = train_time
    return metrics


def eval_metrics(run, i, seed_agent, eval_envs):
    """Seed ``i``'s eval.csv row: success per task and overall, and the evaluation's seconds."""
    t0 = time.time()
    task_ids = None if FLAGS.eval_tasks is None else list(range(1, FLAGS.eval_tasks + 1))
    metrics = evaluate_all_tasks(seed_agent, eval_envs, FLAGS.eval_episodes, seed=run.seeds[i],
                                 temperature=FLAGS.eval_temperature, eval_tasks=task_ids,
                                 eval_gaussian=FLAGS.eval_gaussian)
    metrics['time/eval_time'] = time.time() - t0
    return metrics


def eval_hooks():
    """Called after each evaluation as ``hook(agent, envs, run_dir, step)``, returning W&B media or not; opt-in,
    so runs without them never load matplotlib or a renderer."""
    hooks = []
    if FLAGS.plot_maps:
        from utils.agent_maps import plot_maps_at_eval
        hooks.append(plot_maps_at_eval)
    if FLAGS.video_episodes:
        from utils.videos import videos_at_eval
        hooks.append(videos_at_eval(FLAGS.video_episodes, FLAGS.video_frame_skip, FLAGS.eval_temperature,
                                    FLAGS.enable_wandb))
    return hooks


def main(argv):
    try:  # a full disk ends in one line (exit 4): the checkpoint before it is whole, so --resume continues
        one_line_errors(train, argv)
    finally:
        rundir.unlock_all()  # (a process that dies loses its locks anyway; this is for in-process callers)


def train(_):
    logging.set_verbosity(logging.WARNING)
    config = FLAGS.agent
    try:
        try:
            preset_changes = apply_preset(FLAGS.preset, config, FLAGS, sys.argv)
            if FLAGS.video_episodes:  # before any training: a run that cannot render stops here, having written nothing
                from utils.videos import choose_gl_backend
                choose_gl_backend()
        except ValueError as e:
            raise UserError(str(e)) from None
        run = setup(config)
        resolved = [dict(flags={**{k: FLAGS[k].value for k in RUN_FLAG_NAMES}, 'seed': s},
                         agent=run.data.agent_config.to_dict(), agent_file=FLAGS['agent'].config_filename,
                         preset_changes=preset_changes, data=run.data.summary, seeds_in_process=run.seeds)
                    for s in run.seeds]
        resume_if_asked(run, resolved)
        if run.start_step >= FLAGS.train_steps:  # nothing left to train: leave the run's files as they are
            for run_dir in run.run_dirs:
                print(f'{run_dir}: already finished at step {run.start_step}; nothing to do (a larger '
                      '--train_steps continues it).')
            return
        wandb_loggers = [WandbLogger(FLAGS.enable_wandb, d, r, FLAGS.run_group) for d, r in zip(run.run_dirs, resolved)]
    except (UserError, ImportError) as e:  # ImportError: --enable_wandb without the wandb package
        fail(str(e))
    environment = describe_environment(run.start_step)
    for run_dir, r in zip(run.run_dirs, resolved):
        record = rundir.appended_record(run_dir, r, run.start_step, run.resuming)
        write_json(os.path.join(run_dir, 'flags.json'), record)
        record_environment(run_dir, environment)
    print(f"Run director{'ies' if run.vmapped else 'y'}: {', '.join(run.run_dirs)}")
    print(f'Data: {run.data.summary}')

    train_loggers = [CsvLogger(os.path.join(d, 'train.csv')) for d in run.run_dirs]
    eval_loggers = [CsvLogger(os.path.join(d, 'eval.csv')) for d in run.run_dirs]
    for logger in train_loggers + eval_loggers:
        logger.truncate_after(run.start_step)  # a resumed run logs each step once
    eval_envs = [run.env] + [make_env(run.env_name)
                             for _ in range(min(FLAGS.eval_num_envs, FLAGS.eval_episodes) - 1)]
    agent = stack_seeds(run.seed_agents) if run.vmapped else run.seed_agents[0]
    data_keys = np.stack([k[0] for k in run.keys]) if run.vmapped else run.keys[0][0]
    hooks, stop = eval_hooks(), rundir.StopRequest()

    # --- training loop (OGBench's cadence: log every log_interval, evaluate after step 1 and every
    # eval_interval, save every save_interval; updates between two such points run in one dispatch) ---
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
                metrics = train_metrics(run, i, seed_agent, info, num_steps, chunk_time, train_time, step)
                train_loggers[i].log(metrics, step)
                wandb_loggers[i].log(metrics, step)
            if step == 1 or step % FLAGS.eval_interval == 0 or step == FLAGS.train_steps:
                metrics = eval_metrics(run, i, seed_agent, eval_envs)
                eval_loggers[i].log(metrics, step)
                for hook in hooks:
                    media = hook(seed_agent, eval_envs, run_dir, step)
                    if isinstance(media, dict):
                        metrics = {**metrics, **media}
                wandb_loggers[i].log(metrics, step)
                last_eval[i] = (step, metrics)
                bar.set_postfix(success=f"{metrics['evaluation/overall_success']:.3f}")
            if step % FLAGS.save_interval == 0 or step == FLAGS.train_steps:
                save_agent(seed_agent, run_dir, step)
            rundir.save_rolling(seed_agent, run_dir, step, run.host_rng if FLAGS.sampler == 'host' else None,
                                train_time)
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
        done, session_time = step - run.start_step, train_time - run.start_train_time
        rate = done / max(session_time, 1e-9)
        print(f'Trained {done} steps in {session_time:.1f} s ({rate:.1f} updates/s'
              + (f', {len(run.seeds)} seeds: {len(run.seeds) * rate:.1f} seed-updates/s' if run.vmapped else '')
              + ', evaluation excluded).')
    for i, run_dir in enumerate(run.run_dirs):
        if i in last_eval:
            print_eval_table(run_dir, last_eval[i][1], last_eval[i][0], FLAGS.eval_episodes)
        elif os.path.exists(os.path.join(run_dir, 'eval.csv')):
            print(f'{run_dir}: already finished at step {read_csv(os.path.join(run_dir, "eval.csv"))[-1]["step"]}.')


if __name__ == '__main__':
    app.run(main, flags_parser=one_line_flags_parser)
