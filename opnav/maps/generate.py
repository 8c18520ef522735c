"""Generated worlds: a random field of convex polygons, a maze, rooms with doorways, random cells.

Each generator is a pure function of its options, a `numpy.random.Generator` and the robot
radius, and returns a `Scenario` whose start and goal are at least `min_start_goal` apart,
both at least `CLEARANCE` robot radii from every obstacle and wall, and joined by a path the
oracle (`opnav.maps.load.oracle_path`) finds for the robot disc. A draw the oracle cannot
solve is drawn again, at most `tries` times; then a one-line `WorldError` names the options
to change. Options that cannot be met at all (a density that cannot be placed, a corridor
the robot does not fit) are one-line errors naming the option.

- `random_world`: boxes, triangles and regular 5-8-gons inscribed in circles of diameter
  drawn from `sizes`, rotated at random, placed without overlap until `count` polygons or
  the covered fraction `density` is reached (exact polygon scenarios).
- `maze_world`: a grid of cells carved by a randomized depth-first search (a perfect maze:
  one route between any two cells), walls `wall` thick, corridors `corridor` wide.
- `rooms_world`: `rooms` rooms across and up, partition walls at jittered positions, one
  doorway `door` wide at a random place in every wall between two neighbouring rooms.
- `cells_world`: square cells `cell` wide, each blocked with probability `density`, as the
  MovingAI `random-*` maps are made (an occupancy grid of `cell` resolution).

Mazes and rooms are occupancy grids of `GRID_RESOLUTION` cells (their lengths are rounded
to it), cells worlds grids of `cell`, so their oracle is the grid search of
`opnav.maps.grid.shortest_path`. None of
these worlds is the paper's: they are an extension (docs/paper-mapping.md, docs/worlds.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from opnav.core.errors import WorldError
from opnav.core.specs import ComponentConfig
from opnav.core.types import Polygon
from opnav.geometry.polygons import distance_to_polygon
from opnav.maps.grid import OccupancyGrid
from opnav.maps.load import oracle_path
from opnav.maps.scenario import Scenario

SHAPES = ("box", "triangle", "ngon")
"""The convex shapes `random_world` draws by default; `cylinder` (a disc, as a regular
16-gon) is the other, for cylinder fields like the BARN benchmark's (docs/worlds.md)."""

CYLINDER_SIDES = 16
"""Sides of the regular polygon a `cylinder` is drawn as (its area is 97% of the disc's)."""

GRID_RESOLUTION = 0.1
"""Metres per cell of the occupancy grid of a maze or rooms world."""

CLEARANCE = 1.5
"""Least distance of the start and goal from any obstacle or wall, in robot radii: room to
turn, and clear of the grid oracle's resampling (its cells are half a radius)."""

PLACEMENT_TRIES = 100
"""Positions tried for one start or goal before the draw counts as unsolvable."""

FAILED_PLACEMENTS = 500
"""Consecutive polygons of `random_world` that found no free place before its count or
density is refused as one that cannot be placed."""


class LayoutOptions(ComponentConfig):
    """The options of the generators; each uses the ones its name gives."""

    size: tuple[float, float] = Field((14.0, 10.0), description="arena width and height in m (paper: 14 x 10)")
    min_start_goal: float = Field(6.0, ge=0, description="least straight-line distance from start to goal, m")
    count: int | None = Field(
        None, ge=0, le=10_000, description="random: number of polygons (set it to use it instead of density)"
    )
    density: float = Field(
        0.15, ge=0, lt=1, description="random: fraction of the arena the polygons cover; cells: each cell's chance"
    )
    cell: float = Field(1.0, gt=0, description="cells: side of a square cell, m (the MovingAI maps': 1 m)")
    sizes: tuple[float, float] = Field(
        (0.5, 1.5), description="random: least and greatest polygon size, m (diameter of its circumcircle)"
    )
    shapes: tuple[Literal["box", "triangle", "ngon", "cylinder"], ...] = Field(
        SHAPES,
        min_length=1,
        description="random: the shapes drawn, each as likely (ngon: 5 to 8 sides; cylinder: a disc, as a 16-gon)",
    )
    corridor: float = Field(1.2, gt=0, description="maze: corridor width, m (more than the robot's diameter)")
    wall: float = Field(0.2, gt=0, description="maze and rooms: wall thickness, m")
    rooms: tuple[int, int] = Field((3, 2), description="rooms: number of rooms across and up")
    door: float = Field(1.0, gt=0, description="rooms: doorway width, m (more than the robot's diameter)")
    tries: int = Field(50, ge=1, le=10_000, description="layouts drawn before an unsolvable one is an error")

    @model_validator(mode="after")
    def _check(self) -> LayoutOptions:
        w, h = self.size
        if not (0 < w <= 1000 and 0 < h <= 1000):
            raise ValueError(f"size must be two lengths in (0, 1000] m (got {w:g} x {h:g})")
        lo, hi = self.sizes
        if not 0 < lo <= hi:
            raise ValueError(f"sizes must be (least, greatest) with 0 < least <= greatest (got {self.sizes})")
        if min(self.rooms) < 1 or max(self.rooms) > 100:
            raise ValueError(f"rooms must be two counts from 1 to 100 (got {self.rooms})")
        return self


