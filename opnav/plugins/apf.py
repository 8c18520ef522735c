"""Learning cores `apf` and `apf-escape`: artificial potential field controllers.

The paper compares its learner with the artificial potential field method (Sec. IV, its
ref. [10]; Fig. 9): a swinging, longer path in (a), a robot trapped at a local minimum among
dense obstacles in (b). `apf` is that baseline, in O. Khatib's classic form ("Real-time
obstacle avoidance for manipulators and mobile robots", IJRR 5(1), 1986), computed in the
robot frame from the sonar percept alone:

- attraction to the goal, from the target distance d and bearing theta: a quadratic well
  U_att = k_att d^2 / 2 near the goal that becomes a cone of the same slope beyond d*, so
  F_att = k_att min(d, d*) (cos theta, sin theta);
- repulsion from every sonar beam i whose reading rho_i (metres from the rim) is below the
  influence distance rho_0: U_rep = k_rep (1/rho_i - 1/rho_0)^2 / 2, so
  F_rep,i = k_rep (1/rho_i - 1/rho_0) / rho_i^2 pushing away from the beam's angle phi_i.

The robot cannot stop or reverse: every action turns by one of the world's angles and moves
forward. The values are therefore -|angle between each action's new heading and the total
force F_att + sum_i F_rep,i| (radians), so `greedy` takes the action that points closest to
the force. Nothing is learned (`trainable = False`).

The known failure modes are left in on purpose: the heading swings when attraction and
repulsion alternate (Fig. 9a), and where the forces cancel, e.g. at the bottom of a concave
obstacle between the robot and the goal (`world.scenario = "u-trap"`, Fig. 9b), the robot
circles or oscillates in place until the runner's stuck detection (`procedure.stuck_window`,
`procedure.stuck_radius`) ends the episode as `stuck`. On the reconstructed `paper` arena the
default gains pass between the obstacles along a swinging path; a weaker repulsion
(k_rep = 0.2) is trapped among them: which failure shows depends on the gains.

`apf-escape` is the same field plus an escape strategy, so the two can be compared: when no
progress towards the goal is made for `patience` steps, it follows the wall of the nearest
obstacle (kept on a side drawn from its own random stream) until it is `leave_margin` closer
to the goal than it ever was while stalled, then returns to the field -- the leave rule of
the Bug family (V. Lumelsky and A. Stepanov, Algorithmica 2, 1987).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from pydantic import Field

from opnav.core.errors import ConfigError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, LearnerContext, LearningCore
from opnav.core.specs import ComponentConfig, LearnerSpec
from opnav.core.types import Percept, Transition


class ApfConfig(ComponentConfig):
    """Khatib's field; only the ratio of the two gains changes the force's direction."""

    attraction: float = Field(1.0, gt=0, description="attractive gain k_att, force units per m of goal distance")
    conic_distance: float = Field(
        2.0, gt=0, description="d* in m: attraction grows with the goal distance up to d*, and stays at k_att d* beyond"
    )
    repulsion: float = Field(
        0.5,
        ge=0,
        description=(
            "repulsive gain k_rep, force units times m^2 (with the other defaults, one beam reading 0.5 m "
            "balances the full attraction k_att d*)"
        ),
    )
    influence: float = Field(
        1.0,
        gt=0,
        description="influence distance rho_0 in m from the robot's rim: beams reading rho_0 or more do not repel",
    )


class ApfEscapeConfig(ApfConfig):
    """The field, plus the wall-following escape of `apf-escape`."""

    patience: int = Field(
        25,
        ge=1,
        description="steps: an escape begins when the goal came less than min_progress closer over this many steps "
        "(keep it well below procedure.stuck_window, so the escape has time to carry the robot away)",
    )
    min_progress: float = Field(0.3, gt=0, description="m of goal distance that must be gained every `patience` steps")
    follow_distance: float = Field(
        0.4, gt=0, description="m from the rim that wall-following keeps to the nearest obstacle"
    )
    leave_margin: float = Field(
        0.2,
        ge=0,
        description="m: the escape ends once the goal is this much closer than it ever was in the stalled stretch",
    )
    max_escape_steps: int = Field(
        400, ge=1, description="steps: an escape that has not ended by then gives up and returns to the field"
    )


def steer(actions: np.ndarray, direction: float) -> np.ndarray:
    """-|wrapped angle| in radians between each action's turn and `direction` (robot frame)."""
    return -np.abs(np.remainder(actions - direction + math.pi, math.tau) - math.pi)


