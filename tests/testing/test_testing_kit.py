"""The conformance kit tested against deliberately broken fakes: each check must fail on the
fake that breaks its property, with its own message, and pass on the healthy fakes."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
from pydantic import Field, field_validator

from opnav.core.specs import ComponentSpec
from opnav.plugin import (
    ComponentConfig,
    EvaluatorSpec,
    LearnerSpec,
    NoOptions,
    Percept,
    Pose,
    SelectorSpec,
    SensorSpec,
    StateEditorSpec,
    StepResult,
    TendencyReport,
    TendencySpec,
    WorldSpec,
)
from opnav.plugins.boltzmann import Boltzmann, BoltzmannConfig, softmax
from opnav.plugins.q_learning import QLearning, QLearningConfig
from opnav.plugins.selectors import Greedy, Uniform
from opnav.testing import (
    CHECKS,
    ConformanceError,
    EvaluatorConformance,
    LearnerConformance,
    SelectorConformance,
    SensorConformance,
    StateEditorConformance,
    Subject,
    TendencyConformance,
    WorldConformance,
    check_selector,
    check_world,
    checks_for,
    fakes,
    registry_with,
    run_checks,
)
from opnav.testing.fakes import (
    NoTendency,
    Progress,
    ProgressConfig,
    Rays,
    RaysConfig,
    Room,
    RoomConfig,
    Sectors,
    SectorsConfig,
)

REGISTRY = registry_with(fakes)

# ---------------------------------------------------------------- broken worlds


class NoResetGuard(Room):
    """Starts at the start pose, so step() before reset() does not raise."""

    def __init__(self, c: RoomConfig) -> None:
        super().__init__(c)
        self._pose = self.start


class WrappingActions(Room):
    def step(self, action: int) -> StepResult:
        return super().step(action % len(self.actions))


class CloseOnce(Room):
    closed = False

    def close(self) -> None:
        if self.closed:
            raise RuntimeError("already closed")
        self.closed = True


class ForgetfulReset(Room):
    """Its steps shrink over its whole life, and reset() does not restore them."""

    def step(self, action: int) -> StepResult:
        self.step_length *= 0.999
        return super().step(action)


class SlipOnCollision(Room):
    """Reports a blocked move but moves the robot anyway."""

    def step(self, action: int) -> StepResult:
        before = self.pose
        r = super().step(action)
        if not r.collided:
            return r
        self._pose = Pose(before.x + 0.01, before.y, r.pose.heading)
        return StepResult(self._pose, collided=True, reached=False, moved=0.0)


class EndlessRays(Room):
    def cast_rays(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        return super().cast_rays(x, y, angles, math.inf)


class ShortCut(Room):
    def optimal_length(self) -> float:
        return 0.5  # shorter than the straight line: not a path length


class DriftingGoal(Room):
    """Moves its goal every round and never puts it back for the deployment."""

    def begin_round(self, index: int, rounds: int) -> None:
        self.goal = (self.goal[0] - 0.1, self.goal[1])


class GoalOutside(Room):
    def __init__(self, c: RoomConfig) -> None:
        super().__init__(c)
        self.goal = (-1.0, 2.5)


class TooFastRoom(fakes.OmniRoom):
    """A continuous world that ignores its own speed limit."""

    def command(self, v: float, omega: float) -> StepResult:
        return super().command(v, omega) if v <= 1.0 else StepResult(self.pose, False, False, 0.1 * v)


class WindyRoom(Room):
    """Adds wind from numpy's global random state to every heading."""

    def step(self, action: int) -> StepResult:
        r = super().step(action)
        self._pose = Pose(r.pose.x, r.pose.y, r.pose.heading + np.random.normal(0.0, 1e-3))
        return r._replace(pose=self._pose)


# ---------------------------------------------------------------- broken sensors, editors, cells, evaluators


class NaNSensor(Rays):
    def sense(self, world: Any) -> Percept:
        p = super().sense(world)
        return Percept(p.left, math.nan, p.right, p.target_distance, p.target_bearing, p.ranges)


