"""Batched lockstep mode: many seeds of one config at once, vectorized over the robots.

`run_batched(resolved, registry, seeds)` gives, for each seed, the `Outcome` that
`opnav.core.runner.train` gives for that seed alone: the same episodes (identical
`episodes.jsonl` records), trajectories and learned Q table. Rounds are lockstep: every robot
runs round i (Sec. III-F, Steps 2-7) in the same loop, one vectorized step for all robots at
a time; a robot whose round has ended (goal, budget) leaves the loop, and round i + 1 starts
when every robot has finished round i, so each robot's round boundaries are its own.

The same numbers, by construction:

- each seed's components are built by `runner.build`, so every robot has its own streams of
  `runner.slot_streams`; selections consume each selector's generator one uniform number per
  draw, exactly as `opnav.plugins.boltzmann.draw` does (pre-drawn in blocks, which gives the
  same numbers in the same order);
- every formula on the per-step path is the component's own scalar formula or its twin in
  `opnav.experiments.batch_kernels`, tested bit for bit against it;
- a collision is the world's decision: the swept disc's distance to the obstacle segments
  decides the moves that clear every obstacle, or overlap one, by more than `CLEARANCE`
  (far above rounding, so pymunk's test and this one cannot disagree there; the tests check
  them against each other), and the world's own pymunk query decides the few in between;
- what happens once per round (the tendency cell's entropy and deletions, the selector's
  report) is done by each seed's own components, whose Q tables are views of the batched
  one.

Supported: the paper's tabular pipeline (`SUPPORTED`). Anything else is a ConfigError naming
the component, and the caller runs those seeds one by one.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from pydantic import ValidationError

from opnav.core.config import Resolved, RunConfig
from opnav.core.errors import ConfigError, OpnavError
from opnav.core.metrics import summarize
from opnav.core.registry import Registry
from opnav.core.runner import (
    Components,
    Episode,
    Outcome,
    RunContext,
    _confined,
    build,
    optimal_length,
)
from opnav.core.types import EpisodeStats
from opnav.experiments import batch_kernels as bk
from opnav.plugins.arena import _OBSTACLE, Arena
from opnav.plugins.boltzmann import Boltzmann
from opnav.plugins.evaluation import PaperEvaluator, ProgressEvaluator
from opnav.plugins.q_learning import TabularCore
from opnav.plugins.selectors import EpsilonGreedy, Greedy, Uniform, argmax_set
from opnav.plugins.sigmoid_q import SigmoidQ
from opnav.plugins.sonar import Sonar16
from opnav.plugins.table1 import Table1

#: slot -> the components batched mode runs.
SUPPORTED: dict[str, tuple[str, ...]] = {
    "world": ("arena",),
    "sensor": ("sonar-16",),
    "state_editor": ("table1", "table1-signed"),
    "tendency": ("entropy", "none"),
    "evaluator": ("paper", "progress"),
    "learner": ("sigmoid-q", "q-learning"),
    "selector": ("boltzmann", "epsilon-greedy", "greedy", "random"),
}

#: Moves whose swept disc passes more than CLEARANCE (m) clear of touching an obstacle, or
#: overlaps one by more than that, are decided by geometry; pymunk decides the rest. The
#: two tests can disagree only where rounding decides (~1e-15 m on arenas of metres).
CLEARANCE = 1e-7

#: Uniform numbers pre-drawn per robot and refill.
_BLOCK = 1024


def check_supported(resolved: Resolved) -> None:
    """Raise ConfigError naming the first component batched mode cannot run."""
    for slot, names in SUPPORTED.items():
        name = resolved.components[slot][0].spec.name
        if name not in names:
            raise ConfigError(
                f"batched mode does not support {slot} '{name}' (supported: {', '.join(names)}); run these seeds one "
                "by one"
            )
    options = resolved.components["evaluator"][1]
    if getattr(options, "d_obs", "min") != "min":
        raise ConfigError("batched mode does not support evaluator.d_obs = 'front'; run these seeds one by one")
    if resolved.run.procedure.deploy != "greedy":
        raise ConfigError(
            f"batched mode deploys greedy only (procedure.deploy = '{resolved.run.procedure.deploy}'); "
            "run these seeds one by one"
        )


def run_batched(resolved: Resolved, registry: Registry, seeds: Sequence[int]) -> list[Outcome]:
    """Train and evaluate `resolved` once per seed, all seeds in lockstep (see module doc).

    Returns one Outcome per seed, in order, equal in its episodes, trajectories and
    checkpoint to `runner.train` with that seed. The run lifecycle hooks are called for
    every seed, as `train` calls them.
    """
    check_supported(resolved)
    if not seeds:
        return []
    runs = [_with_seed(resolved, seed) for seed in seeds]
    comps = [build(run, registry) for run in runs]
    optimal = optimal_length(comps[0].world)  # the world does not depend on the seed
    proc = resolved.run.procedure
    hook = registry.pm.hook
    contexts = [RunContext(run, comp, None) for run, comp in zip(runs, comps)]
    for context in contexts:
        hook.opnav_run_start(run=context)
    episodes: list[list[EpisodeStats]] = [[] for _ in seeds]
    trajectories: list[dict[str, list]] = [{} for _ in seeds]
    batch = _Batch(comps, list(seeds))
    training = _Lanes.of([c.selector for c in comps])
    complete = False
    t0 = time.perf_counter()

    def finished(k: int, ep: Episode, key: str) -> None:
        episodes[k].append(ep.stats)
        trajectories[k][key] = ep.trajectory
        hook.opnav_episode_end(run=contexts[k], stats=ep.stats)

    try:
        robots = np.arange(len(seeds))
        for i in range(1, proc.episodes + 1):
            still = []
            for k, ep in zip(robots.tolist(), batch.episode(robots, np.full(len(robots), i), True, training)):
                finished(k, ep, "first" if i == 1 else "last")
                if not (proc.stop_at_convergence and ep.stats.extras.get("max_dq", math.inf) < proc.epsilon):
                    still.append(k)
            robots = np.array(still, dtype=np.int64)
            if not len(robots):
                break
        if proc.evaluate:
            everyone = np.arange(len(seeds))
            index = np.array([len(e) + 1 for e in episodes])
            evaluation = _Lanes.of([c.evaluation_selector for c in comps])
            window = {"stuck_window": proc.stuck_window, "stuck_radius": proc.stuck_radius}
            for k, ep in enumerate(batch.episode(everyone, index, False, evaluation, **window)):
                finished(k, ep, "eval")
        complete = True
    finally:
        wall = time.perf_counter() - t0
        outcomes = []
        for k, (run, comp) in enumerate(zip(runs, comps)):
            summary = summarize(
                episodes[k], comp.world.max_steps, proc.epsilon, optimal, complete=complete, wall_s=wall
            )
            kept = {key: [tuple(p) for p in poses.tolist()] for key, poses in trajectories[k].items()}
            outcome = Outcome(run, episodes[k], kept, summary, comp.learner.state_dict())
            outcomes.append(outcome)
            hook.opnav_run_end(run=contexts[k], outcome=outcome)
            comp.world.close()
    return outcomes


def _with_seed(resolved: Resolved, seed: int) -> Resolved:
    try:
        run = RunConfig.model_validate({**resolved.run.model_dump(), "seed": seed})
    except ValidationError as exc:
        raise ConfigError(f"seed {seed!r}: {exc.errors()[0]['msg'].lower()}") from None
    return Resolved(run, resolved.components)


# ---------------------------------------------------------------- random numbers


class _Uniforms:
    """Each robot's `rng.random()` stream, pre-drawn `_BLOCK` numbers at a time.

    `Generator.random(n)` gives the numbers of n calls to `Generator.random()`, in order;
    the numbers drawn ahead are used by the robot's later selections, across rounds.
    """

    def __init__(self, rngs: list[np.random.Generator]) -> None:
        self.rngs = rngs
        self.buf = np.stack([rng.random(_BLOCK) for rng in rngs])
        self.pos = np.zeros(len(rngs), dtype=np.int64)

    def take(self, ids: np.ndarray) -> np.ndarray:
        """One number for each robot of `ids` (distinct robots)."""
        pos = self.pos[ids]
        u = self.buf[ids, pos]
        pos += 1
        self.pos[ids] = pos
        for k in ids[pos == _BLOCK].tolist():
            self.buf[k] = self.rngs[k].random(_BLOCK)
            self.pos[k] = 0
        return u


# ---------------------------------------------------------------- selectors


class _Lanes(ABC):
    """One selector per robot, run together: `select` and `probability` for the robots `ids`,
    with `values` holding one row of action values per robot of `ids`."""

    draws_uniforms = True

    @staticmethod
    def of(selectors: list) -> _Lanes:
        """The lanes of the selectors' type (one of SUPPORTED's, all of the same config)."""
        lanes = {
            Boltzmann: _BoltzmannLanes,
            EpsilonGreedy: _EpsilonGreedyLanes,
            Greedy: _GreedyLanes,
            Uniform: _UniformLanes,
        }
        return lanes[type(selectors[0])](selectors)

    def __init__(self, selectors: list) -> None:
        self.selectors = selectors
        # Only selectors whose every draw is one `rng.random()` may draw ahead.
        self.uniforms = _Uniforms([s.rng for s in selectors]) if self.draws_uniforms else None

    @abstractmethod
    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        """`selector.select(values)` for each robot (advances its clock)."""

    @abstractmethod
    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """`selector.probability(values, action)` for each robot, at its current clock."""

    def sync(self, k: int) -> None:
        """Leave robot k's selector as its own `select` calls would have (for its report and
        the end-of-round policy)."""


class _BoltzmannLanes(_Lanes):
    """`Boltzmann`: eq. 9 at each robot's temperature T = T0 t^(-1/phi)."""

    def __init__(self, selectors: list[Boltzmann]) -> None:
        super().__init__(selectors)
        first = selectors[0]
        self.t0, self.phi, self.t_min = first.t0, first.phi, first.t_min
        self.t = np.array([s.t for s in selectors], dtype=np.int64)
        self.temperature = np.array([s.temperature for s in selectors], dtype=float)
        self.last: tuple[np.ndarray | None, np.ndarray, np.ndarray] = (None, np.empty(0), np.empty(0))

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        temperature = bk.boltzmann_temperature(self.t[ids], self.t0, self.phi, self.t_min)
        self.temperature[ids] = temperature
        self.t[ids] += 1
        weights = bk.boltzmann_weights(values, temperature)
        totals = bk.row_sums(weights)
        # The learner asks for the probability of these very values next (eq. 8's p(t)).
        self.last = (values, weights, totals)
        return bk.draw_rows(self.uniforms.take(ids), weights, totals)

    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        seen, weights, totals = self.last
        if values is not seen:
            weights = bk.boltzmann_weights(values, self.temperature[ids])
            totals = bk.row_sums(weights)
        return weights[np.arange(len(ids)), actions] / totals

    def sync(self, k: int) -> None:
        self.selectors[k].t = int(self.t[k])
        self.selectors[k].temperature = float(self.temperature[k])


