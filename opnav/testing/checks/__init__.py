"""The conformance checks, one module per kind of component beside the framework.

A plugin author opens the module of their kind (`world.py`, `sensor.py`, `state_editor.py`,
`tendency.py`, `evaluator.py`, `learner.py`, `selector.py`) to read exactly the contract its
components are held to; `common.py` holds the checks of every kind (spec, build,
determinism, RNG isolation). Importing this package registers them all, in that order.
"""

from opnav.testing.checks import (  # noqa: F401 - registers the checks
    common,
    evaluator,
    learner,
    selector,
    sensor,
    state_editor,
    tendency,
    world,
)
from opnav.testing.checks.framework import (
    CHECKS,
    EXERCISES,
    Check,
    CheckFailed,
    CheckResult,
    ConformanceError,
    NotApplicable,
    Report,
    check,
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

__all__ = [
    "CHECKS",
    "EXERCISES",
    "Check",
    "CheckFailed",
    "CheckResult",
    "ConformanceError",
    "NotApplicable",
    "Report",
    "check",
    "check_component",
    "check_evaluator",
    "check_learner",
    "check_selector",
    "check_sensor",
    "check_state_editor",
    "check_tendency",
    "check_world",
    "checks_for",
    "run_check",
    "run_checks",
    "validate_skips",
]
