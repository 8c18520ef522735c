"""The batched-form check of every kind (`opnav.core.batched`): the batched form, run for
three robots (three builds, seeds 0-2), gives what the three members' scalar methods give,
bit for bit where the form claims `exact`, to 1e-9 otherwise. A component without a
batched form skips it."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from opnav.core.batchable import batched_form
from opnav.core.batched import (
    BatchedEvaluator,
    BatchedLearner,
    BatchedRayCasting,
    BatchedSelector,
    BatchedSensor,
    BatchedStateEditor,
    BatchedTendency,
    BatchedWorld,
    Moves,
    Percepts,
    Poses,
    Transitions,
)
from opnav.core.kinds import KINDS
from opnav.core.types import Percept, Pose
from opnav.testing.checks.framework import NotApplicable, check, fail
from opnav.testing.rig import KIT_SEED, Rig, Step, Subject, boundary_percepts, transitions, walk

ROBOTS = 3
STEPS = 200


class CastingWorlds(BatchedWorld, BatchedRayCasting):
    """The members' own scalar `cast_rays`, robot by robot: the world a sensor's batched form
    is checked in, so that the sensor is checked alone. It casts rays; it does not move."""

    def reset(self, ids: np.ndarray) -> Poses:
        starts = np.array([self.members[k].start for k in ids.tolist()], dtype=float).reshape(-1, 3)
        return Poses(*starts.T.copy())

    def step(self, ids: np.ndarray, poses: Poses, actions: np.ndarray) -> Moves:
        raise TypeError("the kit's casting world casts rays for a sensor's check; it does not move")

    def cast_rays_many(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, angles: np.ndarray, max_range: float
    ) -> np.ndarray:
        rows = zip(ids.tolist(), x.tolist(), y.tolist(), angles, strict=True)
        return np.array([self.members[k].cast_rays(a, b, rays, max_range) for k, a, b, rays in rows])


def _same(what: str, got: ArrayLike, want: ArrayLike, exact: bool) -> None:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    if got.shape != want.shape:
        fail(f"{what}: the batched form gives shape {got.shape}, the scalar form {want.shape}")
    equal = np.array_equal(got, want, equal_nan=True) if exact else np.allclose(got, want, rtol=0, atol=1e-9)
    if not equal:
        i = int(np.flatnonzero(~np.isclose(got, want, rtol=0, atol=0 if exact else 1e-9)).ravel()[0])
        how = "bit for bit (it claims exact)" if exact else "to 1e-9"
        fail(f"{what}: the batched form gives {got.ravel()[i]!r}, the scalar form {want.ravel()[i]!r}; not equal {how}")


@check("batched")
def check_batched(subject: Subject) -> None:
    """A batched form, where the component has one, gives its members' scalar numbers: for
    three robots (seeds 0-2), each with its own stream and state, over a random walk."""
    rigs = [subject.build(seed) for seed in range(ROBOTS)]
    members = [r.subject for r in rigs]
    form = batched_form(members)
    if form is None:
        why = type(members[0]).unbatched(members)
        name = type(members[0]).__name__
        raise NotApplicable(f"{name} has no batched form (batched() returns None)" + (f" with {why}" if why else ""))
    expected = KINDS[subject.kind].batched_class()
    if not isinstance(form, expected):
        fail(f"batched() returned a {type(form).__name__}, not a {expected.__name__}")
    _CHECKS[subject.kind](subject, rigs, form, form.exact)


def _world(subject: Subject, rigs: list[Rig], form: BatchedWorld, exact: bool) -> None:
    # The form steps members built afresh from the same seeds, so that one whose members
    # step themselves (a world with state of its own per robot) is not stepped twice.
    rng = np.random.default_rng(KIT_SEED)
    ids = np.arange(len(rigs))
    fresh = batched_form([subject.build(seed).subject for seed in range(len(rigs))])
    assert isinstance(fresh, type(form)), "the same builds give the same batched form"
    poses = fresh.reset(ids)
    want = [r.subject.reset() for r in rigs]
    _same("reset", np.stack([poses.x, poses.y, poses.heading], 1), np.array(want), exact)
    for step in range(STEPS):
        actions = rng.integers(rigs[0].world.n_actions, size=len(rigs))
        moves = fresh.step(ids, poses, actions)
        results = [r.subject.step(int(a)) for r, a in zip(rigs, actions, strict=True)]
        got = np.stack([moves.x, moves.y, moves.heading, moves.collided, moves.reached, moves.moved], 1)
        _same(f"step {step + 1}", got, [[*r.pose, r.collided, r.reached, r.moved] for r in results], exact)
        poses = moves.poses
        for k in np.flatnonzero(moves.reached).tolist():  # a robot at the goal starts again
            rigs[k].subject.reset()
            start = fresh.reset(np.array([k]))
            poses.x[k], poses.y[k], poses.heading[k] = start.x[0], start.y[0], start.heading[0]


def _sensor(subject: Subject, rigs: list[Rig], form: BatchedSensor, exact: bool) -> None:
    # The form reads every pose each robot's scalar sensor read, in the walk's order, with
    # members built afresh from the same seeds: a sensor that draws (noise) draws as its
    # scalar twin did.
    fresh = batched_form([subject.build(seed).subject for seed in range(ROBOTS)])
    assert isinstance(fresh, type(form)), "the same builds give the same batched form"
    worlds = CastingWorlds([r.world for r in rigs])
    reads = [_readings(walk(r.world, r.sensor, STEPS, seed=KIT_SEED + k)) for k, r in enumerate(rigs)]
    for i in range(min(map(len, reads))):
        poses, want = zip(*(robot[i] for robot in reads), strict=True)
        x, y, heading = (np.array(c, dtype=float) for c in zip(*poses, strict=True))
        got = fresh.sense(np.arange(len(rigs)), worlds, Poses(x, y, heading))
        _percepts(f"reading {i + 1}", got, Percepts.of(want), exact)


def _readings(steps: Sequence[Step]) -> list[tuple[Pose, Percept]]:
    """Every (pose, percept) the walk's sensor read, in order: the start's, each step's
    after it, and the start's again after a step reached the goal."""
    out = [(steps[0].pose, _sensed(steps[0].before))]
    for i, s in enumerate(steps):
        out.append((s.reported, _sensed(s.after)))
        if s.result.reached and i + 1 < len(steps):
            out.append((steps[i + 1].pose, _sensed(steps[i + 1].before)))
    return out


