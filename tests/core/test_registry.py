from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pydantic
import pytest
from rich.console import Console

import opnav
from opnav.commands.console import plugins_data, print_plugins
from opnav.core import registry as core_registry
from opnav.core.errors import PluginError, UnknownComponentError
from opnav.core.hookspecs import hookimpl
from opnav.core.registry import build_registry
from opnav.core.specs import LearnerSpec, NoOptions, SelectorSpec, WorldSpec
from opnav.plugins.arena import build_arena


def test_builtins_register_every_kind(registry):
    assert "arena" in registry.names("world")
    assert "sonar-16" in registry.names("sensor")
    assert registry.get("learner", "paper").spec.name == "sigmoid-q"


def test_unknown_name_suggests_the_closest_and_lists_the_rest(registry):
    with pytest.raises(UnknownComponentError) as err:
        registry.get("learner", "sigmoid-g")
    msg = str(err.value)
    assert "did you mean 'sigmoid-q'?" in msg and "q-learning" in msg
    assert isinstance(err.value, LookupError) and not isinstance(err.value, KeyError)


def test_unknown_kind(registry):
    with pytest.raises(UnknownComponentError, match="unknown component kind 'planner'"):
        registry.names("planner")


class DuplicateArena:
    @hookimpl
    def opnav_register_worlds(self):
        return [WorldSpec(name="arena", factory=build_arena)]


def test_duplicate_name_names_both_providers():
    with pytest.raises(PluginError) as err:
        build_registry(load_entry_points=False, extra_plugins=[DuplicateArena()])
    assert "opnav.plugins.arena" in str(err.value) and "registered twice" in str(err.value)


class AliasClash:
    @hookimpl
    def opnav_register_learners(self):
        return [LearnerSpec(name="my-q", aliases=("paper",), factory=lambda c, ctx: None)]


def test_alias_clash_is_a_duplicate():
    with pytest.raises(PluginError, match="'paper' is registered twice"):
        build_registry(load_entry_points=False, extra_plugins=[AliasClash()])


def test_spec_names_must_be_kebab_case():
    with pytest.raises(PluginError, match="lower-kebab"):
        SelectorSpec(name="My_Selector", factory=lambda c, ctx: None)


def _dist(tmp_path: Path, name: str, entry: str, module_source: str | None = None) -> None:
    """A minimal installed distribution (dist-info on sys.path) with one opnav entry point."""
    info = tmp_path / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[opnav]\n{name} = {entry}\n")
    if module_source is not None:
        (tmp_path / f"{entry}.py").write_text(textwrap.dedent(module_source))


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    for var in ("OPNAV_LOAD_PLUGINS", "OPNAV_DISABLE_PLUGINS", "OPNAV_STRICT_PLUGINS"):
        monkeypatch.delenv(var, raising=False)
    return tmp_path


def test_broken_entry_point_is_reported_in_one_line_and_skipped(plugin_dir):
    _dist(plugin_dir, "brokenplug", "no_such_module_anywhere")
    reg = build_registry()
    (line,) = [p for p in reg.problems if "brokenplug" in p]
    assert "ModuleNotFoundError" in line and "\n" not in line
    assert "arena" in reg.names("world")


def test_strict_mode_makes_a_broken_plugin_fatal(plugin_dir):
    _dist(plugin_dir, "brokenplug", "no_such_module_anywhere")
    with pytest.raises(PluginError, match="brokenplug"):
        build_registry(strict=True)


def test_strict_mode_from_the_environment(plugin_dir, monkeypatch):
    _dist(plugin_dir, "brokenplug", "no_such_module_anywhere")
    monkeypatch.setenv("OPNAV_STRICT_PLUGINS", "1")
    with pytest.raises(PluginError):
        build_registry()


def test_load_plugins_empty_means_builtins_only(plugin_dir, monkeypatch):
    _dist(plugin_dir, "brokenplug", "no_such_module_anywhere")
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    assert not [p for p in build_registry().problems if "brokenplug" in p]


def test_disable_plugins_blocks_by_name(plugin_dir, monkeypatch):
    _dist(plugin_dir, "brokenplug", "no_such_module_anywhere")
    monkeypatch.setenv("OPNAV_DISABLE_PLUGINS", "other, brokenplug")
    assert not [p for p in build_registry().problems if "brokenplug" in p]


GOOD = """
from opnav.core.hookspecs import hookimpl
from opnav.core.specs import SelectorSpec, NoOptions
from opnav.plugins.selectors import Greedy

@hookimpl
def opnav_register_selectors():
    return [SelectorSpec(name="first-best", factory=lambda c, ctx: Greedy(ctx.rng), config=NoOptions)]
"""


