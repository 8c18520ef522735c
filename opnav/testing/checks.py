"""The conformance checks: one function per property, each raising `CheckFailed` with a message
that says what broke.

Checks are registered per kind in `CHECKS`; `run_checks(subject)` runs those of the subject's
kind and returns a `Report`, and `check_world(...)`, `check_learner(...)`, ... do the same
for one component and raise `ConformanceError` when a check failed. The pytest classes of
`opnav.testing.conformance` and the ``opnav check`` command are thin layers over these.

What is checked (every kind): the spec (lower-kebab names, a config that forbids unknown
keys, options and defaults that validate and survive a JSON round trip, a JSON schema), that
the factory builds the kind's interface, determinism per seed, and RNG isolation: exercising
the component draws from its own slot's stream only, never another slot's (so swapping one
module leaves every other module's draws unchanged) nor numpy's or Python's global state.
"""

from __future__ import annotations

import inspect
import math
import numbers
import random
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NoReturn

import numpy as np
from pydantic import ValidationError

from opnav.core import records
from opnav.core.config import format_error
from opnav.core.errors import UnknownComponentError
from opnav.core.interfaces import (
    ActionSelector,
    Evaluator,
    LearningCore,
    RayCasting,
    SelectorContext,
    SensingModel,
    StateEditor,
    TendencyCell,
    TendencyReport,
    World,
)
from opnav.core.registry import Registry
from opnav.core.runner import run_episode, slot_streams
from opnav.core.specs import KINDS, NAME_PATTERN, ComponentSpec, LearnerSpec, NoOptions
from opnav.core.types import Percept, Pose, StepResult
from opnav.testing.rig import (
    KIT_SEED,
    Rig,
    Subject,
    boundary_percepts,
    shared_registry,
    transitions,
    walk,
)


class CheckFailed(AssertionError):
    """A conformance check found the component breaking its contract; the message says how."""


class NotApplicable(Exception):
    """The check does not apply to this component; the message is the reason, shown as a skip."""


class ConformanceError(AssertionError):
    """One or more checks failed; carries the whole `Report`."""

    def __init__(self, report: Report) -> None:
        self.report = report
        lines = [f"{r.name}: {r.message}" for r in report.failed]
        super().__init__(f"{report.subject}: {report.summary()}\n" + "\n".join(lines))


Status = Literal["passed", "failed", "skipped"]


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one check; `error` is the exception of a failure (a CheckFailed, or
    whatever the component raised)."""

    name: str
    status: Status
    message: str = ""
    wall_s: float = 0.0
    error: BaseException | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Report:
    """The results of every check run on one component."""

    subject: str
    results: tuple[CheckResult, ...]

    def _with(self, status: Status) -> list[CheckResult]:
        return [r for r in self.results if r.status == status]

    @property
    def passed(self) -> list[CheckResult]:
        return self._with("passed")

    @property
    def failed(self) -> list[CheckResult]:
        return self._with("failed")

    @property
    def skipped(self) -> list[CheckResult]:
        return self._with("skipped")

    @property
    def ok(self) -> bool:
        return not self.failed

    def summary(self) -> str:
        """`N passed, N failed`, plus `, N skipped` when some were."""
        text = f"{len(self.passed)} passed, {len(self.failed)} failed"
        return text + (f", {len(self.skipped)} skipped" if self.skipped else "")


@dataclass(frozen=True)
class Check:
    """One named property of a kind of component (or of every kind, `kinds` empty)."""

    name: str
    kinds: tuple[str, ...]
    func: Callable[[Subject], None]
    slow: bool = False

    @property
    def doc(self) -> str:
        """The first paragraph of the check function's docstring, on one line."""
        return " ".join(inspect.getdoc(self.func).split("\n\n")[0].split())

    def applies_to(self, kind: str) -> bool:
        return not self.kinds or kind in self.kinds


CHECKS: list[Check] = []


def check(name: str, *kinds: str, slow: bool = False) -> Callable[[Callable[[Subject], None]], Callable[[Subject], None]]:
    """Register a check function under `name` for `kinds` (none: every kind)."""

    def register(func: Callable[[Subject], None]) -> Callable[[Subject], None]:
        CHECKS.append(Check(name, kinds, func, slow))
        return func

    return register


def checks_for(kind: str) -> list[Check]:
    """The checks of `kind`, in the order they run."""
    if kind not in KINDS:
        raise UnknownComponentError(f"unknown component kind '{kind}': known: {', '.join(KINDS)}")
    return [c for c in CHECKS if c.applies_to(kind)]


def validate_skips(kind: str, skip_checks: Mapping[str, str]) -> None:
    """Every skipped check must exist for `kind` and carry a non-empty reason (ValueError)."""
    known = {c.name for c in checks_for(kind)}
    for name, reason in skip_checks.items():
        if name not in known:
            raise ValueError(f"'{name}' is not a {kind} check (known: {', '.join(sorted(known))})")
        if not isinstance(reason, str) or not reason.strip():
            raise ValueError(f"'{name}': a skipped check needs a reason")


