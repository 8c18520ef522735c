"""Moving obstacles (opnav.plugins.movers): their motion, what the sensors read of them, the
collisions they make, their draws from the world's own stream, lockstep and bad options."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import opnav
from opnav.core.lockstep import choose_mode, train_lockstep
from opnav.core.registry import get_registry
from opnav.core.runner import build, deployed_episode, episodes_jsonl, train
from opnav.experiments.evaluate import evaluation_config
from opnav.geometry.discs import cast_discs
from opnav.plugins.arena import Arena, ArenaConfig
from opnav.plugins.generated import GeneratedConfig, GeneratedWorld
from opnav.plugins.movers import reflect
from opnav.plugins.sonar import Sonar16, SonarConfig
from tests.oneline import invoke, one_line

ROOT = Path(__file__).resolve().parents[2]
#: A robot that can stand still (command (0, 0)): the open 10 x 10 m arena, start (2, 2) heading +x.
STANDING = {"scenario": "open", "drive": "diff", "max_speed": 0.5, "max_turn_rate_deg": 90.0}
SMALL = {"size": [9.0, 7.0], "min_start_goal": 4.0}


def arena(*movers: dict, **options) -> Arena:
    return Arena.from_config(ArenaConfig(**{**STANDING, **options}, movers=movers), np.random.default_rng(0))


def stand(a: Arena, steps: int) -> list:
    """The robot standing still for `steps` steps: each step's result."""
    return [a.command(0.0, 0.0) for _ in range(steps)]


def where(a: Arena, i: int = 0) -> tuple[float, float]:
    assert a.movers is not None
    return float(a.movers.x[i]), float(a.movers.y[i])


def test_a_loop_mover_goes_round_its_waypoints_and_a_ping_pong_mover_back_the_same_way():
    square = [[5.0, 5.0], [7.0, 5.0], [7.0, 7.0], [5.0, 7.0]]
    a = arena(
        {"radius": 0.3, "speed": 1.0, "motion": "loop", "waypoints": square},
        {"radius": 0.3, "speed": 1.0, "motion": "ping-pong", "waypoints": [[5.0, 2.0], [8.0, 2.0]]},
    )
    a.reset()
    assert where(a, 0) == (5.0, 5.0) and where(a, 1) == (5.0, 2.0)
    # 1 m/s for the period of 0.1 s: 0.1 m a step, so 20 steps to a corner of the 2 m square.
    stand(a, 20)
    assert where(a, 0) == pytest.approx((7.0, 5.0)) and where(a, 1) == pytest.approx((7.0, 2.0))
    stand(a, 30)  # the square's far corner and half way along its third side; the ping-pong mover is back from 8 to 5.5
    assert where(a, 0) == pytest.approx((6.0, 7.0)) and where(a, 1) == pytest.approx((6.0, 2.0))
    stand(a, 30)
    assert where(a, 0) == pytest.approx((5.0, 5.0)) and where(a, 1) == pytest.approx((7.0, 2.0))
    a.reset()
    assert where(a, 0) == (5.0, 5.0) and where(a, 1) == (5.0, 2.0)


def test_a_bouncing_mover_is_reflected_by_the_wall_its_direction_u_becoming_u_minus_2_u_dot_n_n():
    a = arena({"radius": 0.5, "speed": 1.0, "start": [7.0, 5.0], "heading_deg": 0.0})
    a.reset()
    stand(a, 30)  # 3 m along +x from x = 7: the wall at 10 stops the disc at 9.5, then 0.5 m back
    assert where(a) == pytest.approx((9.0, 5.0), abs=1e-8)
    assert a.movers.heading[0] == pytest.approx(math.pi)
    b = arena({"radius": 0.5, "speed": 1.0, "start": [8.5, 5.0], "heading_deg": 45.0})
    b.reset()
    stand(b, 1)  # 0.1 m at 45 degrees: x reaches the wall's 9.5 after sqrt(2) x 1 m, not yet
    stand(b, 20)  # 2 m along: 1.414 m to the wall, then reflected, heading 135 degrees
    assert b.movers.heading[0] == pytest.approx(math.radians(135.0))
    along = 2.1 - math.sqrt(2.0)
    assert where(b) == pytest.approx((9.5 - along / math.sqrt(2), 6.0 + along / math.sqrt(2)), abs=1e-8)
    assert reflect(math.radians(45.0), -1.0, 0.0) == pytest.approx(math.radians(135.0))
    assert reflect(0.0, 0.0, 1.0) == 0.0  # a direction along the surface is kept


