"""Top-down maze pictures: a grid of positions over the free cells, colour maps on it, episode paths.

Pure numpy and matplotlib (``matplotlib.figure.Figure``, rendered by Agg; pyplot's global state is
never touched). Nothing here knows about agents or environments: ``tools/plot_maps.py`` evaluates
a checkpoint on the grid and calls these functions.

Coordinates are OGBench's locomaze ones. Cell (i, j) of ``maze_map`` (1 = wall, 0 = free) has its
centre at x = j * unit - offset_x, y = i * unit - offset_y (unit 4, offsets 4: x = 4j - 4,
y = 4i - 4) and spans unit / 2 to each side; a position maps back to its cell with
i = floor((y + offset_y + unit / 2) / unit), j likewise from x (``envs.maze_utils.MazeOracle``).

The grid puts ``per_cell`` x ``per_cell`` points into every free cell, at the centres of the
sub-squares of side unit / per_cell, so no point lies on a cell border. A map is an image of
shape (rows * per_cell, cols * per_cell): pixel (r, c) is the sub-square whose centre is
x = x_min + (c + 0.5) * unit / per_cell, y = y_min + (r + 0.5) * unit / per_cell, drawn with
``origin='lower'`` (y grows upwards); pixels in walls are NaN and walls are drawn over them.
"""

import dataclasses

import matplotlib
import matplotlib.colors as mcolors
import matplotlib.lines as mlines
import numpy as np
from matplotlib.figure import Figure

WALL_COLOUR = '#3b3b3b'
GOAL_STYLE = dict(marker='*', s=260, c='gold', edgecolors='black', linewidths=1.0, zorder=6)
START_STYLE = dict(marker='o', s=70, c='white', edgecolors='black', linewidths=1.0, zorder=6)


@dataclasses.dataclass(frozen=True, eq=False)
class MazeGeometry:
    """A maze map and the placement of its cells in x-y (OGBench's ``maze_unit``, ``offset_x|y``)."""

    maze_map: np.ndarray
    unit: float = 4.0
    offset_x: float = 4.0
    offset_y: float = 4.0

    @classmethod
    def from_env(cls, env):
        u = env.unwrapped
        return cls(np.asarray(u.maze_map), float(u._maze_unit), float(u._offset_x), float(u._offset_y))

    @property
    def shape(self):
        return self.maze_map.shape

    @property
    def extent(self):
        """(x_min, x_max, y_min, y_max) of the whole map, outer walls included (imshow's ``extent``)."""
        rows, cols = self.shape
        half = self.unit / 2
        return (-self.offset_x - half, (cols - 1) * self.unit - self.offset_x + half,
                -self.offset_y - half, (rows - 1) * self.unit - self.offset_y + half)

    def ij_to_xy(self, ij):
        ij = np.asarray(ij, dtype=np.float64)
        return np.stack([ij[..., 1] * self.unit - self.offset_x, ij[..., 0] * self.unit - self.offset_y], axis=-1)

    def xy_to_ij(self, xy):
        """Cells (i, j) of positions ``xy`` (..., 2), as integer arrays (..., 2)."""
        xy = np.asarray(xy, dtype=np.float64)
        i = np.floor((xy[..., 1] + self.offset_y + self.unit / 2) / self.unit)
        j = np.floor((xy[..., 0] + self.offset_x + self.unit / 2) / self.unit)
        return np.stack([i, j], axis=-1).astype(np.int64)

    def free_cells(self):
        return np.argwhere(self.maze_map == 0)


