"""PointMaze collection: OGBench's loader reads our files, seeding, oracle parity, maze cell counts."""

import os

import numpy as np
import ogbench
import pytest

from data_gen.generate_locomaze import generate
from envs.env_utils import make_env
from envs.maze_utils import MazeOracle, free_cells, vertex_cells


@pytest.fixture(scope='module')
def generated(tmp_path_factory):
    path = str(tmp_path_factory.mktemp('data') / 'pointmaze-medium-navigate-v0.npz')
    summary = generate('pointmaze-medium-v0', 'navigate', 0.5, 10, 51, seed=3, save_path=path, progress=False)
    return path, summary


def test_file_loads_with_ogbench_loader(generated):
    path, summary = generated
    train = ogbench.load_dataset(path)
    assert train['observations'].shape == (10 * 50, 2) and train['next_observations'].shape == (500, 2)
    assert train['actions'].shape == (500, 2) and train['terminals'].shape == (500,)
    assert train['terminals'].sum() == 10
    compact = ogbench.load_dataset(path, compact_dataset=True, add_info=True)
    assert set(compact) >= {'observations', 'actions', 'terminals', 'valids', 'qpos', 'qvel'}
    assert compact['observations'].shape == (510, 2) and compact['qpos'].shape == (510, 2)
    np.testing.assert_allclose(compact['observations'], compact['qpos'])  # point: observation == qpos
    assert np.all(np.abs(compact['actions']) <= 1)
    val = ogbench.load_dataset(path.replace('.npz', '-val.npz'))
    assert val['observations'].shape == (1 * 50, 2)
    assert summary['transitions'] == 500 and summary['episodes'] == 10


def test_same_seed_same_file_other_seed_other_file(generated, tmp_path):
    path, _ = generated
    again = str(tmp_path / 'again.npz')
    other = str(tmp_path / 'other.npz')
    generate('pointmaze-medium-v0', 'navigate', 0.5, 10, 51, seed=3, save_path=again, progress=False)
    generate('pointmaze-medium-v0', 'navigate', 0.5, 10, 51, seed=4, save_path=other, progress=False)
    a, b, c = np.load(path), np.load(again), np.load(other)
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert not np.array_equal(a['observations'], c['observations'])


def test_consecutive_rows_follow_the_dynamics(generated):
    path, _ = generated
    d = np.load(path)
    obs, act, term = d['observations'], d['actions'], d['terminals']
    step = obs[1:] - obs[:-1]
    inside = ~term[:-1]
    # Point moves 0.2 * action per step unless a wall stops it.
    free_moves = np.all(np.isclose(step[inside], 0.2 * act[:-1][inside], atol=1e-3), axis=1)
    assert free_moves.mean() > 0.8


@pytest.mark.parametrize('maze,free,vertices', [('medium', 26, 21), ('large', 46, 22), ('giant', 86, 46),
                                                  ('teleport', 45, 24)])
def test_maze_cell_counts(maze, free, vertices):
    maze_map = make_env(f'pointmaze-{maze}-v0').unwrapped.maze_map
    assert len(free_cells(maze_map)) == free and len(vertex_cells(maze_map)) == vertices


def test_oracle_matches_ogbench_oracle():
    env = make_env('pointmaze-large-v0')
    u = env.unwrapped
    oracle = MazeOracle.from_env(env)
    rng = np.random.default_rng(0)
    cells = free_cells(u.maze_map)
    for _ in range(200):
        start = np.array(oracle.ij_to_xy(cells[rng.integers(len(cells))])) + rng.uniform(-1.9, 1.9, 2)
        goal = np.array(oracle.ij_to_xy(cells[rng.integers(len(cells))])) + rng.uniform(-1.9, 1.9, 2)
        np.testing.assert_allclose(oracle.subgoal_xy(start, goal), u.get_oracle_subgoal(start, goal)[0])


def test_noisy_collection_is_close_to_a_random_walk(tmp_path):
    path = str(tmp_path / 'noisy.npz')
    generate('pointmaze-medium-v0', 'navigate', 30.0, 4, 101, seed=0, save_path=path, progress=False)
    act = np.load(path)['actions']
    assert np.mean(np.abs(act) > 0.99) > 0.95  # noise 30: almost every component clipped to +-1


def test_killed_collection_resumes_to_the_same_file(tmp_path, monkeypatch):
    import data_gen.generate_locomaze as gl
    args = ('pointmaze-teleport-v0', 'navigate', 0.5, 12, 41)
    reference = str(tmp_path / 'ref.npz')
    generate(*args, seed=2, save_path=reference, progress=False, checkpoint_every=5)
    path = str(tmp_path / 'killed.npz')
    real = gl.collect_episode
    calls = {'n': 0}

    def dies_at_episode_8(*a, **k):
        calls['n'] += 1
        if calls['n'] == 8:
            raise KeyboardInterrupt  # a kill in the middle of episode 8
        return real(*a, **k)

    monkeypatch.setattr(gl, 'collect_episode', dies_at_episode_8)
    with pytest.raises(KeyboardInterrupt):
        generate(*args, seed=2, save_path=path, progress=False, checkpoint_every=5)
    assert os.path.exists(path + '.partial.msgpack') and not os.path.exists(path)
    monkeypatch.setattr(gl, 'collect_episode', real)
    generate(*args, seed=2, save_path=path, progress=False, checkpoint_every=5)
    assert not os.path.exists(path + '.partial.msgpack')
    for suffix in ('.npz', '-val.npz'):
        a, b = np.load(reference.replace('.npz', suffix)), np.load(path.replace('.npz', suffix))
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    with pytest.raises(SystemExit, match='other settings'):
        monkeypatch.setattr(gl, 'collect_episode', dies_at_episode_8)
        calls['n'] = 0
        with pytest.raises(KeyboardInterrupt):
            generate(*args, seed=2, save_path=path, progress=False, checkpoint_every=5)
        generate(*args, seed=3, save_path=path, progress=False, checkpoint_every=5)
