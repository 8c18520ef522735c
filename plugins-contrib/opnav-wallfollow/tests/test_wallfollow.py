"""opnav-wallfollow: conformance (opnav's kit), real entry-point discovery, and behaviour on
the shipped worlds. Run after installing the package (`pip install -e plugins-contrib/opnav-wallfollow`)."""

from __future__ import annotations

import importlib.metadata as md
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from pydantic import ValidationError

import opnav
import opnav_wallfollow
import opnav_wallfollow.controller as wf
from opnav.core.registry import build_registry
from opnav.core.runner import build, run_episode
from opnav.core.types import Percept
from opnav.testing import LearnerConformance


class TestWallFollow(LearnerConformance):
    component = "wall-follow"


class TestWallFollowLeft(LearnerConformance):
    component = "wall-follow"
    options: ClassVar = {"side": "left"}


def test_discovered_through_its_entry_point() -> None:
    (ep,) = [ep for ep in md.entry_points(group="opnav") if ep.name == "wallfollow"] or [None]
    assert ep is not None, "opnav-wallfollow is not installed: pip install -e plugins-contrib/opnav-wallfollow"
    assert ep.value == "opnav_wallfollow" and ep.dist.name == "opnav-wallfollow"
    entry = build_registry().get("learner", "wall-follow")
    assert (entry.plugin, entry.distribution) == ("wallfollow", f"opnav-wallfollow=={opnav_wallfollow.__version__}")
    assert entry.spec.selector == "greedy"


def test_help_imports_the_plugin_at_most_once_and_neither_numpy_nor_pydantic(tmp_path: Path) -> None:
    """`opnav --help` imports this plugin only while the plugin cache does not know its
    commands, and then without numpy or pydantic: its top imports only `hookimpl`, its
    controller comes in when the components are listed. Once the cache knows, not at all."""
    code = (
        "import sys; from opnav.cli import main; sys.argv=['opnav', '--help']\ntry: main()\nexcept SystemExit: pass\n"
        "print(sorted(m for m in ('opnav_wallfollow', 'numpy', 'pydantic') if m in sys.modules))"
    )
    env = {**os.environ, "OPNAV_LOAD_PLUGINS": "wallfollow", "OPNAV_CACHE_DIR": str(tmp_path)}
    seen = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
        for _ in range(2)
    ]
    assert [out.strip().splitlines()[-1] for out in seen] == ["['opnav_wallfollow']", "[]"]


def episode(scenario: str, **options: object):
    registry = build_registry()
    resolved = opnav.resolve(learner="wall-follow", registry=registry, **{"world.scenario": scenario, **options})
    comp = build(resolved, registry)
    return run_episode(
        comp, 1, learn=False, selector=comp.evaluation_selector, stuck_window=100, stuck_radius=0.3
    ).stats


@pytest.mark.parametrize("scenario", ["open", "paper"])
@pytest.mark.parametrize("side", ["auto", "left", "right"])
def test_reaches_the_goal_on_the_shipped_worlds(scenario: str, side: str) -> None:
    stats = episode(scenario, **{"learner.side": side})
    assert stats.reached, f"{scenario}, side={side}: not reached in {stats.steps} steps"
    assert stats.collisions == 0


def learner(**options: object) -> wf.WallFollow:
    turns = tuple(math.radians(t) for t in (30, 10, 0, -10, -30))
    angles = np.radians([90, 45, 0, -45, -90])
    return wf.WallFollow(wf.WallFollowConfig(**options), turns, angles)


def percept(ranges: tuple[float, ...], distance: float = 5.0, bearing: float = 0.0) -> Percept:
    return Percept(max(ranges[:2]), min(ranges[1:4]), max(ranges[3:]), distance, bearing, ranges)


def test_heads_for_the_goal_when_the_way_is_clear() -> None:
    core = learner()
    assert int(np.argmax(core.values(0, percept((5.0,) * 5, bearing=math.radians(25))))) == 0  # +30 degrees
    assert core.side == 0


def test_follows_the_boundary_when_blocked_and_leaves_by_the_bug2_rule() -> None:
    core = learner(side="left")
    blocked = percept((5.0, 5.0, 0.3, 5.0, 5.0), distance=5.0)
    assert int(np.argmax(core.values(0, blocked))) == 4  # turns right, the obstacle on its left
    assert (core.side, core.hit_distance) == (wf.LEFT, 5.0)
    wall_on_left = percept((0.4, 5.0, 5.0, 5.0, 5.0), distance=4.95)
    assert int(np.argmax(core.values(0, wall_on_left))) == 2  # straight along it, at wall_distance
    clear_but_not_closer = percept((0.4, 5.0, 5.0, 5.0, 5.0), distance=4.9)
    core.values(0, clear_but_not_closer)
    assert core.side == wf.LEFT
    steps = np.arange(4.85, 4.6, -0.05)
    for d in steps:
        core.values(0, percept((0.4, 5.0, 5.0, 5.0, 5.0), distance=float(d)))
    assert core.side == 0  # 0.3 m closer than where it met the obstacle, the way clear


def test_a_bump_starts_following_and_a_new_episode_forgets_it() -> None:
    core = learner()
    core.values(0, percept((5.0,) * 5, distance=5.0))
    core.values(0, percept((5.0,) * 5, distance=5.0))  # the distance did not change: blocked
    assert core.side != 0
    core.values(0, percept((5.0,) * 5, distance=9.0))  # a jump no step can make: reset
    assert core.side == 0


def test_options_are_validated() -> None:
    with pytest.raises(ValidationError):
        wf.WallFollowConfig(side="up")


def test_runs_from_the_command_line(tmp_path: Path) -> None:
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "opnav",
            "run",
            "--learner",
            "wall-follow",
            "--episodes",
            "1",
            "-o",
            "world.scenario=open",
            "--out",
            str(tmp_path),
            "--name",
            "wf",
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "wf" / "summary.json").read_text())
    assert summary["evaluation"]["success"] is True