@dataclasses.dataclass(frozen=True, eq=False)
class MazeGrid:
    """Grid points over the free cells: ``xy`` (N, 2), their ``cells`` (N, 2) and image ``pixels`` (N, 2) (row, col)."""

    geometry: MazeGeometry
    per_cell: int
    xy: np.ndarray
    cells: np.ndarray
    pixels: np.ndarray

    @property
    def image_shape(self):
        rows, cols = self.geometry.shape
        return rows * self.per_cell, cols * self.per_cell

    @property
    def pixel_size(self):
        return self.geometry.unit / self.per_cell

    def image(self, values):
        """Per-point ``values`` (N,) as a map image (NaN outside the free cells)."""
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        if len(values) != len(self.xy):
            raise ValueError(f'Expected {len(self.xy)} values (one per grid point), got {len(values)}.')
        out = np.full(self.image_shape, np.nan)
        out[self.pixels[:, 0], self.pixels[:, 1]] = values
        return out

    def pixel_xy(self, rows, cols):
        """Centres of image pixels (inverse of ``pixels``)."""
        x_min, _, y_min, _ = self.geometry.extent
        return np.stack([x_min + (np.asarray(cols) + 0.5) * self.pixel_size,
                         y_min + (np.asarray(rows) + 0.5) * self.pixel_size], axis=-1)

    def density(self, xy):
        """Share of the positions ``xy`` (M, 2) that fall in each pixel (a map image; NaN in walls).

        Shares are of all M positions, so a map sums to 1 minus the share that lies in wall pixels
        (bodies graze walls; such positions are not drawn).
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x_min, _, y_min, _ = self.geometry.extent
        cols = np.floor((xy[:, 0] - x_min) / self.pixel_size).astype(np.int64)
        rows = np.floor((xy[:, 1] - y_min) / self.pixel_size).astype(np.int64)
        h, w = self.image_shape
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        counts = np.zeros(self.image_shape)
        np.add.at(counts, (rows[inside], cols[inside]), 1.0)
        out = np.full(self.image_shape, np.nan)
        free = ~np.isnan(self.image(np.zeros(len(self.xy))))
        out[free] = counts[free] / max(len(xy), 1)
        return out


def maze_grid(geometry, per_cell=8):
    """``per_cell`` x ``per_cell`` points per free cell, at sub-square centres (module docstring)."""
    if per_cell < 1:
        raise ValueError(f'--grid_per_cell must be >= 1 (got {per_cell}).')
    offsets = (np.arange(per_cell) + 0.5) / per_cell * geometry.unit - geometry.unit / 2
    sub_r, sub_c = np.meshgrid(np.arange(per_cell), np.arange(per_cell), indexing='ij')
    sub_r, sub_c = sub_r.reshape(-1), sub_c.reshape(-1)
    cells = np.repeat(geometry.free_cells(), per_cell * per_cell, axis=0)
    subs = np.tile(np.stack([sub_r, sub_c], axis=-1), (len(geometry.free_cells()), 1))
    centres = geometry.ij_to_xy(cells)
    xy = centres + np.stack([offsets[subs[:, 1]], offsets[subs[:, 0]]], axis=-1)
    pixels = cells * per_cell + subs
    return MazeGrid(geometry, per_cell, xy.astype(np.float32), cells, pixels)


# --- drawing -----------------------------------------------------------------------------------


def draw_walls(ax, geometry):
    """Walls as opaque squares over whatever is drawn below; the axes get the map's extent, aspect 1."""
    rgba = np.zeros((*geometry.shape, 4))
    rgba[geometry.maze_map == 1] = mcolors.to_rgba(WALL_COLOUR)
    ax.imshow(rgba, origin='lower', extent=geometry.extent, interpolation='nearest', zorder=3)
    x_min, x_max, y_min, y_max = geometry.extent
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(y_min, y_max)
    ax.set_aspect('equal')
    ax.set_xlabel('x')
    ax.set_ylabel('y')


def mark_points(ax, goal_xy=None, start_xy=None):
    if start_xy is not None:
        ax.scatter([start_xy[0]], [start_xy[1]], **START_STYLE)
    if goal_xy is not None:
        ax.scatter([goal_xy[0]], [goal_xy[1]], **GOAL_STYLE)


