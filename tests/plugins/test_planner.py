"""The map-aware reference `planner`: the oracle's route followed by pure pursuit, by the paper's
robot and by the differential drive."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from opnav.core import config as cfg
from opnav.core.errors import ConfigError
from opnav.core.interfaces import LearnerContext
from opnav.core.runner import build
from opnav.core.types import Pose
from opnav.plugins.arena import Arena, ArenaConfig
from opnav.plugins.planner import Planner, PlannerConfig, Route, build_planner, pursuit
from opnav.testing.fakes import Room, RoomConfig
from tests.oneline import invoke, one_line
from tests.plugins.test_dwa import DWA, cup_of_cylinders

MOVINGAI = Path(__file__).resolve().parent.parent / "data" / "movingai"


def drive(world: Arena, planner: Planner, push: tuple[int, Pose] | None = None) -> tuple[bool, float]:
    """An episode of the planner's greedy choices: (reached, path length); `push` moves the
    robot to a pose at a step, as a shove would."""
    world.reset()
    planner.begin_episode()
    length = 0.0
    for t in range(world.max_steps):
        if push is not None and t == push[0]:
            world._pose = push[1]
        result = world.step(int(np.argmax(planner.values(0, None))))  # type: ignore[arg-type]
        length += result.moved
        if result.reached:
            return True, length
    return False, length


@pytest.mark.parametrize("scenario", ["u-trap", "dense"])
def test_it_reaches_the_goal_of_a_shipped_world_near_the_shortest_path(scenario):
    world = Arena.from_config(ArenaConfig(scenario=scenario))
    reached, length = drive(world, Planner(PlannerConfig(), world))
    assert reached and length <= 1.05 * world.optimal_length()


def test_it_reaches_the_goal_of_a_movingai_maze_task():
    # Task 318 of the maze: a long way round its corridors, with a corner that leaves the
    # robot facing a wall (every move blocked: it turns in place).
    config = ArenaConfig(
        scenario=str(MOVINGAI / "maze-32-32-2.map"),
        scen=str(MOVINGAI / "maze-32-32-2-random-1.scen"),
        scen_index=318,
        max_steps=3000,
    )
    world = Arena.from_config(config)
    reached, length = drive(world, Planner(PlannerConfig(), world))
    assert reached and length <= 1.05 * world.optimal_length()


def test_pushed_off_the_route_it_finds_it_again():
    world = Arena.from_config(ArenaConfig(scenario="u-trap"))
    route = world.oracle_route().path
    x, y = route[len(route) // 2]
    shoved = Pose(x + 0.6, y - 0.4, 2.0)
    assert not world.blocked(shoved.x, shoved.y, shoved.x, shoved.y)
    reached, _ = drive(world, Planner(PlannerConfig(), world), push=(40, shoved))
    assert reached


def test_the_projection_stays_within_the_window_of_the_last_one():
    # A route up one side of a thin wall at x = 0 and down the other: a robot beside its
    # first leg is not taken to the nearer point of the last leg across the wall.
    route = Route(np.array([[-0.1, 0.0], [-0.1, 5.0], [0.1, 5.0], [0.1, 0.0]]))
    assert route.project(0.05, 1.0, -2.0, 3.0) == pytest.approx(1.0)
    assert route.project(0.05, 1.0, 0.0, math.inf) == pytest.approx(5.2 + 4.0)
    assert route.point_at(5.1) == pytest.approx((0.0, 5.0)) and route.point_at(99) == pytest.approx((0.1, 0.0))


def test_a_world_without_an_oracle_is_refused_in_one_line():
    world = Room(RoomConfig())
    context = LearnerContext(np.random.default_rng(0), world, None, 1, world.n_actions)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="learner planner: the world Room gives no oracle route"):
        build_planner(PlannerConfig(), context)


def test_a_window_too_short_to_follow_the_robot_is_one_line(tmp_path):
    r = invoke("eval", "--learner", "planner", "-o", "learner.window=0.05", "--world-file", "u-trap")
    one_line(r, 2, "learner.window: 0.05 m cannot follow a robot moving 0.1 m a step; raise it above 0.1 m")
    r = invoke("eval", "--learner", "planner", "-o", "learner.lookahead=0", "--world-file", "u-trap")
    one_line(r, 2, "learner.lookahead: input should be greater than 0")


def test_opnav_eval_runs_it_as_a_controller(tmp_path):
    out = tmp_path / "eval.json"
    r = invoke("eval", "--learner", "planner", "--world-file", "u-trap", "--out", str(out))
    assert r.exit_code == 0, r.output + r.stderr
    (episode,) = json.loads(out.read_text())["episodes"]
    assert episode["success"] and episode["spl"] > 0.95


def diff_planner(registry, world: str, *overrides: str):
    """The components of examples/dwa.toml's differential-drive robot with `planner`, on `world`."""
    data = cfg.compose(cfg.load_config(DWA), None, (f"world.scenario={world}", "learner=planner", *overrides))
    return build(cfg.resolve(data, registry), registry)


