"""World `arena`: a pymunk space of static polygon obstacles inside four walls, and a disc robot.

The robot is a kinematic pymunk circle. An action turns it by `turns_deg[a]` (positive =
left, counter-clockwise) and moves it `step_length` forward (Sec. III-B). The move is swept
as a disc through the space; if it would touch an obstacle the robot stays where it was,
with its new heading, and the step reports a collision (Step 7 keeps Q and goes on).

Worlds are polygon files, TOML or JSON with the same keys: a shipped name (`paper`, `open`,
...) or a path; occupancy maps (ROS, MovingAI) load through `opnav.maps`.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pymunk
import pymunk.autogeometry
from pydantic import Field

from opnav.core.errors import WorldError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import BuildContext, Polygon, World
from opnav.core.specs import ComponentConfig, WorldSpec
from opnav.core.types import Pose, StepResult
from opnav.geometry import distance_to_polygon, polygon_problem, signed_area
from opnav.raycast import RayCaster, Segments

if TYPE_CHECKING:
    from opnav.maps.occupancy import OccupancyGrid

_OBSTACLE = pymunk.ShapeFilter(categories=0b01, mask=0b01)
_ROBOT_CATEGORY = 0b10


@dataclass(frozen=True)
class Scenario:
    """A world file, in metres: a polygon TOML file, or an occupancy map whose occupied
    cells became merged rectangles.

    `grid` is that map's occupancy grid (its cells, resolution and map-frame origin), so
    the oracle can search it instead of the rectangles; None for polygon worlds.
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


