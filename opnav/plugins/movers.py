"""Moving obstacles of the arena worlds: kinematic discs that follow waypoints or bounce (not the paper's).

A mover is a disc of `radius` moving at `speed` m/s: speed x period metres per world step,
the period being the control period (one step of the paper robot, `world.period` of the
differential drive). It is a kinematic pymunk body in the arena's space, of its own shape
category (`MOVERS`): the static obstacles' queries and ray casts do not see it. Its motion:

- `bounce`: straight from `start` along `heading_deg`. Where its disc meets a wall or a
  static obstacle (pymunk's swept-disc query) or the robot's disc, it stops `GAP` short of the
  contact and is reflected about the contact's unit normal n, its direction u becoming
  u - 2 (u . n) n (`reflect`), and goes on with the rest of the step's distance, at most
  `BOUNCES` reflections a step (the rest of the distance is then dropped);
- `loop`: along its `waypoints`, from the last back to the first, for ever;
- `ping-pong`: along its `waypoints` and back the same way.

A waypoint mover's legs must clear the static obstacles and walls by its radius (checked);
it waits, where it stands, while its next move would meet the robot's disc. Movers pass
through one another.

Each world step first moves the movers, the robot standing at its pose; then the robot's
move is tested: it is refused, as a collision (the robot stays, with its new heading), where
its swept disc meets a static obstacle or a mover at its new place, or where a bouncing
mover ran into the robot during the movers' move (and bounced off it). So a mover and the
robot never overlap, and a mover that runs into a standing robot is a collision of that
step. Every reset puts the movers back at their starts.

Random movers (`mover_count`) bounce; each is drawn, once per layout, from the world's own
stream: radius and speed uniform in `mover_radius` and `mover_speed`, heading uniform, place
uniform where its disc clears every obstacle and wall and stays `BERTH` m clear of the
robot's disc at the start. The oracle's optimum (SPL's reference) stays the static map's:
the movers are not in it (docs/metrics.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import Literal

import numpy as np
import pymunk
from pydantic import Field

from opnav.core.errors import WorldError
from opnav.core.specs import ComponentConfig
from opnav.core.types import Pose
from opnav.geometry.discs import cast_discs
from opnav.plugins.dynamics import MOVERS, stray_option

#: The movers' shape filter and their query's: nothing else queries or hits them.
MOVER_FILTER = pymunk.ShapeFilter(categories=MOVERS, mask=MOVERS)
#: m: a bouncing mover stops this far short of a contact before it is reflected.
GAP = 1e-9
#: Reflections of one mover in one step at most; the rest of its distance is then dropped.
BOUNCES = 4
#: m: how far a random mover's disc stays from the robot's disc at the start.
BERTH = 1.0
#: Places tried for one random mover before its layout is refused.
PLACEMENT_TRIES = 100
#: The random movers' radius and speed ranges where `mover_radius` and `mover_speed` are unset.
RADIUS_RANGE, SPEED_RANGE = (0.15, 0.3), (0.2, 0.5)
#: The options that only random movers read, with the value that leaves them unset.
RANDOM_OPTIONS = {"mover_radius": None, "mover_speed": None}


class MoverConfig(ComponentConfig):
    """One mover of the arena's `movers` list (the module doc)."""

    radius: float = Field(gt=0, le=100, description="the mover's disc radius, m")
    speed: float = Field(ge=0, le=100, description="m/s (speed x period m per world step)")
    motion: Literal["bounce", "loop", "ping-pong"] = Field(
        "bounce",
        description="bounce: straight, reflected by walls, obstacles and the robot; loop, ping-pong: waypoints",
    )
    start: tuple[float, float] | None = Field(None, description="bounce: where it starts, m")
    heading_deg: float = Field(0.0, description="bounce: the direction it starts in, degrees (0 = +x)")
    waypoints: tuple[tuple[float, float], ...] = Field(
        (), description="loop, ping-pong: the route's points, m (it starts at the first)"
    )


