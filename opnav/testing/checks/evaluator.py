"""The evaluator checks (`Evaluator`): V is finite for every transition, collisions included."""

from __future__ import annotations

import numpy as np

from opnav.testing.checks.framework import (
    check,
    exercise,
    fail,
    finite,
)
from opnav.testing.rig import Rig, Subject, walk


@exercise("evaluator")
def exercise_evaluator(rig: Rig) -> list[np.ndarray]:
    return [np.asarray([rig.subject.evaluate(s.before, s.after, s.result) for s in walk(rig.world, rig.sensor, 150)])]


@check("finite", "evaluator")
def check_evaluatorfinite(subject: Subject) -> None:
    """V is a finite number for every transition of a walk, collisions included."""
    rig = subject.build()
    for i, s in enumerate(walk(rig.world, rig.sensor, 300)):
        v = rig.subject.evaluate(s.before, s.after, s.result)
        if not finite(v):
            fail(f"step {i}: evaluate() returned {v!r} for {s.result}")
