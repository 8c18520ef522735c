"""A learning claim measured against its controls (what `opnav reproduce` reports per configuration).

"It learns to reach the goal" is a claim about the deployed policy, the episode after
training (`procedure.deploy`), not about training rounds. For a configuration and a set of
seeds it is measured beside three controls:

- **goal-blind**: the same configuration with the evaluator's goal terms at 0
  (`control = "goal-blind"`): it sees the target, but nothing rewards approaching it;
- **random policy**: the same world, a uniformly random policy deployed (no learning);
- **moved goals**: trained and deployed with the goal moved to each of `MOVED_GOALS`, fixed
  before measuring, in different directions from the start.

It also records transfer (the policy trained on the paper world, deployed without retraining
on Fig. 8's worlds) and the dense world (trained there) beside APF. The claim holds only where
the deployed success beats the goal-blind control's with non-overlapping 95% intervals
(Wilson score intervals of a proportion). Success means reaching the goal without a collision.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from opnav.core import config as cfg
from opnav.core.entries import Registry
from opnav.core.errors import OpnavError
from opnav.core.metrics import episode_metrics
from opnav.core.runner import build, deployed_episode, optimal_length
from opnav.experiments.sweep.aggregate import wilson
from opnav.experiments.sweep.backends import Backend, Finished, Task

WORLD = "paper"
TRANSFER_WORLDS = ("transfer-a", "transfer-b")
DENSE = "dense"

MOVED_GOALS: dict[str, tuple[float, float]] = {
    "east": (12.6, 1.6),
    "north": (1.8, 8.6),
    "north-east": (6.0, 8.6),
}
"""Goals of the paper world other than its own, fixed before measuring: from the start (2, 2) m
they lie at -2, 92 and 59 degrees, the paper's goal (11, 7) m at 29 degrees."""


@dataclass(frozen=True)
class Deployed:
    """The deployed episodes of one cell (a configuration, a control or a world), over seeds."""

    episodes: tuple[dict[str, Any], ...]

    @property
    def n(self) -> int:
        return len(self.episodes)

    @property
    def successes(self) -> int:
        return sum(bool(e["success"]) and e["collisions"] == 0 for e in self.episodes)

    def summary(self) -> dict[str, Any]:
        low, high = wilson(self.successes, self.n)
        ratios = [e["length_ratio"] for e in self.episodes if e["success"] and e["length_ratio"] is not None]
        return {
            "n": self.n,
            "success": self.successes,
            "success_ci": [round(low, 4), round(high, 4)],
            "reached": sum(bool(e["success"]) for e in self.episodes),
            "collisions_mean": round(statistics.mean(e["collisions"] for e in self.episodes), 3),
            "length_ratio_median": round(statistics.median(ratios), 4) if ratios else None,
            "spl_mean": round(statistics.mean(e["spl"] if e["collisions"] == 0 else 0.0 for e in self.episodes), 4),
        }


@dataclass
class Measured:
    """Every cell of one configuration."""

    name: str
    cells: dict[str, Deployed] = field(default_factory=dict)
    train_wall_s: list[float] = field(default_factory=list)
    train_steps: list[int] = field(default_factory=list)

    def learns_the_goal(self) -> bool:
        """Deployed success beats the goal-blind control's, 95% intervals apart."""
        mine, blind = self.cells["trained"].summary(), self.cells["goal-blind"].summary()
        return mine["success_ci"][0] > blind["success_ci"][1]

    def as_dict(self) -> dict[str, Any]:
        return {
            "cells": {k: v.summary() for k, v in self.cells.items()},
            "learns_the_goal": self.learns_the_goal(),
            "train_wall_s_median": round(statistics.median(self.train_wall_s), 3) if self.train_wall_s else None,
            "train_steps_median": statistics.median(self.train_steps) if self.train_steps else None,
        }


