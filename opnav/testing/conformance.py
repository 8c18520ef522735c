"""pytest classes around the conformance checks, one per kind, for a plugin's own tests.

Subclass the one of your component's kind and name the component; every check of the kind
becomes one test method (slow ones marked ``slow``)::

    from opnav.testing import LearnerConformance

    class TestMyLearner(LearnerConformance):
        kind_name = "my-learner"
        options = {"alpha": 0.3}
        skip_checks = {"better_than_random": "learns from pixels; the kit's tiny world has none"}

A skipped check needs a reason, and pytest shows it (``-rs``). A misspelled check name in
`skip_checks` fails at import, not silently.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import pytest

from opnav.testing.rig import Bench, Subject, shared_registry, subject_for
from opnav.testing.checks import (
    Check,
    CheckFailed,
    checks_for,
    run_check,
    validate_skips,
)


class Conformance:
    """Base of the per-kind classes; the attributes below are what a subclass sets.

    - `kind_name`: the registered name of the component under test (required);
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
    kind_name: ClassVar[str]
    options: ClassVar[Mapping[str, Any]] = {}
    limit_options: ClassVar[Mapping[str, Any] | None] = None
    skip_checks: ClassVar[Mapping[str, str]] = {}
    requires_modules: ClassVar[tuple[str, ...]] = ()
    plugins: ClassVar[tuple[object, ...]] = ()
    bench: ClassVar[Bench] = Bench()
    train_episodes: ClassVar[int] = 30

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "kind" in cls.__dict__:
            for c in checks_for(cls.kind):
                setattr(cls, f"test_{c.name}", _test_method(c))
        else:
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
                pytest.skip(f"{cls.kind} '{cls.kind_name}' requires {module}, which is not importable ({exc})")
        if "_subject" not in cls.__dict__:
            cls._subject = subject_for(
                cls.kind,
                cls.kind_name,
                shared_registry(cls.plugins),
                options=dict(cls.options),
                limit_options=None if cls.limit_options is None else dict(cls.limit_options),
                bench=cls.bench,
                train_episodes=cls.train_episodes,
            )
        return cls._subject


def _test_method(c: Check) -> Callable[[Conformance], None]:
    def test(self: Conformance) -> None:
        cls = type(self)
        result = run_check(c, cls.conformance_subject(), skip_checks=cls.skip_checks)
        if result.status == "skipped":
            pytest.skip(f"{cls.kind} '{cls.kind_name}' {c.name}: {result.message}")
        if result.status == "failed":
            if isinstance(result.error, CheckFailed):
                pytest.fail(f"{c.name}: {result.message}", pytrace=False)
            # The component itself raised: keep its traceback.
            raise result.error

    test.__name__ = test.__qualname__ = f"test_{c.name}"
    test.__doc__ = c.doc
    return pytest.mark.slow(test) if c.slow else test


class WorldConformance(Conformance):
    kind = "world"


class SensorConformance(Conformance):
    kind = "sensor"


class StateEditorConformance(Conformance):
    kind = "state-editor"


class TendencyConformance(Conformance):
    kind = "tendency"


class EvaluatorConformance(Conformance):
    kind = "evaluator"


class LearnerConformance(Conformance):
    kind = "learner"


class SelectorConformance(Conformance):
    kind = "selector"