def test_a_bouncing_mover_is_reflected_by_a_static_obstacle(tmp_path):
    world = tmp_path / "post.toml"
    world.write_text(
        'name = "post"\nunits = "m"\nsize = [10, 10]\nstart = [2, 2]\ngoal = [8, 8]\n'
        "obstacles = [{points = [[6, 4], [7, 4], [7, 6], [6, 6]]}]\n"
    )
    a = arena({"radius": 0.5, "speed": 1.0, "start": [3.0, 5.0], "heading_deg": 0.0}, scenario=str(world))
    a.reset()
    stand(a, 30)  # 2.5 m to the post's face at x = 6 (its disc at 5.5), then 0.5 m back
    assert where(a) == pytest.approx((5.0, 5.0), abs=1e-8)


def test_the_disc_cast_is_the_smaller_root_zero_inside_and_the_range_beyond():
    angles = np.array([0.0, math.pi / 2, math.pi])
    d = cast_discs(0.0, 0.0, angles, 10.0, np.array([3.0]), np.array([0.0]), np.array([1.0]))
    assert d.tolist() == [2.0, 10.0, 10.0]
    # two discs: the nearer one along each ray; from inside one, 0
    d = cast_discs(0.0, 0.0, angles, 10.0, np.array([3.0, 0.0]), np.array([0.0, 5.0]), np.array([1.0, 2.0]))
    assert d.tolist() == [2.0, 3.0, 10.0]
    assert cast_discs(0.0, 0.0, angles, 10.0, np.array([0.5]), np.array([0.0]), np.array([1.0])).tolist() == [0] * 3
    assert cast_discs(0.0, 0.0, angles, 1.5, np.array([3.0]), np.array([0.0]), np.array([1.0])).tolist() == [1.5] * 3


def test_the_sonars_facing_a_mover_read_it_and_their_reading_follows_it():
    # The robot at (2, 2) heading +x; a mover of radius 0.8 at (5, 2) coming towards it at 0.5 m/s.
    a = arena({"radius": 0.8, "speed": 0.5, "start": [5.0, 2.0], "heading_deg": 180.0})
    sonar = Sonar16(SonarConfig())
    angles = SonarConfig().angles_deg
    front = [i for i, deg in enumerate(angles) if abs(deg) == 10]
    others = [i for i, deg in enumerate(angles) if abs(deg) > 30]
    walls = Arena.from_config(ArenaConfig(**STANDING))
    walls.reset()
    static = np.array(sonar.sense(walls).ranges)

    def expected(d: float) -> float:  # the 10-degree beams' entry into the disc d m ahead, from the rim
        side = d * math.sin(math.radians(10))
        return d * math.cos(math.radians(10)) - math.sqrt(0.8**2 - side**2) - a.robot_radius

    a.reset()
    read = np.array(sonar.sense(a).ranges)
    assert read[front] == pytest.approx(expected(3.0), abs=1e-12)
    assert read[others] == pytest.approx(static[others])  # the side and rear sonars see the walls only
    stand(a, 10)  # 0.5 m nearer
    nearer = np.array(sonar.sense(a).ranges)
    assert nearer[front] == pytest.approx(expected(2.5), abs=1e-9) and expected(2.5) < expected(3.0)
    assert a.cast_rays(2.0, 2.0, np.zeros(1), 10.0)[0] == pytest.approx(1.7)  # its near side at 3.7, from 2


