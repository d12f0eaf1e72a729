"""Describe one or two maze dataset files: size, maze-cell coverage, and a per-cell visit map.

    python data_gen/report.py \
        --dataset_paths=~/.ogbench/data/antmaze-medium-navigate-v0.npz,~/.ogbench/data/antmaze-medium-navigate_noise2-v0.npz \
        --figure_path=antmaze-medium-cells.png

For each file it prints: stored rows, transitions (rows minus one per episode, OGBench's loader),
episodes and rows per episode; distinct maze cells visited per episode (mean / min / max); maze-cell
coverage (share of the maze's free cells visited at least once by the whole file); the share of rows
in the most visited 10 % of free cells (how concentrated the data is). Positions are ``qpos[:, :2]``
(``observations[:, :2]`` if a file has no ``qpos``), mapped to cells with the maze's own rule
(cell size 4, cell (1, 1) centred at the origin).

Goal success is not a property of the file: the generator does not store goals (OGBench's layout
has no goal key), so "did the episode reach its goal" cannot be recomputed from it. The generator
prints it when it writes the file ("episodes reaching a goal: ..%, goals reached per episode: ..").

The figure shows per-cell visit counts (log colour scale, walls grey) for each file, and for two
files a third panel with the difference of the per-cell *shares* of rows (file 1 minus file 2),
like Fig. 2 (right) of the paper. The maze is taken from the dataset name (OGBench's rule: drop
the second-to-last token, ``antmaze-medium-navigate_noise2-v0`` -> ``antmaze-medium-v0``); the name
is the file name without ``.npz`` / ``-val.npz`` unless ``--dataset_names`` gives it.
"""

import os
import sys

if __package__ in (None, ''):  # allow `python data_gen/report.py` from the repo root
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np
from absl import flags

from envs.env_utils import env_name_from_dataset, make_env
from envs.maze_utils import free_cells
from utils import flag_defs as fd
from utils.validation import run_absl
from utils.files import save_figure

MAZE_UNIT, OFFSET = 4.0, 4.0  # OGBench's maze geometry (envs/maze_utils.MazeOracle reads the same from the env)


def dataset_name_of(path):
    name = os.path.basename(path)
    for suffix in ('-val.npz', '.npz'):
        if name.endswith(suffix):
            return name[:-len(suffix)]
    return name


def maze_map_for(dataset_name):
    """The 0/1 maze map (1 = wall) of the env a dataset name belongs to."""
    env = make_env(env_name_from_dataset(dataset_name))
    u = env.unwrapped
    maze_map = np.asarray(u.maze_map)
    geometry = (float(u._maze_unit), float(u._offset_x), float(u._offset_y))
    env.close()
    return maze_map, geometry


def xy_to_cells(xy, geometry=(MAZE_UNIT, OFFSET, OFFSET)):
    """Rows (i, from y) and columns (j, from x) of the cells holding the points ``xy`` (N, 2)."""
    unit, off_x, off_y = geometry
    i = np.floor((xy[:, 1] + off_y + 0.5 * unit) / unit).astype(np.int64)
    j = np.floor((xy[:, 0] + off_x + 0.5 * unit) / unit).astype(np.int64)
    return i, j


def summarize(path, dataset_name=None, maze=None):
    """Numbers for one file, plus its per-cell row counts (``counts``, the maze map's shape)."""
    path = os.path.expanduser(path)
    dataset_name = dataset_name or dataset_name_of(path)
    maze_map, geometry = maze if maze is not None else maze_map_for(dataset_name)
    with np.load(path) as f:
        xy = (f['qpos'] if 'qpos' in f.files else f['observations'])[:, :2].astype(np.float64)
        terminals = f['terminals'].astype(bool)
    i, j = xy_to_cells(xy, geometry)
    i = np.clip(i, 0, maze_map.shape[0] - 1)
    j = np.clip(j, 0, maze_map.shape[1] - 1)
    counts = np.zeros(maze_map.shape, np.int64)
    np.add.at(counts, (i, j), 1)

    ends = np.nonzero(terminals)[0]
    starts = np.concatenate([[0], ends[:-1] + 1])
    cell_ids = i * maze_map.shape[1] + j
    distinct = np.array([len(np.unique(cell_ids[s:e + 1])) for s, e in zip(starts, ends)])
    free = free_cells(maze_map)
    free_counts = np.array([counts[c] for c in free])
    top = max(1, int(np.ceil(0.1 * len(free))))
    return dict(
        dataset_name=dataset_name, path=path, rows=int(len(terminals)), episodes=int(len(ends)),
        transitions=int(len(terminals) - len(ends)),
        rows_per_episode=float(len(terminals) / max(len(ends), 1)),
        cells_per_episode_mean=float(distinct.mean()) if len(distinct) else 0.0,
        cells_per_episode_min=int(distinct.min()) if len(distinct) else 0,
        cells_per_episode_max=int(distinct.max()) if len(distinct) else 0,
        free_cells=len(free), visited_free_cells=int((free_counts > 0).sum()),
        coverage=float((free_counts > 0).mean()),
        top10pct_cell_share=float(np.sort(free_counts)[::-1][:top].sum() / max(free_counts.sum(), 1)),
        rows_in_walls=int(counts[maze_map == 1].sum()),
        counts=counts, maze_map=maze_map,
    )


