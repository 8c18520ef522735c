"""Small, fast, deterministic stand-ins for the slots of Fig. 2, for conformance checks and tests.

None of them draws random numbers, so any stream a check sees move was moved by the component
under test. They are ordinary components, registered by this module's hooks, but this module
is not one of opnav's built-in plugins: register it yourself when a test wants them in a
registry (``opnav.testing.registry_with(opnav.testing.fakes)``).

- world `fake-room`: an empty walled rectangle, analytic ray casting, no pymunk. With its
  defaults it is the kit's "tiny world": the goal is 2 m away but not ahead of the robot, so
  a controller that turns towards it reaches it in about 20 steps while a random walk rarely
  does within the 100-step budget.
- `OmniRoom` (a class, not registered): the room as a continuous world (`Commanded`), for
  tests of a third party's continuous world: any (v, omega) up to 1 m/s and 3 rad/s, each
  turned then moved for 0.1 s.
- sensor `fake-rays`: three rays (left, front, right) from the robot's rim.
- state editor `fake-sectors`: the target bearing in equal sectors x whether the front is blocked.
- evaluator `fake-progress`: progress towards the target per step length, -1 on a collision.
- tendency `fake-none`: records nothing, deletes nothing.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from opnav.plugin import (
    BuildContext,
    Commanded,
    ComponentConfig,
    Evaluator,
    EvaluatorSpec,
    NoOptions,
    Percept,
    PerceptContext,
    Policy,
    Pose,
    RayCasting,
    SensingModel,
    SensorContext,
    SensorSpec,
    StateEditor,
    StateEditorSpec,
    StepResult,
    TendencyCell,
    TendencyContext,
    TendencyReport,
    TendencySpec,
    World,
    WorldSpec,
    hookimpl,
)

# ---------------------------------------------------------------- world


class RoomConfig(ComponentConfig):
    size: tuple[float, float] = Field((5.0, 5.0), description="room width and height, m")
    start: tuple[float, float] = Field((1.5, 2.5), description="start position, m")
    start_heading_deg: float = Field(90.0, description="start heading, degrees (90: the goal is to the robot's right)")
    goal: tuple[float, float] = Field((3.5, 2.5), description="goal position, m")
    robot_radius: float = Field(0.2, gt=0, description="robot disc radius, m")
    step_length: float = Field(0.1, gt=0, description="distance moved per action, m")
    goal_radius: float = Field(0.3, gt=0, description="the goal is reached within this distance, m")
    turns_deg: tuple[float, ...] = Field(
        (30.0, 10.0, 0.0, -10.0, -30.0), min_length=1, description="turn of each action, degrees, positive = left"
    )
    max_steps: int = Field(100, ge=1, description="round budget in steps")

    @model_validator(mode="after")
    def _inside(self) -> RoomConfig:
        w, h = self.size
        r = self.robot_radius
        for what, (x, y) in (("start", self.start), ("goal", self.goal)):
            if not (r <= x <= w - r and r <= y <= h - r):
                raise ValueError(f"{what} {(x, y)} is not inside the {w} x {h} m room by one robot radius")
        return self


class Room(World, RayCasting):
    """An empty rectangle [0, w] x [0, h]; a move that would touch a wall is blocked."""

    def __init__(self, config: RoomConfig) -> None:
        self.actions = tuple(math.radians(t) for t in config.turns_deg)
        self.step_length = config.step_length
        self.robot_radius = config.robot_radius
        self.goal_radius = config.goal_radius
        self.max_steps = config.max_steps
        self.bounds = (0.0, 0.0, *config.size)
        self.start = Pose(*config.start, math.radians(config.start_heading_deg))
        self.goal = config.goal
        self._pose: Pose | None = None

    @property
    def pose(self) -> Pose:
        if self._pose is None:
            raise RuntimeError("fake-room: step() or pose before reset()")
        return self._pose

    def reset(self) -> Pose:
        self._pose = self.start
        return self._pose

    def step(self, action: int) -> StepResult:
        pose = self.pose
        if not 0 <= action < len(self.actions):
            raise ValueError(f"fake-room: action {action} out of range 0..{len(self.actions) - 1}")
        heading = math.remainder(pose.heading + self.actions[action], math.tau)
        x = pose.x + self.step_length * math.cos(heading)
        y = pose.y + self.step_length * math.sin(heading)
        x0, y0, x1, y1 = self.bounds
        r = self.robot_radius
        # The room is convex, so a straight move is free exactly when its end point is.
        if not (x0 + r <= x <= x1 - r and y0 + r <= y <= y1 - r):
            self._pose = Pose(pose.x, pose.y, heading)
            return StepResult(self._pose, collided=True, reached=False, moved=0.0)
        self._pose = Pose(x, y, heading)
        reached = math.hypot(self.goal[0] - x, self.goal[1] - y) <= self.goal_radius
        return StepResult(self._pose, collided=False, reached=reached, moved=self.step_length)

    def optimal_length(self) -> float:
        # The room is empty and convex: the straight line is the shortest path.
        return math.hypot(self.goal[0] - self.start.x, self.goal[1] - self.start.y)

    def cast_rays(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        x0, y0, x1, y1 = self.bounds
        c, s = np.cos(angles), np.sin(angles)
        with np.errstate(divide="ignore"):
            tx = np.where(c > 0, (x1 - x) / c, np.where(c < 0, (x0 - x) / c, np.inf))
            ty = np.where(s > 0, (y1 - y) / s, np.where(s < 0, (y0 - y) / s, np.inf))
        return np.minimum(np.minimum(tx, ty), max_range)


class OmniRoom(Room, Commanded):
    """The room taking continuous commands: (v, omega) clipped to 1 m/s and 3 rad/s, held for 0.1 s."""

    continuous = True
    period = 0.1

    def command_limits(self) -> tuple[float, float]:
        return 1.0, 3.0

    def command(self, v: float, omega: float) -> StepResult:
        v, omega = min(max(v, 0.0), 1.0), min(max(omega, -3.0), 3.0)
        pose = self.pose
        heading = math.remainder(pose.heading + self.period * omega, math.tau)
        step = self.period * v
        x, y = pose.x + step * math.cos(heading), pose.y + step * math.sin(heading)
        r, (x0, y0, x1, y1) = self.robot_radius, self.bounds
        if not (x0 + r <= x <= x1 - r and y0 + r <= y <= y1 - r):
            self._pose = Pose(pose.x, pose.y, heading)
            return StepResult(self._pose, collided=True, reached=False, moved=0.0)
        self._pose = Pose(x, y, heading)
        reached = math.hypot(self.goal[0] - x, self.goal[1] - y) <= self.goal_radius
        return StepResult(self._pose, collided=False, reached=reached, moved=step)

    def nearest_action(self, v: float, omega: float) -> int:
        return min(range(len(self.actions)), key=lambda a: abs(self.actions[a] - self.period * omega))


# ---------------------------------------------------------------- sensor


class RaysConfig(ComponentConfig):
    spread_deg: float = Field(60.0, gt=0, lt=180, description="the left and right rays point this far from ahead")
    min_range: float = Field(0.05, ge=0, description="shortest reported distance, m")
    max_range: float = Field(3.0, gt=0, description="longest reported distance, m")

    @model_validator(mode="after")
    def _order(self) -> RaysConfig:
        if self.min_range >= self.max_range:
            raise ValueError(f"min_range ({self.min_range}) must be below max_range ({self.max_range})")
        return self


class Rays(SensingModel):
    """Three rays (left, front, right), each its group's reading, measured from the rim."""

    def __init__(self, config: RaysConfig) -> None:
        self.angles = np.radians([config.spread_deg, 0.0, -config.spread_deg])
        self.min_range, self.max_range = config.min_range, config.max_range

    def sense(self, world: World) -> Percept:
        pose = world.pose
        r = world.robot_radius
        ranges = np.clip(
            world.cast_rays(pose.x, pose.y, pose.heading + self.angles, self.max_range + r) - r,
            self.min_range,
            self.max_range,
        )
        gx, gy = world.goal
        bearing = math.remainder(math.atan2(gy - pose.y, gx - pose.x) - pose.heading, math.tau)
        left, front, right = (float(v) for v in ranges)
        return Percept(left, front, right, math.hypot(gx - pose.x, gy - pose.y), bearing, (left, front, right))


