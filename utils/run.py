"""One training run's state and what main.py's loop calls: setup, resume, a chunk of updates, each seed's logs.

``opts`` is the run's flags as plain values (``types.SimpleNamespace`` of main.py's flags after the preset),
so nothing here reads absl's ``FLAGS``. With ``--num_seeds=N`` one vmapped agent trains seeds
``seed .. seed+N-1`` and each seed keeps its own run directory, logs and checkpoints (``Run.seed_view``).
"""

import dataclasses
import os
import sys
import time
from typing import Any

import jax
import numpy as np

from envs.env_utils import DatasetError, env_name_from_dataset, make_env
from utils import run_dir as rundir
from utils.data_setup import assemble, check_fits, device_bytes, load_datasets
from utils.environment import describe as describe_environment
from utils.environment import record as record_environment
from utils.evaluation import evaluate_all_tasks
from utils.flax_utils import restore_agent, save_agent
from utils.log_utils import CsvLogger, WandbLogger, print_eval_table, read_csv, write_json
from utils.train_loop import (fused_updates, fused_updates_seeds, host_update_steps, sample_batch, seed_slice,
                              stack_seeds, to_host_metrics)
from utils.validation import UserError, fail


@dataclasses.dataclass
class Run:
    """Everything built before the first update, for the seeds this process trains."""
    opts: Any  # the run flags' values (main.py's names)
    seeds: list  # opts.seed .. opts.seed + num_seeds - 1
    run_dirs: list  # one per seed
    env_name: str  # the environment id of opts.env_name's dataset
    env: object  # the first evaluation environment
    data: object  # utils.data_setup.TrainingData: sampler, device arrays, resolved agent config
    keys: list  # per seed: PRNG keys for (batch sampling, validation batches, agent init)
    seed_agents: list  # per seed, restored or resumed where asked
    start_step: int = 0
    start_train_time: float = 0.0  # training seconds of the sessions before a resume
    resuming: bool = False  # --resume found a rolling checkpoint to continue from

    @property
    def vmapped(self):
        return len(self.seeds) > 1

    def seed_view(self, tree, i):
        """Seed ``i``'s slice of a (possibly vmapped) agent or metrics tree."""
        return seed_slice(tree, i) if self.vmapped else tree

    def stacked(self):
        """(the agent the loop trains, its batch key(s)): one agent, or the seeds stacked on a leading axis."""
        if self.vmapped:
            return stack_seeds(self.seed_agents), np.stack([k[0] for k in self.keys])
        return self.seed_agents[0], self.keys[0][0]


def data_request(opts):
    """The dataset arguments of utils.data_setup.load_datasets, from the run flags."""
    return dict(dataset_name=opts.env_name, dataset_dir=opts.dataset_dir, dataset_path=opts.dataset_path,
                suboptimal_name=opts.suboptimal_dataset_name, suboptimal_path=opts.suboptimal_dataset_path,
                suboptimal_transitions=opts.suboptimal_transitions, suboptimal_ratio=opts.suboptimal_ratio,
                suboptimal_seed=opts.suboptimal_seed)


def setup(opts, config, agent_class):
    """Build data and agents (of ``agent_class``, whose check_config accepted ``config``), restore where asked;
    everything before the first update."""
    if opts.num_seeds > 1 and jax.default_backend() == 'cpu':
        print(f'Note: on CPU, {opts.num_seeds} vmapped seeds are slower than running them one after another '
              '(0.5-0.7x measured on 2 cores; results/profile_cpu.md); --num_seeds pays on a GPU.', file=sys.stderr)
    seeds = [opts.seed + i for i in range(opts.num_seeds)]
    run_dirs = [rundir.run_dir_for(opts.save_dir, opts.run_group, opts.run_name, opts.env_name, config.agent_name,
                                   s, opts.num_seeds) for s in seeds]
    resuming = [rundir.prepare(run_dir, opts.overwrite, opts.resume) for run_dir in run_dirs]
    try:
        env_name = env_name_from_dataset(opts.env_name)
        env = make_env(env_name)
        d = load_datasets(env, config, **data_request(opts))
        check_fits(device_bytes(d, config.batch_size), 'The datasets',
                   'use fewer D_low transitions (--suboptimal_ratio / --suboptimal_transitions) or a larger device')
        data = assemble(config, d.high, d.low, d.val, d.low_val, d.summary,
                        complete_config=getattr(agent_class, 'complete_config', None))
    except (DatasetError, ValueError) as e:
        raise UserError(str(e)) from None
    example = sample_batch(jax.random.PRNGKey(0), data.data, data.sampler, 1)

    keys = [jax.random.split(jax.random.PRNGKey(s), 3) for s in seeds]  # data, validation, agent
    try:
        seed_agents = [agent_class.create(k[2], example['observations'], example['actions'], data.agent_config)
                       for k in keys]
        if opts.restore_path is not None:
            seed_agents = [restore_agent(a, opts.restore_path, opts.restore_epoch, opts.allow_pickle)
                           for a in seed_agents]
    except (FileNotFoundError, ValueError) as e:
        raise UserError(str(e)) from None
    return Run(opts, seeds, run_dirs, env_name, env, data, keys, seed_agents, resuming=resuming[0])


def records(run, run_flags, agent_file, preset_changes):
    """Per seed, the resolved settings ``flags.json`` records (and ``--resume`` compares)."""
    return [dict(flags={**run_flags, 'seed': s}, agent=run.data.agent_config.to_dict(), agent_file=agent_file,
                 preset_changes=preset_changes, data=run.data.summary, seeds_in_process=run.seeds)
            for s in run.seeds]