def shipped_scenarios() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files("opnav.plugins.worlds").iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str, config: ArenaConfig | None = None) -> Scenario:
    """Read and validate a world file: a shipped scenario name, a polygon TOML file, or an
    occupancy map by its suffix, `.yaml`/`.yml` (ROS map_server) or `.map` (MovingAI).

    `config` gives the options of map worlds (`map_resolution`, `scen`, `scen_index`; its
    `start`/`goal` take precedence over the map's); see `opnav.maps.occupancy`.
    """
    from opnav.maps.occupancy import MAP_SUFFIXES, load_grid_scenario

    config = config or ArenaConfig()
    path = Path(name_or_path)
    if path.suffix.lower() in MAP_SUFFIXES:
        return load_grid_scenario(
            path, resolution=config.map_resolution, scen=config.scen, scen_index=config.scen_index, start=config.start, goal=config.goal
        )
    if config.map_resolution is not None or config.scen is not None:
        raise WorldError(f"world.map_resolution and world.scen are for map files (.yaml, .yml, .map), not for '{name_or_path}'")
    if path.suffix in (".toml", ".json") or path.exists():
        if not path.is_file():
            raise WorldError(f"world file {path}: not found")
        text, source = path.read_text(), str(path)
    else:
        shipped = resources.files("opnav.plugins.worlds") / f"{name_or_path}.toml"
        if not shipped.is_file():
            raise WorldError(f"world.scenario: unknown scenario '{name_or_path}' (shipped: {', '.join(shipped_scenarios())}; or give a .toml or .json path)")
        text, source = shipped.read_text(), f"scenario '{name_or_path}'"
    fmt, parse = ("JSON", json.loads) if path.suffix == ".json" else ("TOML", tomllib.loads)
    try:
        data = parse(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise WorldError(f"{source}: invalid {fmt}: {exc}") from None
    if not isinstance(data, dict):
        raise WorldError(f"{source}: a world file holds one object (got {type(data).__name__})")
    return parse_scenario(data, source)


def parse_scenario(data: dict, source: str) -> Scenario:
    """Validate the data of a world file; every problem is one line naming the source."""

    def need(key: str, n: int | None = None) -> list:
        if key not in data:
            raise WorldError(f"{source}: missing key '{key}'")
        value = data[key]
        if n is not None and not (isinstance(value, list) and len(value) == n and all(isinstance(v, (int, float)) for v in value)):
            raise WorldError(f"{source}: '{key}' must be a list of {n} numbers (got {value!r})")
        return value

    units = data.get("units", "m")
    if units not in ("m", "cells"):
        raise WorldError(f"{source}: units must be 'm' or 'cells' (got {units!r})")
    scale = float(data.get("cell_size", 0)) if units == "cells" else 1.0
    if scale <= 0:
        raise WorldError(f"{source}: units = 'cells' needs cell_size > 0")
    w, h = (float(v) * scale for v in need("size", 2))
    if w <= 0 or h <= 0:
        raise WorldError(f"{source}: size must be positive (got {w} x {h} m)")
    start = tuple(float(v) * scale for v in need("start", 2))
    goal = tuple(float(v) * scale for v in need("goal", 2))
    obstacles = []
    for i, ob in enumerate(data.get("obstacles", [])):
        pts = ob.get("points") if isinstance(ob, dict) else None
        if not isinstance(pts, list) or not all(isinstance(p, list) and len(p) == 2 for p in pts):
            raise WorldError(f"{source}: obstacles[{i}].points must be a list of [x, y] pairs")
        poly = tuple((float(x) * scale, float(y) * scale) for x, y in pts)
        problem = polygon_problem(poly)
        if problem:
            raise WorldError(f"{source}: obstacles[{i}] {problem}")
        for x, y in poly:
            if not (0 <= x <= w and 0 <= y <= h):
                raise WorldError(f"{source}: obstacles[{i}] vertex ({x:g}, {y:g}) m lies outside the {w:g} x {h:g} m arena")
        obstacles.append(poly if signed_area(poly) > 0 else poly[::-1])
    return Scenario(
        name=str(data.get("name", source)),
        description=str(data.get("description", "")),
        reconstruction=bool(data.get("reconstruction", False)),
        size=(w, h),
        start=start,
        start_heading=math.radians(float(data.get("start_heading_deg", 0.0))),
        goal=goal,
        obstacles=tuple(obstacles),
        source=source,
    )


class ArenaConfig(ComponentConfig):
    scenario: str = Field(
        "paper", description="shipped scenario name, path to a polygon TOML file, or a map: ROS .yaml/.yml or MovingAI .map (docs/interop.md)"
    )
    robot_radius: float = Field(0.25, gt=0, description="robot disc radius in m (paper figures: ~0.5 m across)")
    step_length: float = Field(0.1, gt=0, description="distance moved per action in m (Sec. III-B)")
    turns_deg: tuple[float, ...] = Field(
        (30.0, 10.0, 0.0, -10.0, -30.0),
        min_length=1,
        description="turn of each action in degrees, positive = left (Sec. III-B: a1..a5)",
    )
    goal_radius: float = Field(0.3, gt=0, description="the goal is reached when the robot centre is this close (m)")
    max_steps: int = Field(1000, ge=1, description="round budget in steps (see docs/paper-mapping.md)")
    start: tuple[float, float] | None = Field(None, description="override the scenario's start (m; for maps, arena frame: lower-left corner at 0, 0)")
    goal: tuple[float, float] | None = Field(None, description="override the scenario's goal (m; for maps, arena frame)")
    start_heading_deg: float | None = Field(None, description="override the scenario's start heading (degrees)")
    map_resolution: float | None = Field(
        None, gt=0, description="metres per cell of a MovingAI .map world (default 1.0, so one-cell doors fit the robot); ROS maps give theirs"
    )
    scen: str | None = Field(None, description="MovingAI .scen file: its task scen_index gives the start and goal cells of a map world")
    scen_index: int = Field(0, ge=0, description="task of `scen`, 0 = its first task line")


class Arena(World):
    """A pymunk arena built from a `Scenario`."""

    def __init__(self, scenario: Scenario, config: ArenaConfig) -> None:
        self.scenario = scenario
        self.actions = tuple(math.radians(t) for t in config.turns_deg)
        self.step_length = config.step_length
        self.robot_radius = config.robot_radius
        self.goal_radius = config.goal_radius
        self.max_steps = config.max_steps
        w, h = scenario.size
        self.bounds = (0.0, 0.0, w, h)
        self.obstacles = scenario.obstacles
        sx, sy = config.start or scenario.start
        heading = math.radians(config.start_heading_deg) if config.start_heading_deg is not None else scenario.start_heading
        self.start = Pose(float(sx), float(sy), heading)
        self.goal = tuple(float(v) for v in (config.goal or scenario.goal))
        self._check_free("start", (self.start.x, self.start.y))
        self._check_free("goal", self.goal)
        self.space = pymunk.Space()
        self._build_space()
        self.caster = RayCaster(Segments.from_space(self.space, _OBSTACLE))
        self._pose: Pose | None = None

    def _check_free(self, what: str, p: tuple[float, float]) -> None:
        x0, y0, x1, y1 = self.bounds
        r = self.robot_radius
        if not (x0 + r <= p[0] <= x1 - r and y0 + r <= p[1] <= y1 - r):
            raise WorldError(f"world: {what} ({p[0]:g}, {p[1]:g}) m is outside the arena (or within one robot radius of its wall)")
        for i, poly in enumerate(self.obstacles):
            if distance_to_polygon(p, poly) < r:
                raise WorldError(f"world: {what} ({p[0]:g}, {p[1]:g}) m is inside obstacle {i} (for a robot of radius {r:g} m)")

    def _build_space(self) -> None:
        static = self.space.static_body
        x0, y0, x1, y1 = self.bounds
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        shapes: list[pymunk.Shape] = [pymunk.Segment(static, corners[i], corners[(i + 1) % 4], 0.0) for i in range(4)]
        for poly in self.obstacles:
            pieces = [list(poly)] if _is_convex(poly) else pymunk.autogeometry.convex_decomposition([*poly, poly[0]], 1e-9)
            shapes.extend(pymunk.Poly(static, piece) for piece in pieces)
        for s in shapes:
            s.filter = _OBSTACLE
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.robot = pymunk.Circle(self.body, self.robot_radius)
        self.robot.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY, mask=0)
        self.space.add(*shapes, self.body, self.robot)

    @property
    def pose(self) -> Pose:
        if self._pose is None:
            raise RuntimeError("arena: step() or pose before reset()")
        return self._pose

    def reset(self) -> Pose:
        self._pose = self.start
        self.body.position = (self.start.x, self.start.y)
        return self._pose

    def step(self, action: int) -> StepResult:
        pose = self.pose
        if not 0 <= action < len(self.actions):
            raise ValueError(f"arena: action {action} out of range 0..{len(self.actions) - 1}")
        heading = math.remainder(pose.heading + self.actions[action], math.tau)
        nx = pose.x + self.step_length * math.cos(heading)
        ny = pose.y + self.step_length * math.sin(heading)
        hit = self.space.segment_query_first((pose.x, pose.y), (nx, ny), self.robot_radius, _OBSTACLE)
        if hit is not None:
            self._pose = Pose(pose.x, pose.y, heading)
            return StepResult(self._pose, collided=True, reached=False, moved=0.0)
        self._pose = Pose(nx, ny, heading)
        self.body.position = (nx, ny)
        reached = math.hypot(self.goal[0] - nx, self.goal[1] - ny) <= self.goal_radius
        return StepResult(self._pose, collided=False, reached=reached, moved=self.step_length)

    def cast_rays(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Exact casts against the space's static segments (`opnav.raycast`)."""
        return self.caster.cast(x, y, angles, max_range)

    def cast_rays_pymunk(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """The same casts through pymunk's public `segment_query_first`, one query per ray: the reference."""
        out = np.full(len(angles), float(max_range))
        query = self.space.segment_query_first
        for i, a in enumerate(angles):
            end = (x + max_range * math.cos(a), y + max_range * math.sin(a))
            hit = query((x, y), end, 0.0, _OBSTACLE)
            if hit is not None:
                out[i] = hit.alpha * max_range
        return out


def _is_convex(poly: Polygon) -> bool:
    n = len(poly)
    signs = set()
    for i in range(n):
        (ax, ay), (bx, by), (cx, cy) = poly[i], poly[(i + 1) % n], poly[(i + 2) % n]
        cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
        if cross:
            signs.add(cross > 0)
    return len(signs) <= 1


def build_arena(config: ArenaConfig, context: BuildContext) -> Arena:
    return Arena(load_scenario(config.scenario, config), config)


@hookimpl
def opnav_register_worlds():
    return [
        WorldSpec(
            name="arena",
            factory=build_arena,
            config=ArenaConfig,
            summary="pymunk arena of static polygon obstacles, disc robot, paper turn set",
        )
    ]
