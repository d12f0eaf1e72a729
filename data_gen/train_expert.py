"""Train a direction-conditioned locomotion expert with SAC (OGBench ``data_gen_scripts/main_sac.py``, our code).

    python data_gen/train_expert.py --env_name=online-ant-xy-v0 --train_steps=400000 \
        --eval_interval=100000 --save_interval=400000 --save_dir=experts/ant

The expert walks in the commanded direction z appended to its observation (``data_gen/online_envs.py``);
``generate_locomaze.py`` then steers it through a maze with the oracle direction. See
``data_gen/README.md`` for the humanoid command and the run times.

Loop (OGBench's): one env step per iteration; uniformly random actions for the first
``--start_training`` steps; once ``--start_training`` env steps are in the replay buffer
(``--buffer_size``, a numpy ring buffer), one SAC update on a batch of ``agent.batch_size`` every
``--train_interval`` env steps; masks = 1 - terminated (time-limit truncation bootstraps);
deterministic (temperature 0) evaluation on ``--eval_episodes`` fresh episodes every
``--eval_interval`` steps and at the end. ``--action_repeat`` N (not OGBench's) holds each action for
N env steps and stores them as one transition with the summed reward; all step counts stay in env
steps, and the evaluation also logs ``evaluation_every_step/`` (a new action each env step, as
collection queries the expert).

Outputs in ``--save_dir``: ``flags.json`` (all flags, the resolved agent config, the input and
action dimensions), ``train.csv``, ``eval.csv``, ``params_<step>.msgpack`` (the agent alone, every
``--save_interval`` steps and at the end; what ``generate_locomaze.py --restore_epoch`` loads) and
``resume.msgpack`` (agent + replay buffer + env and RNG state + step, rewritten atomically every
``--checkpoint_interval`` steps and at every ``params`` save). ``--resume`` continues from
``resume.msgpack``; the continuation is bit-identical to an uninterrupted run (``tests/test_experts.py``).

The loop itself is ``data_gen/expert_training.py`` (flag-free, so tests run it in-process); the
metrics it logs are listed in ``data_gen/README.md``.

Differences from OGBench: every random draw comes from ``--seed`` (explicit generators; OGBench uses
numpy's global RNG for directions and random actions), evaluation runs its episodes in lockstep
with batched action queries, and runs can be resumed.
"""

import os
import sys
import types

if __package__ in (None, ''):  # allow `python data_gen/train_expert.py` from the repo root
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import flags
from ml_collections import config_flags

from agents.sac import SACAgent
from data_gen.expert_training import RUN_SETTINGS, ExpertTrainingError, train
from data_gen.online_envs import ONLINE_ENVS, is_humanoid
from utils import flag_defs as fd
from utils.run_dir import StopRequest
from utils.validation import run_absl

FLAGS = flags.FLAGS
fd.choice('env_name', 'online-ant-xy-v0', sorted(ONLINE_ENVS), f'Online task: one of {sorted(ONLINE_ENVS)}.')
fd.text('save_dir', 'experts/ant', 'Output directory (flags.json, csv logs, checkpoints).', 'writable_dir')
fd.integer('seed', 0, 'Seed of everything (agent init, env, directions, random actions, batches).', 0, fd.SEED_MAX)
fd.integer('train_steps', 400_000, 'Environment steps (400000 ant, 40000000 humanoid).', 1)
fd.integer('max_episode_steps', 1000, 'Time limit of training and evaluation episodes (OGBench: 1000).', 1)
fd.integer('train_interval', 1, 'One gradient update every N env steps (1 ant, 4 humanoid).', 1)
fd.integer('start_training', 10_000,
           'Random actions for the first N env steps; updates start once they are all in the buffer.', 1)
fd.integer('buffer_size', 1_000_000, 'Replay buffer capacity.', 1, 20_000_000,
           fix='the replay buffer is allocated up front (a 20M-transition humanoid buffer is about 13 GB)')
fd.integer('log_interval', 5_000, 'Write a train.csv row every N env steps.', 1)
fd.integer('eval_interval', 100_000, 'Evaluate every N env steps (and at the end).', 1)
fd.integer('eval_episodes', 50, 'Evaluation episodes (deterministic actions).', 1)
fd.integer('save_interval', 400_000, 'Write params_<step>.msgpack every N env steps (and at the end).', 1)
fd.integer('checkpoint_interval', 50_000, 'Rewrite the resumable resume.msgpack every N env steps.', 1)
fd.number('fall_height', 0.0, 'Humanoid training only: end an episode once the head is below this height (m; 0: '
          'never, as OGBench). Evaluation episodes never end early; they count falls. Not recommended: every '
          'episode starts with a fall (bench/humanoid_reset.py).', 0)
fd.integer('action_repeat', 1, 'Hold each action for N env steps (1: OGBench). Every step count above (train_steps, '
           'start_training, the intervals, the csv step column) stays in env steps; train_interval 1 with N = 2 '
           'is 2 updates per action.', 1, 16)
flags.DEFINE_bool('resume', False, 'Continue from <save_dir>/resume.msgpack (same env, seed and agent config).')
flags.DEFINE_bool('overwrite', False, 'Allow starting a new run in a save_dir that already holds one.')
flags.DEFINE_bool('progress', True, 'Show a progress bar.')
flags.register_multi_flags_validator(['buffer_size', 'start_training'],
                                     lambda f: f['buffer_size'] >= f['start_training'],
                                     '--buffer_size must be >= --start_training (updates start once the random-action '
                                     'steps are all in the buffer)')
flags.register_multi_flags_validator(['fall_height', 'env_name'],
                                     lambda f: f['fall_height'] == 0 or is_humanoid(f['env_name']),
                                     '--fall_height is a humanoid option (the ant terminates on its own when it '
                                     'falls); leave it at 0')
config_flags.DEFINE_config_file('agent', os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                                      'agents', 'sac.py'), lock_config=False)


def main(_):
    args = types.SimpleNamespace(**{k: FLAGS[k].value for k in RUN_SETTINGS})
    try:
        SACAgent.check_config(FLAGS.agent)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    stop = StopRequest()  # SIGTERM / SIGINT: checkpoint at the current step, then exit
    try:
        run = train(args, FLAGS.agent, stop=stop)
    except ExpertTrainingError as e:
        print(f'error: {e}', file=sys.stderr)
        sys.exit(2)
    if stop.signum is not None and run.step < args.train_steps:
        print(f'Stopped by signal {stop.signum} at env step {run.step}; resume.msgpack saved. Continue with the same '
              'command plus --resume.', file=sys.stderr)
        sys.exit(128 + stop.signum)
    print(f'Done: {run.step} env steps in {args.save_dir} (params_{run.step}.msgpack, resume.msgpack).')


if __name__ == '__main__':
    run_absl(main)
