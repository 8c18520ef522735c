"""The wall-follow controller: its options, the controller, and its factory (see the package doc)."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from opnav.plugin import (
    ActionSelector,
    ComponentConfig,
    ConfigError,
    LearnerContext,
    LearningCore,
    Percept,
    Transition,
)

LEFT, RIGHT = 1.0, -1.0
"""Sides as the sign of a turn towards them (counter-clockwise positive)."""


class WallFollowConfig(ComponentConfig):
    side: Literal["left", "right", "auto"] = Field(
        "auto",
        description="side the obstacle is kept on while following; auto: the side where obstacles are nearer "
        "when it is met (the robot turns towards the more open side)",
    )
    lookahead: float = Field(
        1.0,
        gt=0,
        description="m from the rim: the way towards the target is clear when nothing is nearer (or the target is)",
    )
    cone_deg: float = Field(
        25.0, gt=0, le=90, description="half-width in degrees of the cone around the target bearing that must be clear"
    )
    wall_distance: float = Field(0.4, gt=0, description="m from the rim kept to the followed boundary")
    gain: float = Field(
        1.5, gt=0, description="rad per m of wall-distance error: how hard the robot steers back to wall_distance"
    )
    leave_margin: float = Field(
        0.3, ge=0, description="m: leave the boundary only this much closer to the target than where it was met"
    )


def wrap(angle: float | np.ndarray) -> float | np.ndarray:
    """An angle in [-pi, pi)."""
    return np.remainder(np.asarray(angle) + math.pi, math.tau) - math.pi


class WallFollow(LearningCore):
    """Go to the goal; on an obstacle, follow its boundary until the Bug2 leave rule holds."""

    trainable = False

    def __init__(self, config: WallFollowConfig, actions: tuple[float, ...], angles: np.ndarray) -> None:
        self.c = config
        self.actions = np.asarray(actions, dtype=float)
        self.angles = angles
        self.cone = math.radians(config.cone_deg)
        self.begin_episode()

    def begin_episode(self) -> None:
        self.side = 0.0  # 0: going to the goal; LEFT / RIGHT: following, the obstacle on that side
        self.hit_distance = math.inf
        self.last_distance: float | None = None

    def values(self, state: int, percept: Percept) -> np.ndarray:
        return -np.abs(wrap(self.actions - self.wanted(percept)))

    def wanted(self, p: Percept) -> float:
        """The turn (radians, positive left) of this control step; updates the mode."""
        d, last = p.target_distance, self.last_distance
        self.last_distance = d
        bumped = last is not None and d == last
        ranges = np.asarray(p.ranges, dtype=float)
        towards = np.abs(wrap(self.angles - p.target_bearing)) <= self.cone
        clear = not bumped and bool(np.all(ranges[towards] > min(d, self.c.lookahead)))
        nearest = int(ranges.argmin())
        if self.side:
            closer = d < self.hit_distance - self.c.leave_margin
            lost = ranges[nearest] > self.c.wall_distance + self.c.lookahead
            if (clear and closer) or lost:
                self.side = 0.0
        if not self.side:
            if clear:
                return p.target_bearing
            self.side, self.hit_distance = self.choose_side(ranges), d
        # The tangent at the nearest beam, obstacle on `side`, bent towards it when too far
        # and away from it, as far as it goes, after a bump.
        error = -math.inf if bumped else ranges[nearest] - self.c.wall_distance
        bend = float(np.clip(self.c.gain * error, -math.pi / 4, math.pi / 4))
        return float(wrap(self.angles[nearest] - self.side * (math.pi / 2 - bend)))

    def choose_side(self, ranges: np.ndarray) -> float:
        """The side to keep the obstacle on: in auto, the side where obstacles are nearer, so
        the robot turns towards the more open one."""
        if self.c.side != "auto":
            return LEFT if self.c.side == "left" else RIGHT
        left = np.min(ranges[self.angles > 0], initial=math.inf)
        right = np.min(ranges[self.angles < 0], initial=math.inf)
        return LEFT if left < right else RIGHT

    def update(self, transition: Transition, selector: ActionSelector) -> float:
        return 0.0


def build_wall_follow(config: WallFollowConfig, context: LearnerContext) -> WallFollow:
    world, sensor = context.world, context.sensor
    angles = getattr(sensor, "angles", None)
    if angles is None:
        raise ConfigError(
            "learner wall-follow needs a sensor that exposes its beam angles (`angles`, radians), e.g. sonar-16"
        )
    return WallFollow(config, world.actions, np.asarray(angles, dtype=float))