def shared_norm(images, log=False):
    """One colour scale for images that are compared: min..max over all of them (log: positive values only)."""
    finite = np.concatenate([im[np.isfinite(im)].reshape(-1) for im in images])
    if log:
        positive = finite[finite > 0]
        if len(positive) == 0:
            return mcolors.LogNorm(1e-6, 1.0)
        return mcolors.LogNorm(positive.min(), positive.max())
    if len(finite) == 0:
        return mcolors.Normalize(0.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    return mcolors.Normalize(lo, hi if hi > lo else lo + 1e-6)


def plot_map_groups(geometry, groups, title, goal_xy=None, start_xy=None, panel_size=4.0):
    """One figure, one row of map panels; each group of panels shares one colour scale and one colour bar.

    ``groups``: a list of dicts with ``panels`` (a list of (panel title, image)), ``norm`` (a
    matplotlib Normalize; None = ``shared_norm`` of the group's images), ``cmap`` and ``label`` (the
    colour bar's label). Zero values on a log scale are drawn in the colour map's "under" colour.
    Returns the Figure; ``fig.axes`` holds the panels in order, then the colour bars.
    """
    n = sum(len(g['panels']) for g in groups)
    fig = Figure(figsize=(panel_size * n + 1.2 * len(groups), panel_size + 0.9), layout='constrained')
    axes = fig.subplots(1, n, squeeze=False)[0]
    k = 0
    for group in groups:
        images = [im for _, im in group['panels']]
        norm = group.get('norm') or shared_norm(images, log=group.get('log', False))
        cmap = matplotlib.colormaps[group.get('cmap', 'viridis')].with_extremes(bad=(0, 0, 0, 0))
        if isinstance(norm, mcolors.LogNorm):
            cmap = cmap.with_extremes(under='#f2f2f2')
        group_axes = []
        for panel_title, image in group['panels']:
            ax = axes[k]
            k += 1
            shown = image.copy()
            if isinstance(norm, mcolors.LogNorm):
                shown[shown <= 0] = norm.vmin * 0.5  # empty free pixels: "under" colour, not a wall
            mappable = ax.imshow(shown, origin='lower', extent=geometry.extent, cmap=cmap, norm=norm,
                                 interpolation='nearest', zorder=1)
            draw_walls(ax, geometry)
            mark_points(ax, goal_xy, start_xy)
            ax.set_title(panel_title, fontsize=10)
            group_axes.append(ax)
        bar = fig.colorbar(mappable, ax=group_axes, shrink=0.85, extend=group.get('extend', 'neither'))
        bar.set_label(group.get('label', ''))
    fig.suptitle(title, fontsize=11)
    return fig


def plot_paths(geometry, episodes, title, goal_xy=None, panel_size=5.0):
    """Episodes' x-y paths over the maze: one line per episode (green: reached the goal, red: did not).

    ``episodes``: a list of dicts with ``xy`` ((T, 2) positions, the first is the start) and
    ``success``. Starts are white circles, ends are green ticks or red crosses, the goal a gold
    star. Only the paths are line artists (markers are scatter collections), so
    ``len(ax.lines) == len(episodes)``.
    """
    fig = Figure(figsize=(panel_size + 0.6, panel_size + 0.7), layout='constrained')
    ax = fig.subplots()
    ax.set_facecolor('white')
    for ep in episodes:
        xy = np.asarray(ep['xy'])
        colour = 'tab:green' if ep['success'] else 'tab:red'
        ax.plot(xy[:, 0], xy[:, 1], color=colour, alpha=0.6, linewidth=1.2, zorder=4)
    if episodes:
        starts = np.array([np.asarray(ep['xy'])[0] for ep in episodes])
        ends = np.array([np.asarray(ep['xy'])[-1] for ep in episodes])
        ok = np.array([bool(ep['success']) for ep in episodes])
        ax.scatter(starts[:, 0], starts[:, 1], **{**START_STYLE, 's': 30})
        if ok.any():
            ax.scatter(ends[ok, 0], ends[ok, 1], marker='P', s=45, c='tab:green', edgecolors='black', linewidths=0.6,
                       zorder=5)
        if (~ok).any():
            ax.scatter(ends[~ok, 0], ends[~ok, 1], marker='X', s=45, c='tab:red', edgecolors='black', linewidths=0.6,
                       zorder=5)
    mark_points(ax, goal_xy)
    draw_walls(ax, geometry)
    handles = [mlines.Line2D([], [], color='tab:green', marker='P', markeredgecolor='black', label='reached the goal'),
               mlines.Line2D([], [], color='tab:red', marker='X', markeredgecolor='black', label='did not'),
               mlines.Line2D([], [], marker='o', linestyle='', markerfacecolor='white', markeredgecolor='black',
                             label='start'),
               mlines.Line2D([], [], marker='*', linestyle='', markersize=13, markerfacecolor='gold',
                             markeredgecolor='black', label='goal')]
    ax.legend(handles=handles, loc='upper left', bbox_to_anchor=(0.0, -0.08), ncol=4, fontsize=8, frameon=False)
    ax.set_title(title, fontsize=10)
    return fig
