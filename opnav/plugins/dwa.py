"""Learning core `dwa`: the dynamic window approach, the classical planner of a differential drive.

D. Fox, W. Burgard and S. Thrun, "The dynamic window approach to collision avoidance", IEEE
Robotics & Automation Magazine 4(1), 1997. Each step, every command of the world's set is
taken to the velocities it reaches in one period from the robot's current ones (the dynamic
window, `Drive.reached`), and that (v, omega) is rolled out over `horizon` seconds with the
world's own integration (`opnav.plugins.drive.unicycle`), in the robot frame. It is scored
from the percept alone, G(v, omega) = heading x h + clearance x c + speed x s:

- h: 1 - |bearing of the aim from the rolled-out pose| / pi. The aim is the goal (from the
  percept's target distance and bearing); where a sensed obstacle lies across the straight
  lane to it within `lookahead`, a point along the free lane nearest the goal's bearing
  ("follow the gap"), or, every lane blocked, along the one blocked farthest away (`aim`);
- c: the least distance from the rolled-out disc to the sensed obstacles (each beam that read
  less than the sensor's range is a point at its reading from the rim), capped at
  `clearance_cap` and divided by it;
- s: v / the robot's top speed.

A command is admissible when the robot can stop (one period on, then braking at the drive's
acceleration limit) before the roll-out's first point within `safety` of a sensed obstacle
(for a robot already closer, `SLACK` closer than it is). An inadmissible command's value is
lowered by `INADMISSIBLE` and by how little it brakes, so it is taken only when none is
admissible, the hardest brake first; standing still is ranked below every other admissible
command, so a robot facing an obstacle turns rather than waits. `greedy` takes the best.
The robot's velocities are its own odometry (the world's `drive`); the map is never read.
Nothing is learned (`trainable = False`).

`route = "sensed"` (not Fox et al.'s; off by default) runs it as the local planner under a
global one, as the ROS navigation stack's move_base runs its DWA: the robot keeps the cells
its beams have ended in, in the world frame, for the episode (`SensedGrid`, of
`opnav.plugins.costmap`), and plans the shortest path over them inflated by its radius plus
`route_margin`, unknown space taken as free, from where it is to the goal; the aim's target
is then the point `carrot` along that plan beyond the robot's projection on it (`planner`'s
`Route`), not the goal, and "follow the gap" steers towards it as it would towards the goal.
It plans afresh every `replan_steps` steps, and sooner where a cell newly seen lies within
the inflation of the plan ahead; while no plan is found, the target is the goal. To put the
hits into the world frame it reads the robot's pose from the world (its build context's), as
`planner` does: the pose a wheel odometry integrates, exact here because the world models no
odometry drift (reading it from the world keeps the grid from being smeared by an error
the world does not have). The goal is placed from the percept's distance and bearing.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field

from opnav.core.errors import ConfigError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, LearnerContext, LearningCore
from opnav.core.specs import ComponentConfig, LearnerSpec
from opnav.core.types import Percept, Transition
from opnav.plugins.beams import sensed_points
from opnav.plugins.costmap import CARROT, MARGIN, REPLAN_STEPS, RESOLUTION, SensedRoute
from opnav.plugins.drive import Drive, unicycle
from opnav.plugins.dynamics import stray_option

#: What an inadmissible command's value is lowered by: more than any score's range.
INADMISSIBLE = 10.0
#: m: how much closer than it is a robot already within `safety` of an obstacle may come.
SLACK = 0.01


class DwaConfig(ComponentConfig):
    """G(v, omega) = heading x h + clearance x c + speed x s, over a short horizon."""

    horizon: float = Field(1.5, gt=0, le=60, description="s each command is rolled out over (at least one period)")
    heading: float = Field(1.0, ge=0, description="weight of the goal's heading at the roll-out's end")
    clearance: float = Field(0.4, ge=0, description="weight of the roll-out's clearance")
    speed: float = Field(0.3, ge=0, description="weight of the forward speed")
    clearance_cap: float = Field(1.0, gt=0, description="m of clearance that scores full marks")
    safety: float = Field(0.05, ge=0, description="m: a roll-out closer than this to a sensed obstacle is refused")
    lookahead: float = Field(
        3.0,
        gt=0,
        description="m: an obstacle this close across the lane to the goal turns the aim to the nearest free lane",
    )
    route: Literal["goal", "sensed"] = Field(
        "goal",
        description="goal: the aim's target is the goal; sensed: a point of the shortest path over what the beams "
        "have hit (not Fox et al.'s)",
    )
    route_margin: float = Field(
        MARGIN, ge=0, le=10, description="sensed: m added to the robot's radius to inflate what the beams have hit"
    )
    route_resolution: float = Field(RESOLUTION, gt=0, le=10, description="sensed: m, the side of the grid's cells")
    replan_steps: int = Field(
        REPLAN_STEPS, ge=1, description="sensed: steps between two plans (sooner where a new hit lies across the plan)"
    )
    carrot: float = Field(CARROT, gt=0, description="sensed: m along the plan beyond the robot: the aim's target")


#: The options only `route = "sensed"` reads, with their defaults.
ROUTE_OPTIONS = {
    name: DwaConfig.model_fields[name].default
    for name in ("route_margin", "route_resolution", "replan_steps", "carrot")
}


class DynamicWindow(LearningCore):
    """`dwa`: each command's velocities rolled out and scored (the module doc)."""

    trainable = False

    def __init__(
        self,
        config: DwaConfig,
        drive: Drive,
        angles: np.ndarray,
        max_range: float,
        radius: float,
        route: SensedRoute | None = None,
        world: Any = None,
    ) -> None:
        """`world`: whose pose places the sensed route's hits (needed only with a `route`)."""
        self.c, self.drive, self.route, self.world = config, drive, route, world
        self.angles, self.cos, self.sin = angles, np.cos(angles), np.sin(angles)
        self.max_range, self.radius = max_range, radius
        self.substeps = max(1, math.ceil(config.horizon / drive.period - 1e-9))
        self.brake = drive.dv / drive.period  # the deceleration the robot can stop with, m/s^2
        self.reach = drive.max_speed * self.substeps * drive.period + config.clearance_cap + radius
        """m: how far from the robot an obstacle can be and still be within `clearance_cap` of a roll-out."""

    def rollouts(self, reached: np.ndarray) -> np.ndarray:
        """Each command's poses over the horizon, held at its `reached` (v, omega), from the
        robot at the origin heading +x, in the robot frame: shape (commands, substeps, 3)."""
        period = self.drive.period
        out = np.empty((len(reached), self.substeps, 3))
        for i, (v, omega) in enumerate(reached.tolist()):
            pose = (0.0, 0.0, 0.0)
            for k in range(self.substeps):
                pose = unicycle(*pose, v, omega, period)
                out[i, k] = pose
        return out

    def values(self, state: int, percept: Percept) -> np.ndarray:
        c, drive = self.c, self.drive
        reached = np.array([drive.reached(*command) for command in drive.commands])
        poses = self.rollouts(reached)
        speeds, turns = reached.T
        points = self.points(percept)
        target = (
            (percept.target_distance, percept.target_bearing)
            if self.route is None
            else self.route.target(self.world.pose, percept.target_distance, percept.target_bearing, points)
        )
        gx, gy = self.aim(*target, points)
        end = poses[:, -1]
        # Only obstacles a roll-out can come within `clearance_cap` of change its gaps.
        points = points[np.hypot(points[:, 0], points[:, 1]) < self.reach]
        bearing = np.remainder(np.arctan2(gy - end[:, 1], gx - end[:, 0]) - end[:, 2] + math.pi, math.tau) - math.pi
        heading = 1.0 - np.abs(bearing) / math.pi
        gaps = self.gaps(poses, points)
        # Admissible (Fox et al.'s admissible velocities): the robot can stop before the
        # roll-out's first point closer than `safety` (or, for a robot already closer, `SLACK`
        # closer than it is now), from the distance it travels to get there.
        near = gaps < min(c.safety, self.nearest(percept) - SLACK)
        hits = near.any(axis=1)
        travel = np.where(hits, speeds * drive.period * near.argmax(axis=1), np.inf)
        stop = speeds * drive.period + speeds * speeds / (2.0 * self.brake)  # one period on, then braking
        admissible = (stop < travel) | (speeds == 0)
        clear = gaps.min(axis=1)
        score = (
            c.heading * heading
            + c.clearance * np.minimum(clear, c.clearance_cap) / c.clearance_cap
            + c.speed * speeds / drive.max_speed
        )
        # A robot at rest that only turns stays where it stands: admissible. Standing still
        # is admissible too, ranked below every other admissible command: a robot facing an
        # obstacle with the goal behind it turns rather than waits.
        still = (speeds == 0) & (turns == 0)
        # Where none is admissible, the one that brakes hardest (then the best score).
        braking = (c.heading + c.clearance + c.speed + 1.0) * speeds / drive.max_speed
        refused = np.where(admissible, 0.0, INADMISSIBLE + braking)
        return score - refused - np.where(still, INADMISSIBLE / 2, 0.0)

    def nearest(self, percept: Percept) -> float:
        """The robot's clearance now: its nearest sensed obstacle, from the rim."""
        return min(percept.ranges, default=self.max_range)

    def points(self, percept: Percept) -> np.ndarray:
        """The sensed obstacle points in the robot frame, (n, 2) (`sensed_points`)."""
        return sensed_points(percept.ranges, self.cos, self.sin, self.max_range, self.radius)

    def begin_episode(self) -> None:
        if self.route is not None:
            self.route.begin_episode()

    def aim(self, d: float, b: float, points: np.ndarray) -> tuple[float, float]:
        """The point the heading term steers at, robot frame, from its target's distance `d` and
        bearing `b` (the goal, or the sensed route's point): the target; or, where a sensed
        obstacle lies across the straight lane to it (the robot's width and `safety` wide)
        within `lookahead`, the point `lookahead` along the free lane nearest the target's
        bearing (of the beams' directions), as "follow the gap" steers; where every lane is
        blocked, along the one blocked farthest away (the way out of a pocket)."""
        reach = min(d, self.c.lookahead)
        points = points[np.hypot(points[:, 0], points[:, 1]) < reach + 2 * self.radius + self.c.safety]
        directions = np.concatenate([[b], self.angles])
        ux, uy = np.cos(directions), np.sin(directions)
        along = points[:, :1] * ux + points[:, 1:] * uy
        across = np.abs(points[:, 1:] * ux - points[:, :1] * uy)
        across_lane = (along > 0) & (across < self.radius + self.c.safety)
        free = np.where(across_lane, along, np.inf).min(axis=0, initial=np.inf) - self.radius
        if free[0] >= reach:
            return d * math.cos(b), d * math.sin(b)
        off = np.abs(np.remainder(directions - b + math.pi, math.tau) - math.pi)
        best = np.argmin(np.where(free >= reach, off, np.inf)) if (free >= reach).any() else np.argmax(free)
        return reach * math.cos(directions[best]), reach * math.sin(directions[best])

    def gaps(self, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Each roll-out point's distance from the robot's rim to the nearest sensed obstacle
        point: (commands, substeps)."""
        if not len(points):
            return np.full(poses.shape[:2], np.inf)
        px, py = points[:, 0], points[:, 1]
        return np.hypot(poses[:, :, None, 0] - px, poses[:, :, None, 1] - py).min(axis=2) - self.radius

    def update(self, transition: Transition, selector: ActionSelector) -> float:
        return 0.0


def build_dwa(config: DwaConfig, context: LearnerContext) -> DynamicWindow:
    world, sensor = context.world, context.sensor
    drive = getattr(world, "drive", None)
    if not isinstance(drive, Drive):
        raise ConfigError(
            f"learner dwa: the world {type(world).__name__} has no differential drive; set world.drive = 'diff' "
            "(examples/dwa.toml)"
        )
    if config.horizon < drive.period:
        raise ConfigError(
            f"learner.horizon: {config.horizon:g} s is shorter than one control period ({drive.period:g} s); "
            f"raise it to {drive.period:g} s or more"
        )
    if config.route == "goal" and (problem := stray_option(config, ROUTE_OPTIONS, "sensed-route", "route = 'sensed'")):
        raise ConfigError(f"learner.{problem}")
    angles = np.asarray(sensor.angles, dtype=float)
    radius = world.robot_radius
    route = None
    if config.route == "sensed":
        inflation = radius + config.route_margin
        route = SensedRoute(config.route_resolution, inflation, radius, config.replan_steps, config.carrot)
    return DynamicWindow(config, drive, angles, float(sensor.max_range), radius, route, world)


@hookimpl
def opnav_register_learners():
    return [
        LearnerSpec(
            name="dwa",
            factory=build_dwa,
            config=DwaConfig,
            selector="greedy",
            summary="not the paper's: the dynamic window approach (Fox et al.) for a differential drive, not trained",
        )
    ]
