"""Evaluation of a controller or a trained policy on other worlds, scored by SPL (`opnav eval`).

    opnav eval --world-file MAP --start X,Y --goal X,Y --learner apf
    opnav eval RUN_DIR --world-file MAP --scen SCEN --limit 10

A run directory's `config.toml` is reloaded with its world slot swapped for the new world
(the robot, its turns, step length, goal radius and step budget are kept; `-o` overrides
apply after the swap), its `checkpoint.npz` is loaded into the learning core, and each task
is one episode without learning, with the greedy evaluation selector. A controller (`apf`)
needs no run directory. Each episode is scored against the oracle's optimal length
(`opnav.core.runner.optimal_length`) with the metrics of docs/metrics.md; the table and
`--out` JSON give every episode, then the means.

Coordinates are metres in the map frame (a ROS map's `origin` included; MovingAI maps and
polygon worlds: their own frame). A `.scen` file gives cells, taken at their centres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from opnav.core import config as cfg
from opnav.core import records
from opnav.core.errors import OpnavError, WorldError
from opnav.core.interfaces import LearningCore
from opnav.core.metrics import episode_metrics
from opnav.core.registry import Registry
from opnav.core.runner import build, deployed_episode, optimal_length
from opnav.maps.occupancy import MAP_SUFFIXES, OccupancyGrid, read_map_file, scen_tasks
from opnav.plugins.arena import RobotConfig

#: world options that describe the old world, not the robot: dropped by the swap.
WORLD_KEYS_DROPPED = ("scenario", "start", "goal", "start_heading_deg", "map_resolution", "scen", "scen_index")

#: per-episode metrics averaged into the last row.
MEAN_KEYS = ("success", "collisions", "steps", "path_length", "optimal_length", "spl")

Point = tuple[float, float]


@dataclass(frozen=True)
class Task:
    """One episode to run: start and goal in the arena frame (None: the world file's own)."""

    index: int
    start: Point | None = None
    goal: Point | None = None


def evaluation_config(
    world_file: str,
    *,
    run_dir: str | None = None,
    learner: str | None = None,
    config_file: str | None = None,
    overrides: Sequence[str] = (),
    seed: int | None = None,
) -> dict[str, Any]:
    """The composed config of an evaluation: the run's (or `config_file`'s) with the world
    slot swapped for `world_file`, then `learner`, `overrides` and `seed`."""
    if run_dir is not None:
        path = Path(run_dir) / "config.toml"
        if not path.is_file():
            raise OpnavError(f"{run_dir}: not a run directory (no config.toml)")
        data = cfg.load_toml(path)
    else:
        data = cfg.load_toml(config_file) if config_file else {}
    world = data.get("world", "arena")
    world = {"name": world} if isinstance(world, str) else dict(world)
    if world.get("name") == "generated":  # an arena on a drawn layout: keep its robot
        world = {"name": "arena", **{k: v for k, v in world.items() if k in RobotConfig.model_fields}}
    elif world.get("name") != "arena":
        world = {"name": "arena"}  # another world's options mean nothing to the arena
    for key in WORLD_KEYS_DROPPED:
        world.pop(key, None)
    world["scenario"] = str(world_file)
    return cfg.compose({**data, "world": world}, {"learner": learner}, tuple(overrides), seed=seed)


def evaluate(
    data: dict[str, Any],
    world_file: str,
    registry: Registry,
    *,
    run_dir: str | None = None,
    start: Point | None = None,
    goal: Point | None = None,
    scen: str | None = None,
    limit: int | None = None,
) -> dict[str, Any]:
    """Run every task greedily without learning; the report that `opnav eval` prints and writes.

    `start`, `goal` are in the map frame. With `scen`, a task whose world cannot be used
    (a start too close to a wall for the robot, an unreachable goal) is listed under
    `skipped` and the others go on; otherwise such a problem raises.
    """
    resolved = cfg.resolve(data, registry)
    world_options = resolved.components["world"][1]
    grid = (
        read_map_file(world_file, world_options.map_resolution).grid
        if Path(world_file).suffix.lower() in MAP_SUFFIXES
        else None
    )
    if scen is not None:
        if grid is None:
            raise OpnavError(f"--scen needs a map world file ({', '.join(MAP_SUFFIXES)}), got {world_file}")
        tasks = [Task(i, s, g) for i, (s, g) in enumerate(scen_tasks(scen, grid)[:limit])]
        if not tasks:  # a truncated .scen (found by tests/test_fuzz.py: `no task could be evaluated ()`)
            raise WorldError(f"{scen}: no tasks (a .scen file lists one task per line after 'version 1')")
    elif start is not None and goal is not None:
        tasks = [Task(0, grid.to_arena(start), grid.to_arena(goal)) if grid else Task(0, start, goal)]
    else:
        tasks = [Task(0)]
    checkpoint_path = Path(run_dir) / "checkpoint.npz" if run_dir else None
    checkpoint = records.load_checkpoint(checkpoint_path) if checkpoint_path and checkpoint_path.is_file() else None
    learner = resolved.components["learner"][0].spec.name
    episodes: list[dict[str, Any]] = []
    skipped: list[dict[str, Any]] = []
    for task in tasks:
        try:
            episodes.append(_run_task(data, task, registry, grid, checkpoint, learner, run_dir))
        except WorldError as exc:
            if scen is None:
                raise
            skipped.append({"task": task.index, "reason": str(exc)})
    if not episodes:
        reasons = "; ".join(f"task {s['task']}: {s['reason']}" for s in skipped[:3])
        where = f" from {scen}" if scen is not None else ""
        raise OpnavError(f"no task could be evaluated{where} ({reasons})")
    return {
        "world_file": str(world_file),
        "scen": scen,
        "run_dir": run_dir,
        "learner": learner,
        "seed": resolved.run.seed,
        "frame": "map",
        "episodes": episodes,
        "skipped": skipped,
        "mean": {k: _mean(row[k] for row in episodes) for k in MEAN_KEYS},
    }


def _run_task(
    data: dict[str, Any],
    task: Task,
    registry: Registry,
    grid: OccupancyGrid | None,
    checkpoint: dict | None,
    learner: str,
    run_dir: str | None,
) -> dict[str, Any]:
    """Build the world of one task, restore the policy and run one greedy episode."""
    world = dict(data["world"])
    if task.start is not None:
        world.update(start=list(task.start), goal=list(task.goal))
    resolved = cfg.resolve({**data, "world": world}, registry)
    comp = build(resolved, registry)
    try:
        _load_policy(comp.learner, learner, checkpoint, run_dir)
        optimal = optimal_length(comp.world)
        proc = resolved.run.procedure
        ep = deployed_episode(comp, proc, task.index)
    finally:
        comp.world.close()
    w = comp.world
    to_map = grid.to_map if grid else (lambda p: (float(p[0]), float(p[1])))
    return {
        "task": task.index,
        "start": [round(v, 6) for v in to_map((w.start.x, w.start.y))],
        "goal": [round(v, 6) for v in to_map(w.goal)],
        **episode_metrics(ep.stats, w.max_steps, optimal),
    }


def _load_policy(learner: LearningCore, name: str, checkpoint: dict | None, run_dir: str | None) -> None:
    """Restore the run's learned values; a learning core without them would be untrained."""
    if not learner.trainable:
        return
    if checkpoint is None:
        if run_dir is None:
            raise OpnavError(
                f"learner '{name}' learns: evaluate a trained run (opnav eval RUN_DIR ...) or a controller such as apf"
            )
        raise OpnavError(f"{run_dir}: no checkpoint.npz to load into learner '{name}' (did the run finish?)")
    try:
        learner.load_state_dict(checkpoint)
    except (ValueError, KeyError, TypeError) as exc:
        raise OpnavError(f"{run_dir}/checkpoint.npz does not fit learner '{name}' on this world: {exc}") from None


def _mean(values: Any) -> float | None:
    known = [float(v) for v in values if v is not None]
    return round(sum(known) / len(known), 6) if known else None


def print_report(report: dict[str, Any], console: Console) -> None:
    """The report as a rich table: one row per episode, then the means."""
    source = f"run {report['run_dir']}" if report["run_dir"] else "controller"
    table = Table(title=f"opnav eval: {report['learner']} ({source}) on {report['world_file']}", title_justify="left")
    for col in ("task", "start (m)", "goal (m)", "success", "collisions", "steps", "path (m)", "optimal (m)", "SPL"):
        table.add_column(col, justify="left" if col in ("start (m)", "goal (m)") else "right")

    def num(v: Any, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    for row in report["episodes"]:
        table.add_row(
            str(row["task"]),
            "{:.2f}, {:.2f}".format(*row["start"]),
            "{:.2f}, {:.2f}".format(*row["goal"]),
            "[green]yes[/]" if row["success"] else ("[red]stuck[/]" if row["stuck"] else "[red]no[/]"),
            str(row["collisions"]),
            str(row["steps"]),
            num(row["path_length"], ".2f"),
            num(row["optimal_length"], ".2f"),
            num(row["spl"], ".3f"),
        )
    m = report["mean"]
    table.add_section()
    table.add_row(
        f"mean of {len(report['episodes'])}",
        "",
        "",
        num(m["success"], ".2f"),
        num(m["collisions"], ".1f"),
        num(m["steps"], ".0f"),
        num(m["path_length"], ".2f"),
        num(m["optimal_length"], ".2f"),
        num(m["spl"], ".3f"),
    )
    console.print(table)
    for s in report["skipped"]:
        console.print(f"[yellow]skipped task {s['task']}:[/] {s['reason']}")
