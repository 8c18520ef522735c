"""Sensing model `sonar-16`: 16 range sensors on the robot's rim (Sec. III-A, Fig. 3).

Each sonar is one beam of a `opnav.plugins.beams.BeamRing`: one ray from the robot centre
through its mounting angle; its reading is the distance from the rim to the first obstacle,
clipped to [min_range, max_range] (a sonar cannot tell distances below its minimum, and
reports nothing beyond its maximum). The sonars are grouped into left / front / right by
their mounting angle, each group reporting its minimum: d_rob_obs_l, d_rob_obs_f,
d_rob_obs_r. The target's distance and signed bearing come from the world's pose and goal.

The default layout is the Pioneer ring (front 90, 50, 30, 10, -10, -30, -50, -90; rear
-90, -130, -150, -170, 170, 150, 130, 90 degrees): neighbouring sonars are 20 or 40 degrees
apart, as the paper says. The paper's sonars are exact; the noise options (range noise,
dropouts, angular jitter: `opnav.plugins.beams`) are not the paper's, and off by default.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import SensorContext
from opnav.core.specs import SensorSpec
from opnav.plugins.beams import BeamRing, RingConfig, check_ring

PIONEER_RING = (90, 50, 30, 10, -10, -30, -50, -90, -90, -130, -150, -170, 170, 150, 130, 90)


class SonarConfig(RingConfig):
    sensor: ClassVar[str] = "sonar-16"
    beam: ClassVar[str] = "sonar"
    layout: ClassVar[str] = "angles_deg"

    angles_deg: tuple[float, ...] = Field(
        PIONEER_RING, min_length=1, description="mounting angles, 0 = ahead, positive = left"
    )
    min_range: float = Field(0.1, ge=0, description="shortest distance a sonar reports, m (paper: 100 mm)")
    max_range: float = Field(5.0, gt=0, description="longest distance a sonar reports, m (paper: 5000 mm)")

    def beam_degrees(self) -> tuple[float, ...]:
        return self.angles_deg


class Sonar16(BeamRing):
    """The sonar ring of `config`; `rng` is the stream its noise draws from, if it has any."""

    def __init__(self, config: SonarConfig, rng: np.random.Generator | None = None) -> None:
        super().__init__(config, rng)


def build_sonar(config: SonarConfig, context: SensorContext) -> Sonar16:
    check_ring("sonar-16", config, context)
    return Sonar16(config, context.rng)


@hookimpl
def opnav_register_sensors():
    return [
        SensorSpec(
            name="sonar-16",
            factory=build_sonar,
            config=SonarConfig,
            summary="16 sonars, 0.1-5 m, grouped into left/front/right minima, plus target distance and bearing",
        )
    ]