def driven(comp, steps: int) -> tuple[bool, int, float]:
    """(reached, collisions, path length) of the planner's greedy episode."""
    world, planner = comp.world, comp.learner
    world.reset()
    planner.begin_episode()
    collisions, length = 0, 0.0
    for _ in range(steps):
        result = world.step(int(np.argmax(planner.values(0, None))))
        collisions, length = collisions + result.collided, length + result.moved
        if result.reached:
            return True, collisions, length
    return False, collisions, length


def test_pure_pursuit_steers_a_differential_drive_within_its_limits(registry):
    drive = diff_planner(registry, "open").world.drive  # 0.5 m/s, 90 deg/s
    here = Pose(0.0, 0.0, 0.0)
    assert pursuit(drive, here, 2.0, 0.0) == pytest.approx((0.5, 0.0))
    # The arc through (1, 1): radius 1 m, 0.5 m/s at 0.5 rad/s.
    assert pursuit(drive, here, 1.0, 1.0) == pytest.approx((0.5, 0.5))
    # A tighter arc is driven slower, at the top turn rate: radius 0.25 m, 0.39 m/s.
    assert pursuit(drive, here, 0.25, 0.25) == pytest.approx((math.pi / 8, math.pi / 2))
    # Behind: a turn in place, towards it.
    assert pursuit(drive, here, -1.0, -0.1) == pytest.approx((0.0, -math.pi / 2))


def test_it_drives_the_differential_robot_round_a_cup_of_cylinders_without_a_collision(registry, tmp_path):
    comp = diff_planner(registry, str(cup_of_cylinders(tmp_path / "cup.toml", 5.0)))
    reached, collisions, length = driven(comp, 400)
    assert reached and collisions == 0 and length <= 1.1 * comp.world.optimal_length()


def test_standing_against_an_obstacle_it_turns_away_before_it_drives(registry, tmp_path):
    # 5 mm from a cylinder ahead: every command that moves sweeps the disc into it, and the
    # route (the oracle's: it touches the cylinder) leads past it.
    world = tmp_path / "post.toml"
    points = ", ".join(
        f"[{2.0 + 0.15 * math.cos(k * math.tau / 16):.4f}, {2.0 + 0.15 * math.sin(k * math.tau / 16):.4f}]"
        for k in range(16)
    )
    world.write_text(
        f'name = "post"\nsize = [5.0, 4.0]\nstart = [1.595, 2.0]\nstart_heading_deg = 0.0\ngoal = [4.0, 2.0]\n\n'
        f"[[obstacles]]\npoints = [{points}]\n"
    )
    comp = diff_planner(registry, str(world))
    comp.world.reset()
    assert all(
        comp.learner.swept(comp.world.drive, comp.world.pose, *comp.world.drive.reached(v, w))
        for v, w in comp.world.drive.commands
        if v > 0
    )
    reached, collisions, _ = driven(comp, 300)
    assert reached and collisions == 0