class DegreesSensor(Rays):
    def sense(self, world: Any) -> Percept:
        p = super().sense(world)
        return Percept(p.left, p.front, p.right, p.target_distance, math.degrees(p.target_bearing), p.ranges)


class UnclippedSensor(Rays):
    def sense(self, world: Any) -> Percept:
        p = super().sense(world)
        return Percept(p.left, p.front, p.right, p.target_distance, p.target_bearing, (*p.ranges, self.max_range + 1.0))


class OffBatchedSectors(Sectors):
    """A batched form that forgets the blocked bit of `encode`."""

    @classmethod
    def batched(cls, members: Any) -> Any:
        from opnav.core.batched import BatchedStateEditor

        class Off(BatchedStateEditor):
            def encode(self, ids: Any, percepts: Any) -> Any:
                sector = ((percepts.target_bearing + math.pi) / math.tau * members[0].sectors).astype(int)
                return 2 * sector.clip(0, members[0].sectors - 1)

        return Off(members)


class AnglelessSensor(Rays):
    """Reads three beams but declares one beam direction."""

    def __init__(self, c: Any) -> None:
        super().__init__(c)
        self.beams, self.angles = self.angles, self.angles[:1]

    def sense(self, world: Any) -> Percept:
        declared, self.angles = self.angles, self.beams
        try:
            return super().sense(world)
        finally:
            self.angles = declared


class UnclampedSectors(Sectors):
    """Forgets that a bearing of exactly +pi falls past the last sector."""

    def encode(self, percept: Percept) -> int:
        sector = int((percept.target_bearing + math.pi) / math.tau * self.sectors)
        return 2 * sector + (percept.front < self.blocked)


class FloatSectors(Sectors):
    def encode(self, percept: Percept) -> int:
        return float(super().encode(percept))


class OverDeleting(NoTendency):
    def __init__(self, n_states: int) -> None:
        self.n_states = n_states

    def end_round(self, policy: Callable) -> TendencyReport:
        return TendencyReport(deleted=(self.n_states,))


class NaNStatistics(NoTendency):
    def end_round(self, policy: Callable) -> TendencyReport:
        return TendencyReport(stats={"entropy": math.nan})


class BearingLeak(Progress):
    """Rewards facing the target through no declared goal term."""

    def evaluate(self, before: Percept, after: Percept, result: StepResult) -> float:
        return super().evaluate(before, after, result) - 0.1 * abs(after.target_bearing)


class InfiniteCrash(Progress):
    def evaluate(self, before: Percept, after: Percept, result: StepResult) -> float:
        return -math.inf if result.collided else super().evaluate(before, after, result)


# ---------------------------------------------------------------- broken learning cores


class LossyCheckpoint(QLearning):
    """Forgot to implement the checkpoint: saves nothing, loads nothing."""

    def state_dict(self) -> dict[str, np.ndarray]:
        return {}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        pass


class ShapeBlind(QLearning):
    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        self.q = np.asarray(state["q"], dtype=float).copy()


class Exploding(QLearning):
    def update(self, t: Any, selector: Any) -> float:
        with np.errstate(over="ignore", invalid="ignore"):
            self.q = 10.0 * self.q + 1.0
        return 1.0


class TooWide(QLearning):
    def values(self, state: int, percept: Percept | None = None) -> np.ndarray:
        return np.r_[self.q[state], 0.0]


class Lazy(QLearning):
    def update(self, t: Any, selector: Any) -> float:
        return 0.0


class GlobalInit(QLearning):
    """Initialises Q from numpy's global random state."""

    def __init__(self, n_states: int, n_actions: int, c: QLearningConfig) -> None:
        super().__init__(n_states, n_actions, c)
        self.q = np.random.normal(0.0, 0.01, self.q.shape)


class SelectorThief(QLearning):
    """Samples a next action from the run's selector: it draws from the selector's stream."""

    def update(self, t: Any, selector: Any) -> float:
        selector.select(self.q[t.next_state])
        return super().update(t, selector)


# ---------------------------------------------------------------- broken selectors


class Unnormalised(Boltzmann):
    def probabilities(self, values: np.ndarray) -> np.ndarray:
        return 2.0 * super().probabilities(values)


