"""The hook reference: every hook of `opnav.core.hookspecs` is documented in
docs/plugins/hooks.md with its exact signature, and exercised by a test here, through a
temporary plugin registered beside the built-ins (registration hooks) or a real tiny run
(lifecycle hooks)."""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import click
import pytest
from click.testing import CliRunner

from opnav.cli import OpnavGroup, cli
from opnav.core import hookspecs
from opnav.core import registry as core_registry
from opnav.core.config import compose, resolve
from opnav.core.entries import Registry
from opnav.core.errors import PluginError
from opnav.core.hookspecs import hookimpl
from opnav.core.kinds import KINDS
from opnav.core.registry import build_registry
from opnav.core.runner import execute
from opnav.core.types import EpisodeStats
from opnav.testing import fakes, registry_with

REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "plugins" / "hooks.md"
HOOKS: dict[str, Callable] = {name: fn for name, fn in vars(hookspecs).items() if hasattr(fn, "opnav_spec")}
REGISTRATION_HOOKS = {kind.hook: name for name, kind in KINDS.items()}

HOOK_TESTS: dict[str, str] = {}


def exercises(*hooks: str) -> Callable[[Callable], Callable]:
    """Mark a test as the one exercising `hooks` (the meta-test wants one per hook)."""

    def mark(test: Callable) -> Callable:
        for hook in hooks:
            HOOK_TESTS[hook] = test.__name__
        return test

    return mark


def signature(hook: str) -> str:
    return f"{hook}{inspect.signature(HOOKS[hook])}".replace("'", "")  # annotations are strings


# ---------------------------------------------------------------- meta-tests


def test_every_hook_is_documented_with_its_signature() -> None:
    text = REFERENCE.read_text()
    missing = [signature(h) for h in HOOKS if f"`{signature(h)}`" not in text]
    assert not missing, f"{REFERENCE.name} lacks: {', '.join(missing)}"


def test_the_reference_names_no_hook_that_does_not_exist() -> None:
    named = set(re.findall(r"\b(opnav_\w+)\(", REFERENCE.read_text()))
    assert named <= set(HOOKS), f"{REFERENCE.name} documents unknown hooks: {sorted(named - set(HOOKS))}"


def test_every_hook_has_a_test() -> None:
    assert set(HOOKS) == set(HOOK_TESTS), f"hooks without a test: {sorted(set(HOOKS) - set(HOOK_TESTS))}"


# ---------------------------------------------------------------- registration hooks

_BUILTINS = build_registry(load_entry_points=False)


def hooked(kind: str) -> str:
    """The name of the hooked component of `kind`, lower-kebab."""
    return f"hooked-{kind.replace('_', '-')}"


class Components:
    """Implements every registration hook, each with one component named `hooked-<kind>`."""

    def _one(self, spec: Any, kind: str) -> list:
        return [replace(spec, name=hooked(kind), aliases=())]

    @hookimpl
    def opnav_register_worlds(self):
        return self._one(fakes.ROOM, "world")

    @hookimpl
    def opnav_register_sensors(self):
        return self._one(fakes.RAYS, "sensor")

    @hookimpl
    def opnav_register_state_editors(self):
        return self._one(fakes.SECTORS, "state-editor")

    @hookimpl
    def opnav_register_tendencies(self):
        return self._one(fakes.NO_TENDENCY, "tendency")

    @hookimpl
    def opnav_register_evaluators(self):
        return self._one(fakes.PROGRESS, "evaluator")

    @hookimpl
    def opnav_register_learners(self):
        return self._one(_BUILTINS.get("learner", "q-learning").spec, "learner")

    @hookimpl
    def opnav_register_selectors(self):
        return self._one(_BUILTINS.get("selector", "boltzmann").spec, "selector")


@exercises(*REGISTRATION_HOOKS)
def test_registration_hooks_add_components_to_the_registry() -> None:
    registry = registry_with(Components())
    for kind in KINDS:
        entry = registry.get(kind, hooked(kind))
        assert (entry.spec.name, entry.plugin) == (hooked(kind), "Components")
    assert set(REGISTRATION_HOOKS) <= set(HOOKS)


