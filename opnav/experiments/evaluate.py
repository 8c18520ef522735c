"""Evaluation of a controller or a trained policy on other worlds, scored by SPL (`opnav eval`).

    opnav eval --world-file MAP --start X,Y --goal X,Y --learner apf
    opnav eval RUN_DIR --world-file MAP --scen SCEN --limit 10
    opnav eval RUN_DIR --world-file 'maps/*.map' --world-file paper --limit 10

A run directory's `config.toml` is reloaded with its world slot swapped for each world (the
robot, its turns, step length, goal radius and step budget are kept; `-o` overrides apply
after the swap), its `checkpoint.npz` is loaded into the learning core, and each task is one
deployed episode without learning (`opnav.core.runner.deployed_episode`). A controller
(`apf`) needs no run directory. Each episode is scored against the oracle's optimal length
(`opnav.core.runner.optimal_length`) with the metrics of docs/metrics.md.

Several worlds make a suite (`plan_suite`, `evaluate_suite`): each map world takes its tasks
from its `.scen` file (`--limit` of them, `spread_tasks`), a polygon world its own start and
goal; the report has every task, then per map and over the suite the success rate with its
95% Wilson interval, mean SPL, collisions, path / optimal and the tasks that are unsolvable
for this robot (the disc does not fit a door or its start or goal: `Unsolvable`), which are
counted apart, never as failures of the policy.

Coordinates are metres in the map frame (a ROS map's `origin` included; MovingAI maps and
polygon worlds: their own frame). A `.scen` file gives cells, taken at their centres.
"""

from __future__ import annotations

import glob
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from opnav.core import config as cfg
from opnav.core import records
from opnav.core.entries import Registry
from opnav.core.errors import ConfigError, OpnavError, WorldError
from opnav.core.interfaces import LearningCore
from opnav.core.metrics import episode_metrics
from opnav.core.runner import build, clock_of, deployed_episode, optimal_length, optimum_note
from opnav.experiments.sweep.aggregate import wilson
from opnav.maps.grid import OccupancyGrid
from opnav.maps.load import load_scenario
from opnav.maps.movingai import Scenario as MovingAITask
from opnav.maps.movingai import read_scen
from opnav.maps.occupancy import MAP_SUFFIXES, read_map_file, scen_tasks
from opnav.plugins.arena import RobotConfig

#: world options that describe the old world, not the robot: dropped by the swap.
WORLD_KEYS_DROPPED = (
    "scenario",
    "start",
    "goal",
    "start_heading_deg",
    "map_resolution",
    "scen",
    "scen_index",
    "movers",  # the given movers stand on the old world's map; the random ones (mover_count) are kept
)

#: per-episode metrics averaged into the last row of a one-world table.
MEAN_KEYS = ("success", "collisions", "steps", "path_length", "optimal_length", "spl", "time_s", "barn")

#: the characters that make a `--world-file` value a glob pattern.
GLOB_CHARACTERS = "*?["

Point = tuple[float, float]


@dataclass(frozen=True)
class Task:
    """One episode to run: start and goal in the arena frame (None: the world file's own).

    A task of a `.scen` file has its line there (`index`, 0 = the first task line, as
    `world.scen_index`), its `bucket` and the published optimal length in metres
    (`scen_optimal`: the file's length in cells times the map's resolution)."""

    index: int
    start: Point | None = None
    goal: Point | None = None
    bucket: int | None = None
    scen_optimal: float | None = None


@dataclass(frozen=True)
class MapPlan:
    """One world of an evaluation, read and checked before any episode runs: its composed
    config (`data`), its grid (map worlds), the `.scen` its tasks come from, and the tasks."""

    world_file: str
    data: dict[str, Any]
    grid: OccupancyGrid | None
    scen: str | None
    tasks: tuple[Task, ...]


class Unsolvable(Exception):
    """A task no robot of this radius can do: it does not fit at its start or goal, or no
    collision-free path joins them (the optimum is inf). Reported apart, not as a failure."""


def evaluation_config(
    *,
    run_dir: str | None = None,
    learner: str | None = None,
    config_file: str | None = None,
    overrides: Sequence[str] = (),
    seed: int | None = None,
) -> dict[str, Any]:
    """The composed config of an evaluation: the run's (or `config_file`'s) with the old
    world's options dropped from its world slot (`WORLD_KEYS_DROPPED`: the robot stays),
    then `learner`, `overrides` and `seed`. `with_world` puts each world in."""
    if run_dir is not None:
        path = Path(run_dir) / "config.toml"
        if not path.is_file():
            raise ConfigError(f"{run_dir}: not a run directory (no config.toml)")
        data = cfg.load_toml(path)
    else:
        data = cfg.load_toml(config_file) if config_file else {}
    return evaluation_data(data, learner=learner, overrides=overrides, seed=seed)


