"""Train and evaluate an offline goal-conditioned agent (OGBench's ``impls/main.py`` interface).

    python main.py --env_name=pointmaze-medium-navigate-v0 --agent=agents/hiql.py --preset=cpu

Flags keep OGBench's names; ``--agent`` is an ml_collections config file (``--agent.KEY=VALUE``
overrides any entry). A run writes ``flags.json`` (the full resolved config), ``train.csv``,
``eval.csv`` and checkpoints ``params_<step>.pkl`` to ``<save_dir>/<run_group>/<run_name>``.
"""

import os
import sys
import time

import jax
import numpy as np
import tqdm
from absl import app, flags, logging
from ml_collections import config_flags

from agents import agents
from envs.env_utils import DEFAULT_DATASET_DIR, DatasetError
from utils.data_setup import build_training_data
from utils.evaluation import evaluate_all_tasks
from utils.flax_utils import restore_agent, save_agent
from utils.log_utils import CsvLogger, write_json
from utils.presets import apply_preset
from utils.train_loop import chunk_boundaries, host_update_steps, sample_batch, fused_updates, to_host_metrics

FLAGS = flags.FLAGS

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
                    'Noisy dataset D_low by name from dataset_dir, e.g. pointmaze-medium-navigate_noise30-v0.')
flags.DEFINE_string('suboptimal_dataset_path', None, 'Explicit path of the noisy dataset D_low.')
flags.DEFINE_integer('suboptimal_transitions', None, 'Use this many D_low transitions (whole episodes).')
flags.DEFINE_float('suboptimal_ratio', None, 'Use |D_low| = ratio * |D_high| transitions (whole episodes).')
flags.DEFINE_integer('suboptimal_seed', 0, 'Seed of the episode order that picks the D_low subset.')
flags.DEFINE_string('preset', 'none', 'Run preset: none (paper defaults), cpu, tiny (utils/presets.py).')
flags.DEFINE_enum('sampler', 'device', ['device', 'host'],
                  'device: data on the device, all updates between two log points in one jitted loop; host: numpy batches, '
                  'one jitted update per step (the reference loop).')
flags.DEFINE_string('run_name', None, 'Run directory name (default <env_name>_<agent_name>_sd<seed>).')
flags.DEFINE_bool('overwrite', False, 'Allow writing into an existing run directory.')
flags.DEFINE_integer('eval_num_envs', 50, 'Environment instances run in lockstep at evaluation (1 = sequential).')
flags.DEFINE_bool('enable_wandb', False, 'Also log to Weights & Biases (needs `pip install wandb` and a login).')
flags.DEFINE_bool('progress', True, 'Show a progress bar.')

config_flags.DEFINE_config_file('agent', 'agents/hiql.py', lock_config=False)
RUN_FLAG_NAMES = sorted(set(FLAGS) - _ABSL_FLAGS - {'agent'})


def fail(message):
    """User errors end the run with one line on stderr and exit code 2, no traceback."""
    print(f'error: {message}', file=sys.stderr)
    sys.exit(2)


def run_dir_for(config):
    name = FLAGS.run_name or f'{FLAGS.env_name}_{config.agent_name}_sd{FLAGS.seed:03d}'
    return os.path.join(FLAGS.save_dir, FLAGS.run_group, name)


def validate_run_flags():
    checks = [
        (FLAGS.train_steps > 0, '--train_steps must be > 0'),
        (FLAGS.log_interval > 0, '--log_interval must be > 0'),
        (FLAGS.eval_interval > 0, '--eval_interval must be > 0'),
        (FLAGS.save_interval > 0, '--save_interval must be > 0'),
        (FLAGS.eval_episodes > 0, '--eval_episodes must be > 0'),
        (FLAGS.eval_num_envs > 0, '--eval_num_envs must be > 0'),
    ]
    for ok, message in checks:
        if not ok:
            fail(message)


class WandbLogger:
    def __init__(self, enabled, run_dir, config):
        self.run = None
        if enabled:
            try:
                import wandb
            except ImportError:
                fail('--enable_wandb needs the wandb package: pip install wandb')
            self.run = wandb.init(project='dreamhiql', group=FLAGS.run_group, name=os.path.basename(run_dir),
                                  config=config, dir=run_dir)

    def log(self, metrics, step):
        if self.run is not None:
            self.run.log(metrics, step=step)


def print_eval_table(metrics, step):
    rows = sorted(k for k in metrics if k.endswith('_success') and 'overall' not in k)
    print(f'\nEvaluation at step {step} (success rate, {FLAGS.eval_episodes} episodes per task):')
    for k in rows:
        print(f"  {k.split('/')[1].replace('_success', ''):<8} {100 * metrics[k]:6.1f}%")
    print(f"  {'overall':<8} {100 * metrics['evaluation/overall_success']:6.1f}%")