class PotentialField(LearningCore):
    """`apf`: Khatib's attractive + repulsive field, mapped onto the world's turn set."""

    trainable = False

    def __init__(self, config: ApfConfig, actions: tuple[float, ...], angles: np.ndarray, max_range: float) -> None:
        self.c = config
        self.actions = np.asarray(actions, dtype=float)
        self.cos, self.sin = np.cos(angles), np.sin(angles)
        # A beam at the sensor's maximum saw nothing: it must not repel even if rho_0 >= max_range.
        self.reach = min(config.influence, max_range)

    def force(self, percept: Percept) -> tuple[float, float]:
        """F_att + sum_i F_rep,i in the robot frame (x ahead, y to the left), force units."""
        c = self.c
        pull = c.attraction * min(percept.target_distance, c.conic_distance)
        fx, fy = pull * math.cos(percept.target_bearing), pull * math.sin(percept.target_bearing)
        rho = np.asarray(percept.ranges, dtype=float)
        near = rho < self.reach
        if near.any():
            r = rho[near]
            push = c.repulsion * (1.0 / r - 1.0 / c.influence) / (r * r)
            fx -= float(push @ self.cos[near])
            fy -= float(push @ self.sin[near])
        return fx, fy

    def field_values(self, percept: Percept) -> np.ndarray:
        fx, fy = self.force(percept)
        return steer(self.actions, math.atan2(fy, fx))

    def values(self, state: int, percept: Percept) -> np.ndarray:
        return self.field_values(percept)

    def update(self, transition: Transition, selector: ActionSelector) -> float:
        return 0.0


class EscapingPotentialField(PotentialField):
    """`apf-escape`: the field, and a wall-following escape when progress stalls.

    Stateful: each `values()` call is one control step (the runner calls it once per step);
    `begin_episode()` forgets the previous episode.
    """

    def __init__(
        self,
        config: ApfEscapeConfig,
        actions: tuple[float, ...],
        angles: np.ndarray,
        max_range: float,
        rng: np.random.Generator,
    ) -> None:
        super().__init__(config, actions, angles, max_range)
        self.angles = np.asarray(angles, dtype=float)
        self.max_range = max_range
        self.rng = rng
        self.recent: deque[float] = deque(maxlen=config.patience + 1)
        self.escape_from: float | None = None  # best goal distance before the escape began
        self.escape_steps = 0
        self.side = 1.0  # +1: obstacle kept on the right (turning left around it), -1: on the left

    def begin_episode(self) -> None:
        self.recent.clear()
        self.escape_from = None

    def values(self, state: int, percept: Percept) -> np.ndarray:
        c: ApfEscapeConfig = self.c
        d = percept.target_distance
        self.recent.append(d)
        if self.escape_from is None:
            stalled = len(self.recent) == self.recent.maxlen and self.recent[0] - d < c.min_progress
            if not stalled:
                return self.field_values(percept)
            # The best distance of the stalled stretch, not the current one: the robot loops
            # in the trap, and leaving as soon as it is back at the near end would re-enter it.
            self.escape_from, self.escape_steps = min(self.recent), 0
            self.side = 1.0 if self.rng.random() < 0.5 else -1.0
        self.escape_steps += 1
        if d < self.escape_from - c.leave_margin or self.escape_steps > c.max_escape_steps:
            self.escape_from = None
            self.recent.clear()
            self.recent.append(d)
            return self.field_values(percept)
        return steer(self.actions, self.wall_direction(percept))

    def wall_direction(self, percept: Percept) -> float:
        """Heading (robot frame) along the nearest obstacle's wall, `follow_distance` off it.

        The tangent is the nearest beam's angle turned by 90 degrees towards `side`; the
        distance error bends it towards or away from the wall by 2 rad per metre, at most 45
        degrees. With no wall in range the robot turns towards the side the wall was kept on.
        """
        rho = np.asarray(percept.ranges, dtype=float)
        i = int(rho.argmin())
        if rho[i] >= self.max_range:
            return -self.side * math.pi / 2
        bend = float(np.clip(2.0 * (rho[i] - self.c.follow_distance), -math.pi / 4, math.pi / 4))
        return float(self.angles[i]) + self.side * (math.pi / 2 - bend)


def _field_inputs(context: LearnerContext) -> tuple[tuple[float, ...], np.ndarray, float]:
    """The world's turn set and the sensor's beam angles and range, which the field needs."""
    sensor = context.sensor
    return context.world.actions, np.asarray(sensor.angles, dtype=float), float(sensor.max_range)


def build_apf(config: ApfConfig, context: LearnerContext) -> PotentialField:
    return PotentialField(config, *_field_inputs(context))


def build_apf_escape(config: ApfEscapeConfig, context: LearnerContext) -> EscapingPotentialField:
    actions, angles, max_range = _field_inputs(context)
    step = context.world.step_length
    if config.min_progress >= config.patience * step:
        raise ConfigError(
            f"learner.min_progress: {config.min_progress} m can never be gained in patience = {config.patience} "
            f"steps of {step} m; lower it below {config.patience * step:g} m"
        )
    return EscapingPotentialField(config, actions, angles, max_range, context.rng)


@hookimpl
def opnav_register_learners():
    return [
        LearnerSpec(
            name="apf",
            factory=build_apf,
            config=ApfConfig,
            selector="greedy",
            summary=(
                "artificial potential field (Khatib): goal attraction + sonar repulsion, not trained (Fig. 9 baseline)"
            ),
        ),
        LearnerSpec(
            name="apf-escape",
            factory=build_apf_escape,
            config=ApfEscapeConfig,
            selector="greedy",
            summary="apf plus a wall-following escape when progress towards the goal stalls",
        ),
    ]