def test_a_working_entry_point_registers_its_components(plugin_dir):
    _dist(plugin_dir, "goodplug", "goodplug_mod", GOOD)
    reg = build_registry()
    entry = reg.get("selector", "first-best")
    assert entry.plugin == "goodplug" and entry.distribution == "goodplug==0.1"


def test_misspelled_hook_is_caught_by_check_pending(plugin_dir):
    _dist(plugin_dir, "typoplug", "typoplug_mod", GOOD.replace("opnav_register_selectors", "opnav_register_selector"))
    reg = build_registry()
    (line,) = [p for p in reg.problems if "typoplug" in p]
    assert "opnav_register_selector" in line
    assert "first-best" not in reg.names("selector")


def test_plugin_raising_while_registering_is_skipped(plugin_dir):
    _dist(plugin_dir, "raiseplug", "raiseplug_mod", GOOD.replace("return [", "raise RuntimeError('boom'); return ["))
    reg = build_registry()
    (line,) = [p for p in reg.problems if "raiseplug" in p]
    assert "RuntimeError: boom" in line and "opnav_register_selectors" in line


def test_spec_of_the_wrong_kind_is_skipped(plugin_dir):
    source = GOOD.replace("SelectorSpec(name=", "__import__('opnav.core.specs').core.specs.WorldSpec(name=")
    _dist(plugin_dir, "kindplug", "kindplug_mod", source)
    reg = build_registry()
    (line,) = [p for p in reg.problems if "kindplug" in p]
    assert "returned WorldSpec, expected SelectorSpec" in line


def test_no_options_config_forbids_unknown_keys():
    with pytest.raises(pydantic.ValidationError, match="Extra inputs are not permitted"):
        NoOptions.model_validate({"x": 1})


def test_a_third_party_name_clash_is_reported_and_the_second_ignored(plugin_dir):
    source = GOOD.replace('name="first-best"', 'name="greedy"')
    _dist(plugin_dir, "clashplug", "clashplug_mod", source)
    reg = build_registry()
    (line,) = [p for p in reg.problems if "clashplug" in p]
    assert "selector 'greedy' is registered twice: by 'opnav.plugins.selectors' and by 'clashplug'" in line
    assert reg.get("selector", "greedy").plugin == "opnav.plugins.selectors"
    with pytest.raises(PluginError, match="registered twice"):
        build_registry(strict=True)


def test_strict_errors_say_failed_to_load(plugin_dir):
    _dist(plugin_dir, "brokenplug", "no_such_module_anywhere")
    with pytest.raises(PluginError, match="plugin 'brokenplug' \\(brokenplug\\) failed to load"):
        build_registry(strict=True)


def _cli(plugin_dir: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("OPNAV_") or k == "OPNAV_CACHE_DIR"}
    env["PYTHONPATH"] = os.pathsep.join([str(plugin_dir), str(Path(opnav.__file__).parents[1])])
    return subprocess.run(
        [sys.executable, "-m", "opnav", *args], env=env, capture_output=True, text=True, timeout=60, check=False
    )


BROKEN_COMMANDS = """
from opnav.plugin import hookimpl

@hookimpl
def opnav_register_commands(cli):
    raise RuntimeError("boom while adding commands")
"""


def test_a_plugin_whose_command_hook_raises_is_one_warning_and_the_cli_works(plugin_dir):
    _dist(plugin_dir, "badcmds", "badcmds_mod", BROKEN_COMMANDS)
    for args in (["--help"], ["components", "world"]):
        r = _cli(plugin_dir, *args)
        assert r.returncode == 0, r.stderr
        assert "Traceback" not in r.stderr
        (line,) = [x for x in r.stderr.splitlines() if "badcmds" in x]
        assert line == (
            "opnav: warning: plugin 'badcmds' skipped in opnav_register_commands: RuntimeError: boom while adding "
            "commands"
        )
    assert "run" in _cli(plugin_dir, "--help").stdout


def test_a_plugin_calling_sys_exit_at_import_is_one_warning_and_the_cli_works(plugin_dir):
    _dist(plugin_dir, "exiter", "exiter_mod", "import sys\nsys.exit(3)\n")
    r = _cli(plugin_dir, "components", "world")
    assert r.returncode == 0, r.stderr
    assert "arena" in r.stdout and "Traceback" not in r.stderr
    assert [x for x in r.stderr.splitlines() if "exiter" in x] == [
        "opnav: warning: plugin 'exiter' (exiter) skipped: SystemExit: 3"
    ]