def test_a_move_into_a_mover_is_refused_and_counted_as_a_collision():
    # The paper robot at (2, 2) heading +x steps 0.1 m straight on (action 2) at a mover standing at (3, 2).
    a = arena({"radius": 0.4, "speed": 0.0, "start": [3.0, 2.0]}, drive="paper", max_speed=None, max_turn_rate_deg=None)
    a.reset()
    results = [a.step(2) for _ in range(5)]
    # 1 - 0.4 - 0.25 = 0.35 m of room: three steps move, the fourth would overlap
    assert [r.collided for r in results] == [False, False, False, True, True]
    assert results[-1].pose.x == pytest.approx(2.3) and results[-1].moved == 0.0
    # An episode counts them in `collisions`: a mover sweeping the robot's start along y = 2 meets it.
    mover = {"radius": 0.5, "speed": 1.0, "start": [6.0, 2.0], "heading_deg": 180.0}
    resolved = opnav.resolve({"world": {"name": "arena", "scenario": "open", "movers": [mover], "max_steps": 200}})
    episode = deployed_episode(build(resolved, get_registry()), resolved.run.procedure)
    assert episode.stats.collisions > 0


def test_a_mover_running_into_a_standing_robot_is_a_collision_of_that_step_and_bounces_off():
    a = arena({"radius": 0.5, "speed": 1.0, "start": [4.0, 2.0], "heading_deg": 180.0})
    a.reset()
    results = stand(a, 20)
    # 2 - 0.5 - 0.25 = 1.25 m of room: the 13th step's move of 0.1 m meets the robot's disc
    hit = [i for i, r in enumerate(results) if r.collided]
    assert hit == [12] and all(r.pose == a.start for r in results)
    assert a.movers.heading[0] == pytest.approx(0.0)  # sent back the way it came
    assert math.hypot(where(a)[0] - 2.0, where(a)[1] - 2.0) > 0.75


def test_a_waypoint_mover_waits_while_the_robot_stands_in_its_way():
    a = arena({"radius": 0.3, "speed": 1.0, "motion": "ping-pong", "waypoints": [[4.0, 2.0], [1.0, 2.0]]})
    a.reset()
    results = stand(a, 30)
    assert not any(r.collided for r in results)
    gap = math.hypot(where(a)[0] - 2.0, where(a)[1] - 2.0) - 0.3 - a.robot_radius
    assert 0 <= gap < 0.1  # it came as near as one step lets it, and waits there


def test_movers_are_drawn_from_the_worlds_stream_the_same_for_a_seed_and_leave_the_layouts_as_they_were():
    def generated(seed: int, **options) -> GeneratedWorld:
        return GeneratedWorld(GeneratedConfig(**SMALL, redraw="round", **options), np.random.default_rng(seed))

    plain, moving, again, other = (
        generated(3),
        generated(3, mover_count=3),
        generated(3, mover_count=3),
        generated(4, mover_count=3),
    )
    assert plain.movers is None and moving.movers is not None
    assert moving.movers.movers == again.movers.movers != other.movers.movers
    for w in (plain, moving):
        w.begin_round(1, 2)
    assert (plain.obstacles, plain.start, plain.goal) == (moving.obstacles, moving.start, moving.goal)
    assert moving.movers.movers != again.movers.movers  # the round's own movers, for its own layout
    moving.begin_deployment()
    assert moving.movers.movers == again.movers.movers  # the held-out layout's, put back with it
    assert (plain.held_out.obstacles, plain.held_out.start) == (moving.held_out.obstacles, moving.held_out.start)
    for m in moving.movers.movers:
        assert math.hypot(m.start[0] - moving.start.x, m.start[1] - moving.start.y) >= m.radius + 1.25


def test_an_episode_with_movers_is_the_same_for_a_seed(tmp_path):
    data = opnav.load_config(ROOT / "examples/moving.toml")
    records = []
    for _ in range(2):
        resolved = opnav.resolve(data, seed=5, world={**data["world"], "max_steps": 150})
        comp = build(resolved, get_registry())
        records.append(deployed_episode(comp, resolved.run.procedure).stats.as_record())
    for record in records:
        record.pop("wall_s", None)
    assert records[0] == records[1] and records[0]["steps"] > 0


