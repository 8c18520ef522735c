"""pytest classes around the conformance checks, one per kind, for a plugin's own tests.

Subclass the one of your component's kind and name the component; each check of the kind
is one test method below, named after it (the slow ones marked ``slow``)::

    from opnav.testing import LearnerConformance

    class TestMyLearner(LearnerConformance):
        component = "my-learner"
        options = {"alpha": 0.3}
        skip_checks = {"better_than_random": "learns from pixels; the kit's tiny world has none"}

A skipped check needs a reason, and pytest shows it (``-rs``). A misspelled check name in
`skip_checks` fails at import, not silently.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any, ClassVar

import pytest

from opnav.testing.checks.framework import CheckFailed, checks_for, run_check, validate_skips
from opnav.testing.rig import Bench, Subject, shared_registry, subject_for


class Conformance:
    """Base of the per-kind classes; the attributes below are what a subclass sets.

    - `component`: the registered name of the component under test (required);
    - `options`: its options, as in a run config's table for its slot;
    - `limit_options`: options merged over `options` that put a selector claiming
      `greedy_limit` at that limit (e.g. ``{"t0": 1e-6}``); None checks the claim on
      `options` as they are (skipped, with the reason, when they are not greedy);
    - `skip_checks`: check name -> reason;
    - `requires_modules`: modules whose absence skips every check (e.g. ``("torch",)``);
    - `plugins`: plugin modules or objects to register besides the installed ones, to test
      a plugin before it is installed;
    - `bench`: the neighbours the component is built among (default: the kit's fakes);
    - `train_episodes`: training rounds of a trainable learner before "better than random".
    """

    kind: ClassVar[str]
    _subject: ClassVar[Subject]  # set by `conformance_subject`, once per class
    component: ClassVar[str]
    options: ClassVar[Mapping[str, Any]] = {}
    limit_options: ClassVar[Mapping[str, Any] | None] = None
    skip_checks: ClassVar[Mapping[str, str]] = {}
    requires_modules: ClassVar[tuple[str, ...]] = ()
    plugins: ClassVar[tuple[object, ...]] = ()
    bench: ClassVar[Bench] = Bench()
    train_episodes: ClassVar[int] = 30

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "kind" not in cls.__dict__:  # a plugin's test class: its skips must name real checks
            try:
                validate_skips(cls.kind, cls.skip_checks)
            except ValueError as exc:
                raise ValueError(f"{cls.__name__}.skip_checks: {exc}") from None

    @classmethod
    def conformance_subject(cls) -> Subject:
        """The component under test, resolved once per class; skips when a required module is missing."""
        for module in cls.requires_modules:
            try:
                importlib.import_module(module)
            except ImportError as exc:
                pytest.skip(f"{cls.kind} '{cls.component}' requires {module}, which is not importable ({exc})")
        if "_subject" not in cls.__dict__:
            cls._subject = subject_for(
                cls.kind,
                cls.component,
                shared_registry(cls.plugins),
                options=dict(cls.options),
                limit_options=None if cls.limit_options is None else dict(cls.limit_options),
                bench=cls.bench,
                train_episodes=cls.train_episodes,
            )
        return cls._subject

    def run_conformance_check(self, name: str) -> None:
        """Run the check `name` of this kind on the component; a failure fails the test."""
        cls = type(self)
        (found,) = [c for c in checks_for(cls.kind) if c.name == name]
        result = run_check(found, cls.conformance_subject(), skip_checks=cls.skip_checks)
        if result.status == "skipped":
            pytest.skip(f"{cls.kind} '{cls.component}' {name}: {result.message}")
        if result.status == "failed":
            if isinstance(result.error, CheckFailed):
                pytest.fail(f"{name}: {result.message}", pytrace=False)
            # The component itself raised: keep its traceback.
            assert result.error is not None, "a failed check holds what it raised"
            raise result.error

    # Every kind (opnav/testing/checks/common.py).
    def test_spec(self) -> None:
        self.run_conformance_check("spec")

    def test_build(self) -> None:
        self.run_conformance_check("build")

    def test_deterministic(self) -> None:
        self.run_conformance_check("deterministic")

    def test_rng_isolation(self) -> None:
        self.run_conformance_check("rng_isolation")

    # Every kind (opnav/testing/checks/batched.py); skipped without a batched form.
    def test_batched(self) -> None:
        self.run_conformance_check("batched")


class WorldConformance(Conformance):
    """opnav/testing/checks/world.py"""

    kind = "world"

    def test_attributes(self) -> None:
        self.run_conformance_check("attributes")

    def test_reset(self) -> None:
        self.run_conformance_check("reset")

    def test_step_results(self) -> None:
        self.run_conformance_check("step_results")

    def test_invalid_action(self) -> None:
        self.run_conformance_check("invalid_action")

    def test_step_before_reset(self) -> None:
        self.run_conformance_check("step_before_reset")

    def test_close_twice(self) -> None:
        self.run_conformance_check("close_twice")

    def test_optimal_length(self) -> None:
        self.run_conformance_check("optimal_length")

    def test_rounds(self) -> None:
        self.run_conformance_check("rounds")

    def test_cast_rays(self) -> None:
        self.run_conformance_check("cast_rays")

    def test_commands(self) -> None:
        self.run_conformance_check("commands")


class SensorConformance(Conformance):
    """opnav/testing/checks/sensor.py"""

    kind = "sensor"

    def test_range(self) -> None:
        self.run_conformance_check("range")


class StateEditorConformance(Conformance):
    """opnav/testing/checks/state_editor.py"""

    kind = "state_editor"

    def test_boundaries(self) -> None:
        self.run_conformance_check("boundaries")


class TendencyConformance(Conformance):
    """opnav/testing/checks/tendency.py"""

    kind = "tendency"

    def test_rounds(self) -> None:
        self.run_conformance_check("rounds")


class EvaluatorConformance(Conformance):
    """opnav/testing/checks/evaluator.py"""

    kind = "evaluator"

    def test_finite(self) -> None:
        self.run_conformance_check("finite")

    def test_goal_terms(self) -> None:
        self.run_conformance_check("goal_terms")


class LearnerConformance(Conformance):
    """opnav/testing/checks/learner.py"""

    kind = "learner"

    def test_values(self) -> None:
        self.run_conformance_check("values")

    def test_finite_after_updates(self) -> None:
        self.run_conformance_check("finite_after_updates")

    def test_checkpoint(self) -> None:
        self.run_conformance_check("checkpoint")

    @pytest.mark.slow
    def test_better_than_random(self) -> None:
        self.run_conformance_check("better_than_random")


class SelectorConformance(Conformance):
    """opnav/testing/checks/selector.py"""

    kind = "selector"

    def test_probabilities(self) -> None:
        self.run_conformance_check("probabilities")

    def test_select(self) -> None:
        self.run_conformance_check("select")

    def test_greedy_limit(self) -> None:
        self.run_conformance_check("greedy_limit")
