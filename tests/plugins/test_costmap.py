"""The costmap of the robot's own sensing: what the beams hit is marked, and plans go round it."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

import opnav
from opnav.core import config as cfg
from opnav.core.episode import Stepper
from opnav.core.errors import ConfigError
from opnav.core.lockstep import choose_mode
from opnav.core.registry import get_registry
from opnav.core.runner import build, deployed_episode, episodes_jsonl
from opnav.core.types import Pose
from opnav.plugins.costmap import CARROT, MARGIN, RESOLUTION, SensedGrid, SensedRoute, near_path
from opnav.plugins.planner import Route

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


def route() -> SensedRoute:
    """The sensed route with its defaults, planned afresh every step."""
    return SensedRoute(RESOLUTION, RADIUS + MARGIN, RADIUS, 1, CARROT)


def toward(pose: Pose, goal: tuple[float, float]) -> tuple[float, float]:
    """The goal's distance and bearing from `pose`."""
    dx, dy = goal[0] - pose.x, goal[1] - pose.y
    return math.hypot(dx, dy), math.remainder(math.atan2(dy, dx) - pose.heading, math.tau)


def test_the_route_goes_round_a_wall_no_longer_in_view():
    goal = (5.0, 3.0)
    world = SimpleNamespace(pose=Pose(1.0, 3.0, 0.0))
    remembering = route()
    # The wall across the way, seen from the start (robot frame: 2 m ahead).
    ahead = wall(3.0, 1.0, 5.0) - (1.0, 3.0)
    remembering.target(world.pose, *toward(world.pose, goal), ahead)
    # Turned away, the robot sees nothing; the next plan still goes round the wall.
    world.pose = Pose(1.0, 3.0, math.pi)
    d, b = remembering.target(world.pose, *toward(world.pose, goal), np.empty((0, 2)))
    assert d == pytest.approx(1.0, abs=0.05) and abs(abs(b) - math.pi) > 0.15  # not at the goal behind it
    # A robot that never saw it aims straight at the goal, 1 m along the way.
    fresh = route()
    d, b = fresh.target(world.pose, *toward(world.pose, goal), np.empty((0, 2)))
    assert d == pytest.approx(1.0) and abs(b) == pytest.approx(math.pi)
    # Each episode starts with nothing seen.
    remembering.begin_episode()
    assert remembering.grid.cells == set() and remembering.route is None


# ------------------------------------------------------------ sensor.waypoints = "sensed"


def _components(waypoints: str):
    resolved = opnav.resolve({"sensor": {"name": "sonar-16", "waypoints": waypoints}})
    return resolved, build(resolved, get_registry())


def test_a_ring_with_waypoints_takes_the_plans_point_for_its_target():
    _, plain = _components("goal")
    _, routed = _components("sensed")
    plain.world.reset()
    routed.world.reset()
    goal, waypoint = plain.sensor.sense(plain.world), routed.sensor.sense(routed.world)
    assert waypoint.ranges == goal.ranges, "the beams read the same"
    assert goal.target_distance > 2.0 and waypoint.target_distance == pytest.approx(CARROT, abs=1e-9)
    assert routed.sensor._route.grid.cells, "what the beams hit is kept"


def test_a_new_episode_forgets_what_the_ring_sensed():
    resolved, comp = _components("sensed")
    stepper = Stepper(comp, selector=comp.evaluation_selector)
    stepper.begin()
    for _ in range(5):
        stepper.step()
    assert comp.sensor._route.grid.cells
    moved = set(comp.sensor._route.grid.cells)
    stepper.begin()
    _, fresh = _components("sensed")
    fresh.world.reset()
    fresh.sensor.sense(fresh.world)
    assert comp.sensor._route.grid.cells == fresh.sensor._route.grid.cells != moved, "only the start's reading"
    assert deployed_episode(comp, resolved.run.procedure).stats.steps > 0


def test_a_ring_with_waypoints_runs_its_seeds_one_by_one_and_refuses_lockstep_in_one_line():
    resolved, _ = _components("sensed")
    why = "sensor 'sonar-16' has no batched form with sensor.waypoints = 'sensed'"
    assert choose_mode(resolved, get_registry(), 8) == why
    with pytest.raises(ConfigError, match=rf"^--batch lockstep: {re.escape(why)}; run these seeds one by one$"):
        choose_mode(resolved, get_registry(), 8, "lockstep")