def test_opnav_plugins_names_a_plugin_whose_import_is_slow_with_its_time(plugin_dir, monkeypatch):
    _dist(plugin_dir, "heavyplug", "heavyplug_mod", "from opnav.plugin import hookimpl\n")
    reg = build_registry()
    took = {p["plugin"]: p["import_s"] for p in plugins_data(reg)["plugins"]}
    assert took["heavyplug"] >= 0 and took["opnav.plugins.arena"] is None  # measured for entry points only
    monkeypatch.setattr(core_registry, "SLOW_IMPORT_S", -1.0)  # every import counts as slow: no clock raced
    out = io.StringIO()
    print_plugins(reg, Console(file=out, width=300))
    (line,) = [line for line in out.getvalue().splitlines() if "heavyplug" in line and "slow import" in line]
    assert f"plugin 'heavyplug' took {reg.import_s['heavyplug']:.1f} s to import, which every opnav" in line


def test_a_plugin_failing_to_open_a_file_at_import_is_a_warning_naming_the_file(plugin_dir):
    """Found: the warning gave the raw `[Errno 2] No such file or directory: '...'`; it is
    the file and what is wrong, as every opnav error (and a sweep's failed run) says it."""
    _dist(plugin_dir, "opener", "opener_mod", "open('/nonexistent/opnav-data.bin')\n")
    r = _cli(plugin_dir, "components", "world")
    assert r.returncode == 0, r.stderr
    assert [x for x in r.stderr.splitlines() if "opener" in x] == [
        "opnav: warning: plugin 'opener' (opener) skipped: FileNotFoundError: /nonexistent/opnav-data.bin: not found"
    ]


# ---------------------------------------------------------------- the plugin cache

#: a plugin that says when it is imported (a line in $MARKS) and registers a selector with
#: options and a command.
COUNTED = """
import os
with open(os.environ["MARKS"], "a") as marks:
    marks.write("imported\\n")

import click
from opnav.plugin import hookimpl


@click.command("hello")
@click.option("--name", default="you", help="Who to greet.")
def hello(name):
    \"\"\"Say hello from a plugin.\"\"\"
    click.echo(f"hello {name}")


@hookimpl
def opnav_register_commands(cli):
    cli.add_command(hello)


@hookimpl
def opnav_register_selectors():
    from pydantic import Field

    from opnav.plugin import ComponentConfig, SelectorSpec
    from opnav.plugins.selectors import Greedy

    class Options(ComponentConfig):
        ties: str = Field("first", description="which of equal values wins")
        weights: tuple[float, ...] = (0.5, 0.25)

    return [
        SelectorSpec(
            name="counted", aliases=("tally",), factory=lambda c, ctx: Greedy(ctx.rng), config=Options, summary="greedy"
        )
    ]
"""


@pytest.fixture
def counted(plugin_dir, monkeypatch):
    """The COUNTED plugin installed, not imported yet; gives how many times it has been imported so far."""
    marks = plugin_dir / "marks"
    marks.touch()
    monkeypatch.setenv("MARKS", str(marks))
    _dist(plugin_dir, "counted", "counted_mod", COUNTED)
    sys.modules.pop("counted_mod", None)
    yield lambda: len(marks.read_text().splitlines())
    sys.modules.pop("counted_mod", None)


def test_help_lists_a_cached_plugin_command_without_importing_the_plugin(plugin_dir, counted):
    first, second = _cli(plugin_dir, "--help"), _cli(plugin_dir, "--help")
    assert counted() == 1  # the first learnt what the plugin registers; the second read it
    assert first.stdout == second.stdout and "hello " in second.stdout and "Say hello from a plugin." in second.stdout
    assert "--name" in _cli(plugin_dir, "hello", "--help").stdout and counted() == 2  # its own help imports it
    r = _cli(plugin_dir, "hello", "--name", "cache")
    assert (r.returncode, r.stdout, counted()) == (0, "hello cache\n", 3)
    assert "hello" not in _cli(plugin_dir, "run", "--help").stdout and counted() == 3


def test_components_lists_the_same_options_from_the_cache_without_importing(plugin_dir, counted, monkeypatch):
    cold = _cli(plugin_dir, "components", "selector", "--json")
    warm = _cli(plugin_dir, "components", "selector", "--json")
    assert counted() == 1 and warm.returncode == 0, warm.stderr
    monkeypatch.setenv("OPNAV_CACHE_DIR", "")  # no cache at all
    uncached = _cli(plugin_dir, "components", "selector", "--json")
    assert cold.stdout == warm.stdout == uncached.stdout and counted() == 2
    (listed,) = [c for c in json.loads(warm.stdout) if c["name"] == "counted"]
    assert listed["aliases"] == ["tally"] and listed["plugin"] == "counted"
    assert listed["options"]["weights"] == {"type": "tuple", "default": [0.5, 0.25], "description": ""}
    monkeypatch.undo()