def _percepts(what: str, got: Percepts, want: Percepts, exact: bool) -> None:
    for name in ("left", "front", "right", "target_distance", "target_bearing", "ranges"):
        _same(f"{what}, {name}", getattr(got, name), getattr(want, name), exact)


def _sensed(percept: Percept | None) -> Percept:
    """A walk's percept, there because the walk had a sensor."""
    assert percept is not None, "the kit walks a batched form's rigs with their sensor"
    return percept


def _state_editor(subject: Subject, rigs: list[Rig], form: BatchedStateEditor, exact: bool) -> None:
    for k, r in enumerate(rigs):
        sensor = r.sensor
        assert sensor is not None, "a state editor's rig has a sensor"
        walked = [_sensed(s.after)._replace(ranges=()) for s in walk(r.world, sensor, STEPS)]
        percepts = boundary_percepts(r.subject, sensor.max_range) + walked
        ids = np.full(len(percepts), k)
        want = [r.subject.encode(p) for p in percepts]
        _same(f"robot {k}, encode", form.encode(ids, Percepts.of(percepts)), want, True)


def _evaluator(subject: Subject, rigs: list[Rig], form: BatchedEvaluator, exact: bool) -> None:
    for k, r in enumerate(rigs):
        steps = walk(r.world, r.sensor, STEPS, seed=KIT_SEED + k)
        ids = np.full(len(steps), k)
        moves = Moves(*(np.array(c) for c in zip(*((*s.result.pose, *s.result[1:]) for s in steps), strict=True)))
        before, after = [_sensed(s.before) for s in steps], [_sensed(s.after) for s in steps]
        got = form.evaluate(ids, Percepts.of(before), Percepts.of(after), moves)
        want = [r.subject.evaluate(b, a, s.result) for b, a, s in zip(before, after, steps, strict=True)]
        _same(f"robot {k}, evaluate", got, want, exact)


