"""Evaluation videos: rendered episodes of a maze agent, with the high level's subgoal drawn on each frame.

``main.py --video_episodes=N`` runs, after each evaluation, N extra episodes per task that are rendered and
left out of the statistics (as OGBench's ``--video_episodes``), and writes each one to
``<run_dir>/videos/step_<step>/task<k>_<j>.mp4``; ``tools/render_run.py`` renders a finished run the same way.

Frames. The maze's own top-down camera (OGBench's ``render()``: the whole maze, 200 x 200 by default),
every ``frame_skip``-th step and the last, under the frame of the goal (the body placed at the goal at reset,
OGBench's ``render_goal``): 400 x 200 per frame, as OGBench's videos. The red disc is the goal. For agents
with a high level (HIQL, DreamHIQL: ``pick_subgoals``), a magenta ball marks where the high level is heading:
its proposed representation phi(s, w) decoded as the dataset state w whose phi(s, w) is nearest, among a
fixed sample of D_high states (the states the run's maps use, ``utils.agent_maps.run_datasets``).

Episodes. A video episode is an evaluation episode with the ids after the scored ones (task k, episode
``num_episodes + j``), reset and acted exactly as ``utils.evaluation`` does, in its own environment
instance: runs with and without videos give the same scores and the same training.

GL. MuJoCo picks its OpenGL backend when it is imported, from ``MUJOCO_GL``. :func:`choose_gl_backend` keeps
a ``MUJOCO_GL`` that is set, else probes EGL then OSMesa in a subprocess and sets the first that renders.
"""

import contextlib
import functools
import os
import subprocess
import sys
import warnings

import numpy as np

from utils.files import atomic_output, write_failure

GL_BACKENDS = ('egl', 'osmesa')
NO_GL = ('{what} needs an OpenGL backend for MuJoCo\'s offscreen renderer and none works here ({tried}): install '
         'EGL (Debian/Ubuntu: apt install libegl1) or OSMesa (apt install libosmesa6) and set MUJOCO_GL=egl or '
         'MUJOCO_GL=osmesa{fallback}.')
_PROBE = ('import mujoco\n'
          'm = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size=\\"1\\"/></worldbody></mujoco>")\n'
          'mujoco.Renderer(m, 8, 8).render()\n')
MARKER_RGBA = (1.0, 0.0, 1.0, 0.6)  # magenta, see-through: no maze, body or goal colour, and the body shows under it
FPS = 15


@contextlib.contextmanager
def _child_processes():
    """JAX warns of any fork; the children here (the GL probe, ffmpeg) exec at once, which is safe."""
    with warnings.catch_warnings():
        warnings.filterwarnings('ignore', message='os.fork', category=RuntimeWarning)
        yield


def _renders(backend):
    env = dict(os.environ, MUJOCO_GL=backend)
    try:
        with _child_processes():
            return subprocess.run([sys.executable, '-c', _PROBE], env=env, capture_output=True,
                                  timeout=120).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def choose_gl_backend(what='--video_episodes', fallback=', or pass --video_episodes=0'):
    """Set ``MUJOCO_GL`` to a backend that renders here (the one given if set), or raise ValueError (one line).

    Call before anything imports ``mujoco`` (it reads ``MUJOCO_GL`` once); if it is already imported, its
    backend is checked as it is."""
    requested = os.environ.get('MUJOCO_GL', '').strip().lower()
    if 'mujoco' in sys.modules:
        try:
            exec(_PROBE, {})  # noqa: S102 (the fixed probe above)
            return requested or 'default'
        except Exception:  # noqa: BLE001 (any failure to render means: no usable backend in this process)
            raise ValueError(NO_GL.format(what=what, tried=f'MUJOCO_GL={requested or "(unset)"}, mujoco already '
                                          'imported', fallback=fallback)) from None
    candidates = [requested] if requested else list(GL_BACKENDS)
    for backend in candidates:
        if _renders(backend):
            os.environ['MUJOCO_GL'] = backend
            return backend
    raise ValueError(NO_GL.format(what=what, tried='tried MUJOCO_GL=' + ', '.join(candidates), fallback=fallback))


