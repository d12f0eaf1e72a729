"""The SAC expert training loop behind ``data_gen/train_expert.py`` (no absl flags here, so tests call it in-process).

:func:`train` takes the run settings (``train_expert.py``'s flags, as attributes of ``args``) and the
SAC agent config, and writes ``flags.json``, ``train.csv``, ``eval.csv``, ``params_<step>.msgpack`` and
``resume.msgpack`` into ``args.save_dir``. See ``train_expert.py`` for what each setting means.

``resume.msgpack`` (agent state, replay buffer, MuJoCo state, numpy RNG states, in the checkpoint envelope
with a checksum) is what ``--resume`` reads back from the same ``save_dir``; expert parameters meant to be
shared are the ``params_<step>.msgpack`` files. Neither is a pickle, so opening them cannot run code.
"""

import os
import time

import flax
import jax
import numpy as np
import tqdm

from data_gen.expert_utils import ReplayBuffer, create_expert, evaluate_expert, read_flags_json, sac_config
from data_gen.online_envs import get_env_state, make_online_env, repeat_step, set_env_state
from utils.flax_utils import load_state, save_agent, save_state
from utils.log_utils import CsvLogger, write_json

RESUME_FILE = 'resume.msgpack'
RESUME_FORMAT = 'expert-training-state'
RUN_SETTINGS = ('env_name', 'save_dir', 'seed', 'train_steps', 'max_episode_steps', 'train_interval',
                'start_training', 'buffer_size', 'log_interval', 'eval_interval', 'eval_episodes', 'save_interval',
                'checkpoint_interval', 'resume', 'overwrite', 'progress', 'fall_height', 'action_repeat')


class ExpertTrainingError(ValueError):
    """A user error (bad settings, nothing to resume, ...); the CLI prints it as one line and exits with 2."""


@jax.jit
def explore_action(agent, observation, key, step):
    """A stochastic (temperature 1) action whose noise key is a pure function of (seed, step): resumable."""
    return agent.sample_actions(observation, seed=jax.random.fold_in(key, step), temperature=1.0)


class RunState:
    """Everything a resumed run needs besides the settings: agent, buffer, env, RNG, step, episode counters."""

    def __init__(self, agent, buffer, env, ob, rng, step, episode, finished):
        self.agent, self.buffer, self.env, self.ob, self.rng, self.step = agent, buffer, env, ob, rng, step
        self.episode = episode  # running (return, length, displacement) of the current episode
        self.finished = finished  # [(return, length, displacement)] of episodes since the last train.csv row

    def save(self, path):
        """msgpack in the checkpoint envelope (utils.flax_utils.save_state): the arrays (agent, buffer, MuJoCo
        physics, observation) keep their dtypes, the counters and RNG states go to the JSON meta."""
        env = get_env_state(self.env)
        arrays = dict(agent=flax.serialization.to_state_dict(jax.device_get(self.agent)), buffer=self.buffer.state_dict(),
                      physics=env.pop('physics'), z=env.pop('z'), ob=self.ob)
        meta = dict(step=self.step, env=env, rng=self.rng.bit_generator.state, episode=self.episode,
                    finished=self.finished)
        save_state(path, arrays, meta, RESUME_FORMAT)

    @classmethod
    def load(cls, path, agent, env):
        arrays, meta = load_state(path, RESUME_FORMAT)
        agent = flax.serialization.from_state_dict(agent, arrays['agent'])
        set_env_state(env, dict(meta['env'], physics=arrays['physics'], z=arrays['z']))
        rng = np.random.default_rng()
        rng.bit_generator.state = meta['rng']
        return cls(agent, ReplayBuffer.from_state_dict(arrays['buffer']), env, arrays['ob'], rng, meta['step'],
                   tuple(meta['episode']), [tuple(f) for f in meta['finished']])


def crossings(prev, step, interval):
    """How many multiples of ``interval`` lie in (prev, step]: the cadence of updates, logs and saves when one
    agent step takes several env steps (``action_repeat``); with 1 env step it is ``step % interval == 0``."""
    return step // interval - prev // interval


