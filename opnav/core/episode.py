"""One robot's episode, step by step: the loop of Fig. 2 (Sec. III-F, Steps 2-7), written once.

A `Stepper` runs one robot through its components (`opnav.core.runner.Components`):

- `begin()`: the world is reset; then every part of the step hears it (`begin_episode`);
  the first percept is sensed and encoded; a learning round begins the tendency cell's round;
- `step()`: Steps 2-4, the tendency cell notes the state (while learning), the learning
  core gives the state's action values and the selector draws an action (a selector that
  reads the percept is told it first, `perceive`); then Steps 5-7,
  the world moves, the parts with memory hear the move (`after_step`), the new percept is
  sensed and encoded, the evaluator gives V (eq. 2-6) and, while learning, the learning
  core updates (its |dQ| is Step 8's test);
- `end()`: the round's close: the tendency cell notes the last state and ends its round
  (eq. 1), and the learning core forgets the states it deleted.

`act()` and `update(transition)` are `step()` in two halves, Steps 2-6 and Step 7, for robots
that feed one learner (`opnav.core.fleet`: every robot acts, then the core learns from each);
such a robot's stepper leaves the tendency cell's round to its caller (`rounds=False`, and
`close()` notes the episode's last state).

`step(action)` takes an action from outside instead (a Gymnasium agent's): the learning
core's values and the selector's draw are skipped, the rest is the same. A stepper without
a selector takes only such actions and learns nothing; the learning core and the selector
are then not parts of the step (the state editor and the evaluator always are).

`BatchedStepper` takes the same steps for many robots at once, each step one call of every
component's batched form (`opnav.core.batched`): the lockstep runner's and the vector env's.
Parts with memory have no batched form, so it has no `after_step` listeners. Its `fused()`
is a `FusedStep` where one knows all of its forms (`FUSED`, e.g. the paper pipeline's in
`opnav.plugins.paper_step`): the same step and the runner's bookkeeping in one compiled call.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from opnav.core import batched
from opnav.core.errors import InterfaceError
from opnav.core.interfaces import ActionSelector, LearningCore, Policy, StateEditor, TendencyCell, TendencyReport
from opnav.core.kinds import load
from opnav.core.types import Percept, Pose, StepResult, Transition

if TYPE_CHECKING:
    from opnav.core.lifecycle import Components


def policy_of(learner: LearningCore, selector: ActionSelector) -> Policy:
    """The current action probabilities of many states at once, for the tendency cell."""

    def policy(states: Sequence[int], percepts: Sequence[Percept | None]) -> np.ndarray:
        return selector.probabilities(learner.values_of(states, percepts))

    return policy


def _hears_steps(part: StateEditor | ActionSelector) -> bool:
    return type(part).after_step not in (StateEditor.after_step, ActionSelector.after_step)


def _perceives(selector: ActionSelector) -> bool:
    return type(selector).perceive is not ActionSelector.perceive


class Stepper:
    """One robot's episode through `comp`, step by step (see the module docstring).

    `selector` None: the action comes from outside, and nothing is learned. `percept` and
    `state` are the robot's current ones.
    """

    # Slots, and the components' per-step methods bound once: a step reads a dozen of them.
    __slots__ = (
        *("world", "sensor", "editor", "learner", "tendency", "selector", "learn", "parts", "listeners"),
        *("_step", "_sense", "_encode", "_evaluate", "_observe", "_values", "_select", "_update", "_perceive"),
        *("percept", "state", "rounds"),
    )
    # The per-step methods are given the percept the sensor gave: None in a walk without a
    # sensor (`opnav.testing.rig.walk`), whose parts take None, so no narrower signature holds.
    _observe: Callable[..., None]
    _values: Callable[..., np.ndarray]
    _evaluate: Callable[..., float]
    _update: Callable[..., float]
    _perceive: Callable[..., None] | None

    def __init__(
        self,
        comp: Components,
        *,
        learn: bool = False,
        selector: ActionSelector | None = None,
        rounds: bool = True,
        move: Callable[[int], StepResult] | None = None,
    ) -> None:
        """`move`: the world's move of an action, its `step` unless given (the Gymnasium
        env's continuous form gives one that applies the agent's (v, omega) command)."""
        self.world, self.sensor, self.editor = comp.world, comp.sensor, comp.state_editor
        # rounds False: one robot of many feeding one tendency cell, whose round the caller holds.
        self.rounds = rounds
        self.learner, self.tendency, self.selector = comp.learner, comp.tendency, selector
        self.learn = learn and selector is not None and comp.learner.trainable
        chosen = (comp.learner, self.editor, selector) if selector is not None else (self.editor,)
        self.parts = (*chosen, comp.evaluator)
        # Only the parts that override `after_step` are called back: one without memory costs nothing per step.
        self.listeners = [p.after_step for p in (self.editor, selector) if p is not None and _hears_steps(p)]
        self._step, self._sense, self._encode = move or comp.world.step, comp.sensor.sense, comp.state_editor.encode
        self._evaluate = comp.evaluator.evaluate
        if selector is not None:
            self._observe, self._values, self._select = comp.tendency.observe, comp.learner.values, selector.select
            self._update = comp.learner.update
        # A selector that reads the percept is told it before each selection; any other costs nothing.
        self._perceive = selector.perceive if selector is not None and _perceives(selector) else None
        self.percept: Percept | None = None
        self.state = -1

    def begin(self) -> Pose:
        """A new episode from the world's start; returns the start pose."""
        pose = self.world.reset()
        for part in self.parts:
            part.begin_episode()
        self.sensor.begin_episode()
        self.percept = self._sense(self.world)
        self.state = self._encode(self.percept)
        if self.learn and self.rounds:
            self.tendency.begin_round()
        if self.selector is not None:
            self._values = self._checked_values
        return pose

    def _checked_values(self, state: int, percept: Percept | None) -> np.ndarray:
        """The learning core's values of the episode's first step, checked: one per action of
        the world (found: a core giving 3 of 5 ran to the end, two turns never taken); the
        episode's later steps call the core's `values` itself."""
        self._values = values = self.learner.values
        q = values(state, percept)
        n = len(self.world.actions)
        if np.shape(q) != (n,):
            raise InterfaceError(
                f"learning core {type(self.learner).__name__}: values gave shape {np.shape(q)}, "
                f"not one value for each of the world's {n} actions",
                self.learner,
            )
        return q

    def step(self, action: int | None = None) -> tuple[int, StepResult, float, float]:
        """Steps 2-7: the action (given, or the selector's), the move's result, its V, and
        |dQ| (0.0 when not learning)."""
        action, result, value, t = self.act(action)
        return action, result, value, (0.0 if t is None else self._update(t, self.selector))

    def update(self, t: Transition) -> float:
        """Step 7 alone: the learning core learns from `t` (an `act`'s); returns |dQ|."""
        return self._update(t, self.selector)

    def act(self, action: int | None = None) -> tuple[int, StepResult, float, Transition | None]:
        """Steps 2-6, `step` but the update: the action, the move's result, its V, and the
        transition to learn from (None when not learning)."""
        state, before, learn = self.state, self.percept, self.learn
        if learn:
            self._observe(state, before)
        if action is None:
            if self._perceive is not None:
                self._perceive(before)
            action = self._select(self._values(state, before))
        result = self._step(action)
        for hook in self.listeners:
            hook(action, result)
        self.percept = percept = self._sense(self.world)
        self.state = next_state = self._encode(percept)
        value = self._evaluate(before, percept, result)
        if not learn:
            return action, result, value, None
        # The very Transition, made without NamedTuple's __new__: that is Python code, on the per-step path.
        return (
            action,
            result,
            value,
            tuple.__new__(Transition, (state, before, action, value, next_state, percept, result.reached)),
        )

    def close(self) -> None:
        """The tendency cell notes the episode's last state (a round's close)."""
        self.tendency.observe(self.state, self.percept)

    def end(self) -> TendencyReport:
        """The close of a learning round: the tendency cell's report (eq. 1)."""
        assert self.selector is not None, "a stepper without a selector learns nothing"
        self.close()
        return end_round(self.tendency, self.learner, self.selector)