def main(_):
    logging.set_verbosity(logging.WARNING)
    config = FLAGS.agent
    try:
        preset_changes = apply_preset(FLAGS.preset, config, FLAGS, sys.argv)
    except ValueError as e:
        fail(str(e))
    validate_run_flags()
    if config.get('agent_name') not in agents:
        fail(f"Agent config {FLAGS['agent'].config_filename} names agent_name={config.get('agent_name')!r}, "
             f'which is not registered in agents/__init__.py ({sorted(agents)}).')
    agent_class = agents[config.agent_name]

    run_dir = run_dir_for(config)
    if os.path.exists(os.path.join(run_dir, 'flags.json')) and not FLAGS.overwrite:
        fail(f'Run directory {run_dir} already holds a run; pass --run_name=NEW_NAME or --overwrite.')
    os.makedirs(run_dir, exist_ok=True)

    # --- data (do not change: seeding and device placement) ---
    try:
        setup = build_training_data(FLAGS, config)
    except (DatasetError, ValueError) as e:
        fail(str(e))
    env, sampler, data, val_data = setup.env, setup.sampler, setup.data, setup.val_data
    data_key, val_key, agent_seed = jax.random.split(jax.random.PRNGKey(FLAGS.seed), 3)
    example = sample_batch(jax.random.PRNGKey(0), data, sampler, 1)
    agent = agent_class.create(agent_seed, example['observations'], example['actions'], setup.agent_config)
    if FLAGS.restore_path is not None:
        try:
            agent = restore_agent(agent, FLAGS.restore_path, FLAGS.restore_epoch)
        except FileNotFoundError as e:
            fail(str(e))

    resolved = dict(flags={k: FLAGS[k].value for k in RUN_FLAG_NAMES}, agent=setup.agent_config.to_dict(),
                    agent_file=FLAGS['agent'].config_filename, preset_changes=preset_changes, data=setup.summary)
    write_json(os.path.join(run_dir, 'flags.json'), resolved)
    print(f'Run directory: {run_dir}')
    print(f'Data: {setup.summary}')

    train_logger = CsvLogger(os.path.join(run_dir, 'train.csv'))
    eval_logger = CsvLogger(os.path.join(run_dir, 'eval.csv'))
    wandb_logger = WandbLogger(FLAGS.enable_wandb, run_dir, resolved)
    eval_envs = [env] + [setup.make_env() for _ in range(min(FLAGS.eval_num_envs, FLAGS.eval_episodes) - 1)]
    host_rng = np.random.default_rng(FLAGS.seed)
    batch_size = setup.agent_config.batch_size

    # --- training loop (do not change: logging / eval / checkpoint cadence of OGBench) ---
    boundaries = chunk_boundaries(FLAGS.train_steps, FLAGS.log_interval, FLAGS.eval_interval, FLAGS.save_interval)
    step, last_eval, train_time = 0, None, 0.0
    bar = tqdm.tqdm(total=FLAGS.train_steps, disable=not FLAGS.progress, dynamic_ncols=True)
    for end in boundaries:
        num_steps = end - step
        t0 = time.time()
        if FLAGS.sampler == 'device':
            agent, info = fused_updates(agent, data, data_key, step, num_steps, sampler, batch_size)
        else:
            agent, info = host_update_steps(agent, setup.host_sampler, batch_size, host_rng, num_steps)
        info = to_host_metrics(jax.block_until_ready(info))
        chunk_time = time.time() - t0
        train_time += chunk_time
        step = end
        bar.update(num_steps)

        if step % FLAGS.log_interval == 0 or step == FLAGS.train_steps:
            metrics = {f'training/{k}': v for k, v in info.items()}
            if val_data is not None:
                val_batch = sample_batch(jax.random.fold_in(val_key, step), val_data, sampler, batch_size)
                _, val_info = agent.total_loss(val_batch, grad_params=None)
                metrics.update({f'validation/{k}': v for k, v in to_host_metrics(val_info).items()})
            metrics['time/updates_per_sec'] = num_steps / max(chunk_time, 1e-9)
            metrics['time/train_time'] = train_time
            train_logger.log(metrics, step)
            wandb_logger.log(metrics, step)
        if step == 1 or step % FLAGS.eval_interval == 0 or step == FLAGS.train_steps:
            t0 = time.time()
            eval_metrics = evaluate_all_tasks(agent, eval_envs, FLAGS.eval_episodes, seed=FLAGS.seed,
                                              temperature=FLAGS.eval_temperature, eval_tasks=_task_ids(),
                                              eval_gaussian=FLAGS.eval_gaussian)
            eval_metrics['time/eval_time'] = time.time() - t0
            eval_logger.log(eval_metrics, step)
            wandb_logger.log(eval_metrics, step)
            last_eval = (step, eval_metrics)
            bar.set_postfix(success=f"{eval_metrics['evaluation/overall_success']:.3f}")
        if step % FLAGS.save_interval == 0 or step == FLAGS.train_steps:
            save_agent(agent, run_dir, step)
    bar.close()
    print(f'Trained {FLAGS.train_steps} steps in {train_time:.1f} s '
          f'({FLAGS.train_steps / max(train_time, 1e-9):.1f} updates/s, evaluation excluded).')
    if last_eval is not None:
        print_eval_table(last_eval[1], last_eval[0])


def _task_ids():
    return None if FLAGS.eval_tasks is None else list(range(1, FLAGS.eval_tasks + 1))


if __name__ == '__main__':
    app.run(main)
