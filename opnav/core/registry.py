"""The component registry, built from the registration hooks' return values.

`load_plugins()` registers opnav's own plugins first, then each ``opnav`` entry point one
at a time: a plugin that fails to import, names an unknown hook or raises while registering
is reported in one line and skipped (``strict=True`` or ``OPNAV_STRICT_PLUGINS=1`` makes it
fatal). ``OPNAV_LOAD_PLUGINS=''`` loads built-ins only; ``OPNAV_LOAD_PLUGINS=a,b`` only
those entry points; ``OPNAV_DISABLE_PLUGINS=a,b`` blocks some (by entry-point or
distribution name).

A third-party plugin is imported only when a command uses it: what each entry point
registers (its commands, its components with their options) is kept between commands in
the plugin cache (`opnav.core.plugincache`), so listing the commands (`opnav --help`) or
the components imports none, and building a component, or invoking a command, imports its
plugin then (`Registry.get`, `register_commands`). A plugin with run hooks (`opnav_run_start`...)
takes part in every run: the registry imports it at once.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from types import ModuleType
from typing import TYPE_CHECKING, Any

import pluggy

import opnav
from opnav.core import hookspecs, plugincache
from opnav.core.entries import Entry, Listed, Registry
from opnav.core.errors import ConfigError, InterfaceError, OpnavError, PluginError, one_line
from opnav.core.kinds import KINDS

if TYPE_CHECKING:  # the specs import pydantic: only listing or building components needs them
    from opnav.core.specs import ComponentSpec

ENTRY_POINT_GROUP = "opnav"

#: opnav's own component plugins, by module name (imported when the registry is built).
BUILTIN_COMPONENTS: tuple[str, ...] = tuple(
    f"opnav.plugins.{m}"
    for m in [
        "arena",
        "generated",
        "sonar",
        "lidar",
        "table1",
        "table1_memory",
        "entropy",
        "evaluation",
        "sigmoid_q",
        "replay_q",
        "q_learning",
        "boltzmann",
        "selectors",
        "apf",
        "planner",
        "dwa",
        "neural_q",
        "actor_critic",
    ]
)

#: opnav's own commands, by module name; listing the commands (`opnav --help`) loads only
#: these and the third-party plugins, not the components.
BUILTIN_COMMANDS: tuple[str, ...] = tuple(
    f"opnav.commands.{m}"
    for m in ["run", "compare", "components", "plugins", "check", "sweep", "report", "eval", "reproduce", "oracle"]
)

BUILTINS: tuple[str, ...] = BUILTIN_COMPONENTS + BUILTIN_COMMANDS


@dataclass
class Plugins:
    """A plugin manager with every plugin that loaded, and what is known of them.

    `trusted` are opnav's own plugins and those registered in-process: an error of theirs
    propagates, where a third-party plugin's is reported in `problems` and skipped.
    """

    pm: pluggy.PluginManager
    distributions: dict[str, str]  # plugin name -> "distribution==version"
    trusted: frozenset[str]
    problems: list[str]
    import_s: dict[str, float] = field(default_factory=dict)  # entry point's plugin name -> seconds (`_import`)
    cache: plugincache.Cache | None = None  # what the cache knows of the installed entry points
    points: dict[str, plugincache.EntryPoint] = field(default_factory=dict)  # the entry points imported
    deferred: dict[str, plugincache.EntryPoint] = field(default_factory=dict)  # those left for later
    failed: set[str] = field(default_factory=set)  # entry points skipped for a problem: never cached


def _split_env(var: str) -> list[str] | None:
    raw = os.environ.get(var)
    if raw is None:
        return None
    return [p.strip() for p in raw.split(",") if p.strip()]


def load_plugins(
    *,
    load_entry_points: bool = True,
    strict: bool = False,
    extra_plugins: Sequence[object] = (),
    builtins: Sequence[str] = BUILTINS,
    defer: Callable[[plugincache.Record], bool] | None = None,
) -> Plugins:
    """Register opnav's own plugins (`builtins`), then `extra_plugins` (objects with hook
    implementations, trusted: for tests and programs that compose opnav in-process), then
    each entry point of the ``opnav`` group, one at a time, but those whose cached record
    `defer` accepts (they are `Plugins.deferred`)."""
    pm = pluggy.PluginManager("opnav")
    pm.add_hookspecs(hookspecs)
    version = f"opnav=={opnav.__version__}"  # not `importlib.metadata`'s: reading it costs `opnav --help` 50 ms
    dists: dict[str, str] = {}
    for module in builtins:
        pm.register(importlib.import_module(module), name=module)
        dists[module] = version
    for plugin in extra_plugins:
        name = getattr(plugin, "__name__", None) or type(plugin).__name__
        dists[pm.register(plugin, name=None if pm.has_plugin(name) else name) or ""] = "(in-process)"
    pm.check_pending()
    plugins = Plugins(pm, dists, frozenset(dists), [])
    if load_entry_points:
        _load_entry_points(plugins, strict, defer)
    return plugins


def _load_entry_points(plugins: Plugins, strict: bool, defer: Callable[[plugincache.Record], bool] | None) -> None:
    only = _split_env("OPNAV_LOAD_PLUGINS")
    blocked = set(_split_env("OPNAV_DISABLE_PLUGINS") or ())
    if only == []:
        return
    plugins.cache = plugincache.read(ENTRY_POINT_GROUP)
    for ep in plugins.cache.entry_points:
        if (only is not None and ep.name not in only) or ep.name in blocked or ep.dist in blocked:
            continue
        record = plugins.cache.records.get(ep.name)
        if defer is not None and record is not None and defer(record):
            plugins.deferred[ep.name] = ep
            plugins.distributions[ep.name] = ep.distribution
        else:
            _register(plugins, ep, strict)


def _register(plugins: Plugins, ep: plugincache.EntryPoint, strict: bool) -> bool:
    """Import the entry point `ep` and register it; a failure is reported in one line and skipped."""
    pm = plugins.pm
    try:
        pm.register(_import(ep, plugin_timeout()), name=ep.name)
        pm.check_pending()
    except (Exception, SystemExit) as exc:  # a broken third-party plugin must not take the CLI down
        if pm.has_plugin(ep.name):
            pm.unregister(name=ep.name)
        plugins.failed.add(ep.name)
        _problem(plugins.problems, strict, f"plugin '{ep.name}' ({ep.dist}) skipped: {one_line(exc)}")
        return False
    plugins.distributions[ep.name] = ep.distribution
    plugins.import_s[ep.name] = _IMPORT_S.get(ep.value, 0.0)
    plugins.points[ep.name] = ep
    return True


def _learn(plugins: Plugins, name: str, **known: list[dict[str, Any]]) -> bool:
    """Keep in the cache's record of the imported entry point `name` what it registers
    (`commands=`, `components=`), unless it met a problem; whether anything was new."""
    if plugins.cache is None or name in plugins.failed or name not in plugins.points:
        return False
    hooks = sorted(h.name for h in plugins.pm.get_hookcallers(plugins.pm.get_plugin(name)) or ())
    record = plugins.cache.records.setdefault(name, plugincache.Record(hooks, plugins.import_s.get(name, 0.0)))
    new = {what: value for what, value in known.items() if getattr(record, what) is None}
    for what, value in new.items():
        setattr(record, what, value)
    return bool(new)


#: an entry point whose import takes longer is named by `opnav plugins` with its time: every
#: command that uses one of its components or commands pays it (and any command, while the
#: plugin cache is not written).
SLOW_IMPORT_S = 0.1

#: entry point value -> seconds its first import in this process took; a later load of the
#: same plugin (the components' registry after the commands') finds it imported.
_IMPORT_S: dict[str, float] = {}


#: seconds a plugin may take to import (OPNAV_PLUGIN_TIMEOUT): one that hung at import hung `opnav --help`.
PLUGIN_TIMEOUT_S = 10.0


def plugin_timeout() -> float:
    """`OPNAV_PLUGIN_TIMEOUT` in seconds (default `PLUGIN_TIMEOUT_S`); a bad value is a ConfigError naming it."""
    raw = os.environ.get("OPNAV_PLUGIN_TIMEOUT") or str(PLUGIN_TIMEOUT_S)
    try:
        limit = float(raw)
    except ValueError:
        limit = math.nan
    if not limit > 0 or math.isinf(limit):
        raise ConfigError(f"OPNAV_PLUGIN_TIMEOUT: expected seconds, a number > 0 (got {raw!r})")
    return limit


def _import(ep: plugincache.EntryPoint, limit: float) -> object:
    """`ep.load()` with what it prints sent to stderr (found: a plugin printing at import
    corrupted `--json` output), in a thread given `OPNAV_PLUGIN_TIMEOUT` seconds: a plugin
    still importing then is skipped (its thread is left behind, a daemon that exit ends)."""
    done: list[object] = []
    failed: list[BaseException] = []

    def load() -> None:
        try:
            t0 = time.perf_counter()
            module, _, attr = ep.value.partition(":")
            found: Any = importlib.import_module(module.strip())
            for part in filter(None, attr.strip().split(".")):
                found = getattr(found, part)
            done.append(found)
            _IMPORT_S.setdefault(ep.value, time.perf_counter() - t0)
        except BaseException as exc:  # handed to the caller's one-line report
            failed.append(exc)

    thread = threading.Thread(target=load, name=f"opnav plugin {ep.name}", daemon=True)
    with contextlib.redirect_stdout(sys.stderr):  # here, not in the thread: a hung one must not keep it
        thread.start()
        thread.join(limit)
    if failed:
        raise failed[0]
    if not done:
        raise PluginError(f"still importing after {limit:g} s (OPNAV_PLUGIN_TIMEOUT sets the limit)")
    return done[0]


def collect_specs(
    plugins: Plugins, strict: bool, only: str | None = None, into: Registry | None = None
) -> tuple[dict[str, dict[str, Entry]], dict[str, dict[str, str]]]:
    """kind -> name -> Entry and kind -> alias -> name, from every registration hook (of the
    plugin `only`, when given, added to the tables of `into`).

    Each implementation is called alone, so one plugin raising does not hide the others;
    a name registered twice names both providers.
    """
    from opnav.core.specs import spec_class

    entries = into.entries if into else {k: {} for k in KINDS}
    aliases = into.aliases if into else {k: {} for k in KINDS}
    for kind, row in KINDS.items():
        hook, spec_cls = row.hook, spec_class(kind)
        for impl in getattr(plugins.pm.hook, hook).get_hookimpls():  # in registration order: built-ins first
            plugin = impl.plugin_name
            if only is not None and plugin != only:
                continue
            trusted = plugin in plugins.trusted
            try:
                specs = list(impl.function() or ())
                for spec in specs:
                    if not isinstance(spec, spec_cls):
                        raise PluginError(f"{hook} returned {type(spec).__name__}, expected {spec_cls.__name__}")
            except (Exception, SystemExit) as exc:
                if trusted:
                    raise
                plugins.failed.add(plugin)
                _problem(
                    plugins.problems,
                    strict,
                    f"plugin '{plugin}' skipped in {hook}: {one_line(exc)}",
                )
                continue
            for spec in specs:
                clash = _clash(entries[kind], aliases[kind], spec)
                if clash is not None:
                    message = f"{row.label} '{clash[0]}' is registered twice: by '{clash[1]}' and by '{plugin}'"
                    if trusted:
                        raise PluginError(message)
                    plugins.failed.add(plugin)
                    _problem(plugins.problems, strict, f"{message}; the second is ignored")
                    continue
                entries[kind][spec.name] = Entry(spec, plugin, plugins.distributions.get(plugin, "?"))
                aliases[kind].update({a: spec.name for a in spec.aliases})
    return entries, aliases


def _listable(record: plugincache.Record) -> bool:
    """Whether the registry may list an entry point's components from its record, leaving the
    import for later: they are known, and it has no run hook (which every run calls)."""
    return record.components is not None and all(h.startswith("opnav_register_") for h in record.hooks)


def build_registry(
    *, load_entry_points: bool = True, strict: bool | None = None, extra_plugins: Sequence[object] = ()
) -> Registry:
    """Load the plugins and collect their specs into a Registry; the components of the entry
    points the cache describes are listed, their plugins imported when one is looked up."""
    from opnav.core.specs import describe

    strict = strict_from_env() if strict is None else strict
    plugins = load_plugins(
        load_entry_points=load_entry_points, strict=strict, extra_plugins=extra_plugins, defer=_listable
    )
    entries, aliases = collect_specs(plugins, strict)
    importer = partial(_import_pending, plugins, strict)
    registry = Registry(
        plugins.pm, entries, aliases, plugins.distributions, plugins.problems, plugins.import_s, importer=importer
    )
    for name, ep in plugins.deferred.items():
        registry.pending.add(name)
        for about in (plugins.cache.records[name].components or []) if plugins.cache else []:
            kind, names = about["kind"], (about["name"], *about["aliases"])
            if kind not in entries or any(n in entries[kind] or n in aliases[kind] for n in names):
                registry.load(name)  # a clash: reported by the import, as without the cache
                break
            registry.listed.setdefault(kind, {})[about["name"]] = Listed(name, ep.distribution, about)
            aliases[kind].update({a: about["name"] for a in about["aliases"]})
    described = [
        (e.plugin, {"kind": kind, "name": name, **describe(e.spec)})
        for kind, table in entries.items()
        for name, e in table.items()
        if e.plugin in plugins.points
    ]
    learnt = [_learn(plugins, p, components=[d for owner, d in described if owner == p]) for p in plugins.points]
    if any(learnt) and plugins.cache is not None:
        plugincache.write(plugins.cache)
    return registry


def _import_pending(plugins: Plugins, strict: bool, registry: Registry, name: str) -> None:
    """Import the deferred entry point `name` into `registry` (`Registry.load`)."""
    if _register(plugins, plugins.deferred.pop(name), strict):
        collect_specs(plugins, strict, only=name, into=registry)
    warn(plugins.problems)


_REGISTRY: Registry | None = None


def get_registry() -> Registry:
    """The process-wide registry, built on first use."""
    global _REGISTRY
    if _REGISTRY is None:
        _REGISTRY = build_registry()
        warn(_REGISTRY.problems)
    return _REGISTRY


def command_plugins() -> Plugins:
    """What may add commands: opnav's commands, and the third-party plugins whose commands the
    cache does not know (the others are deferred). Cheap: the component plugins (numpy,
    pymunk...) are not imported."""
    plugins = load_plugins(strict=strict_from_env(), builtins=BUILTIN_COMMANDS, defer=lambda r: r.commands is not None)
    warn(plugins.problems)
    return plugins


def register_commands(cli: Any) -> dict[str, Callable[[], None]]:
    """Call every plugin's `opnav_register_commands(cli)`, each alone, what it prints sent to stderr.

    A third-party implementation that raises (or calls `sys.exit`) is reported in one line
    and skipped, so every other command still works; one that replaces a command already
    there (`run`) is undone and reported; opnav's own propagate. Under
    `OPNAV_STRICT_PLUGINS=1` the failure is fatal.

    A deferred plugin's commands are added as placeholders with their cached help (what
    `opnav --help` shows); returned is, per placeholder, what imports the plugin and adds
    its real commands, for the command line to call when one is invoked.
    """
    import click

    strict = strict_from_env()
    plugins = command_plugins()
    learnt = [
        _add_commands(cli, plugins, impl, strict) for impl in plugins.pm.hook.opnav_register_commands.get_hookimpls()
    ]
    learnt += [_learn(plugins, name, commands=[]) for name in plugins.points]  # those without commands
    if any(learnt) and plugins.cache is not None:
        plugincache.write(plugins.cache)
    loaders: dict[str, Callable[[], None]] = {}
    for name, ep in plugins.deferred.items():
        placeholders: list[str] = []
        load = partial(_import_commands, cli, plugins, name, placeholders, strict)
        for command in (plugins.cache.records[name].commands or []) if plugins.cache else []:
            if command["name"] in cli.commands:
                warn([f"plugin '{name}' ({ep.dist}) may not replace the command '{command['name']}': ignored"])
                continue
            cli.add_command(click.Command(**command))
            placeholders.append(command["name"])
            loaders[command["name"]] = load
    return loaders


def _add_commands(cli: Any, plugins: Plugins, impl: Any, strict: bool) -> bool:
    """Call one plugin's `opnav_register_commands(cli)` (`register_commands`); what a
    third-party plugin added, without a problem, is kept in the cache (whether it was new)."""
    plugin = impl.plugin_name
    before = dict(cli.commands)
    problems: list[str] = []
    try:
        with contextlib.redirect_stdout(sys.stderr):
            impl.function(cli=cli)
    except (Exception, SystemExit) as exc:
        if plugin.startswith("opnav."):
            raise
        _problem(
            problems,
            strict,
            f"plugin '{plugin}' skipped in opnav_register_commands: {one_line(exc)}",
        )
    for name in [n for n, command in before.items() if cli.commands.get(n) is not command]:
        cli.commands[name] = before[name]
        _problem(
            problems,
            strict,
            f"plugin '{plugin}' ({plugins.distributions.get(plugin, '?').partition('==')[0]}) may not replace the "
            f"command '{name}': ignored",
        )
    warn(problems)
    if problems:
        plugins.failed.add(plugin)
    added = [c for n, c in cli.commands.items() if n not in before]
    about = [{"name": c.name, "help": c.help, "short_help": c.short_help, "hidden": c.hidden} for c in added]
    return _learn(plugins, plugin, commands=about)


def _import_commands(cli: Any, plugins: Plugins, name: str, placeholders: list[str], strict: bool) -> None:
    """Import the deferred entry point `name` and add its real commands in place of its placeholders."""
    if name not in plugins.deferred:
        return
    for command in placeholders:
        cli.commands.pop(command, None)
    if _register(plugins, plugins.deferred.pop(name), strict):
        for impl in plugins.pm.hook.opnav_register_commands.get_hookimpls():
            if impl.plugin_name == name:
                _add_commands(cli, plugins, impl, strict)
    warn(plugins.problems)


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


@contextmanager
def plugin_failures(registry: Registry, suspects: Sequence[Entry] = ()) -> Iterator[None]:
    """Run the block; an exception that is no opnav error (a plugin's bug) leaves it as the
    one-line `plugin_failure`. A run's own handlers have written what finished by then."""
    try:
        yield
    except (OpnavError, OSError):
        raise
    except Exception as exc:
        raise plugin_failure(exc, registry, suspects) from exc


def plugin_failure(exc: BaseException, registry: Registry, suspects: Sequence[Entry] = ()) -> PluginError:
    """An exception a run met, as one line like a plugin's failure at load time: the plugin
    and its distribution, then `Type: first line`. The plugin is the one whose package holds
    the innermost frame of the traceback (a factory, a hook, an option validator), or the one
    of the component an `InterfaceError` names (values of the wrong length, found in opnav's
    own code); else the only third-party component among `suspects` (a lazy factory naming a
    missing module fails in opnav's own code)."""
    packages: dict[str, tuple[str, str]] = {}
    for name, plugin in registry.pm.list_name_plugin():
        dist = registry.distributions.get(name, "opnav==")
        if not dist.startswith("opnav=="):
            packages[_package(plugin)] = (name, dist)
    for entry in (e for table in registry.entries.values() for e in table.values()):
        if not entry.distribution.startswith("opnav=="):
            packages.setdefault(_package(entry.spec.factory), (entry.plugin, entry.distribution))
    culprit = None
    tb = exc.__traceback__
    while tb is not None:
        culprit = packages.get(tb.tb_frame.f_globals.get("__name__", "").partition(".")[0], culprit)
        tb = tb.tb_next
    if culprit is None and isinstance(exc, InterfaceError):
        culprit = packages.get(_package(exc.component))
    if culprit is None:
        third_party = {(e.plugin, e.distribution) for e in suspects if not e.distribution.startswith("opnav==")}
        culprit = third_party.pop() if len(third_party) == 1 else None
    what = one_line(exc)
    if culprit is None:
        return PluginError(f"{what} (opnav --debug shows the traceback)")
    return PluginError(f"plugin '{culprit[0]}' ({culprit[1]}) failed: {what}")


def _package(obj: object) -> str:
    """The top-level package of a plugin (a module or an object) or of a factory (a callable,
    or a lazy `module:attr`)."""
    if isinstance(obj, str):
        name = obj.partition(":")[0]
    elif isinstance(obj, ModuleType):
        name = obj.__name__
    else:
        name = getattr(obj, "__module__", None) or type(obj).__module__
    return name.partition(".")[0]
