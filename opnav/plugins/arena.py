"""World `arena`: a pymunk space of static polygon obstacles inside four walls, and a disc robot.

The robot is a kinematic pymunk circle. An action turns it by `turns_deg[a]` (positive =
left, counter-clockwise) and moves it `step_length` forward (Sec. III-B). The move is swept
as a disc through the space; if it would touch an obstacle the robot stays where it was,
with its new heading, and the step reports a collision (Step 7 keeps Q and goes on).
With `drive = "diff"` the robot is a differential drive instead (`opnav.plugins.drive`):
an action is a (v, omega) command held for one period, `command(v, omega)` any command; the
move from the old to the new position is swept and refused alike, and a refused move also
stops the robot (v = 0). With `dynamics = "pymunk"` as well, the robot is a dynamic body
driven toward the command (`opnav.plugins.dynamics`): a contact during the period is a
collision, and the pose is the body's after it. Moving obstacles (`movers`, `mover_count`:
`opnav.plugins.movers`) move first in every step; the robot's move is then refused where it
meets one as where it meets a static obstacle, and the sensors' rays see them.

Worlds are polygon files, TOML or JSON with the same keys: a shipped name (`paper`, `open`,
...) or a path; occupancy maps (ROS, MovingAI) load through `opnav.maps`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pymunk
import pymunk.autogeometry
from pydantic import Field

from opnav.core import compiled
from opnav.core.batched import BatchedRayCasting, BatchedWorld, Moves, Poses
from opnav.core.errors import ConfigError, WorldError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ROUND_BUDGET, BuildContext, Commanded, RayCasting, World
from opnav.core.specs import WorldSpec
from opnav.core.types import Polygon, Pose, StepResult
from opnav.geometry import clearance
from opnav.geometry.clearance import clearance_of
from opnav.geometry.paths.result import PathResult
from opnav.geometry.polygons import distance_to_polygon
from opnav.geometry.raycast import Layouts, RayCaster, Ring, Segments
from opnav.maps.load import load_scenario, oracle_path
from opnav.maps.scenario import Scenario
from opnav.plugins.drive import Drive, DriveConfig, drive_problem, unicycle
from opnav.plugins.dynamics import OBSTACLES, ROBOT, Dynamics, DynamicsConfig
from opnav.plugins.movers import (
    Mover,
    MoverConfig,
    MoverOptions,
    Movers,
    check_movers,
    draw_movers,
    given_movers,
    mover_problem,
)

_OBSTACLE = pymunk.ShapeFilter(categories=OBSTACLES, mask=OBSTACLES)
#: The obstacles' own filter: `_OBSTACLE`'s queries hit them, and a dynamic robot collides with them.
_OBSTACLE_SHAPE = pymunk.ShapeFilter(categories=OBSTACLES, mask=OBSTACLES | ROBOT)

#: Batched moves whose swept disc passes more than CLEARANCE (m) clear of touching an
#: obstacle, or overlaps one by more than that, are decided by geometry; pymunk decides the
#: rest. The two tests can disagree only where rounding decides (~1e-15 m on arenas of metres).
CLEARANCE = 1e-7
#: Up to this many obstacle segments the clearance decides moves; on bigger maps its test of
#: every segment costs more than pymunk's query, which has a spatial index (docs/performance.md).
CLEARANCE_MAX_SEGMENTS = 1000


#: How many layouts' oracle routes `Arena.oracle_route` keeps (`_OPTIMA`, oldest first).
OPTIMA_KEPT = 8
_OPTIMA: dict[tuple, PathResult] = {}


def move(x: float, y: float, heading: float, turn: float, step: float) -> tuple[float, float, float]:
    """Sec. III-B's move: turn, then `step` forward; the new (x, y, heading), the heading in
    [-pi, pi] (before any collision test)."""
    heading = math.remainder(heading + turn, math.tau)
    return x + step * math.cos(heading), y + step * math.sin(heading), heading


def _is_path(value: str) -> bool:
    """A path-like option value (a shipped scenario name is not)."""
    return Path(value).suffix != "" or "/" in value


def _not_a_file(value: str) -> bool:
    """A path-like option value that names no file."""
    return _is_path(value) and not Path(value).is_file()


class RobotConfig(DriveConfig, MoverOptions):
    """The robot and its moves, and the random moving obstacles it meets: the options of every
    arena, whatever its layout."""

    robot_radius: float = Field(0.25, gt=0, description="robot disc radius in m (paper figures: ~0.5 m across)")
    step_length: float = Field(0.1, gt=0, description="distance moved per action in m (Sec. III-B)")
    turns_deg: tuple[float, ...] = Field(
        (30.0, 10.0, 0.0, -10.0, -30.0),
        min_length=1,
        description="turn of each action in degrees, positive = left (Sec. III-B: a1..a5)",
    )
    goal_radius: float = Field(0.3, gt=0, description="the goal is reached when the robot centre is this close (m)")
    max_steps: int = Field(
        ROUND_BUDGET, ge=1, le=100_000_000, description="round budget in steps (see docs/paper-mapping.md)"
    )


class ArenaConfig(RobotConfig):
    scenario: str = Field(
        "paper",
        min_length=1,  # "" would read as the current folder
        description=(
            "shipped scenario name, path to a polygon TOML file, or a map: ROS .yaml/.yml or MovingAI .map "
            "(docs/interop.md)"
        ),
    )
    start: tuple[float, float] | None = Field(
        None, description="override the scenario's start (m; for maps, arena frame: lower-left corner at 0, 0)"
    )
    goal: tuple[float, float] | None = Field(
        None, description="override the scenario's goal (m; for maps, arena frame)"
    )
    start_heading_deg: float | None = Field(None, description="override the scenario's start heading (degrees)")
    map_resolution: float | None = Field(
        None,
        gt=0,
        description=(
            "metres per cell of a MovingAI .map world (default 1.0, so one-cell doors fit the robot); ROS "
            "maps give theirs"
        ),
    )
    scen: str | None = Field(
        None, description="MovingAI .scen file: its task scen_index gives the start and goal cells of a map world"
    )
    scen_index: int = Field(0, ge=0, description="task of `scen`, 0 = its first task line")
    movers: tuple[MoverConfig, ...] = Field(
        (), description="moving obstacles, each a disc that bounces or follows waypoints (docs/worlds.md)"
    )


class Arena(World, RayCasting, Commanded):
    """A pymunk arena built from a `Scenario`."""

    def __init__(
        self,
        scenario: Scenario,
        config: RobotConfig,
        source: str | None = None,
        rng: np.random.Generator | None = None,
        movers: Sequence[MoverConfig] = (),
    ) -> None:
        """`rng` is the stream the random movers (`mover_count`) are drawn from, `movers` the
        given ones (`ArenaConfig.movers`)."""
        self.source = source
        """The world file this arena was read from (None for a shipped or generated scenario), for messages."""
        problem = drive_problem(config, config.step_length, config.turns_deg) or mover_problem(
            config, movers, config.dynamics == "pymunk"
        )
        if problem:
            raise ConfigError(f"world.{problem}")
        if config.mover_count and rng is None:
            raise ValueError("arena: random movers are drawn from the world's own stream: give it one (rng)")
        self._mover_options, self._given_movers = config, given_movers(movers)
        self._mover_rng = rng if config.mover_count else None
        self.movers: Movers | None = None
        """The moving obstacles of the layout (`opnav.plugins.movers`), None where there are none."""
        self.period = config.period
        self.drive = Drive(config, config.step_length, config.turns_deg) if config.drive == "diff" else None
        """The differential drive (its limits and velocities), None for the paper's moves."""
        if self.drive is None:
            self.actions = tuple(math.radians(t) for t in config.turns_deg)
            self.step_length = config.step_length
        else:  # each action's turn over one period, the most one period moves
            self.actions = tuple(w * self.period for _, w in self.drive.commands)
            self.step_length = self.drive.max_speed * self.period
        self.robot_radius = config.robot_radius
        self.goal_radius = config.goal_radius
        self.max_steps = config.max_steps
        self.dynamic = config.dynamics == "pymunk"
        self._dynamics_config: DynamicsConfig | None = config if self.dynamic else None
        self.dynamics: Dynamics | None = None
        """The differential drive's dynamic body (`world.dynamics = "pymunk"`), None for its kinematics."""
        self.lay_out(scenario)

    def lay_out(self, scenario: Scenario, movers: tuple[Mover, ...] | None = None) -> None:
        """Make `scenario` the arena's layout: its bounds, obstacles, start, goal, pymunk space,
        ray caster and moving obstacles (`movers`; None: the given ones and `mover_count` new
        random ones). The robot needs a `reset()` after it; sensors read the new layout
        through `cast_rays`."""
        self.scenario = scenario
        w, h = scenario.size
        self.bounds = (0.0, 0.0, w, h)
        self.obstacles = scenario.obstacles
        self.start = Pose(float(scenario.start[0]), float(scenario.start[1]), scenario.start_heading)
        self.goal = (float(scenario.goal[0]), float(scenario.goal[1]))
        self._check_free("start", (self.start.x, self.start.y))
        self._check_free("goal", self.goal)
        self.space = pymunk.Space()
        self._build_space()
        if self.drive is not None and self._dynamics_config is not None:
            self.dynamics = Dynamics(
                self.space, self._dynamics_config, self.robot_radius, self.period, self.drive.changes()
            )
        self._query = self.space.segment_query_first
        self.caster = RayCaster(Segments.from_space(self.space, _OBSTACLE))
        self._pose: Pose | None = None
        if movers is None:
            check_movers(self._given_movers, self.space, _OBSTACLE, self.bounds, self.start, self.robot_radius)
            movers = self._given_movers
            if self._mover_rng is not None:  # None only without random movers (`__init__`)
                options, space, start = self._mover_options, self.space, self.start
                movers += draw_movers(
                    options, self._mover_rng, space, _OBSTACLE, scenario.size, start, self.robot_radius
                )
        self.movers = Movers(self.space, movers, self.period, _OBSTACLE, self.robot) if movers else None

    @classmethod
    def from_config(cls, config: ArenaConfig, rng: np.random.Generator | None = None) -> Arena:
        """The arena of `config.scenario`, a shipped name or a world file (`opnav.maps.load`),
        its random movers drawn from `rng`.

        A world or .scen file that is not there (or is a directory) is named with its option,
        `world.scenario: world file X: not found`, so that the line can name the config file
        that set it."""
        try:
            scenario = load_scenario(
                config.scenario,
                map_resolution=config.map_resolution,
                scen=config.scen,
                scen_index=config.scen_index,
                start=config.start,
                goal=config.goal,
            )
        except WorldError as exc:
            message = str(exc)
            for key, value in (("scenario", config.scenario), ("scen", config.scen)):
                named = value is not None and str(value) in message
                if named and not message.startswith("world.") and _not_a_file(value):
                    raise WorldError(f"world.{key}: {message}") from None
            raise
        heading = config.start_heading_deg
        scenario = replace(
            scenario,
            start=config.start or scenario.start,
            goal=config.goal or scenario.goal,
            start_heading=scenario.start_heading if heading is None else math.radians(heading),
        )
        try:
            return cls(scenario, config, config.scenario if _is_path(config.scenario) else None, rng, config.movers)
        except WorldError as exc:  # start or goal outside or inside an obstacle: which file
            if _is_path(config.scenario) and config.scenario not in str(exc):
                raise WorldError(f"{exc} (world file {config.scenario})") from None
            raise

    def _check_free(self, what: str, p: tuple[float, float]) -> None:
        x0, y0, x1, y1 = self.bounds
        r = self.robot_radius
        if not (x0 + r <= p[0] <= x1 - r and y0 + r <= p[1] <= y1 - r):
            raise WorldError(
                f"world: {what} ({p[0]:g}, {p[1]:g}) m is outside the arena (or within one robot radius of its wall)"
            )
        for i, poly in enumerate(self.obstacles):
            if distance_to_polygon(p, poly) < r:
                raise WorldError(
                    f"world: {what} ({p[0]:g}, {p[1]:g}) m is inside obstacle {i} (for a robot of radius {r:g} m)"
                )

    def _build_space(self) -> None:
        static = self.space.static_body
        x0, y0, x1, y1 = self.bounds
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        shapes: list[pymunk.Shape] = [pymunk.Segment(static, corners[i], corners[(i + 1) % 4], 0.0) for i in range(4)]
        for poly in self.obstacles:
            pieces = (
                [list(poly)] if _is_convex(poly) else pymunk.autogeometry.convex_decomposition([*poly, poly[0]], 1e-9)
            )
            shapes.extend(pymunk.Poly(static, piece) for piece in pieces)
        for s in shapes:
            s.filter = _OBSTACLE_SHAPE
        self._body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.robot = pymunk.Circle(self._body, self.robot_radius)
        self.robot.filter = pymunk.ShapeFilter(categories=ROBOT, mask=0)
        self.space.add(*shapes, self._body, self.robot)

    @property
    def body(self) -> pymunk.Body:
        """The robot's kinematic body, placed at the current pose when asked for (the moves
        are decided by swept-disc queries, which do not read it, so a step does not move it)."""
        if self._pose is not None:
            self._body.position = (self._pose.x, self._pose.y)
        return self._body

    @property
    def pose(self) -> Pose:
        if self._pose is None:
            raise RuntimeError("arena: step() or pose before reset()")
        return self._pose

    def reset(self) -> Pose:
        self._pose = self.start
        if self.drive is not None:
            self.drive.stop()
        if self.dynamics is not None:
            self.dynamics.place(self._pose)
        if self.movers is not None:
            self.movers.reset()
        return self._pose

    def step(self, action: int) -> StepResult:
        pose = self.pose
        x, y, heading = pose
        if not 0 <= action < self.n_actions:
            raise ValueError(f"arena: action {action} out of range 0..{self.n_actions - 1}")
        if self.drive is not None:
            return self.command(*self.drive.commands[action])
        step = self.step_length
        nx, ny, heading = move(x, y, heading, self.actions[action], step)
        if self.movers_struck(pose) or self.blocked(x, y, nx, ny):
            self._pose = pose = Pose(x, y, heading)
            return StepResult(pose, True, False, 0.0)
        self._pose = pose = Pose(nx, ny, heading)
        gx, gy = self.goal
        return StepResult(pose, False, math.hypot(gx - nx, gy - ny) <= self.goal_radius, step)

    @property
    def continuous(self) -> bool:
        return self.drive is not None and self.drive.continuous

    def _drive(self, call: str) -> Drive:
        if self.drive is None:
            raise ValueError(f"arena: {call}() needs world.drive = 'diff'")
        return self.drive

    def command_limits(self) -> tuple[float, float]:
        drive = self._drive("command_limits")
        return drive.max_speed, drive.max_turn

    def nearest_action(self, v: float, omega: float) -> int:
        return self._drive("nearest_action").nearest(v, omega)

    def command(self, v: float, omega: float) -> StepResult:
        """The differential drive's move under the command (v m/s, omega rad/s): the velocities
        it reaches in one period (`Drive.reached`), held for the period (`unicycle`); a
        blocked move stays where it was, with its new heading, and stops (v = 0). With pymunk
        dynamics the reached velocities drive the body instead (`pushed`)."""
        drive, pose = self._drive("command"), self.pose
        v, omega = drive.reached(v, omega)
        if self.dynamics is not None:
            return self.pushed(drive, self.dynamics, pose, v, omega)
        nx, ny, heading = unicycle(pose.x, pose.y, pose.heading, v, omega, drive.period)
        drive.v, drive.omega = v, omega
        if self.movers_struck(pose) or self.blocked(pose.x, pose.y, nx, ny):
            drive.v = 0.0
            self._pose = Pose(pose.x, pose.y, heading)
            return StepResult(self._pose, True, False, 0.0)
        self._pose = Pose(nx, ny, heading)
        # moved: the chord, the displacement (as every world reports it), not the arc's length.
        return StepResult(self._pose, False, self.at_goal(nx, ny), math.hypot(nx - pose.x, ny - pose.y))

    def pushed(self, drive: Drive, dynamics: Dynamics, pose: Pose, v: float, omega: float) -> StepResult:
        """The dynamic body driven toward (v, omega) for one period (`Dynamics.advance`): its
        pose, a collision where it touched an obstacle (then no goal), the displacement moved;
        the drive's velocities become the body's, within the limits (`Drive.within`)."""
        self._pose, touched, speed, turn = dynamics.advance(v, omega)
        drive.v, drive.omega = drive.within(speed, turn)
        x, y = self._pose.x, self._pose.y
        return StepResult(self._pose, touched, not touched and self.at_goal(x, y), math.hypot(x - pose.x, y - pose.y))

    def at_goal(self, x: float, y: float) -> bool:
        """Whether the robot's centre at (x, y) is within `goal_radius` of the goal (`step`'s test)."""
        gx, gy = self.goal
        return math.hypot(gx - x, gy - y) <= self.goal_radius

    @property
    def moving_obstacles(self) -> int:
        return 0 if self.movers is None else len(self.movers.movers)

    def movers_struck(self, robot: Pose) -> bool:
        """Move the movers one period, the robot standing at `robot` (the first part of a
        step); whether one ran into the robot. False where there are none."""
        return self.movers is not None and self.movers.advance(robot)

    def blocked(self, x: float, y: float, nx: float, ny: float) -> bool:
        """Whether the robot's disc, swept from (x, y) to (nx, ny), touches an obstacle: the
        space's pymunk query, asked only where the swept disc's clearance
        (`opnav.geometry.clearance`, compiled) does not decide it by more than `CLEARANCE`;
        or a mover where it stands (`Movers.blocked`)."""
        if self.movers is not None and self.movers.blocked(x, y, nx, ny, self.robot_radius):
            return True
        segments = self.caster.s
        clear = None
        if len(segments) <= CLEARANCE_MAX_SEGMENTS:
            clear = clearance.clearance(segments, x, y, nx, ny, self.robot_radius, CLEARANCE)
        if clear:
            return clear < 0
        return self._query((x, y), (nx, ny), self.robot_radius, _OBSTACLE) is not None

    @classmethod
    def batched(cls, members: Sequence[Arena]) -> BatchedArena | MemberArenas | None:
        """One arena for many robots; None unless every member is this class with the
        same geometry (the members of one configuration are: an arena draws nothing). With a
        differential drive, movers or dynamics, each member steps itself (`MemberArenas`)."""
        if cls is not Arena:
            return None
        if not paper_moves_only(members):
            return MemberArenas(members)
        geometries = {(m.obstacles, m.bounds, m.start, m.goal, *m.robot_options()) for m in members}
        return BatchedArena(members) if len(geometries) == 1 else None

    def robot_options(self) -> tuple:
        """The robot and its moves (`RobotConfig`), which the members of a batched form share;
        a batched form has the paper's moves only (`drive` None)."""
        return (self.actions, self.step_length, self.robot_radius, self.goal_radius, self.max_steps, self.period)

    def optimal_length(self) -> float:
        """The length of `oracle_route()`."""
        return self.oracle_route().length

    def oracle_route(self) -> PathResult:
        """Shortest collision-free path of the robot disc from the start to the goal point
        (`opnav.maps.load.oracle_path`: exact among polygons, on the inflated grid of a map),
        remembered for the last `OPTIMA_KEPT` layouts asked for (by value: the seeds of one
        world, which lockstep asks one by one, search once); a layout solved when it was drawn
        (`Scenario.solved`) is not searched again."""
        scenario, grid = self.scenario, self.scenario.grid
        if scenario.solved is not None and scenario.solved[0] == self.robot_radius:
            return scenario.solved[1]
        key = (
            replace(scenario, grid=None),
            None if grid is None else (grid.occupied.tobytes(), grid.occupied.shape, grid.resolution, grid.origin),
            self.robot_radius,
        )
        if key not in _OPTIMA:
            if len(_OPTIMA) >= OPTIMA_KEPT:
                del _OPTIMA[next(iter(_OPTIMA))]
            _OPTIMA[key] = oracle_path(scenario, self.robot_radius)
        return _OPTIMA[key]

    def cast_rays(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Exact casts against the space's static segments (`opnav.geometry.raycast`), and the
        nearer of each and its cast against the movers (`opnav.geometry.discs`)."""
        static = self.caster.cast(x, y, angles, max_range)
        return static if self.movers is None else np.minimum(static, self.movers.cast(x, y, angles, max_range))

    def ring(
        self, angles: np.ndarray, groups: tuple[tuple[int, ...], ...], radius: float, lo: float, hi: float
    ) -> Ring | None:
        """The caster's compiled sonar ring (`opnav.geometry.raycast.Ring`), None without numba
        or with movers (which the ring does not see: the sensors then read `cast_rays`)."""
        return None if self.movers is not None else self.caster.ring(angles, groups, radius, lo, hi)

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


def _step_loop(
    ids, which, x, y, heading, actions, turns, step, gx, gy, goal_radius, radius, band, seg, at, out, collided, reached
):
    # Arena.step for each robot k of ids, in its layout which[ids[k]] (its segments the
    # columns at[l, 0]:at[l + 1, 0] of seg, a `Layouts`' packing) and with its goal: its pose
    # arithmetic, the swept disc's clearance (opnav.geometry.clearance, up to
    # CLEARANCE_MAX_SEGMENTS segments) and, where it moves, the goal test.
    # out[:, k] = (x, y, heading, moved); collided[k] and reached[k] are 0 or 1, or 2 where
    # this loop leaves them to Arena.step's own tests: a move the clearance does not decide
    # to pymunk, a goal distance within 1e-12 (relative) of the rim to math.hypot, CPython's
    # own algorithm (this sqrt and it differ by <= 2 ulp). Returns how many robots have a 2.
    margin = 1e-12 * max(1.0, goal_radius)
    unsure_n = 0
    for k in range(x.shape[0]):
        r = ids[k]
        s0, s1 = at[which[r], 0], at[which[r] + 1, 0]
        mx, my, h = move(x[k], y[k], heading[k], turns[actions[k]], step)
        c = (
            clearance_of(x[k], y[k], mx, my, radius, band, seg[0, s0:s1], seg[1, s0:s1], seg[2, s0:s1], seg[3, s0:s1])
            if s1 - s0 <= CLEARANCE_MAX_SEGMENTS
            else 0
        )
        out[2, k] = h
        reached[k] = 0
        if c < 0:
            out[0, k], out[1, k], out[3, k] = x[k], y[k], 0.0
            collided[k] = 1
            continue
        out[0, k], out[1, k], out[3, k] = mx, my, step
        collided[k] = 2 if c == 0 else 0
        ex, ey = gx[r] - mx, gy[r] - my
        d = math.sqrt(ex * ex + ey * ey)
        if d < goal_radius - margin:
            reached[k] = 1
        elif d <= goal_radius + margin:
            reached[k] = 2
        if collided[k] == 2 or reached[k] == 2:
            unsure_n += 1
    return unsure_n


#: (_step_loop,) compiled, or None without numba.
_kernels = compiled.Kernels(globals(), ["_step_loop"], formulas=[*clearance.FORMULAS, move])


class BatchedArena(BatchedWorld, BatchedRayCasting):
    """`Arena.step` and `Arena.cast_rays` for many robots, each in its member's layout (Sec. III-B).

    The members' layouts are one table (`Layouts`: each distinct layout's segments and cell
    grid, and `which`, each robot's entry): the paper's arena has one layout for every
    robot, a generated world one per robot, packed again by `reset` when a member's layout
    changed (its `begin_round` or `begin_deployment`). The members share the robot
    (`Arena.robot_options`).

    A collision is the arena's own decision: the swept disc's distance to the obstacle
    segments (`opnav.geometry.clearance`) decides the moves that clear every obstacle, or
    overlap one, by more than `CLEARANCE`, far above rounding, and the member's pymunk query
    decides the few in between (and every move without numba). The pose is `move`'s, as in
    `Arena.step`.
    """

    def __init__(self, members: Sequence[Arena]) -> None:
        super().__init__(members)
        first = members[0]
        self.turns = np.asarray(first.actions)
        self.which = np.zeros(len(members), dtype=np.int64)
        """Each robot's layout in `layouts`."""
        self.layouts = Layouts([first.caster])
        self._laid: list[Scenario | None] = [None] * len(members)
        self._lay_out()

    def _lay_out(self) -> None:
        """Pack the members' current layouts, one entry per distinct geometry, and their goals."""
        entry: dict[tuple, int] = {}
        casters = []
        for k, m in enumerate(self.members):
            key = (m.obstacles, m.bounds)
            if key not in entry:
                entry[key] = len(casters)
                casters.append(m.caster)
            self.which[k] = entry[key]
            self._laid[k] = m.scenario
            self.goal_x[k], self.goal_y[k] = m.goal
        self.layouts.pack(casters)

    def reset(self, ids: np.ndarray) -> Poses:
        members = self.members
        if any(members[k].scenario is not self._laid[k] for k in ids.tolist()):
            self._lay_out()
        starts = np.array([members[k].start for k in ids.tolist()], dtype=float).reshape(-1, 3)
        return Poses(*starts.T.copy())

    def step(self, ids: np.ndarray, poses: Poses, actions: np.ndarray) -> Moves:
        a = self.members[0]
        x, y, n = poses.x, poses.y, len(ids)
        # out: rows x, y, heading, moved; collided and reached: 0 no, 1 yes, 2 unsure.
        out, collided, reached = np.empty((4, n)), np.empty(n, np.int8), np.empty(n, np.int8)
        kernels = _kernels()
        if kernels is None:
            turns = self.turns[actions].tolist()
            for k, pose in enumerate(zip(x.tolist(), y.tolist(), poses.heading.tolist(), turns, strict=True)):
                out[0, k], out[1, k], out[2, k] = move(*pose, a.step_length)
            out[3] = a.step_length
            collided[:], reached[:] = 2, 2  # pymunk and math.hypot decide every move
            unsure = n
        else:
            seg, at = self.layouts.args[0], self.layouts.at
            options = (a.step_length, self.goal_x, self.goal_y, a.goal_radius, a.robot_radius, CLEARANCE, seg, at)
            unsure = kernels[0](
                ids, self.which, x, y, poses.heading, actions, self.turns, *options, out, collided, reached
            )
        if unsure:
            self._decide(ids, x, y, out, collided, reached)
        return Moves(out[0], out[1], out[2], collided.view(bool), reached.view(bool), out[3])

    def _decide(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, out: np.ndarray, collided: np.ndarray, reached: np.ndarray
    ) -> None:
        """The moves `_step_loop` left unsure: the member's own pymunk query and goal test (`Arena.step`'s)."""
        for k in np.flatnonzero((collided == 2) | (reached == 2)).tolist():
            a = self.members[int(ids[k])]
            if collided[k] == 2:
                nx, ny = float(out[0, k]), float(out[1, k])
                collided[k] = a._query((float(x[k]), float(y[k])), (nx, ny), a.robot_radius, _OBSTACLE) is not None
                if collided[k]:
                    out[0, k], out[1, k], out[3, k], reached[k] = x[k], y[k], 0.0, 0
                    continue
            if reached[k] == 2:
                gx, gy = a.goal
                reached[k] = math.hypot(gx - float(out[0, k]), gy - float(out[1, k])) <= a.goal_radius

    def cast_rays_many(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, angles: np.ndarray, max_range: float
    ) -> np.ndarray:
        casters = self.layouts.casters
        if len(casters) == 1:
            return casters[0].cast_many(x, y, angles, max_range)
        rows = zip(ids.tolist(), x.tolist(), y.tolist(), angles, strict=True)
        return np.array([casters[self.which[k]].cast(a, b, rays, max_range) for k, a, b, rays in rows])

    def ring(
        self, angles: np.ndarray, groups: tuple[tuple[int, ...], ...], radius: float, lo: float, hi: float
    ) -> Ring | None:
        """One `Ring` for every robot, reading each robot's pose in its layout; None without numba."""
        if not self.layouts.casters[0].compiled:
            return None
        return Ring(self.layouts, angles, groups, radius, lo, hi, self.which)


class MemberArenas(BatchedWorld, BatchedRayCasting):
    """`Arena.step` and `Arena.cast_rays` for many robots, each robot through its own member:
    the batched form of arenas whose moves keep state `BatchedArena` does not model (a
    differential drive's velocities, moving obstacles, a pymunk body). Each member keeps its
    robot's pose, as one robot's arena does, so the numbers are the members' own; what the
    form gives is lockstep for the other slots (one learner fed by many robots, seeds in
    lockstep), not a faster world step."""

    def reset(self, ids: np.ndarray) -> Poses:
        starts = []
        for k in ids.tolist():
            member = self.members[k]
            starts.append(member.reset())
            self.goal_x[k], self.goal_y[k] = member.goal  # a generated world's round moves it
        return Poses(*np.array(starts, dtype=float).reshape(-1, 3).T.copy())

    def step(self, ids: np.ndarray, poses: Poses, actions: np.ndarray) -> Moves:
        n = len(ids)
        out, collided, reached = np.empty((4, n)), np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        for k, (robot, action) in enumerate(zip(ids.tolist(), actions.tolist(), strict=True)):
            result = self.members[robot].step(action)
            out[0, k], out[1, k], out[2, k] = result.pose
            out[3, k], collided[k], reached[k] = result.moved, result.collided, result.reached
        return Moves(out[0], out[1], out[2], collided, reached, out[3])

    def cast_rays_many(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, angles: np.ndarray, max_range: float
    ) -> np.ndarray:
        rows = zip(ids.tolist(), x.tolist(), y.tolist(), angles, strict=True)
        return np.array([self.members[k].cast_rays(a, b, rays, max_range) for k, a, b, rays in rows])


def paper_moves_only(members: Sequence[Arena]) -> bool:
    """Whether every member moves the paper's way (`drive` None) among static obstacles only
    (no movers, no dynamics): what `BatchedArena` runs (the others run as `MemberArenas`)."""
    return all(m.drive is None and m.movers is None and m.dynamics is None for m in members)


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
    return Arena.from_config(config, context.rng)


@hookimpl
def opnav_register_worlds():
    return [
        WorldSpec(
            name="arena",
            factory=build_arena,
            config=ArenaConfig,
            summary="pymunk arena of static polygon obstacles (moving discs optional), disc robot, paper turn set",
        )
    ]
