"""The conformance kit: checks every component of a kind must pass, for built-ins and plugins.

- Check functions, no pytest needed: `check_world`, `check_sensor`, `check_state_editor`,
  `check_tendency`, `check_evaluator`, `check_learner`, `check_selector` (or
  `check_component(kind, ...)`) run every check of a kind on one component and raise
  `ConformanceError` when one fails; `run_checks(Subject(...))` returns the `Report` instead.
- pytest classes to subclass in a plugin's tests: `WorldConformance`, `SensorConformance`,
  `StateEditorConformance`, `TendencyConformance`, `EvaluatorConformance`,
  `LearnerConformance`, `SelectorConformance` (imported on first use, so the kit itself does
  not need pytest).
- Fakes for fast tests: `opnav.testing.fakes` (a pymunk-free room, a three-ray sensor...),
  and `registry_with(plugin, ...)` to build a registry with a plugin that is not installed.

``opnav check KIND NAME`` runs the same checks from the command line.
"""

from __future__ import annotations

from typing import Any

from opnav.testing import fakes
from opnav.testing.checks.framework import (
    CHECKS,
    Check,
    CheckFailed,
    CheckResult,
    ConformanceError,
    NotApplicable,
    Report,
    check_component,
    check_evaluator,
    check_learner,
    check_selector,
    check_sensor,
    check_state_editor,
    check_tendency,
    check_world,
    checks_for,
    run_check,
    run_checks,
    validate_skips,
)
from opnav.testing.rig import Bench, Subject, registry_with, subject_for

__all__ = [
    "CHECKS",
    "Bench",
    "Check",
    "CheckFailed",
    "CheckResult",
    "Conformance",
    "ConformanceError",
    "EvaluatorConformance",
    "LearnerConformance",
    "NotApplicable",
    "Report",
    "SelectorConformance",
    "SensorConformance",
    "StateEditorConformance",
    "Subject",
    "TendencyConformance",
    "WorldConformance",
    "check_component",
    "check_evaluator",
    "check_learner",
    "check_selector",
    "check_sensor",
    "check_state_editor",
    "check_tendency",
    "check_world",
    "checks_for",
    "fakes",
    "registry_with",
    "run_check",
    "run_checks",
    "subject_for",
    "validate_skips",
]

_PYTEST_CLASSES = frozenset(name for name in __all__ if name.endswith("Conformance"))


def __getattr__(name: str) -> Any:
    # The pytest classes import pytest, which a plain `opnav check` must not need.
    if name in _PYTEST_CLASSES:
        from opnav.testing import conformance

        return getattr(conformance, name)
    raise AttributeError(f"module 'opnav.testing' has no attribute {name!r}")
