"""The sensing-model checks (`SensingModel`): readings inside the declared range, one angle per beam."""

from __future__ import annotations

import math

import numpy as np

from opnav.core.types import Percept
from opnav.testing.checks.framework import check, exercise, fail, finite, percept_row
from opnav.testing.rig import Rig, Subject, walk


@exercise("sensor")
def exercise_sensor(rig: Rig) -> list[np.ndarray]:
    return [np.asarray(percept_row(s.after)) for s in walk(rig.world, rig.subject, 150)]


@check("range", "sensor")
def check_sensor_range(subject: Subject) -> None:
    """Every reading is finite and inside [min_range, max_range]; bearings in [-pi, pi]; one
    `angles` entry per reading."""
    rig = subject.build()
    sensor = rig.subject
    lo, hi = sensor.min_range, sensor.max_range
    if not (finite(lo) and finite(hi) and 0 <= lo < hi):
        fail(f"declared range must satisfy 0 <= min_range < max_range, finite (got {lo!r}, {hi!r})")
    for i, s in enumerate(walk(rig.world, sensor, 300)):
        p = s.after
        if not isinstance(p, Percept):
            fail(f"sense() returned {type(p).__name__}, not a Percept")
        for name, value in (
            ("left", p.left),
            ("front", p.front),
            ("right", p.right),
            *((f"ranges[{j}]", v) for j, v in enumerate(p.ranges)),
        ):
            if not (finite(value) and lo - 1e-9 <= value <= hi + 1e-9):
                fail(f"step {i}: {name} = {value!r} is outside the declared range [{lo}, {hi}] or not finite")
        if not (finite(p.target_distance) and p.target_distance >= 0):
            fail(f"step {i}: target_distance = {p.target_distance!r} must be finite and >= 0")
        if not (finite(p.target_bearing) and -math.pi <= p.target_bearing <= math.pi):
            fail(f"step {i}: target_bearing = {p.target_bearing!r} must be finite and in [-pi, pi]")
        angles = getattr(sensor, "angles", None)
        if angles is None or len(angles) != len(p.ranges):
            fail(f"angles must give one beam direction per reading ({len(p.ranges)} readings, angles = {angles!r})")
