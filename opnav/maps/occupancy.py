"""Occupancy maps as arena worlds: a ROS map or a MovingAI `.map` becomes a `Scenario`.

A grid's occupied cells become the static geometry of the `arena` world as merged
rectangles (`OccupancyGrid.rectangles`): runs of occupied cells along each row are merged,
then vertically adjacent identical runs are merged into one rectangle, so a maze of
thousands of cells is a few hundred convex pymunk polygons rather than one shape per cell.
Frames are those of `opnav.maps.grid`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from opnav.core.errors import WorldError, not_a_file
from opnav.maps.grid import OccupancyGrid, Point
from opnav.maps.movingai import read_map, read_scen
from opnav.maps.ros import read_ros_map
from opnav.maps.scenario import Scenario

MOVINGAI_RESOLUTION = 1.0
"""Default metres per cell of a MovingAI map. The benchmark's doors and corridors are often
one cell wide; at 1 m a one-cell door is twice as wide as the default robot (0.5 m across),
while the paper's 0.2 m grid would close every such door to it."""

MAP_SUFFIXES = (".yaml", ".yml", ".map")
"""File suffixes read as occupancy maps: ROS map_server YAML, MovingAI `.map`."""


# ---------------------------------------------------------------- worlds from grids


def movingai_grid(path: str | os.PathLike[str], resolution: float = MOVINGAI_RESOLUTION) -> OccupancyGrid:
    """A MovingAI `.map` file as a grid of `resolution`-metre cells, origin (0, 0)."""
    if not (0.0 < resolution < math.inf):
        raise WorldError(f"{path}: map resolution must be a positive number of metres per cell, got {resolution!r}")
    return OccupancyGrid(~read_map(path).passable, float(resolution))


def scen_tasks(
    path: str | os.PathLike[str], grid: OccupancyGrid, map_path: str | os.PathLike[str] | None = None
) -> list[tuple[Point, Point]]:
    """Every task of a MovingAI `.scen` file as (start, goal) cell centres in the arena frame.

    The scenario's stated map size must match the grid, and its cells must be free. When
    the world is a MovingAI `.map` (`map_path`), each task must name that map's file.
    """
    tasks = []
    own = Path(map_path).name if map_path is not None and Path(map_path).suffix == ".map" else None
    for number, sc in enumerate(read_scen(path)):
        if (sc.width, sc.height) != (grid.width, grid.height):
            raise WorldError(
                f"{path}: task {number} is for a {sc.width}x{sc.height} map, the world's grid is "
                f"{grid.width}x{grid.height}"
            )
        if own is not None and Path(sc.map_name.replace("\\", "/")).name != own:
            raise WorldError(f"{path}: task {number} is for the map '{sc.map_name}', the world's map is '{own}'")
        for label, (col, row) in (("start", sc.start), ("goal", sc.goal)):
            if grid.occupied[row, col]:
                raise WorldError(f"{path}: task {number}: {label} cell ({col}, {row}) is occupied in the map")
        tasks.append((grid.cell_centre(sc.start), grid.cell_centre(sc.goal)))
    return tasks


def grid_scenario(
    grid: OccupancyGrid,
    *,
    name: str,
    source: str,
    start: Sequence[float],
    goal: Sequence[float],
    start_heading: float = 0.0,
) -> Scenario:
    """The arena's `Scenario` for a grid: merged rectangles, start and goal in the arena frame.

    A start or goal in an occupied (or unknown) cell, or outside the grid, is refused here;
    the arena itself refuses one closer than the robot radius to an obstacle.
    """
    points = {}
    for label, p in (("start", start), ("goal", goal)):
        x, y = (float(v) for v in p)
        cell = grid.cell_of((x, y))
        shown = f"{source}: {label} ({x:g}, {y:g}) m"
        if grid.origin != (0.0, 0.0):
            shown += " (map frame ({:g}, {:g}) m)".format(*grid.to_map((x, y)))
        if cell is None:
            w, h = grid.size
            raise WorldError(f"{shown} is outside the {w:g} x {h:g} m map")
        if grid.occupied[cell[1], cell[0]]:
            raise WorldError(f"{shown} lies in occupied cell (col {cell[0]}, row {cell[1]})")
        points[label] = (x, y)
    rects = grid.rectangles()
    return Scenario(
        name=name,
        description=f"{grid.width}x{grid.height} cells of {grid.resolution:g} m, {len(rects)} obstacle rectangles",
        reconstruction=False,
        size=grid.size,
        start=points["start"],
        start_heading=float(start_heading),
        goal=points["goal"],
        obstacles=rects,
        source=source,
        grid=grid,
    )


@dataclass(frozen=True)
class MapFile:
    """A map file as a grid, with the start (x, y, heading) and goal it names, if any
    (arena frame; only ROS maps name them)."""

    grid: OccupancyGrid
    start: tuple[float, float, float] | None = None
    goal: Point | None = None


def read_map_file(path: str | os.PathLike[str], resolution: float | None = None) -> MapFile:
    """Read a ROS map (`.yaml`/`.yml`) or a MovingAI map (`.map`).

    `resolution` is for MovingAI maps (default `MOVINGAI_RESOLUTION`); a ROS map's YAML
    gives its own, and setting one for it is an error.
    """
    path = Path(path)
    if problem := not_a_file(path):
        raise WorldError(f"world file {path}: {problem}")
    if path.suffix.lower() not in MAP_SUFFIXES:
        raise WorldError(f"{path}: not a map file (expected {', '.join(MAP_SUFFIXES)})")
    if path.suffix.lower() == ".map":
        return MapFile(movingai_grid(path, MOVINGAI_RESOLUTION if resolution is None else resolution))
    if resolution is not None:
        raise WorldError(
            f"{path}: world.map_resolution is for MovingAI .map files; a ROS map's YAML gives its resolution"
        )
    ros = read_ros_map(path)
    grid = ros.grid
    start = None if ros.start is None else (*grid.to_arena(ros.start[:2]), ros.start[2])
    goal = None if ros.goal is None else grid.to_arena(ros.goal)
    return MapFile(grid, start, goal)


def load_grid_scenario(
    path: str | os.PathLike[str],
    *,
    resolution: float | None = None,
    scen: str | None = None,
    scen_index: int = 0,
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
) -> Scenario:
    """A map file (see `read_map_file`) as an arena `Scenario`.

    Start and goal, in the arena frame, are the first given of: the `start` / `goal`
    arguments, task `scen_index` of the `.scen` file `scen`, the ROS YAML's own. The start
    heading is the ROS start's yaw, else 0.
    """
    path = Path(path)
    source = str(path)
    found = read_map_file(path, resolution)
    own_start = None if found.start is None else found.start[:2]
    own_goal = found.goal
    if scen is not None:
        tasks = scen_tasks(scen, found.grid, path)
        if not 0 <= scen_index < len(tasks):
            raise WorldError(f"world.scen_index: {scen} has {len(tasks)} tasks, there is no task {scen_index}")
        own_start, own_goal = tasks[scen_index]
    start = start if start is not None else own_start
    goal = goal if goal is not None else own_goal
    for label, value in (("start", start), ("goal", goal)):
        if value is None:
            raise WorldError(f"{source}: the map gives no {label}: set world.{label} (arena frame, m) or world.scen")
    heading = found.start[2] if found.start is not None else 0.0
    return grid_scenario(found.grid, name=path.stem, source=source, start=start, goal=goal, start_heading=heading)