def run_check(check_: Check, subject: Subject, *, skip_checks: Mapping[str, str] | None = None, slow: bool = True) -> CheckResult:
    """Run one check; a component raising anything but CheckFailed counts as a failure too."""
    reason = (skip_checks or {}).get(check_.name)
    if reason:
        return CheckResult(check_.name, "skipped", reason)
    if check_.slow and not slow:
        return CheckResult(check_.name, "skipped", "slow check (run with --slow)")
    t0 = time.perf_counter()
    try:
        check_.func(subject)
    except NotApplicable as exc:
        return CheckResult(check_.name, "skipped", str(exc), time.perf_counter() - t0)
    except CheckFailed as exc:
        return CheckResult(check_.name, "failed", str(exc), time.perf_counter() - t0, exc)
    except Exception as exc:  # noqa: BLE001 - whatever the component raises is the finding
        text = str(exc).strip()
        detail = f": {text.splitlines()[0]}" if text else ""
        return CheckResult(check_.name, "failed", f"raised {type(exc).__name__}{detail}", time.perf_counter() - t0, exc)
    return CheckResult(check_.name, "passed", "", time.perf_counter() - t0)


def run_checks(subject: Subject, *, slow: bool = True, skip_checks: Mapping[str, str] | None = None, only: Iterable[str] | None = None) -> Report:
    """Run the checks of the subject's kind (those named in `only`, when given)."""
    skip_checks = dict(skip_checks or {})
    validate_skips(subject.kind, skip_checks)
    wanted = set(only) if only is not None else None
    selected = [c for c in checks_for(subject.kind) if wanted is None or c.name in wanted]
    results = tuple(run_check(c, subject, skip_checks=skip_checks, slow=slow) for c in selected)
    return Report(f"{subject.kind} '{subject.spec.name}'", results)


def check_component(
    kind: str,
    component: str | ComponentSpec,
    options: Mapping[str, Any] | None = None,
    *,
    registry: Registry | None = None,
    slow: bool = False,
    skip_checks: Mapping[str, str] | None = None,
    **subject_fields: Any,
) -> Report:
    """Check one component (a registered name or a spec); raises ConformanceError on failures.

    `subject_fields` are the other fields of `Subject` (`limit_options`, `bench`, ...).
    """
    registry = registry or shared_registry()
    spec = registry.get(kind, component).spec if isinstance(component, str) else component
    if spec.kind != kind:
        raise ValueError(f"{spec.name!r} is a {spec.kind} spec, not a {kind} spec")
    report = run_checks(Subject(spec, registry, dict(options or {}), **subject_fields), slow=slow, skip_checks=skip_checks)
    if not report.ok:
        raise ConformanceError(report)
    return report


def _kind_checker(kind: str) -> Callable[..., Report]:
    def checker(component: str | ComponentSpec, options: Mapping[str, Any] | None = None, **kwargs: Any) -> Report:
        return check_component(kind, component, options, **kwargs)

    checker.__name__ = checker.__qualname__ = f"check_{kind.replace('-', '_')}"
    checker.__doc__ = f"`check_component('{kind}', ...)`: run every {kind} check, raise ConformanceError on failures."
    return checker


check_world = _kind_checker("world")
check_sensor = _kind_checker("sensor")
check_state_editor = _kind_checker("state-editor")
check_tendency = _kind_checker("tendency")
check_evaluator = _kind_checker("evaluator")
check_learner = _kind_checker("learner")
check_selector = _kind_checker("selector")


# ---------------------------------------------------------------- helpers


def fail(message: str) -> NoReturn:
    """End the running check as failed, with `message`."""
    raise CheckFailed(message)


def expect_raise(expected: type[Exception], what: str, call: Callable[..., object], *args: Any) -> None:
    """Fail unless `call(*args)` raises `expected`."""
    try:
        call(*args)
    except expected:
        return
    except Exception as exc:  # noqa: BLE001 - any other exception is the finding
        fail(f"{what} raised {type(exc).__name__}, expected {expected.__name__}")
    fail(f"{what} did not raise {expected.__name__}")


def _finite(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)


def _percept_row(p: Percept) -> list[float]:
    return [p.left, p.front, p.right, p.target_distance, p.target_bearing, *p.ranges]


def _pose_row(p: Pose) -> list[float]:
    return [p.x, p.y, p.heading]


def _result_row(r: StepResult) -> list[float]:
    return [*_pose_row(r.pose), float(r.collided), float(r.reached), r.moved]


def _first_difference(a: list[np.ndarray], b: list[np.ndarray]) -> str | None:
    if len(a) != len(b):
        return f"{len(a)} items vs {len(b)}"
    for i, (x, y) in enumerate(zip(a, b)):
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            return f"item {i}: {x.tolist()} vs {y.tolist()}"
    return None