def evaluation_data(
    data: dict[str, Any], *, learner: str | None = None, overrides: Sequence[str] = (), seed: int | None = None
) -> dict[str, Any]:
    """`evaluation_config` of a config's `data` itself (a run's, a named configuration's)."""
    world = data.get("world", "arena")
    world = {"name": world} if isinstance(world, str) else dict(world)
    if world.get("name") == "generated":  # an arena on a drawn layout: keep its robot
        world = {"name": "arena", **{k: v for k, v in world.items() if k in RobotConfig.model_fields}}
    elif world.get("name") != "arena":
        world = {"name": "arena"}  # another world's options mean nothing to the arena
    for key in WORLD_KEYS_DROPPED:
        world.pop(key, None)
    return cfg.compose({**data, "world": world}, {"learner": learner}, tuple(overrides), seed=seed)


def with_world(data: dict[str, Any], world_file: str) -> dict[str, Any]:
    """`data` (an `evaluation_config`) on the world file `world_file`. `world.map_resolution`
    is kept for a MovingAI `.map` only: a ROS map and a polygon world carry their own scale,
    so one option sets every MovingAI map of a mixed suite."""
    world = data.get("world")
    world = {"name": world} if isinstance(world, str) else dict(world or {})
    if Path(world_file).suffix.lower() != ".map":
        world.pop("map_resolution", None)
    return {**data, "world": {**world, "scenario": str(world_file)}}


# ---------------------------------------------------------------- the suite's worlds and tasks


def is_pattern(value: str) -> bool:
    """A `--world-file` value that opnav expands as a glob: it has `*`, `?` or `[` and names
    no existing file."""
    return any(c in value for c in GLOB_CHARACTERS) and not Path(value).exists()


def world_files(values: Sequence[str]) -> list[str]:
    """The worlds of `--world-file` values in their order, each glob pattern expanded and
    sorted, each world once. A pattern matching nothing is a `ConfigError`."""
    out: list[str] = []
    for value in values:
        found = sorted(glob.glob(value, recursive=True)) if is_pattern(value) else [value]
        if not found:
            raise ConfigError(f"--world-file {value}: no file matches this pattern")
        out.extend(f for f in found if f not in out)
    return out


def scen_beside(world_file: str) -> str | None:
    """The scenario file of a map world by convention, when no `--scen` names one: beside it,
    `<stem>.scen`, else `<file>.scen` (MovingAI's `arena.map.scen`), else the only
    `<stem>-*.scen` (the MAPF sets' `maze-32-32-2-random-1.scen`). None when there is none;
    several `<stem>-*.scen` are a `ConfigError` (choose one with `--scen`)."""
    path = Path(world_file)
    if path.suffix.lower() not in MAP_SUFFIXES:
        return None
    for candidate in (path.with_suffix(".scen"), path.with_name(path.name + ".scen")):
        if candidate.is_file():
            return str(candidate)
    found = sorted(path.parent.glob(f"{records.glob_escape(path.stem)}-*.scen"))
    if len(found) > 1:
        names = ", ".join(p.name for p in found[:3]) + (", ..." if len(found) > 3 else "")
        raise ConfigError(f"{world_file}: {len(found)} scenario files beside it ({names}): choose one with --scen")
    return str(found[0]) if found else None


def pair_scens(worlds: Sequence[str], scens: Sequence[str]) -> dict[str, str]:
    """Each world's `.scen`: a given one is that of the world whose file name its tasks name
    (with one world and one `.scen`, that world's); the other map worlds take `scen_beside`."""
    paired: dict[str, str] = {}
    if len(worlds) == 1 and len(scens) == 1:
        paired[worlds[0]] = scens[0]
    else:
        for scen in scens:
            name = Path(_scen_rows(scen)[0].map_name.replace("\\", "/")).name
            matches = [w for w in worlds if Path(w).name == name]
            if not matches:
                raise ConfigError(f"--scen {scen}: its tasks are for '{name}', which no --world-file names")
            for world in matches:
                if world in paired:
                    raise ConfigError(f"--scen {scen} and --scen {paired[world]}: both are for {world}")
                paired[world] = scen
    for world in worlds:
        if world not in paired and (found := scen_beside(world)) is not None:
            paired[world] = found
    return paired


