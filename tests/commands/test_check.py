"""`opnav check KIND NAME`: the conformance kit from the command line."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from click.testing import CliRunner, Result

from opnav.cli import cli
from opnav.core import registry as core_registry
from opnav.core.hookspecs import hookimpl
from opnav.core.specs import WorldSpec
from opnav.core.types import StepResult
from opnav.testing import fakes, registry_with
from opnav.testing.fakes import Room, RoomConfig

SUMMARY = re.compile(r"^(\d+) passed, (\d+) failed(, (\d+) skipped)?$")


class NoResetGuard(Room):
    def __init__(self, c: RoomConfig) -> None:
        super().__init__(c)
        self._pose = self.start


class TooFast(fakes.OmniRoom):
    """A continuous world that ignores its own speed limit."""

    def command(self, v: float, omega: float) -> StepResult:
        return super().command(v, omega) if v <= 1.0 else StepResult(self.pose, False, False, 0.1 * v)


class BrokenPlugin:
    """A plugin whose world lets step() run before reset()."""

    @staticmethod
    @hookimpl
    def opnav_register_worlds():
        return [
            WorldSpec(
                name="no-reset-guard", factory=lambda c, ctx: NoResetGuard(c), config=RoomConfig, summary="broken"
            ),
            WorldSpec(
                name="omni-room", factory=lambda c, ctx: fakes.OmniRoom(c), config=RoomConfig, summary="continuous"
            ),
            WorldSpec(name="too-fast", factory=lambda c, ctx: TooFast(c), config=RoomConfig, summary="broken"),
        ]


@pytest.fixture(autouse=True)
def registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """The CLI's process-wide registry, with the kit's fakes and a broken world installed."""
    monkeypatch.setattr(core_registry, "_REGISTRY", registry_with(fakes, BrokenPlugin()))


def opnav(*args: str) -> Result:
    return CliRunner().invoke(cli, list(args))


def summary(result: Result) -> tuple[int, int, int]:
    match = SUMMARY.match(result.stdout.strip().splitlines()[-1])
    assert match, f"last line is not 'N passed, N failed': {result.stdout!r}"
    return int(match[1]), int(match[2]), int(match[4] or 0)


def test_a_conforming_component_passes() -> None:
    result = opnav("check", "world", "fake-room")
    assert result.exit_code == 0, result.output
    assert summary(result) == (13, 0, 2)
    assert "  pass  step_before_reset" in result.stdout


def test_a_broken_component_fails_with_the_message() -> None:
    result = opnav("check", "world", "no-reset-guard")
    assert result.exit_code == 1
    assert "  FAIL  step_before_reset: step(0) before reset() did not raise RuntimeError" in result.stdout
    assert summary(result) == (12, 1, 2)


def test_a_third_party_continuous_world_passes_and_a_too_fast_one_fails() -> None:
    result = opnav("check", "world", "omni-room")
    assert result.exit_code == 0, result.output
    assert "  pass  commands" in result.stdout and summary(result) == (14, 0, 1)
    result = opnav("check", "world", "too-fast")
    assert result.exit_code == 1
    assert "  FAIL  commands: command 120: moved 0.2 m, beyond the top speed 1 m/s for one period of 0.1 s" in (
        result.stdout
    )


def test_skipped_checks_show_their_reason() -> None:
    result = opnav("check", "selector", "random")
    assert result.exit_code == 0
    assert "  skip  greedy_limit: the selector does not claim a greedy limit" in result.stdout
    assert summary(result) == (7, 0, 1)
    result = opnav("check", "world", "no-reset-guard", "--skip", "step_before_reset=known, fixed in 0.2")
    assert result.exit_code == 0
    assert "  skip  step_before_reset: known, fixed in 0.2" in result.stdout


def test_slow_checks_run_with_slow() -> None:
    fast = opnav("check", "learner", "q-learning")
    assert "  skip  better_than_random: slow check (run with --slow)" in fast.stdout
    slow = opnav("check", "learner", "q-learning", "--slow")
    assert "  pass  better_than_random" in slow.stdout
    assert slow.exit_code == 0 and summary(slow)[1:] == (0, 0)


def test_options_and_limit_options() -> None:
    result = opnav("check", "selector", "boltzmann", "-o", "t0=2", "--limit", "t0=1e-6")
    assert result.exit_code == 0
    assert "  pass  greedy_limit" in result.stdout
    assert summary(result) == (8, 0, 0)
    claimed = opnav("check", "selector", "boltzmann", "--limit", "t0=5")
    assert claimed.exit_code == 1
    assert "  FAIL  greedy_limit: with options {'t0': 5} merged in" in claimed.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("check", "lerner", "x"), "error: unknown component kind 'lerner': known: world, sensor"),
        (("check", "learner", "sigmoid-qq"), "error: unknown learner 'sigmoid-qq': did you mean 'sigmoid-q'?"),
        (
            ("check", "selector", "boltzmann", "-o", "t0=-1"),
            "error: selector.t0: input should be greater than 0 (got -1)",
        ),
        (("check", "selector", "boltzmann", "-o", "tzero=1"), "error: selector.tzero: not an option of boltzmann"),
        (("check", "selector", "boltzmann", "-o", "t0"), "error: -o t0: expected KEY=VALUE"),
        (("check", "selector", "greedy", "--limit", "t0=0"), "error: selector.t0: not an option of greedy"),
        (("check", "selector", "boltzmann", "--skip", "select"), "error: --skip select: expected CHECK=REASON"),
        (
            ("check", "selector", "boltzmann", "--skip", "selcet=typo"),
            "error: --skip: 'selcet' is not a selector check",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: tuple[str, ...], message: str) -> None:
    result = opnav(*args)
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert result.stderr.startswith(message)


def test_installed_command_line() -> None:
    """The real `opnav` entry point, through the plugin command hook."""
    run = subprocess.run(
        [sys.executable, "-m", "opnav", "check", "selector", "greedy"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert "  pass  greedy_limit" in run.stdout
    assert run.stdout.strip().splitlines()[-1] == "8 passed, 0 failed"
