"""Learning core `planner`: the map-aware reference, not the paper's (docs/generalization.md).

A user with a map would plan a shortest path and follow it. `planner` does that: it takes
the world's oracle route of the layout (`oracle_route()`, the shortest collision-free path
of the robot's disc from the start to the goal, the reference of SPL itself) and follows it
by pure pursuit (R. C. Coulter, "Implementation of the pure pursuit path tracking
algorithm", CMU-RI-TR-92-01, 1992) with the robot's own moves:

- the robot is projected onto the route: the nearest point of the route within `window`
  metres (along the route) of the last projection, so a robot pushed off the route (by a
  blocked move) is taken back to where it is, and a route passing both sides of a thin wall
  is not jumped across;
- the look-ahead point is `lookahead` metres further along the route (the goal at its end);
- every action turns by one of the world's angles and moves forward, so each action's value
  is -|angle between its new heading and the direction to the look-ahead point| (radians):
  `greedy` takes the action heading closest to it. With `avoid_blocked`, an action whose
  move the world says is blocked (the arena's swept-disc test, `blocked`) loses 2 pi, so it
  is taken only when every move is blocked; then, since a blocked move still turns, the
  values rank the turns towards the open heading (of `AROUND` tried) nearest the
  look-ahead point, and the robot turns in place until a move is free.

A differential-drive robot (`world.drive = "diff"`) has commands, not turns: pure pursuit
proper gives the (v, omega) that steers it on the arc through the look-ahead point, at
bearing alpha and distance L from it (Coulter's curvature 2 sin(alpha) / L), at the top
speed, or slower where that arc would turn faster than the top turn rate; a look-ahead point
more than 90 degrees off the heading is turned to in place, at the top turn rate. Each
command's value is minus the distance of the velocities it reaches in one period
(`Drive.reached`, the dynamic window) from that pair, each axis in units of its limit. With
`avoid_blocked`, a command is blocked where its reached (v, omega), held for the period and
for the periods braking to a stop would take (`Drive.dv` a period), sweeps the disc into an
obstacle along the drive's own arcs (`drive.unicycle`, each chord the world's `blocked`);
a blocked command loses 2 pi, the more the faster it goes, so where all are blocked the
hardest brake is taken; where the pursuit's pair moves, a command that stands loses pi,
so a free command that moves is taken before a turn in place (which, facing an obstacle,
would turn the robot back and forth between two headings). Where every moving command is
blocked (the route, which touches the obstacles it passes, leads past one the robot stands
against), the pair becomes a turn in place towards the open heading (of `AROUND`) nearest
the look-ahead point, as for the paper's robot.

It reads the robot's pose from the world (its build context's), not from the percept: the
map and the pose are what a planner is given and the learners are not, which is why it is
the upper bound of the comparison and not a competitor. Before the world's first reset the
robot is taken at the start. Where the oracle finds no route, the planner steers straight
at the goal. Nothing is learned (`trainable = False`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field

from opnav.core.errors import ConfigError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, LearnerContext, LearningCore
from opnav.core.specs import ComponentConfig, LearnerSpec
from opnav.core.types import Percept, Pose, Transition
from opnav.geometry.bearing import target_bearing
from opnav.plugins.drive import Drive, unicycle

#: Headings tried, evenly around the circle, for a robot whose every move is blocked.
AROUND = 36


def off(headings: np.ndarray, direction: float) -> np.ndarray:
    """-|wrapped angle| in radians between each heading and `direction`."""
    return -np.abs(np.remainder(headings - direction + math.pi, math.tau) - math.pi)


class PlannerConfig(ComponentConfig):
    lookahead: float = Field(
        0.5, gt=0, description="m along the route beyond the robot's projection: the point it steers at"
    )
    window: float = Field(
        2.0,
        gt=0,
        description="m along the route on either side of the last projection searched for the next one "
        "(more than one step)",
    )
    avoid_blocked: bool = Field(True, description="rank last the actions whose move the world says is blocked")


class Route:
    """A polyline from start to goal, walked by arc length."""

    def __init__(self, points: np.ndarray) -> None:
        self.points = points
        steps = np.hypot(*np.diff(points, axis=0).T)
        self.along = np.concatenate([[0.0], np.cumsum(steps)])

    @property
    def length(self) -> float:
        return float(self.along[-1])

    def project(self, x: float, y: float, lo: float, hi: float) -> float:
        """The arc length of the route's point nearest (x, y) among its segments that reach
        into the arc-length window [lo, hi]; the later one among equally near points."""
        a, b = self.points[:-1], self.points[1:]
        if not len(a):
            return 0.0
        lo = min(lo, float(self.along[-1]))  # a projection at the very end may lie an ulp beyond it
        near = np.flatnonzero((self.along[:-1] <= hi) & (self.along[1:] >= lo))
        a, b, start = a[near], b[near], self.along[near]
        d = b - a
        seg = np.einsum("ij,ij->i", d, d)
        t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / np.where(seg > 0, seg, 1.0), 0.0, 1.0)
        off = np.hypot(x - (a[:, 0] + t * d[:, 0]), y - (a[:, 1] + t * d[:, 1]))
        i = len(off) - 1 - int(np.argmin(off[::-1]))
        return float(start[i] + t[i] * math.sqrt(seg[i]))

    def point_at(self, s: float) -> tuple[float, float]:
        """The route's point at arc length s (its ends beyond them)."""
        return float(np.interp(s, self.along, self.points[:, 0])), float(np.interp(s, self.along, self.points[:, 1]))


