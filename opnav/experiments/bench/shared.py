"""What the measurement families share: the paper's configuration, CPU time per unit of work,
the files they run or fill in (`programs/`, shipped as package data)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Mapping
from importlib import resources
from typing import Any

from opnav.core import config as cfg
from opnav.core.entries import Registry
from opnav.core.runner import run_episode


def paper_config(registry: Registry, episodes: int, seed: int = 0, overrides: tuple[str, ...] = ()) -> cfg.Resolved:
    """The paper's configuration, all defaults (Sec. IV-A), with `episodes` rounds."""
    return cfg.resolve(cfg.compose(None, None, list(overrides), episodes=episodes, seed=seed), registry)


def cpu_us(fn: Callable[[], int]) -> float:
    """CPU microseconds per unit of `fn()`, which returns how many units it did."""
    t0 = time.process_time()
    n = fn()
    return (time.process_time() - t0) * 1e6 / max(n, 1)


def interleaved(comps: Mapping[str, Any], rounds: int, part: Mapping[str, Callable[[], int]]) -> dict[str, Any]:
    """Per name of `comps`: the median CPU us per step of its learning rounds 1..`rounds`, the
    worlds' rounds interleaved (so a drift of the machine falls on all alike), and the median
    `cpu_us` of its `part` (a piece of the step timed alone) after each round."""
    per_step: dict[str, list[float]] = {name: [] for name in comps}
    alone: dict[str, list[float]] = {name: [] for name in comps}
    for i in range(1, rounds + 1):
        for name, comp in comps.items():
            t0 = time.process_time()
            n = run_episode(comp, i, learn=True).stats.steps
            per_step[name].append((time.process_time() - t0) * 1e6 / n)
            alone[name].append(cpu_us(part[name]))
    median = statistics.median
    return {name: {"us": median(per_step[name]), "part_us": median(alone[name])} for name in comps}


def program(name: str) -> str:
    """The text of one of the files the benchmark runs or fills in (`programs/`)."""
    return (resources.files("opnav.experiments.bench") / "programs" / name).read_text()
