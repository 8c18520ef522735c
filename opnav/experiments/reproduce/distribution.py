"""Fig. 8 for the tabular method trained over a distribution of worlds (what `opnav reproduce`
reports beside the paper-world runs' transfer).

The paper deploys the policy it trained on its one world on two changed worlds. Here the
named configuration `CONFIG` (oc-nav fed by 64 robots, each round on a fresh random polygon
layout of the 14 x 10 m arena, never the paper scenario nor a transfer world) trains once per
seed, and its saved policy is deployed, without retraining, on each transfer world, by its
own deployment and with the robot of its world (`opnav.experiments.evaluate.evaluation_data`,
as `opnav eval RUN_DIR --world-file transfer-a` runs it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from opnav.core import config as cfg
from opnav.core.entries import Registry
from opnav.experiments.evaluate import evaluation_data
from opnav.experiments.reproduce import controls as against
from opnav.experiments.sweep.backends import Backend, Task

CONFIG = "oc-nav-scale"


@dataclass
class OverDistribution:
    """The transfer worlds' deployed episodes over seeds, and what the training took."""

    cells: dict[str, against.Deployed] = field(default_factory=dict)
    train_steps: list[int] = field(default_factory=list)
    train_wall_s: list[float] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "config": CONFIG,
            "cells": {world: d.summary() for world, d in self.cells.items()},
            "train_steps": self.train_steps,
            "train_wall_s": [round(w, 3) for w in self.train_wall_s],
        }

    def table(self) -> str:
        """`controls.table`'s columns, one row per transfer world."""
        rows = [against.TABLE_HEAD]
        rows += [against.table_row(CONFIG, f"transfer {world}", d) for world, d in self.cells.items()]
        return "\n".join(rows)


def measure(
    registry: Registry,
    seeds: Sequence[int],
    backend: Backend,
    progress: Callable[[], None] = lambda: None,
    overrides: Sequence[str] = (),
) -> OverDistribution:
    """Train `CONFIG` (with `overrides`, for quick checks) per seed through `backend`, then
    deploy each saved policy on every transfer world in this process."""
    data = cfg.compose(cfg.load_config(CONFIG), None, tuple(overrides))
    todo = [Task(f"{CONFIG}|{s}", cfg.resolve({**data, "seed": s}, registry).to_dict()) for s in seeds]
    collect = against.Collect(progress)
    backend.run(todo, collect)
    runs = [collect.results[f"{CONFIG}|{s}"] for s in seeds]
    out = OverDistribution(
        train_steps=[sum(e.steps for e in r.episodes if e.phase == "train") for r in runs],
        train_wall_s=[sum(e.wall_s for e in r.episodes if e.phase == "train") for r in runs],
    )
    deployed_on = evaluation_data(data)
    for world in against.TRANSFER_WORLDS:
        out.cells[world] = against.Deployed(
            tuple(
                against.deploy_elsewhere(deployed_on, registry, s, world, r.checkpoint)
                for s, r in zip(seeds, runs, strict=True)
            )
        )
        progress()
    return out