# ---------------------------------------------------------------- state editor


class SectorsConfig(ComponentConfig):
    sectors: int = Field(8, ge=1, description="equal sectors of the target bearing over [-pi, pi]")
    blocked: float = Field(0.5, gt=0, description="the front counts as blocked below this distance, m")


class Sectors(StateEditor):
    """state = 2 * bearing sector + (front < blocked)."""

    def __init__(self, config: SectorsConfig) -> None:
        self.sectors, self.blocked = config.sectors, config.blocked
        self.n_states = 2 * config.sectors

    def encode(self, percept: Percept) -> int:
        sector = int((percept.target_bearing + math.pi) / math.tau * self.sectors)
        return 2 * min(max(sector, 0), self.sectors - 1) + (percept.front < self.blocked)

    def describe(self, state: int) -> dict[str, int]:
        sector, blocked = divmod(state, 2)
        return {"sector": sector, "blocked": blocked}


# ---------------------------------------------------------------- evaluator and tendency


class ProgressConfig(ComponentConfig):
    collision: float = Field(-1.0, le=0, description="V of a blocked move")
    k: float = Field(1.0, ge=0, description="weight of the progress (the goal term)")


class Progress(Evaluator):
    """V = k (d_tar(t) - d_tar(t+1)) / step_length, in [-k, k]; `collision` when blocked."""

    def __init__(self, config: ProgressConfig, step_length: float) -> None:
        self.collision, self.k, self.step_length = config.collision, config.k, step_length

    def evaluate(self, before: Percept, after: Percept, result: StepResult) -> float:
        if result.collided:
            return self.collision
        gain = (before.target_distance - after.target_distance) / self.step_length
        return self.k * min(1.0, max(-1.0, gain))


