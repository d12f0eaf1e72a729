"""Maze maps (utils/maze_plots.py, tools/plot_maps.py): grid geometry, hand-built maps, paths, end to end."""

import os
import subprocess
import sys

import matplotlib.image as mimage
import numpy as np
import pytest

from envs.env_utils import env_name_from_dataset, make_env
from tests.helpers import StraightAtGoal, fast_subprocess_env, run_main, saved_figures
from tools.plot_maps import grid_observations
from utils.agent_maps import make_maps, read_run
from utils.datasets import load_dataset, take_episodes
from utils.evaluation import evaluate
from utils.maze_plots import MazeGeometry, maze_grid, plot_map_groups, plot_paths

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATASET = 'pointmaze-medium-navigate-v0'


@pytest.fixture(scope='module')
def medium():
    return MazeGeometry.from_env(make_env('pointmaze-medium-v0'))


def cell_of(xy):
    """OGBench's xy_to_ij for the medium maze (unit 4, offsets 4), written out independently."""
    return int((xy[1] + 4 + 2) // 4), int((xy[0] + 4 + 2) // 4)


@pytest.mark.parametrize('per_cell', [1, 3, 8])
def test_grid_covers_exactly_the_free_cells(medium, per_cell):
    grid = maze_grid(medium, per_cell)
    free = {(int(i), int(j)) for i, j in zip(*np.nonzero(medium.maze_map == 0))}
    assert len(free) == 26  # pointmaze-medium
    cells = [cell_of(p) for p in grid.xy]
    assert set(cells) == free  # every point in a free cell, every free cell reached
    assert all(cells.count(c) == per_cell ** 2 for c in free)  # ... with all its points
    assert [tuple(c) for c in grid.cells] == cells
    np.testing.assert_array_equal(medium.xy_to_ij(grid.xy), grid.cells)
    assert len({tuple(p) for p in grid.xy}) == len(grid.xy)  # distinct points
    centres = np.array([[4 * j - 4, 4 * i - 4] for i, j in cells])
    offsets = np.abs(grid.xy - centres)
    assert offsets.max() < 2 and offsets.max() == pytest.approx(2 - 2 / per_cell)  # inside, never on a border
    if per_cell == 1:
        np.testing.assert_allclose(grid.xy, centres)
    # The image places each point at its own pixel, and walls stay empty.
    image = grid.image(np.ones(len(grid.xy)))
    assert np.nansum(image) == len(grid.xy) and image.shape == (8 * per_cell, 8 * per_cell)
    np.testing.assert_allclose(grid.pixel_xy(grid.pixels[:, 0], grid.pixels[:, 1]), grid.xy, atol=1e-5)


def test_hand_built_value_map_has_its_extremes_where_they_must_be(medium):
    grid = maze_grid(medium, 5)  # odd: the goal cell's centre is a grid point
    goal = np.array([20.0, 20.0])  # centre of cell (6, 6), task 1's goal cell
    values = -np.linalg.norm(grid.xy - goal, axis=1)
    fig = plot_map_groups(medium, [dict(panels=[('V', grid.image(values))])], 'test', goal_xy=goal)
    shown = np.ma.filled(fig.axes[0].images[0].get_array().astype(float), np.nan)
    r, c = np.unravel_index(np.nanargmax(shown), shown.shape)
    np.testing.assert_allclose(grid.pixel_xy(r, c), goal, atol=1e-5)
    r, c = np.unravel_index(np.nanargmin(shown), shown.shape)
    far = grid.pixel_xy(r, c)
    assert cell_of(far) == (1, 1)  # the free cell farthest from (6, 6): task 1's start
    np.testing.assert_allclose(far, [-1.6, -1.6], atol=1e-5)  # its corner away from the goal
    assert np.isnan(shown[medium.maze_map.repeat(5, 0).repeat(5, 1) == 1]).all()  # nothing drawn in walls
    walls = fig.axes[0].images[1]  # drawn over the map, same extent, row i = cell row i (origin 'lower')
    assert walls.get_extent() == fig.axes[0].images[0].get_extent() and walls.origin == 'lower'
    np.testing.assert_array_equal(walls.get_array()[..., 3] > 0, medium.maze_map == 1)


def test_compared_maps_share_one_colour_scale(medium):
    grid = maze_grid(medium, 2)
    v = grid.xy[:, 0]
    panels = [('a', grid.image(v)), ('b', grid.image(2 * v)), ('c', grid.image(v - 30))]
    fig = plot_map_groups(medium, [dict(panels=panels)], 'test')
    norms = {(ax.images[0].norm.vmin, ax.images[0].norm.vmax) for ax in fig.axes[:3]}
    assert norms == {(float((v - 30).min()), float((2 * v).max()))}
    assert len(fig.axes) == 4  # three panels and one colour bar


def test_density_counts_positions_per_square(medium):
    grid = maze_grid(medium, 2)  # squares of 2 x 2
    xy = np.array([[0.5, 0.5], [0.9, 1.9], [0.1, 0.2], [-1.5, -1.5], [8.0, 0.0]])  # the last one is in a wall
    density = grid.density(xy)
    r, c = np.nonzero(np.nan_to_num(density) > 0)
    assert sorted(zip(r.tolist(), c.tolist())) == [(2, 2), (3, 3)]
    assert density[3, 3] == pytest.approx(3 / 5) and density[2, 2] == pytest.approx(1 / 5)
    assert np.isnan(density[3, 7])  # the wall square of (8, 0): cell (1, 3)


def test_paths_draw_every_episode(medium):
    episodes = [dict(xy=np.array([[0.0, 0.0], [2.0, 0.5], [4.0, 4.0]]), success=True),
                dict(xy=np.array([[0.5, 0.0], [1.0, 3.0]]), success=False),
                dict(xy=np.array([[0.0, 0.5], [0.2, 0.6], [0.4, 0.7], [3.0, 1.0]]), success=False)]
    ax = plot_paths(medium, episodes, 'test', goal_xy=(20, 20)).axes[0]
    assert len(ax.lines) == 3
    for line, ep in zip(ax.lines, episodes):
        np.testing.assert_allclose(np.stack(line.get_data(), axis=1), ep['xy'])
    assert [line.get_color() for line in ax.lines] == ['tab:green', 'tab:red', 'tab:red']
    assert len(plot_paths(medium, [], 'empty').axes[0].lines) == 0


def test_locomotion_grid_states_take_the_rest_from_the_nearest_dataset_state():
    states = np.zeros((3, 29), np.float32)
    states[:, :2] = [[0, 0], [10, 0], [0, 10]]
    states[:, 2:] = np.arange(3)[:, None] + 1  # state k carries k + 1 in every other entry
    obs = grid_observations(np.array([[1.0, 1.0], [9.0, 1.0], [0.5, 8.0]]), 29, states)
    np.testing.assert_allclose(obs[:, :2], [[1, 1], [9, 1], [0.5, 8]])
    np.testing.assert_allclose(obs[:, 2:], np.array([1, 2, 3])[:, None] * np.ones((3, 27)))
    assert grid_observations(np.ones((4, 2)), 2).shape == (4, 2)  # PointMaze: the position is the observation


def test_evaluation_records_paths_only_when_asked_and_the_same_in_lockstep():
    envs = [make_env('pointmaze-medium-v0') for _ in range(3)]
    plain = evaluate(StraightAtGoal(), envs, 1, num_episodes=4, seed=1)
    batched, sequential = [], []
    assert evaluate(StraightAtGoal(), envs, 1, num_episodes=4, seed=1, trajectories=batched) == plain  # waves 3 + 1
    evaluate(StraightAtGoal(), envs[:1], 1, num_episodes=4, seed=1, trajectories=sequential)
    assert [ep['episode'] for ep in batched] == [0, 1, 2, 3]
    assert np.mean([ep['length'] for ep in batched]) == plain['episode_length']
    assert np.mean([ep['success'] for ep in batched]) == plain['success'] > 0
    for a, b in zip(batched, sequential):
        assert a['observations'].shape == (a['length'] + 1, 2) and a['observations'].dtype == np.float32
        np.testing.assert_array_equal(a['observations'], b['observations'])
        np.testing.assert_array_equal(a['goal'], b['goal'])
        if a['success']:
            assert np.linalg.norm(a['observations'][-1] - a['goal']) <= 1.0  # ends at the goal (point tolerance 1)


# --- end to end: main.py --preset=tiny (in this process), then main.py --plot_maps and tools/plot_maps.py ------
# tools/plot_maps.py runs as a subprocess (tests.helpers.fast_subprocess_env) in the e2e tier.


@pytest.fixture(scope='module')
def tiny_data(pointmaze_pair_dir, tmp_path_factory):
    """Both tiny pointmaze-medium datasets (tests/conftest.py) and a subprocess environment."""
    return str(pointmaze_pair_dir), fast_subprocess_env(tmp_path_factory.mktemp('jax_cache'))


def run(args, env):
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    if proc.returncode != 0:
        raise AssertionError(f'{args[0]} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}')
    return proc


@pytest.fixture(scope='module')
def tiny_runs(tiny_data, tmp_path_factory):
    """Two-update runs (evaluations after updates 1 and 2, one episode of task 1): HIQL with --plot_maps, DreamHIQL."""
    data_dir, env = tiny_data
    save_dir = tmp_path_factory.mktemp('exp')
    common = ['--train_steps=2', '--log_interval=2', '--eval_interval=2', '--save_interval=2',
              f'--dataset_dir={data_dir}', f'--save_dir={save_dir}']
    run_main(*common, '--run_name=hiql', '--plot_maps', check=True)
    run_main(*common, '--run_name=dream', '--agent=agents/dream_hiql.py',
             '--suboptimal_dataset_name=pointmaze-medium-navigate_noise30-v0', '--suboptimal_transitions=300', check=True)
    return save_dir / 'Debug' / 'hiql', save_dir / 'Debug' / 'dream', env


def drawn_maps(run_dir, step, task_id, grid_per_cell, out_dir, prefix):
    """make_maps of ``run_dir``'s params_<step> in this process: (agent, run_info, env, {file name: Figure})."""
    from tools.plot_maps import load_agent
    run_info = read_run(str(run_dir))
    env = make_env(env_name_from_dataset(run_info['flags']['env_name']))
    agent, step = load_agent(str(run_dir), run_info, env, step)
    with saved_figures() as figures:
        make_maps(agent, [env], run_info, step, task_id, str(out_dir), prefix, grid_per_cell)
    return agent, run_info, env, figures


def shown(ax):
    return np.ma.filled(ax.images[0].get_array().astype(float), np.nan)


def check_map_figures(figures, name, agent, run_info, env, task_id, grid_per_cell):
    """The pictures ``<name>_{value, density or novelty, paths}.png`` show this agent and this run's data: V (and
    V_explore, V_mix, R) at the grid points towards the task's goal, the datasets' visit densities and the
    evaluation episodes' paths, each worked out here from the agent, the dataset files and a re-run evaluation."""
    run_flags, data = run_info['flags'], run_info['data']
    grid = maze_grid(MazeGeometry.from_env(env), grid_per_cell)
    episodes = []
    evaluate(agent, [env], task_id, run_flags['eval_episodes'], seed=run_flags['seed'],
             temperature=run_flags['eval_temperature'], eval_gaussian=run_flags['eval_gaussian'], trajectories=episodes)
    obs = grid.xy.astype(np.float32)  # PointMaze: the position is the observation
    goals = np.broadcast_to(np.asarray(episodes[0]['goal'], np.float32), obs.shape)
    exploit = np.asarray(agent.mean_value(obs, goals))
    close = dict(rtol=1e-4, atol=1e-5)
    value_axes = figures[f'{name}_value.png'].axes
    d_high = load_dataset(data['train_path'])['observations'][:, :2]
    if hasattr(agent, 'novelty'):
        r, explore = np.asarray(agent.novelty(obs)), np.asarray(agent.mean_value(obs, goals, prefix='explore_'))
        for ax, values in zip(value_axes[:3], (exploit, explore, (1 - r) * exploit + r * explore)):
            np.testing.assert_allclose(shown(ax), grid.image(values), **close)
        novelty_axes = figures[f'{name}_novelty.png'].axes
        np.testing.assert_allclose(shown(novelty_axes[0]), grid.image(r), **close)
        d_low, _ = take_episodes(load_dataset(data['suboptimal_path']), data['suboptimal_requested_transitions'],
                                 run_flags['suboptimal_seed'])
        density_axes = novelty_axes[1:3]
        densities = [grid.density(d_high), grid.density(d_low['observations'][:, :2])]
    else:
        np.testing.assert_allclose(shown(value_axes[0]), grid.image(exploit), **close)
        density_axes, densities = figures[f'{name}_density.png'].axes[:1], [grid.density(d_high)]
    for ax, density in zip(density_axes, densities):
        visited = np.nan_to_num(density) > 0  # an unvisited free pixel is drawn in the "under" colour
        np.testing.assert_allclose(shown(ax)[visited], density[visited], rtol=1e-6)
        assert (shown(ax)[~visited & np.isfinite(density)] < ax.images[0].norm.vmin).all()
    lines = figures[f'{name}_paths.png'].axes[0].lines
    assert len(lines) == len(episodes) == run_flags['eval_episodes']
    for line, ep in zip(lines, episodes):
        np.testing.assert_allclose(np.stack(line.get_data(), axis=1), ep['observations'][:, :2])
        assert line.get_color() == ('tab:green' if ep['success'] > 0 else 'tab:red')


def same_pixels(a, b):
    np.testing.assert_array_equal(mimage.imread(str(a)), mimage.imread(str(b)))


@pytest.mark.e2e  # two main.py runs with maps: the pictures' data is checked by hand-built maps above
def test_main_plot_maps_writes_task1_maps_at_each_evaluation(tiny_runs, tmp_path):
    hiql, dream, _ = tiny_runs
    pngs = sorted(f for f in os.listdir(hiql) if f.endswith('.png'))
    assert pngs == sorted(f'maps_step{s}_task1_{p}.png' for s in (1, 2) for p in ('value', 'density', 'paths'))
    assert not any(f.endswith('.png') for f in os.listdir(dream))  # without --plot_maps: no pictures
    # step 2's pictures are those of the step 2 checkpoint drawn here, whose data is checked
    agent, run_info, env, figures = drawn_maps(hiql, 2, 1, 8, tmp_path, 'maps')
    check_map_figures(figures, 'maps_step2_task1', agent, run_info, env, 1, 8)
    for picture in ('value', 'density', 'paths'):
        same_pixels(hiql / f'maps_step2_task1_{picture}.png', tmp_path / f'maps_step2_task1_{picture}.png')


@pytest.mark.e2e
def test_plot_tool_draws_hiql_and_dream_hiql_runs(tiny_runs, tmp_path):
    hiql, dream, env = tiny_runs
    widths = {}
    for run_dir, maps in ((hiql, 'density'), (dream, 'novelty')):
        proc = run([os.path.join(ROOT, 'tools', 'plot_maps.py'), f'--run_dir={run_dir}', f'--out_dir={tmp_path}',
                    '--task_id=2', '--grid_per_cell=4'], env)
        expected = [str(tmp_path / f'{run_dir.name}_step2_task2_{p}.png') for p in ('value', maps, 'paths')]
        assert proc.stdout.split() == expected and all(os.path.exists(p) for p in expected)
        widths[run_dir.name] = mimage.imread(expected[0]).shape[1]
        # the tool's pictures are those drawn here from the same checkpoint, whose data is checked
        here = tmp_path / 'here'
        agent, run_info, map_env, figures = drawn_maps(run_dir, None, 2, 4, here, run_dir.name)
        check_map_figures(figures, f'{run_dir.name}_step2_task2', agent, run_info, map_env, 2, 4)
        for path in expected:
            same_pixels(path, here / os.path.basename(path))
    # DreamHIQL's value picture holds three panels (V_exploit, V_explore, V_mix), HIQL's one.
    assert widths['dream'] > 2.5 * widths['hiql']
    assert len([f for f in os.listdir(tmp_path) if f.endswith('.png')]) == 6
