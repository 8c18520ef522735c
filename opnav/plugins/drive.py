"""The robot's drive: the paper's turn-then-step moves, or a differential drive taking (v, omega).

`drive = "paper"` (the default) is Sec. III-B's robot: action a turns by `turns_deg[a]`, then
moves `step_length` forward (`opnav.plugins.arena.move`); one action is one control period.

`drive = "diff"` is a differential-drive robot commanded by its forward speed v (m/s) and turn
rate omega (rad/s), as a ROS `cmd_vel` commands one. A command is first clipped to the
limits, v in [0, max_speed] and |omega| <= max_turn_rate, then, against the robot's current
velocities, to what one period's accelerations reach (`reach`: |dv| <= max_accel x period,
|d omega| <= max_turn_accel x period). It is held for one `period` and integrated exactly
(`unicycle`: the arc of the velocity motion model, S. Thrun, W. Burgard and D. Fox,
*Probabilistic Robotics*, 2005, eq. 5.9). The discrete actions are a list of commands
(`commands`); by default the paper's five moves as commands, (step_length / period,
turn / period) for each turn of `turns_deg`. The continuous command (any (v, omega)) is the
world's `command`, which the Gymnasium env's `Box` form calls (`continuous = true`).
With `dynamics = "pymunk"` the reached velocities drive a dynamic body instead of the arc
(`opnav.plugins.dynamics`).
"""

from __future__ import annotations

import math
from typing import Any, Literal, NamedTuple

from pydantic import Field

from opnav.core.interfaces import PAPER_PERIOD
from opnav.plugins.dynamics import DynamicsConfig, dynamics_problem, stray_option

#: The options that only a differential drive reads, with the value that leaves them unset.
DIFF_OPTIONS = {
    "max_speed": None,
    "max_turn_rate_deg": None,
    "max_accel": None,
    "max_turn_accel_deg": None,
    "commands": (),
    "continuous": False,
    "dynamics": "kinematic",
}


class DriveConfig(DynamicsConfig):
    """How the robot moves (the module doc); the paper's drive by default."""

    drive: Literal["paper", "diff"] = Field(
        "paper", description="paper: turn, then step (Sec. III-B); diff: differential drive, (v, omega) commands"
    )
    period: float = Field(
        PAPER_PERIOD,
        gt=0,
        le=10,
        description="control period in s, one step (paper: its 0.1 s sample time, so the 0.1 m step is 1 m/s)",
    )
    max_speed: float | None = Field(
        None, gt=0, le=100, description="diff: top forward speed in m/s (default step_length / period)"
    )
    max_turn_rate_deg: float | None = Field(
        None, gt=0, le=36_000, description="diff: top turn rate in deg/s (default the largest |turns_deg| / period)"
    )
    max_accel: float | None = Field(None, gt=0, description="diff: greatest |dv/dt| in m/s^2 (unset: unlimited)")
    max_turn_accel_deg: float | None = Field(
        None, gt=0, description="diff: greatest |d omega/dt| in deg/s^2 (unset: unlimited)"
    )
    commands: tuple[tuple[float, float], ...] = Field(
        (),
        description=(
            "diff: the discrete actions, each (v m/s, omega deg/s) within the limits (empty: the paper's moves, "
            "(step_length / period, turn / period) for each of turns_deg)"
        ),
    )
    continuous: bool = Field(
        False,
        description="diff: the Gymnasium env takes any (v, omega) within the limits, a Box action space",
    )


def drive_problem(config: DriveConfig, step_length: float, turns_deg: tuple[float, ...]) -> str | None:
    """What is wrong with the drive options, as `field: what and the fix`; None when nothing."""
    problem = dynamics_problem(config)
    if problem:
        return problem
    if config.drive == "paper":
        return stray_option(config, DIFF_OPTIONS, "differential-drive", "drive = 'diff'")
    top = config.max_speed or step_length / config.period
    turn = config.max_turn_rate_deg or max(abs(t) for t in turns_deg) / config.period
    for i, (v, w) in enumerate(config.commands):
        if not (0 <= v <= top and abs(w) <= turn):
            return (
                f"commands[{i}]: ({v:g}, {w:g}) lies outside the limits v in [0, {top:g}] m/s, "
                f"|omega| <= {turn:g} deg/s; change it, or raise max_speed or max_turn_rate_deg"
            )
    return None


