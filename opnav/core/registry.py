"""The component registry, built from the registration hooks' return values.

`plugin_manager()` registers opnav's own plugins first, then each ``opnav`` entry point one
at a time: a plugin that fails to import, names an unknown hook or raises while registering
is reported in one line and skipped (``strict=True`` or ``OPNAV_STRICT_PLUGINS=1`` makes it
fatal). ``OPNAV_LOAD_PLUGINS=''`` loads built-ins only; ``OPNAV_LOAD_PLUGINS=a,b`` only
those entry points; ``OPNAV_DISABLE_PLUGINS=a,b`` blocks some (by entry-point or
distribution name).
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata as md
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

import pluggy

from opnav.core import hookspecs
from opnav.core.errors import PluginError, UnknownComponentError
from opnav.core.specs import KINDS, ComponentSpec
from opnav.plugins import BUILTIN_PLUGINS, COMMAND_PLUGINS

ENTRY_POINT_GROUP = "opnav"


@dataclass(frozen=True)
class Entry:
    spec: ComponentSpec
    plugin: str
    distribution: str


@dataclass
class Registry:
    """kind -> name -> Entry, plus the aliases and the problems met while loading."""

    pm: pluggy.PluginManager
    entries: dict[str, dict[str, Entry]]
    aliases: dict[str, dict[str, str]]
    distributions: dict[str, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    def names(self, kind: str) -> list[str]:
        return sorted(self.entries[_kind(kind)])

    def get(self, kind: str, name: str) -> Entry:
        """The entry for `name` or one of its aliases; unknown names suggest the closest."""
        kind = _kind(kind)
        table = self.entries[kind]
        name = self.aliases[kind].get(name, name)
        if name in table:
            return table[name]
        known = sorted([*table, *self.aliases[kind]])
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise UnknownComponentError(f"unknown {kind} '{name}': {hint}known: {', '.join(known) or 'none'}")


def _kind(kind: str) -> str:
    if kind not in KINDS:
        raise UnknownComponentError(f"unknown component kind '{kind}': known: {', '.join(KINDS)}")
    return kind


def _split_env(var: str) -> list[str] | None:
    raw = os.environ.get(var)
    if raw is None:
        return None
    return [p.strip() for p in raw.split(",") if p.strip()]


def plugin_manager(
    *,
    load_entry_points: bool = True,
    strict: bool = False,
    extra_plugins: Sequence[object] = (),
    builtins: Sequence[str] = BUILTIN_PLUGINS,
) -> tuple[pluggy.PluginManager, dict[str, str], list[str]]:
    """Build the plugin manager; returns it, plugin -> distribution (name==version), problems.

    `extra_plugins` (objects with hook implementations) register after the built-ins, as
    trusted code: for tests and programs that compose opnav in-process. `builtins` limits
    opnav's own plugins (listing the commands needs only `COMMAND_PLUGINS`).
    """
    pm = pluggy.PluginManager("opnav")
    pm.add_hookspecs(hookspecs)
    dists: dict[str, str] = {}
    problems: list[str] = []
    for module in builtins:
        pm.register(importlib.import_module(module), name=module)
        dists[module] = f"opnav=={_version('opnav')}"
    for plugin in extra_plugins:
        name = getattr(plugin, "__name__", None) or type(plugin).__name__
        dists[pm.register(plugin, name=None if pm.has_plugin(name) else name) or ""] = "(in-process)"
    pm.check_pending()
    if not load_entry_points:
        return pm, dists, problems
    only = _split_env("OPNAV_LOAD_PLUGINS")
    blocked = set(_split_env("OPNAV_DISABLE_PLUGINS") or ())
    for ep in md.entry_points(group=ENTRY_POINT_GROUP):
        dist = ep.dist.name if ep.dist is not None else "?"
        if (only is not None and ep.name not in only) or ep.name in blocked or dist in blocked:
            continue
        try:
            pm.register(ep.load(), name=ep.name)
            pm.check_pending()
        except Exception as exc:  # a broken third-party plugin must not take the CLI down
            if pm.has_plugin(ep.name):
                pm.unregister(name=ep.name)
            _problem(problems, strict, f"plugin '{ep.name}' ({dist}) skipped: {type(exc).__name__}: {_first_line(exc)}")
            continue
        dists[ep.name] = f"{dist}=={ep.dist.version if ep.dist else '?'}"
    return pm, dists, problems


def build_registry(
    *, load_entry_points: bool = True, strict: bool | None = None, extra_plugins: Sequence[object] = ()
) -> Registry:
    """Collect every plugin's specs into a Registry; duplicate names name both providers."""
    strict = strict_from_env() if strict is None else strict
    pm, dists, problems = plugin_manager(load_entry_points=load_entry_points, strict=strict, extra_plugins=extra_plugins)
    entries: dict[str, dict[str, Entry]] = {k: {} for k in KINDS}
    aliases: dict[str, dict[str, str]] = {k: {} for k in KINDS}
    for kind, (hook, spec_cls) in KINDS.items():
        # Call each implementation alone, so one plugin raising does not hide the others.
        for impl in getattr(pm.hook, hook).get_hookimpls():  # in registration order: built-ins first
            plugin = impl.plugin_name
            try:
                specs = list(impl.function() or ())
                for spec in specs:
                    if not isinstance(spec, spec_cls):
                        raise PluginError(f"{hook} returned {type(spec).__name__}, expected {spec_cls.__name__}")
            except Exception as exc:
                if plugin in BUILTIN_PLUGINS or dists.get(plugin) == "(in-process)":
                    raise
                _problem(problems, strict, f"plugin '{plugin}' skipped in {hook}: {type(exc).__name__}: {_first_line(exc)}")
                continue
            for spec in specs:
                clash = _clash(entries[kind], aliases[kind], spec)
                if clash is not None:
                    message = f"{kind} '{clash[0]}' is registered twice: by '{clash[1]}' and by '{plugin}'"
                    if plugin in BUILTIN_PLUGINS or dists.get(plugin) == "(in-process)":
                        raise PluginError(message)
                    _problem(problems, strict, f"{message}; the second is ignored")
                    continue
                entry = Entry(spec, plugin, dists.get(plugin, "?"))
                entries[kind][spec.name] = entry
                aliases[kind].update({a: spec.name for a in spec.aliases})
    return Registry(pm, entries, aliases, dists, problems)