#: kind -> the ABC its factory must return.
INTERFACES: dict[str, type] = {
    "world": World,
    "sensor": SensingModel,
    "state-editor": StateEditor,
    "tendency": TendencyCell,
    "evaluator": Evaluator,
    "learner": LearningCore,
    "selector": ActionSelector,
}


# ---------------------------------------------------------------- exercises
# One per kind: drive the component through a fixed, seed-independent workload and return
# what it produced. Determinism compares two of these; RNG isolation watches the streams
# while one runs.


def _exercise_world(rig: Rig) -> list[np.ndarray]:
    return [np.asarray(_result_row(s.result)) for s in walk(rig.subject, None, 150)]


def _exercise_sensor(rig: Rig) -> list[np.ndarray]:
    return [np.asarray(_percept_row(s.after)) for s in walk(rig.world, rig.subject, 150)]


def _exercise_state_editor(rig: Rig) -> list[np.ndarray]:
    percepts = [s.after for s in walk(rig.world, rig.sensor, 100)]
    return [np.asarray([rig.subject.encode(p) for p in percepts], dtype=float)]


def _exercise_evaluator(rig: Rig) -> list[np.ndarray]:
    return [np.asarray([rig.subject.evaluate(s.before, s.after, s.result) for s in walk(rig.world, rig.sensor, 150)])]


def _tendency_rounds(rig: Rig, rounds: int = 7) -> list[TendencyReport]:
    """Rounds over a walk's states, with a policy peaked on odd states and uniform on even ones
    (so a pruning cell has states at maximum entropy to delete)."""
    cell, editor = rig.subject, rig.parts["state_editor"]
    n = rig.world.n_actions
    peaked = np.full(n, 0.1 / max(n - 1, 1))
    peaked[0] = 0.9 if n > 1 else 1.0

    def policy(states: Sequence[int], percepts: Sequence[Percept | None]) -> np.ndarray:
        return np.array([peaked if s % 2 else np.full(n, 1.0 / n) for s in states]).reshape(len(states), n)

    steps = walk(rig.world, rig.sensor, 60)
    reports = []
    for r in range(rounds):
        cell.begin_round()
        for s in steps[r * 5 :] + steps[: r * 5]:
            cell.observe(editor.encode(s.after), s.after)
        reports.append(cell.end_round(policy))
    return reports


def _report_row(report: TendencyReport) -> np.ndarray:
    stats = [float("nan") if v is None else float(v) for _, v in sorted(report.stats.items())]
    return np.asarray([*stats, -1.0, *map(float, report.deleted)])


def _exercise_tendency(rig: Rig) -> list[np.ndarray]:
    return [_report_row(r) for r in _tendency_rounds(rig)]


def _train(rig: Rig, steps: int) -> list[np.ndarray]:
    """Feed `steps` random transitions (updates only when trainable); each step's values and |dQ|."""
    learner, selector = rig.subject, rig.parts["selector"]
    out = []
    for t in transitions(rig, steps):
        row = list(np.asarray(learner.values(t.state, t.percept), dtype=float))
        if learner.trainable:
            row.append(learner.update(t, selector))
        out.append(np.asarray(row, dtype=float))
    return out


def _exercise_learner(rig: Rig) -> list[np.ndarray]:
    return _train(rig, 200)


def _value_vectors(n: int, count: int, seed: int = KIT_SEED) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.normal(0.0, 1.0, n) for _ in range(count)]


def _exercise_selector(rig: Rig) -> list[np.ndarray]:
    sel = rig.subject
    out = []
    for v in _value_vectors(rig.world.n_actions, 200):
        out.append(np.asarray(sel.probabilities(v), dtype=float))
        out.append(np.asarray([sel.select(v)], dtype=float))
    return out


EXERCISES: dict[str, Callable[[Rig], list[np.ndarray]]] = {
    "world": _exercise_world,
    "sensor": _exercise_sensor,
    "state-editor": _exercise_state_editor,
    "tendency": _exercise_tendency,
    "evaluator": _exercise_evaluator,
    "learner": _exercise_learner,
    "selector": _exercise_selector,
}


# ---------------------------------------------------------------- every kind


