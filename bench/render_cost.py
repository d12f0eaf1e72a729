"""What evaluation videos cost: seconds per rendered frame, per video episode, and per CPU-preset run.

    python bench/render_cost.py > results/render_cpu.md

For each maze, at OGBench's frame size (200 x 200, the maze's top-down camera, ``utils/videos.py``): the
seconds of one rendered frame without and with the subgoal marker; then one evaluation episode of 1000
steps (the time limit; an untrained agent never ends earlier, so this is the longest video episode) of a
CPU-preset HIQL agent, plain and recorded as ``main.py --video_episodes=1`` records it (frames every 3 steps,
the goal frame, the subgoal decoded among 4096 states for each frame). From them, what ``--video_episodes=1``
adds to a CPU-preset run: 3 evaluations (steps 1, 25k, 50k) x 5 tasks x one recorded episode. The agent is
freshly initialised: the cost does not depend on what it learned. Rendering runs on the CPU here (Mesa's
software OpenGL behind EGL), so each number is what this machine's cores give.
"""

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from utils.videos import choose_gl_backend  # noqa: E402

BACKEND = choose_gl_backend('bench/render_cost.py', fallback='')

import jax  # noqa: E402
import numpy as np  # noqa: E402

from agents import agents  # noqa: E402
from agents.hiql import get_config  # noqa: E402
from envs.env_utils import make_env  # noqa: E402
from utils.evaluation import run_episodes  # noqa: E402
from utils.presets import PRESETS  # noqa: E402
from utils.videos import Recorder, render_frame  # noqa: E402

MAZES = ('pointmaze-teleport-v0', 'antmaze-teleport-v0')
FRAMES = 30
EVALUATIONS, TASKS = 3, 5  # the CPU preset: evaluations at steps 1, 25k and 50k, 5 tasks each


def seconds_per_frame(env, marker):
    render_frame(env, marker)  # the renderer is made at the first frame
    t0 = time.perf_counter()
    for _ in range(FRAMES):
        render_frame(env, marker)
    return (time.perf_counter() - t0) / FRAMES


def cpu_preset_hiql(env):
    config = get_config()
    config.update(PRESETS['cpu']['agent'])
    ob = np.zeros((1, env.observation_space.shape[-1]), np.float32)
    act = np.zeros((1, env.action_space.shape[-1]), np.float32)
    return agents['hiql'].create(0, ob, act, config)


def episode_seconds(agent, env, recorder):
    t0 = time.perf_counter()
    _, length = run_episodes(agent, [env], 1, np.array([0]), seed=0, temperature=0.0, recorder=recorder)
    return time.perf_counter() - t0, int(length[0])


def main():
    print('# Evaluation video cost on this machine\n')
    print(f'`python bench/render_cost.py` (MUJOCO_GL={BACKEND}, {os.cpu_count()} CPU cores, JAX '
          f'{jax.__version__}); seconds, {FRAMES} frames per frame timing.\n')
    print('| maze | frame | frame + marker | 1000-step episode, plain | recorded (--video_episodes=1) | frames '
          '| video adds per evaluation (5 tasks) | video adds per CPU-preset run (3 evaluations) |')
    print('| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |')
    for name in MAZES:
        env = make_env(name)
        env.reset(seed=0, options=dict(task_id=1))
        frame = seconds_per_frame(env, None)
        marked = seconds_per_frame(env, env.unwrapped.get_xy())
        agent = cpu_preset_hiql(env)
        states = np.random.default_rng(0).normal(size=(4096, env.observation_space.shape[-1])).astype(np.float32)
        episode_seconds(agent, env, Recorder(1000, states))  # compile both programs first
        plain, length = episode_seconds(agent, env, None)
        recorder = Recorder(3, states)
        recorded, _ = episode_seconds(agent, env, recorder)
        frames = len(recorder.videos()[0])
        print(f'| {name} | {frame:.3f} | {marked:.3f} | {plain:.1f} ({length} steps) | {recorded:.1f} | {frames} '
              f'| {TASKS * recorded:.0f} | {EVALUATIONS * TASKS * recorded:.0f} |')


if __name__ == '__main__':
    main()
