"""The scenario description: a world file's arena size, start, goal and polygon obstacles.

Polygon world files are TOML or JSON with the same keys (`size`, `start`, `goal`,
`obstacles` of `points`, optional `units = "cells"` with `cell_size`); the shipped ones
(`paper`, `open`, `dense`, ...) live in `opnav/maps/worlds/`. Occupancy maps become
scenarios through `opnav.maps.occupancy`; `opnav.maps.load.load_scenario` reads any of them.
"""

from __future__ import annotations

import difflib
import functools
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from opnav.core.errors import WorldError, not_a_file, os_reason
from opnav.core.nesting import NestingError, parse_bounded
from opnav.core.records import read_bytes
from opnav.core.types import Polygon
from opnav.geometry.polygons import polygon_problem, signed_area

if TYPE_CHECKING:
    from opnav.geometry.paths.result import PathResult
    from opnav.maps.grid import OccupancyGrid

WORLDS = "opnav.maps.worlds"
"""The package holding the shipped polygon worlds."""


@dataclass(frozen=True)
class Scenario:
    """A world file, in metres: a polygon TOML file, or an occupancy map whose occupied
    cells became merged rectangles.

    `grid` is that map's occupancy grid (its cells, resolution and map-frame origin), so
    the oracle can search it instead of the rectangles; None for polygon worlds. `solved`
    is the oracle's route when it is known already (a generated layout's, with the robot
    radius it was solved for), so that it is not searched twice.
    """

    name: str
    description: str
    reconstruction: bool
    size: tuple[float, float]
    start: tuple[float, float]
    start_heading: float
    goal: tuple[float, float]
    obstacles: tuple[Polygon, ...]
    source: str
    grid: OccupancyGrid | None = None
    solved: tuple[float, PathResult] | None = field(default=None, compare=False, repr=False)


def shipped_scenarios() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files(WORLDS).iterdir() if p.name.endswith(".toml"))


def read_polygon_file(name_or_path: str) -> Scenario:
    """A shipped scenario by name, or a polygon TOML / JSON file by path."""
    path = Path(name_or_path)
    if path.suffix in (".toml", ".json") or path.exists():
        if problem := not_a_file(path):
            raise WorldError(f"world file {path}: {problem}")
        try:
            text, source = read_bytes(path).decode("utf-8"), str(path)
        except UnicodeDecodeError as exc:
            raise WorldError(f"world file {path}: not UTF-8 text (byte {exc.start}): is it a world file?") from None
        except OSError as exc:
            raise WorldError(f"world file {path}: cannot read ({os_reason(exc)})") from None
    else:
        shipped = resources.files(WORLDS) / f"{name_or_path}.toml"
        if not shipped.is_file():
            raise WorldError(
                f"world.scenario: unknown scenario '{name_or_path}' (shipped: {', '.join(shipped_scenarios())}; or "
                "give a .toml or .json path)"
            )
        text, source = shipped.read_text(), f"scenario '{name_or_path}'"
    return _scenario_of(text, source, path.suffix == ".json")


@functools.lru_cache(maxsize=32)
def _scenario_of(text: str, source: str, is_json: bool) -> Scenario:
    """The scenario a world file's text holds (cached by the text: a run builds its world
    once per seed, a sweep once per cell and seed; a Scenario is immutable)."""
    fmt, parse = ("JSON", json.loads) if is_json else ("TOML", tomllib.loads)
    try:
        data = parse_bounded(parse, text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError, NestingError) as exc:
        raise WorldError(f"{source}: invalid {fmt}: {exc}") from None
    if not isinstance(data, dict):
        raise WorldError(f"{source}: a world file holds one object (got {type(data).__name__})")
    return parse_scenario(data, source)


#: the keys a polygon world file may hold.
WORLD_KEYS = (
    "name", "description", "reconstruction", "units", "cell_size", "size", "start", "goal", "start_heading_deg",
    "obstacles",
)  # fmt: skip


MAX_EXTENT_M = 1e5
"""Largest arena side (100 km) and coordinate a world file may give: a size of 1e23 m loses
every obstacle to rounding (found by tests/test_fuzz.py)."""


