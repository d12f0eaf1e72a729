"""Evaluation videos (utils/videos.py, main.py --video_episodes, tools/render_run.py): frame sizes, the frame
count of a recorded episode, a video file that decodes to its frames, the subgoal marker at the pixel the
camera's geometry predicts, runs with and without videos logging the same numbers, and the one line where
no OpenGL backend renders. The tests that train or start main.py are in the end-to-end tier (-m e2e)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import assert_user_error, fast_subprocess_env, main_command, run_main
from utils import videos
from utils.evaluation import run_episodes
from utils.log_utils import read_csv

MAZE = 'pointmaze-medium-v0'
NAME = 'pointmaze-medium-navigate-v0'


def _gl_problem():
    try:
        videos.choose_gl_backend('the rendering tests')
        return None
    except ValueError as e:
        return str(e)


GL_PROBLEM = _gl_problem()
needs_gl = pytest.mark.skipif(GL_PROBLEM is not None, reason=f'no OpenGL backend: {GL_PROBLEM}')


class Still:
    """An agent that never moves: an episode lasts until the time limit."""

    def sample_actions(self, observations, goals=None, seed=None, temperature=0.0):
        return np.zeros((len(observations), 2), np.float32)


def maze(**kwargs):
    from envs.env_utils import make_env
    return make_env(MAZE, **kwargs)


@needs_gl
def test_frames_have_the_configured_size_and_show_the_maze():
    for kwargs, shape in [({}, (200, 200, 3)), (dict(width=96, height=64), (64, 96, 3))]:
        env = maze(**kwargs)
        env.reset(seed=0, options=dict(task_id=1))
        frame = videos.render_frame(env)
        assert frame.shape == shape and frame.dtype == np.uint8
        assert frame.std() > 10 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # walls, floor, body: not flat


@needs_gl
@pytest.mark.parametrize('cell', [(1, 1), (2, 5), (4, 5), (6, 2), (5, 6)])
def test_the_subgoal_marker_lands_where_the_camera_projects_it(cell):
    """OGBench's maze camera looks straight down (elevation -90, azimuth 90: image right = +x, image up = +y)
    from ``distance`` above ``lookat``, with MuJoCo's vertical field of view of 45 degrees. The marker is a
    ball of radius 1 resting on the floor, so its centre lies ``distance - 1`` below the camera and shows at
    pixel (row, col) = (H/2 - (y - y0) s - 1/2, W/2 + (x - x0) s - 1/2), s = (H/2) / ((distance - 1) tan 22.5 deg)
    (the 1/2: pixel k covers [k, k+1)). Cell centres of pointmaze-medium: x = 4 j - 4, y = 4 i - 4."""
    env = maze()
    env.reset(seed=0, options=dict(task_id=1))
    camera = env.unwrapped.custom_camera
    assert (camera.elevation, camera.azimuth, env.unwrapped.model.vis.global_.fovy) == (-90, 90, 45)
    x, y = 4 * cell[1] - 4, 4 * cell[0] - 4
    s = 100 / ((camera.distance - 1) * np.tan(np.radians(22.5)))
    predicted = (100 - (y - camera.lookat[1]) * s - 0.5, 100 + (x - camera.lookat[0]) * s - 0.5)
    def magenta(frame):
        frame = frame.astype(int)
        return (frame[..., 0] > 120) & (frame[..., 1] < 90) & (frame[..., 2] > 120)

    assert not magenta(videos.render_frame(env)).any()  # only the marker has the marker's colour
    rows, cols = np.nonzero(magenta(videos.render_frame(env, (x, y))))
    assert len(rows) > 50, 'the marker is not in the frame'
    # A sphere's outline under perspective is centred slightly outward of its centre's image (< 1 px here).
    assert abs(rows.mean() - predicted[0]) < 1.5 and abs(cols.mean() - predicted[1]) < 1.5, (
        (rows.mean(), cols.mean()), predicted)


@needs_gl
@pytest.mark.parametrize('limit, skip, expected', [(10, 3, 4), (9, 3, 3), (10, 1, 10)])
def test_a_recorded_episode_has_a_frame_every_skip_steps_and_at_the_end(limit, skip, expected):
    """Frames after steps skip, 2 skip, ... and after the last step, each under the goal frame (OGBench's
    layout); recording changes nothing of the episode."""
    env = maze(max_episode_steps=limit)
    recorder = videos.Recorder(skip)
    success, length = run_episodes(Still(), [env], 1, np.array([0]), seed=0, temperature=0.0, recorder=recorder)
    (video,) = recorder.videos()
    assert video.shape == (expected, 400, 200, 3) and length[0] == limit and success[0] == 0
    assert np.array_equal(video[0][:200], video[-1][:200])  # the goal frame stays
    plain_success, plain_length = run_episodes(Still(), [maze(max_episode_steps=limit)], 1, np.array([0]), seed=0,
                                               temperature=0.0)
    assert (plain_success[0], plain_length[0]) == (success[0], length[0])


def test_a_written_video_decodes_to_its_frames(tmp_path):
    t, h, w = 7, 48, 64
    ramp = np.linspace(0, 255, w, dtype=np.float32)
    frames = np.stack([np.broadcast_to(np.roll(ramp, 5 * i)[None, :, None], (h, w, 3)) for i in range(t)])
    frames = frames.astype(np.uint8)
    path = videos.write_video(str(tmp_path / 'v.mp4'), frames)
    decoded = videos.read_video(path)
    assert decoded.shape == frames.shape
    assert np.abs(decoded.astype(int) - frames.astype(int)).mean() < 8  # H.264 is lossy, but close
    assert os.listdir(tmp_path) == ['v.mp4']  # no temporary file left


def test_no_gl_backend_gives_one_line_naming_the_package(monkeypatch):
    monkeypatch.delitem(sys.modules, 'mujoco', raising=False)
    monkeypatch.delenv('MUJOCO_GL', raising=False)
    monkeypatch.setattr(videos, '_renders', lambda backend: False)
    with pytest.raises(ValueError) as e:
        videos.choose_gl_backend()
    message = str(e.value)
    assert '\n' not in message and 'MUJOCO_GL=egl, osmesa' in message
    assert 'libegl1' in message and 'libosmesa6' in message and '--video_episodes=0' in message


@pytest.mark.e2e  # a main.py subprocess
def test_main_without_a_working_backend_stops_before_writing_anything(tmp_path, pointmaze_dir):
    env = dict(fast_subprocess_env(os.path.join(str(tmp_path), 'cache')), MUJOCO_GL='no-such-backend')
    proc = subprocess.run(main_command(f'--dataset_dir={pointmaze_dir}', f'--save_dir={tmp_path}/exp', '--run_name=r',
                                       '--train_steps=2', '--video_episodes=1'),
                          capture_output=True, text=True, env=env, timeout=300)
    assert_user_error(proc, '--video_episodes needs an OpenGL backend', 'MUJOCO_GL=no-such-backend')
    assert not os.path.exists(tmp_path / 'exp')


# --- main.py --video_episodes and tools/render_run.py ----------------------------------------------------


def _logs(run_dir, name):
    return [{k: v for k, v in row.items() if not k.startswith('time/')} for row in read_csv(str(run_dir / name))]


@pytest.fixture(scope='module')
def runs(pointmaze_dir, tmp_path_factory):
    """The same tiny HIQL run without and with --video_episodes=2 (frames every 100 steps, to stay quick)."""
    root = tmp_path_factory.mktemp('video_runs')
    common = [f'--dataset_dir={pointmaze_dir}', f'--save_dir={root}', '--agent=agents/hiql.py', '--train_steps=4',
              '--log_interval=2', '--eval_interval=2', '--eval_episodes=2']
    run_main(*common, '--run_name=plain', check=True)
    run_main(*common, '--run_name=videos', '--video_episodes=2', '--video_frame_skip=100', check=True)
    return root / 'Debug' / 'plain', root / 'Debug' / 'videos'


@pytest.mark.e2e  # two training runs with rendered evaluations
@needs_gl
def test_videos_leave_scores_and_training_as_they_are(runs):
    plain, with_videos = runs
    for name in ('train.csv', 'eval.csv'):
        assert _logs(plain, name) == _logs(with_videos, name)
    import jax
    from tests.helpers import agent_params, checkpoint_state
    a, b = (jax.tree_util.tree_leaves(agent_params(checkpoint_state(d))) for d in (plain, with_videos))
    assert len(a) == len(b) > 0 and all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.e2e
@needs_gl
def test_main_writes_each_evaluations_videos(runs):
    _, run_dir = runs
    assert sorted(os.listdir(run_dir / 'videos')) == ['step_1', 'step_2', 'step_4']
    for step in (1, 2, 4):
        names = sorted(os.listdir(run_dir / 'videos' / f'step_{step}'))
        assert names == ['task1_0.mp4', 'task1_1.mp4']  # --eval_tasks=1 (tiny flags), 2 episodes
    video = videos.read_video(str(run_dir / 'videos' / 'step_4' / 'task1_0.mp4'))
    assert 1 <= video.shape[0] <= 11 and video.shape[1:] == (400, 200, 3)  # <= 1000 steps: a frame per 100 and the last


@pytest.mark.e2e
@needs_gl
def test_render_run_renders_a_finished_run(runs, tmp_path):
    from tools.render_run import render
    _, run_dir = runs
    written = render(str(run_dir), task=2, episodes=1, frame_skip=250, out_dir=str(tmp_path), gif=True, gif_size=100)
    ((path, _, length),) = written
    assert os.path.basename(path) == 'task2_0.mp4'
    assert videos.read_video(path).shape == (-(-length // 250), 400, 200, 3)  # a frame per 250 steps and the last
    assert sorted(os.listdir(tmp_path)) == ['task2_0.gif', 'task2_0.mp4']
    import imageio.v3 as iio
    assert iio.imread(str(tmp_path / 'task2_0.gif'), index=None).shape[1:3] == (200, 100)
