"""The continuous robot against the paper's: the pipeline per step with each drive.

The paper's pipeline (`shared.paper_config`) as it is, and the same with its robot a
differential drive (`world.drive = "diff"`: its commands the paper's five moves as
velocities, with acceleration limits, so every step clips and integrates the arc), the same
differential drive with pymunk dynamics (`world.dynamics = "pymunk"`: a dynamic body driven
through constraints, the space stepped 10 times a period), rounds interleaved; and each
world's `step` alone on the actions of recorded learning steps (`record`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from opnav.core.entries import Registry
from opnav.core.runner import build, run_episode
from opnav.experiments.bench.figures import Figure, ratio
from opnav.experiments.bench.record import record
from opnav.experiments.bench.shared import interleaved, paper_config

#: The differential drive measured: limits that bind (1 m/s, 300 deg/s, 5 m/s^2, 3000 deg/s^2).
DIFF = ("world.drive=diff", "world.max_accel=5.0", "world.max_turn_accel_deg=3000.0")
#: The same drive with pymunk dynamics, its force and torque the accelerations' (the defaults).
PYMUNK = (*DIFF, "world.dynamics=pymunk")


def drive_costs(registry: Registry, rounds: int, max_steps: int) -> dict[str, Any]:
    """Median CPU us per pipeline step, and per `world.step` alone, of each drive."""
    budget = (f"world.max_steps={max_steps}",)
    configs = {
        "paper": paper_config(registry, rounds, overrides=budget),
        "diff": paper_config(registry, rounds, overrides=(*budget, *DIFF)),
        "pymunk": paper_config(registry, rounds, overrides=(*budget, *PYMUNK)),
    }
    comps = {name: build(resolved, registry) for name, resolved in configs.items()}
    actions = {name: record(build(comp_config, registry), max_steps).actions for name, comp_config in configs.items()}
    for comp in comps.values():
        run_episode(comp, 0, learn=True)  # warm-up: loads the compiled caster
    costs = interleaved(comps, rounds, {name: _steps(comp.world, actions[name]) for name, comp in comps.items()})
    return {name: {"us": c["us"], "step_us": c["part_us"]} for name, c in costs.items()}


def _steps(world: Any, actions: list[int]) -> Callable[[], int]:
    """The replay of `actions` by `world.step`, from the start again at the goal."""

    def replay() -> int:
        world.reset()
        for a in actions:
            if world.step(a).reached:
                world.reset()
        return len(actions)

    return replay


def figures(drives: dict[str, Any]) -> list[Figure]:
    """Each drive's pipeline step and world step, and the continuous robot's over the paper's,
    kinematic and with pymunk dynamics (which has no target: docs/performance.md)."""
    paper, diff, dyn = drives["paper"], drives["diff"], drives["pymunk"]
    return [
        Figure("drive_us:diff", "per step, differential drive (paper pipeline)", diff["us"], "us (CPU)"),
        ratio("diff_over_paper", "differential drive / paper robot, per step", diff["us"], paper["us"]),
        Figure("drive_us:pymunk", "per step, differential drive, pymunk dynamics", dyn["us"], "us (CPU)"),
        ratio("pymunk_over_diff", "pymunk dynamics / kinematic differential drive, per step", dyn["us"], diff["us"]),
        ratio("pymunk_over_paper", "pymunk dynamics / paper robot, per step", dyn["us"], paper["us"]),
        Figure("drive_step_us:paper", "  world.step alone, paper robot", paper["step_us"], "us (CPU)"),
        Figure("drive_step_us:diff", "  world.step alone, differential drive", diff["step_us"], "us (CPU)"),
        Figure("drive_step_us:pymunk", "  world.step alone, pymunk dynamics", dyn["step_us"], "us (CPU)"),
    ]