def format_summary(s):
    return '\n'.join([
        f"{s['dataset_name']} ({s['path']})",
        f"  rows {s['rows']}, transitions {s['transitions']}, episodes {s['episodes']} "
        f"({s['rows_per_episode']:.0f} rows each)",
        f"  distinct cells per episode: mean {s['cells_per_episode_mean']:.2f}, min {s['cells_per_episode_min']}, "
        f"max {s['cells_per_episode_max']}",
        f"  coverage: {s['visited_free_cells']}/{s['free_cells']} free cells visited ({100 * s['coverage']:.1f}%); "
        f"most visited 10% of cells hold {100 * s['top10pct_cell_share']:.1f}% of the rows",
        '  goal success: not stored in the file (no goals in the layout); see the generator\'s summary line',
    ])


def plot(summaries, figure_path):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: E402
    from matplotlib.colors import LogNorm, TwoSlopeNorm

    n = len(summaries) + (1 if len(summaries) == 2 else 0)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.0), squeeze=False)
    axes = axes[0]
    maze_map = summaries[0]['maze_map']
    walls = np.ma.masked_where(maze_map == 0, maze_map)
    vmax = max(s['counts'].max() for s in summaries)

    def draw_walls(ax):
        ax.imshow(walls, origin='lower', cmap='Greys', vmin=0, vmax=1.6, interpolation='nearest')
        ax.set_xticks(range(maze_map.shape[1]))
        ax.set_yticks(range(maze_map.shape[0]))
        ax.tick_params(labelsize=6)
        ax.set_xlabel('column j (x)')
        ax.set_ylabel('row i (y)')

    for ax, s in zip(axes, summaries):
        counts = np.ma.masked_where((s['counts'] == 0) | (maze_map == 1), s['counts'])
        im = ax.imshow(counts, origin='lower', cmap='viridis', norm=LogNorm(1, max(vmax, 2)), interpolation='nearest')
        draw_walls(ax)
        ax.set_title(f"{s['dataset_name']}\ncoverage {100 * s['coverage']:.0f}%, "
                     f"{s['cells_per_episode_mean']:.1f} cells/episode", fontsize=8)
        fig.colorbar(im, ax=ax, fraction=0.046, label='rows per cell')
    if len(summaries) == 2:
        a, b = (s['counts'] / max(s['counts'].sum(), 1) for s in summaries)
        diff = np.ma.masked_where(maze_map == 1, a - b)
        lim = max(float(np.abs(diff).max()), 1e-9)
        ax = axes[2]
        im = ax.imshow(diff, origin='lower', cmap='RdBu_r', norm=TwoSlopeNorm(0.0, -lim, lim), interpolation='nearest')
        draw_walls(ax)
        ax.set_title('share of rows per cell:\nfile 1 minus file 2', fontsize=8)
        fig.colorbar(im, ax=ax, fraction=0.046, label='difference of shares')
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(figure_path)), exist_ok=True)
    save_figure(fig, figure_path, dpi=120)
    plt.close(fig)
    return figure_path


def report(paths, names=None, figure_path=None):
    """Summaries of one or two files (the second on the first one's maze) and, if asked, the figure."""
    if not 1 <= len(paths) <= 2:
        raise ValueError('report.py takes one or two dataset files.')
    names = list(names or []) + [None] * (len(paths) - len(names or []))
    first = summarize(paths[0], names[0])
    summaries = [first]
    if len(paths) == 2:
        second = summarize(paths[1], names[1])
        if second['maze_map'].shape != first['maze_map'].shape or np.any(second['maze_map'] != first['maze_map']):
            raise ValueError(f"{second['dataset_name']} is on another maze than {first['dataset_name']}; "
                             'compare files of the same maze.')
        summaries.append(second)
    if figure_path:
        plot(summaries, os.path.expanduser(figure_path))
    return summaries


FLAGS = flags.FLAGS
flags.DEFINE_list('dataset_paths', None, 'One or two .npz dataset files (comma-separated).')
fd.declare('dataset_paths', fd.Bounds('custom', words='one or two existing .npz files, comma-separated',
                                      test=lambda v: 1 <= len(v) <= 2 and all(os.path.isfile(os.path.expanduser(p))
                                                                              for p in v)))
flags.DEFINE_list('dataset_names', None, 'Their dataset names, if the file names are not <name>.npz.')
fd.text('figure_path', None, 'PNG of per-cell visits (default: <first file without .npz>_cells.png).', 'writable_file')


def main(_):
    figure = FLAGS.figure_path or os.path.expanduser(FLAGS.dataset_paths[0]).replace('.npz', '') + '_cells.png'
    try:
        summaries = report(FLAGS.dataset_paths, FLAGS.dataset_names, figure)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f'error: {e}') from None
    for s in summaries:
        print(format_summary(s))
    print(f'Figure: {figure}')


if __name__ == '__main__':
    run_absl(main)