@check("spec")
def check_spec(subject: Subject) -> None:
    """Spec sanity: lower-kebab names, a summary, a config forbidding unknown keys whose options
    and defaults validate, survive a JSON round trip and give a JSON schema."""
    spec, kind = subject.spec, subject.kind
    if not isinstance(spec, KINDS[kind][1]):
        fail(f"spec is a {type(spec).__name__}, expected {KINDS[kind][1].__name__}")
    for name in (spec.name, *spec.aliases):
        if not isinstance(name, str) or not NAME_PATTERN.match(name):
            fail(f"name {name!r} is not lower-kebab-case (e.g. 'sonar-16')")
    if not spec.summary.strip():
        fail("summary is empty: `opnav components` shows it as the component's one-line description")
    model = spec.config
    if model.model_config.get("extra") != "forbid":
        fail(f"config {model.__name__} does not set extra='forbid'")
    try:
        config = subject.config()
    except ValidationError as exc:
        fail(f"options {dict(subject.options)} do not validate: {format_error(exc, kind, model, spec.name)}")
    try:
        model.model_validate({**subject.options, "opnav_conformance_unknown_key": 1})
    except ValidationError as exc:
        if not any(e["type"] == "extra_forbidden" for e in exc.errors()):
            fail(f"an unknown key was refused, but not as an unknown key: {exc.errors()[0]['msg']}")
    else:
        fail(f"config {model.__name__} accepted an unknown key")
    dumped = config.model_dump(mode="json")
    try:
        again = model.model_validate(dumped)
    except ValidationError as exc:
        fail(f"the options as written to config.toml do not validate again: {format_error(exc, kind, model, spec.name)}")
    if again != config:
        fail(f"options change in a JSON round trip: {config!r} -> {again!r}")
    model.model_json_schema()  # `opnav config schema` needs it; run_check reports what it raises
    if isinstance(spec, LearnerSpec) and spec.selector is not None and spec.selector not in subject.registry.names("selector"):
        fail(f"preferred selector '{spec.selector}' is not registered")


@check("build")
def check_build(subject: Subject) -> None:
    """The factory builds an instance of the kind's interface from validated options."""
    rig = subject.build()
    expected = INTERFACES[subject.kind]
    if not isinstance(rig.subject, expected):
        fail(f"the factory returned a {type(rig.subject).__name__}, not a {expected.__name__}")


@check("deterministic")
def check_deterministic(subject: Subject) -> None:
    """Two builds from the same seed, given the same inputs, produce identical outputs."""
    exercise = EXERCISES[subject.kind]
    difference = _first_difference(exercise(subject.build(7)), exercise(subject.build(7)))
    if difference is not None:
        fail(f"two builds with seed 7 disagree at {difference}")


@check("rng_isolation")
def check_rng_isolation(subject: Subject) -> None:
    """The component draws only from its own slot's stream, never from another slot's or a global one."""
    streams = slot_streams(11)
    pristine = {name: g.bit_generator.state for name, g in streams.items()}
    np_state, py_state = np.random.get_state(), random.getstate()
    EXERCISES[subject.kind](subject.build(streams=streams))
    moved = [name for name, g in streams.items() if name != subject.slot and g.bit_generator.state != pristine[name]]
    if moved:
        fail(f"drew from the random stream of slot(s) {', '.join(moved)}; draw only from context.rng")
    if not _same_np_state(np_state, np.random.get_state()):
        fail("drew from numpy's global random state (np.random.*); draw from context.rng instead")
    if random.getstate() != py_state:
        fail("drew from Python's global `random` module; draw from context.rng instead")


def _same_np_state(a: tuple, b: tuple) -> bool:
    return a[0] == b[0] and np.array_equal(a[1], b[1]) and tuple(a[2:]) == tuple(b[2:])


# ---------------------------------------------------------------- world


def _world(subject: Subject) -> World:
    return subject.build().subject


@check("attributes", "world")
def check_world_attributes(subject: Subject) -> None:
    """Actions, step length, radii, budget, bounds, start and goal are declared and sane."""
    w = _world(subject)
    if len(w.actions) < 1 or not all(_finite(a) for a in w.actions):
        fail(f"actions must be a non-empty tuple of finite turns in radians (got {w.actions!r})")
    for name in ("step_length", "robot_radius", "goal_radius"):
        value = getattr(w, name)
        if not (_finite(value) and value > 0):
            fail(f"{name} must be a finite number > 0 (got {value!r})")
    if not (isinstance(w.max_steps, numbers.Integral) and w.max_steps >= 1):
        fail(f"max_steps must be an integer >= 1 (got {w.max_steps!r})")
    x0, y0, x1, y1 = w.bounds
    if not (x0 < x1 and y0 < y1):
        fail(f"bounds must be (x0, y0, x1, y1) with x0 < x1 and y0 < y1 (got {w.bounds!r})")
    for what, (x, y) in (("start", (w.start.x, w.start.y)), ("goal", w.goal)):
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            fail(f"{what} ({x}, {y}) lies outside the bounds {w.bounds}")
    for i, poly in enumerate(w.obstacles):
        if len(poly) < 3:
            fail(f"obstacles[{i}] has {len(poly)} vertices; a polygon needs at least 3")