def training_cells(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """cell -> the composed config it trains: the configuration, its goal-blind control, each
    moved goal, the dense world."""
    cells = {"trained": data, "goal-blind": {**data, "control": "goal-blind"}}
    for name, goal in MOVED_GOALS.items():
        cells[f"goal {name}"] = cfg.compose(data, None, [f"world.goal=[{goal[0]}, {goal[1]}]"])
    cells[DENSE] = cfg.compose(data, None, [f"world.scenario={DENSE}"])
    return cells


def tasks(name: str, data: dict[str, Any], registry: Registry, seeds: Sequence[int]) -> list[Task]:
    """One training run per (cell, seed), validated up front."""
    out = []
    for cell, cell_data in training_cells(data).items():
        for seed in seeds:
            resolved = cfg.resolve({**cell_data, "seed": seed}, registry)
            out.append(Task(f"{name}|{cell}|{seed}", resolved.to_dict()))
    return out


def deploy_elsewhere(
    data: dict[str, Any],
    registry: Registry,
    seed: int,
    world: str,
    checkpoint: dict | None,
    selector: str | None = None,
) -> dict[str, Any]:
    """One deployed episode on `world` without training: a saved policy (transfer) or, with
    `selector`, that selector's policy (the random-policy control)."""
    overrides = [f"world.scenario={world}"] + ([f"procedure.deploy={selector}"] if selector else [])
    resolved = cfg.resolve({**cfg.compose(data, None, overrides), "seed": seed}, registry)
    comp = build(resolved, registry)
    try:
        if checkpoint is not None:
            comp.learner.load_state_dict(checkpoint)
        ep = deployed_episode(comp, resolved.run.procedure)
        return episode_metrics(ep.stats, comp.world.max_steps, optimal_length(comp.world))
    finally:
        comp.world.close()


class Collect:
    """A backend's listener that keeps every result; a failed run stops the measurement."""

    def __init__(self, progress: Callable[[], None]) -> None:
        self.results: dict[str, Finished] = {}
        self.progress = progress

    def done(self, task: Task, result: Finished) -> None:
        self.results[task.id] = result
        self.progress()

    def failed(self, task: Task, message: str) -> None:
        raise OpnavError(f"run {task.id} failed: {message}")

    def retry(self, task: Task, message: str) -> None:
        pass


def measure(
    configurations: dict[str, dict[str, Any]],
    registry: Registry,
    seeds: Sequence[int],
    backend: Backend,
    progress: Callable[[], None] = lambda: None,
) -> dict[str, Measured]:
    """Train every cell of every configuration over `seeds` (through `backend`), then deploy
    the transfer and random-policy episodes in this process."""
    todo = [t for name, data in configurations.items() for t in tasks(name, data, registry, seeds)]
    collect = Collect(progress)
    backend.run(todo, collect)
    out: dict[str, Measured] = {}
    for name, data in configurations.items():
        m = out[name] = Measured(name)
        for cell in training_cells(data):
            runs = [collect.results[f"{name}|{cell}|{s}"] for s in seeds]
            m.cells[cell] = Deployed(tuple(r.summary["evaluation"] for r in runs))
            if cell == "trained":
                m.train_wall_s = [sum(e.wall_s for e in r.episodes if e.phase == "train") for r in runs]
                m.train_steps = [sum(e.steps for e in r.episodes if e.phase == "train") for r in runs]
        trained = {s: collect.results[f"{name}|trained|{s}"] for s in seeds}
        for world in TRANSFER_WORLDS:
            m.cells[f"transfer {world}"] = Deployed(
                tuple(deploy_elsewhere(data, registry, s, world, trained[s].checkpoint) for s in seeds)
            )
            progress()
        m.cells["random policy"] = Deployed(
            tuple(deploy_elsewhere(data, registry, s, WORLD, None, "random") for s in seeds)
        )
        progress()
    return out


CELL_ORDER = (
    "trained",
    "goal-blind",
    "random policy",
    *(f"goal {g}" for g in MOVED_GOALS),
    *(f"transfer {w}" for w in TRANSFER_WORLDS),
    DENSE,
)


TABLE_HEAD = (
    "| configuration | cell | success (no collision) | 95% interval | reached | collisions "
    "| path / optimal (median of arrivals) | SPL |\n| --- | --- | --- | --- | --- | --- | --- | --- |"
)


def table_row(name: str, cell: str, deployed: Deployed) -> str:
    """One row of `TABLE_HEAD`'s table: a configuration's cell."""
    s = deployed.summary()
    ratio = "-" if s["length_ratio_median"] is None else f"{s['length_ratio_median']:.2f}"
    low, high = s["success_ci"]
    return (
        f"| {name} | {cell} | {s['success']}/{s['n']} | [{low:.2f}, {high:.2f}] | {s['reached']}/{s['n']} | "
        f"{s['collisions_mean']:.1f} | {ratio} | {s['spl_mean']:.2f} |"
    )


def table(measured: dict[str, Measured]) -> str:
    """The Markdown table of every cell, one row per configuration and cell."""
    rows = [TABLE_HEAD]
    for name, m in measured.items():
        rows += [table_row(name, cell, m.cells[cell]) for cell in CELL_ORDER]
    return "\n".join(rows)