class NaiveSoftmax(Boltzmann):
    """eq. 9 without the max shift: exp(1e6) overflows."""

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):
            e = np.exp(np.asarray(values, dtype=float) / self.temperature)
            return e / e.sum(axis=-1, keepdims=True)


class FirstOfTies(Greedy):
    """np.argmax breaks every tie towards the first action."""

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        return np.eye(values.shape[-1])[np.argmax(values, axis=-1)]


class StaleProbability(Boltzmann):
    """Its fast per-step path forgot the temperature."""

    def probability(self, values: Any, action: int) -> float:
        return float(softmax(np.asarray(values, dtype=float), 1.0)[action])


class OffByOne(Uniform):
    def select(self, values: np.ndarray) -> int:
        return int(np.shape(values)[-1])


class BoastfulUniform(Uniform):
    greedy_limit = True


class GlobalDraws(Uniform):
    def select(self, values: np.ndarray) -> int:
        return int(np.random.randint(np.shape(values)[-1]))


# ---------------------------------------------------------------- broken specs


class DoublingConfig(ComponentConfig):
    """Doubles its option on every validation, so config.toml does not reproduce the run."""

    scale: float = Field(1.0, gt=0)

    @field_validator("scale")
    @classmethod
    def _double(cls, v: float) -> float:
        return 2 * v


# ---------------------------------------------------------------- the cases


def world(name: str, cls: type[Room], config: type[ComponentConfig] = RoomConfig) -> WorldSpec:
    # The broken rooms always take the default room: `config` only matters to the spec check.
    return WorldSpec(name=name, factory=lambda c, ctx: cls(RoomConfig()), config=config, summary="broken fake")


def sensor(name: str, cls: type[Rays]) -> SensorSpec:
    return SensorSpec(name=name, factory=lambda c, ctx: cls(c), config=RaysConfig, summary="broken fake")


def editor(name: str, cls: type[Sectors]) -> StateEditorSpec:
    return StateEditorSpec(name=name, factory=lambda c, ctx: cls(c), config=SectorsConfig, summary="broken fake")


def learner(name: str, cls: type[QLearning], **kw: Any) -> LearnerSpec:
    return LearnerSpec(
        name=name,
        factory=lambda c, ctx: cls(ctx.n_states, ctx.n_actions, c),
        config=QLearningConfig,
        summary="broken fake",
        **kw,
    )


def selector(name: str, cls: type, config: type[ComponentConfig] = NoOptions) -> SelectorSpec:
    build = (lambda c, ctx: cls(c, ctx.rng)) if config is BoltzmannConfig else (lambda c, ctx: cls(ctx.rng))
    return SelectorSpec(name=name, factory=build, config=config, summary="broken fake")


@dataclass(frozen=True)
class Case:
    check: str
    spec: ComponentSpec
    message: str
    limit_options: dict | None = None

    @property
    def id(self) -> str:
        return f"{self.check}-{self.spec.name}"


