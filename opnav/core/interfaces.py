"""The interfaces of the paper's Fig. 2, one small ABC per module.

Data flow of one step (Sec. III-F, Steps 2-7)::

    World --pose--> SensingModel --Percept--> StateEditor --state--> LearningCore
      ^                                          |                     | values
      |                                  TendencyCell            ActionSelector
      +------------------------ action <------------------------------+
    Evaluator(Percept before, Percept after) --V--> LearningCore.update

Every component is built by its spec's factory as ``factory(config, context)``; see
`opnav.core.specs`. Each interface may also have a batched form, ``batched(members)``, that
runs many robots at once (`opnav.core.batched`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Self

import numpy as np

from opnav.core.batchable import Batchable
from opnav.core.errors import ConfigError
from opnav.core.types import Percept, Polygon, Pose, StepResult, Transition

Policy = Callable[[Sequence[int], Sequence["Percept | None"]], np.ndarray]


#: a world's round budget in steps where its config sets none: 100 s at the paper's 0.1 s
#: sample time (docs/paper-mapping.md); the Gymnasium specs' `max_episode_steps` too.
ROUND_BUDGET = 1000

#: the control period of a world that sets none, in seconds: the paper's 0.1 s sample time,
#: so its 0.1 m step is one period at 1 m/s (docs/metrics.md, docs/paper-mapping.md).
PAPER_PERIOD = 0.1


class World(Batchable, ABC):
    """An arena with static obstacles, a robot, a start and a goal.

    `reset()` puts the robot at the start; `step(a)` turns by `actions[a]` radians and moves
    `step_length` metres forward (a differential drive: its command a for one `period`, which
    turns it by `actions[a]` and moves it at most `step_length`). A blocked move leaves the
    robot in place (collided=True), unless the world is `dynamic`. `obstacles` are the static
    obstacles as polygons, for figures; a world that has none to draw leaves it empty. Sensors
    that cast rays need the `RayCasting` capability too; a world that takes continuous
    commands is `Commanded`.
    """

    actions: tuple[float, ...]
    step_length: float
    robot_radius: float
    goal_radius: float
    max_steps: int
    start: Pose
    goal: tuple[float, float]
    bounds: tuple[float, float, float, float]
    obstacles: tuple[Polygon, ...] = ()
    source: str | None = None  # the world file it was read from, named in its error messages
    period: float = PAPER_PERIOD
    """The control period: seconds per step (the episode's time is period x steps)."""
    dynamic: bool = False
    """Whether a collision is a contact of a moving body (the arena's pymunk dynamics): a step
    that touched an obstacle reports collided=True and not reached, though the robot moved;
    False: a blocked move leaves the robot in place (`StepResult`)."""
    moving_obstacles: int = 0
    """How many obstacles move (the arena's movers); `optimal_length()` is the static map's,
    without them, which the run's summary says where there are any."""

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def top_speed(self) -> float:
        """The robot's greatest speed in m/s, the BARN score's reference: `step_length` per
        `period` for a robot that moves a fixed step (the paper's)."""
        return self.step_length / self.period

    @property
    @abstractmethod
    def pose(self) -> Pose:
        """The current pose; raises RuntimeError before the first `reset()`."""

    @abstractmethod
    def reset(self) -> Pose:
        """Put the robot at the start and return its pose."""

    @abstractmethod
    def step(self, action: int) -> StepResult:
        """Apply action index `action` (ValueError when out of range)."""

    @abstractmethod
    def optimal_length(self) -> float:
        """The oracle's shortest collision-free path of the robot from the start to the goal
        point (metres), math.inf when there is none: the reference of path / optimal and SPL."""

    def begin_round(self, index: int, rounds: int) -> None:
        """Called before training round `index` of `rounds` (1-based), before its `reset()`.
        A world whose layout changes per round (a generated world) draws the round's layout
        here; a fixed world does nothing."""

    def begin_deployment(self) -> None:
        """Called before the deployed episode that follows training, before its `reset()`.
        A world that changed its layout per round puts back the layout it was built with,
        the one `optimal_length()` was first asked for; a fixed world does nothing."""

    def close(self) -> None:
        """Release resources; safe to call twice."""


class RayCasting(ABC):
    """The capability of a world that sensors can cast rays in (the sonar needs it)."""

    @abstractmethod
    def cast_rays(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Distance from (x, y) to the first obstacle along each absolute angle, capped at `max_range`."""

    def ring(
        self, angles: np.ndarray, groups: tuple[tuple[int, ...], ...], radius: float, lo: float, hi: float
    ) -> Any | None:
        """A compiled reader of a fixed ring of beams (`opnav.geometry.raycast.Ring`: each
        beam's distance from the rim of a disc of `radius`, clipped to [lo, hi], and each
        group's minimum), or None: the sensor then reads the beams through `cast_rays`. The
        reader holds the layout of the moment: a world that changes its layout (`begin_round`)
        gives it new `obstacles`, and a sensor asks again when they change."""
        return None


class Commanded(ABC):
    """The capability of a world whose robot also takes continuous commands: a forward speed
    v in [0, top speed] m/s and a turn rate |omega| <= top turn rate rad/s, held for one
    `period` (a differential drive's `cmd_vel`). With `continuous` True the Gymnasium env's
    action space is the `Box` of these commands (`opnav.gym`)."""

    @property
    def continuous(self) -> bool:
        """Whether the Gymnasium env takes (v, omega) commands rather than action indices."""
        return False

    @abstractmethod
    def command_limits(self) -> tuple[float, float]:
        """(top speed m/s, top turn rate rad/s): the commands lie in [0, top speed] x [-rate, rate]."""

    @abstractmethod
    def command(self, v: float, omega: float) -> StepResult:
        """Move under the command (v, omega) for one period, as `step` moves under an action."""

    @abstractmethod
    def nearest_action(self, v: float, omega: float) -> int:
        """The action index whose command is nearest (v, omega): what parts that remember the
        last action hear."""


class SensingModel(Batchable, ABC):
    """Turns the world around the robot into a `Percept` (Sec. III-A, Fig. 3).

    `angles` are the beams' directions relative to the heading (radians, positive = left),
    in the order of `Percept.ranges`.
    """

    min_range: float
    max_range: float
    angles: np.ndarray

    @abstractmethod
    def sense(self, world: World) -> Percept:
        """Read the sensors at the world's current pose."""

    def begin_episode(self) -> None:
        """A new episode (after the world's reset): a sensor with memory forgets it."""


class StateEditor(Batchable, ABC):
    """Maps a percept to one of `n_states` discrete states (Sec. III-A, Table I)."""

    n_states: int

    @abstractmethod
    def encode(self, percept: Percept) -> int:
        """The state index of `percept`, in [0, n_states)."""

    def describe(self, state: int) -> dict[str, int]:
        """The level of each state variable of `state`, for reports."""
        return {"state": state}

    def begin_episode(self) -> None:
        """Called after each reset of the world; an editor with memory of the last step forgets it."""

    def after_step(self, action: int, result: StepResult) -> None:
        """Called right after each move, before its percept is encoded (editors with memory)."""


@dataclass(frozen=True)
class TendencyReport:
    """What a tendency cell says at the end of a round: statistics, and states it deleted."""

    stats: dict[str, float] = field(default_factory=dict)
    deleted: tuple[int, ...] = ()


class TendencyCell(Batchable, ABC):
    """Weighs how settled each state's choice of action is (Sec. III-C, eq. 1)."""

    def begin_round(self) -> None:
        """Called at the start of each training round."""

    @abstractmethod
    def observe(self, state: int, percept: Percept) -> None:
        """Record that the robot met `state` (Step 2 / Step 4)."""

    @abstractmethod
    def end_round(self, policy: Policy) -> TendencyReport:
        """Close a round; `policy(states, percepts)` gives the current action probabilities
        of each state (one row per state; the percept last seen in it, or None)."""


class Evaluator(Batchable, ABC):
    """The evaluation signal V of one action, from the percepts before and after (eq. 2-6)."""

    @abstractmethod
    def evaluate(self, before: Percept, after: Percept, result: StepResult) -> float:
        """V for the transition `before` -> `after`."""

    def begin_episode(self) -> None:
        """Called after each reset of the world (evaluators that follow the robot's episode)."""


class ActionSelector(Batchable, ABC):
    """Chooses an action index from action values (Sec. III-E)."""

    greedy_limit: bool = False
    """True when the selector tends to argmax as its randomness goes to zero."""

    @abstractmethod
    def probabilities(self, values: np.ndarray) -> np.ndarray:
        """Selection probabilities over the last axis of `values`, at the current time."""

    def probability(self, values: Sequence[float], action: int) -> float:
        """The probability of one action; selectors override it when that is cheaper."""
        return float(self.probabilities(np.asarray(values, dtype=float))[action])

    @abstractmethod
    def select(self, values: np.ndarray) -> int:
        """Draw an action for `values` and advance the selector's clock by one step."""

    def report(self) -> dict[str, float]:
        """Per-round extras for `episodes.jsonl` (e.g. the temperature)."""
        return {}

    def begin_episode(self) -> None:
        """Called after each reset of the world (selectors with per-episode memory)."""

    def after_step(self, action: int, result: StepResult) -> None:
        """Called right after each move with its result (selectors with per-episode memory)."""

    def perceive(self, percept: Percept) -> None:
        """Called with the percept of each selection, just before it (selectors that read the
        robot's own sensing, as a shield does)."""

    def final(self, rng: np.random.Generator) -> ActionSelector:
        """The policy this selector ends training with, frozen, drawing from `rng`: what
        ``procedure.deploy = "final"`` deploys. Selectors without one raise ConfigError."""
        raise ConfigError(f"procedure.deploy = 'final': the selector {type(self).__name__} has no final policy")


class LearningCore(Batchable, ABC):
    """Action values for a state, and their update from a transition (Sec. III-D)."""

    trainable: bool = True

    robot_memory: bool = False
    """True when the core's batched form keeps a memory per robot id (its own
    `begin_episode(ids)`), so that many robots can share one core in lockstep although the
    scalar core remembers one robot's episode (`procedure.robots`)."""

    def begin_episode(self) -> None:
        """Called after each reset of the world, before the episode's first step."""

    @abstractmethod
    def values(self, state: int, percept: Percept) -> np.ndarray:
        """Action values of `state` (tabular cores) or `percept` (function approximators)."""

    def values_of(self, states: Sequence[int], percepts: Sequence[Percept | None]) -> np.ndarray:
        """`values` of many states at once, one row each (what the tendency cell's policy
        asks for every state of a round): a core may give them in one call."""
        # A None percept (a state the batched tendency cell met without one) comes only with
        # the batched forms, which tabular cores have: they read the state alone.
        rows = [self.values(s, p) for s, p in zip(states, percepts, strict=True)]  # type: ignore[arg-type]
        return np.array(rows).reshape(len(states), -1)

    @abstractmethod
    def update(self, transition: Transition, selector: ActionSelector) -> float:
        """Learn from `transition`; returns |Q_{t+1}(s, a) - Q_t(s, a)| (Step 8's test)."""

    def forget(self, state: int) -> None:
        """Reset what is known of `state` (used when a tendency cell deletes it)."""

    def state_dict(self) -> dict[str, np.ndarray]:
        """Learned parameters as named arrays (saved as `.npz`, never pickled)."""
        return {}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore what `state_dict()` returned; ValueError when shapes do not match."""


# ---------------------------------------------------------------- build contexts
# A factory is called as ``factory(config, context)``; the context of each kind declares what
# that kind is built from: its random stream, then its neighbours built before it in the
# data-flow order of Fig. 2 (a field named after a kind), or something they know (`given`).


def given(source: str) -> Any:
    """A context field read from a neighbour built before: ``"world.n_actions"`` is the
    world's `n_actions`."""
    return field(metadata={"given": source})


@dataclass(frozen=True)
class BuildContext:
    """A world's context, and the base of every kind's: the component's own random stream."""

    rng: np.random.Generator

    @classmethod
    def of(cls, rng: np.random.Generator, parts: Mapping[str, Any]) -> Self:
        """The context with every field set from `parts` (kind -> component built before)."""
        values = {}
        for name, (part, attr) in cls._sources().items():
            values[name] = getattr(parts[part], attr) if attr else parts[part]
        return cls(rng, **values)

    @classmethod
    def neighbours(cls) -> set[str]:
        """The kinds whose components this context is filled from."""
        return {part for part, _ in cls._sources().values()}

    @classmethod
    def _sources(cls) -> dict[str, tuple[str, str]]:
        """field -> (kind, attribute of its component, or "" for the component itself)."""
        sources = {}
        for f in fields(cls)[1:]:
            part, _, attr = f.metadata.get("given", f.name).partition(".")
            sources[f.name] = (part, attr)
        return sources


@dataclass(frozen=True)
class SensorContext(BuildContext):
    world: World


@dataclass(frozen=True)
class PerceptContext(SensorContext):
    """The context of the kinds that read the sensor's percepts: the state editor and the evaluator."""

    sensor: SensingModel


@dataclass(frozen=True)
class TendencyContext(BuildContext):
    n_states: int = given("state_editor.n_states")
    n_actions: int = given("world.n_actions")


@dataclass(frozen=True)
class LearnerContext(PerceptContext):
    n_states: int = given("state_editor.n_states")
    n_actions: int = given("world.n_actions")


@dataclass(frozen=True)
class SelectorContext(BuildContext):
    world: World  # the robot's footprint and moves, for selectors that read the percept
    sensor: SensingModel  # what its percepts' ranges are
    n_actions: int = given("world.n_actions")
    turns: tuple[float, ...] = given("world.actions")  # the world's turn of each action, radians