@check("reset", "world")
def check_world_reset(subject: Subject) -> None:
    """reset() returns the start pose, and after a reset the same actions give the same poses."""
    w = _world(subject)
    pose = w.reset()
    if not isinstance(pose, Pose):
        fail(f"reset() returned {type(pose).__name__}, not a Pose")
    start = w.start
    if (pose.x, pose.y) != (start.x, start.y) or math.remainder(pose.heading - start.heading, math.tau) != 0:
        fail(f"reset() returned {pose}, not the start {start}")
    if w.pose != pose:
        fail(f"pose after reset() is {w.pose}, but reset() returned {pose}")
    first = [_result_row(s.result) for s in walk(w, None, 150)]
    second = [_result_row(s.result) for s in walk(w, None, 150)]
    difference = _first_difference([np.asarray(r) for r in first], [np.asarray(r) for r in second])
    if difference is not None:
        fail(f"the same actions after a second reset() gave other steps, at {difference}")


@check("step_results", "world")
def check_world_step_results(subject: Subject) -> None:
    """Steps report finite poses, a blocked move stays in place, moved matches the displacement."""
    w = _world(subject)
    for i, s in enumerate(walk(w, None, 300)):
        r = s.result
        if not isinstance(r, StepResult):
            fail(f"step {i}: step() returned {type(r).__name__}, not a StepResult")
        if not all(_finite(v) for v in (*_pose_row(r.pose), r.moved)) or r.moved < 0:
            fail(f"step {i}: non-finite pose or negative move: {r}")
        if s.reported != r.pose:
            fail(f"step {i}: pose is {s.reported} but step() reported {r.pose}")
        displacement = math.hypot(r.pose.x - s.pose.x, r.pose.y - s.pose.y)
        if r.collided and (displacement > 0 or r.moved != 0 or r.reached):
            fail(f"step {i}: a blocked move must leave the robot in place, moved=0, not reached (got {r} from {s.pose})")
        if not math.isclose(displacement, r.moved, rel_tol=1e-6, abs_tol=1e-9):
            fail(f"step {i}: moved={r.moved} but the robot moved {displacement} m")
        if r.reached and math.hypot(w.goal[0] - r.pose.x, w.goal[1] - r.pose.y) > w.goal_radius + 1e-9:
            fail(f"step {i}: reached=True farther than goal_radius={w.goal_radius} from the goal {w.goal}")


@check("invalid_action", "world")
def check_world_invalid_action(subject: Subject) -> None:
    """An action index out of range raises ValueError and leaves the pose unchanged."""
    w = _world(subject)
    pose = w.reset()
    for action in (-1, w.n_actions, w.n_actions + 7):
        expect_raise(ValueError, f"step({action}) with {w.n_actions} actions", w.step, action)
        if w.pose != pose:
            fail(f"the rejected step({action}) moved the robot from {pose} to {w.pose}")


@check("step_before_reset", "world")
def check_world_step_before_reset(subject: Subject) -> None:
    """step() and pose before the first reset() raise RuntimeError."""
    for what, call in (("step(0)", lambda w: w.step(0)), ("pose", lambda w: w.pose)):
        expect_raise(RuntimeError, f"{what} before reset()", call, _world(subject))


@check("close_twice", "world")
def check_world_close_twice(subject: Subject) -> None:
    """close() is safe to call twice."""
    w = _world(subject)
    w.reset()
    w.close()
    w.close()


@check("optimal_length", "world")
def check_world_optimal_length(subject: Subject) -> None:
    """optimal_length() is a float no shorter than the straight line from start to goal (or inf)."""
    w = _world(subject)
    length = w.optimal_length()
    straight = math.hypot(w.goal[0] - w.start.x, w.goal[1] - w.start.y)
    if not isinstance(length, numbers.Real) or math.isnan(length) or length < straight - 1e-9:
        fail(f"optimal_length() returned {length!r}; it must be >= the straight line {straight:.6g} m, or inf")


@check("cast_rays", "world")
def check_world_cast_rays(subject: Subject) -> None:
    """cast_rays gives one finite distance in [0, max_range] per angle (worlds that are RayCasting)."""
    w = _world(subject)
    if not isinstance(w, RayCasting):
        raise NotApplicable("the world does not cast rays (it is not RayCasting)")
    angles = np.linspace(-math.pi, math.pi, 17)
    for s in walk(w, None, 50):
        p = s.result.pose
        for max_range in (3.0, 0.01):
            d = np.asarray(w.cast_rays(p.x, p.y, p.heading + angles, max_range), dtype=float)
            if d.shape != angles.shape:
                fail(f"cast_rays with {len(angles)} angles returned shape {d.shape}")
            if not (np.isfinite(d).all() and (d >= 0).all() and (d <= max_range).all()):
                fail(f"cast_rays from {p} with max_range={max_range} returned {d.tolist()}")


# ---------------------------------------------------------------- sensor


