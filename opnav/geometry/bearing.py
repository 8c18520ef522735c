"""The signed bearing of a point from a pose: the percept's target bearing theta (Table I),
the bearing of a route's waypoint, and pure pursuit's alpha, all one formula.

Angles are counter-clockwise from the heading, in [-pi, pi] (`math.remainder`, which the
compiled loops take as CPython's: `opnav.core.compiled`).
"""

from __future__ import annotations

import math


def target_bearing(gx: float, gy: float, x: float, y: float, heading: float) -> float:
    """The signed bearing of the point (gx, gy) from the pose (x, y, heading), in [-pi, pi]."""
    return math.remainder(math.atan2(gy - y, gx - x) - heading, math.tau)