_REGISTRY: Registry | None = None


def get_registry() -> Registry:
    """The process-wide registry, built on first use."""
    global _REGISTRY
    if _REGISTRY is None:
        _REGISTRY = build_registry()
        warn(_REGISTRY.problems)
    return _REGISTRY


def command_plugin_manager() -> pluggy.PluginManager:
    """A plugin manager holding only what may add commands: opnav's command plugins and the
    third-party plugins. Cheap: the component plugins (numpy, pymunk...) are not imported."""
    pm, _, problems = plugin_manager(strict=strict_from_env(), builtins=COMMAND_PLUGINS)
    warn(problems)
    return pm


def strict_from_env() -> bool:
    return os.environ.get("OPNAV_STRICT_PLUGINS", "") not in ("", "0")


_WARNED: set[str] = set()


def warn(problems: Sequence[str]) -> None:
    """Print each plugin problem once per process, as one line on stderr."""
    for line in problems:
        if line not in _WARNED:
            _WARNED.add(line)
            print(f"opnav: warning: {line}", file=sys.stderr)


def _clash(table: dict[str, Entry], aliases: dict[str, str], spec: ComponentSpec) -> tuple[str, str] | None:
    """(name, plugin) of an already registered component that `spec` would shadow."""
    for name in (spec.name, *spec.aliases):
        other = table.get(name) or table.get(aliases.get(name, ""))
        if other is not None:
            return name, other.plugin
    return None


def _problem(problems: list[str], strict: bool, message: str) -> None:
    if strict:
        raise PluginError(message.replace(" skipped", " failed to load", 1))
    problems.append(message)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else ""


def _version(dist: str) -> str:
    try:
        return md.version(dist)
    except md.PackageNotFoundError:
        return "unknown"