def _scen_rows(scen: str) -> list[MovingAITask]:
    """The tasks of a `.scen` file; one without any is a `WorldError` (a truncated file, found
    by tests/test_fuzz.py as `no task could be evaluated ()`)."""
    rows = read_scen(scen)
    if not rows:
        raise WorldError(f"{scen}: no tasks (a .scen file lists one task per line after 'version 1')")
    return rows


def spread_tasks(buckets: Sequence[int], limit: int | None) -> list[int]:
    """`limit` task indices spread evenly over a `.scen` file's tasks ordered by bucket.

    The tasks are sorted by bucket (the benchmark's length class, floor(optimal / 4)),
    ties in file order, and cut into `limit` equal strata; the task in the middle of each
    stratum is taken: position floor((2j + 1) n / (2 limit)) for j = 0 .. limit - 1. So the
    chosen tasks follow the file's distribution of lengths, from its shortest buckets to its
    longest, and do not depend on the order of its lines within a bucket. With `limit` None
    or >= n, every task, in bucket order."""
    n = len(buckets)
    order = sorted(range(n), key=lambda i: buckets[i])
    if limit is None or limit >= n:
        return order
    return [order[(2 * j + 1) * n // (2 * limit)] for j in range(limit)]


def plan_map(
    world_file: str,
    data: dict[str, Any],
    registry: Registry,
    *,
    scen: str | None = None,
    start: Point | None = None,
    goal: Point | None = None,
    limit: int | None = None,
) -> MapPlan:
    """Read and check one world and choose its tasks: from `scen` (`spread_tasks`), from
    `start` and `goal` (map frame), or the world file's own start and goal."""
    world_options = cfg.resolve(data, registry).components["world"][1]
    found = (
        read_map_file(world_file, world_options.map_resolution)
        if Path(world_file).suffix.lower() in MAP_SUFFIXES
        else None
    )
    grid = found.grid if found else None
    if found is None:
        load_scenario(world_file)  # a polygon world: missing or damaged, it is named now
    if scen is not None:
        if grid is None:
            raise ConfigError(f"--scen needs a map world file ({', '.join(MAP_SUFFIXES)}), got {world_file}")
        rows = _scen_rows(scen)
        points = scen_tasks(scen, grid, world_file)
        tasks = tuple(
            Task(i, *points[i], bucket=rows[i].bucket, scen_optimal=rows[i].optimal_length * grid.resolution)
            for i in spread_tasks([r.bucket for r in rows], limit)
        )
    elif start is not None and goal is not None:
        tasks = (Task(0, grid.to_arena(start), grid.to_arena(goal)) if grid else Task(0, start, goal),)
    else:
        if found is not None and (found.start is None or found.goal is None):
            raise WorldError(
                f"{world_file}: the map gives no start and goal: give --scen FILE (or put "
                f"{Path(world_file).stem}.scen beside it) or --start and --goal"
            )
        tasks = (Task(0),)
    return MapPlan(str(world_file), data, grid, scen, tasks)


def plan_suite(
    values: Sequence[str],
    data: dict[str, Any],
    registry: Registry,
    *,
    scens: Sequence[str] = (),
    start: Point | None = None,
    goal: Point | None = None,
    limit: int | None = None,
) -> list[MapPlan]:
    """Every world of `values` (`world_files`) in the config `data` (`evaluation_config`),
    with its `.scen` (`pair_scens`) and tasks (`plan_map`), all read and checked before
    anything runs: a missing or damaged map or `.scen` is an error naming it before the
    first episode."""
    worlds = world_files(values)
    world = data.get("world")
    if (
        isinstance(world, dict)
        and "map_resolution" in world
        and not any(Path(w).suffix.lower() == ".map" for w in worlds)
    ):
        raise ConfigError(
            "world.map_resolution: it scales MovingAI .map worlds and this evaluation has none; "
            "drop it (ROS maps and polygon worlds carry their own scale)"
        )
    paired = {} if start is not None else pair_scens(worlds, scens)
    return [
        plan_map(w, with_world(data, w), registry, scen=paired.get(w), start=start, goal=goal, limit=limit)
        for w in worlds
    ]


# ---------------------------------------------------------------- running the tasks


def evaluate_suite(
    plans: Sequence[MapPlan],
    registry: Registry,
    *,
    run_dir: str | None = None,
    on_task: Callable[[], None] | None = None,
    on_map: Callable[[dict[str, Any]], None] | None = None,
    warning: str | None = None,
) -> dict[str, Any]:
    """Run every task of every world; the suite report (`maps`: one `evaluate_map` report
    each, `overall`: `aggregate` over all their tasks). `on_map` receives the report so far
    (`complete` false) after each world, `on_task` is called after each task; a `warning`
    (the run's training did not finish) goes into the report and each world's."""
    resolved = cfg.resolve(plans[0].data, registry)
    learner = resolved.components["learner"][0].spec.name
    checkpoint_path = Path(run_dir) / "checkpoint.npz" if run_dir else None
    checkpoint = records.load_checkpoint(checkpoint_path) if checkpoint_path and checkpoint_path.is_file() else None
    report: dict[str, Any] = {
        "run_dir": run_dir,
        "learner": learner,
        "seed": resolved.run.seed,
        "frame": "map",
        "complete": False,
        "maps": [],
        "overall": aggregate([], []),
        **({"warning": warning} if warning else {}),
    }
    for plan in plans:
        one = evaluate_map(plan, registry, learner, checkpoint, run_dir, on_task)
        report["maps"].append({**one, "warning": warning} if warning else one)
        report["overall"] = aggregate(
            [e for m in report["maps"] for e in m["episodes"]], [u for m in report["maps"] for u in m["unsolvable"]]
        )
        if on_map is not None:
            on_map(report)
    report["complete"] = True
    return report


def evaluate_map(
    plan: MapPlan,
    registry: Registry,
    learner: str,
    checkpoint: dict | None,
    run_dir: str | None,
    on_task: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Run every task of one world greedily without learning: its report (`episodes`, the
    `unsolvable` tasks, their `mean` and `aggregate`)."""
    resolved = cfg.resolve(plan.data, registry)
    episodes: list[dict[str, Any]] = []
    unsolvable: list[dict[str, Any]] = []
    for task in plan.tasks:
        try:
            episodes.append(_run_task(plan, task, registry, checkpoint, learner, run_dir))
        except Unsolvable as exc:
            unsolvable.append({**_task_record(plan, task), "reason": str(exc)})
        if on_task is not None:
            on_task()
    return {
        "world_file": plan.world_file,
        "scen": plan.scen,
        "resolution": plan.grid.resolution if plan.grid else None,
        "robot_radius": resolved.components["world"][1].robot_radius,
        "run_dir": run_dir,
        "learner": learner,
        "seed": resolved.run.seed,
        "frame": "map",
        "episodes": episodes,
        "unsolvable": unsolvable,
        "mean": {k: _mean(row.get(k) for row in episodes) for k in MEAN_KEYS},
        "aggregate": aggregate(episodes, unsolvable),
    }


def _task_record(plan: MapPlan, task: Task) -> dict[str, Any]:
    """A task's identity: its index, start and goal (map frame; None: the world file's own),
    bucket and published optimum (of a `.scen`)."""
    return {
        "task": task.index,
        "start": None if task.start is None else _map_point(plan, task.start),
        "goal": None if task.goal is None else _map_point(plan, task.goal),
        "bucket": task.bucket,
        "scen_optimal_length": None if task.scen_optimal is None else round(task.scen_optimal, 6),
    }


def _map_point(plan: MapPlan, point: Sequence[float]) -> list[float]:
    """An arena-frame point in the map frame, rounded for the report."""
    p = plan.grid.to_map(point) if plan.grid else point
    return [round(float(v), 6) for v in p]


def _run_task(
    plan: MapPlan,
    task: Task,
    registry: Registry,
    checkpoint: dict | None,
    learner: str,
    run_dir: str | None,
) -> dict[str, Any]:
    """Build the world of one task, restore the policy and run one deployed episode.

    Raises `Unsolvable` when the robot does not fit the task: the arena refuses a `.scen`
    task's start or goal (a free cell, but narrower than the robot), or the oracle finds no
    path (`optimal_length`)."""
    world = dict(plan.data["world"])
    if task.start is not None:
        world.update(start=list(task.start), goal=list(task.goal))
    resolved = cfg.resolve({**plan.data, "world": world}, registry)
    try:
        comp = build(resolved, registry)
    except WorldError as exc:
        if task.bucket is None:  # a start or goal given by hand, or the world file's own: bad input
            raise
        raise Unsolvable(str(exc)) from None
    try:
        _load_policy(comp.learner, learner, checkpoint, run_dir)
        try:
            optimal = optimal_length(comp.world)
        except WorldError as exc:
            raise Unsolvable(str(exc)) from None
        ep = deployed_episode(comp, resolved.run.procedure, task.index)
    finally:
        comp.world.close()
    w = comp.world
    metrics = episode_metrics(ep.stats, w.max_steps, optimal, clock_of(w))
    scen_ratio = ep.stats.path_length / task.scen_optimal if ep.stats.reached and task.scen_optimal else None
    return {
        **_task_record(plan, task),
        "start": _map_point(plan, (w.start.x, w.start.y)),
        "goal": _map_point(plan, w.goal),
        **metrics,
        **optimum_note(w),
        "scen_length_ratio": None if scen_ratio is None else round(scen_ratio, 6),
    }


def _load_policy(learner: LearningCore, name: str, checkpoint: dict | None, run_dir: str | None) -> None:
    """Restore the run's learned values; a learning core without them would be untrained."""
    if not learner.trainable:
        return
    if checkpoint is None:
        if run_dir is None:
            raise ConfigError(
                f"learner '{name}' learns: evaluate a trained run (opnav eval RUN_DIR ...) or a controller such as apf"
            )
        raise OpnavError(f"{run_dir}: no checkpoint.npz to load into learner '{name}' (did the run finish?)")
    try:
        learner.load_state_dict(checkpoint)
    except (ValueError, KeyError, TypeError) as exc:
        raise OpnavError(f"{run_dir}/checkpoint.npz does not fit learner '{name}' on this world: {exc}") from None


# ---------------------------------------------------------------- aggregates


def aggregate(episodes: Sequence[dict[str, Any]], unsolvable: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The summary of a set of tasks: `tasks` (all of them), `unsolvable` (for this robot,
    not counted below), `evaluated` (n), `successes` (k), `success_rate` k / n with its 95%
    Wilson interval `success_ci95`, the means over the n episodes of `spl`, `barn` (the BARN
    score), `time_s` (the episode's time) and `collisions`,
    the means over the k successes of `length_ratio` (path / the oracle's optimum) and
    `scen_length_ratio` (path / the `.scen` file's optimum, where known), and the counts of
    `stuck` and `timeout` episodes; `clean_success_rate`, the share of the n episodes that
    reach the goal without a collision."""
    n = len(episodes)
    k = sum(bool(e["success"]) for e in episodes)
    low, high = wilson(k, n)
    won = [e for e in episodes if e["success"]]
    return {
        "tasks": n + len(unsolvable),
        "unsolvable": len(unsolvable),
        "evaluated": n,
        "successes": k,
        "success_rate": round(k / n, 6) if n else None,
        "success_ci95": [round(low, 6), round(high, 6)] if n else None,
        "spl": _mean(e["spl"] for e in episodes),
        "barn": _mean(e.get("barn") for e in episodes),
        "time_s": _mean(e.get("time_s") for e in episodes),
        "clean_success_rate": round(sum(bool(e["success"]) and not e["collisions"] for e in episodes) / n, 6)
        if n
        else None,
        "collisions": _mean(e["collisions"] for e in episodes),
        "length_ratio": _mean(e["length_ratio"] for e in won),
        "scen_length_ratio": _mean(e["scen_length_ratio"] for e in won),
        "stuck": sum(bool(e["stuck"]) for e in episodes),
        "timeout": sum(bool(e["timeout"]) for e in episodes),
    }


def _mean(values: Any) -> float | None:
    known = [float(v) for v in values if v is not None]
    return round(sum(known) / len(known), 6) if known else None


def nothing_evaluated(report: dict[str, Any]) -> str | None:
    """The error of a suite report in which no task was evaluated, with the first task's
    reason; None when some task was."""
    overall = report["overall"]
    if overall["evaluated"]:
        return None
    scens = [m["scen"] for m in report["maps"] if m["scen"]]
    where = f" from {', '.join(scens)}" if scens else ""
    m, u = next((m, u) for m in report["maps"] for u in m["unsolvable"])  # every world has a task
    return (
        f"no task could be evaluated{where}: all {overall['tasks']} are unsolvable for this robot "
        f"(radius {m['robot_radius']:g} m); first, {Path(m['world_file']).name} task {u['task']}: {u['reason']}"
    )
