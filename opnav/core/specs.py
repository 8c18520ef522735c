"""Spec dataclasses: what a registration hook returns, one class per kind of component
(`opnav.core.kinds`).

A spec names a component, says how to build it (`factory`, a callable or a lazy
``"module:attr"`` string so that listing `neural-q` never imports torch) and which pydantic
model validates its options (`config`, with ``extra="forbid"``).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict

from opnav.core.errors import PluginError
from opnav.core.kinds import KINDS

#: component names: lower-kebab-case, e.g. `sonar-16`.
NAME_PATTERN = re.compile(r"^[a-z][a-z0-9]*(-[a-z0-9]+)*$")


class ComponentConfig(BaseModel):
    """Base of every component's options: unknown keys are errors, values are re-validated."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)


class NoOptions(ComponentConfig):
    """For components without options."""


@dataclass(frozen=True)
class ComponentSpec:
    kind: ClassVar[str] = "component"
    name: str
    factory: Callable[..., Any] | str
    config: type[ComponentConfig] = NoOptions
    summary: str = ""
    aliases: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for n in (self.name, *self.aliases):
            if not NAME_PATTERN.match(n):
                raise PluginError(f"{self.kind} name {n!r} is not lower-kebab-case (e.g. 'sonar-16')")
        if not (isinstance(self.config, type) and issubclass(self.config, BaseModel)):
            raise PluginError(f"{self.kind} {self.name!r}: config must be a pydantic model class")
        if self.config.model_config.get("extra") != "forbid":
            raise PluginError(f"{self.kind} {self.name!r}: config {self.config.__name__} must set extra='forbid'")

    def build(self, options: ComponentConfig, context: Any) -> Any:
        """Import the factory if it is a lazy string, and call it."""
        factory = self.factory
        if isinstance(factory, str):
            module, _, attr = factory.partition(":")
            factory = getattr(importlib.import_module(module), attr)
        return factory(options, context)


@dataclass(frozen=True)
class EvaluatorSpec(ComponentSpec):
    """An evaluation signal. `goal_terms` are its options that make V depend on the target
    (the paper's beta1, beta2, beta4): its goal-blind control sets them to 0
    (`opnav.core.controls`). None means undeclared, and the goal-blind control is refused;
    an evaluator that never looks at the target declares ()."""

    kind: ClassVar[str] = "evaluator"
    goal_terms: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        unknown = [t for t in self.goal_terms or () if t not in self.config.model_fields]
        if unknown:
            raise PluginError(
                f"evaluator {self.name!r}: goal_terms {unknown} are not options of {self.config.__name__}"
            )


@dataclass(frozen=True)
class LearnerSpec(ComponentSpec):
    """A learning core. `selector` is the selector a run uses when none is named
    (a non-trainable controller such as APF wants `greedy`)."""

    kind: ClassVar[str] = "learner"
    selector: str | None = None


def describe(spec: ComponentSpec) -> dict[str, Any]:
    """What `opnav components` shows of a component, as JSON data (the plugin cache keeps it):
    its aliases, summary and each option's type, default (as JSON and as Python writes it)
    and description."""
    options = {}
    for option, field in spec.config.model_fields.items():
        default = field.get_default(call_default_factory=True)
        options[option] = {
            "type": getattr(field.annotation, "__name__", None) or str(field.annotation).replace("typing.", ""),
            "default": _jsonable(default),
            "shown": repr(default),
            "description": field.description or "",
        }
    return {"aliases": list(spec.aliases), "summary": spec.summary, "options": options}


def _jsonable(value: Any) -> Any:
    if isinstance(value, (str, int, float, bool, type(None))):
        return value
    return list(value) if isinstance(value, (tuple, list)) else repr(value)


#: the spec classes that add fields of their own; every other kind's is derived from its row.
_OWN: dict[str, type[ComponentSpec]] = {cls.kind: cls for cls in (EvaluatorSpec, LearnerSpec)}


@cache
def spec_class(kind: str) -> type[ComponentSpec]:
    """The spec class of `kind` (a row of `opnav.core.kinds.KINDS`): `EvaluatorSpec` and
    `LearnerSpec` as written above, else a `ComponentSpec` named after the kind (`WorldSpec`)."""
    if kind in _OWN:
        return _OWN[kind]
    name = KINDS[kind].spec_name
    namespace = {"kind": kind, "__module__": __name__, "__qualname__": name}
    return dataclass(frozen=True)(type(name, (ComponentSpec,), namespace))


def __getattr__(name: str) -> type[ComponentSpec]:
    """`WorldSpec`, `SensorSpec`, ...: the derived spec classes, by name."""
    for kind in KINDS.values():
        if kind.spec_name == name:
            return spec_class(kind.name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