class MoverOptions(ComponentConfig):
    """The random moving obstacles of every arena world (the module doc)."""

    mover_count: int = Field(0, ge=0, le=1000, description="random bouncing movers, drawn per layout (0: none)")
    mover_radius: tuple[float, float] | None = Field(
        None, description=f"random movers' least and greatest radius, m (default {RADIUS_RANGE})"
    )
    mover_speed: tuple[float, float] | None = Field(
        None, description=f"random movers' least and greatest speed, m/s (default {SPEED_RANGE})"
    )


def mover_problem(options: MoverOptions, movers: Sequence[MoverConfig], dynamic: bool) -> str | None:
    """What is wrong with the movers' options, as `field: what and the fix`; None when nothing."""
    if options.mover_count == 0:
        stray = stray_option(options, RANDOM_OPTIONS, "random-mover", "mover_count > 0")
        if stray:
            return stray
    for name, given, zero in (
        ("mover_radius", options.mover_radius, False),
        ("mover_speed", options.mover_speed, True),
    ):
        if given is not None and not ((given[0] > 0 or (zero and given[0] == 0)) and given[0] <= given[1]):
            least = "0 <=" if zero else "0 <"
            return f"{name}: ({given[0]:g}, {given[1]:g}) must be (least, greatest) with {least} least <= greatest"
    if dynamic and (options.mover_count or movers):
        name = "movers" if movers else "mover_count"
        return f"{name}: moving obstacles need the kinematic robot; set dynamics = 'kinematic', or drop the movers"
    for i, m in enumerate(movers):
        problem = _one_problem(m)
        if problem:
            return f"movers[{i}].{problem}"
    return None


def _one_problem(m: MoverConfig) -> str | None:
    if m.motion == "bounce":
        if m.start is None:
            return "start: a bouncing mover needs its start (x, y) m; set it"
        if m.waypoints:
            return "waypoints: a bouncing mover has none; set motion = 'loop' or 'ping-pong', or drop them"
        return None
    if m.start is not None:
        return f"start: a {m.motion} mover starts at its first waypoint; drop start"
    if len(m.waypoints) < 2:
        return f"waypoints: a {m.motion} mover needs 2 or more (got {len(m.waypoints)})"
    for k, (a, b) in enumerate(pairwise(m.waypoints)):
        if a == b:
            return f"waypoints: points {k} and {k + 1} are the same; drop one"
    return None


@dataclass(frozen=True)
class Mover:
    """One mover of a layout: its disc, speed (m/s), start and heading (radians), and, for a
    waypoint mover, its closed route (`route`), None for a bouncing one."""

    radius: float
    speed: float
    start: tuple[float, float]
    heading: float = 0.0
    route: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = None


def route(waypoints: Sequence[tuple[float, float]], motion: str) -> tuple[tuple[float, ...], ...]:
    """The closed route of `waypoints` as (length along it, x, y) at each point: back to the
    first point (`loop`) or back through the points the same way (`ping-pong`)."""
    back = list(reversed(waypoints[:-1])) if motion == "ping-pong" else [waypoints[0]]
    points = np.array([*waypoints, *back], dtype=float).T
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=1)))])
    return tuple(along.tolist()), tuple(points[0].tolist()), tuple(points[1].tolist())


def reflect(heading: float, nx: float, ny: float) -> float:
    """The heading of direction u reflected about the unit normal n: u - 2 (u . n) n."""
    ux, uy = math.cos(heading), math.sin(heading)
    dot = ux * nx + uy * ny
    return math.atan2(uy - 2.0 * dot * ny, ux - 2.0 * dot * nx)


