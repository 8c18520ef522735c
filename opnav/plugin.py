"""Everything a plugin needs, from one import::

    from opnav.plugin import hookimpl, LearnerSpec, LearningCore, LearnerContext, ComponentConfig

A plugin module implements registration hooks (`opnav.core.hookspecs`) that return spec
dataclasses; each spec's factory is called as ``factory(config, context)`` with the
component's validated options and its kind's build context. See docs/plugins/tutorial.md.

Importing this module costs only pluggy: `hookimpl` and the errors are here at once, every
other name is imported from its module on first use (PEP 562), so a plugin module that
imports just `hookimpl` at its top, and its specs inside its hooks, adds neither numpy nor
pydantic to `opnav --help`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from opnav.core.errors import ConfigError, OpnavError, PluginError, WorldError
from opnav.core.hookspecs import hookimpl

_LAZY = {
    "opnav.core.interfaces": (
        "ActionSelector",
        "BuildContext",
        "Evaluator",
        "EvaluatorContext",
        "LearnerContext",
        "LearningCore",
        "Policy",
        "RayCasting",
        "SelectorContext",
        "SensingModel",
        "SensorContext",
        "StateEditor",
        "StateEditorContext",
        "TendencyCell",
        "TendencyContext",
        "TendencyReport",
        "World",
    ),
    "opnav.core.specs": (
        "ComponentConfig",
        "EvaluatorSpec",
        "LearnerSpec",
        "NoOptions",
        "SelectorSpec",
        "SensorSpec",
        "StateEditorSpec",
        "TendencySpec",
        "WorldSpec",
    ),
    "opnav.core.types": ("EpisodeStats", "Percept", "Polygon", "Pose", "StepResult", "Transition"),
}
_MODULE_OF = {name: module for module, names in _LAZY.items() for name in names}

if TYPE_CHECKING:  # for type checkers and linters; at run time `__getattr__` imports them
    from opnav.core.interfaces import (
        ActionSelector,
        BuildContext,
        Evaluator,
        EvaluatorContext,
        LearnerContext,
        LearningCore,
        Policy,
        RayCasting,
        SelectorContext,
        SensingModel,
        SensorContext,
        StateEditor,
        StateEditorContext,
        TendencyCell,
        TendencyContext,
        TendencyReport,
        World,
    )
    from opnav.core.specs import (
        ComponentConfig,
        EvaluatorSpec,
        LearnerSpec,
        NoOptions,
        SelectorSpec,
        SensorSpec,
        StateEditorSpec,
        TendencySpec,
        WorldSpec,
    )
    from opnav.core.types import EpisodeStats, Percept, Polygon, Pose, StepResult, Transition


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'opnav.plugin' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "ActionSelector",
    "BuildContext",
    "ComponentConfig",
    "ConfigError",
    "EpisodeStats",
    "Evaluator",
    "EvaluatorContext",
    "EvaluatorSpec",
    "LearnerContext",
    "LearnerSpec",
    "LearningCore",
    "NoOptions",
    "OpnavError",
    "Percept",
    "PluginError",
    "Policy",
    "Polygon",
    "Pose",
    "RayCasting",
    "SelectorContext",
    "SelectorSpec",
    "SensingModel",
    "SensorContext",
    "SensorSpec",
    "StateEditor",
    "StateEditorContext",
    "StateEditorSpec",
    "StepResult",
    "TendencyCell",
    "TendencyContext",
    "TendencyReport",
    "TendencySpec",
    "Transition",
    "World",
    "WorldError",
    "WorldSpec",
    "hookimpl",
]