CASES = [
    Case("spec", replace(fakes.ROOM, name="silent-room", summary=""), "summary is empty"),
    Case("spec", world("doubling-room", Room, DoublingConfig), "options change in a JSON round trip"),
    Case(
        "spec",
        learner("picky", QLearning, selector="no-such-selector"),
        "preferred selector 'no-such-selector' is not registered",
    ),
    Case(
        "build",
        WorldSpec(name="not-a-world", factory=lambda c, ctx: Rays(RaysConfig()), summary="broken fake"),
        "not a World",
    ),
    Case("attributes", world("goal-outside", GoalOutside), "goal (-1.0, 2.5) lies outside the bounds"),
    Case("commands", world("too-fast", TooFastRoom), "moved 0.2 m, beyond the top speed 1 m/s for one period of 0.1 s"),
    Case("reset", world("forgetful-reset", ForgetfulReset), "the same actions after a second reset() gave other steps"),
    Case("step_results", world("slippery", SlipOnCollision), "a blocked move must leave the robot in place"),
    Case("invalid_action", world("wrapping", WrappingActions), "step(-1) with 5 actions did not raise ValueError"),
    Case(
        "step_before_reset", world("no-reset-guard", NoResetGuard), "step(0) before reset() did not raise RuntimeError"
    ),
    Case("close_twice", world("close-once", CloseOnce), "raised RuntimeError: already closed"),
    Case("cast_rays", world("endless-rays", EndlessRays), "with max_range=3.0 returned"),
    Case("optimal_length", world("short-cut", ShortCut), "it must be >= the straight line 2 m"),
    Case("rounds", world("drifting-goal", DriftingGoal), "begin_deployment() did not give back the world as built"),
    Case("deterministic", world("windy", WindyRoom), "two builds with seed 7 disagree"),
    Case("rng_isolation", world("windy", WindyRoom), "numpy's global random state"),
    Case("range", sensor("nan-sensor", NaNSensor), "front = nan is outside the declared range"),
    Case("range", sensor("degrees-sensor", DegreesSensor), "must be finite and in [-pi, pi]"),
    Case(
        "range",
        sensor("unclipped-sensor", UnclippedSensor),
        "ranges[3] = 4.0 is outside the declared range [0.05, 3.0]",
    ),
    Case("range", sensor("angleless-sensor", AnglelessSensor), "angles must give one beam direction per reading"),
    Case("boundaries", editor("unclamped-sectors", UnclampedSectors), "outside [0, 16)"),
    Case("batched", editor("off-batched-sectors", OffBatchedSectors), "not equal bit for bit"),
    Case("boundaries", editor("float-sectors", FloatSectors), "returned float"),
    Case(
        "rounds",
        TendencySpec(name="over-deleting", factory=lambda c, ctx: OverDeleting(ctx.n_states), summary="broken fake"),
        "deleted state 16 is outside [0, 16)",
    ),
    Case(
        "rounds",
        TendencySpec(name="nan-statistics", factory=lambda c, ctx: NaNStatistics(), summary="broken fake"),
        "statistic 'entropy' = nan",
    ),
    Case(
        "finite",
        EvaluatorSpec(
            name="infinite-crash",
            factory=lambda c, ctx: InfiniteCrash(c, ctx.world.step_length),
            config=ProgressConfig,
            summary="broken fake",
        ),
        "evaluate() returned -inf",
    ),
    Case(
        "goal_terms",
        EvaluatorSpec(
            name="undeclared-goal",
            factory=lambda c, ctx: Progress(c, ctx.world.step_length),
            config=ProgressConfig,
            summary="broken fake",
        ),
        "declares no goal_terms",
    ),
    Case(
        "goal_terms",
        EvaluatorSpec(
            name="bearing-leak",
            factory=lambda c, ctx: BearingLeak(c, ctx.world.step_length),
            config=ProgressConfig,
            goal_terms=("k",),
            summary="broken fake",
        ),
        "moving the target changed V",
    ),
    Case("values", learner("too-wide", TooWide), "has shape (6,), expected (5,)"),
    Case("finite_after_updates", learner("exploding", Exploding), "became non-finite"),
    Case("checkpoint", learner("lossy-checkpoint", LossyCheckpoint), "the checkpoint loses values"),
    Case(
        "checkpoint",
        learner("shape-blind", ShapeBlind),
        "load_state_dict with 'q' of shape (16, 5, 2) (expected (16, 5)) did not raise ValueError",
    ),
    Case("better_than_random", learner("lazy", Lazy), "greedy episodes after 30 training rounds"),
    Case("deterministic", learner("global-init", GlobalInit), "two builds with seed 7 disagree"),
    Case("rng_isolation", learner("selector-thief", SelectorThief), "drew from the random stream of slot(s) selector"),
    Case("probabilities", selector("unnormalised", Unnormalised, BoltzmannConfig), "sum to 2.0"),
    Case("probabilities", selector("naive-softmax", NaiveSoftmax, BoltzmannConfig), "values huge (1e6): probabilities"),
    Case("probabilities", selector("first-of-ties", FirstOfTies), "tied actions get different probabilities"),
    Case(
        "probabilities",
        selector("stale-probability", StaleProbability, BoltzmannConfig),
        "after 1000 selections, values a tie at the maximum: probability(values, a) gives",
    ),
    Case("select", selector("off-by-one", OffByOne), "returned 5, not an action index in [0, 5)"),
    Case("greedy_limit", selector("boastful", BoastfulUniform), "not greedy", limit_options={}),
    Case("deterministic", selector("global-draws", GlobalDraws), "two builds with seed 7 disagree"),
    Case("rng_isolation", selector("global-draws", GlobalDraws), "numpy's global random state"),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_check_fails_on_its_broken_fake(case: Case) -> None:
    report = run_checks(Subject(case.spec, REGISTRY, limit_options=case.limit_options), only=[case.check])
    (result,) = report.results
    assert result.status == "failed", f"{case.check} did not catch {case.spec.name}"
    assert case.message in result.message


CLASSES = [
    WorldConformance,
    SensorConformance,
    StateEditorConformance,
    TendencyConformance,
    EvaluatorConformance,
    LearnerConformance,
    SelectorConformance,
]


def test_every_check_has_a_broken_fake() -> None:
    caught = {case.check for case in CASES}
    assert {c.name for c in CHECKS} <= caught, (
        f"checks never shown failing: {sorted({c.name for c in CHECKS} - caught)}"
    )


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.kind)
def test_each_pytest_class_has_one_written_method_per_check(cls: type) -> None:
    """The methods are written out in opnav/testing/conformance.py (greppable), not generated."""
    methods = {name[5:] for name in dir(cls) if name.startswith("test_")}
    assert methods == {c.name for c in checks_for(cls.kind)}
    slow = {name for name in methods if getattr(getattr(cls, f"test_{name}"), "pytestmark", None)}
    assert slow == {c.name for c in checks_for(cls.kind) if c.slow}


