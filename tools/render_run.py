"""Render a finished run's agent: evaluation episodes as MP4 (and GIF) files, from its saved parameters.

    python -m tools.render_run exp/Debug/pointmaze-teleport-navigate-v0_hiql_sd000 --task=1 --episodes=2

Any agent, any maze: the agent is rebuilt from the run's flags.json and ``params_<step>.msgpack`` (``--step``,
default the latest; ``tools/plot_maps.py``). Episodes are the run's own evaluation episodes (ids 0, 1, ...,
seeded by run seed, task and id; ``utils/evaluation.py``), so at the run's temperature (0 by default) a video
shows exactly what the run scored. Frames, the goal frame above them and the subgoal marker are those of
``main.py --video_episodes`` (``utils/videos.py``). Files: ``<out_dir>/task<k>_<j>.mp4`` (default
``<run_dir>/videos/render_step<step>/``), ``--gif`` adds ``task<k>_<j>.gif`` (``--gif_size`` pixels wide), and
one line per episode says whether it reached the goal.
"""

import os
import sys

if __package__ in (None, ''):  # run as ``python tools/render_run.py``
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np
from absl import flags, logging

from utils import flag_defs as fd
from utils.validation import run_absl

FLAGS = flags.FLAGS


def define_flags():
    fd.integer('task', 1, 'Evaluation task (1-5).', 1, 5)
    fd.integer('episodes', 1, 'Episodes to render (the run\'s evaluation episodes 0..N-1).', 1, 1000)
    fd.integer('step', None, 'Checkpoint step (default: the latest params_<step>.msgpack).', 0)
    fd.integer('frame_skip', 3, 'Render every N-th step (and the last).', 1)
    fd.number('temperature', None, "Actor temperature (default: the run's --eval_temperature).", 0)
    fd.text('out_dir', None, 'Where the files go (default: <run_dir>/videos/render_step<step>).', 'writable_dir')
    flags.DEFINE_bool('gif', False, 'Also write each episode as an animated GIF.')
    fd.integer('gif_size', 200, 'GIF width in pixels (frames are scaled down by whole steps).', 16)
    flags.DEFINE_bool('allow_pickle', False, "Also open a run's older params_<step>.pkl checkpoints (only for runs "
                      'you trust).')


def shrink(frames, width):
    """Every n-th pixel, so the frames are at most ``width`` wide (GIFs for a README stay small)."""
    step = max(1, int(np.ceil(frames.shape[2] / width)))
    return frames[:, ::step, ::step]


def render(run_dir, task, episodes, step=None, frame_skip=3, temperature=None, out_dir=None, gif=False,
           gif_size=200, allow_pickle=False):
    """Write the videos; returns [(path, reached the goal, episode length)] per episode."""
    from utils.videos import choose_gl_backend

    choose_gl_backend('tools/render_run.py', fallback='')  # before anything imports mujoco
    from envs.env_utils import env_name_from_dataset, make_env
    from tools.plot_maps import load_agent
    from utils.agent_maps import read_run, run_datasets
    from utils.videos import maze_candidates, record_task, write_gif, write_video

    run_info = read_run(run_dir)
    env = make_env(env_name_from_dataset(run_info['flags']['env_name']))
    if not 1 <= task <= env.unwrapped.num_tasks:
        raise ValueError(f'--task={task}: this maze has tasks 1-{env.unwrapped.num_tasks}.')
    agent, step = load_agent(run_dir, run_info, env, step, allow_pickle)
    candidates = maze_candidates(run_datasets(run_info))
    temperature = run_info['flags'].get('eval_temperature', 0) if temperature is None else temperature
    out_dir = out_dir or os.path.join(run_dir, 'videos', f'render_step{step}')
    os.makedirs(out_dir, exist_ok=True)
    written = []
    recorded = record_task(agent, env, task, episodes, 0, run_info['flags']['seed'], temperature, frame_skip,
                           candidates)
    for j, (video, reached, length) in enumerate(recorded):
        path = write_video(os.path.join(out_dir, f'task{task}_{j}.mp4'), video)
        if gif:
            write_gif(os.path.join(out_dir, f'task{task}_{j}.gif'), shrink(video, gif_size))
        written.append((path, reached, length))
    return written


def main(argv):
    logging.set_verbosity(logging.WARNING)
    if len(argv) != 2:
        print('error: give one run directory: python -m tools.render_run RUN_DIR --task=K --episodes=N',
              file=sys.stderr)
        sys.exit(2)
    try:
        written = render(argv[1], FLAGS.task, FLAGS.episodes, FLAGS.step, FLAGS.frame_skip, FLAGS.temperature,
                         FLAGS.out_dir, FLAGS.gif, FLAGS.gif_size, FLAGS.allow_pickle)
    except (FileNotFoundError, ValueError) as e:
        print(f'error: {e}', file=sys.stderr)
        sys.exit(2)
    for path, reached, length in written:
        print(f"{path}  ({'reached the goal' if reached else 'did not reach the goal'}, {length} steps)")


if __name__ == '__main__':
    define_flags()
    run_absl(main)