def _is_finite_number(v: object) -> bool:
    """A TOML number usable as a float: not a bool, finite, and an integer small enough for
    a float (`math.isfinite(10**400)` raises OverflowError)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def parse_scenario(data: dict, source: str) -> Scenario:
    """Validate the data of a world file; every problem is one line naming the source."""
    unknown = [k for k in data if k not in WORLD_KEYS]
    if unknown:
        close = difflib.get_close_matches(unknown[0], WORLD_KEYS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise WorldError(f"{source}: unknown key '{unknown[0]}'{hint} (valid: {', '.join(WORLD_KEYS)})")

    def number(key: str, default: float) -> float:
        value = data.get(key, default)
        if not _is_finite_number(value):
            raise WorldError(f"{source}: '{key}' must be a finite number (got {value!r})")
        return float(value)

    def need(key: str, n: int | None = None) -> list:
        if key not in data:
            raise WorldError(f"{source}: missing key '{key}'")
        value = data[key]
        if n is not None and not (
            isinstance(value, list) and len(value) == n and all(_is_finite_number(v) for v in value)
        ):
            raise WorldError(f"{source}: '{key}' must be a list of {n} numbers (got {value!r})")
        return value

    units = data.get("units", "m")
    if units not in ("m", "cells"):
        raise WorldError(f"{source}: units must be 'm' or 'cells' (got {units!r})")
    scale = number("cell_size", 0) if units == "cells" else 1.0
    if scale <= 0:
        raise WorldError(f"{source}: units = 'cells' needs cell_size > 0")
    w, h = (float(v) * scale for v in need("size", 2))
    if w <= 0 or h <= 0:
        raise WorldError(f"{source}: size must be positive (got {w} x {h} m)")
    if max(w, h) > MAX_EXTENT_M:
        raise WorldError(f"{source}: size {w:g} x {h:g} m is larger than {MAX_EXTENT_M:g} m a side")
    start = tuple(float(v) * scale for v in need("start", 2))
    goal = tuple(float(v) * scale for v in need("goal", 2))
    for key, (x, y) in (("start", start), ("goal", goal)):
        if max(abs(x), abs(y)) > MAX_EXTENT_M:
            raise WorldError(f"{source}: '{key}' ({x:g}, {y:g}) m is beyond {MAX_EXTENT_M:g} m")
    obstacles = _obstacles(data.get("obstacles", []), scale, (w, h), source)
    return Scenario(
        name=str(data.get("name", source)),
        description=str(data.get("description", "")),
        reconstruction=bool(data.get("reconstruction", False)),
        size=(w, h),
        start=start,
        start_heading=math.radians(number("start_heading_deg", 0.0)),
        goal=goal,
        obstacles=obstacles,
        source=source,
    )


def _obstacles(listed: object, scale: float, size: tuple[float, float], source: str) -> tuple[Polygon, ...]:
    """A world file's `obstacles`: each a valid polygon in metres inside the arena,
    counter-clockwise; every problem is one line naming the source and the obstacle."""
    if not isinstance(listed, list):
        raise WorldError(f"{source}: 'obstacles' must be a list of {{points = [[x, y], ...]}} (got {listed!r})")
    w, h = size
    obstacles = []
    for i, ob in enumerate(listed):
        pts = ob.get("points") if isinstance(ob, dict) else None
        if not isinstance(pts, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(_is_finite_number(v) for v in p) for p in pts
        ):
            raise WorldError(f"{source}: obstacles[{i}].points must be a list of [x, y] number pairs")
        poly = tuple((float(x) * scale, float(y) * scale) for x, y in pts)
        problem = polygon_problem(poly)
        if problem:
            raise WorldError(f"{source}: obstacles[{i}] {problem}")
        for x, y in poly:
            if not (0 <= x <= w and 0 <= y <= h):
                raise WorldError(
                    f"{source}: obstacles[{i}] vertex ({x:g}, {y:g}) m lies outside the {w:g} x {h:g} m arena"
                )
        obstacles.append(poly if signed_area(poly) > 0 else poly[::-1])
    return tuple(obstacles)
