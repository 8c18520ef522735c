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
from typing import Any

from opnav.core.errors import ConfigError, OpnavError, PluginError, WorldError
from opnav.core.hookspecs import hookimpl
from opnav.core.kinds import KINDS, load

#: name -> its module, for the names that are not one kind's own.
_MODULE_OF: dict[str, str] = {
    **dict.fromkeys(("BuildContext", "Commanded", "Policy", "RayCasting", "TendencyReport"), "opnav.core.interfaces"),
    **dict.fromkeys(("ComponentConfig", "NoOptions"), "opnav.core.specs"),
    **dict.fromkeys(("EpisodeStats", "Percept", "Polygon", "Pose", "StepResult", "Transition"), "opnav.core.types"),
}

#: name -> where `load` finds it, for each kind's interface, build context and spec class.
_KIND_NAMES: dict[str, tuple[str, str]] = {
    ref.rpartition(":")[2]: (ref, module)
    for kind in KINDS.values()
    for ref, module in (
        (kind.interface, "opnav.core.interfaces"),
        (kind.context, "opnav.core.interfaces"),
        (kind.spec_name, "opnav.core.specs"),
    )
}


def __getattr__(name: str) -> Any:
    if name in _MODULE_OF:
        value = getattr(importlib.import_module(_MODULE_OF[name]), name)
    elif name in _KIND_NAMES:
        value = load(*_KIND_NAMES[name])
    else:
        raise AttributeError(f"module 'opnav.plugin' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = ["ConfigError", "OpnavError", "PluginError", "WorldError", "hookimpl", *sorted({*_MODULE_OF, *_KIND_NAMES})]