class Planner(LearningCore):
    """`planner`: the oracle's route followed by pure pursuit (the module doc)."""

    trainable = False

    def __init__(self, config: PlannerConfig, world: Any) -> None:
        self.c, self.world = config, world
        drive = getattr(world, "drive", None)
        self.drive = drive if isinstance(drive, Drive) else None
        self.actions = np.asarray(world.actions, dtype=float)
        self.blocked = getattr(world, "blocked", None) if config.avoid_blocked else None
        self.route: Route | None = None
        self.s = 0.0

    def begin_episode(self) -> None:
        """The route of the layout now laid out, walked from its start."""
        self.route, self.s = None, 0.0

    def _route(self) -> Route:
        if self.route is None:
            found = self.world.oracle_route()
            pose = self.pose()
            points = found.path if found.reachable else ((pose.x, pose.y), self.world.goal)
            self.route = Route(np.asarray(points, dtype=float).reshape(-1, 2))
        return self.route

    def pose(self) -> Pose:
        """The robot's pose; the start before the world's first reset."""
        try:
            return self.world.pose
        except RuntimeError:
            return self.world.start

    def values(self, state: int, percept: Percept) -> np.ndarray:
        route, (x, y, heading) = self._route(), self.pose()
        w = self.c.window
        self.s = route.project(x, y, self.s - w, self.s + w)
        tx, ty = route.point_at(self.s + self.c.lookahead)
        if self.drive is not None:
            return self.driven(self.drive, Pose(x, y, heading), tx, ty)
        want = math.atan2(ty - y, tx - x)
        headings = heading + self.actions
        if self.blocked is not None:
            free = self.free(x, y, headings)
            if free.any():
                return off(headings, want) - np.where(free, 0.0, math.tau)
            # Every move is blocked, and a blocked move still turns: turn towards the open
            # heading nearest the look-ahead point (facing a wall, the robot turns in place).
            around = heading + np.linspace(-math.pi, math.pi, AROUND, endpoint=False)
            open_ = around[self.free(x, y, around)]
            if len(open_):
                want = float(open_[np.argmax(off(open_, want))])
            return off(headings, want) - math.tau
        return off(headings, want)

    def driven(self, drive: Drive, pose: Pose, tx: float, ty: float) -> np.ndarray:
        """Each command's value for a differential drive (the module doc)."""
        reached = np.array([drive.reached(*command) for command in drive.commands])
        if self.blocked is None:
            return closeness(drive, reached, pursuit(drive, pose, tx, ty))
        hit = np.array([self.swept(drive, pose, *pair) for pair in reached.tolist()])
        if hit[reached[:, 0] > 0].all():
            x, y, heading = pose
            around = heading + np.linspace(-math.pi, math.pi, AROUND, endpoint=False)
            open_ = around[self.free(x, y, around)]
            if len(open_):
                best = float(open_[np.argmax(off(open_, math.atan2(ty - y, tx - x)))])
                pair = (0.0, math.copysign(drive.max_turn, math.remainder(best - heading, math.tau)))
                return closeness(drive, reached, pair) - np.where(hit, math.tau, 0.0)
        pair = pursuit(drive, pose, tx, ty)
        value = closeness(drive, reached, pair)
        # Where the pursuit drives on, a command that stands (turns in place) comes after
        # every free one that moves: the robot edges on rather than turns back and forth.
        still = (reached[:, 0] == 0) & (pair[0] > 0)
        return value - np.where(hit, math.tau * (1.0 + reached[:, 0] / drive.max_speed), np.where(still, math.pi, 0.0))

    def swept(self, drive: Drive, pose: Pose, v: float, omega: float) -> bool:
        """Whether (v, omega), held for one period and the periods braking from v would take,
        sweeps the disc into an obstacle (the world's `blocked`, chord by chord)."""
        assert self.blocked is not None, "swept() asks the world's blocked test"
        periods = 1 + (math.ceil(v / drive.dv - 1e-9) if math.isfinite(drive.dv) else 0)
        x, y, heading = pose
        for _ in range(periods):
            nx, ny, heading = unicycle(x, y, heading, v, omega, drive.period)
            if self.blocked(x, y, nx, ny):
                return True
            x, y = nx, ny
        return False

    def free(self, x: float, y: float, headings: np.ndarray) -> np.ndarray:
        """Whether a move along each heading is free (the world's `blocked` test)."""
        step, blocked = self.world.step_length, self.blocked
        assert blocked is not None, "free() asks the world's blocked test"
        return np.array([not blocked(x, y, x + step * math.cos(h), y + step * math.sin(h)) for h in headings.tolist()])

    def update(self, transition: Transition, selector: ActionSelector) -> float:
        return 0.0


