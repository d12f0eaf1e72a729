"""Shared fixtures, and the test process's own JAX settings.

The tests check behaviour (files, messages, losses against closed forms, equal results of two runs under
the same settings), not speed, and most of their time is XLA compiling small networks. So this process
compiles at XLA's cheapest optimisation level and keeps compiled programs in an on-disk cache that every
in-process main.py run shares (the end-to-end tier checks determinism and resumption at the default
level). Set before JAX starts: a ``JAX_COMPILATION_CACHE_DIR`` of your own is kept, and so is an
``XLA_FLAGS`` (the cheap level is added to it unless it names a level itself)."""

import os

import pytest

from tests.helpers import fast_subprocess_env, toy_rows, write_npz

for _key, _value in fast_subprocess_env(os.path.join(os.environ.get('TMPDIR', '/tmp'),
                                                     'dreamhiql-test-jax-cache')).items():
    os.environ.setdefault(_key, _value)
if 'optimization_level' not in os.environ['XLA_FLAGS']:
    os.environ['XLA_FLAGS'] = fast_subprocess_env('')['XLA_FLAGS']
# MuJoCo fixes its OpenGL backend when first imported: pick one that renders (EGL, else OSMesa) before any test
# imports it. Without one, the rendering tests skip, saying why (tests/test_videos.py).
if 'MUJOCO_GL' not in os.environ:
    from utils.videos import choose_gl_backend
    try:
        choose_gl_backend()
    except ValueError:
        pass


POINTMAZE = 'pointmaze-medium-navigate-v0'
POINTMAZE_NOISY = 'pointmaze-medium-navigate_noise30-v0'


def _generate(path, noise, seed):
    from data_gen.generate_locomaze import generate
    generate('pointmaze-medium-v0', 'navigate', noise, 10, 101, seed=seed, save_path=str(path), progress=False)


@pytest.fixture(scope='session')
def pointmaze_dir(tmp_path_factory):
    """A dataset dir with a tiny near-expert pointmaze-medium file only (10 episodes x 101 rows, noise 0.5):
    its maze's noisy dataset is missing, as for a user who made only D_high."""
    d = tmp_path_factory.mktemp('pointmaze')
    _generate(d / f'{POINTMAZE}.npz', 0.5, seed=0)
    return d


@pytest.fixture(scope='session')
def pointmaze_pair_dir(pointmaze_dir, tmp_path_factory):
    """The same near-expert file beside a tiny noisy one (10 x 101, noise 30): both datasets of the maze."""
    import shutil
    d = tmp_path_factory.mktemp('pointmaze_pair')
    for name in os.listdir(pointmaze_dir):
        shutil.copy(pointmaze_dir / name, d / name)
    _generate(d / f'{POINTMAZE_NOISY}.npz', 30.0, seed=1)
    return d


@pytest.fixture
def toy_file(tmp_path):
    """Two episodes of 5 stored rows (the worked example of OGBench's loader)."""
    return write_npz(tmp_path / 'toy-maze-navigate-v0.npz', toy_rows([5, 5]))


# The files that compile the most, first. With `-n 2` each worker takes whole files in collection order
# (pytest.ini: --dist loadfile --no-loadscope-reorder), so the long files start early and the two workers end
# together instead of one waiting for the other's last long file.
SLOW_FILES_FIRST = ('test_dream_hiql.py', 'test_main.py', 'test_reliability.py', 'test_baselines.py', 'test_hiql.py')


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(SLOW_FILES_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: each file keeps its own order
