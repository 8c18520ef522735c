"""The differential drive (world.drive = 'diff'): its arc, its limits, its commands, its errors."""

from __future__ import annotations

import math

import pytest

from opnav.core.errors import ConfigError
from opnav.plugins.arena import Arena, ArenaConfig, MemberArenas, move
from opnav.plugins.drive import reach, unicycle

DIFF = {"drive": "diff", "max_speed": 0.5, "max_turn_rate_deg": 90.0}


def arena(**options) -> Arena:
    return Arena.from_config(ArenaConfig(scenario="open", **options))


def test_the_arc_of_a_half_turn_and_of_a_straight_line():
    # v = 1 m/s, omega = pi rad/s for 1 s: half a circle of radius 1/pi, ending 2/pi to the left.
    x, y, h = unicycle(0.0, 0.0, 0.0, 1.0, math.pi, 1.0)
    assert (x, y, abs(h)) == pytest.approx((0.0, 2 / math.pi, math.pi), abs=1e-12)
    assert unicycle(1.0, 2.0, 0.5, 0.3, 0.0, 0.1) == pytest.approx(
        (1.0 + 0.03 * math.cos(0.5), 2.0 + 0.03 * math.sin(0.5), 0.5)
    )


def test_reach_clips_to_the_limits_then_to_one_periods_change():
    assert reach(2.0, 0.0, 0.0, 0.5, math.inf) == 0.5
    assert reach(0.5, 0.1, 0.0, 0.5, 0.1) == pytest.approx(0.2)
    assert reach(-1.0, 0.3, 0.0, 0.5, 0.1) == pytest.approx(0.2)


def test_the_paper_drive_is_todays_robot():
    a = arena()
    assert a.drive is None and a.period == 0.1 and a.top_speed == pytest.approx(1.0)
    a.reset()
    x, y, h = a.start
    assert a.step(0).pose == move(x, y, h, math.radians(30.0), 0.1)


def test_the_default_commands_are_the_paper_moves_as_velocities():
    a = arena(drive="diff")
    want = [(1.0, math.radians(t) * 10) for t in (30, 10, 0, -10, -30)]
    assert [pytest.approx(c) for c in want] == list(a.drive.commands)
    assert a.actions == pytest.approx([math.radians(t) for t in (30, 10, 0, -10, -30)])
    assert a.top_speed == pytest.approx(1.0) and isinstance(a.batched([a]), MemberArenas)


def test_commands_are_clipped_by_the_accelerations_and_a_blocked_move_stops():
    a = arena(**DIFF, max_accel=1.0, max_turn_accel_deg=180.0, commands=[(0.5, 0.0), (0.0, 90.0)])
    a.reset()
    r = a.step(0)
    assert (a.drive.v, a.drive.omega) == pytest.approx((0.1, 0.0)) and r.moved == pytest.approx(0.01)
    a.step(1)
    assert (a.drive.v, a.drive.omega) == pytest.approx((0.0, math.radians(18.0)))
    r = a.command(9.0, -9.0)  # clipped to the limits, then to the window
    assert (a.drive.v, a.drive.omega) == pytest.approx((0.1, 0.0))
    # Drive into the wall: the refused move keeps the position and stops the robot.
    b = arena(**DIFF, start=(0.28, 5.0), start_heading_deg=180.0)
    b.reset()
    r = b.command(0.5, 0.0)
    assert r.collided and (r.pose.x, r.pose.y) == (0.28, 5.0) and b.drive.v == 0.0
    b.reset()
    assert (b.drive.v, b.drive.omega) == (0.0, 0.0)


@pytest.mark.parametrize(
    "options, needle",
    [
        ({"max_speed": 1.0}, "world.max_speed: a differential-drive option; set drive = 'diff'"),
        ({"continuous": True}, "world.continuous: a differential-drive option"),
        ({**DIFF, "commands": [(0.6, 0.0)]}, "world.commands[0]: (0.6, 0) lies outside the limits"),
        ({**DIFF, "commands": [(0.1, -120.0)]}, "|omega| <= 90 deg/s"),
    ],
)
def test_bad_drive_options_are_one_line_naming_the_field(options, needle):
    with pytest.raises(ConfigError) as err:
        arena(**options)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_paper_mode_refuses_command():
    a = arena()
    a.reset()
    with pytest.raises(ValueError, match=r"needs world\.drive = 'diff'"):
        a.command(0.1, 0.0)