def test_every_check_is_documented() -> None:
    text = (Path(__file__).resolve().parents[2] / "docs" / "plugins" / "testing.md").read_text()
    assert not [c.name for c in CHECKS if f"`{c.name}`" not in text]


def test_a_broken_fake_fails_only_what_it_breaks() -> None:
    report = run_checks(Subject(world("no-reset-guard", NoResetGuard), REGISTRY))
    assert [r.name for r in report.failed] == ["step_before_reset"]


# ---------------------------------------------------------------- the healthy fakes pass, through the pytest layer


class TestFakeRoom(WorldConformance):
    component = "fake-room"
    plugins = (fakes,)


class TestFakeRays(SensorConformance):
    component = "fake-rays"
    plugins = (fakes,)


class TestFakeSectors(StateEditorConformance):
    component = "fake-sectors"
    plugins = (fakes,)


class TestFakeNone(TendencyConformance):
    component = "fake-none"
    plugins = (fakes,)


class TestFakeProgress(EvaluatorConformance):
    component = "fake-progress"
    plugins = (fakes,)


class TestQLearningOnArena(LearnerConformance):
    """A learner checked on another bench: the real arena, open scenario, with sonar-16."""

    component = "q-learning"
    bench = replace(
        LearnerConformance.bench,
        world=(REGISTRY.get("world", "arena").spec, {"scenario": "open", "max_steps": 200}),
        sensor=(REGISTRY.get("sensor", "sonar-16").spec, {}),
    )
    skip_checks: ClassVar = {"better_than_random": "the open arena's goal is 8.5 m away: too far for the tiny budget"}


# ---------------------------------------------------------------- the pytest layer and the report


def _hookimpl_plugin(**hooks: Callable[[], list]) -> object:
    from opnav.core.hookspecs import hookimpl

    return type("Plugin", (), {name: staticmethod(hookimpl(fn)) for name, fn in hooks.items()})()


def test_a_failing_check_fails_its_test_with_the_message() -> None:
    class Broken(WorldConformance):
        component = "no-reset-guard"
        plugins = (_hookimpl_plugin(opnav_register_worlds=lambda: [world("no-reset-guard", NoResetGuard)]),)

    with pytest.raises(
        pytest.fail.Exception, match=r"step_before_reset: step\(0\) before reset\(\) did not raise RuntimeError"
    ):
        Broken().test_step_before_reset()
    Broken().test_reset()  # the other checks still pass


