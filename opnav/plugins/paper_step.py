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
ahead as before) and draw (eq. 9), the arena's move (`_step_loop`), the ring's casts, the
target's distance and bearing, Table I's state, V (eq. 2-6), eq. 7-8's update with p(t) and
p(t+1) from `_probability_loop`, and the runner's bookkeeping (`lockstep._record`). The
moves the clearance leaves unsure stay in Python: the kernel stops after the move, the
member's pymunk query decides them (`BatchedArena._decide`), and a second call goes on from
the sensing. The numbers are those of the per-component step, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from opnav.core import batched, compiled, lockstep
from opnav.core.batched import Moves, Percepts, Poses
from opnav.core.episode import FusedStep
from opnav.geometry import raycast
from opnav.plugins import arena, beams, boltzmann, evaluation, q_learning, sigmoid_q, table1

if TYPE_CHECKING:
    from opnav.core.episode import BatchedStepper, Lane


def _step(
    phase, step, ids, tables, q, state, uniforms, upos, clock, temperatures, schedule, scratch, lanes,
    which, x, y, heading, turns, length, gx, gy, goal_radius, radius, band, seg, grids, start, items, seen, at,
    spec, ring_beams, ring_buf, minima, options, ob, target_edges, theta, radix, signed, eta,
    actions, out, flags, before, after, ranges, next_state, value, dq, traj, met, sums,
):  # fmt: skip
    # One learning step of robots `ids`. Phase 0: the values, the uniforms and the draw
    # (eq. 9), the arena's move; it stops there when a move is unsure, returning (whether a
    # robot's uniforms ran out, how many moves are unsure, 0, -1), and Python decides them.
    # Then, or in phase 1: the sensing (casts into after[:, 0:3], distance and bearing into
    # after[:, 3:5]), the state, V (eq. 2-6), eq. 7-8, and `_record`'s two numbers.
    # scratch: rows Q(s, .), their weights, the rows moved half-way; lanes: u, weight sums,
    # temperatures, old Q, targets, p(t), p(t+1); flags: collided, reached (0, 1; 2 unsure).
    n = ids.shape[0]
    rows, ws, moved = scratch[0, :n], scratch[1, :n], scratch[2, :n]
    u, totals, lane_t, old, target = lanes[0, :n], lanes[1, :n], lanes[2, :n], lanes[3, :n], lanes[4, :n]
    p_now, p_next = lanes[5, :n], lanes[6, :n]
    collided, reached = flags[0], flags[1]
    spent = False
    if phase == 0:
        for k in range(n):  # BatchedTabular.values
            for i in range(q.shape[2]):
                rows[k, i] = q[tables[k], state[k], i]
        spent = batched._take(uniforms, upos, ids, u)
        t0, power, t_min = schedule
        boltzmann._select_loop(ids, clock, temperatures, t0, power, t_min, rows, u, ws, totals, actions)
        unsure = arena._step_loop(
            ids, which, x, y, heading, actions, turns, length, gx, gy, goal_radius, radius, band, seg, at,
            out, collided, reached,
        )  # fmt: skip
        if unsure:
            return spent, unsure, 0, -1
    raycast._ring_many(
        ids, which, out[0], out[1], out[2], spec, ring_beams, seg, grids, start, items, seen, at, ring_buf, minima,
        ranges, after[:, 0:3],
    )  # fmt: skip
    a = after
    beams._bearing_loop(ids, gx, gy, out[0], out[1], out[2], a[:, 3], a[:, 4])
    table1._encode_loop(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], ob, target_edges, theta, radix, signed, next_state)
    hit, done = collided.view(np.bool_), reached.view(np.bool_)
    evaluation._paper_loop(before, after, hit, done, options, value)
    sigmoid_q._predict_loop(q, tables, state, actions, value, next_state, done, eta, rows, moved, old, target)
    for k in range(n):  # each robot's temperature, as the selector's `probability` reads it
        lane_t[k] = temperatures[ids[k]]
    boltzmann._probability_loop(rows, lane_t, actions, ws, p_now)
    boltzmann._probability_loop(moved, lane_t, actions, ws, p_next)
    sigmoid_q._apply_loop(q, tables, state, actions, old, target, p_now, p_next, dq)
    reached_n, bad = lockstep._record(
        step, ids, out[0], out[1], out[2], hit, done, out[3], value, dq, next_state, True, traj, met, sums
    )
    return spent, 0, reached_n, bad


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
    ["_step"],
    formulas=[
        *(f for made in (arena._kernels, raycast._kernel, beams._kernels, table1._kernels, evaluation._kernels,
                         q_learning._kernels, sigmoid_q._kernels, boltzmann._kernels) for f in made.formulas),
        *LOOPS,
    ],
)  # fmt: skip


class PaperStep(FusedStep):
    """The fused step of `stepper` (see the module doc); `of` makes it."""

    def __init__(self, stepper: BatchedStepper, kernel: Callable) -> None:
        self.world, self.sensor, self.editor = stepper.world, stepper.sensor, stepper.editor
        self.evaluator, self.learner, self.selector = stepper.evaluator, stepper.learner, stepper.selector
        self._step = kernel
        n, m = len(self.world.members), self.learner.q.shape[2]
        self.scratch, self.lanes = np.empty((3, n, m)), np.empty((7, n))  # (`_step`)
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
        return cls(stepper, kernels[0])

    def step(
        self, step: int, lane: Lane, traj: np.ndarray, met: np.ndarray, sums: np.ndarray
    ) -> tuple[Moves, int, int]:
        w, sensor, editor, learner, selector = self.world, self.sensor, self.editor, self.learner, self.selector
        ids, n = lane.ids, len(lane.ids)
        ring = sensor._ring_of(w)
        assert ring is not None, "checked by `of`"
        tables = learner.table[ids]
        out, flags, after = np.empty((4, n)), np.empty((2, n), np.int8), np.empty((n, 5))
        actions, next_state = np.empty(n, np.int64), np.empty(n, np.int64)
        ranges, (value, dq) = np.empty((n, len(ring.ranges))), np.empty((2, n))
        uniforms, poses, first = selector.uniforms, lane.poses, w.members[0]
        before = self.before if lane.percept is self.percepts else lane.percept.rows()
        args = (
            step, ids, tables, learner.q, lane.state, uniforms.buf, uniforms.pos, selector.t,
            selector.temperature, selector.schedule, self.scratch, self.lanes,
            w.which, poses.x, poses.y, poses.heading, w.turns, first.step_length, w.goal_x, w.goal_y,
            first.goal_radius, first.robot_radius, arena.CLEARANCE, *w.layouts.args,
            ring._spec, ring._beams, ring._buf, ring.minima, self.evaluator.members[0].options,
            *editor.edges, editor.radix, editor.editor.signed, learner.eta,
            actions, out, flags, before, after, ranges, next_state, value, dq, traj, met, sums,
        )  # fmt: skip
        spent, unsure, reached_n, bad = self._step(0, *args)
        if spent:
            uniforms.refill(ids)
        if unsure:
            w._decide(ids, poses.x, poses.y, out, flags[0], flags[1])
            _, _, reached_n, bad = self._step(1, *args)
        moves = Moves(out[0], out[1], out[2], flags[0].view(bool), flags[1].view(bool), out[3])
        self.before = after
        self.percepts = lane.percept = Percepts(after[:, 0], after[:, 1], after[:, 2], after[:, 3], after[:, 4], ranges)
        lane.poses, lane.state = Poses(out[0], out[1], out[2]), next_state
        return moves, reached_n, bad
