"""Maze geometry for data collection: free and vertex cells, a cached BFS oracle, numpy-RNG scoping.

The oracle reproduces OGBench's ``get_oracle_subgoal`` (BFS from the goal cell over free cells,
then the neighbour of the start cell with the smallest strictly smaller distance, ties broken in
the order up, left, down, right; the start cell's own centre if none is closer), but caches one
distance map per goal cell instead of running a BFS at every environment step.
"""

import collections
import contextlib

import numpy as np

NEIGHBOURS = ((-1, 0), (0, -1), (1, 0), (0, 1))  # up, left, down, right: OGBench's tie order


def free_cells(maze_map):
    return [(int(i), int(j)) for i, j in zip(*np.nonzero(maze_map == 0))]


def vertex_cells(maze_map):
    """Free cells that are not straight corridor cells (both neighbours open along one axis, walls along the other)."""
    out = []
    for i, j in free_cells(maze_map):
        up, down = maze_map[i - 1, j] == 0, maze_map[i + 1, j] == 0
        left, right = maze_map[i, j - 1] == 0, maze_map[i, j + 1] == 0
        corridor = (up and down and not left and not right) or (left and right and not up and not down)
        if not corridor:
            out.append((i, j))
    return out


def bfs_distances(maze_map, goal_ij):
    """Cell distances to ``goal_ij`` over free cells (4-neighbourhood); -1 where unreachable."""
    dist = -np.ones(maze_map.shape, dtype=np.int64)
    dist[goal_ij] = 0
    queue = collections.deque([tuple(goal_ij)])
    while queue:
        i, j = queue.popleft()
        for di, dj in NEIGHBOURS:
            ni, nj = i + di, j + dj
            if 0 <= ni < maze_map.shape[0] and 0 <= nj < maze_map.shape[1] and maze_map[ni, nj] == 0 \
                    and dist[ni, nj] == -1:
                dist[ni, nj] = dist[i, j] + 1
                queue.append((ni, nj))
    return dist


class MazeOracle:
    """OGBench's oracle subgoal with per-goal-cell caching. Coordinates follow the env's ij/xy maps."""

    def __init__(self, maze_map, maze_unit=4.0, offset_x=4.0, offset_y=4.0):
        self.maze_map = np.asarray(maze_map)
        self.maze_unit, self.offset_x, self.offset_y = maze_unit, offset_x, offset_y
        self._cache = {}

    @classmethod
    def from_env(cls, env):
        u = env.unwrapped
        return cls(u.maze_map, u._maze_unit, u._offset_x, u._offset_y)

    def xy_to_ij(self, xy):
        return (int((xy[1] + self.offset_y + 0.5 * self.maze_unit) / self.maze_unit),
                int((xy[0] + self.offset_x + 0.5 * self.maze_unit) / self.maze_unit))

    def ij_to_xy(self, ij):
        return np.array([ij[1] * self.maze_unit - self.offset_x, ij[0] * self.maze_unit - self.offset_y])

    def distances(self, goal_ij):
        if goal_ij not in self._cache:
            self._cache[goal_ij] = bfs_distances(self.maze_map, goal_ij)
        return self._cache[goal_ij]

    def subgoal_ij(self, start_ij, goal_ij):
        dist = self.distances(goal_ij)
        best = start_ij
        for di, dj in NEIGHBOURS:
            ni, nj = start_ij[0] + di, start_ij[1] + dj
            if 0 <= ni < self.maze_map.shape[0] and 0 <= nj < self.maze_map.shape[1] \
                    and self.maze_map[ni, nj] == 0 and dist[ni, nj] < dist[best]:
                best = (ni, nj)
        return best

    def subgoal_xy(self, start_xy, goal_xy):
        return self.ij_to_xy(self.subgoal_ij(self.xy_to_ij(start_xy), self.xy_to_ij(goal_xy)))

    def direction(self, start_xy, goal_xy):
        """Unit vector from the agent towards the oracle subgoal (+1e-6 in the norm, as OGBench)."""
        d = self.subgoal_xy(start_xy, goal_xy) - np.asarray(start_xy)
        return d / (np.linalg.norm(d) + 1e-6)


# --- numpy global RNG scoping ----------------------------------------------------------------
# OGBench's maze envs draw reset jitter and teleport exits from numpy's *global* RNG. We never rely
# on it for our own randomness; we only give each episode its own global-RNG state around env
# calls, so that data generation and evaluation are reproducible and independent of how episodes
# are interleaved (sequential or batched evaluation see the same noise).


class ScopedNumpyRNG:
    """A saved numpy global-RNG state that is swapped in only inside ``with rng.active():``."""

    def __init__(self, seed):
        saved = np.random.get_state()
        np.random.seed(seed % (2**32))
        self.state = np.random.get_state()
        np.random.set_state(saved)

    @contextlib.contextmanager
    def active(self):
        saved = np.random.get_state()
        np.random.set_state(self.state)
        try:
            yield
        finally:
            self.state = np.random.get_state()
            np.random.set_state(saved)