@pytest.mark.parametrize(
    "world",
    [
        {"mover_count": 2},
        {"drive": "diff"},
        {"drive": "diff", "dynamics": "pymunk"},
        {"drive": "diff", "mover_count": 2},
    ],
)
def test_movers_and_the_differential_drive_give_the_same_episodes_in_lockstep(world):
    """Each member steps itself (`MemberArenas`): seeds in lockstep are the seeds one by one."""
    data = {"world": {"name": "generated", **SMALL, "max_steps": 60, **world}, "procedure": {"episodes": 2}}
    resolved = opnav.resolve(data)
    assert choose_mode(resolved, get_registry(), 3, "lockstep") is None
    seeds = [0, 1, 2]
    together = train_lockstep(resolved, get_registry(), seeds)
    for seed, got in zip(seeds, together, strict=True):
        want = train(opnav.resolve(data, seed=seed), get_registry())
        assert episodes_jsonl(got.episodes) == episodes_jsonl(want.episodes), f"seed {seed}"
        assert got.trajectories == want.trajectories, f"seed {seed}"


def test_an_evaluation_keeps_the_random_movers_and_drops_the_given_ones(tmp_path):
    data = evaluation_config(config_file=str(ROOT / "examples/moving.toml"))
    assert data["world"]["mover_count"] == 4 and data["world"]["name"] == "arena"
    given = tmp_path / "given.toml"
    given.write_text('[world]\nname = "arena"\nmovers = [{radius = 0.3, speed = 0.1, start = [5.0, 5.0]}]\n')
    assert "movers" not in evaluation_config(config_file=str(given))["world"]  # they stand on the old world's map


def test_opnav_eval_runs_dwa_among_the_movers(tmp_path):
    out = tmp_path / "eval.json"
    args = ["eval", "--learner", "dwa", "--config", str(ROOT / "examples/moving.toml"), "--world-file", "open"]
    result = invoke(*args, "-o", "world.max_steps=60", "--out", str(out))
    assert result.exit_code == 0, result.output + result.stderr
    (episode,) = json.loads(out.read_text())["episodes"]
    assert episode["steps"] == 60 and episode["optimal_of"] == "the static map, without its 4 movers"


@pytest.mark.parametrize(
    "args, needle",
    [
        (("-o", "world.mover_count=-1"), "world.mover_count: input should be greater than or equal to 0"),
        (("-o", "world.mover_speed=[0.1, 0.2]"), "world.mover_speed: a random-mover option; set mover_count > 0"),
        (
            ("-o", "world.mover_count=2", "-o", "world.mover_radius=[0.5, 0.2]"),
            "world.mover_radius: (0.5, 0.2) must be (least, greatest) with 0 < least <= greatest",
        ),
        (
            ("-c", "examples/dwa.toml", "-o", "world.dynamics=pymunk", "-o", "world.mover_count=1"),
            "world.mover_count: moving obstacles need the kinematic robot; set dynamics = 'kinematic'",
        ),
        (("-o", "world.movers=[{radius=0.3, speed=0.2}]"), "world.movers[0].start: a bouncing mover needs its start"),
        (
            ("-o", "world.movers=[{radius=0.3, speed=0.2, motion='loop', waypoints=[[3.0, 3.0]]}]"),
            "world.movers[0].waypoints: a loop mover needs 2 or more (got 1)",
        ),
        (("-o", "world.movers=[{radius=-1, speed=0.2}]"), "world.movers.0.radius: input should be greater than 0"),
        (
            ("-o", "world.movers=[{radius=0.3, speed=0.2, motion='loop', waypoints=[[3, 3], [3, 3], [5, 5]]}]"),
            "world.movers[0].waypoints: points 0 and 1 are the same; drop one",
        ),
        (
            ("-o", "world.movers=[{radius=0.3, speed=0.2, start=[2.3, 2.0]}]"),
            "world.movers[0]: its disc covers the robot's at the start; move it",
        ),
        (
            ("-o", "world.movers=[{radius=0.3, speed=0.2, start=[0.1, 5.0]}]"),
            "world.movers[0]: its disc of radius 0.3 m at (0.1, 5) meets an obstacle or wall; move it",
        ),
        (
            (
                "-o",
                "world.scenario=open",
                "-o",
                "world.movers=[{radius=0.3, speed=0.2, motion='ping-pong', waypoints=[[1.0, 5.0], [12.0, 5.0]]}]",
            ),
            "world.movers[0].waypoints: the leg from (1, 5) to (12, 5) m comes within the mover's radius",
        ),
        (
            ("-o", "world.mover_count=1", "-o", "world.mover_radius=[6.0, 6.0]"),
            "world.mover_count: mover ",
        ),
    ],
)
def test_bad_mover_options_are_one_line_naming_the_field(tmp_path, args, needle):
    args = tuple(str(ROOT / a) if a.startswith("examples/") else a for a in args)
    one_line(invoke("run", *args, "--out", str(tmp_path / "o")), 2, needle)
    assert not (tmp_path / "o").exists()


