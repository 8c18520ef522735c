"""A shortest path as the oracle returns it, and the length of a polyline."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PathResult:
    """A shortest path: its `length` (math.inf when the goal cannot be reached) and its
    vertices `path` from start to goal (empty when unreachable)."""

    length: float
    path: tuple[tuple[float, float], ...]

    @property
    def reachable(self) -> bool:
        """Whether a collision-free path exists."""
        return math.isfinite(self.length)


UNREACHABLE = PathResult(length=math.inf, path=())


def path_length(points: Sequence[Sequence[float]]) -> float:
    """Euclidean length of the polyline through `points` (0 for fewer than two points)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return 0.0
    steps = np.diff(pts, axis=0)
    return float(np.hypot(steps[:, 0], steps[:, 1]).sum())


def remaining_along(xs, ys, rest, lo: int, hi: int, x: float, y: float) -> float:
    """How far (x, y) is from the end of the polyline of vertices lo .. hi - 1 of `xs`, `ys`
    along it: the distance to its nearest point q, plus the polyline's length from q on.
    `rest[i]` is the length from vertex i to the polyline's end (`rests`). Among segments
    equally near, the later one counts. A polyline of one vertex is its distance to it."""
    # sqrt of the sum of squares, not hypot: numba's hypot is the C library's, not CPython's.
    ex, ey = x - xs[lo], y - ys[lo]
    best, out = math.inf, math.sqrt(ex * ex + ey * ey)
    for i in range(lo, hi - 1):
        ax, ay, dx, dy = xs[i], ys[i], xs[i + 1] - xs[i], ys[i + 1] - ys[i]
        seg = dx * dx + dy * dy
        t = 0.0 if seg == 0.0 else min(max(((x - ax) * dx + (y - ay) * dy) / seg, 0.0), 1.0)
        qx, qy = ax + t * dx, ay + t * dy
        off = math.sqrt((x - qx) * (x - qx) + (y - qy) * (y - qy))
        if off <= best:
            best = off
            bx, by = xs[i + 1] - qx, ys[i + 1] - qy
            out = off + math.sqrt(bx * bx + by * by) + rest[i + 1]
    return out


def rests(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Each vertex's length along the polyline (`xs`, `ys`) to its end (`remaining_along`)."""
    if len(xs) < 2:
        return np.zeros(len(xs))
    steps = np.hypot(np.diff(xs), np.diff(ys))
    return np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])
