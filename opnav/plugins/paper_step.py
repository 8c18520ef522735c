"""The paper pipeline's lockstep training step fused: one compiled call per step for all robots.

`PaperStep.of(stepper)` is the fused form of a `opnav.core.episode.BatchedStepper` whose
forms are all the shipped paper kinds with compiled loops (numba there): the arena
(`BatchedArena`), an exact ring of beams with the world's compiled ring (`BatchedBeams`:
sonar-16), Table I (`BatchedTable1`), the paper's evaluator (`BatchedPaperEvaluator`),
sigmoid-q predicting p(t+1) with a table per robot (`BatchedSigmoidQ`) and Boltzmann
(`BatchedBoltzmann`), learning. Anything else gives None and the stepper's per-component
step runs.

A step is the per-component step's loops in the same order, each over every robot, called
from one compiled function instead of from Python (`opnav.core.compiled`: the loops are
registered as formulas): the learner's values, the selector's uniforms (`Uniforms`, drawn
ahead as before) and draw (eq. 9), the arena's move (`_step_loop`), the ring's casts and
the bearing, Table I's state, V (eq. 2-6), eq. 7-8's update with p(t) and p(t+1) from
`_probability_loop`, and the runner's bookkeeping (`lockstep._record`). Two things stay in
Python, between the calls: the moves the clearance leaves unsure (the member's pymunk query,
`BatchedArena._decide`) and the target distance, `math.hypot`, CPython's own algorithm
(numba has another). So a step is two compiled calls (three when a move was unsure), and
the numbers are those of the per-component step, bit for bit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from opnav.core import batched, compiled, lockstep
from opnav.core.batched import Moves, Percepts, Poses
from opnav.core.episode import FusedStep
from opnav.geometry import raycast
from opnav.plugins import arena, beams, boltzmann, evaluation, q_learning, sigmoid_q, table1

if TYPE_CHECKING:
    from opnav.core.episode import BatchedStepper, Lane


def _act(
    phase, ids, tables, q, state, ubuf, upos, u, clock, temperatures, schedule, rows, ws, totals, actions,
    which, x, y, heading, turns, length, gx, gy, goal_radius, radius, band, seg, grids, start, items, seen, at,
    out, collided, reached, spec, group, ring_buf, minima, ranges, after, dx, dy,
):  # fmt: skip
    # Phase 0: Steps 2-6 up to the move (the values, the draw, the arena's move); returns
    # (whether a robot's uniforms ran out, how many moves are unsure) and stops at an unsure
    # move. Then, or in phase 1 once Python decided them: the sensing of the new poses
    # (casts into after[:, 0:3], bearing into after[:, 4], the goal offsets dx, dy).
    n = ids.shape[0]
    spent, unsure = False, 0
    if phase == 0:
        for k in range(n):  # BatchedTabular.values
            for i in range(q.shape[2]):
                rows[k, i] = q[tables[k], state[k], i]
        spent = batched._take(ubuf, upos, ids, u[:n])
        t0, power, t_min = schedule
        boltzmann._select_loop(ids, clock, temperatures, t0, power, t_min, rows[:n], u[:n], ws[:n], totals[:n], actions)
        unsure = arena._step_loop(
            ids, which, x, y, heading, actions, turns, length, gx, gy, goal_radius, radius, band, seg, at,
            out, collided, reached,
        )  # fmt: skip
        if unsure:
            return spent, unsure
    raycast._ring_many(
        ids, which, out[0], out[1], out[2], spec, group, seg, grids, start, items, seen, at, ring_buf, minima,
        ranges, after[:, 0:3],
    )  # fmt: skip
    beams._bearing_loop(ids, gx, gy, out[0], out[1], out[2], dx, dy, after[:, 4])
    return spent, unsure


def _learn(
    step, ids, tables, q, state, actions, before, after, collided, reached, options, ob, target_edges, theta,
    radix, signed, eta, temperatures, rows, ws, moved, lane_t, old, target, p_now, p_next, value, dq,
    next_state, out, traj, met, sums,
):  # fmt: skip
    # Step 7 and the bookkeeping, once the target distances are in after[:, 3]: the state,
    # V, eq. 7-8 (sigmoid-q's `predict`), then `_record`; returns `_record`'s.
    n = ids.shape[0]
    a = after
    table1._encode_loop(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], ob, target_edges, theta, radix, signed, next_state)
    evaluation._paper_loop(before, after, collided, reached, options, value)
    sigmoid_q._predict_loop(
        q, tables, state, actions, value, next_state, reached, eta, rows[:n], moved[:n], old[:n], target[:n]
    )
    for k in range(n):  # each robot's temperature, as the selector's `probability` reads it
        lane_t[k] = temperatures[ids[k]]
    boltzmann._probability_loop(rows[:n], lane_t[:n], actions, ws[:n], p_now[:n])
    boltzmann._probability_loop(moved[:n], lane_t[:n], actions, ws[:n], p_next[:n])
    sigmoid_q._apply_loop(q, tables, state, actions, old[:n], target[:n], p_now[:n], p_next[:n], dq)
    return lockstep._record(
        step, ids, out[0], out[1], out[2], collided, reached, out[3], value, dq, next_state, True, traj, met, sums
    )


#: The loops every step calls, with the formulas they call (`opnav.core.compiled`).
LOOPS = (
    batched._take,
    boltzmann._select_loop,
    boltzmann._probability_loop,
    arena._step_loop,
    raycast._ring_many,
    beams._bearing_loop,
    table1._encode_loop,
    evaluation._paper_loop,
    sigmoid_q._predict_loop,
    sigmoid_q._apply_loop,
    lockstep._record,
)
_kernels = compiled.Kernels(
    globals(),
    ["_act", "_learn"],
    formulas=[
        *(f for made in (arena._kernels, raycast._kernel, beams._kernels, table1._kernels, evaluation._kernels,
                         q_learning._kernels, sigmoid_q._kernels, boltzmann._kernels) for f in made.formulas),
        *LOOPS,
    ],
)  # fmt: skip


class PaperStep(FusedStep):
    """The fused step of `stepper` (see the module doc); `of` makes it."""

    def __init__(self, stepper: BatchedStepper, kernels: tuple) -> None:
        self.world, self.sensor, self.editor = stepper.world, stepper.sensor, stepper.editor
        self.evaluator, self.learner, self.selector = stepper.evaluator, stepper.learner, stepper.selector
        self._act, self._learn = kernels
        n, m = len(self.world.members), self.learner.q.shape[2]
        # per-robot scratch of the loops (the first rows are a step's robots)
        self.rows, self.ws, self.moved = np.empty((3, n, m))
        self.u, self.totals, self.lane_t, self.old, self.target, self.p_now, self.p_next = np.empty((7, n))
        self.before: np.ndarray | None = None  # the lane's percepts as rows (d_l, d_f, d_r, d_tar, theta)
        self.percepts: Percepts | None = None  # ... which are these

    @classmethod
    def of(cls, stepper: BatchedStepper) -> PaperStep | None:
        """The fused step of `stepper`, or None (not every form is the paper kind, or no numba)."""
        forms = (stepper.world, stepper.sensor, stepper.editor, stepper.evaluator, stepper.learner, stepper.selector)
        kinds = (
            arena.BatchedArena,
            beams.BatchedBeams,
            table1.BatchedTable1,
            evaluation.BatchedPaperEvaluator,
            sigmoid_q.BatchedSigmoidQ,
            boltzmann.BatchedBoltzmann,
        )
        if not stepper.learn or any(type(f) is not k for f, k in zip(forms, kinds, strict=True)):
            return None
        sensor, learner = stepper.sensor, stepper.learner
        # (a table shared by many robots applies their updates in waves: `BatchedTabular.update`)
        if (learner.shared and len(learner.members) > 1) or learner.solve or not sensor.exact or sensor.jitter:
            return None
        kernels = _kernels()
        if kernels is None or sensor._ring_of(stepper.world) is None:
            return None
        return cls(stepper, kernels)

    def step(
        self, step: int, lane: Lane, traj: np.ndarray, met: np.ndarray, sums: np.ndarray
    ) -> tuple[Moves, int, int]:
        w, sensor, learner, selector = self.world, self.sensor, self.learner, self.selector
        ids, n = lane.ids, len(lane.ids)
        ring = sensor._ring_of(w)
        assert ring is not None, "checked by `of`"
        tables = learner.table[ids]
        out, collided, reached = np.empty((4, n)), np.empty(n, np.int8), np.empty(n, np.int8)
        actions, after, dx, dy = np.empty(n, np.int64), np.empty((n, 5)), np.empty(n), np.empty(n)
        ranges = np.empty((n, len(ring.ranges)))
        uniforms, poses, first = selector.uniforms, lane.poses, w.members[0]
        seg, grids, start, items, seen, at = w.layouts.args
        act = (
            ids, tables, learner.q, lane.state, uniforms.buf, uniforms.pos, self.u, selector.t,
            selector.temperature, selector.schedule, self.rows, self.ws, self.totals, actions,
            w.which, poses.x, poses.y, poses.heading, w.turns, first.step_length, w.goal_x, w.goal_y,
            first.goal_radius, first.robot_radius, arena.CLEARANCE, seg, grids, start, items, seen, at,
            out, collided, reached, ring._spec, ring._group, ring._buf, ring.minima, ranges, after, dx, dy,
        )  # fmt: skip
        spent, unsure = self._act(0, *act)
        if spent:
            uniforms.refill(ids)
        if unsure:
            w._decide(ids, poses.x, poses.y, out, collided, reached)
            self._act(1, *act)
        after[:, 3] = list(map(math.hypot, dx.tolist(), dy.tolist()))
        hit, done = collided.view(bool), reached.view(bool)
        before = self.before if lane.percept is self.percepts else _rows(lane.percept)
        next_state, value, dq = np.empty(n, np.int64), np.empty(n), np.empty(n)
        editor = self.editor
        reached_n, bad = self._learn(
            step, ids, tables, learner.q, lane.state, actions, before, after, hit, done,
            self.evaluator.members[0].options, *editor.edges, editor.radix, editor.editor.signed, learner.eta,
            selector.temperature, self.rows, self.ws, self.moved, self.lane_t, self.old, self.target,
            self.p_now, self.p_next, value, dq, next_state, out, traj, met, sums,
        )  # fmt: skip
        moves = Moves(out[0], out[1], out[2], hit, done, out[3])
        self.before = after
        self.percepts = lane.percept = Percepts(after[:, 0], after[:, 1], after[:, 2], after[:, 3], after[:, 4], ranges)
        lane.poses, lane.state = Poses(out[0], out[1], out[2]), next_state
        return moves, reached_n, bad


def _rows(p: Percepts) -> np.ndarray:
    """The percepts' first five fields as rows, as the evaluator's batched form stacks them."""
    return np.stack([p.left, p.front, p.right, p.target_distance, p.target_bearing], 1)