def test_the_summary_says_the_optimum_is_the_static_maps(tmp_path):
    data = opnav.load_config(ROOT / "examples/moving.toml")
    result = opnav.run(data, world={**data["world"], "max_steps": 30}, out=str(tmp_path))
    assert result.summary["evaluation"]["optimal_of"] == "the static map, without its 4 movers"
    plain = opnav.run({"world": {"name": "arena", "scenario": "open", "max_steps": 30}}, out=str(tmp_path))
    assert "optimal_of" not in plain.summary["evaluation"]


def test_many_robots_among_movers_run_one_at_a_time(tmp_path):
    data = {"world": {"name": "arena", "mover_count": 2, "max_steps": 50}, "procedure": {"robots": 2, "episodes": 2}}
    result = opnav.run(data, out=str(tmp_path))
    assert result.summary["complete"] and result.summary["evaluation"]["optimal_of"].endswith("its 2 movers")


def test_a_run_with_given_movers_writes_a_config_that_reads_back(tmp_path):
    mover = {"radius": 0.3, "speed": 0.5, "motion": "loop", "waypoints": [[5.0, 5.0], [8.0, 5.0], [8.0, 8.0]]}
    world = {"name": "arena", "scenario": "open", "movers": [mover], "max_steps": 20}
    result = opnav.run({"world": world, "procedure": {"episodes": 1}}, out=str(tmp_path))
    written = opnav.load_config(Path(result.run_dir) / "config.toml")
    assert "start" not in written["world"]["movers"][0]  # unset: TOML has no null
    assert (
        opnav.resolve(written).to_dict()["world"]["movers"]
        == opnav.resolve({"world": world}).to_dict()["world"]["movers"]
    )


def test_the_compiled_ring_serves_the_worlds_without_movers_only():
    angles, groups = np.radians([10.0, 0.0, -10.0]), ((0,), (1,), (2,))
    assert arena({"radius": 0.3, "speed": 0.1, "start": [5.0, 5.0]}).ring(angles, groups, 0.25, 0.1, 5.0) is None
    plain = arena()
    assert (plain.ring(angles, groups, 0.25, 0.1, 5.0) is None) == (
        plain.caster.ring(angles, groups, 0.25, 0.1, 5.0) is None
    )


def test_the_lidar_beam_ahead_reads_a_mover_and_follows_it_away():
    from opnav.plugins.lidar import Lidar, LidarConfig

    # A mover of radius 0.5 at (5, 2), going away along +x at 1 m/s; the robot at (2, 2) heading +x.
    a = arena({"radius": 0.5, "speed": 1.0, "start": [5.0, 2.0], "heading_deg": 0.0})
    lidar = Lidar(LidarConfig(min_range=0.0))
    ahead = lidar.config.beam_degrees().index(0.0)
    a.reset()
    assert lidar.sense(a).ranges[ahead] == pytest.approx(3.0 - 0.5 - a.robot_radius)
    stand(a, 10)
    assert lidar.sense(a).ranges[ahead] == pytest.approx(4.0 - 0.5 - a.robot_radius)
    behind = lidar.config.beam_degrees().index(180.0)
    assert lidar.sense(a).ranges[behind] == pytest.approx(2.0 - a.robot_radius)  # the wall at x = 0