def resume_if_asked(run, seed_records):
    """Continue from the rolling checkpoints, once each run's record says the same settings trained it.
    Returns False when the run has nothing left to train (its files are left as they are)."""
    if run.resuming:
        for run_dir, record in zip(run.run_dirs, seed_records):
            rundir.check_resume(run_dir, record)
        run.seed_agents, run.start_step, run.start_train_time = rundir.resume(run.seed_agents, run.run_dirs)
    if run.start_step >= run.opts.train_steps:
        for run_dir in run.run_dirs:
            print(f'{run_dir}: already finished at step {run.start_step}; nothing to do (a larger '
                  '--train_steps continues it).')
        return False
    if run.resuming:
        print(f'Resuming from step {run.start_step}.')
    return True


@dataclasses.dataclass
class SeedLogs:
    """One seed's logs: train.csv, eval.csv and (with --enable_wandb) Weights & Biases."""
    train: Any
    eval: Any
    wandb: Any


def wandb_loggers(run, seed_records):
    """Before anything is written: ImportError when --enable_wandb lacks the wandb package."""
    return [WandbLogger(run.opts.enable_wandb, d, r, run.opts.run_group) for d, r in zip(run.run_dirs, seed_records)]


def open_logs(run, seed_records, wandb):
    """Write each seed's flags.json and environment.json, and open its logs (a resumed run logs each step once)."""
    environment = describe_environment(run.start_step)
    logs = []
    for run_dir, record, w in zip(run.run_dirs, seed_records, wandb):
        write_json(os.path.join(run_dir, 'flags.json'), rundir.appended_record(run_dir, record, run.start_step,
                                                                               run.resuming))
        record_environment(run_dir, environment)
        logs.append(SeedLogs(CsvLogger(os.path.join(run_dir, 'train.csv')),
                             CsvLogger(os.path.join(run_dir, 'eval.csv')), w))
        for logger in (logs[-1].train, logs[-1].eval):
            logger.truncate_after(run.start_step)
    print(f"Run director{'ies' if run.vmapped else 'y'}: {', '.join(run.run_dirs)}")
    print(f'Data: {run.data.summary}')
    return logs


def eval_envs(run):
    """The environments evaluated in lockstep (the first is the one setup made)."""
    return [run.env] + [make_env(run.env_name) for _ in range(min(run.opts.eval_num_envs, run.opts.eval_episodes) - 1)]


def update_chunk(run, agent, data_keys, step, num_steps):
    """``num_steps`` updates from ``step``: (new agent, last update's metrics, per-seed first non-finite step)."""
    data, batch_size = run.data, run.data.agent_config.batch_size
    update = host_update_steps if run.opts.sampler == 'host' else fused_updates_seeds if run.vmapped else fused_updates
    new_agent, info, bad = update(agent, data.data, data_keys, step, num_steps, data.sampler, batch_size)
    return new_agent, jax.device_get(info), np.atleast_1d(np.asarray(bad))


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
        val_batch = sample_batch(jax.random.fold_in(run.keys[i][1], step), run.data.val_data, run.data.sampler,
                                 run.data.agent_config.batch_size)
        _, val_info = seed_agent.total_loss(val_batch, grad_params=None)
        metrics.update({f'validation/{k}': v for k, v in to_host_metrics(val_info).items()})
    metrics['time/updates_per_sec'] = num_steps / max(chunk_time, 1e-9)
    metrics['time/train_time'] = train_time
    return metrics


def eval_metrics(run, i, seed_agent, envs):
    """Seed ``i``'s eval.csv row: success per task and overall, and the evaluation's seconds."""
    opts, t0 = run.opts, time.time()
    task_ids = None if opts.eval_tasks is None else list(range(1, opts.eval_tasks + 1))
    metrics = evaluate_all_tasks(seed_agent, envs, opts.eval_episodes, seed=run.seeds[i],
                                 temperature=opts.eval_temperature, eval_tasks=task_ids,
                                 eval_gaussian=opts.eval_gaussian)
    metrics['time/eval_time'] = time.time() - t0
    return metrics


def hook_media(run, i, seed_agent, envs, hooks, step):
    """Run each evaluation hook for seed ``i``; the W&B media they return, merged."""
    media = {}
    for hook in hooks:
        found = hook(seed_agent, envs, run.run_dirs[i], step)
        media.update(found if isinstance(found, dict) else {})
    return media


def eval_hooks(opts):
    """Called after each evaluation as ``hook(agent, envs, run_dir, step)``, returning W&B media or not; opt-in,
    so runs without them never load matplotlib or a renderer."""
    hooks = []
    if opts.plot_maps:
        from utils.agent_maps import plot_maps_at_eval
        hooks.append(plot_maps_at_eval)
    if opts.video_episodes:
        from utils.videos import videos_at_eval
        hooks.append(videos_at_eval(opts.video_episodes, opts.video_frame_skip, opts.eval_temperature,
                                    opts.enable_wandb))
    return hooks


def save(run, i, seed_agent, step, train_time):
    """Seed ``i``'s kept ``params_<step>`` at each save_interval and at the end, and its rolling checkpoint."""
    if step % run.opts.save_interval == 0 or step == run.opts.train_steps:
        save_agent(seed_agent, run.run_dirs[i], step)
    rundir.save_rolling(seed_agent, run.run_dirs[i], step, train_time)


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
            print_eval_table(run_dir, last_eval[i][1], last_eval[i][0], run.opts.eval_episodes)
        elif os.path.exists(os.path.join(run_dir, 'eval.csv')):
            print(f'{run_dir}: already finished at step {read_csv(os.path.join(run_dir, "eval.csv"))[-1]["step"]}.')