def reach(command: float, now: float, low: float, high: float, change: float) -> float:
    """`command` clipped to [low, high], then to within `change` of `now`: what one period reaches."""
    return min(max(command, low, now - change), high, now + change)


def unicycle(x: float, y: float, heading: float, v: float, omega: float, period: float) -> tuple[float, float, float]:
    """The pose after (v, omega) held for `period`, exactly (the arc of Thrun et al., eq. 5.9):
    the chord 2 v sin(omega T / 2) / omega along the heading turned by half the turn; the new
    heading in [-pi, pi]."""
    half = 0.5 * omega * period
    chord = v * period * (math.sin(half) / half if half != 0.0 else 1.0)
    along = heading + half
    return x + chord * math.cos(along), y + chord * math.sin(along), math.remainder(heading + 2.0 * half, math.tau)


class Move(NamedTuple):
    """What one action does to the robot, in its own frame: the chord from the pose before to
    the pose after (`advance` m, at `direction` rad from the heading before) and the heading's
    change `turn` (rad)."""

    advance: float
    direction: float
    turn: float


def paper_moves(turns: tuple[float, ...], step_length: float) -> tuple[Move, ...]:
    """The paper's moves (Sec. III-B): turn by each of `turns` (rad), then `step_length` ahead."""
    return tuple(Move(step_length, t, t) for t in turns)


def moves_of(world: Any) -> tuple[Move, ...]:
    """Each action's `Move`: a differential drive's command held for one period (`unicycle`'s
    arc, its acceleration limits aside; a (0, omega) command turns in place), any other world's
    the paper's moves of its `actions` and `step_length`."""
    drive = getattr(world, "drive", None)
    if not isinstance(drive, Drive):
        return paper_moves(tuple(world.actions), float(world.step_length))
    ends = [unicycle(0.0, 0.0, 0.0, v, omega, drive.period) for v, omega in drive.commands]
    return tuple(Move(math.hypot(x, y), math.atan2(y, x), turn) for x, y, turn in ends)


class Drive:
    """A differential drive's limits, its command set and its current velocities (v, omega)."""

    def __init__(self, config: DriveConfig, step_length: float, turns_deg: tuple[float, ...]) -> None:
        self.period = period = config.period
        self.max_speed = config.max_speed or step_length / period
        self.max_turn = math.radians(config.max_turn_rate_deg or max(abs(t) for t in turns_deg) / period)
        self.dv = math.inf if config.max_accel is None else config.max_accel * period
        self.dw = math.inf if config.max_turn_accel_deg is None else math.radians(config.max_turn_accel_deg) * period
        given = [(v, math.radians(w)) for v, w in config.commands]
        self.commands = tuple(given or [(step_length / period, math.radians(t) / period) for t in turns_deg])
        """Each action's (v m/s, omega rad/s)."""
        self.continuous = config.continuous
        self.v = self.omega = 0.0

    def stop(self) -> None:
        self.v = self.omega = 0.0

    def reached(self, v: float, omega: float) -> tuple[float, float]:
        """The velocities a command (v, omega) gives after one period (`reach`)."""
        return (
            reach(v, self.v, 0.0, self.max_speed, self.dv),
            reach(omega, self.omega, -self.max_turn, self.max_turn, self.dw),
        )

    def within(self, v: float, omega: float) -> tuple[float, float]:
        """(v, omega) clipped to the limits only: v in [0, max_speed], |omega| <= max_turn."""
        return min(max(v, 0.0), self.max_speed), min(max(omega, -self.max_turn), self.max_turn)

    def changes(self) -> tuple[float, float]:
        """The most v and omega change in one period: the accelerations' limits, where
        unlimited the top speed and turn rate (all of the range)."""
        return min(self.dv, self.max_speed), min(self.dw, self.max_turn)

    def nearest(self, v: float, omega: float) -> int:
        """The action whose command is nearest (v, omega), each axis in units of its limit."""
        return min(
            range(len(self.commands)),
            key=lambda i: (
                ((self.commands[i][0] - v) / self.max_speed) ** 2 + ((self.commands[i][1] - omega) / self.max_turn) ** 2
            ),
        )