@check("range", "sensor")
def check_sensor_range(subject: Subject) -> None:
    """Every reading is finite and inside [min_range, max_range]; bearings in [-pi, pi]; one
    `angles` entry per reading."""
    rig = subject.build()
    sensor = rig.subject
    lo, hi = sensor.min_range, sensor.max_range
    if not (_finite(lo) and _finite(hi) and 0 <= lo < hi):
        fail(f"declared range must satisfy 0 <= min_range < max_range, finite (got {lo!r}, {hi!r})")
    for i, s in enumerate(walk(rig.world, sensor, 300)):
        p = s.after
        if not isinstance(p, Percept):
            fail(f"sense() returned {type(p).__name__}, not a Percept")
        for name, value in (("left", p.left), ("front", p.front), ("right", p.right), *((f"ranges[{j}]", v) for j, v in enumerate(p.ranges))):
            if not (_finite(value) and lo - 1e-9 <= value <= hi + 1e-9):
                fail(f"step {i}: {name} = {value!r} is outside the declared range [{lo}, {hi}] or not finite")
        if not (_finite(p.target_distance) and p.target_distance >= 0):
            fail(f"step {i}: target_distance = {p.target_distance!r} must be finite and >= 0")
        if not (_finite(p.target_bearing) and -math.pi <= p.target_bearing <= math.pi):
            fail(f"step {i}: target_bearing = {p.target_bearing!r} must be finite and in [-pi, pi]")
        angles = getattr(sensor, "angles", None)
        if angles is None or len(angles) != len(p.ranges):
            fail(f"angles must give one beam direction per reading ({len(p.ranges)} readings, angles = {angles!r})")


# ---------------------------------------------------------------- state editor


@check("boundaries", "state-editor")
def check_state_editor_boundaries(subject: Subject) -> None:
    """Percepts on level edges, at 0, huge and at +-pi bearings map to a state in [0, n_states)."""
    rig = subject.build()
    editor = rig.subject
    n = editor.n_states
    if not (isinstance(n, numbers.Integral) and n >= 1):
        fail(f"n_states must be an integer >= 1 (got {n!r})")
    percepts = boundary_percepts(editor, rig.sensor.max_range) + [s.after for s in walk(rig.world, rig.sensor, 100)]
    seen = set()
    for p in percepts:
        state = editor.encode(p)
        if not isinstance(state, numbers.Integral) or isinstance(state, bool):
            fail(f"encode({p}) returned {type(state).__name__} {state!r}, not an integer")
        if not 0 <= state < n:
            fail(f"encode({p}) returned {state}, outside [0, {n})")
        seen.add(int(state))
    for state in sorted(seen | {0, n - 1}):
        levels = editor.describe(state)
        if not (isinstance(levels, dict) and all(isinstance(k, str) and isinstance(v, numbers.Integral) for k, v in levels.items())):
            fail(f"describe({state}) must return a dict of str -> int (got {levels!r})")


# ---------------------------------------------------------------- tendency


@check("rounds", "tendency")
def check_tendency_rounds(subject: Subject) -> None:
    """Rounds end in a TendencyReport of finite statistics, deleting only valid states."""
    rig = subject.build()
    n = rig.parts["state_editor"].n_states
    for i, report in enumerate(_tendency_rounds(rig), 1):
        if not isinstance(report, TendencyReport):
            fail(f"round {i}: end_round() returned {type(report).__name__}, not a TendencyReport")
        for key, value in report.stats.items():
            if not isinstance(key, str) or not (value is None or _finite(value) or isinstance(value, bool)):
                fail(f"round {i}: statistic {key!r} = {value!r} is not a finite number or None")
        for state in report.deleted:
            if not (isinstance(state, numbers.Integral) and 0 <= state < n):
                fail(f"round {i}: deleted state {state!r} is outside [0, {n})")


# ---------------------------------------------------------------- evaluator


@check("finite", "evaluator")
def check_evaluator_finite(subject: Subject) -> None:
    """V is a finite number for every transition of a walk, collisions included."""
    rig = subject.build()
    for i, s in enumerate(walk(rig.world, rig.sensor, 300)):
        v = rig.subject.evaluate(s.before, s.after, s.result)
        if not _finite(v):
            fail(f"step {i}: evaluate() returned {v!r} for {s.result}")


# ---------------------------------------------------------------- learning core


@check("values", "learner")
def check_learner_values(subject: Subject) -> None:
    """values(state, percept) is a finite vector of one value per action, for every state."""
    rig = subject.build()
    learner, n_actions = rig.subject, rig.world.n_actions
    n_states = rig.parts["state_editor"].n_states
    percepts = [s.after for s in walk(rig.world, rig.sensor, 50)]
    for state in range(n_states):
        v = np.asarray(learner.values(state, percepts[state % len(percepts)]))
        if v.shape != (n_actions,):
            fail(f"values({state}, ...) has shape {v.shape}, expected ({n_actions},)")
        if not np.isfinite(v).all():
            fail(f"values({state}, ...) is not finite: {v.tolist()}")