# --- frames -------------------------------------------------------------------------------------------


def add_marker(scene, xy, radius=1.0, rgba=MARKER_RGBA):
    """A ball resting on the floor at ``xy`` in a MuJoCo scene (drawn only; it is not in the physics)."""
    import mujoco

    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], type=mujoco.mjtGeom.mjGEOM_SPHERE, size=np.array([radius, 0, 0]),
                        pos=np.array([xy[0], xy[1], radius], dtype=np.float64), mat=np.eye(3).ravel(),
                        rgba=np.asarray(rgba, np.float32))
    scene.ngeom += 1


def render_frame(env, marker_xy=None):
    """The maze's top-down frame (uint8, H x W x 3), with a subgoal ball at ``marker_xy`` if given."""
    maze = env.unwrapped
    if maze.custom_renderer is None:
        maze.initialize_renderer()
    renderer = maze.custom_renderer
    renderer.update_scene(maze.data, camera=maze.custom_camera)
    if marker_xy is not None:
        add_marker(renderer.scene, marker_xy)
    return renderer.render().copy()


class Recorder:
    """What ``utils.evaluation.run_episodes`` calls on rendered episodes: the goal frame at reset, then a frame
    every ``frame_skip`` steps and at the end, each with the subgoal the high level proposed for that step."""

    def __init__(self, frame_skip, candidates=None):
        self.frame_skip = frame_skip
        self.candidates = candidates  # (C, obs_dim) states that decode subgoals, or None (no marker)
        self.goal_frames, self.frames = {}, {}

    def begin(self, i, goal_frame):
        self.goal_frames[i], self.frames[i] = goal_frame, []

    def subgoals(self, agent, observations, goals, key, temperature):
        """A function giving the x-y of the state each environment's high level heads for at this step, or None
        for agents without a high level. It decodes on its first call, so steps that render no frame (all but
        every ``frame_skip``-th) cost nothing."""
        if self.candidates is None or not hasattr(agent, 'pick_subgoals'):
            return None
        observations, goals = observations.copy(), goals.copy()  # the evaluation overwrites them as envs step

        @functools.cache
        def xy():
            index = agent.pick_subgoals(observations, goals, self.candidates, seed=key, temperature=temperature)
            return self.candidates[np.asarray(index), :2]
        return xy

    def after_step(self, i, env, length, done, subgoals):
        if length % self.frame_skip == 0 or done:
            frame = render_frame(env, None if subgoals is None else subgoals()[i])
            goal = self.goal_frames[i]
            self.frames[i].append(frame if goal is None else np.concatenate([goal, frame], axis=0))

    def videos(self):
        """(T, H, W, 3) uint8 per recorded episode, in episode order."""
        return [np.stack(self.frames[i]) for i in sorted(self.frames)]


def candidate_states(observations, num=4096, seed=0):
    """A fixed sample of dataset states (rows, without replacement) that decodes subgoals."""
    observations = np.asarray(observations, np.float32)
    if len(observations) <= num:
        return observations
    return observations[np.sort(np.random.default_rng(seed).choice(len(observations), num, replace=False))]


def record_task(agent, env, task_id, num_videos, first_episode, seed, temperature, frame_skip, candidates=None):
    """``num_videos`` rendered episodes of ``task_id`` (ids ``first_episode``, ...), one after another in
    ``env``: per episode, (its (T, H, W, 3) uint8 video, whether it reached the goal, its length)."""
    from utils.evaluation import run_episodes

    episodes = []
    for j in range(num_videos):
        recorder = Recorder(frame_skip, candidates)
        success, length = run_episodes(agent, [env], task_id, np.array([first_episode + j]), seed, temperature,
                                       recorder=recorder)
        episodes.append((recorder.videos()[0], bool(success[0]), int(length[0])))
    return episodes