def test_an_unknown_waypoints_value_is_one_line():
    with pytest.raises(
        ConfigError, match=r"^sensor\.waypoints: input should be 'goal', 'sensed' or 'route' \(got 'bogus'\)$"
    ):
        opnav.resolve({"sensor": {"name": "sonar-16", "waypoints": "bogus"}})


# ------------------------------------------------------------ sensor.waypoints = "route"


def test_a_ring_on_the_worlds_route_takes_its_point_1_m_along():
    """The paper world's oracle route: at the start the target is the route's point 1 m on,
    and it stays ahead as the robot moves along."""
    _, comp = _components("route")
    pose = comp.world.reset()
    route = Route(np.asarray(comp.world.oracle_route().path, dtype=float))
    percept = comp.sensor.sense(comp.world)
    tx, ty = route.point_at(CARROT)
    assert percept.target_distance == pytest.approx(math.hypot(tx - pose.x, ty - pose.y))
    assert percept.target_distance == pytest.approx(CARROT, abs=1e-9), "the route's first leg is longer than 1 m"
    stepper = Stepper(comp, selector=comp.evaluation_selector)
    stepper.begin()
    for _ in range(20):
        stepper.step()
        assert 0 < stepper.percept.target_distance <= CARROT + 0.3


def test_route_waypoints_step_in_lockstep_as_one_by_one(registry):
    """Each robot's target along its own layout's route, in the batched ring as in the scalar."""
    from opnav.core.fleet import train_fleet

    data = cfg.load_config("examples/generalize.toml")
    over = ["world.max_steps=40", "procedure.robots=3", "sensor.waypoints=route", "evaluator.name=route"]
    resolved = cfg.resolve({**cfg.compose(data, None, over, episodes=2), "seed": 0}, registry)
    runs = [train_fleet(resolved, registry, mode=mode, say=lambda line: None) for mode in ("lockstep", "one-by-one")]
    assert episodes_jsonl(runs[0].episodes) == episodes_jsonl(runs[1].episodes)
    assert runs[0].trajectories == runs[1].trajectories


def test_route_waypoints_need_a_world_that_knows_its_route():
    from opnav.testing import fakes, registry_with

    registry = registry_with(fakes)
    resolved = cfg.resolve(cfg.compose(None, {"world": "fake-room"}, ["sensor.waypoints=route"]), registry)
    with pytest.raises(
        ConfigError, match=r"^sensor\.waypoints: 'route' follows the world's shortest route, and the world"
    ):
        build(resolved, registry)


def test_the_plan_can_be_marked_from_a_scanner_of_its_own():
    """`plan_beams`: the plan's grid from 360 beams to 4 m, the percept's readings the ring's."""
    _, own = _components("sensed")
    resolved = opnav.resolve({"sensor": {"name": "sonar-16", "waypoints": "sensed", "plan_beams": 360}})
    scanned = build(resolved, get_registry())
    own.world.reset()
    scanned.world.reset()
    a, b = own.sensor.sense(own.world), scanned.sensor.sense(scanned.world)
    assert a.ranges == b.ranges
    assert len(scanned.sensor._route.grid.cells) > 3 * len(own.sensor._route.grid.cells) > 0


def test_plan_beams_without_sensed_waypoints_is_one_line():
    with pytest.raises(
        ConfigError,
        match=r"^sensor: value error, plan_beams: 360 beams mark the sensed plan's grid, and waypoints is 'goal'",
    ):
        opnav.resolve({"sensor": {"name": "sonar-16", "plan_beams": 360}})


@pytest.mark.parametrize("waypoints", ["route", "sensed"])
def test_the_carrot_sets_how_far_along_the_route_the_target_lies(waypoints):
    """`carrot`: the route's point that many metres on, at the start as the default's 1 m."""
    resolved = opnav.resolve({"sensor": {"name": "sonar-16", "waypoints": waypoints, "carrot": 2.0}})
    comp = build(resolved, get_registry())
    pose = comp.world.reset()
    percept = comp.sensor.sense(comp.world)
    route = comp.sensor._oracle.route if waypoints == "route" else comp.sensor._route.route
    tx, ty = route.point_at(2.0)
    assert percept.target_distance == pytest.approx(math.hypot(tx - pose.x, ty - pose.y))
    assert 1.5 < percept.target_distance <= 2.0


def test_a_carrot_without_waypoints_is_one_line():
    with pytest.raises(
        ConfigError, match=r"^sensor: value error, carrot: 2.0 m along a route, and waypoints is 'goal' \(no route\)"
    ):
        opnav.resolve({"sensor": {"name": "sonar-16", "carrot": 2.0}})