@check("finite_after_updates", "learner")
def check_learner_finite_after_updates(subject: Subject) -> None:
    """After 2000 random transitions every update's |dQ| and every value is finite."""
    rig = subject.build()
    for i, row in enumerate(_train(rig, 2000)):
        if not np.isfinite(row).all():
            fail(f"transition {i}: values (and |dQ|) became non-finite: {row.tolist()}")
        if rig.subject.trainable and row[-1] < 0:
            fail(f"transition {i}: update() returned {row[-1]}, but |dQ| cannot be negative")


@check("checkpoint", "learner")
def check_learner_checkpoint(subject: Subject) -> None:
    """state_dict -> save_checkpoint -> load_checkpoint -> load_state_dict into a fresh build
    gives identical arrays and values; arrays of the wrong shape raise ValueError.

    A trainable core must answer as the trained one did. A non-trainable core learned
    nothing, so its checkpoint carries no behaviour: restored, it must answer as a fresh
    build does (its per-episode memory, if any, is not a learned parameter).
    """
    trained = subject.build(3)
    _train(trained, 300)
    saved = trained.subject.state_dict()
    for key, value in saved.items():
        if not isinstance(value, np.ndarray) or value.dtype == object:
            fail(f"state_dict()[{key!r}] is {type(value).__name__}, not a numeric numpy array")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint.npz"
        records.save_checkpoint(path, saved)
        loaded = records.load_checkpoint(path)
    restored = subject.build(4).subject
    restored.load_state_dict(loaded)
    again = restored.state_dict()
    if sorted(again) != sorted(saved):
        fail(f"state_dict keys after the round trip are {sorted(again)}, saved {sorted(saved)}")
    for key in saved:
        if again[key].shape != saved[key].shape or not np.array_equal(again[key], saved[key], equal_nan=True):
            fail(f"state_dict()[{key!r}] differs after the round trip")
    reference, what = (trained.subject, "the trained core's") if restored.trainable else (subject.build(4).subject, "a fresh build's")
    for t in transitions(trained, 100, seed=KIT_SEED + 2):
        a = np.asarray(reference.values(t.state, t.percept), dtype=float)
        b = np.asarray(restored.values(t.state, t.percept), dtype=float)
        if not np.array_equal(a, b, equal_nan=True):
            fail(f"values({t.state}, ...) after the round trip are {b.tolist()}, {what} {a.tolist()}: the checkpoint loses values")
    for key, value in saved.items():
        bad = {**saved, key: np.zeros((*value.shape, 2))}
        what = f"load_state_dict with {key!r} of shape {bad[key].shape} (expected {value.shape})"
        expect_raise(ValueError, what, subject.build(5).subject.load_state_dict, bad)


@check("better_than_random", "learner", slow=True)
def check_learner_better_than_random(subject: Subject) -> None:
    """On the bench's tiny world, the learner (trained for train_episodes rounds when trainable)
    reaches the goal greedily in at least half the episodes more than the random selector does."""
    rig = subject.build()
    comp = rig.components()
    trained = 0
    if comp.learner.trainable:
        for trained in range(1, subject.train_episodes + 1):
            run_episode(comp, trained, learn=True)
    episodes = 8
    rngs = np.random.default_rng(KIT_SEED).spawn(2 * episodes)
    n = comp.world.n_actions

    def successes(selector_name: str, offset: int) -> int:
        spec = subject.selector_spec(selector_name)
        count = 0
        for i in range(episodes):
            selector = spec.build(NoOptions(), SelectorContext(rng=rngs[offset + i], n_actions=n))
            count += run_episode(comp, trained + 1 + i, learn=False, selector=selector).stats.reached
        return count

    learned, baseline = successes("greedy", 0), successes("random", episodes)
    if learned < baseline + episodes / 2:
        budget = f" after {trained} training rounds" if comp.learner.trainable else ""
        fail(
            f"reached the goal in {learned}/{episodes} greedy episodes{budget}; the random selector in "
            f"{baseline}/{episodes}: needs at least {math.ceil(baseline + episodes / 2)}"
        )


# ---------------------------------------------------------------- selector

_EDGE_CASES: dict[str, Callable[[int], np.ndarray]] = {
    "all zero (a tie)": lambda n: np.zeros(n),
    "all equal (a tie)": lambda n: np.full(n, 3.5),
    "a tie at the maximum": lambda n: np.r_[1.0, 1.0, np.zeros(n - 2)] if n > 1 else np.ones(1),
    "huge (1e6)": lambda n: np.r_[1e6, -1e6, np.linspace(-1e6, 1e6 - 1.0, n - 2)][:n],
    "all huge (1e6)": lambda n: np.full(n, 1e6),
    "tiny (1e-300)": lambda n: np.r_[1e-300, -1e-300, np.full(n - 2, 5e-324)][:n],
    "negative": lambda n: -np.arange(1.0, n + 1.0),
}


