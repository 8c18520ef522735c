"""Immutable data passed between the modules of the paper's Fig. 2.

Per-step objects are named tuples: immutable, and several times cheaper to build than
frozen dataclasses (four are built every step). Per-episode records are dataclasses.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

Point = tuple[float, float]
Polygon = tuple[Point, ...]
"""A simple polygon's vertices in metres, counter-clockwise."""


class Pose(NamedTuple):
    """Robot pose in the world frame: metres and radians (heading 0 = +x, counter-clockwise)."""

    x: float
    y: float
    heading: float


class StepResult(NamedTuple):
    """What the world reports after one action.

    `collided` means the move was blocked by an obstacle: the robot stays where it was
    (Step 7, "the robot knocks an obstacle"), with the new heading. In a `World.dynamic`
    world it means the robot touched an obstacle during the step, and the pose is where the
    contact left it (pushed along or off the obstacle); `reached` is then False.
    """

    pose: Pose
    collided: bool
    reached: bool
    moved: float


class Percept(NamedTuple):
    """A sensing model's reading of the world (Sec. III-A).

    `left`, `front`, `right` are the minimum ranges of each sonar group in metres, capped to
    the sensor's range; `target_distance` in metres; `target_bearing` is the signed angle
    from the motion direction to the target in radians, in [-pi, pi], positive to the left.
    `ranges` holds every raw beam.
    """

    left: float
    front: float
    right: float
    target_distance: float
    target_bearing: float
    ranges: tuple[float, ...] = ()

    @property
    def obstacle_distance(self) -> float:
        """The nearest sensed obstacle over the three groups: d_rob_obs of eq. 5-6."""
        return min(self.left, self.front, self.right)


class Transition(NamedTuple):
    """One learning sample: state s(t), action a(t), evaluation V, state s(t+1) (eq. 7)."""

    state: int
    percept: Percept
    action: int
    value: float
    next_state: int
    next_percept: Percept
    done: bool


@dataclass(frozen=True)
class EpisodeStats:
    """One round (episode) of the procedure of Sec. III-F, as written to `episodes.jsonl`.

    `extras` holds whatever the components report (entropy, max |dQ|, temperature...).
    """

    episode: int
    phase: str
    steps: int
    collisions: int
    reached: bool
    path_length: float
    ret: float
    wall_s: float
    extras: dict = field(default_factory=dict)

    def as_record(self) -> dict:
        rec = {
            "episode": self.episode,
            "phase": self.phase,
            "steps": self.steps,
            "collisions": self.collisions,
            "reached": self.reached,
            "path_length": round(self.path_length, 6),
            "return": round(self.ret, 6),
        }
        rec.update(self.extras)
        return rec
