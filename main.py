"""Train and evaluate an offline goal-conditioned agent (OGBench's ``impls/main.py`` interface).

    python main.py --env_name=pointmaze-medium-navigate-v0 --agent=agents/hiql.py --preset=cpu

Flags keep OGBench's names; ``--agent`` is an ml_collections config file (``--agent.KEY=VALUE``
overrides any entry). A run writes ``flags.json`` (the full resolved config), ``train.csv``,
``eval.csv``, ``environment.json`` (commit, package versions and device of each start,
``utils/environment.py``), checkpoints ``params_<step>.msgpack`` every ``save_interval`` and a rolling
``checkpoint.msgpack`` (for ``--resume``) to ``<save_dir>/<run_group>/<run_name>`` (``utils/run_dir.py``).
``--num_seeds=N`` trains seeds ``seed .. seed+N-1`` as one vmapped agent in one process and writes
one run directory per seed, as N separate runs would. Setup, resume and reporting: ``utils/run.py``.
"""

import sys
import time
import types

import tqdm
from absl import app, flags, logging

from agents import checked_agent_class
from envs.env_utils import DEFAULT_DATASET_DIR, is_registered_dataset
from utils import flag_defs as fd
from utils import run as runlib
from utils import run_dir as rundir
from utils.agent_flag import define_agent_flag, parse_flags
from utils.flag_defs import INT32_MAX, SEED_MAX
from utils.presets import PRESETS, apply_preset
from utils.train_loop import chunk_boundaries
from utils.validation import UserError, fail, one_line_errors

FLAGS = flags.FLAGS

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
                  'device: all updates between two log points in one jitted loop; host: the same batches, one '
                  'jitted batch and one jitted update per step (the reference loop).')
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

define_agent_flag('agents/hiql.py')  # read here: a bad file or --agent.KEY is one line, before any flag is parsed
RUN_FLAG_NAMES = sorted(set(FLAGS) - _ABSL_FLAGS - {'agent'})


def main(argv):
    try:  # a full disk ends in one line (exit 4): the checkpoint before it is whole, so --resume continues
        one_line_errors(train, argv)
    finally:
        rundir.unlock_all()  # (a process that dies loses its locks anyway; this is for in-process callers)


def prepare():
    """The preset applied, then the run set up and resumed where asked: (run, per-seed records, W&B loggers),
    or None when a resumed run has nothing left to train. Every problem is one line."""
    config, agent_file = FLAGS.agent, FLAGS['agent'].config_filename
    try:
        try:
            preset_changes = apply_preset(FLAGS.preset, config, FLAGS)
            agent_class = checked_agent_class(config, agent_file)
            if FLAGS.video_episodes:  # before any training: a run that cannot render stops here, having written nothing
                from utils.videos import choose_gl_backend
                choose_gl_backend()
        except ValueError as e:
            raise UserError(str(e)) from None
        run_flags = {k: FLAGS[k].value for k in RUN_FLAG_NAMES}
        run = runlib.setup(types.SimpleNamespace(**run_flags), config, agent_class)
        records = runlib.records(run, run_flags, agent_file, preset_changes)
        if not runlib.resume_if_asked(run, records):
            return None
        return run, records, runlib.wandb_loggers(run, records)
    except (UserError, ImportError) as e:  # ImportError: --enable_wandb without the wandb package
        fail(str(e))


def train(_):
    logging.set_verbosity(logging.WARNING)
    prepared = prepare()
    if prepared is None:
        return
    run, records, wandb = prepared
    logs, envs, hooks = runlib.open_logs(run, records, wandb), runlib.eval_envs(run), runlib.eval_hooks(run.opts)
    agent, data_keys = run.stacked()
    stop = rundir.StopRequest()

    # --- training loop (OGBench's cadence: log every log_interval, evaluate after step 1 and every
    # eval_interval, save every save_interval; updates between two such points run in one dispatch) ---
    boundaries = [b for b in chunk_boundaries(FLAGS.train_steps, FLAGS.log_interval, FLAGS.eval_interval,
                                              FLAGS.save_interval) if b > run.start_step]
    step, train_time, last_eval = run.start_step, run.start_train_time, {}  # train_time: over all sessions
    bar = tqdm.tqdm(total=FLAGS.train_steps, initial=run.start_step, disable=not FLAGS.progress, dynamic_ncols=True)
    for end in boundaries:
        num_steps, t0 = end - step, time.time()
        new_agent, info, bad = runlib.update_chunk(run, agent, data_keys, step, num_steps)
        chunk_time = time.time() - t0
        if bad.any():
            runlib.fail_non_finite(run, info, bad)
        agent, step, train_time = new_agent, end, train_time + chunk_time
        bar.update(num_steps)

        for i, log in enumerate(logs):
            seed_agent = run.seed_view(agent, i)
            if step % FLAGS.log_interval == 0 or step == FLAGS.train_steps:
                metrics = runlib.train_metrics(run, i, seed_agent, info, num_steps, chunk_time, train_time, step)
                log.train.log(metrics, step)
                log.wandb.log(metrics, step)
            if step == 1 or step % FLAGS.eval_interval == 0 or step == FLAGS.train_steps:
                metrics = runlib.eval_metrics(run, i, seed_agent, envs)
                log.eval.log(metrics, step)  # before the hooks: a hook that fails leaves the scores written
                log.wandb.log({**metrics, **runlib.hook_media(run, i, seed_agent, envs, hooks, step)}, step)
                last_eval[i] = (step, metrics)
                bar.set_postfix(success=f"{metrics['evaluation/overall_success']:.3f}")
            runlib.save(run, i, seed_agent, step, train_time)
        if stop.signum is not None and step < FLAGS.train_steps:
            bar.close()
            print(f'Stopped by signal {stop.signum} at step {step}; checkpoint saved. Continue with the same command '
                  'plus --resume.', file=sys.stderr)
            sys.exit(128 + stop.signum)
    bar.close()
    runlib.report(run, step, train_time, last_eval, bool(boundaries))


if __name__ == '__main__':
    app.run(main, flags_parser=parse_flags)