class _GreedyLanes(_Lanes):
    """`Greedy`: a draw over the maxima (ties at random)."""

    def probabilities(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        return argmax_set(values)

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        weights = self.probabilities(ids, values)
        return bk.draw_rows(self.uniforms.take(ids), weights, bk.row_sums(weights))

    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return self.probabilities(ids, values)[np.arange(len(ids)), actions]


@dataclass
class _Epsilons:
    epsilon: np.ndarray


class _EpsilonGreedyLanes(_GreedyLanes):
    """`EpsilonGreedy`: each robot with its own epsilon, decayed per selection."""

    def __init__(self, selectors: list[EpsilonGreedy]) -> None:
        super().__init__(selectors)
        self.decay, self.floor = selectors[0].decay, selectors[0].floor
        self.epsilon = np.array([s.epsilon for s in selectors], dtype=float)

    def probabilities(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        # EpsilonGreedy.probabilities broadcasts: given a column of the robots' epsilons, it
        # gives each row what that robot's selector gives.
        return EpsilonGreedy.probabilities(_Epsilons(self.epsilon[ids, None]), values)

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        actions = super().select(ids, values)
        self.epsilon[ids] = np.maximum(self.floor, self.epsilon[ids] * self.decay)
        return actions

    def sync(self, k: int) -> None:
        self.selectors[k].epsilon = float(self.epsilon[k])


class _UniformLanes(_Lanes):
    """`Uniform` (`random`): `rng.integers` per robot, which cannot be drawn ahead."""

    draws_uniforms = False

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.array([self.selectors[k].select(row) for k, row in zip(ids.tolist(), values)], dtype=np.int64)

    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return self.selectors[0].probabilities(values)[np.arange(len(ids)), actions]


# ---------------------------------------------------------------- learners


class _Tables:
    """The robots' Q tables as one (robots, states, actions) array.

    Each robot's learning core keeps working on its own slice (a view), so its `forget`,
    `values` and `state_dict` see the batched updates.
    """

    def __init__(self, learners: list[TabularCore]) -> None:
        self.learners = learners
        self.q = np.stack([learner.q for learner in learners])
        for learner, table in zip(learners, self.q):
            learner.q = table
        first = learners[0]
        self.eta = first.eta
        self.sigmoid = isinstance(first, SigmoidQ)
        self.solve = self.sigmoid and first.solve
        self.alpha = None if self.sigmoid else first.alpha

    def update(
        self,
        ids: np.ndarray,
        rows: np.ndarray,
        states: np.ndarray,
        actions: np.ndarray,
        values: np.ndarray,
        next_states: np.ndarray,
        done: np.ndarray,
        selector: _Lanes,
    ) -> np.ndarray:
        """`learner.update(Transition(...), selector)` for each robot (eq. 7); returns |dQ|.

        `rows` are Q(s(t), .) of each robot before the update.
        """
        # TabularCore.target: V + eta max_a Q(s(t+1), a), or V at a terminal transition.
        target = np.where(done, values, values + self.eta * self.q[ids, next_states].max(axis=1))
        lanes = np.arange(len(ids))
        old = rows[lanes, actions]
        if self.sigmoid:
            g = self._rate(ids, rows, old, actions, target, selector)
            new = (1.0 - g) * old + g * target
        else:
            new = old + self.alpha * (target - old)
        self.q[ids, states, actions] = new
        return np.abs(new - old)

    def _rate(
        self,
        ids: np.ndarray,
        rows: np.ndarray,
        q_now: np.ndarray,
        actions: np.ndarray,
        target: np.ndarray,
        selector: _Lanes,
    ) -> np.ndarray:
        """`SigmoidQ.rate` for each robot: eq. 8's gamma(p) with p from the selector."""
        lanes = np.arange(len(ids))
        p_now = selector.probability(ids, rows, actions)
        usable = p_now > 0.0
        p_now = np.where(usable, p_now, 1.0)

        def p_after(g: np.ndarray | float) -> np.ndarray:
            moved = rows.copy()
            moved[lanes, actions] = (1.0 - g) * q_now + g * target
            return selector.probability(ids, moved, actions)

        if not self.solve:
            g = bk.gamma(p_now, p_after(0.5))
        else:
            lo, hi = np.zeros(len(ids)), np.ones(len(ids))
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                up = mid - bk.gamma(p_now, p_after(mid)) > 0
                hi = np.where(up, mid, hi)
                lo = np.where(up, lo, mid)
            g = 0.5 * (lo + hi)
        return np.where(usable, g, 0.5)


# ---------------------------------------------------------------- world, sensor, state, V


class _Arena:
    """`Arena.step` and `Sonar16.sense` for many robots in one arena (Sec. III-A, III-B)."""

    def __init__(self, world: Arena, sensor: Sonar16) -> None:
        self.world = world
        self.turns = np.asarray(world.actions)
        self.goal = world.goal
        self.angles = sensor.angles
        self.groups = [list(g) for g in sensor.groups]
        self.lo, self.hi = sensor.min_range, sensor.max_range

    def move(
        self, x: np.ndarray, y: np.ndarray, heading: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, heading, collided, reached) after each robot's action."""
        w = self.world
        heading = bk.exact(math.remainder, heading + self.turns[actions], math.tau)
        nx = x + w.step_length * bk.exact(math.cos, heading)
        ny = y + w.step_length * bk.exact(math.sin, heading)
        collided = self._blocked(x, y, nx, ny)
        nx = np.where(collided, x, nx)
        ny = np.where(collided, y, ny)
        gx, gy = self.goal
        reached = ~collided & (bk.exact(math.hypot, gx - nx, gy - ny) <= w.goal_radius)
        return nx, ny, heading, collided, reached

    def _blocked(self, x: np.ndarray, y: np.ndarray, nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
        """Arena.step's pymunk swept-disc query, asked only where the geometry is not clear."""
        w = self.world
        clear = bk.clearance_many(w.caster.s, x, y, nx, ny, w.robot_radius, CLEARANCE)
        if clear is None:
            clear = np.zeros(len(x), dtype=np.int8)
        blocked = clear < 0
        ask = np.flatnonzero(clear == 0)
        query = w.space.segment_query_first
        r = w.robot_radius
        for k, x0, y0, x1, y1 in zip(
            ask.tolist(), x[ask].tolist(), y[ask].tolist(), nx[ask].tolist(), ny[ask].tolist()
        ):
            blocked[k] = query((x0, y0), (x1, y1), r, _OBSTACLE) is not None
        return blocked

    def sense(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray) -> bk.Percepts:
        r = self.world.robot_radius
        lo, hi = self.lo, self.hi
        d = self.world.caster.cast_many(x, y, heading[:, None] + self.angles, hi + r) - r
        ranges = np.where(d < lo, lo, np.where(d > hi, hi, d))
        left, front, right = (ranges[:, g].min(axis=1) for g in self.groups)
        gx, gy = self.goal
        dx, dy = gx - x, gy - y
        bearing = bk.exact(math.remainder, bk.exact(math.atan2, dy, dx) - heading, math.tau)
        return bk.Percepts(left, front, right, bk.exact(math.hypot, dx, dy), bearing)


def _evaluator(evaluator: PaperEvaluator | ProgressEvaluator) -> Callable[..., np.ndarray]:
    """The batched twin of the run's evaluator: (before, after, collided, reached) -> V."""
    if isinstance(evaluator, PaperEvaluator):
        return lambda before, after, collided, reached: bk.paper_values(evaluator.c, before, after, collided)
    return lambda before, after, collided, reached: bk.progress_values(evaluator.c, before, after, collided, reached)


# ---------------------------------------------------------------- the lockstep rounds


@dataclass
class _Totals:
    """A round's running totals per robot (`run_episode`'s collisions, path, ret, max_dq)."""

    collisions: np.ndarray
    path: np.ndarray
    ret: np.ndarray
    max_dq: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> _Totals:
        return cls(np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n), np.zeros(n))

    def take(self, keep: np.ndarray) -> _Totals:
        return _Totals(self.collisions[keep], self.path[keep], self.ret[keep], self.max_dq[keep])

    def put(self, ids: np.ndarray, other: _Totals) -> None:
        """Set the totals of robots `ids` to `other`'s."""
        self.collisions[ids], self.path[ids], self.ret[ids], self.max_dq[ids] = (
            other.collisions,
            other.path,
            other.ret,
            other.max_dq,
        )


@dataclass
class _Lane:
    """The robots `ids` still in a round, one entry each: their pose, percept, state, totals."""

    ids: np.ndarray
    x: np.ndarray
    y: np.ndarray
    h: np.ndarray
    percept: bk.Percepts
    state: np.ndarray
    totals: _Totals

    def take(self, keep: np.ndarray) -> _Lane:
        return _Lane(
            self.ids[keep],
            self.x[keep],
            self.y[keep],
            self.h[keep],
            self.percept.take(keep),
            self.state[keep],
            self.totals.take(keep),
        )


class _Batch:
    """The robots of one run config, one per seed, and their persistent batched state."""

    def __init__(self, comps: list[Components], seeds: list[int]) -> None:
        self.comps = comps
        self.seeds = seeds
        first = comps[0]
        self.arena = _Arena(first.world, first.sensor)
        self.editor: Table1 = first.state_editor
        self.evaluate = _evaluator(first.evaluator)
        self.tables = _Tables([c.learner for c in comps])

    def episode(
        self,
        robots: np.ndarray,
        index: np.ndarray,
        learn: bool,
        selector: _Lanes,
        stuck_window: int = 0,
        stuck_radius: float = 0.0,
    ) -> list[Episode]:
        """One round for each robot of `robots`, in lockstep: `runner.run_episode` per robot.

        Returns the robots' episodes in the order of `robots`.
        """
        world = self.arena.world
        n_all = len(self.comps)
        t0 = time.perf_counter()
        start = world.start
        n = len(robots)
        for k in robots.tolist():
            self.comps[k].learner.begin_episode()
        x, y, h = np.full(n, start.x), np.full(n, start.y), np.full(n, start.heading)
        percept = self.arena.sense(x, y, h)
        # The robots still in the round, one entry each; finished robots are dropped.
        lane = _Lane(robots.copy(), x, y, h, percept, bk.table1_states(self.editor, percept), _Totals.zeros(n))
        traj = np.empty((world.max_steps + 1, n_all, 3))
        traj[0, robots] = np.stack([x, y, h], axis=1)
        met = np.empty((world.max_steps + 1, n_all), dtype=np.int64)  # the states each robot met
        met[0, robots] = lane.state
        final = _Totals.zeros(n_all)
        steps = np.zeros(n_all, dtype=np.int64)
        reached_at = np.zeros(n_all, dtype=bool)
        stuck_at = np.zeros(n_all, dtype=bool)
        watch_stuck = stuck_window > 0 and not learn
        q = self.tables.q
        for step in range(1, world.max_steps + 1):
            ids = lane.ids
            rows = q[ids, lane.state]
            action = selector.select(ids, rows)
            nx, ny, nh, collided, reached = self.arena.move(lane.x, lane.y, lane.h, action)
            after = self.arena.sense(nx, ny, nh)
            next_state = bk.table1_states(self.editor, after)
            value = self.evaluate(lane.percept, after, collided, reached)
            if learn:
                dq = self.tables.update(ids, rows, lane.state, action, value, next_state, reached, selector)
                if not np.isfinite(dq).all():
                    seed = self.seeds[int(ids[~np.isfinite(dq)][0])]
                    raise OpnavError(
                        f"learned values became non-finite in round {int(index[0])}, step {step} (seed {seed}): stopped"
                    )
                lane.totals.max_dq = np.maximum(lane.totals.max_dq, dq)
                met[step, ids] = next_state
            totals = lane.totals
            totals.collisions += collided
            totals.path += np.where(collided, 0.0, world.step_length)
            totals.ret += value
            traj[step, ids] = np.stack([nx, ny, nh], axis=1)
            lane.x, lane.y, lane.h, lane.percept, lane.state = nx, ny, nh, after, next_state
            done = reached.copy()
            if watch_stuck and step >= stuck_window and step % 10 == 0:
                # run_episode's own test, on the same last stuck_window poses of each robot.
                recent = traj[step - stuck_window + 1 : step + 1]
                for i in np.flatnonzero(~reached).tolist():
                    if _confined(recent[:, ids[i]].tolist(), stuck_window, stuck_radius):
                        stuck_at[ids[i]] = done[i] = True
            if step == world.max_steps:
                done[:] = True
            if done.any():
                gone = ids[done]
                steps[gone] = step
                reached_at[gone] = reached[done]
                final.put(gone, lane.totals.take(done))
                lane = lane.take(~done)
                if not len(lane.ids):
                    break
        wall = time.perf_counter() - t0
        total = max(1, int(steps[robots].sum()))
        out = []
        for i, k in enumerate(robots.tolist()):
            trajectory = traj[: steps[k] + 1, k].copy()  # made a list of tuples only if kept
            extras: dict = {"stuck": bool(stuck_at[k])}
            selector.sync(k)
            if learn:
                extras.update(self._end_round(k, met[: steps[k] + 1, k], selector.selectors[k]))
                # run_episode's max |dQ| is a numpy float, and numpy rounds it: so do we.
                extras["max_dq"] = float(round(np.float64(final.max_dq[k]), 9))
            extras["smoothness"] = round(bk.smoothness(traj[: steps[k] + 1, k, 2]), 6)
            extras.update(selector.selectors[k].report())
            stats = EpisodeStats(
                episode=int(index[i]),
                phase="train" if learn else "eval",
                steps=int(steps[k]),
                collisions=int(final.collisions[k]),
                reached=bool(reached_at[k]),
                path_length=float(final.path[k]),
                ret=float(final.ret[k]),
                wall_s=wall * int(steps[k]) / total,
                extras=extras,
            )
            out.append(Episode(stats, trajectory))
        return out

    def _end_round(self, k: int, met: np.ndarray, selector: object) -> dict:
        """The end of robot k's round, by its own tendency cell and learning core.

        `run_episode` has the cell observe every state met, in order. Observing a state
        again changes nothing (the cell keeps sets and first-insertion-ordered dicts, and
        tabular cores ignore the percept), so the cell is shown each distinct state once, in
        the order first met: the same statistics, the same deletions.

        The policy the cell asks for, state by state, is the selector's `probabilities` of
        the state's Q row; they are computed for the whole table in one call, which gives
        each row the numbers of a call on that row alone (numpy's elementwise `exp` and the
        sums of the rows do not depend on the array's shape; the tests check the outcome).
        """
        comp = self.comps[k]
        tendency, learner = comp.tendency, comp.learner
        distinct, first = np.unique(met, return_index=True)
        tendency.begin_round()
        for s in distinct[np.argsort(first)].tolist():
            tendency.observe(s, None)
        table = selector.probabilities(learner.q)
        report = tendency.end_round(lambda states, percepts: table[list(states)])
        for s in report.deleted:
            learner.forget(s)
        return report.stats
