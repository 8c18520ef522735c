"""pymunk dynamics of the differential drive: the robot as a dynamic body, pushed toward its command.

`dynamics = "kinematic"` (the default) moves the differential drive by the exact arc
(`opnav.plugins.drive.unicycle`). `dynamics = "pymunk"` makes the robot a dynamic pymunk disc
(`mass`, the moment of a uniform disc, `friction` against the obstacles) driven toward the
velocities the drive reaches (`Drive.reached`) by the velocity-control pair of pymunk's
tank example: a pivot joint (the wheels' traction, at most `max_force` N, no sideways slip)
and a gear joint (the turn, at most `max_torque` N m) against a kinematic control body that
moves at the commanded velocities; neither corrects position (`max_bias = 0`), so they set
velocities only. The space is stepped `substeps` times over the control period; pushing
against a wall, sliding along it and the time to reach a speed are the solver's. Any contact
with an obstacle during the period is a collision; the pose after the period is the body's.
"""

from __future__ import annotations

import math
from typing import Literal

import pymunk
from pydantic import Field

from opnav.core.specs import ComponentConfig
from opnav.core.types import Pose

#: The shape-filter categories of the obstacles and of the dynamic robot, which collide with each
#: other, and of the moving obstacles (`opnav.plugins.movers`), which only the movers' query sees.
OBSTACLES, ROBOT, MOVERS = 0b001, 0b010, 0b100
#: The options that only pymunk dynamics read, with the value that leaves them unset.
DYNAMICS_OPTIONS = {"mass": None, "friction": None, "max_force": None, "max_torque": None, "substeps": None}
#: The robot's mass (kg) when `mass` is unset: a Jackal's, about 17 kg.
MASS = 17.0
#: The friction coefficient of robot and obstacles when `friction` is unset.
FRICTION = 0.5
#: Sub-steps per control period when `substeps` is unset.
SUBSTEPS = 10
#: Contacts overlap at most this much (m) before the solver pushes the robot out (pymunk's default is 0.1).
SLOP = 1e-4


class DynamicsConfig(ComponentConfig):
    """How the differential drive moves (the module doc); kinematic by default."""

    dynamics: Literal["kinematic", "pymunk"] = Field(
        "kinematic", description="diff: kinematic (the exact arc) or pymunk (a dynamic body driven by constraints)"
    )
    mass: float | None = Field(None, gt=0, description=f"pymunk: the robot's mass in kg (default {MASS:g})")
    friction: float | None = Field(
        None, ge=0, description=f"pymunk: friction coefficient of robot and obstacles (default {FRICTION:g})"
    )
    max_force: float | None = Field(
        None,
        gt=0,
        description="pymunk: greatest traction in N (default mass x max_accel, at most what reaches max_speed in "
        "a period)",
    )
    max_torque: float | None = Field(
        None,
        gt=0,
        description="pymunk: greatest torque in N m (default moment x max_turn_accel, at most what reaches the top "
        "turn rate in a period)",
    )
    substeps: int | None = Field(
        None, ge=1, le=1000, description=f"pymunk: space steps per control period (default {SUBSTEPS})"
    )


def stray_option(config: ComponentConfig, options: dict[str, object], what: str, setting: str) -> str | None:
    """The first of `options` (name -> its unset value) that `config` sets, as `field: what and
    the fix` (an option of `what`, which needs `setting`); None when none is set."""
    for name, unset in options.items():
        if getattr(config, name) != unset:
            return f"{name}: a {what} option; set {setting} to use it, or drop it"
    return None


def dynamics_problem(config: DynamicsConfig) -> str | None:
    """What is wrong with the dynamics options, as `field: what and the fix`; None when nothing."""
    if config.dynamics == "kinematic":
        return stray_option(config, DYNAMICS_OPTIONS, "pymunk-dynamics", "dynamics = 'pymunk'")
    return None


class Dynamics:
    """The robot's dynamic body in `space`, its control body and their two joints."""

    def __init__(
        self, space: pymunk.Space, config: DynamicsConfig, radius: float, period: float, changes: tuple[float, float]
    ) -> None:
        """The default force and torque reach `changes`, the most v (m/s) and omega (rad/s)
        change in one `period` (`Drive.changes`), in one period."""
        self.space, self.period, self.radius = space, period, radius
        self.mass = config.mass or MASS
        self.moment = pymunk.moment_for_circle(self.mass, 0.0, radius)
        self.friction = FRICTION if config.friction is None else config.friction
        self.substeps = config.substeps or SUBSTEPS
        self.max_force = config.max_force or self.mass * changes[0] / period
        self.max_torque = config.max_torque or self.moment * changes[1] / period
        space.collision_slop = SLOP
        self.parts: tuple = ()
        """The body, its shape, the control body and the two joints in the space; `place` adds them."""

    def place(self, pose: Pose) -> None:
        """Put a new body at `pose`, at rest, with a new control body and joints: nothing of the
        last episode (the joints' and contacts' remembered impulses) carries over."""
        if self.parts:
            self.space.remove(*self.parts)
        self.body = body = pymunk.Body(self.mass, self.moment)
        body.position, body.angle = (pose.x, pose.y), pose.heading
        shape = pymunk.Circle(body, self.radius)
        shape.friction = self.friction
        shape.filter = pymunk.ShapeFilter(categories=ROBOT, mask=OBSTACLES)
        self.control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        pivot = pymunk.PivotJoint(self.control, body, (0.0, 0.0), (0.0, 0.0))
        gear = pymunk.GearJoint(self.control, body, 0.0, 1.0)
        pivot.max_force, gear.max_force = self.max_force, self.max_torque
        pivot.max_bias = gear.max_bias = 0.0
        self.parts = (body, shape, self.control, pivot, gear)
        self.space.add(*self.parts)

    def advance(self, v: float, omega: float) -> tuple[Pose, bool, float, float]:
        """Drive the body toward (v m/s, omega rad/s) for one period: its pose after it, whether
        it touched an obstacle, and its forward speed and turn rate at the end."""
        body, control, dt = self.body, self.control, self.period / self.substeps
        touch: list[bool] = []
        for _ in range(self.substeps):
            heading = body.angle
            control.velocity = (v * math.cos(heading), v * math.sin(heading))
            control.angular_velocity = omega
            self.space.step(dt)
            body.each_arbiter(lambda _: touch.append(True))
        heading = body.angle
        vx, vy = body.velocity
        pose = Pose(body.position.x, body.position.y, math.remainder(heading, math.tau))
        return pose, bool(touch), vx * math.cos(heading) + vy * math.sin(heading), body.angular_velocity