def _selector(subject: Subject, rigs: list[Rig], form: BatchedSelector, exact: bool) -> None:
    rng = np.random.default_rng(KIT_SEED)
    n = rigs[0].world.n_actions
    members = [r.subject for r in rigs]
    alone = _alone(subject)
    for step in range(STEPS):
        ids = np.flatnonzero(rng.random(len(rigs)) < 0.8) if step % 3 else np.arange(len(rigs))
        values = rng.normal(0.0, 1.0, (len(ids), n))
        values[::2, :2] = values[::2, :1]  # ties
        got = form.select(ids, values)
        want = [alone[k].select(v) for k, v in zip(ids.tolist(), values, strict=True)]
        _same(f"step {step + 1}, select", got, want, True)
        p = form.probability(ids, values, got)
        want_p = [alone[k].probability(v.tolist(), a) for k, v, a in zip(ids.tolist(), values, want, strict=True)]
        _same(f"step {step + 1}, probability", p, want_p, exact)
    form.sync(np.arange(len(rigs)))
    for k, (m, a) in enumerate(zip(members, alone, strict=True)):
        if m.report() != a.report():
            fail(f"robot {k}: after sync, report() gives {m.report()}, the scalar selector's {a.report()}")


def _alone(subject: Subject) -> list:
    """The scalar references: the same components built again, seed for seed."""
    return [subject.build(seed).subject for seed in range(ROBOTS)]


def _learner(subject: Subject, rigs: list[Rig], form: BatchedLearner, exact: bool) -> None:
    selectors = batched_form([r.parts["selector"] for r in rigs])
    if not isinstance(selectors, BatchedSelector):
        raise NotApplicable("its training selector has no batched form")
    alone = [subject.build(seed) for seed in range(ROBOTS)]
    data = [transitions(a, STEPS) for a in alone]
    ids = np.arange(len(rigs))
    for i in range(STEPS):
        ts = [d[i] for d in data]
        percepts = Percepts.of([t.percept for t in ts])
        states = np.array([t.state for t in ts])
        values = form.values(ids, states, percepts)
        want = [a.subject.values(t.state, t.percept) for a, t in zip(alone, ts, strict=True)]
        _same(f"step {i + 1}, values", values, want, exact)
        selectors.select(ids, values)
        for a, t in zip(alone, ts, strict=True):
            a.parts["selector"].select(a.subject.values(t.state, t.percept))
        batch = Transitions(
            states,
            percepts,
            np.array([t.action for t in ts]),
            np.array([t.value for t in ts]),
            np.array([t.next_state for t in ts]),
            Percepts.of([t.next_percept for t in ts]),
            np.array([t.done for t in ts]),
        )
        dq = form.update(ids, batch, selectors)
        want = [a.subject.update(t, a.parts["selector"]) for a, t in zip(alone, ts, strict=True)]
        _same(f"step {i + 1}, update", dq, want, exact)
    for k, (r, a) in enumerate(zip(rigs, alone, strict=True)):
        for key, array in a.subject.state_dict().items():
            _same(f"robot {k}, state_dict()['{key}']", r.subject.state_dict()[key], array, exact)


def _tendency(subject: Subject, rigs: list[Rig], form: BatchedTendency, exact: bool) -> None:
    rng = np.random.default_rng(KIT_SEED)
    n_states, n_actions = rigs[0].parts["state_editor"].n_states, rigs[0].world.n_actions
    alone = _alone(subject)
    for round_ in range(8):
        for k, cell in enumerate(alone):
            met = rng.integers(min(n_states, 40), size=60)
            uniform = np.full((n_states, n_actions), 1 / n_actions)
            table = rng.dirichlet(np.ones(n_actions), n_states) if round_ % 2 else uniform

            def policy(states: Sequence[int], percepts: Sequence[object], table: np.ndarray = table) -> np.ndarray:
                return table[list(states)]

            got = form.end_round(k, met, policy)
            cell.begin_round()
            for s in met.tolist():
                cell.observe(s, None)
            want = cell.end_round(policy)
            if got != want:
                fail(f"robot {k}, round {round_ + 1}: the batched form reports {got}, the scalar cell {want}")


_CHECKS: dict[str, Callable[..., None]] = {
    "world": _world,
    "sensor": _sensor,
    "state_editor": _state_editor,
    "evaluator": _evaluator,
    "learner": _learner,
    "selector": _selector,
    "tendency": _tendency,
}