def test_a_listed_component_imports_its_plugin_when_it_is_built(plugin_dir, counted):
    build_registry()
    sys.modules.pop("counted_mod")
    reg = build_registry()
    assert counted() == 1 and "counted" in reg.names("selector") and "counted_mod" not in sys.modules
    assert reg.describe("selector", "counted")["options"]["ties"]["shown"] == "'first'"
    assert reg.get("selector", "tally").spec.name == "counted" and counted() == 2 and "counted_mod" in sys.modules
    assert reg.get("selector", "counted").plugin == "counted"


def test_the_cache_is_rewritten_when_the_distributions_change(plugin_dir, counted):
    build_registry()
    sys.modules.pop("counted_mod")
    _dist(plugin_dir, "goodplug", "goodplug_mod", GOOD)  # another distribution installed
    reg = build_registry()
    assert counted() == 2 and "first-best" in reg.names("selector") and "counted" in reg.names("selector")
    sys.modules.pop("counted_mod")
    assert "counted" in build_registry().names("selector") and counted() == 2


@pytest.mark.parametrize("damage", ["{not json", '{"key": 3}', "[]", "\0\0\0"])
def test_a_damaged_cache_is_ignored_and_rewritten(plugin_dir, counted, plugin_cache, damage):
    assert _cli(plugin_dir, "--help").returncode == 0
    (plugin_cache / "plugins.json").write_text(damage)
    r = _cli(plugin_dir, "--help")
    assert (r.returncode, r.stderr) == (0, "") and "hello " in r.stdout and counted() == 2
    assert json.loads((plugin_cache / "plugins.json").read_text())["records"]["counted"]["commands"]


def test_an_unwritable_cache_is_no_error(plugin_dir, counted, monkeypatch, tmp_path):
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("OPNAV_CACHE_DIR", str(tmp_path / "file" / "cache"))  # under a file: cannot be made
    for _ in range(2):
        r = _cli(plugin_dir, "--help")
        assert (r.returncode, r.stderr) == (0, "") and "hello " in r.stdout
    assert counted() == 2


def test_the_cache_folder_follows_xdg_cache_home(monkeypatch, tmp_path):
    from opnav.core import plugincache

    monkeypatch.delenv("OPNAV_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert plugincache.folder() == tmp_path / "opnav"
    monkeypatch.setenv("OPNAV_CACHE_DIR", "")
    assert plugincache.folder() is None


def test_opnav_plugins_imports_a_cached_plugin_to_list_it(plugin_dir, counted):
    assert _cli(plugin_dir, "components").returncode == 0  # the cache written
    r = _cli(plugin_dir, "plugins", "--json")
    (listed,) = [p for p in json.loads(r.stdout)["plugins"] if p["plugin"] == "counted"]
    assert counted() == 2 and "opnav_register_selectors" in listed["hooks"] and listed["import_s"] is not None


RUN_HOOK = """
import os
with open(os.environ["MARKS"], "a") as marks:
    marks.write("imported\\n")

from opnav.plugin import hookimpl


@hookimpl
def opnav_run_start(run):
    pass
"""


def test_a_plugin_with_a_run_hook_is_imported_with_every_registry(plugin_dir, counted):
    _dist(plugin_dir, "runhook", "runhook_mod", RUN_HOOK)  # counts its imports in the same marks
    for _ in range(2):
        sys.modules.pop("runhook_mod", None)
        sys.modules.pop("counted_mod", None)
        build_registry()
    assert counted() == 3  # counted: once, to be cached; runhook: by both registries
    sys.modules.pop("runhook_mod", None)


def test_a_sweep_worker_imports_a_cached_plugin_to_build_its_component(plugin_dir, counted):
    assert _cli(plugin_dir, "components").returncode == 0  # the cache written: the plugin imported once
    sweep = plugin_dir / "sweep.toml"
    sweep.write_text(
        '[sweep]\nname = "cached"\nseeds = 1\n[base.procedure]\nepisodes = 1\n'
        '[base.world]\nname = "arena"\nmax_steps = 20\n[factors]\nselector = ["counted"]\n'
    )
    r = _cli(plugin_dir, "sweep", str(sweep), "--workers", "1", "--out", str(plugin_dir / "out"), "-q")
    assert r.returncode == 0, r.stderr
    assert counted() == 3  # the parent, to resolve the sweep's configs; the worker, to build its run
    points = json.loads((plugin_dir / "out" / "aggregate.json").read_text())["points"]
    assert [p["finished"] for p in points] == [1, 1]
