"""pymunk dynamics of the differential drive (world.dynamics = 'pymunk'): walls, speed, determinism, errors."""

from __future__ import annotations

import math
import random

import pytest

from opnav.core.errors import ConfigError
from opnav.plugins.arena import Arena, ArenaConfig

DYN = {"drive": "diff", "dynamics": "pymunk", "max_speed": 0.5, "max_turn_rate_deg": 90.0}


def arena(**options) -> Arena:
    return Arena.from_config(ArenaConfig(scenario="open", **options))


def drive(a: Arena, v: float, omega: float, periods: int):
    a.reset()
    return [a.command(v, omega) for _ in range(periods)]


def test_the_body_slides_along_a_wall_it_is_pushed_into_at_an_angle():
    # The wall x = 0, the robot (r = 0.25 m) 0.15 m from it, heading 150 deg: 60 deg off the wall.
    a = arena(**DYN, start=(0.4, 5.0), start_heading_deg=150.0)
    steps = drive(a, 0.5, 0.0, 20)
    end = steps[-1].pose
    assert any(r.collided for r in steps) and steps[-1].collided
    # It never overlaps the wall by more than one sub-step's travel (0.5 m/s x 0.01 s), then rests on it.
    assert end.x == pytest.approx(0.25, abs=1e-3) and min(r.pose.x for r in steps) > 0.25 - 0.005
    # Along the wall it keeps most of the command's tangential part, 0.5 sin(30 deg) = 0.25 m/s.
    assert 0.4 < end.y - 5.0 < 0.5
    assert end.heading == pytest.approx(math.radians(150.0), abs=1e-6)


def test_the_body_stops_against_a_wall_head_on():
    a = arena(**DYN, start=(0.4, 5.0), start_heading_deg=180.0)
    steps = drive(a, 0.5, 0.0, 20)
    end = steps[-1].pose
    assert steps[-1].collided and not any(r.reached for r in steps)
    assert end.x == pytest.approx(0.25, abs=1e-3) and end.y == pytest.approx(5.0, abs=1e-9)
    assert steps[-1].moved < 1e-6 and a.drive.v == pytest.approx(0.0, abs=1e-6)


def test_it_reaches_the_commanded_speed_at_the_acceleration_the_force_allows():
    # 10 kg, 20 N: 2 m/s^2, so 0.2 m/s per 0.1 s period, 0.5 m/s after 0.25 s; no contact in open space.
    a = arena(**DYN, mass=10.0, max_force=20.0)
    a.reset()
    speeds = []
    for _ in range(5):
        assert not a.command(0.5, 0.0).collided
        speeds.append(a.drive.v)
    assert speeds == pytest.approx([0.2, 0.4, 0.5, 0.5, 0.5], abs=1e-9)
    # The default force reaches the top speed in one period, as the kinematic drive without limits does.
    b = arena(**DYN)
    b.reset()
    b.command(0.5, 0.0)
    assert b.drive.v == pytest.approx(0.5, abs=1e-9)
    r = b.command(0.5, math.radians(45.0))
    assert b.drive.omega == pytest.approx(math.radians(45.0), abs=1e-9)
    assert r.moved == pytest.approx(0.05, abs=1e-3)


def test_it_is_deterministic_for_a_seed_and_again_after_a_reset():
    rng = random.Random(7)
    commands = [(rng.uniform(0, 0.5), rng.uniform(-1.5, 1.5)) for _ in range(150)]

    def episode(a: Arena) -> list:
        a.reset()
        return [a.command(v, w) for v, w in commands]

    a = arena(**DYN, start=(1.0, 1.0))
    first = episode(a)
    assert first == episode(a) == episode(arena(**DYN, start=(1.0, 1.0)))
    assert any(r.collided for r in first) and len({r.pose for r in first}) > 100


def test_the_kinematic_drive_has_no_dynamic_body():
    assert arena(drive="diff").dynamics is None and arena(**DYN).dynamics is not None


@pytest.mark.parametrize(
    "options, needle",
    [
        ({"dynamics": "pymunk"}, "world.dynamics: a differential-drive option; set drive = 'diff'"),
        ({"drive": "diff", "mass": 5.0}, "world.mass: a pymunk-dynamics option; set dynamics = 'pymunk'"),
        ({"drive": "diff", "substeps": 4}, "world.substeps: a pymunk-dynamics option"),
    ],
)
def test_bad_dynamics_options_are_one_line_naming_the_field(options, needle):
    with pytest.raises(ConfigError) as err:
        arena(**options)
    assert needle in str(err.value) and "\n" not in str(err.value)