def given_movers(movers: Sequence[MoverConfig]) -> tuple[Mover, ...]:
    """The movers of the arena's `movers` list."""
    out = []
    for m in movers:
        if m.motion == "bounce":
            assert m.start is not None  # mover_problem refused it
            out.append(Mover(m.radius, m.speed, m.start, math.radians(m.heading_deg)))
        else:
            out.append(Mover(m.radius, m.speed, m.waypoints[0], route=route(m.waypoints, m.motion)))
    return tuple(out)


def free(space: pymunk.Space, query: pymunk.ShapeFilter, p: tuple[float, float], radius: float) -> bool:
    """Whether a disc of `radius` at `p` clears every static obstacle and wall that `query` hits."""
    return space.point_query_nearest(p, radius, query) is None


def check_movers(
    movers: Sequence[Mover],
    space: pymunk.Space,
    query: pymunk.ShapeFilter,
    bounds: tuple[float, float, float, float],
    start: Pose,
    robot_radius: float,
) -> None:
    """WorldError naming the mover of the `movers` list whose start or route is not free, or
    whose disc covers the robot's at the start."""
    for i, m in enumerate(movers):
        where = f"world.movers[{i}]"
        if not free(space, query, m.start, m.radius) or not _inside(bounds, m.start, m.radius):
            raise WorldError(
                f"{where}: its disc of radius {m.radius:g} m at ({m.start[0]:g}, {m.start[1]:g}) meets an obstacle or "
                "wall; move it"
            )
        if math.hypot(m.start[0] - start.x, m.start[1] - start.y) < m.radius + robot_radius:
            raise WorldError(f"{where}: its disc covers the robot's at the start; move it")
        if m.route is not None:
            _, xs, ys = m.route
            for k in range(len(xs) - 1):
                a, b = (xs[k], ys[k]), (xs[k + 1], ys[k + 1])
                if not _inside(bounds, b, m.radius) or space.segment_query_first(a, b, m.radius, query) is not None:
                    raise WorldError(
                        f"{where}.waypoints: the leg from ({a[0]:g}, {a[1]:g}) to ({b[0]:g}, {b[1]:g}) m comes within "
                        f"the mover's radius {m.radius:g} m of an obstacle or wall; move the waypoints"
                    )


