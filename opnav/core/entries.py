"""What the registry holds: kind -> name -> `Entry` (a spec and the plugin that registered it).

The registry is built from the registration hooks by `opnav.core.registry`; this module is
what the config and the runner look components up in, below the hooks and the plugin loading.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import pluggy

from opnav.core.errors import UnknownComponentError
from opnav.core.kinds import kind_named

if TYPE_CHECKING:  # the specs import pydantic: only listing or building components needs them
    from opnav.core.specs import ComponentSpec


@dataclass(frozen=True)
class Entry:
    spec: ComponentSpec
    plugin: str
    distribution: str


@dataclass
class Registry:
    """kind -> name -> Entry, plus the aliases and the problems met while loading. A kind
    may be spelled as on the command line (`state-editor`)."""

    pm: pluggy.PluginManager
    entries: dict[str, dict[str, Entry]]
    aliases: dict[str, dict[str, str]]
    distributions: dict[str, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    import_s: dict[str, float] = field(default_factory=dict)  # entry point's plugin name -> seconds its import took

    def names(self, kind: str) -> list[str]:
        return sorted(self.entries[kind_named(kind).name])

    def get(self, kind: str, name: str) -> Entry:
        """The entry for `name` or one of its aliases; unknown names suggest the closest."""
        found = kind_named(kind)
        table = self.entries[found.name]
        aliases = self.aliases[found.name]
        name = aliases.get(name, name)
        if name in table:
            return table[name]
        known = sorted([*table, *aliases])
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise UnknownComponentError(f"unknown {found.label} '{name}': {hint}known: {', '.join(known) or 'none'}")
