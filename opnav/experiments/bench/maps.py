"""The pipeline per step on the paper world and on generated square occupancy maps of
`MAP_CELLS` cells a side (1 m cells, 10 % occupied), interleaved."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from opnav.core.entries import Registry
from opnav.core.runner import build, run_episode
from opnav.experiments.bench.figures import Figure, ratio
from opnav.experiments.bench.record import sensing
from opnav.experiments.bench.shared import interleaved, paper_config

MAP_CELLS = (64, 128, 256)
"""Sides, in cells, of the generated occupancy maps the per-step cost is measured on."""


def write_map(path: Path, cells: int, seed: int = 0, occupied: float = 0.1) -> tuple[tuple[float, float], ...]:
    """A MovingAI `.map` of `cells` x `cells`, `occupied` of them at random, with 5 x 5 free
    blocks around a start at the centre and a goal 20 cells up and right; returns the start
    and goal cell centres in the arena frame (1 m cells)."""
    grid = np.random.default_rng(seed).random((cells, cells)) < occupied
    c = cells // 2
    for col, row in ((c, c), (c + 20, c - 20)):
        grid[row - 2 : row + 3, col - 2 : col + 3] = False
    rows = ["".join("@" if o else "." for o in line) for line in grid]
    path.write_text(f"type octile\nheight {cells}\nwidth {cells}\nmap\n" + "\n".join(rows) + "\n")
    return (c + 0.5, cells - c - 0.5), (c + 20.5, cells - (c - 20) - 0.5)


def map_costs(
    registry: Registry, rounds: int, max_steps: int, folder: Path, sides: tuple[int, ...] = MAP_CELLS
) -> dict[str, Any]:
    """Median CPU us per pipeline step on the paper world and on a generated map of each of
    `sides` cells a side (`write_map`), rounds interleaved, and of `sensor.sense` alone at the
    poses of each world's warm-up round (the part that grows with the map); with each world's
    number of obstacle segments."""
    worlds = {"paper": paper_config(registry, rounds, overrides=(f"world.max_steps={max_steps}",))}
    for cells in sides:
        path = folder / f"random-{cells}.map"
        start, goal = write_map(path, cells)
        over = (f"world.scenario={path}", f"world.start={list(start)}", f"world.goal={list(goal)}")
        worlds[f"{cells}x{cells}"] = paper_config(registry, rounds, overrides=(f"world.max_steps={max_steps}", *over))
    comps = {name: build(r, registry) for name, r in worlds.items()}
    poses = {name: run_episode(comp, 0, learn=True).trajectory for name, comp in comps.items()}  # warm-up
    costs = interleaved(comps, rounds, {name: sensing(comp, poses[name]) for name, comp in comps.items()})
    return {
        name: {"us": c["us"], "sense_us": c["part_us"], "segments": len(comps[name].world.caster.s)}
        for name, c in costs.items()
    }


def figures(maps: dict[str, Any]) -> list[Figure]:
    """Each world's step and its sensing, and the last (largest) map's over the paper world's."""
    out = []
    for name, m in maps.items():
        label = f"per step, {name} world ({m['segments']:,} segments)"
        out.append(Figure(f"map_us:{name}", label, m["us"], "us (CPU)"))
        out.append(Figure(f"map_sense_us:{name}", "  of which sensor.sense alone", m["sense_us"], "us (CPU)"))
    big, paper = list(maps.values())[-1], maps["paper"]
    return [
        *out,
        ratio("map_over_paper", "largest map / paper world, per step", big["us"], paper["us"]),
        ratio("map_sense_over_paper", "  sensor.sense alone", big["sense_us"], paper["sense_us"]),
    ]