def test_a_component_raising_keeps_its_traceback() -> None:
    class Broken(WorldConformance):
        component = "close-once"
        plugins = (_hookimpl_plugin(opnav_register_worlds=lambda: [world("close-once", CloseOnce)]),)

    with pytest.raises(RuntimeError, match="already closed"):
        Broken().test_close_twice()


def test_skipped_checks_show_their_reason() -> None:
    report = run_checks(Subject(fakes.ROOM, REGISTRY), skip_checks={"cast_rays": "rays are tested elsewhere"})
    # No batched form, and no continuous commands, either.
    skipped, no_batched_form, no_commands = sorted(report.skipped, key=lambda r: (r.name != "cast_rays", r.name))
    assert (skipped.name, skipped.message) == ("cast_rays", "rays are tested elsewhere")
    assert no_batched_form.name == "batched" and "has no batched form" in no_batched_form.message
    assert no_commands.name == "commands" and "takes no continuous commands" in no_commands.message
    assert report.summary() == f"{len(checks_for('world')) - 3} passed, 0 failed, 3 skipped"

    class Skipping(WorldConformance):
        component = "fake-room"
        plugins = (fakes,)
        skip_checks: ClassVar = {"cast_rays": "rays are tested elsewhere"}

    with pytest.raises(pytest.skip.Exception, match="world 'fake-room' cast_rays: rays are tested elsewhere"):
        Skipping().test_cast_rays()


@pytest.mark.parametrize(
    ("skip_checks", "message"),
    [({"cast_ray": "typo"}, "'cast_ray' is not a world check"), ({"cast_rays": ""}, "a skipped check needs a reason")],
)
def test_skip_checks_need_a_known_check_and_a_reason(skip_checks: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        type("TestBadSkips", (WorldConformance,), {"component": "fake-room", "skip_checks": skip_checks})
    with pytest.raises(ValueError, match=message):
        run_checks(Subject(fakes.ROOM, REGISTRY), skip_checks=skip_checks)


def test_a_missing_module_skips_every_check_with_a_reason() -> None:
    class NeedsMissing(WorldConformance):
        component = "fake-room"
        plugins = (fakes,)
        requires_modules = ("opnav_no_such_module",)

    with pytest.raises(pytest.skip.Exception, match="requires opnav_no_such_module, which is not importable"):
        NeedsMissing().test_reset()


def test_slow_checks_are_marked_and_skippable() -> None:
    assert [m.name for m in LearnerConformance.test_better_than_random.pytestmark] == ["slow"]
    report = run_checks(Subject(REGISTRY.get("learner", "apf").spec, REGISTRY), slow=False)
    skipped = [(r.name, r.message) for r in report.skipped if r.name != "batched"]  # apf has no batched form
    assert skipped == [("better_than_random", "slow check (run with --slow)")]


def test_greedy_limit_without_limit_options() -> None:
    def outcome(name: str) -> tuple[str, str]:
        (result,) = run_checks(Subject(REGISTRY.get("selector", name).spec, REGISTRY), only=["greedy_limit"]).results
        return result.status, result.message

    assert outcome("greedy") == ("passed", "")
    status, message = outcome("boltzmann")
    assert status == "skipped" and "not greedy with its options as given; name the options of its limit" in message


def test_kind_check_functions_raise_with_every_failure() -> None:
    assert check_world("fake-room", registry=REGISTRY).ok
    with pytest.raises(ConformanceError, match=r"selector 'boastful': .* 1 failed(.|\n)*greedy_limit: .*not greedy"):
        check_selector(selector("boastful", BoastfulUniform), registry=REGISTRY, limit_options={})


def test_registry_with_refuses_a_duplicate_name() -> None:
    from opnav.core.errors import PluginError

    clash = _hookimpl_plugin(opnav_register_worlds=lambda: [replace(fakes.ROOM, name="arena")])
    with pytest.raises(PluginError, match="world 'arena' is registered twice"):
        registry_with(clash)
