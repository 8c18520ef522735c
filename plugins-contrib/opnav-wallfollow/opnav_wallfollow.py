"""opnav plugin: learner `wall-follow`, a Bug-family controller (head for the goal, follow
the obstacle boundary when blocked).

It learns nothing (``trainable = False``) and runs with the `greedy` selector: `values()`
scores each action by how close its turn comes to the heading the controller wants,
-|turn - wanted| in radians, so greedy selection takes the nearest action. Two modes:

- **go to goal**: want the target bearing, while the way towards the target is clear;
- **follow the boundary**: when it is not, keep the obstacle on one `side` at
  `wall_distance`, until the way towards the target is clear again *and* the robot is
  `leave_margin` closer to the target than where it met the obstacle. The second condition
  is the leave rule of Bug2 (V. Lumelsky and A. Stepanov, "Path-planning strategies for a
  point mobile automaton moving amidst unknown obstacles of arbitrary shape",
  Algorithmica 2, 1987): it stops the robot leaving the boundary where it started, which
  is what traps a pure go-to-goal controller in a concave obstacle.

Everything comes from the percept: "clear" means every beam within `cone_deg` of the target
bearing reads more than the lesser of the target distance and `lookahead` (sensors that
expose their beam angles as `angles`, such as sonar-16), or the left / front / right group
that contains the bearing does (other sensors); the wall distance is that side's group
reading. The robot has no odometry, so Bug2's M-line is replaced by the distance rule.

The controller is stateful: each `values()` call is one control step (the runner calls it
once per step). A learning core is not told when an episode begins, so a new one is
recognised by the target distance jumping by more than a step length between two calls,
which no move can do. Its mode is per-episode memory, not a learned parameter: the
checkpoint is empty.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from opnav.core.errors import ConfigError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, BuildContext, LearningCore, SensingModel
from opnav.core.specs import ComponentConfig, LearnerSpec
from opnav.core.types import Percept, Transition

__version__ = "0.1.0"

LEFT, RIGHT = 1.0, -1.0
"""Sides as the sign of a turn towards them (counter-clockwise positive)."""


class WallFollowConfig(ComponentConfig):
    side: Literal["left", "right", "auto"] = Field(
        "auto",
        description="side the obstacle is kept on while following; auto: turn towards the target's side "
        "(towards the more open side when the target is dead ahead)",
    )
    clearance: float = Field(0.5, gt=0, description="m from the rim: an obstacle nearer than this ahead blocks the way")
    lookahead: float = Field(1.0, gt=0, description="m: the way towards the target is clear when nothing is nearer than this (or than the target)")
    cone_deg: float = Field(25.0, gt=0, le=90, description="half-width in degrees of the cone around the target bearing that must be clear")
    wall_distance: float = Field(0.4, gt=0, description="m from the rim kept to the followed boundary")
    gain: float = Field(1.5, gt=0, description="rad per m of wall-distance error: how hard the robot steers back to wall_distance")
    leave_margin: float = Field(0.3, ge=0, description="m: leave the boundary only this much closer to the target than where it was met")


def wrap(angle: float | np.ndarray) -> float | np.ndarray:
    """An angle in [-pi, pi)."""
    return np.remainder(np.asarray(angle) + math.pi, math.tau) - math.pi


class WallFollow(LearningCore):
    """Go to the goal; on an obstacle, follow its boundary until the Bug2 leave rule holds."""

    trainable = False

    def __init__(self, c: WallFollowConfig, actions: tuple[float, ...], step_length: float, sensor: SensingModel) -> None:
        self.c = c
        self.actions = np.asarray(actions, dtype=float)
        self.step_length = step_length
        angles = getattr(sensor, "angles", None)
        self.angles = None if angles is None else np.asarray(angles, dtype=float)
        self.cone = math.radians(c.cone_deg)
        self.side = 0.0  # 0: going to the goal; LEFT / RIGHT: following, obstacle on that side
        self.hit_distance = math.inf
        self.last_distance: float | None = None

    def values(self, state: int, percept: Percept) -> np.ndarray:
        return -np.abs(wrap(self.actions - self.wanted(percept)))

    def wanted(self, p: Percept) -> float:
        """The turn (radians, positive left) of this control step; updates the mode."""
        d = p.target_distance
        if self.last_distance is not None and abs(d - self.last_distance) > 1.5 * self.step_length:
            self.side = 0.0  # a new episode
        self.last_distance = d
        clear = self.clear_towards(p)
        if self.side and clear and d < self.hit_distance - self.c.leave_margin:
            self.side = 0.0
        if not self.side:
            if clear:
                return p.target_bearing
            self.side, self.hit_distance = self.choose_side(p), d
        return self.follow(p)

    def clear_towards(self, p: Percept) -> bool:
        """Whether nothing lies nearer than min(target distance, lookahead) towards the target."""
        need = min(p.target_distance, self.c.lookahead)
        if self.angles is not None and len(self.angles) == len(p.ranges):
            near = np.abs(wrap(self.angles - p.target_bearing)) <= self.cone
            return bool(near.any()) and float(np.min(np.asarray(p.ranges)[near])) > need
        b = p.target_bearing
        group = p.front if abs(b) <= self.cone else (p.left if b > 0 else p.right)
        return group > need

    def choose_side(self, p: Percept) -> float:
        """The side to keep the obstacle on: turning towards the target keeps it on the other."""
        if self.c.side != "auto":
            return LEFT if self.c.side == "left" else RIGHT
        if abs(p.target_bearing) > self.cone / 2:
            return RIGHT if p.target_bearing > 0 else LEFT
        return RIGHT if p.left >= p.right else LEFT

    def follow(self, p: Percept) -> float:
        """Turn away from the wall when blocked ahead, else steer to hold `wall_distance`."""
        away = -self.side
        if p.front < self.c.clearance:
            return away * math.pi / 2
        wall = p.left if self.side == LEFT else p.right
        error = wall - self.c.wall_distance  # > 0: too far, turn towards the wall
        return float(np.clip(self.c.gain * error, -math.pi / 4, math.pi / 4)) * self.side

    def update(self, transition: Transition, selector: ActionSelector) -> float:
        return 0.0


def build_wall_follow(config: WallFollowConfig, context: BuildContext) -> WallFollow:
    if context.world is None or context.sensor is None:
        raise ConfigError("learner wall-follow needs the world and the sensor to be built first")
    return WallFollow(config, context.world.actions, context.world.step_length, context.sensor)


@hookimpl
def opnav_register_learners():
    return [
        LearnerSpec(
            name="wall-follow",
            factory=build_wall_follow,
            config=WallFollowConfig,
            selector="greedy",
            summary="Bug2-style controller: head for the goal, follow the obstacle boundary when blocked (not trained)",
        )
    ]