def closeness(drive: Drive, reached: np.ndarray, pair: tuple[float, float]) -> np.ndarray:
    """Minus each reached (v, omega)'s squared distance from `pair`, each axis in units of its limit."""
    v, omega = pair
    return -(((reached[:, 0] - v) / drive.max_speed) ** 2) - ((reached[:, 1] - omega) / drive.max_turn) ** 2


def pursuit(drive: Drive, pose: Pose, tx: float, ty: float) -> tuple[float, float]:
    """Pure pursuit's (v, omega) from `pose` to the look-ahead point (tx, ty), within the
    drive's limits (the module doc)."""
    dx, dy = tx - pose.x, ty - pose.y
    alpha = target_bearing(tx, ty, pose.x, pose.y, pose.heading)
    if abs(alpha) > math.pi / 2:
        return 0.0, math.copysign(drive.max_turn, alpha)
    curvature = 2.0 * math.sin(alpha) / max(math.hypot(dx, dy), 1e-9)
    v = drive.max_speed if curvature == 0.0 else min(drive.max_speed, drive.max_turn / abs(curvature))
    return v, v * curvature


def build_planner(config: PlannerConfig, context: LearnerContext) -> Planner:
    world = context.world
    if not callable(getattr(world, "oracle_route", None)):
        raise ConfigError(
            f"learner planner: the world {type(world).__name__} gives no oracle route; use an arena or generated world"
        )
    if config.window <= world.step_length:
        raise ConfigError(
            f"learner.window: {config.window} m cannot follow a robot moving {world.step_length} m a step; "
            f"raise it above {world.step_length:g} m"
        )
    return Planner(config, world)


@hookimpl
def opnav_register_learners():
    return [
        LearnerSpec(
            name="planner",
            factory=build_planner,
            config=PlannerConfig,
            selector="greedy",
            summary="not the paper's: the oracle's shortest route followed by pure pursuit (the map-aware bound)",
        )
    ]