def _check_distribution(sel: ActionSelector, when: str, n: int) -> None:
    cases = {name: make(n) for name, make in _EDGE_CASES.items()}
    batch = np.stack(list(cases.values()))
    cases["a batch of every case (2-D)"] = batch
    for name, values in cases.items():
        p = np.asarray(sel.probabilities(values), dtype=float)
        if p.shape != values.shape:
            fail(f"{when}, values {name}: probabilities have shape {p.shape}, expected {values.shape}")
        if not (np.isfinite(p).all() and (p >= 0).all()):
            fail(f"{when}, values {name}: probabilities {p.tolist()} are not finite and >= 0")
        if not np.allclose(p.sum(axis=-1), 1.0, rtol=0, atol=1e-9):
            fail(f"{when}, values {name}: probabilities {p.tolist()} sum to {p.sum(axis=-1).tolist()}, not 1")
        for row_v, row_p in zip(np.atleast_2d(values), np.atleast_2d(p)):
            for value in np.unique(row_v):
                tied = row_p[row_v == value]
                if np.ptp(tied) > 1e-12:
                    fail(f"{when}, values {name}: tied actions get different probabilities {row_p.tolist()}")
        if values.ndim == 1:
            # The per-step path: a plain list of floats, as the learning cores pass it.
            one = [sel.probability(values.tolist(), a) for a in range(n)]
            if not np.allclose(one, p, rtol=0, atol=1e-12):
                fail(f"{when}, values {name}: probability(values, a) gives {one}, probabilities(values) {p.tolist()}")


@check("probabilities", "selector")
def check_selector_probabilities(subject: Subject) -> None:
    """Probabilities are valid (finite, >= 0, sum to 1, equal for ties, `probability` agreeing
    with `probabilities`) for ties, huge (1e6), tiny (1e-300) and batched values, before and
    after 1000 selections."""
    rig = subject.build()
    sel, n = rig.subject, rig.world.n_actions
    _check_distribution(sel, "before any selection", n)
    for v in _value_vectors(n, 1000):
        sel.select(v)
    _check_distribution(sel, "after 1000 selections", n)


@check("select", "selector")
def check_selector_select(subject: Subject) -> None:
    """select() returns an action index in range, one its probabilities allow."""
    rig = subject.build()
    sel, n = rig.subject, rig.world.n_actions
    vectors = _value_vectors(n, 300) + [make(n) for make in _EDGE_CASES.values()] * 10
    for v in vectors:
        p = np.asarray(sel.probabilities(v), dtype=float)
        a = sel.select(v)
        if not isinstance(a, numbers.Integral) or isinstance(a, bool) or not 0 <= a < n:
            fail(f"select({v.tolist()}) returned {a!r}, not an action index in [0, {n})")
        if p[a] <= 0:
            fail(f"select({v.tolist()}) returned {a}, an action of probability 0 ({p.tolist()})")


@check("greedy_limit", "selector")
def check_selector_greedy_limit(subject: Subject) -> None:
    """A selector claiming greedy_limit is greedy with its limit options (e.g. a tiny temperature).

    Without limit options the claim is checked on the options as given: greedy there passes;
    otherwise the claim cannot be told apart from a selector that needs its limit options,
    and the check is skipped saying so.
    """
    if not subject.build().subject.greedy_limit:
        raise NotApplicable("the selector does not claim a greedy limit (greedy_limit = False)")
    problem = _not_greedy(subject, subject.limit_options or {})
    if problem is None:
        return
    if subject.limit_options is None:
        raise NotApplicable(
            "it claims greedy_limit but is not greedy with its options as given; name the options of its limit "
            "(limit_options / --limit KEY=VALUE, e.g. a tiny temperature) to check the claim"
        )
    fail(problem)


def _not_greedy(subject: Subject, limit_options: Mapping[str, Any]) -> str | None:
    """Why the selector built with `limit_options` merged in is not greedy, or None."""
    rig = subject.build(extra_options=limit_options)
    sel, n = rig.subject, rig.world.n_actions
    rng = np.random.default_rng(KIT_SEED)
    for _ in range(100):
        # Distinct values 0.1 apart at least, so the argmax is unambiguous.
        v = rng.permutation(n) * 0.1 + rng.uniform(-1.0, 1.0)
        best = int(np.argmax(v))
        p = np.asarray(sel.probabilities(v), dtype=float)
        a = sel.select(v)
        if p[best] < 1.0 - 1e-6 or a != best:
            return (
                f"with options {dict(limit_options)} merged in, values {np.round(v, 3).tolist()} give probabilities "
                f"{np.round(p, 6).tolist()} and select() = {a}: not greedy (argmax {best})"
            )
    return None