Generator = Callable[[LayoutOptions, np.random.Generator, float], Scenario]


def random_world(options: LayoutOptions, rng: np.random.Generator, robot_radius: float) -> Scenario:
    """A field of non-overlapping convex polygons, `count` of them or covering `density` of the arena."""

    def layout() -> tuple[tuple[Polygon, ...], None, str]:
        obstacles = _polygon_field(options, rng)
        return obstacles, None, f"{len(obstacles)} polygons"

    return _solvable("random", layout, options, rng, robot_radius)


def maze_world(options: LayoutOptions, rng: np.random.Generator, robot_radius: float) -> Scenario:
    """A perfect maze carved by a randomized depth-first search over a grid of cells."""
    corridor, wall = _cells(options.corridor), _cells(options.wall)
    _fits("corridor", options.corridor, robot_radius)
    pitch = corridor + wall
    nx, ny = ((round(side / GRID_RESOLUTION) + wall) // pitch for side in options.size)
    if nx * ny < 2:
        raise WorldError(
            f"world.size: a {options.size[0]:g} x {options.size[1]:g} m arena holds {nx * ny} maze cell of "
            f"{options.corridor:g} m corridors; enlarge world.size or narrow world.corridor"
        )

    def layout() -> tuple[tuple[Polygon, ...], OccupancyGrid, str]:
        free = np.zeros((ny * pitch - wall, nx * pitch - wall), dtype=bool)  # row 0 at the bottom
        for i in range(nx):
            for j in range(ny):
                free[j * pitch : j * pitch + corridor, i * pitch : i * pitch + corridor] = True
        for (i, j), (k, m) in _carve(nx, ny, rng):
            x0, y0 = min(i, k) * pitch, min(j, m) * pitch
            x1, y1 = max(i, k) * pitch + corridor, max(j, m) * pitch + corridor
            free[y0:y1, x0:x1] = True
        grid = OccupancyGrid(~free[::-1], GRID_RESOLUTION)
        return grid.rectangles(), grid, f"{nx} x {ny} maze cells"

    return _solvable("maze", layout, options, rng, robot_radius)


def rooms_world(options: LayoutOptions, rng: np.random.Generator, robot_radius: float) -> Scenario:
    """Rooms in a grid, partition walls at jittered positions, a doorway in each shared wall."""
    _fits("door", options.door, robot_radius)
    wall, door = _cells(options.wall), _cells(options.door)
    width, height = (round(side / GRID_RESOLUTION) for side in options.size)
    nx, ny = options.rooms
    for axis, (n, side) in enumerate(((nx, width), (ny, height))):
        if 0.6 * side / n - wall < door:  # the narrowest room a jittered partition leaves
            raise WorldError(
                f"world.rooms: {n} rooms do not fit a {options.size[axis]:g} m side with "
                f"{options.door:g} m doors; fewer world.rooms or a larger world.size"
            )

    def partitions(n: int, side: int) -> list[int]:
        """Lower edges of the n - 1 walls, each moved up to a fifth of a room from even spacing."""
        room = side / n
        jitter = rng.uniform(-0.2, 0.2, n - 1) * room
        return [round((k + 1) * room + jitter[k] - wall / 2) for k in range(n - 1)]

    def layout() -> tuple[tuple[Polygon, ...], OccupancyGrid, str]:
        xs, ys = partitions(nx, width), partitions(ny, height)
        occupied = np.zeros((height, width), dtype=bool)  # row 0 at the bottom
        for x in xs:
            occupied[:, x : x + wall] = True
        for y in ys:
            occupied[y : y + wall, :] = True
        x_spans = _spans(xs, width, wall)
        y_spans = _spans(ys, height, wall)
        for x in xs:  # a door in each piece of a vertical wall, between two rooms side by side
            for lo, hi in y_spans:
                at = int(rng.integers(lo, hi - door + 1))
                occupied[at : at + door, x : x + wall] = False
        for y in ys:
            for lo, hi in x_spans:
                at = int(rng.integers(lo, hi - door + 1))
                occupied[y : y + wall, at : at + door] = False
        grid = OccupancyGrid(occupied[::-1], GRID_RESOLUTION)
        return grid.rectangles(), grid, f"{nx} x {ny} rooms"

    return _solvable("rooms", layout, options, rng, robot_radius)


def cells_world(options: LayoutOptions, rng: np.random.Generator, robot_radius: float) -> Scenario:
    """Square cells `cell` wide, each blocked with probability `density`: the layout of the
    MovingAI `random-*` maps, whose walls are a grid's blocky edges."""
    _fits("cell", options.cell, robot_radius)
    nx, ny = (round(side / options.cell) for side in options.size)
    if nx * ny < 2:
        raise WorldError(
            f"world.cell: a {options.size[0]:g} x {options.size[1]:g} m arena holds {nx * ny} cell of "
            f"{options.cell:g} m; enlarge world.size or make world.cell smaller"
        )

    def layout() -> tuple[tuple[Polygon, ...], OccupancyGrid, str]:
        occupied = rng.random((ny, nx)) < options.density
        grid = OccupancyGrid(occupied, options.cell)
        return grid.rectangles(), grid, f"{int(occupied.sum())} of {nx * ny} cells blocked"

    return _solvable("cells", layout, options, rng, robot_radius)


GENERATORS: dict[str, Generator] = {
    "random": random_world,
    "maze": maze_world,
    "rooms": rooms_world,
    "cells": cells_world,
}
"""The generators by scenario name (`world.scenario` of the `generated` world)."""


# ---------------------------------------------------------------- shared steps


_EASIER = {
    "random": "lower world.density (or world.count)",
    "maze": "widen world.corridor",
    "rooms": "widen world.door",
    "cells": "lower world.density",
}
"""What makes each generator's layouts easier to solve, for its error message."""


def _solvable(
    kind: str,
    layout: Callable[[], tuple[tuple[Polygon, ...], OccupancyGrid | None, str]],
    options: LayoutOptions,
    rng: np.random.Generator,
    robot_radius: float,
) -> Scenario:
    """Draw layouts and their start and goal until the oracle solves one (`options.tries` at most)."""
    clear = CLEARANCE * robot_radius
    w, h = options.size
    reach = math.hypot(w - 2 * clear, h - 2 * clear)
    if min(w, h) <= 2 * clear or options.min_start_goal > reach:
        raise WorldError(
            f"world.min_start_goal: {options.min_start_goal:g} m does not fit a {w:g} x {h:g} m arena "
            f"(at most {max(reach, 0.0):.3g} m for a robot of radius {robot_radius:g} m); lower it or enlarge "
            "world.size"
        )
    for _ in range(options.tries):
        obstacles, grid, what = layout()
        size = grid.size if grid is not None else (float(w), float(h))
        ends = _start_goal(obstacles, size, clear, options.min_start_goal, rng)
        if ends is None:
            continue
        start, goal = ends
        scenario = Scenario(
            name=kind,
            description=f"generated {kind} world: {what}, {size[0]:g} x {size[1]:g} m",
            reconstruction=False,
            size=size,
            start=start,
            start_heading=float(rng.uniform(-math.pi, math.pi)),
            goal=goal,
            obstacles=obstacles,
            source=f"generated {kind} world",
            grid=grid,
        )
        try:
            route = oracle_path(scenario, robot_radius)
            if route.reachable:
                return replace(scenario, solved=(robot_radius, route))
        except WorldError:  # start or goal refused by the oracle's approximation: draw again
            continue
    raise WorldError(
        f"world: no solvable {kind} layout in {options.tries} draws for a robot of radius {robot_radius:g} m; "
        f"{_EASIER[kind]}, lower world.min_start_goal or raise world.tries"
    )


def _start_goal(
    obstacles: tuple[Polygon, ...],
    size: tuple[float, float],
    clear: float,
    min_distance: float,
    rng: np.random.Generator,
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """A start and a goal `clear` of every obstacle and wall and `min_distance` apart, or None."""

    def free_point(away_from: tuple[float, float] | None) -> tuple[float, float] | None:
        for _ in range(PLACEMENT_TRIES):
            p = (float(rng.uniform(clear, size[0] - clear)), float(rng.uniform(clear, size[1] - clear)))
            if away_from is not None and math.dist(p, away_from) < min_distance:
                continue
            if all(distance_to_polygon(p, poly) >= clear for poly in obstacles):
                return p
        return None

    start = free_point(None)
    goal = None if start is None else free_point(start)
    return None if goal is None else (start, goal)


def _polygon_field(options: LayoutOptions, rng: np.random.Generator) -> tuple[Polygon, ...]:
    """Non-overlapping convex polygons inside the arena, up to the count or the density."""
    w, h = options.size
    lo, hi = options.sizes
    if hi >= min(w, h):
        raise WorldError(f"world.sizes: polygons up to {hi:g} m do not fit a {w:g} x {h:g} m arena; lower it")
    target = options.density * w * h
    placed: list[np.ndarray] = []
    circles = np.empty((0, 3))  # centre x, centre y, radius of each placed polygon's circumcircle
    covered = 0.0
    failures = 0
    while (len(placed) < options.count) if options.count is not None else (covered < target):
        radius = float(rng.uniform(lo, hi)) / 2
        centre = np.array([rng.uniform(radius, w - radius), rng.uniform(radius, h - radius)])
        poly = centre + _shape(str(rng.choice(options.shapes)), radius, rng)
        near = np.flatnonzero(np.hypot(*(circles[:, :2] - centre).T) < circles[:, 2] + radius)
        if any(_overlap(poly, placed[k]) for k in near.tolist()):
            failures += 1
            if failures >= FAILED_PLACEMENTS:
                field, asked = ("count", f"{options.count}") if options.count is not None else ("density", "")
                asked = asked or f"{options.density:g}"
                raise WorldError(
                    f"world.{field}: {asked} cannot be placed: {len(placed)} polygons covering "
                    f"{covered / (w * h):.2f} of the {w:g} x {h:g} m arena, then {FAILED_PLACEMENTS} found no free "
                    f"place; lower world.{field} or world.sizes, or enlarge world.size"
                )
            continue
        failures = 0
        placed.append(poly)
        circles = np.vstack([circles, [*centre, radius]])
        covered += _area(poly)
    return tuple(tuple((float(x), float(y)) for x, y in p) for p in placed)


def _shape(shape: str, radius: float, rng: np.random.Generator) -> np.ndarray:
    """A convex polygon inscribed in the circle of `radius` about the origin, turned at random,
    counter-clockwise: a box (a rectangle of random aspect), an equilateral triangle, a
    regular polygon of 5 to 8 sides, or a cylinder (`CYLINDER_SIDES` sides)."""
    turn = rng.uniform(0, math.tau)
    if shape == "box":
        half = rng.uniform(math.radians(25), math.radians(65))  # half the angle its diagonals make
        angles = np.array([half, math.pi - half, math.pi + half, -half])
    else:
        sides = {"triangle": 3, "cylinder": CYLINDER_SIDES}.get(shape) or int(rng.integers(5, 9))
        angles = np.arange(sides) * (math.tau / sides)
    angles = angles + turn
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons share interior points (separating axis test; touching is not overlap)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack([edges[:, 1], -edges[:, 0]])
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(axis=0) <= pb.min(axis=0)) | (pb.max(axis=0) <= pa.min(axis=0))):
            return False
    return True


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def _carve(nx: int, ny: int, rng: np.random.Generator) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """The passages of a randomized depth-first search from a random cell: a spanning tree of the grid."""
    start = (int(rng.integers(nx)), int(rng.integers(ny)))
    seen = {start}
    stack = [start]
    passages = []
    while stack:
        i, j = stack[-1]
        options = [
            (i + di, j + dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < nx and 0 <= j + dj < ny and (i + di, j + dj) not in seen
        ]
        if not options:
            stack.pop()
            continue
        nxt = options[int(rng.integers(len(options)))]
        seen.add(nxt)
        passages.append(((i, j), nxt))
        stack.append(nxt)
    return passages


def _spans(walls: list[int], side: int, wall: int) -> list[tuple[int, int]]:
    """The free stretches (lo, hi) of a side cut by walls `wall` cells thick starting at `walls`."""
    edges = [0, *[e for x in walls for e in (x, x + wall)], side]
    return [(edges[k], edges[k + 1]) for k in range(0, len(edges), 2)]


def _cells(length: float) -> int:
    """A length in grid cells, at least one."""
    return max(1, round(length / GRID_RESOLUTION))


def _fits(option: str, width: float, robot_radius: float) -> None:
    if width <= 2 * robot_radius:
        raise WorldError(
            f"world.{option}: {width:g} m is too narrow for a robot of radius {robot_radius:g} m; make it more "
            f"than {2 * robot_radius:g} m"
        )
