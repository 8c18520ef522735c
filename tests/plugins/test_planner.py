"""The map-aware reference `planner`: the oracle's route followed by pure pursuit."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from opnav.core.errors import ConfigError
from opnav.core.interfaces import LearnerContext
from opnav.core.types import Pose
from opnav.plugins.arena import Arena, ArenaConfig
from opnav.plugins.planner import Planner, PlannerConfig, Route, build_planner
from opnav.testing.fakes import Room, RoomConfig
from tests.oneline import invoke, one_line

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