def end_round(tendency: TendencyCell, learner: LearningCore, selector: ActionSelector) -> TendencyReport:
    """The tendency cell's round ends (eq. 1, Step 4) under the policy of `learner` and
    `selector`; the learning core forgets the states it deleted."""
    report = tendency.end_round(policy_of(learner, selector))
    for s in report.deleted:
        learner.forget(s)
    return report


@dataclass
class Lane:
    """Robots `ids`, one entry each: their pose, percept and state (-1 without a state editor)."""

    ids: np.ndarray
    poses: batched.Poses
    percept: batched.Percepts
    state: np.ndarray

    def take(self, keep: np.ndarray) -> Lane:
        return Lane(self.ids[keep], self.poses.take(keep), self.percept.take(keep), self.state[keep])


@dataclass
class BatchedStepper:
    """`Stepper` for many robots, one per member of each batched form; a lane's robots take
    each step together. Without `learner` and `selector` the actions come from outside;
    without `editor` nothing is encoded; `tendency` is needed by `end` only."""

    world: batched.BatchedWorld
    sensor: batched.BatchedSensor
    evaluator: batched.BatchedEvaluator
    editor: batched.BatchedStateEditor | None = None
    learner: batched.BatchedLearner | None = None
    selector: batched.BatchedSelector | None = None
    tendency: batched.BatchedTendency | None = None
    learn: bool = False

    def begin(self, ids: np.ndarray) -> Lane:
        """A new episode for robots `ids` (`Stepper.begin`, the tendency's round left to `end`)."""
        for part in (self.learner, self.editor, self.selector, self.evaluator, self.sensor):
            if part is not None:
                part.begin_episode(ids)
        poses = self.world.reset(ids)
        percept = self.sensor.sense(ids, self.world, poses)
        return Lane(ids.copy(), poses, percept, self._encode(ids, percept))

    def _encode(self, ids: np.ndarray, percept: batched.Percepts) -> np.ndarray:
        return self.editor.encode(ids, percept) if self.editor is not None else np.full(len(ids), -1)

    def step(
        self, lane: Lane, actions: np.ndarray | None = None
    ) -> tuple[np.ndarray, batched.Moves, np.ndarray, np.ndarray | None]:
        """`Stepper.step` for every robot of `lane`, which moves on: the actions, the moves,
        each V and each |dQ| (None when not learning). The caller notes the states met, for `end`."""
        ids = lane.ids
        if actions is None:
            assert self.selector is not None and self.learner is not None, "without a selector the actions are given"
            actions = self.selector.select(ids, self.learner.values(ids, lane.state, lane.percept))
        moves = self.world.step(ids, lane.poses, actions)
        after = self.sensor.sense(ids, self.world, moves.poses)
        state = self._encode(ids, after)
        value = self.evaluator.evaluate(ids, lane.percept, after, moves)
        dq = None
        if self.learn:
            assert self.selector is not None and self.learner is not None, "learning needs a learner and a selector"
            t = batched.Transitions(lane.state, lane.percept, actions, value, state, after, moves.reached)
            dq = self.learner.update(ids, t, self.selector)
        lane.poses, lane.percept, lane.state = moves.poses, after, state
        return actions, moves, value, dq

    def fused(self) -> FusedStep | None:
        """The first of the `FUSED` steps that runs these very forms (its `of(self)`), or None."""
        for name in FUSED:
            made = load(name, __name__).of(self)
            if made is not None:
                return made
        return None

    def end(self, k: int, met: np.ndarray) -> TendencyReport:
        """`Stepper.end` of robot k, whose round met the states `met`, in order."""
        assert self.learner is not None and self.selector is not None and self.tendency is not None, "not learning"
        learner, selector = self.learner.members[k], self.selector.members[k]
        report = self.tendency.end_round(k, met, policy_of(learner, selector))
        for s in report.deleted:
            learner.forget(s)
        return report


#: The fused steps, as ``"module:class"``, imported when a stepper asks (`BatchedStepper.fused`).
FUSED = ("opnav.plugins.paper_step:PaperStep",)


class FusedStep(ABC):
    """A `BatchedStepper`'s learning step and the lockstep runner's bookkeeping of it in one
    compiled call, the same numbers as the stepper's `step` and `opnav.core.lockstep`'s
    `_record`. A class of them gives one through `of(stepper)`, None for forms it does not run."""

    @classmethod
    @abstractmethod
    def of(cls, stepper: BatchedStepper) -> FusedStep | None:
        """The fused step of `stepper`'s forms, or None."""

    @abstractmethod
    def step(
        self, step: int, lane: Lane, traj: np.ndarray, met: np.ndarray, sums: np.ndarray
    ) -> tuple[batched.Moves, int, int]:
        """`BatchedStepper.step(lane)` (the lane moves on), and `_record` of it as step `step`
        into `traj`, `met` and `sums`: the moves (`batched.Moves`), how many robots reached
        the goal, and the first whose |dQ| is not finite (-1: none)."""
