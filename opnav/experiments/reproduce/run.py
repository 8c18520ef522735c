"""Every run of the reproduction: training per (variant, world, seed) through a sweep backend,
the saved policies on the transfer worlds, APF, and each named configuration's controls."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from opnav.core import config as cfg
from opnav.core.entries import Registry
from opnav.core.errors import ConfigError
from opnav.core.metrics import episode_metrics
from opnav.core.runner import build, deployed_episode, optimal_length, train
from opnav.experiments.reproduce import controls as against
from opnav.experiments.reproduce import distribution
from opnav.experiments.sweep.backends import Backend, Finished, Task

VARIANTS: dict[str, dict[str, str]] = {"paper": {}, "table1-signed": {"state_editor": "table1-signed"}}
TRAIN_WORLDS = ("paper", "dense")
TRANSFER_WORLDS = ("transfer-a", "transfer-b")
APF_WORLDS = ("paper", "dense")
CONFIGURATIONS = ("paper", "oc-nav")
"""The named configurations measured against their controls, each with its own rounds."""


@dataclass
class Results:
    seeds: tuple[int, ...]
    trained: dict[tuple[str, str, int], Finished]
    transfer: dict[tuple[str, str, int], dict[str, Any]]
    apf: dict[str, dict[str, Any]]
    representative: dict[str, int]
    wall_s: float
    episodes: int
    controls: dict[str, against.Measured]
    distribution: distribution.OverDistribution


def _data(variant: str, world: str, seed: int, episodes: int) -> dict[str, Any]:
    return cfg.compose(None, VARIANTS[variant], [f"world.scenario={world}"], seed=seed, episodes=episodes)


def tasks(registry: Registry, seeds: Sequence[int], episodes: int) -> list[Task]:
    """One training run per (variant, world, seed), validated up front."""
    out = []
    for variant in VARIANTS:
        for world in TRAIN_WORLDS:
            for seed in seeds:
                resolved = cfg.resolve(_data(variant, world, seed, episodes), registry)
                out.append(Task(f"{variant}|{world}|{seed}", resolved.to_dict()))
    return out


def evaluate_policy(registry: Registry, variant: str, world: str, seed: int, checkpoint: dict) -> dict[str, Any]:
    """The greedy episode of a saved policy on another world, without retraining (Fig. 8)."""
    resolved = cfg.resolve(_data(variant, world, seed, 1), registry)
    comp = build(resolved, registry)
    comp.learner.load_state_dict(checkpoint)
    ep = deployed_episode(comp, resolved.run.procedure)
    metrics = episode_metrics(ep.stats, comp.world.max_steps, optimal_length(comp.world))
    return {**metrics, "trajectory": ep.trajectory}


def apf_episode(registry: Registry, world: str) -> dict[str, Any]:
    """APF's one episode on `world` (it does not learn: every seed gives the same path)."""
    outcome = train(cfg.resolve(cfg.compose(None, {"learner": "apf"}, [f"world.scenario={world}"]), registry), registry)
    return {**outcome.summary["evaluation"], "trajectory": outcome.trajectories["eval"]}


def representative_seed(runs: dict[int, Finished]) -> int:
    """The seed whose total training steps is the (lower) median over seeds."""
    totals = sorted((sum(e.steps for e in f.episodes if e.phase == "train"), seed) for seed, f in runs.items())
    return totals[(len(totals) - 1) // 2][1]


def reproduce(
    registry: Registry,
    seeds: Sequence[int],
    backend: Backend,
    episodes: int = 20,
    progress=lambda: None,
    control_episodes: int | None = None,
    distribution_overrides: Sequence[str] = (),
) -> Results:
    """Every run of the reproduction; `control_episodes` replaces the named configurations'
    own rounds and `distribution_overrides` change the configuration trained over a
    distribution (for quick checks; the document's figures use their own)."""
    if episodes < 2:  # checked before training: Fig. 7 sets the first round beside the last
        raise ConfigError(f"episodes: {episodes} rounds has no last round beside the first; give at least 2")
    t0 = time.perf_counter()
    todo = tasks(registry, seeds, episodes)
    collect = against.Collect(progress)
    backend.run(todo, collect)
    trained = {}
    for key, result in collect.results.items():
        variant, world, seed = key.split("|")
        trained[(variant, world, int(seed))] = result
    transfer = {}
    for variant in VARIANTS:
        for world in TRANSFER_WORLDS:
            for seed in seeds:
                checkpoint = trained[(variant, "paper", seed)].checkpoint
                transfer[(variant, world, seed)] = evaluate_policy(registry, variant, world, seed, checkpoint)
                progress()
    apf = {world: apf_episode(registry, world) for world in APF_WORLDS}
    rep = {v: representative_seed({s: trained[(v, "paper", s)] for s in seeds}) for v in VARIANTS}
    configurations = {
        name: cfg.compose(cfg.load_config(name), None, (), episodes=control_episodes) for name in CONFIGURATIONS
    }
    measured = against.measure(configurations, registry, seeds, backend, progress)
    over = distribution.measure(registry, seeds, backend, progress, distribution_overrides)
    return Results(tuple(seeds), trained, transfer, apf, rep, time.perf_counter() - t0, episodes, measured, over)
