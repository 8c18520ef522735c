"""What the registry holds: kind -> name -> `Entry` (a spec and the plugin that registered it),
and the components of plugins not imported yet (`Listed`, from the plugin cache).

The registry is built from the registration hooks by `opnav.core.registry`; this module is
what the config and the runner look components up in, below the hooks and the plugin loading.
Looking a listed component up (`get`) imports its plugin first; listing (`names`, `describe`)
does not.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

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


@dataclass(frozen=True)
class Listed:
    """A component of a plugin not imported yet: what the plugin cache says of it
    (`opnav.core.specs.describe`'s description)."""

    plugin: str
    distribution: str
    description: dict[str, Any]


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
    listed: dict[str, dict[str, Listed]] = field(default_factory=dict)  # kind -> name -> Listed
    pending: set[str] = field(default_factory=set)  # entry points not imported yet
    importer: Callable[[Registry, str], None] | None = None  # imports one of them into this registry

    def names(self, kind: str) -> list[str]:
        found = kind_named(kind).name
        return sorted({*self.entries[found], *self.listed.get(found, ())})

    def get(self, kind: str, name: str) -> Entry:
        """The entry for `name` or one of its aliases (its plugin imported now if it was only
        listed); unknown names suggest the closest."""
        found = kind_named(kind)
        aliases = self.aliases[found.name]
        name = aliases.get(name, name)
        listed = self.listed.get(found.name, {}).get(name)
        if listed is not None:
            self.load(listed.plugin)
        table = self.entries[found.name]
        if name in table:
            return table[name]
        known = sorted([*table, *self.listed.get(found.name, ()), *aliases])
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise UnknownComponentError(f"unknown {found.label} '{name}': {hint}known: {', '.join(known) or 'none'}")

    def describe(self, kind: str, name: str) -> dict[str, Any]:
        """`name`'s aliases, summary and options as `opnav components` shows them; a listed
        component's from the cache, its plugin not imported."""
        listed = self.listed.get(kind_named(kind).name, {}).get(name)
        if listed is not None:
            return listed.description
        from opnav.core.specs import describe

        return describe(self.get(kind, name).spec)

    def provider(self, kind: str, name: str) -> tuple[str, str]:
        """The plugin and distribution of `name`, without importing a listed one's plugin."""
        listed = self.listed.get(kind_named(kind).name, {}).get(name)
        entry = listed or self.get(kind, name)
        return entry.plugin, entry.distribution

    def load(self, plugin: str | None = None) -> None:
        """Import the pending entry point `plugin` (every pending one when None) and add its
        components; one that fails now is reported as at start-up, and its components go."""
        for name in [plugin] if plugin else sorted(self.pending):
            if name in self.pending and self.importer is not None:
                self.pending.discard(name)
                for table in self.listed.values():
                    for key in [k for k, listed in table.items() if listed.plugin == name]:
                        del table[key]
                self.importer(self, name)
