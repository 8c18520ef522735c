"""Everything a plugin needs, from one import::

    from opnav.plugin import hookimpl, LearnerSpec, LearningCore, LearnerContext, ComponentConfig

A plugin module implements registration hooks (`opnav.core.hookspecs`) that return spec
dataclasses; each spec's factory is called as ``factory(config, context)`` with the
component's validated options and its kind's build context. See docs/plugins/tutorial.md.
"""

from __future__ import annotations

from opnav.core.errors import ConfigError, OpnavError, PluginError, WorldError
from opnav.core.hookspecs import hookimpl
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
