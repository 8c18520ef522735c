"""Range sensors as rings of beams: what `sonar-16` and `lidar` share (docs/sensors.md).

A beam is one ray from the robot centre along its direction relative to the heading; its
exact reading is the distance from the rim to the first obstacle, clipped to [min_range,
max_range] (nothing is told below the minimum, nothing reported beyond the maximum). The
beams are grouped into left / front / right by their direction, each group reporting its
minimum: d_rob_obs_l, d_rob_obs_f, d_rob_obs_r of Sec. III-A. Front: |angle| <= front_deg;
left: front_deg < angle <= side_deg; right: the mirror image; beams further back are in no
group. The target's distance and signed bearing come from the world's pose and goal.

Noise is not the paper's, and is off by default (the readings are then exact):

- `angle_jitter_deg`: each beam's direction is off by a Gaussian error of that standard
  deviation, drawn anew at every reading;
- `range_noise`: a Gaussian error of that standard deviation (m) is added to each exact
  reading, which is clipped to the range again;
- `dropout`: the probability that a beam reads max_range (returns nothing), whatever is there.

Each is drawn from its own stream, spawned from the sensor's (its build context's `rng`), so
turning one on leaves the draws of the others as they were. A `resolution` > 0 (the lidar's)
then rounds each reading below max_range to a multiple of it, clipped to the range again
(a beam that saw nothing still reads max_range). The groups' minima are those of the final readings.

`waypoints = "sensed"` (not the paper's; off by default) makes the percept's target a
waypoint instead of the goal: the point `carrot` m (1 m) along the shortest path over the cells this
ring's beams have hit during the episode, unknown space free, from the robot's pose
(`opnav.plugins.costmap.SensedRoute`, the global plan `dwa`'s `route = "sensed"` follows),
the goal while no plan is found. A learning core then steers by the plan as by a goal: the
reactive policy becomes the local planner under a global one. The ring reads the robot's
pose from the world, as the route's odometry; such a ring has memory, so it has no batched
form (its robots run one by one).
`plan_beams` > 0 (with `sensed`): the plan's grid is marked from that many beams evenly
over 360 degrees to `plan_range` instead of the ring's own, a scanner the robot carries for
its map alone (as the lidar `dwa` plans from); the percept's readings stay the ring's.
`waypoints = "route"`: the point `carrot` m along the world's own shortest route (`oracle_route()`,
`opnav.plugins.costmap.OracleRoute`), where the map is known (training); it keeps only its
place along the route, so the ring keeps its batched form.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import itemgetter
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from opnav.core import compiled
from opnav.core.batched import BatchedRayCasting, BatchedSensor, BatchedWorld, Percepts, Poses
from opnav.core.errors import ConfigError
from opnav.core.interfaces import RayCasting, SensingModel, SensorContext, World
from opnav.core.specs import ComponentConfig
from opnav.core.types import Percept, Pose
from opnav.geometry.bearing import target_bearing
from opnav.geometry.raycast import Ring
from opnav.plugins.costmap import CARROT, MARGIN, REPLAN_STEPS, RESOLUTION, OracleRoute, SensedRoute


def sensed_points(
    ranges: Sequence[float], cos: np.ndarray, sin: np.ndarray, max_range: float, radius: float
) -> np.ndarray:
    """The sensed obstacle points in the robot frame (x ahead, y left), shape (n, 2): each
    beam that read less than `max_range`, at its reading from the rim of a robot of `radius`
    (`cos`, `sin`: of the beams' directions, in the order of the readings)."""
    rho = np.asarray(ranges, dtype=float)
    seen = rho < max_range
    reach = rho[seen] + radius
    return np.stack([reach * cos[seen], reach * sin[seen]], axis=1)


class RingConfig(ComponentConfig):
    """The options every ring of beams has: its range, its groups and its noise. A subclass
    gives the beams' directions (`beam_degrees`), the options that set them (`layout`), and
    its component's name (`sensor`) and word for a beam (`beam`), for messages."""

    sensor: ClassVar[str] = "ring"
    beam: ClassVar[str] = "beam"
    layout: ClassVar[str] = "the beams"

    min_range: float = Field(0.1, ge=0, description="shortest distance a beam reports, m")
    max_range: float = Field(5.0, gt=0, description="longest distance a beam reports, m")
    front_deg: float = Field(30.0, gt=0, description="front group: |angle| <= front_deg")
    side_deg: float = Field(
        135.0, gt=0, le=180, description="left group: front_deg < angle <= side_deg; right: mirrored"
    )
    range_noise: float = Field(
        0.0, ge=0, description="not the paper's: std of a Gaussian error added to each reading, m (0: exact)"
    )
    dropout: float = Field(
        0.0, ge=0, le=1, description="not the paper's: probability that a beam reads max_range whatever is there"
    )
    angle_jitter_deg: float = Field(
        0.0, ge=0, le=90, description="not the paper's: std of a Gaussian error of each beam's direction, degrees"
    )
    waypoints: Literal["goal", "sensed", "route"] = Field(
        "goal",
        description="not the paper's: the percept's target is the goal, or a point carrot m along the shortest path "
        "over what the beams have hit (sensed), or along the world's own shortest route (route: a known map's)",
    )
    plan_beams: int = Field(
        0,
        ge=0,
        le=3600,
        description="not the paper's: with waypoints = 'sensed', the plan's hits are those of this many beams over "
        "360 degrees to plan_range, a scanner for the map alone (0: the ring's own beams)",
    )
    plan_range: float = Field(4.0, gt=0, le=100, description="... their range, m (from the rim)")
    carrot: float = Field(
        CARROT, gt=0, le=100, description="not the paper's: with waypoints, the target lies this many m along the route"
    )

    def beam_degrees(self) -> tuple[float, ...]:
        """Each beam's direction in degrees, 0 = ahead, positive = left."""
        raise NotImplementedError

    @property
    def noisy(self) -> bool:
        return bool(self.range_noise or self.dropout or self.angle_jitter_deg)

    @model_validator(mode="after")
    def _check(self) -> RingConfig:
        if self.plan_beams and self.waypoints != "sensed":
            raise ValueError(
                f"plan_beams: {self.plan_beams} beams mark the sensed plan's grid, and waypoints is "
                f"'{self.waypoints}'; set waypoints = 'sensed', or plan_beams = 0"
            )
        if self.carrot != CARROT and self.waypoints == "goal":
            raise ValueError(
                f"carrot: {self.carrot} m along a route, and waypoints is 'goal' (no route); "
                "set waypoints = 'sensed' or 'route', or leave carrot out"
            )
        if self.min_range >= self.max_range:
            raise ValueError(f"min_range ({self.min_range}) must be below max_range ({self.max_range})")
        if self.front_deg >= self.side_deg:
            raise ValueError(f"front_deg ({self.front_deg}) must be below side_deg ({self.side_deg})")
        degrees = self.beam_degrees()
        for group, test in (("front", self._front), ("left", self._left), ("right", self._right)):
            if not any(test(a) for a in degrees):
                raise ValueError(
                    f"no {self.beam} falls in the {group} group; change {self.layout}, front_deg or side_deg"
                )
        return self

    def _front(self, a: float) -> bool:
        return abs(a) <= self.front_deg

    def _left(self, a: float) -> bool:
        return self.front_deg < a <= self.side_deg

    def _right(self, a: float) -> bool:
        return -self.side_deg <= a < -self.front_deg


class BeamNoise:
    """The noise of one sensor (the module doc), each kind from its own stream of `rng`."""

    def __init__(self, config: RingConfig, rng: np.random.Generator | None) -> None:
        if rng is None:
            raise ValueError("a noisy sensor draws from its own random stream: give it one (rng)")
        self.jitter_rng, self.range_rng, self.dropout_rng = rng.spawn(3)
        self.jitter = math.radians(config.angle_jitter_deg)
        self.sigma, self.dropout = config.range_noise, config.dropout

    def directions(self, angles: np.ndarray) -> np.ndarray:
        """The beams' directions of this reading (relative to the heading, radians)."""
        return angles + self.jitter_rng.normal(0.0, self.jitter, len(angles))

    def apply(self, exact: np.ndarray, lo: float, hi: float) -> np.ndarray:
        """Range noise, then dropouts, on one reading's exact ranges."""
        out = exact
        if self.sigma:
            out = np.clip(out + self.range_rng.normal(0.0, self.sigma, len(out)), lo, hi)
        if self.dropout:
            out = np.where(self.dropout_rng.random(len(out)) < self.dropout, hi, out)
        return out


class BeamRing(SensingModel):
    """A ring of beams (the module doc); `rng` is the stream its noise draws from (needed
    only when the config asks for noise), `resolution` the readings' quantum (0: exact)."""

    def __init__(self, config: RingConfig, rng: np.random.Generator | None = None, resolution: float = 0.0) -> None:
        self.config = config
        degs = config.beam_degrees()
        self.angles = np.radians(np.asarray(degs, dtype=float))
        self.min_range, self.max_range = config.min_range, config.max_range
        self.resolution = resolution
        self.noise = BeamNoise(config, rng) if config.noisy else None
        self.exact = self.noise is None and not resolution
        self.groups = tuple(
            tuple(i for i, a in enumerate(degs) if test(a)) for test in (config._left, config._front, config._right)
        )
        # itemgetter of a 1-tuple returns the item, not a tuple; a repeated index keeps it a tuple.
        self._pick = tuple(itemgetter(*g, g[0]) for g in self.groups)
        self._world: World | None = None
        self._obstacles: tuple | None = None
        self._ring: Ring | None = None
        self._route: SensedRoute | None = None  # `waypoints = "sensed"`: built at the first reading
        self._oracle = OracleRoute(config.carrot) if config.waypoints == "route" else None
        plan = np.linspace(-math.pi, math.pi, config.plan_beams, endpoint=False)
        self._plan = (plan, np.cos(plan), np.sin(plan))  # `plan_beams`' angles, cos and sin
        self._cos, self._sin = np.cos(self.angles), np.sin(self.angles)

    def begin_episode(self) -> None:
        for route in (self._route, self._oracle):
            if route is not None:
                route.begin_episode()

    def read(self, world: World) -> list[float]:
        """Each beam's exact reading at the current pose, metres from the rim, clipped."""
        pose = world.pose
        r = world.robot_radius
        lo, hi = self.min_range, self.max_range
        dist = world.cast_rays(pose.x, pose.y, pose.heading + self.angles, hi + r).tolist()
        return [lo if (v := d - r) < lo else (hi if v > hi else v) for d in dist]

    def _ring_of(self, world: World) -> Ring | None:
        """The world's compiled ring for these beams (the same numbers as `read` and the
        group minima), built once per world and layout (a generated world's layout changes
        each round, with its `obstacles`); None when the world has none."""
        if world is not self._world or world.obstacles is not self._obstacles:
            self._world, self._obstacles = world, world.obstacles
            self._ring = world.ring(self.angles, self.groups, world.robot_radius, self.min_range, self.max_range)
        return self._ring

    def sense(self, world: World) -> Percept:
        pose = world.pose
        if self.exact:
            ring = self._ring_of(world)
            if ring is None:
                ranges = self.read(world)
                left, front, right = (min(pick(ranges)) for pick in self._pick)
            else:
                ring.read(pose.x, pose.y, pose.heading)
                ranges = ring.ranges.tolist()
                left, front, right = ring.minima.tolist()
        else:
            ranges = self.finish(self._exact_now(world, pose)).tolist()
            left, front, right = (min(pick(ranges)) for pick in self._pick)
        gx, gy = world.goal
        d, bearing = math.hypot(gx - pose.x, gy - pose.y), target_bearing(gx, gy, pose.x, pose.y, pose.heading)
        if self.config.waypoints == "sensed":
            d, bearing = self._waypoint(world, pose, d, bearing, ranges)
        elif self._oracle is not None:
            d, bearing = self._oracle.target(world, pose, d, bearing)
        return Percept(left, front, right, d, bearing, tuple(ranges))

    def _waypoint(self, world: World, pose: Pose, d: float, b: float, ranges: Sequence[float]) -> tuple[float, float]:
        """The distance and bearing of the sensed route's waypoint (`waypoints = "sensed"`)."""
        r, c = world.robot_radius, self.config
        if self._route is None:
            self._route = SensedRoute(RESOLUTION, r + MARGIN, r, REPLAN_STEPS, c.carrot)
        if c.plan_beams:  # the map's own scanner, read where the ring reads
            angles, cos, sin = self._plan
            rim = world.cast_rays(pose.x, pose.y, pose.heading + angles, c.plan_range + r) - r
            points = sensed_points(rim, cos, sin, c.plan_range, r)
        else:
            points = sensed_points(ranges, self._cos, self._sin, self.max_range, r)
        return self._route.target(pose, d, b, points)

    def _exact_now(self, world: World, pose: Pose) -> np.ndarray:
        """The exact readings along this reading's directions (jittered, when they are)."""
        if self.noise is not None and self.noise.jitter:
            r, hi = world.robot_radius, self.max_range
            cast = world.cast_rays(pose.x, pose.y, pose.heading + self.noise.directions(self.angles), hi + r)
            return np.clip(cast - r, self.min_range, hi)
        ring = self._ring_of(world)
        if ring is None:
            return np.asarray(self.read(world))
        ring.read(pose.x, pose.y, pose.heading)
        return ring.ranges.copy()

    def finish(self, exact: np.ndarray) -> np.ndarray:
        """One reading's exact ranges with the noise, then the quantization, applied."""
        lo, hi = self.min_range, self.max_range
        out = exact if self.noise is None else self.noise.apply(exact, lo, hi)
        if self.resolution:
            quantized = np.clip(np.round(out / self.resolution) * self.resolution, lo, hi)
            out = np.where(out >= hi, hi, quantized)  # nothing seen stays nothing seen
        return out

    @classmethod
    def batched(cls, members: Sequence[BeamRing]) -> BatchedBeams | None:
        """The rings of many robots; None unless they share their class and options (and
        the class reads as this one does)."""
        if cls.sense is not BeamRing.sense or len({(type(m), m.config) for m in members}) != 1:
            return None
        if members[0].config.waypoints == "sensed":
            return None  # a ring with memory: its robots run one by one
        return BatchedBeams(members)

    @classmethod
    def unbatched(cls, members: Sequence[BeamRing]) -> str | None:
        """The waypoints' option, where a member has it."""
        return "sensor.waypoints = 'sensed'" if any(m.config.waypoints == "sensed" for m in members) else None


class BatchedBeams(BatchedSensor):
    """`BeamRing.sense` for many robots, in a world with batched ray casting: through the
    world's ring where it has one (one compiled call for every robot's beams, each robot in
    its own layout), else through `cast_rays_many` and numpy, in `BeamRing.read`'s order of
    operations. With noise, each robot's jitter, noise and dropouts are its member's draws,
    so every robot reads what its scalar member would."""

    def __init__(self, members: Sequence[BeamRing]) -> None:
        super().__init__(members)
        first = members[0]
        self.angles, self.lo, self.hi = first.angles, first.min_range, first.max_range
        self.groups = [list(g) for g in first.groups]
        self.exact, self.jitter = first.exact, first.noise is not None and first.noise.jitter
        self._world: BatchedWorld | None = None
        self._ring: Ring | None = None

    def _ring_of(self, world: BatchedRayCasting) -> Ring | None:
        if world is not self._world:
            self._world, self._ring = world, None
            radius = world.robot_radius
            if (radius == radius[0]).all():
                groups = tuple(tuple(g) for g in self.groups)
                self._ring = world.ring(self.angles, groups, float(radius[0]), self.lo, self.hi)
        return self._ring

    def sense(self, ids: np.ndarray, world: BatchedWorld, poses: Poses) -> Percepts:
        if not isinstance(world, BatchedRayCasting):
            name, kind = self.members[0].config.sensor, type(world).__name__
            raise TypeError(f"sensor {name} casts rays, and the batched world ({kind}) cannot")
        x, y, heading = poses.x, poses.y, poses.heading
        ring = None if self.jitter else self._ring_of(world)
        if ring is not None:
            ranges, minima = ring.read_many(ids, x, y, heading)
        else:
            ranges = self._cast(ids, world, poses)
        if self.exact and ring is not None:
            left, front, right = minima.T
        else:
            if not self.exact:
                rows = zip(ids.tolist(), ranges, strict=True)
                ranges = np.array([self.members[k].finish(row) for k, row in rows]).reshape(ranges.shape)
            left, front, right = (ranges[:, g].min(axis=1) for g in self.groups)
        distance, bearing = np.empty((2, len(x)))
        _kernels.loops()[0](ids, world.goal_x, world.goal_y, x, y, heading, distance, bearing)
        if self.members[0]._oracle is not None:  # `waypoints = "route"`: each robot's along its own world's route
            for i, k in enumerate(ids.tolist()):
                member, pose = self.members[k], Pose(float(x[i]), float(y[i]), float(heading[i]))
                distance[i], bearing[i] = member._oracle.target(world.members[k], pose, distance[i], bearing[i])
        return Percepts(left, front, right, distance, bearing, ranges)

    def _cast(self, ids: np.ndarray, world: BatchedRayCasting, poses: Poses) -> np.ndarray:
        """Every robot's exact readings through `cast_rays_many`, along its member's
        directions of this reading when they are jittered."""
        r = world.robot_radius[ids]
        lo, hi = self.lo, self.hi
        if self.jitter:
            directions = np.array([self.members[k].noise.directions(self.angles) for k in ids.tolist()])
            directions = directions.reshape(len(ids), len(self.angles))
        else:
            directions = np.broadcast_to(self.angles, (len(ids), len(self.angles)))
        # Casting to hi + the largest radius gives the same readings: a ray longer than
        # hi + r is clipped to hi either way.
        cast = world.cast_rays_many(
            ids, poses.x, poses.y, poses.heading[:, None] + directions, hi + float(world.robot_radius.max())
        )
        d = cast - r[:, None]
        return np.where(d < lo, lo, np.where(d > hi, hi, d))


def check_casts_rays(name: str, context: SensorContext) -> None:
    """ConfigError unless the world can cast the rays of sensor `name`."""
    if not isinstance(context.world, RayCasting):
        world = type(context.world).__name__
        raise ConfigError(
            f"sensor {name} casts rays, and the world ({world}) cannot: choose a world that implements RayCasting"
        )


def check_ring(name: str, config: RingConfig, context: SensorContext) -> None:
    """ConfigError unless the world can give ring `name` what it reads: its rays, and for
    `waypoints = "route"` its own shortest route (`oracle_route`)."""
    check_casts_rays(name, context)
    if config.waypoints == "route" and not callable(getattr(context.world, "oracle_route", None)):
        raise ConfigError(
            f"sensor.waypoints: 'route' follows the world's shortest route, and the world "
            f"({type(context.world).__name__}) has none (no oracle_route); use 'goal' or 'sensed'"
        )


def _bearing_loop(ids, gx, gy, x, y, heading, distance, bearing):
    # BeamRing.sense's distance to the goal (math.hypot, compiled as CPython's: `compiled.hypot`)
    # and its bearing, robot by robot.
    for k in range(x.shape[0]):
        distance[k] = compiled.hypot(gx[ids[k]] - x[k], gy[ids[k]] - y[k])
        bearing[k] = target_bearing(gx[ids[k]], gy[ids[k]], x[k], y[k], heading[k])


#: (_bearing_loop,), compiled or as Python.
_kernels = compiled.Kernels(globals(), ["_bearing_loop"], formulas=[target_bearing])