class NoTendency(TendencyCell):
    """Observes nothing and never deletes a state."""

    def observe(self, state: int, percept: Percept) -> None:
        pass

    def end_round(self, policy: Policy) -> TendencyReport:
        return TendencyReport()


def build_room(config: RoomConfig, context: BuildContext) -> Room:
    return Room(config)


def build_rays(config: RaysConfig, context: SensorContext) -> Rays:
    return Rays(config)


def build_sectors(config: SectorsConfig, context: PerceptContext) -> Sectors:
    return Sectors(config)


def build_progress(config: ProgressConfig, context: PerceptContext) -> Progress:
    return Progress(config, context.world.step_length)


def build_no_tendency(config: NoOptions, context: TendencyContext) -> NoTendency:
    return NoTendency()


ROOM = WorldSpec(
    name="fake-room", factory=build_room, config=RoomConfig, summary="test fake: empty walled room, no pymunk"
)
RAYS = SensorSpec(
    name="fake-rays", factory=build_rays, config=RaysConfig, summary="test fake: three rays, left/front/right"
)
SECTORS = StateEditorSpec(
    name="fake-sectors",
    factory=build_sectors,
    config=SectorsConfig,
    summary="test fake: target bearing sector x front blocked",
)
PROGRESS = EvaluatorSpec(
    name="fake-progress",
    factory=build_progress,
    config=ProgressConfig,
    goal_terms=("k",),
    summary="test fake: progress towards the target per step, -1 on collision",
)
NO_TENDENCY = TendencySpec(
    name="fake-none", factory=build_no_tendency, config=NoOptions, summary="test fake: no tendency cell"
)


@hookimpl
def opnav_register_worlds():
    return [ROOM]


@hookimpl
def opnav_register_sensors():
    return [RAYS]


@hookimpl
def opnav_register_state_editors():
    return [SECTORS]


@hookimpl
def opnav_register_evaluators():
    return [PROGRESS]


@hookimpl
def opnav_register_tendencies():
    return [NO_TENDENCY]