def stored_agent_config(agent):
    """A run's stored agent config completed with today's defaults (keys added since it was written), as
    :func:`json_config` writes it; None when it names a key SAC no longer has."""
    try:
        return json_config(sac_config(agent))
    except ValueError:
        return None


def json_config(config):
    """The agent config as flags.json stores it (tuples become lists)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dict(config).items()}


def train(args, agent_config, stop=None):
    """Train (or, with ``args.resume``, continue) one expert; returns the final :class:`RunState`. The ranges of
    ``args`` are data_gen/train_expert.py's flag definitions, checked when it parses them.

    ``stop``: an object whose ``signum`` turns from None to a signal number when the run should end early
    (``utils.run_dir.StopRequest``): the run then writes ``resume.msgpack`` at the current env step and returns,
    so a stopped run loses no steps (else up to ``checkpoint_interval`` of them)."""
    save_dir = os.path.expanduser(args.save_dir)
    resume_path = os.path.join(save_dir, RESUME_FILE)
    flags_path = os.path.join(save_dir, 'flags.json')
    if args.resume and not os.path.exists(resume_path):
        raise ExpertTrainingError(f'--resume: no {resume_path} (nothing to continue); drop --resume to start a '
                                  'new run.')
    if not args.resume and os.path.exists(flags_path) and not args.overwrite:
        raise ExpertTrainingError(f'{save_dir} already holds a run: pass --resume to continue it or --overwrite '
                                  'to start over.')
    os.makedirs(save_dir, exist_ok=True)

    # --- setup (do not change: seeding) ---
    env = make_online_env(args.env_name, seed=args.seed, max_episode_steps=args.max_episode_steps,
                          fall_height=args.fall_height)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent_seed, host_seed, eval_seed = (int(s) for s in np.random.SeedSequence(args.seed).generate_state(3))
    agent = create_expert(agent_config, obs_dim, act_dim, seed=agent_seed)
    stored_config = json_config(agent.config)  # with target_entropy resolved
    explore_key = jax.random.PRNGKey(host_seed)
    if args.resume:
        stored = read_flags_json(save_dir)
        stored['flags'].setdefault('fall_height', 0.0)  # runs from before the option never terminated on a fall
        stored['flags'].setdefault('action_repeat', 1)  # ... and acted every env step
        changed = {k: stored['flags'].get(k)
                   for k in ('env_name', 'seed', 'max_episode_steps', 'fall_height', 'action_repeat')
                   if stored['flags'].get(k) != getattr(args, k)}
        if stored_agent_config(stored['agent']) != stored_config:
            changed['agent'] = stored['agent']
        if changed:
            raise ExpertTrainingError(f'--resume: settings differ from {flags_path} (stored values: {changed}); '
                                      'resume with the same env, seed, episode length and agent config.')
        run = RunState.load(resume_path, agent, env)
        print(f'Resumed {save_dir} at env step {run.step}.')
    else:
        ob, _ = env.reset()
        run = RunState(agent, ReplayBuffer(args.buffer_size, obs_dim, act_dim), env, ob,
                       np.random.default_rng(host_seed), 0, (0.0, 0, 0.0), [])
    write_json(flags_path, dict(flags={k: getattr(args, k) for k in RUN_SETTINGS}, agent=stored_config,
                                dims=dict(obs_dim=int(obs_dim), act_dim=int(act_dim))))
    train_logger = CsvLogger(os.path.join(save_dir, 'train.csv'))
    eval_logger = CsvLogger(os.path.join(save_dir, 'eval.csv'))
    train_logger.truncate_after(run.step)  # rows after the checkpoint belong to the lost part of a killed run
    eval_logger.truncate_after(run.step)
    batch_size = agent.config['batch_size']

    # --- training loop (do not change: OGBench's step / update / eval / save cadence) ---
    bar = tqdm.tqdm(total=args.train_steps, initial=run.step, disable=not args.progress, dynamic_ncols=True)
    info, t_log, steps_since_log, updates_since_log = {}, time.time(), 0, 0
    while run.step < args.train_steps:
        prev = run.step
        if prev < args.start_training:
            action = run.rng.uniform(-1.0, 1.0, size=act_dim)
        else:
            action = np.asarray(explore_action(run.agent, run.ob, explore_key, prev + 1))
        repeat = min(args.action_repeat, args.train_steps - prev)
        next_ob, reward, terminated, truncated, disp, n = repeat_step(run.env, action, repeat)
        run.step = step = prev + n
        run.buffer.add(run.ob, action, reward, 1.0 - float(terminated), next_ob)
        ret, length, disp_sum = run.episode
        run.episode = (ret + reward, length + n, disp_sum + disp)
        if terminated or truncated:
            run.finished.append(run.episode)
            run.episode = (0.0, 0, 0.0)
            run.ob, _ = run.env.reset()
        else:
            run.ob = next_ob

        if prev < args.start_training <= step and run.agent.config['obs_norm']:  # frozen from here on (in params)
            run.agent = run.agent.with_obs_stats(run.buffer.data['observations'][:run.buffer.size])
        if step >= args.start_training:
            for _ in range(crossings(prev, step, args.train_interval)):
                run.agent, info = run.agent.update(run.buffer.sample(run.rng, batch_size))
                updates_since_log += 1
        steps_since_log += n
        bar.update(n)

        if crossings(prev, step, args.log_interval) or step == args.train_steps:
            elapsed = time.time() - t_log
            metrics = {f'training/{k}': float(v) for k, v in jax.device_get(info).items()}
            if run.finished:
                episodes = np.asarray(run.finished, dtype=np.float64)
                metrics['training/episode_return'] = float(episodes[:, 0].mean())
                metrics['training/episode_length'] = float(episodes[:, 1].mean())
                metrics['training/displacement_per_step'] = float((episodes[:, 2] / episodes[:, 1]).mean())
                metrics['training/episodes'] = len(episodes)
            metrics['training/buffer_size'] = run.buffer.size
            metrics['time/env_steps_per_sec'] = steps_since_log / max(elapsed, 1e-9)
            metrics['time/updates_per_sec'] = updates_since_log / max(elapsed, 1e-9)
            train_logger.log(metrics, step)
            run.finished = []
            t_log, steps_since_log, updates_since_log = time.time(), 0, 0
        if crossings(prev, step, args.eval_interval) or step == args.train_steps:
            t0 = time.time()
            seed = int(np.random.SeedSequence([eval_seed, step]).generate_state(1)[0])
            eval_metrics = evaluate_expert(run.agent, args.env_name, args.eval_episodes, seed,
                                           max_episode_steps=args.max_episode_steps, action_repeat=args.action_repeat)
            if args.action_repeat > 1:  # also as collection uses it: a new action every env step
                every_step = evaluate_expert(run.agent, args.env_name, args.eval_episodes, seed,
                                             max_episode_steps=args.max_episode_steps)
                eval_metrics.update({k.replace('evaluation/', 'evaluation_every_step/'): v
                                     for k, v in every_step.items()})
            eval_metrics['time/eval_time'] = time.time() - t0
            eval_logger.log(eval_metrics, step)
            bar.set_postfix(ret=f"{eval_metrics['evaluation/episode_return']:.1f}",
                            disp=f"{eval_metrics['evaluation/displacement_per_step']:.3f}")
            t_log += time.time() - t0  # evaluation time does not count against the training throughput
        saved = crossings(prev, step, args.save_interval) or step == args.train_steps
        if saved:
            save_agent(run.agent, save_dir, step)
        stopping = stop is not None and stop.signum is not None and step < args.train_steps
        if saved or crossings(prev, step, args.checkpoint_interval) or stopping:
            t0 = time.time()
            run.save(resume_path)
            t_log += time.time() - t0
        if stopping:
            break
    bar.close()
    return run