# --- files --------------------------------------------------------------------------------------------


def write_video(path, frames, fps=FPS):
    """An H.264 MP4 of ``frames`` ((T, H, W, 3) uint8, H and W even), written atomically (imageio-ffmpeg)."""
    import imageio_ffmpeg

    frames = np.ascontiguousarray(frames, dtype=np.uint8)
    height, width = frames.shape[1:3]
    with atomic_output(path) as tmp, _child_processes():
        try:
            writer = imageio_ffmpeg.write_frames(tmp, (width, height), fps=fps, codec='libx264', macro_block_size=2,
                                                 output_params=['-f', 'mp4'], ffmpeg_log_level='error')
            writer.send(None)
            for frame in frames:
                writer.send(frame)
            writer.close()
        except (OSError, RuntimeError) as e:  # ffmpeg reports a full disk as a broken pipe or a RuntimeError
            raise write_failure(path, e if isinstance(e, OSError) else OSError(str(e)), frames.nbytes) from None
    return path


def write_gif(path, frames, fps=FPS):
    """An animated GIF of ``frames``, written atomically (imageio's Pillow plugin)."""
    import imageio.v3 as iio

    with atomic_output(path) as tmp:
        iio.imwrite(tmp, np.asarray(frames, np.uint8), extension='.gif', duration=1000 / fps, loop=0)
    return path


def read_video(path):
    """The frames of a video file: (T, H, W, 3) uint8 (imageio-ffmpeg)."""
    import imageio_ffmpeg

    with _child_processes():
        reader = imageio_ffmpeg.read_frames(path)
        width, height = next(reader)['size']
        return np.stack([np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader])


def video_paths(run_dir, step, task_id, num_videos):
    folder = os.path.join(run_dir, 'videos', f'step_{step}')
    return [os.path.join(folder, f'task{task_id}_{j}.mp4') for j in range(num_videos)]


# --- main.py --video_episodes ---------------------------------------------------------------------------


def videos_at_eval(num_videos, frame_skip, temperature, wandb=False):
    """The evaluation hook of ``main.py --video_episodes``: ``hook(agent, envs, run_dir, step)`` renders
    ``num_videos`` episodes of each evaluated task into ``run_dir/videos/step_<step>/`` and returns them as
    W&B media when ``wandb`` (else ``{}``). The run's seed, episode count and tasks come from its flags.json."""
    from envs.env_utils import make_env
    from utils.agent_maps import read_run, run_datasets

    cache = {}

    def hook(agent, envs, run_dir, step):
        if 'env' not in cache:  # an instance of its own: the scored episodes' environments stay untouched
            cache['env'] = make_env(envs[0].spec.id)
        if run_dir not in cache:  # what the run's record says does not change while it trains: read it once
            run_info = read_run(run_dir)
            cache[run_dir] = run_info['flags'], maze_candidates(run_datasets(run_info))
        f, candidates = cache[run_dir]
        tasks = range(1, (f.get('eval_tasks') or cache['env'].unwrapped.num_tasks) + 1)
        media = {}
        for task_id in tasks:
            episodes = record_task(agent, cache['env'], task_id, num_videos, f['eval_episodes'], f['seed'],
                                   temperature, frame_skip, candidates)
            for j, (path, (video, _, _)) in enumerate(zip(video_paths(run_dir, step, task_id, num_videos), episodes)):
                os.makedirs(os.path.dirname(path), exist_ok=True)
                write_video(path, video)
                if wandb:
                    import wandb as wb
                    media[f'evaluation/video_task{task_id}_{j}'] = wb.Video(video.transpose(0, 3, 1, 2), fps=FPS,
                                                                            format='mp4')
        return media

    return hook


def maze_candidates(datasets):
    """Subgoal-decoding states from a run's datasets (``utils.agent_maps.run_datasets``), or None without D_high."""
    return candidate_states(datasets['D_high']) if 'D_high' in datasets else None
