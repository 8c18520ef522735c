"""Sensing model `lidar`: a scanning laser range finder, not the paper's (docs/sensors.md).

`beams` beams spread evenly over a field of view of `fov_deg` degrees centred on the
heading: from +fov/2 (left) to -fov/2 (right), fov/(beams - 1) apart; a full circle
(fov_deg = 360) has them 360/beams apart from straight behind (+180), so one points ahead
when `beams` is even (three groups need three beams at least). Each beam reads as a sonar of
`opnav.plugins.beams` does (the distance from the rim, clipped to [min_range, max_range],
with the same optional noise), then is rounded to a multiple of `resolution` (0: exact),
except a reading of max_range, which says that the beam saw nothing.

The groups are the sonar's: front |angle| <= front_deg, left front_deg < angle <= side_deg,
right mirrored, each reporting its nearest reading; so a state editor built for the sonar's
d_rob_obs_l / _f / _r reads a lidar unchanged. The defaults are a 360-beam, 360 degree scan
from 0.15 to 12 m, like common low-cost indoor scanners, exact.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field, model_validator

from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import SensorContext
from opnav.core.specs import SensorSpec
from opnav.plugins.beams import BeamRing, RingConfig, check_ring


class LidarConfig(RingConfig):
    sensor: ClassVar[str] = "lidar"
    layout: ClassVar[str] = "beams, fov_deg"

    beams: int = Field(360, ge=3, le=10_000, description="number of beams of a scan")
    fov_deg: float = Field(360.0, gt=0, le=360, description="field of view in degrees, centred on the heading")
    min_range: float = Field(0.15, ge=0, description="shortest distance a beam reports, m")
    max_range: float = Field(12.0, gt=0, description="longest distance a beam reports, m")
    resolution: float = Field(0.0, ge=0, description="m: each reading is rounded to a multiple of it (0: exact)")

    def beam_degrees(self) -> tuple[float, ...]:
        n, fov = self.beams, self.fov_deg
        step = fov / n if fov == 360 else fov / (n - 1)
        return tuple(fov / 2 - k * step for k in range(n))

    @model_validator(mode="after")
    def _check_resolution(self) -> LidarConfig:
        if self.resolution >= self.max_range:
            raise ValueError(f"resolution ({self.resolution}) must be below max_range ({self.max_range}); 0 is exact")
        return self


class Lidar(BeamRing):
    """The scan of `config`; `rng` is the stream its noise draws from, if it has any."""

    def __init__(self, config: LidarConfig, rng: np.random.Generator | None = None) -> None:
        super().__init__(config, rng, config.resolution)


def build_lidar(config: LidarConfig, context: SensorContext) -> Lidar:
    check_ring("lidar", config, context)
    return Lidar(config, context.rng)


@hookimpl
def opnav_register_sensors():
    return [
        SensorSpec(
            name="lidar",
            factory=build_lidar,
            config=LidarConfig,
            summary="not the paper's: a laser scan (beams over a field of view, 0.15-12 m), sonar-16's groups",
        )
    ]
