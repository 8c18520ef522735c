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


def remaining_along(points: np.ndarray, rest: np.ndarray, x: float, y: float) -> float:
    """How far (x, y) is from the end of the polyline `points` along it: the distance to its
    nearest point q, plus the polyline's length from q on. `rest[i]` is the length from
    vertex i to the end (`rests`). Among segments equally near, the later one counts. A
    polyline of one point is its distance to that point."""
    a, b = points[:-1], points[1:]
    if not len(a):
        return math.hypot(x - points[0, 0], y - points[0, 1])
    d = b - a
    seg = np.einsum("ij,ij->i", d, d)
    t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / np.where(seg > 0, seg, 1.0), 0.0, 1.0)
    qx, qy = a[:, 0] + t * d[:, 0], a[:, 1] + t * d[:, 1]
    off = np.hypot(x - qx, y - qy)
    i = len(off) - 1 - int(np.argmin(off[::-1]))
    return float(off[i] + math.hypot(b[i, 0] - qx[i], b[i, 1] - qy[i]) + rest[i + 1])


def rests(points: np.ndarray) -> np.ndarray:
    """Each vertex's length along the polyline `points` to its end (`remaining_along`)."""
    if len(points) < 2:
        return np.zeros(len(points))
    steps = np.hypot(*np.diff(points, axis=0).T)
    return np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])
