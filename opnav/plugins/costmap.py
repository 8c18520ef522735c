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

`SensedRoute` is the global plan over that grid, for whatever steers by a target: `dwa`'s
aim (`learner.route = "sensed"`) and the ring sensors' percept (`sensor.waypoints =
"sensed"`, which any learning core then reads as its target): from the robot's pose and the
goal's distance and bearing it returns the distance and bearing of the point `carrot` along
the plan beyond the robot's projection on it (`carrot`), the goal while no plan is found.
`OracleRoute` is the same target along the world's own shortest route, where the map is
known (`sensor.waypoints = "route"`: a training world's).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from opnav.core.errors import WorldError
from opnav.core.types import Pose
from opnav.geometry.bearing import target_bearing
from opnav.maps.grid import OccupancyGrid, shortest_path
from opnav.plugins.planner import Route

Point = tuple[float, float]

#: The sensed route's defaults: m added to the robot's radius to inflate what was hit, the
#: grid's cell (m), steps between two plans, and m along the plan to the target.
MARGIN, RESOLUTION, REPLAN_STEPS, CARROT = 0.1, 0.1, 10, 1.0


def to_world(x: float, y: float, heading: float, points: np.ndarray) -> np.ndarray:
    """`points` (n, 2) of the robot frame at the pose (x, y, heading), in the world frame."""
    c, s = math.cos(heading), math.sin(heading)
    return np.column_stack([x + c * points[:, 0] - s * points[:, 1], y + s * points[:, 0] + c * points[:, 1]])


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
        world = to_world(x, y, heading, points)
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


def carrot(route: Route, s: float, pose: Pose, ahead: float) -> tuple[float, float, float]:
    """(s', d, b): the robot's arc length on `route`, its projection within [s, s + ahead] (it
    moves on along the route, never back), and the distance and bearing from the pose of the
    route's point `ahead` m beyond it (the goal near the end)."""
    x, y, heading = pose
    s = route.project(x, y, s, s + ahead)
    tx, ty = route.point_at(s + ahead)
    return s, math.hypot(tx - x, ty - y), target_bearing(tx, ty, x, y, heading)


class OracleRoute:
    """The world's own shortest route (`oracle_route()`: the map known, as a training world's
    is) as the target's route: the point `ahead` m along it (`carrot`), the goal where the
    route has no length."""

    def __init__(self, ahead: float) -> None:
        self.ahead = ahead
        self.begin_episode()

    def begin_episode(self) -> None:
        """A new start or layout: the route is asked for again at the first reading."""
        self.route: Route | None = None
        self.s = 0.0

    def target(self, world: Any, pose: Pose, d: float, b: float) -> tuple[float, float]:
        if self.route is None:
            path = np.asarray(world.oracle_route().path, dtype=float).reshape(-1, 2)
            if len(path) < 2:
                return d, b
            self.route = Route(path)
        self.s, d, b = carrot(self.route, self.s, pose, self.ahead)
        return d, b


class SensedRoute:
    """The global plan over the cells the beams have hit (the module doc): planned afresh every
    `every` steps, and sooner where a cell newly seen lies within the inflation of the plan
    ahead; the target is the point `carrot` along it."""

    def __init__(self, resolution: float, inflation: float, radius: float, every: int, carrot: float) -> None:
        self.grid = SensedGrid(resolution, inflation, radius)
        self.every, self.carrot = every, carrot
        self.begin_episode()

    def begin_episode(self) -> None:
        """Nothing seen yet, no plan."""
        self.grid.clear()
        self.route: Route | None = None
        self.s, self.age = 0.0, 0

    def target(self, pose: Pose, d: float, b: float, points: np.ndarray) -> tuple[float, float]:
        """The distance and bearing of the target from the robot at `pose`, given the goal's
        (`d`, `b`) and the sensed obstacle points of this reading (robot frame, (n, 2))."""
        x, y, heading = pose
        new = self.grid.mark(x, y, heading, points)
        self.age += 1
        if self.route is None or self.age >= self.every or near_path(new, self.ahead(), self.grid.inflation):
            goal = (x + d * math.cos(heading + b), y + d * math.sin(heading + b))
            path = self.grid.plan((x, y), goal)
            self.route = None if path is None else Route(path)
            self.s, self.age = 0.0, 0
        if self.route is None:
            return d, b
        self.s, d, b = carrot(self.route, self.s, pose, self.carrot)
        return d, b

    def ahead(self) -> np.ndarray:
        """The plan beyond the robot's projection on it, (n, 2)."""
        assert self.route is not None, "ahead() is the plan's"
        later = self.route.points[self.route.along > self.s]
        return np.concatenate([[self.route.point_at(self.s)], later])