def _inside(bounds: tuple[float, float, float, float], p: tuple[float, float], radius: float) -> bool:
    """Whether the disc of `radius` at `p` lies inside `bounds` (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = bounds
    return x0 + radius <= p[0] <= x1 - radius and y0 + radius <= p[1] <= y1 - radius


def draw_movers(
    options: MoverOptions,
    rng: np.random.Generator,
    space: pymunk.Space,
    query: pymunk.ShapeFilter,
    size: tuple[float, float],
    start: Pose,
    robot_radius: float,
) -> tuple[Mover, ...]:
    """`mover_count` random bouncing movers for the layout of `space` (the module doc)."""
    low, high = options.mover_radius or RADIUS_RANGE
    slow, fast = options.mover_speed or SPEED_RANGE
    out = []
    for i in range(options.mover_count):
        radius, speed = float(rng.uniform(low, high)), float(rng.uniform(slow, fast))
        heading = float(rng.uniform(-math.pi, math.pi))
        for _ in range(PLACEMENT_TRIES if 2 * radius < min(size) else 0):
            p = (float(rng.uniform(radius, size[0] - radius)), float(rng.uniform(radius, size[1] - radius)))
            away = math.hypot(p[0] - start.x, p[1] - start.y) >= radius + robot_radius + BERTH
            if away and free(space, query, p, radius):
                out.append(Mover(radius, speed, p, heading))
                break
        else:
            raise WorldError(
                f"world.mover_count: mover {i + 1} of {options.mover_count} (radius {radius:.3g} m) found no free "
                f"place in {PLACEMENT_TRIES} tries; lower world.mover_count or world.mover_radius"
            )
    return tuple(out)


class Movers:
    """The movers of one layout in `space`: their kinematic bodies, where they are, and their
    step (the module doc). `query` is the filter of the static obstacles' queries, `robot`
    the robot's disc (its kinematic body is placed at the robot's pose for the movers' step)."""

    def __init__(
        self,
        space: pymunk.Space,
        movers: Sequence[Mover],
        period: float,
        query: pymunk.ShapeFilter,
        robot: pymunk.Circle,
    ) -> None:
        self.space, self.movers, self.period, self.query, self.robot = space, tuple(movers), period, query, robot
        self.radii = np.array([m.radius for m in self.movers])
        self.bodies = [pymunk.Body(body_type=pymunk.Body.KINEMATIC) for _ in self.movers]
        shapes = [pymunk.Circle(body, m.radius) for body, m in zip(self.bodies, self.movers, strict=True)]
        for shape in shapes:
            shape.filter = MOVER_FILTER
        space.add(*self.bodies, *shapes)
        self.reset()

    def reset(self) -> None:
        """Every mover back at its start, heading its first way."""
        self.x = np.array([m.start[0] for m in self.movers])
        self.y = np.array([m.start[1] for m in self.movers])
        self.heading = np.array([m.heading for m in self.movers])
        self.along = np.zeros(len(self.movers))
        self._place()

    def _place(self) -> None:
        for body, x, y in zip(self.bodies, self.x.tolist(), self.y.tolist(), strict=True):
            body.position = (x, y)
            self.space.reindex_shapes_for_body(body)

    def advance(self, robot: Pose) -> bool:
        """Move every mover one period, the robot's disc standing at `robot`; whether a
        bouncing mover ran into it."""
        self.robot.body.position = (robot.x, robot.y)
        self.robot.cache_bb()
        struck = False
        for i, m in enumerate(self.movers):
            if m.route is None:
                struck = self._bounce(i, m) or struck
            else:
                self._follow(i, m)
        self._place()
        return struck

    def _bounce(self, i: int, m: Mover) -> bool:
        x, y, heading = float(self.x[i]), float(self.y[i]), float(self.heading[i])
        left, struck = m.speed * self.period, False
        for _ in range(BOUNCES + 1):
            ux, uy = math.cos(heading), math.sin(heading)
            end = (x + left * ux, y + left * uy)
            hits = [
                hit
                for hit in (
                    self.space.segment_query_first((x, y), end, m.radius, self.query),
                    self.robot.segment_query((x, y), end, m.radius),
                )
                # a surface the mover moves away from (it touches it after a bounce) does not stop it
                if hit is not None and hit.normal.dot((ux, uy)) < 0
            ]
            if not hits:
                x, y = end
                break
            first = min(hits, key=lambda hit: hit.alpha)
            go = max(first.alpha * left - GAP, 0.0)
            x, y, left = x + go * ux, y + go * uy, left - go
            struck = struck or first.shape is self.robot
            heading = reflect(heading, first.normal.x, first.normal.y)
        self.x[i], self.y[i], self.heading[i] = x, y, heading
        return struck

    def _follow(self, i: int, m: Mover) -> None:
        assert m.route is not None
        along_route, xs, ys = m.route
        along = (float(self.along[i]) + m.speed * self.period) % along_route[-1]
        nx, ny = float(np.interp(along, along_route, xs)), float(np.interp(along, along_route, ys))
        if self.robot.segment_query((float(self.x[i]), float(self.y[i])), (nx, ny), m.radius) is None:
            self.along[i], self.x[i], self.y[i] = along, nx, ny
        # else the robot is in the way: the mover waits

    def blocked(self, x: float, y: float, nx: float, ny: float, radius: float) -> bool:
        """Whether a disc of `radius` swept from (x, y) to (nx, ny) meets a mover where it is."""
        return self.space.segment_query_first((x, y), (nx, ny), radius, MOVER_FILTER) is not None

    def cast(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """The distance along each absolute angle from (x, y) to the first mover, capped at `max_range`."""
        return cast_discs(x, y, angles, max_range, self.x, self.y, self.radii)
