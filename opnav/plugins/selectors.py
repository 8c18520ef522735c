"""Action selectors `greedy`, `greedy-unblocked`, `epsilon-greedy`, `random`, `sample`,
`sample-escape`, `sample-escape-shielded` and `sample-escape-lookahead`.

`greedy` takes the best action (ties broken at random) and is the default deployed policy;
`greedy-unblocked` (not the paper's) is greedy that never repeats a move already blocked
from the same position and heading: under Table I's aliasing a blocked straight move leaves
the percept and so the state unchanged, and plain greedy repeats it for ever;
`epsilon-greedy` explores uniformly with probability epsilon, which decays geometrically
to a floor; `random` ignores the values (the "better than random" baseline); `sample` (not
the paper's) draws from eq. 9 at T = 1, never annealed: the values are a policy's logits
(the `actor-critic` core's) and the draw is that policy's; `sample-escape` (not the paper's)
is `sample` with a stuck-recovery rule for deployment: once the robot is confined (the stuck
watch's test over a shorter window) it runs straight, turning one way at each blocked move,
for a set number of steps, then hands back to the policy; `sample-escape-shielded` (not the
paper's) is `sample-escape` that reads the percept and takes no move its sonar says is
blocked while another is safe (`Shield`), so it turns before it bumps;
`sample-escape-lookahead` (not the paper's) is `sample-escape-shielded` whose shield also
remembers the points it sensed over the last percepts and looks three moves ahead, and whose
escape turns before a wall rather than at it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np
from pydantic import Field

from opnav.core.batched import BatchedSelector, Uniforms
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, SelectorContext, SensingModel, World
from opnav.core.runner import confined
from opnav.core.specs import ComponentConfig, NoOptions, SelectorSpec
from opnav.core.types import Percept, Pose, StepResult
from opnav.geometry.clearance import point_segment_d2
from opnav.plugins.beams import sensed_points
from opnav.plugins.boltzmann import BatchedBoltzmann, Boltzmann, BoltzmannConfig, draw, draw_rows
from opnav.plugins.costmap import to_world
from opnav.plugins.drive import Move, moves_of


def argmax_set(values: np.ndarray) -> np.ndarray:
    """Uniform probabilities over the maxima of the last axis."""
    values = np.asarray(values, dtype=float)
    best = values == values.max(axis=-1, keepdims=True)
    return best / best.sum(axis=-1, keepdims=True)


class Greedy(ActionSelector):
    greedy_limit = True

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        return argmax_set(values)

    def select(self, values: np.ndarray) -> int:
        return draw(self.rng, self.probabilities(values).tolist())

    @classmethod
    def batched(cls, members: Sequence[Greedy]) -> BatchedGreedy | None:
        """None for a subclass that changes how it selects (greedy-unblocked's memory)."""
        return BatchedGreedy(members) if cls is Greedy else None


class BatchedGreedy(BatchedSelector):
    """`Greedy` for many robots: a draw over the maxima (ties at random), one uniform each."""

    def __init__(self, members: Sequence[Greedy]) -> None:
        super().__init__(members)
        self.uniforms = Uniforms([m.rng for m in members])

    def probabilities(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        return argmax_set(values)

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        weights = self.probabilities(ids, values)
        return draw_rows(self.uniforms.take(ids), weights)

    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return self.probabilities(ids, values)[np.arange(len(ids)), actions]


class GreedyUnblocked(Greedy):
    """Greedy over the actions whose move has not yet been blocked from where the robot stands.

    A blocked move leaves the robot in place with the new heading (`StepResult`): the
    selector remembers the headings blocked at that position, learnt from `after_step`, and
    excludes every action that would try one of them again until the robot has moved. With
    every action excluded it takes the widest turn, which brings new headings into reach.
    Where nothing has been blocked it is exactly greedy, with the same random draws.
    """

    def __init__(self, turns: tuple[float, ...], rng: np.random.Generator) -> None:
        super().__init__(rng)
        self.turns = turns
        widest = max(abs(t) for t in turns)
        self.widest = [a for a, t in enumerate(turns) if abs(t) == widest]
        self.begin_episode()
        self.masked_steps = 0  # selections that excluded a blocked move, over the selector's life

    def begin_episode(self) -> None:
        self.pose: Pose | None = None  # where the robot stands, once it has moved
        self.blocked: list[float] = []  # headings blocked at `pose`

    def after_step(self, action: int, result: StepResult) -> None:
        here = result.pose
        if self.pose is None or (here.x, here.y) != (self.pose.x, self.pose.y):
            self.blocked = []
        self.pose = here
        if result.collided:
            self.blocked.append(here.heading)

    def allowed(self) -> list[int]:
        if not self.blocked:
            return list(range(len(self.turns)))
        heading = self.pose.heading
        free = [
            a
            for a, turn in enumerate(self.turns)
            if all(abs(math.remainder(heading + turn - b, math.tau)) > 1e-9 for b in self.blocked)
        ]
        return free or self.widest

    def select(self, values: np.ndarray) -> int:
        allowed = self.allowed()
        if len(allowed) == len(self.turns):
            return super().select(values)
        self.masked_steps += 1
        sub = np.asarray(values, dtype=float)[allowed]
        best = [a for a, v in zip(allowed, sub.tolist(), strict=True) if v == sub.max()]
        return best[0] if len(best) == 1 else best[int(self.rng.integers(len(best)))]

    def report(self) -> dict[str, float]:
        return {"masked_steps": self.masked_steps}


class EpsilonGreedyConfig(ComponentConfig):
    epsilon: float = Field(0.1, ge=0, le=1, description="initial exploration probability")
    decay: float = Field(1.0, gt=0, le=1, description="epsilon is multiplied by this after each selection")
    epsilon_min: float = Field(0.0, ge=0, le=1, description="exploration floor")


class EpsilonGreedy(Greedy):
    greedy_limit = True

    def __init__(self, config: EpsilonGreedyConfig, rng: np.random.Generator) -> None:
        super().__init__(rng)
        self.epsilon, self.decay, self.floor = config.epsilon, config.decay, config.epsilon_min

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        n = np.shape(values)[-1]
        return (1.0 - self.epsilon) * argmax_set(values) + self.epsilon / n

    def select(self, values: np.ndarray) -> int:
        action = draw(self.rng, self.probabilities(values).tolist())
        self.epsilon = max(self.floor, self.epsilon * self.decay)
        return action

    def report(self) -> dict[str, float]:
        return {"epsilon": round(self.epsilon, 9)}

    @classmethod
    def batched(cls, members: Sequence[EpsilonGreedy]) -> BatchedEpsilonGreedy | None:
        if cls is not EpsilonGreedy or len({(m.decay, m.floor) for m in members}) != 1:
            return None
        return BatchedEpsilonGreedy(members)


class BatchedEpsilonGreedy(BatchedGreedy):
    """`EpsilonGreedy` for many robots, each with its own epsilon, decayed per selection."""

    def __init__(self, members: Sequence[EpsilonGreedy]) -> None:
        super().__init__(members)
        self.decay, self.floor = members[0].decay, members[0].floor
        self.epsilon = np.array([m.epsilon for m in members], dtype=float)

    def probabilities(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        # EpsilonGreedy.probabilities in its order of operations, a column of epsilons.
        epsilon = self.epsilon[ids, None]
        return (1.0 - epsilon) * argmax_set(values) + epsilon / values.shape[-1]

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        actions = super().select(ids, values)
        self.epsilon[ids] = np.maximum(self.floor, self.epsilon[ids] * self.decay)
        return actions

    def sync(self, ids: np.ndarray) -> None:
        for k in ids.tolist():
            self.members[k].epsilon = float(self.epsilon[k])


class Uniform(ActionSelector):
    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        return np.full(values.shape, 1.0 / values.shape[-1])

    def select(self, values: np.ndarray) -> int:
        return int(self.rng.integers(np.shape(values)[-1]))

    @classmethod
    def batched(cls, members: Sequence[Uniform]) -> BatchedUniform | None:
        return BatchedUniform(members) if cls is Uniform else None


class BatchedUniform(BatchedSelector):
    """`Uniform` for many robots: `rng.integers` per robot, which cannot be drawn ahead."""

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        members = self.members
        return np.array([members[k].select(row) for k, row in zip(ids.tolist(), values, strict=True)], dtype=np.int64)

    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return np.full(len(ids), 1.0 / values.shape[-1])


class Sample(Boltzmann):
    """Eq. 9 at T = 1 at every clock: p(a | s) = exp(v_a) / sum_b exp(v_b), the softmax of the values."""

    greedy_limit = False

    def __init__(self, rng: np.random.Generator) -> None:
        super().__init__(BoltzmannConfig(t0=1.0), rng)
        self.power = 0.0  # T = T0 t^0 = 1: no annealing, the policy's own distribution

    @classmethod
    def batched(cls, members: Sequence[Boltzmann]) -> BatchedBoltzmann | None:
        """Eq. 9's batched form with the schedule T0 = 1, t^0."""
        return BatchedBoltzmann(members) if cls is Sample else None


class EscapeConfig(ComponentConfig):
    window: int = Field(
        50, ge=2, description="confined: the last `window` positions lie within `radius` of their centroid"
    )
    radius: float = Field(0.5, gt=0, description="... of their centroid (m)")
    escape_steps: int = Field(60, ge=1, description="steps of the straight run taken once confined")
    temperature: float = Field(0.5, gt=0, description="eq. 9's T of the draws between escapes (1: the policy's own)")


class SampleEscape(Sample):
    """`Sample` with a stuck-recovery rule: a reactive policy's loops (circling in a room,
    dithering at a dead end) are broken by a run it would not take.

    Every 10 steps, once `window` positions are known, the selector asks the stuck watch's
    test (`opnav.core.runner.confined`) of them. Confined, it takes `escape_steps` actions of
    its own: the straightest move (of those, the one that advances most), and the widest turn
    to one side (drawn once per escape; of those, the one that advances least: a differential
    drive's turn in place) after each blocked one; then the positions are forgotten and eq. 9
    at T = 1 draws again.
    The runner's stuck watch (`procedure.stuck_window`) still ends an episode that stays put.
    """

    def __init__(self, config: EscapeConfig, moves: Sequence[Move], rng: np.random.Generator) -> None:
        super().__init__(rng)
        self.t0 = self.temperature = config.temperature
        self.window, self.radius, self.escape_steps = config.window, config.radius, config.escape_steps
        straightest = min(abs(m.turn) for m in moves)
        self.straight = max(
            (a for a, m in enumerate(moves) if abs(m.turn) == straightest), key=lambda a: moves[a].advance
        )
        widest = max(abs(m.turn) for m in moves)
        sides: dict[float, int] = {}  # each way's widest turn that advances least, the first of equals
        for a, m in enumerate(moves):
            way = math.copysign(1.0, m.turn)
            if abs(m.turn) == widest and (way not in sides or m.advance < moves[sides[way]].advance):
                sides[way] = a
        self.sides = sorted(sides.values())
        self.escapes = 0  # escapes taken over the selector's life
        self.begin_episode()

    def begin_episode(self) -> None:
        self.positions: deque[tuple[float, float]] = deque(maxlen=self.window)
        self.left = 0  # steps of the current escape still to take
        self.side = self.straight
        self.collided = False
        self.steps = 0

    def after_step(self, action: int, result: StepResult) -> None:
        self.positions.append((result.pose.x, result.pose.y))
        self.collided = result.collided
        self.steps += 1

    def select(self, values: np.ndarray) -> int:
        watch = not self.left and self.steps % 10 == 0 and len(self.positions) == self.window
        if watch and confined(list(self.positions), self.window, self.radius):
            self.left, self.escapes = self.escape_steps, self.escapes + 1
            self.side = self.sides[int(self.rng.integers(len(self.sides)))]
        if not self.left:
            return self.draw(values)
        self.left -= 1
        if not self.left:
            self.positions.clear()
        return self.run()

    def draw(self, values: np.ndarray) -> int:
        """A selection between escapes: eq. 9 at the selector's temperature."""
        return super().select(values)

    def run(self) -> int:
        """A move of the escape: straight, the drawn side after a blocked move."""
        return self.side if self.collided else self.straight

    def report(self) -> dict[str, float]:
        return {**super().report(), "escapes": self.escapes}


class Shield:
    """Which moves the robot's own sensing says are blocked: a move (`opnav.plugins.drive.Move`:
    the paper's turn, then `step_length` ahead; a differential drive's command for one period)
    is unsafe when a sensed obstacle point (`opnav.plugins.beams.sensed_points`) lies within the
    robot's radius plus `margin` of the segment its centre sweeps. Only what a beam hit is
    seen: a corner between two beams is not, and a differential drive's arc is taken as its
    chord.

    Two options look further (`sample-escape-lookahead`; the plain shield has neither):
    - `memory`: the points sensed over the last `memory` percepts are kept in the world frame,
      placed by the robot's pose when each was read (its odometry, exact here), so a corner
      seen a few steps ago and now between two beams is still avoided;
    - `depth`: a move's clearance is the least along its best continuation of `depth` moves
      in all (each one of the world's moves), so a move
      into a pocket where every next move is blocked counts as blocked: with the paper's
      moves a robot turns in place only by a blocked move.
    With either, points farther than `reach` m from the robot are not measured (farther
    than `margin` from every move looked at, and from a straight run `ahead` m beyond one
    step, `run`), and a move's clearance beyond that is inf."""

    def __init__(
        self, world: World, sensor: SensingModel, margin: float, memory: int = 0, depth: int = 1, ahead: float = 0.0
    ) -> None:
        self.moves = moves = moves_of(world)
        self.turns, self.step = [m.turn for m in moves], max(m.advance for m in moves)
        advance, direction = np.array([[m.advance, m.direction] for m in moves]).T
        self.ends = (advance[:, None] * np.stack([np.cos(direction), np.sin(direction)], axis=1)).tolist()
        angles = np.asarray(sensor.angles, dtype=float)
        self.cos, self.sin, self.max_range = np.cos(angles), np.sin(angles), float(sensor.max_range)
        self.radius, self.margin, self.depth = float(world.robot_radius), margin, depth
        self.remembered: deque[np.ndarray] = deque(maxlen=max(memory, 1))
        self.memory, self.ahead = memory, ahead
        looks = memory > 0 or depth > 1 or ahead > 0
        self.reach = self.radius + max(depth * self.step, self.step + ahead) + margin if looks else math.inf
        self.near: list[list[float]] = []  # the points the last `clearances` measured, robot frame

    def forget(self) -> None:
        """A new episode: nothing sensed is remembered."""
        self.remembered.clear()

    def clearances(self, percept: Percept, pose: Pose | None = None) -> np.ndarray:
        """Each move's least distance from its swept disc to a sensed point (inf: none sensed
        within `reach`); with `depth` > 1, along its best continuation, where any move has a
        safe one (else each move's own). `pose` (the robot's, when `percept` was read) places
        the remembered points; it is needed only with `memory`."""
        points = sensed_points(percept.ranges, self.cos, self.sin, self.max_range, self.radius)
        if self.memory:
            assert pose is not None, "a shield with memory places its points by the robot's pose"
            points = self.recall(points, pose)
        if math.isfinite(self.reach):
            points = points[np.hypot(points[:, 0], points[:, 1]) < self.reach]
        self.near = near = points.tolist()
        if not near:
            return np.full(len(self.ends), np.inf)
        clear = np.array([self.swept(near, 0.0, 0.0, ex, ey) for ex, ey in self.ends])
        if self.depth == 1:
            return clear
        ahead = np.array(
            [
                min(c, self.continued(near, ex, ey, turn, self.depth - 1)) if c > self.margin else c
                for c, (ex, ey), turn in zip(clear, self.ends, self.turns, strict=True)
            ]
        )
        return ahead if (ahead > self.margin).any() else clear

    def recall(self, points: np.ndarray, pose: Pose) -> np.ndarray:
        """`points` (robot frame, at `pose`) remembered in the world frame; every point of the
        last `memory` percepts, in the robot frame at `pose`."""
        self.remembered.append(to_world(pose.x, pose.y, pose.heading, points))
        world = np.concatenate(self.remembered)
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        dx, dy = world[:, 0] - pose.x, world[:, 1] - pose.y
        return np.stack([c * dx + s * dy, c * dy - s * dx], axis=1)

    def run(self, direction: float) -> float:
        """The clearance of a straight run `ahead` m beyond one step, `direction` rad from the
        heading, from the points the last `clearances` measured (inf: none)."""
        if not self.near:
            return math.inf
        length = self.step + self.ahead
        return self.swept(self.near, 0.0, 0.0, length * math.cos(direction), length * math.sin(direction))

    def swept(self, points: list[list[float]], x: float, y: float, ex: float, ey: float) -> float:
        """The least distance from the disc swept from (x, y) to (x + ex, y + ey) to `points`."""
        return math.sqrt(min(point_segment_d2(px, py, x, y, ex, ey) for px, py in points)) - self.radius

    def continued(self, points: list[list[float]], x: float, y: float, heading: float, moves: int) -> float:
        """The best clearance over `moves` more moves from (x, y) heading `heading`: the best
        move's least of its own clearance and its continuation's."""
        best = -math.inf
        for move in self.moves:
            along = heading + move.direction
            ex, ey = move.advance * math.cos(along), move.advance * math.sin(along)
            c = self.swept(points, x, y, ex, ey)
            if moves > 1 and c > best:
                c = min(c, self.continued(points, x + ex, y + ey, heading + move.turn, moves - 1))
            best = max(best, c)
        return best


class ShieldedEscapeConfig(EscapeConfig):
    margin: float = Field(
        0.05, ge=0, description="m: a move whose swept disc comes this close to a sensed obstacle is not taken"
    )


class ShieldedEscape(SampleEscape):
    """`sample-escape` that turns before it bumps: it reads each percept (`perceive`) and
    takes no move its `Shield` calls unsafe while another is safe. Between escapes eq. 9
    draws among the safe moves (their probabilities renormalized: the unsafe ones' values
    are set to -inf, one uniform number per draw as before), among all where none is safe;
    the escape runs straight while that is safe, else turns to its drawn side (a blocked
    turn turns the robot in place, always the same way, until straight is safe)."""

    def __init__(self, config: ShieldedEscapeConfig, world: World, sensor: SensingModel, rng: np.random.Generator):
        self.world, self.shield = world, self.shield_of(config, world, sensor)
        super().__init__(config, self.shield.moves, rng)
        self.clear = np.full(len(world.actions), np.inf)
        self.shielded = 0  # selections whose draw excluded an unsafe move, over the selector's life

    def shield_of(self, config: ShieldedEscapeConfig, world: World, sensor: SensingModel) -> Shield:
        return Shield(world, sensor, config.margin)

    def begin_episode(self) -> None:
        super().begin_episode()
        self.shield.forget()

    def perceive(self, percept: Percept) -> None:
        self.clear = self.shield.clearances(percept, self.world.pose if self.shield.memory else None)

    def draw(self, values: np.ndarray) -> int:
        safe = self.clear > self.shield.margin
        if safe.all():
            return super().draw(values)
        if not safe.any():
            return super().draw(values)
        self.shielded += 1
        return super().draw(np.where(safe, values, -np.inf))

    def run(self) -> int:
        unsafe = self.collided or self.clear[self.straight] <= self.shield.margin
        return self.side if unsafe else self.straight

    def report(self) -> dict[str, float]:
        return {**super().report(), "shielded": self.shielded}


class LookaheadEscapeConfig(ShieldedEscapeConfig):
    memory: int = Field(20, ge=0, description="percepts whose sensed points the shield keeps (placed by the pose)")
    depth: int = Field(
        3, ge=1, le=4, description="moves looked ahead: a move is safe when it has a safe continuation of this many"
    )
    run_ahead: float = Field(
        0.35, ge=0, description="m beyond the next step: the escape runs straight while a run this much longer is safe"
    )


class LookaheadEscape(ShieldedEscape):
    """`sample-escape-shielded` whose shield remembers what it sensed and looks `depth` moves
    ahead (`Shield`'s `memory` and `depth`: a move into a pocket it cannot leave without a
    bump is unsafe), and whose escape turns early: it runs straight while a straight run
    `run_ahead` m longer than the step would be safe (`Shield.run`: a wall beside the robot
    does not turn it, one ahead does); else it takes its drawn side where that is safe, else
    the safe move turned farthest to that side, and only where none is safe the side move (a
    bump, the paper robot's one way to turn in place)."""

    def shield_of(self, config: ShieldedEscapeConfig, world: World, sensor: SensingModel) -> Shield:
        assert isinstance(config, LookaheadEscapeConfig)
        return Shield(world, sensor, config.margin, config.memory, config.depth, config.run_ahead)

    def run(self) -> int:
        clear, margin, turns = self.clear, self.shield.margin, self.shield.turns
        run = self.shield.run(self.shield.moves[self.straight].direction)
        straight = clear[self.straight] > margin and run > margin
        if straight and not self.collided:
            return self.straight
        if clear[self.side] > margin:
            return self.side
        safe = np.flatnonzero(clear > margin).tolist()
        if not safe:
            return self.side
        toward = math.copysign(1.0, turns[self.side])
        return max(safe, key=lambda a: toward * turns[a])


def build_greedy(config: NoOptions, context: SelectorContext) -> Greedy:
    return Greedy(context.rng)


def build_greedy_unblocked(config: NoOptions, context: SelectorContext) -> GreedyUnblocked:
    return GreedyUnblocked(context.turns, context.rng)


def build_epsilon_greedy(config: EpsilonGreedyConfig, context: SelectorContext) -> EpsilonGreedy:
    return EpsilonGreedy(config, context.rng)


def build_random(config: NoOptions, context: SelectorContext) -> Uniform:
    return Uniform(context.rng)


def build_sample(config: NoOptions, context: SelectorContext) -> Sample:
    return Sample(context.rng)


def build_sample_escape(config: EscapeConfig, context: SelectorContext) -> SampleEscape:
    return SampleEscape(config, moves_of(context.world), context.rng)


def build_shielded_escape(config: ShieldedEscapeConfig, context: SelectorContext) -> ShieldedEscape:
    return ShieldedEscape(config, context.world, context.sensor, context.rng)


def build_lookahead_escape(config: LookaheadEscapeConfig, context: SelectorContext) -> LookaheadEscape:
    return LookaheadEscape(config, context.world, context.sensor, context.rng)


@hookimpl
def opnav_register_selectors():
    return [
        SelectorSpec(
            name="greedy", factory=build_greedy, config=NoOptions, summary="argmax, ties at random (evaluation)"
        ),
        SelectorSpec(
            name="greedy-unblocked",
            factory=build_greedy_unblocked,
            config=NoOptions,
            summary="not the paper's: greedy that never repeats a move blocked from the same position (deployment)",
        ),
        SelectorSpec(
            name="epsilon-greedy",
            factory=build_epsilon_greedy,
            config=EpsilonGreedyConfig,
            summary="argmax, uniform exploration with probability epsilon (geometric decay to a floor)",
        ),
        SelectorSpec(
            name="random",
            factory=build_random,
            config=NoOptions,
            summary="uniform over actions, ignores values (baseline)",
        ),
        SelectorSpec(
            name="sample",
            factory=build_sample,
            config=NoOptions,
            summary="not the paper's: softmax of the values at T = 1, no annealing (a policy's logits)",
        ),
        SelectorSpec(
            name="sample-escape",
            factory=build_sample_escape,
            config=EscapeConfig,
            summary="not the paper's: sample, and a straight run out of any loop that confines the robot (deployment)",
        ),
        SelectorSpec(
            name="sample-escape-shielded",
            factory=build_shielded_escape,
            config=ShieldedEscapeConfig,
            summary="not the paper's: sample-escape that takes no move its sonar says is blocked (deployment)",
        ),
        SelectorSpec(
            name="sample-escape-lookahead",
            factory=build_lookahead_escape,
            config=LookaheadEscapeConfig,
            summary="not the paper's: sample-escape-shielded remembering what it sensed, 3 moves ahead (deployment)",
        ),
    ]
