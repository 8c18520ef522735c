"""The costmap of the robot's own sensing: what the beams hit is marked, and plans go round it."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from opnav.core.types import Percept, Pose
from opnav.plugins.costmap import SensedGrid, near_path
from opnav.plugins.dwa import DwaConfig, SensedRoute

RADIUS = 0.25


def wall(x: float, y0: float, y1: float) -> np.ndarray:
    """Points every 5 cm along the segment x = `x`, y in [y0, y1], world frame."""
    ys = np.arange(y0, y1 + 1e-9, 0.05)
    return np.column_stack([np.full_like(ys, x), ys])


def test_a_beams_hit_marks_its_cell_and_not_the_cells_the_beam_crossed():
    grid = SensedGrid(0.1, 0.35, RADIUS)
    # Facing +y from (1.05, 1.05): a hit 2 m ahead lies at (1.05, 3.05), in cell (10, 30).
    new = grid.mark(1.05, 1.05, math.pi / 2, np.array([[2.0, 0.0]]))
    assert new == pytest.approx(np.array([[1.05, 3.05]]))
    assert grid.cells == {(10, 30)}
    assert not any((10, row) in grid.cells for row in range(10, 30))
    # Seen again, from elsewhere: nothing new.
    assert len(grid.mark(1.05, 2.05, math.pi / 2, np.array([[1.0, 0.0]]))) == 0
    grid.clear()
    assert grid.cells == set()


def test_unknown_space_is_free_and_a_plan_goes_round_what_was_seen():
    grid = SensedGrid(0.1, 0.35, RADIUS)
    assert grid.plan((1.0, 3.0), (5.0, 3.0)) == pytest.approx(np.array([[1.0, 3.0], [5.0, 3.0]]))
    seen = wall(3.0, 1.0, 5.0)
    grid.mark(0.0, 0.0, 0.0, seen)  # the robot at the origin, heading +x: its frame is the world's
    path = grid.plan((1.0, 3.0), (5.0, 3.0))
    assert path is not None and (path[0], path[-1]) == (pytest.approx((1.0, 3.0)), pytest.approx((5.0, 3.0)))
    # Round an end of the wall, and never within the inflation of it (less the grid's cell).
    assert path[:, 1].max() > 5.0 + 0.25 or path[:, 1].min() < 1.0 - 0.25
    assert not near_path(seen, path, 0.35 - 0.1)


def test_a_robot_within_the_inflation_of_what_it_saw_still_gets_a_plan():
    grid = SensedGrid(0.1, 0.35, RADIUS)
    grid.mark(0.0, 0.0, 0.0, wall(3.0, 1.0, 5.0))
    # 0.3 m from the wall: inside its 0.35 m inflation, outside the robot's 0.25 m radius.
    path = grid.plan((2.7, 3.0), (5.0, 3.0))
    assert path is not None and path[-1] == pytest.approx((5.0, 3.0))


def test_near_path_is_the_distance_to_the_polyline():
    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    assert near_path(np.array([[2.0, 0.3]]), path, 0.31)
    assert not near_path(np.array([[2.0, 0.3]]), path, 0.29)
    assert near_path(np.array([[4.2, 3.0]]), path, 0.21) and not near_path(np.array([[6.0, 6.0]]), path, 1.0)
    assert not near_path(np.empty((0, 2)), path, 1.0)


def route(world) -> SensedRoute:
    return SensedRoute(DwaConfig(route="sensed", replan_steps=1), world, RADIUS)


def percept(pose: Pose, goal: tuple[float, float]) -> Percept:
    dx, dy = goal[0] - pose.x, goal[1] - pose.y
    bearing = math.remainder(math.atan2(dy, dx) - pose.heading, math.tau)
    return Percept(5.0, 5.0, 5.0, math.hypot(dx, dy), bearing)


def test_the_route_goes_round_a_wall_no_longer_in_view():
    goal = (5.0, 3.0)
    world = SimpleNamespace(pose=Pose(1.0, 3.0, 0.0))
    remembering = route(world)
    # The wall across the way, seen from the start (robot frame: 2 m ahead).
    ahead = wall(3.0, 1.0, 5.0) - (1.0, 3.0)
    remembering.target(percept(world.pose, goal), ahead)
    # Turned away, the robot sees nothing; the next plan still goes round the wall.
    world.pose = Pose(1.0, 3.0, math.pi)
    d, b = remembering.target(percept(world.pose, goal), np.empty((0, 2)))
    assert d == pytest.approx(1.0, abs=0.05) and abs(abs(b) - math.pi) > 0.15  # not at the goal behind it
    # A robot that never saw it aims straight at the goal, 1 m along the way.
    fresh = route(world)
    d, b = fresh.target(percept(world.pose, goal), np.empty((0, 2)))
    assert d == pytest.approx(1.0) and abs(b) == pytest.approx(math.pi)
    # Each episode starts with nothing seen.
    remembering.begin_episode()
    assert remembering.grid.cells == set() and remembering.route is None
