"""Batched forms: a component's per-step method run for many robots at once (lockstep seeds).

The lockstep runner (`opnav.core.lockstep`) runs the seeds of one configuration together,
one robot per seed. Every component kind may offer a *batched form*: the classmethod
``batched(members)`` of its interface (`opnav.core.batchable.Batchable`), given the per-seed components of its
slot (one per robot, all of the same class and options, each with its own random stream
and its own state), returns an object of the kind's batched ABC below, or None when the
component has none (the default). The scalar method stays the single reference: a batched
form gives, robot for robot, what the members' scalar methods give.

Robots are addressed by `ids`, distinct indices into `members`; every array argument holds
one entry (one row) per robot of `ids`, in that order:

=============  =========================================  ==================================
kind           batched form                               scalar reference
=============  =========================================  ==================================
world          `BatchedWorld.reset / step`                `World.reset / step`
sensor         `BatchedSensor.sense`                      `SensingModel.sense`
state_editor   `BatchedStateEditor.encode`                `StateEditor.encode`
evaluator      `BatchedEvaluator.evaluate`                `Evaluator.evaluate`
learner        `BatchedLearner.values / update`           `LearningCore.values / update`
selector       `BatchedSelector.select / probability`     `ActionSelector.select / probability`
tendency       `BatchedTendency.end_round`                a round of `observe`, `end_round`
=============  =========================================  ==================================

A batched form whose numbers equal the scalar ones bit for bit says so (``exact = True``,
the default); the conformance kit then compares them exactly, otherwise to 1e-9. Bit for
bit holds by construction where both forms call one function per formula: the scalar
method for its robot, the batched loop for each robot (`opnav.core.compiled`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from opnav.core import compiled
from opnav.core.batchable import BatchedForm
from opnav.core.interfaces import Policy, TendencyReport, World
from opnav.core.types import Percept


@dataclass(frozen=True)
class _Columns:
    """A struct of arrays, one entry per robot: `take(keep)` selects robots by a mask or indices."""

    def take(self, keep: np.ndarray) -> Any:
        columns = (getattr(self, f.name) for f in fields(self))
        return type(self)(*(c.take(keep) if isinstance(c, _Columns) else c[keep] for c in columns))


@dataclass(frozen=True)
class Poses(_Columns):
    """`opnav.core.types.Pose` for many robots (m, m, rad)."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray


@dataclass(frozen=True)
class Moves(_Columns):
    """`opnav.core.types.StepResult` for many robots."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    collided: np.ndarray
    reached: np.ndarray
    moved: np.ndarray

    @property
    def poses(self) -> Poses:
        return Poses(self.x, self.y, self.heading)


@dataclass(frozen=True)
class Percepts(_Columns):
    """`opnav.core.types.Percept` for many robots: one array per field; `ranges` one row per robot."""

    left: np.ndarray
    front: np.ndarray
    right: np.ndarray
    target_distance: np.ndarray
    target_bearing: np.ndarray
    ranges: np.ndarray

    @property
    def obstacle_distance(self) -> np.ndarray:
        """`Percept.obstacle_distance`: the nearest of the three groups, d_rob_obs of eq. 5-6."""
        return np.minimum(np.minimum(self.left, self.front), self.right)

    def rows(self) -> np.ndarray:
        """The first five fields as one row per robot, (d_l, d_f, d_r, d_tar, theta): what the
        evaluators' formulas take."""
        return np.stack([self.left, self.front, self.right, self.target_distance, self.target_bearing], 1)

    @classmethod
    def of(cls, percepts: Sequence[Percept]) -> Percepts:
        """The percepts of many robots, one `Percept` each (their `ranges` of one length)."""
        rows = ((p.left, p.front, p.right, p.target_distance, p.target_bearing) for p in percepts)
        left, front, right, distance, bearing = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
        return cls(left, front, right, distance, bearing, np.array([p.ranges for p in percepts], dtype=float))


@dataclass(frozen=True)
class Transitions(_Columns):
    """`opnav.core.types.Transition` for many robots."""

    state: np.ndarray
    percept: Percepts
    action: np.ndarray
    value: np.ndarray
    next_state: np.ndarray
    next_percept: Percepts
    done: np.ndarray


class BatchedWorld(BatchedForm):
    """Many robots, one per member world; the poses live with the caller, as arrays.

    `goal_x`, `goal_y` and `robot_radius` hold each member's, indexed by robot.
    """

    def __init__(self, members: Sequence[World]) -> None:
        super().__init__(members)
        self.goal_x = np.array([w.goal[0] for w in members], dtype=float)
        self.goal_y = np.array([w.goal[1] for w in members], dtype=float)
        self.robot_radius = np.array([w.robot_radius for w in members], dtype=float)

    @abstractmethod
    def reset(self, ids: np.ndarray) -> Poses:
        """Each robot's start pose (`World.reset`)."""

    @abstractmethod
    def step(self, ids: np.ndarray, poses: Poses, actions: np.ndarray) -> Moves:
        """`World.step(action)` of each robot from its pose in `poses`."""