def test_a_registration_hook_returning_the_wrong_spec_is_refused() -> None:
    class Confused:
        @hookimpl
        def opnav_register_sensors(self):
            return [fakes.ROOM]

    with pytest.raises(PluginError, match="opnav_register_sensors returned WorldSpec, expected SensorSpec"):
        registry_with(Confused())


# ---------------------------------------------------------------- command line


@click.command("hello")
def hello() -> None:
    """Say hello."""
    click.echo("hello from a plugin")


class Commands:
    @hookimpl
    def opnav_register_commands(self, cli):
        cli.add_command(hello)


@exercises("opnav_register_commands")
def test_register_commands_adds_a_subcommand(monkeypatch: pytest.MonkeyPatch) -> None:
    plugins = core_registry.load_plugins(load_entry_points=False, extra_plugins=[Commands()])
    monkeypatch.setattr(core_registry, "command_plugins", lambda: plugins)
    monkeypatch.setattr(OpnavGroup, "_plugins_loaded", False)
    monkeypatch.setattr(cli, "commands", dict(cli.commands))
    result = CliRunner().invoke(cli, ["hello"])
    assert (result.exit_code, result.output) == (0, "hello from a plugin\n")
    assert "check" in cli.commands  # the built-in plugin commands arrive the same way


# ---------------------------------------------------------------- run lifecycle


class Recorder:
    """Records every lifecycle call; `interrupt_at` raises Ctrl-C after that episode."""

    def __init__(self, interrupt_at: int | None = None) -> None:
        self.calls: list[tuple[str, Any, Any]] = []
        self.interrupt_at = interrupt_at

    @hookimpl
    def opnav_run_start(self, run):
        self.calls.append(("run_start", run, None))

    @hookimpl
    def opnav_episode_end(self, run, stats):
        self.calls.append(("episode_end", run, stats))
        if stats.episode == self.interrupt_at:
            raise KeyboardInterrupt

    @hookimpl
    def opnav_run_end(self, run, outcome):
        self.calls.append(("run_end", run, outcome))


def tiny_run(registry: Registry, out: Path) -> Any:
    """Two training rounds and a greedy one, on the hooked components."""
    data = compose(
        None,
        {kind: hooked(kind) for kind in KINDS},
        ["world.max_steps=30"],
        episodes=2,
        out=str(out),
        name="hooks",
    )
    return execute(resolve(data, registry), registry)


@exercises("opnav_run_start", "opnav_episode_end", "opnav_run_end")
def test_lifecycle_hooks_in_a_real_run(tmp_path: Path) -> None:
    recorder = Recorder()
    result = tiny_run(registry_with(Components(), recorder), tmp_path)
    assert [c[0] for c in recorder.calls] == ["run_start", "episode_end", "episode_end", "episode_end", "run_end"]
    run = recorder.calls[0][1]
    assert all(c[1] is run for c in recorder.calls)
    assert run.run_dir == result.run_dir
    assert run.resolved.components["learner"][0].spec.name == "hooked-learner"
    assert run.components.world.max_steps == 30
    stats = [c[2] for c in recorder.calls if c[0] == "episode_end"]
    assert all(isinstance(s, EpisodeStats) for s in stats)
    assert [(s.episode, s.phase) for s in stats] == [(1, "train"), (2, "train"), (3, "eval")]
    assert recorder.calls[-1][2].summary == result.summary and recorder.calls[-1][2].complete is True


def test_run_end_is_called_for_an_interrupted_run(tmp_path: Path) -> None:
    recorder = Recorder(interrupt_at=1)
    with pytest.raises(KeyboardInterrupt):
        tiny_run(registry_with(Components(), recorder), tmp_path)
    assert [c[0] for c in recorder.calls] == ["run_start", "episode_end", "run_end"]
    assert recorder.calls[-1][2].complete is False


def test_an_implementation_may_take_fewer_arguments(tmp_path: Path) -> None:
    seen: list[int] = []

    class StatsOnly:
        @hookimpl
        def opnav_episode_end(self, stats):
            seen.append(stats.episode)

    tiny_run(registry_with(Components(), StatsOnly()), tmp_path)
    assert seen == [1, 2, 3]
