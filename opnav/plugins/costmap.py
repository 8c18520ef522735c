"""A costmap of the robot's own sensing, and the shortest path over it: what a global planner plans on.

The ROS navigation stack's pattern (E. Marder-Eppstein et al., "The Office Marathon: robust
navigation in an indoor office environment", ICRA 2010): a global planner plans over a grid
built from the robot's sensing, unknown space taken as free, and the local planner follows
the plan. `SensedGrid` is that grid, in the world frame (x right, y up, metres):

- `mark` takes the sensed obstacle points of one reading (the robot frame, as
  `opnav.plugins.beams.sensed_points` gives them) to the world frame by the robot's pose and
  marks the square cell of `resolution` holding each; a cell once marked stays marked for
  the episode (`clear` forgets them all). Cells where no beam ended are not marked: free or
  unknown, both free to the planner;
- `plan` searches the marked cells inflated by `inflation` (the robot's radius plus a margin)
  with the oracle's own grid method (`opnav.maps.grid.shortest_path`: the occupancy inflated
  exactly for cell centres, the 8-connected A* of `opnav.geometry.paths.grid_shortest_path`,
  then shortened by line of sight), over the box of the marked cells, the robot and the goal
  widened by `pad` cells on every side (the method takes the box's edge as a wall, so the
  pad leaves room to go round whatever was seen at the edge). Where the inflated grid leaves
  no way (the robot or the goal within the inflation of what was seen, or walled in), it
  tries the robot's radius alone; None where that fails too.
"""

from __future__ import annotations

import math

import numpy as np

from opnav.core.errors import WorldError
from opnav.maps.grid import OccupancyGrid, shortest_path

Point = tuple[float, float]


class SensedGrid:
    """The cells the beams ended in, in the world frame, and the shortest path round them (the module doc)."""

    def __init__(self, resolution: float, inflation: float, radius: float) -> None:
        self.resolution, self.inflation, self.radius = resolution, inflation, radius
        self.pad = math.ceil(2.0 * inflation / resolution) + 2
        self.cells: set[tuple[int, int]] = set()

    def clear(self) -> None:
        self.cells = set()

    def mark(self, x: float, y: float, heading: float, points: np.ndarray) -> np.ndarray:
        """Mark the cells of `points` (robot frame, (n, 2)) seen from the pose (x, y, heading);
        the world-frame points whose cells were not marked before, (k, 2)."""
        c, s = math.cos(heading), math.sin(heading)
        world = np.column_stack([x + c * points[:, 0] - s * points[:, 1], y + s * points[:, 0] + c * points[:, 1]])
        cells = np.floor(world / self.resolution).astype(int).tolist()
        new = [i for i, cell in enumerate(map(tuple, cells)) if cell not in self.cells]
        self.cells.update(tuple(cells[i]) for i in new)
        return world[new]

    def plan(self, start: Point, goal: Point) -> np.ndarray | None:
        """The shortest path from `start` to `goal` round the marked cells, world frame, (n, 2)
        from start to goal; None where there is none (the module doc)."""
        res = self.resolution
        marked = np.array(list(self.cells), dtype=int).reshape(-1, 2)
        ends = np.floor(np.array([start, goal]) / res).astype(int)
        corners = np.concatenate([marked, ends])
        lo, hi = corners.min(axis=0) - self.pad, corners.max(axis=0) + self.pad
        width, height = hi - lo + 1
        occupied = np.zeros((height, width), dtype=bool)
        # OccupancyGrid rows run from the top of the box down.
        occupied[hi[1] - marked[:, 1], marked[:, 0] - lo[0]] = True
        grid = OccupancyGrid(occupied, res)
        ox, oy = lo * res
        local = [(start[0] - ox, start[1] - oy), (goal[0] - ox, goal[1] - oy)]
        for inflation in dict.fromkeys((self.inflation, self.radius)):
            try:
                found = shortest_path(grid, inflation, *local)
            except WorldError:  # the start or the goal within the inflation of a marked cell
                continue
            if found.reachable:
                return np.asarray(found.path, dtype=float) + np.array([ox, oy])
        return None


def near_path(points: np.ndarray, path: np.ndarray, distance: float) -> bool:
    """Whether any of `points` (n, 2) lies closer than `distance` to the polyline `path` (m, 2)."""
    if not len(points) or len(path) < 2:
        return False
    a, d = path[:-1], np.diff(path, axis=0)
    rel = points[:, None, :] - a[None]
    seg = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("nij,ij->ni", rel, d) / np.where(seg > 0, seg, 1.0), 0.0, 1.0)
    off = rel - t[..., None] * d[None]
    return bool((np.einsum("nij,nij->ni", off, off) < distance * distance).any())