class BatchedRayCasting(ABC):
    """The batched form of `RayCasting`, for sensors that cast rays."""

    @abstractmethod
    def cast_rays_many(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, angles: np.ndarray, max_range: float
    ) -> np.ndarray:
        """`cast_rays` for each robot: `angles` and the result hold one row per robot."""

    def ring(
        self, angles: np.ndarray, groups: tuple[tuple[int, ...], ...], radius: float, lo: float, hi: float
    ) -> Any | None:
        """`RayCasting.ring` for every robot (its `read_many(ids, x, y, heading)` reads the
        poses of robots `ids` at once, each in its robot's layout), or None: the sensor then
        casts through `cast_rays_many`."""
        return None


class BatchedSensor(BatchedForm):
    @abstractmethod
    def sense(self, ids: np.ndarray, world: BatchedWorld, poses: Poses) -> Percepts:
        """`SensingModel.sense` of each robot at its pose in `poses`."""


class BatchedStateEditor(BatchedForm):
    @abstractmethod
    def encode(self, ids: np.ndarray, percepts: Percepts) -> np.ndarray:
        """`StateEditor.encode` of each robot's percept (int64)."""


class BatchedEvaluator(BatchedForm):
    @abstractmethod
    def evaluate(self, ids: np.ndarray, before: Percepts, after: Percepts, moves: Moves) -> np.ndarray:
        """`Evaluator.evaluate` of each robot's transition."""


class BatchedSelector(BatchedForm):
    """Each robot's selector; its clock and its stream are that member's."""

    @abstractmethod
    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        """`select(values)` of each robot's selector (advances its clock)."""

    @abstractmethod
    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """`probability(values, action)` of each robot's selector, at its current clock."""

    def sync(self, ids: np.ndarray) -> None:
        """Leave the members `ids` as their own `select` calls would have (before their
        `report`, `probabilities` or `final` are asked)."""


class BatchedLearner(BatchedForm):
    @abstractmethod
    def values(self, ids: np.ndarray, states: np.ndarray, percepts: Percepts) -> np.ndarray:
        """`LearningCore.values` of each robot: one row of action values per robot."""

    @abstractmethod
    def update(self, ids: np.ndarray, t: Transitions, selector: BatchedSelector) -> np.ndarray:
        """`LearningCore.update(transition, selector)` of each robot; returns each |dQ|."""


class BatchedTendency(BatchedForm):
    @abstractmethod
    def end_round(self, k: int, met: np.ndarray, policy: Policy) -> TendencyReport:
        """Robot k's whole round: `begin_round`, `observe` of each state of `met` (in the
        order met; percepts are not kept), then `end_round(policy)`."""


class Uniforms:
    """Each generator's `rng.random()` stream, pre-drawn `block` numbers at a time.

    `Generator.random(n)` gives the numbers of n calls to `Generator.random()`, in order;
    the numbers drawn ahead are used by the robot's later draws, across rounds. Only a
    selector whose every draw is one `rng.random()` may draw ahead.
    """

    def __init__(self, rngs: Sequence[np.random.Generator], block: int = 1024) -> None:
        self.rngs, self.block = list(rngs), block
        self.buf = np.stack([rng.random(block) for rng in self.rngs])
        self.pos = np.zeros(len(self.rngs), dtype=np.int64)

    def take(self, ids: np.ndarray) -> np.ndarray:
        """One number for each robot of `ids` (distinct robots)."""
        u = np.empty(len(ids))
        if _kernels.loops()[0](self.buf, self.pos, ids, u):
            self.refill(ids)
        return u

    def refill(self, ids: np.ndarray) -> None:
        """Draw the next block of each robot of `ids` whose block is used up."""
        for k in ids[self.pos[ids] == self.block].tolist():
            self.buf[k] = self.rngs[k].random(self.block)
            self.pos[k] = 0


def _take(buf, pos, ids, u):
    # Uniforms.take: robot ids[i]'s next number into u[i]; True when some robot's block is
    # used up (the caller draws its next block, in Python).
    spent = False
    for i in range(ids.shape[0]):
        k = ids[i]
        u[i] = buf[k, pos[k]]
        pos[k] += 1
        spent |= pos[k] == buf.shape[1]
    return spent


#: (_take,), compiled or as Python.
_kernels = compiled.Kernels(globals(), ["_take"])
