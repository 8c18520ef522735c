"""Evaluators `paper` (the evaluation signal V of Sec. III-D, eq. 2-6) and `progress`.

The case is picked by the nearest obstacle after the action, d_obs = min(d_l, d_f, d_r)
of the new percept, the situation the action led to (`case_by = "before"` picks it from the
percept the action was chosen in; `d_obs = "front"` reads the paper's d_rob_obs as the front
group's distance d_f instead, for the case and for eq. 5-6):

1. d_obs >= d_max (nothing within sensing range), eq. 4:
   V = -beta1 sign(dd_tar) dd_tar^2 - beta2 sign(dtheta) dtheta^2
2. d_min < d_obs < d_max, eq. 6:
   V = beta3 sign(dd_obs) dd_obs^2 - beta4 sign(dd_tar) dd_tar^2
3. d_obs <= d_min, or the move was blocked: V = -1.

dd_x = x(t+1) - x(t) in metres; dtheta = |theta(t+1)| - |theta(t)| in radians, so turning
towards the target (eq. 2: dtheta < 0) and approaching it (eq. 3: dd_tar < 0) are rewarded,
and moving away from the nearest obstacle (eq. 5) is rewarded in case 2.

`progress` is not the paper's: it keeps case 3 and replaces eq. 4 and eq. 6 by the progress
towards the target, V = k (d_tar(t) - d_tar(t+1)), plus a reward on reaching the goal. The
paper's signal squares its terms, so approaching by one 0.1 m step earns 0.44 * 0.01 while
stepping 0.1 m away from an obstacle earns 0.72 * 0.01: the goal barely counts (see
docs/paper-mapping.md). `progress` exists so an ablation can show that difference.
Its `turn_cost` (0 by default) takes turn_cost |turn| more from V, the turn in radians as
the percepts imply it (`implied_turn`): progress alone pays a zigzag along a course almost
as much as the course (a 30 degree turn each way costs 1 - cos 15 deg = 3.4 % of a
straight step's progress), so a policy learns no reason to steer straight.

`route` is not the paper's either: `progress` with the target distance replaced by how far
the robot is from the goal along the oracle's shortest route of the layout (the distance to
the route's nearest point plus the route's length from there, `remaining_along`), so the
detour a wall forces is not punished. It needs the map (the world's `oracle_route`): a
signal for training on known layouts (a `generated` world) whose policy is then deployed on
maps it never saw. As a difference of potentials it leaves the best policy of the goal
reward unchanged (A. Ng, D. Harada, S. Russell, "Policy invariance under reward
transformations", ICML 1999).

Each spec lists its goal terms, the options that make V depend on the target: the
goal-blind control sets them to 0 (`opnav.core.controls`; paper: beta1, beta2, beta4;
progress: k and goal_reward). A weight of 0 is therefore allowed, though the paper asks for
0 < beta < 1; the defaults are the paper's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, Literal, Self

import numpy as np
from pydantic import Field, model_validator

from opnav.core import compiled
from opnav.core.batched import BatchedEvaluator, Moves, Percepts
from opnav.core.errors import ConfigError, WorldError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import Evaluator, PerceptContext
from opnav.core.specs import ComponentConfig, EvaluatorSpec
from opnav.core.types import Percept, StepResult
from opnav.geometry.paths.result import remaining_along, rests


class PaperEvaluatorConfig(ComponentConfig):
    beta1: float = Field(0.65, ge=0, lt=1, description="eq. 4 weight of the target-distance change")
    beta2: float = Field(0.36, ge=0, lt=1, description="eq. 4 weight of the bearing change")
    beta3: float = Field(0.72, ge=0, lt=1, description="eq. 6 weight of the obstacle-distance change")
    beta4: float = Field(0.44, ge=0, lt=1, description="eq. 6 weight of the target-distance change")
    d_min: float = Field(0.1, ge=0, description="dangerous distance, m: V = -1 at or below it")
    d_max: float = Field(5.0, gt=0, description="safe distance, m: eq. 4 at or beyond it")
    punishment: float = Field(-1.0, le=0, description="V below d_min or on collision")
    case_by: Literal["after", "before"] = Field("after", description="which percept's nearest obstacle picks the case")
    d_obs: Literal["min", "front"] = Field(
        "min", description="d_rob_obs of eq. 2-6: the nearest of the three sonar groups, or the front group"
    )
    theta_unit: Literal["rad", "deg"] = Field(
        "rad", description="unit of dtheta in eq. 4 (degrees make it dwarf every other term)"
    )

    @model_validator(mode="after")
    def _order(self) -> PaperEvaluatorConfig:
        if self.d_min >= self.d_max:
            raise ValueError(f"d_min ({self.d_min}) must be below d_max ({self.d_max})")
        return self


def signed_square(x: float) -> float:
    """sign(x) * x^2, the shape shared by every term of eq. 4 and eq. 6."""
    return math.copysign(x * x, x)


def obstacle_distance(left: float, front: float, right: float, front_only: bool) -> float:
    """d_rob_obs of eq. 5-6: the front group's distance, or the nearest group's
    (`Percept.obstacle_distance`, as Python's `min` picks it)."""
    if front_only:
        return front
    d = left
    if front < d:
        d = front
    if right < d:
        d = right
    return d


def paper_value(before, after, collided: bool, reached: bool, options) -> float:
    """Eq. 2-6: V of one transition from the percepts' first five fields `before` and
    `after` (d_l, d_f, d_r, d_tar, theta) and whether the move was blocked (reaching the goal
    does not count); `options` are (front only, case by after, dtheta in degrees, d_min,
    d_max, punishment, beta1..beta4)."""
    front, by_after, deg, d_min, d_max, punishment, b1, b2, b3, b4 = options
    d_after = obstacle_distance(after[0], after[1], after[2], front)
    d_before = obstacle_distance(before[0], before[1], before[2], front)
    d_case = d_after if by_after else d_before
    if collided or d_after <= d_min or d_case <= d_min:
        return punishment
    dd_tar = after[3] - before[3]
    if d_case >= d_max:
        dtheta = abs(after[4]) - abs(before[4])
        if deg:
            dtheta = math.degrees(dtheta)
        return -b1 * signed_square(dd_tar) - b2 * signed_square(dtheta)
    dd_obs = d_after - d_before
    return b3 * signed_square(dd_obs) - b4 * signed_square(dd_tar)


def implied_turn(before, after, moved: float) -> float:
    """The turn (rad, positive left) of a move that turned, then went `moved` m straight
    ahead, read from the percepts' target distance and bearing alone: after the turn the
    target bore atan2(d' sin theta', d' cos theta' + moved), and the turn is what took the
    bearing there from theta. Exact while the target stays where it was (the goal)."""
    d, theta = after[3], after[4]
    turned = before[4] - math.atan2(d * math.sin(theta), d * math.cos(theta) + moved)
    return math.remainder(turned, 2.0 * math.pi)


def progress_value(before, after, collided: bool, reached: bool, moved: float, options) -> float:
    """`progress`'s V, with `paper_value`'s arguments and the metres `moved`; `options` are
    (k, goal_reward, d_min, punishment, turn_cost)."""
    k, goal_reward, d_min, punishment, turn_cost = options
    if collided or obstacle_distance(after[0], after[1], after[2], False) <= d_min:
        return punishment
    progress = k * (before[3] - after[3])
    if turn_cost:
        progress -= turn_cost * abs(implied_turn(before, after, moved))
    return progress + (goal_reward if reached else 0.0)


class _SameOptions(BatchedEvaluator):
    """An evaluator's batched form, for members of one class sharing their options `c`: its
    loop `kernels.loops()[LOOP]` calls the members' formula robot by robot, given the
    percepts' rows and the `COLUMNS` of the moves."""

    LOOP = 0
    COLUMNS: ClassVar[tuple[str, ...]] = ("collided", "reached")

    def __init__(self, members: Sequence[Any]) -> None:
        super().__init__(members)
        self.c = members[0].c

    def evaluate(self, ids: np.ndarray, before: Percepts, after: Percepts, moves: Moves) -> np.ndarray:
        out = np.empty(len(ids))
        columns = [getattr(moves, name) for name in self.COLUMNS]
        _kernels.loops()[self.LOOP](before.rows(), after.rows(), *columns, self.members[0].options, out)
        return out

    @classmethod
    def of(cls, owner: type, members: Sequence[Any]) -> Self | None:
        if len({m.c for m in members}) != 1 or any(type(m) is not owner for m in members):
            return None
        return cls(members)


class PaperEvaluator(Evaluator):
    def __init__(self, config: PaperEvaluatorConfig) -> None:
        c = self.c = config
        flags = (c.d_obs == "front", c.case_by == "after", c.theta_unit == "deg")
        self.options = (*flags, c.d_min, c.d_max, c.punishment, c.beta1, c.beta2, c.beta3, c.beta4)

    def evaluate(self, before: Percept, after: Percept, result: StepResult) -> float:
        return paper_value(before, after, result.collided, result.reached, self.options)

    @classmethod
    def batched(cls, members: Sequence[PaperEvaluator]) -> BatchedPaperEvaluator | None:
        return BatchedPaperEvaluator.of(PaperEvaluator, members)


class BatchedPaperEvaluator(_SameOptions):
    """`PaperEvaluator.evaluate` for many robots, robot by robot through `paper_value`."""


def _paper_loop(before, after, collided, reached, options, out):
    # PaperEvaluator.evaluate for each robot: row k of before and after is its percepts'.
    for k in range(out.shape[0]):
        out[k] = paper_value(before[k], after[k], collided[k], reached[k], options)


def _progress_loop(before, after, collided, reached, moved, options, out):
    # ProgressEvaluator.evaluate for each robot.
    for k in range(out.shape[0]):
        out[k] = progress_value(before[k], after[k], collided[k], reached[k], moved[k], options)


class RouteConfig(ComponentConfig):
    k: float = Field(1.0, ge=0, description="reward per metre of progress towards the target")
    goal_reward: float = Field(1.0, ge=0, description="added when the step reaches the goal")
    d_min: float = Field(0.1, ge=0, description="dangerous distance, m: V = punishment at or below it")
    punishment: float = Field(-1.0, le=0, description="V below d_min or on collision")


class ProgressConfig(RouteConfig):
    turn_cost: float = Field(
        0.0,
        ge=0,
        description="V loses this much per radian the move turned (read from the target's bearing), so that a "
        "straight course earns more than a zigzag along it (0: off)",
    )


class ProgressEvaluator(Evaluator):
    def __init__(self, config: ProgressConfig) -> None:
        self.c = config
        self.options = (config.k, config.goal_reward, config.d_min, config.punishment, config.turn_cost)

    def evaluate(self, before: Percept, after: Percept, result: StepResult) -> float:
        return progress_value(before, after, result.collided, result.reached, result.moved, self.options)

    @classmethod
    def batched(cls, members: Sequence[ProgressEvaluator]) -> BatchedProgressEvaluator | None:
        return BatchedProgressEvaluator.of(ProgressEvaluator, members)


class BatchedProgressEvaluator(_SameOptions):
    """`ProgressEvaluator.evaluate` for many robots, robot by robot through `progress_value`."""

    LOOP = 1
    COLUMNS = ("collided", "reached", "moved")


def route_value(phi_before: float, phi_after: float, after, collided: bool, reached: bool, options) -> float:
    """`route`'s V: `progress_value` with the route's remaining length `phi` (m) for the
    target distance; `after` is the new percept's (d_l, d_f, d_r); `options` are (k,
    goal_reward, d_min, punishment)."""
    k, goal_reward, d_min, punishment = options
    if collided or obstacle_distance(after[0], after[1], after[2], False) <= d_min:
        return punishment
    return k * (phi_before - phi_after) + (goal_reward if reached else 0.0)


class RouteEvaluator(Evaluator):
    """`route` (see the module doc): progress along the oracle's route of the world's layout.

    The route is the layout's at the episode's start (`begin_episode`); V compares the
    robot's remaining length along it after the move with that before it. The position
    before is read back from the pose after: a move turns, then goes `moved` metres straight
    ahead (the arena's moves), and a blocked move does not move at all."""

    def __init__(self, config: RouteConfig, world: Any) -> None:
        self.c, self.world = config, world
        self.options = (config.k, config.goal_reward, config.d_min, config.punishment)
        self.xs, self.ys, self.rest = np.zeros(1), np.zeros(1), np.zeros(1)
        self.version = 0  # counts the routes taken up, for the batched form's packing

    def begin_episode(self) -> None:
        """The route of the layout now laid out."""
        route = self.world.oracle_route()
        if not route.reachable:
            raise WorldError(f"evaluator route: the goal {self.world.goal} cannot be reached from the start")
        points = np.asarray(route.path, dtype=float)
        self.xs, self.ys = points[:, 0].copy(), points[:, 1].copy()
        self.rest = rests(self.xs, self.ys)
        self.version += 1

    def remaining(self, x: float, y: float) -> float:
        """How far (x, y) is from the goal along the route (`remaining_along`)."""
        return remaining_along(self.xs, self.ys, self.rest, 0, len(self.xs), x, y)

    def evaluate(self, before: Percept, after: Percept, result: StepResult) -> float:
        x, y, heading = result.pose
        phi = self.remaining(x - result.moved * math.cos(heading), y - result.moved * math.sin(heading))
        return route_value(phi, self.remaining(x, y), after, result.collided, result.reached, self.options)

    @classmethod
    def batched(cls, members: Sequence[RouteEvaluator]) -> BatchedRouteEvaluator | None:
        return BatchedRouteEvaluator.of(RouteEvaluator, members)


class BatchedRouteEvaluator(_SameOptions):
    """`RouteEvaluator.evaluate` for many robots, each on its member's route: the routes packed
    end to end (again whenever a member takes up a new one), one compiled loop over robots."""

    LOOP = 2

    def __init__(self, members: Sequence[RouteEvaluator]) -> None:
        super().__init__(members)
        self.packed: tuple[int, ...] = ()

    def _pack(self) -> None:
        versions = tuple(m.version for m in self.members)
        if versions != self.packed:
            self.xs = np.concatenate([m.xs for m in self.members])
            self.ys = np.concatenate([m.ys for m in self.members])
            self.rest = np.concatenate([m.rest for m in self.members])
            self.at = np.cumsum([0, *(len(m.xs) for m in self.members)])
            self.packed = versions

    def evaluate(self, ids: np.ndarray, before: Percepts, after: Percepts, moves: Moves) -> np.ndarray:
        self._pack()
        out = np.empty(len(ids))
        groups = np.stack([after.left, after.front, after.right], 1)
        m = moves
        _kernels.loops()[self.LOOP](
            self.xs, self.ys, self.rest, self.at, ids, m.x, m.y, m.heading, m.moved, groups, m.collided, m.reached,
            self.members[0].options, out,
        )  # fmt: skip
        return out


def _route_loop(xs, ys, rest, at, ids, x, y, heading, moved, after, collided, reached, options, out):
    # RouteEvaluator.evaluate for each robot, on robot ids[i]'s route: vertices at[k] .. at[k + 1] - 1.
    for i in range(out.shape[0]):
        lo, hi = at[ids[i]], at[ids[i] + 1]
        bx, by = x[i] - moved[i] * math.cos(heading[i]), y[i] - moved[i] * math.sin(heading[i])
        phi = remaining_along(xs, ys, rest, lo, hi, bx, by)
        phi_after = remaining_along(xs, ys, rest, lo, hi, x[i], y[i])
        out[i] = route_value(phi, phi_after, after[i], collided[i], reached[i], options)


#: (_paper_loop, _progress_loop, _route_loop), compiled or as Python.
_kernels = compiled.Kernels(
    globals(),
    ["_paper_loop", "_progress_loop", "_route_loop"],
    formulas=[
        signed_square,
        obstacle_distance,
        paper_value,
        implied_turn,
        progress_value,
        remaining_along,
        route_value,
    ],
)


def build_paper_evaluator(config: PaperEvaluatorConfig, context: PerceptContext) -> PaperEvaluator:
    return PaperEvaluator(config)


def build_progress_evaluator(config: ProgressConfig, context: PerceptContext) -> ProgressEvaluator:
    return ProgressEvaluator(config)


def build_route_evaluator(config: RouteConfig, context: PerceptContext) -> RouteEvaluator:
    """The evaluator over the world's oracle route: a world that knows its layout's route
    (`oracle_route`, the arena's and the generated world's)."""
    if not callable(getattr(context.world, "oracle_route", None)):
        raise ConfigError(
            f"evaluator route: the world {type(context.world).__name__} gives no oracle route; "
            "use an arena or generated world, or evaluator progress"
        )
    return RouteEvaluator(config, context.world)


@hookimpl
def opnav_register_evaluators():
    return [
        EvaluatorSpec(
            name="paper",
            factory=build_paper_evaluator,
            config=PaperEvaluatorConfig,
            goal_terms=("beta1", "beta2", "beta4"),
            summary="eq. 2-6: three cases by the nearest obstacle, beta = 0.65/0.36/0.72/0.44, V = -1 below d_min",
        ),
        EvaluatorSpec(
            name="progress",
            factory=build_progress_evaluator,
            config=ProgressConfig,
            goal_terms=("k", "goal_reward"),
            summary="not the paper's: progress towards the target per metre, goal bonus, V = -1 below d_min",
        ),
        EvaluatorSpec(
            name="route",
            factory=build_route_evaluator,
            config=RouteConfig,
            goal_terms=("k", "goal_reward"),
            summary="not the paper's: progress along the oracle's route per metre (training on known maps), goal bonus",
        ),
    ]
