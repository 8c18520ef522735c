"""Exact ray casts and swept-disc contact tests against a world's static segments.

A polygon world's static geometry (obstacle edges and walls) is read once from its pymunk
space into flat arrays of segments; every cast then intersects rays with all segments at
once. Two kernels give the same numbers: a compiled one (numba, cached on disk, used when
numba is installed: `pip install 'opnav[fast]'`) and a numpy one. pymunk's own
`segment_query_first` stays the reference the tests compare both against (within 1e-9 m).

Ray i from (x, y) along angle a_i hits segment j = (p, p + d) where
    (x, y) + t (cos a_i, sin a_i) = p + u d,  t in [0, max_range], u in [0, 1],
solved by Cramer's rule; the distance is the smallest t over the segments.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import pymunk


@dataclass(frozen=True)
class Segments:
    """Static segments as flat arrays: start points (ax, ay) and directions (dx, dy)."""

    ax: np.ndarray
    ay: np.ndarray
    dx: np.ndarray
    dy: np.ndarray

    @classmethod
    def from_space(cls, space: pymunk.Space, shape_filter: pymunk.ShapeFilter) -> Segments:
        """Every edge of the static polygons and segments that `shape_filter` would hit."""
        pts: list[tuple[float, float, float, float]] = []
        for shape in space.static_body.shapes:
            if shape.filter.categories & shape_filter.mask == 0:
                continue
            if isinstance(shape, pymunk.Poly):
                v = [tuple(p) for p in shape.get_vertices()]
                pts.extend((*v[i], *v[(i + 1) % len(v)]) for i in range(len(v)))
            elif isinstance(shape, pymunk.Segment):
                pts.append((*shape.a, *shape.b))
        arr = np.array(pts, dtype=float).reshape(-1, 4)
        return cls(arr[:, 0].copy(), arr[:, 1].copy(), arr[:, 2] - arr[:, 0], arr[:, 3] - arr[:, 1])

    def __len__(self) -> int:
        return len(self.ax)


def _cast_numpy(x: float, y: float, cos: np.ndarray, sin: np.ndarray, max_range: float, s: Segments) -> np.ndarray:
    # denom = cross(ray, d); t = cross(p - o, d) / denom; u = cross(p - o, ray) / denom
    ox = s.ax - x
    oy = s.ay - y
    denom = cos[:, None] * s.dy[None, :] - sin[:, None] * s.dx[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ox * s.dy - oy * s.dx)[None, :] / denom
        u = (ox[None, :] * sin[:, None] - oy[None, :] * cos[:, None]) / denom
    hit = (denom != 0) & (t >= 0) & (u >= 0) & (u <= 1)
    return np.minimum(np.where(hit, t, np.inf).min(axis=1), max_range)


def _cast_loops(xs, ys, angles, max_range, ax, ay, dx, dy, out):  # pragma: no cover - compiled
    # Row k: robot k's rays. Segments form the outer loop so each robot's rays are the
    # inner, vectorizable one; the minimum over the hits does not depend on their order.
    n_rays = angles.shape[1]
    c = np.empty(n_rays)
    s = np.empty(n_rays)
    best = np.empty(n_rays)
    for k in range(xs.shape[0]):
        x = xs[k]
        y = ys[k]
        for i in range(n_rays):
            c[i] = math.cos(angles[k, i])
            s[i] = math.sin(angles[k, i])
            best[i] = max_range
        for j in range(ax.shape[0]):
            ox = ax[j] - x
            oy = ay[j] - y
            num = ox * dy[j] - oy * dx[j]
            for i in range(n_rays):
                denom = c[i] * dy[j] - s[i] * dx[j]
                t = num / denom
                u = (ox * s[i] - oy * c[i]) / denom
                if (denom != 0.0) & (t >= 0.0) & (t < best[i]) & (u >= 0.0) & (u <= 1.0):
                    best[i] = t
        for i in range(n_rays):
            out[k, i] = best[i]


_KERNEL = None


def _kernel():
    """The compiled kernel, or None without numba (or with OPNAV_NO_NUMBA=1)."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = False
        if os.environ.get("OPNAV_NO_NUMBA", "") in ("", "0"):
            try:
                import numba
            except ImportError:
                pass
            else:
                # IEEE division (a ray parallel to a segment divides by zero), no checks.
                _KERNEL = numba.njit(cache=True, nogil=True, error_model="numpy")(_cast_loops)
    return _KERNEL or None


class RayCaster:
    """Casts rays against fixed segments, with the compiled kernel when available."""

    def __init__(self, segments: Segments) -> None:
        self.s = segments
        self.kernel = _kernel()
        self._x, self._y = np.empty(1), np.empty(1)
        if self.kernel is not None:
            self.cast(0.0, 0.0, np.zeros(1), 1.0)  # load or compile now, not inside a timed episode

    @property
    def compiled(self) -> bool:
        return self.kernel is not None

    def cast(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Distance along each absolute angle to the first segment, capped at `max_range`."""
        if self.kernel is None:
            return _cast_numpy(x, y, np.cos(angles), np.sin(angles), max_range, self.s)
        self._x[0], self._y[0] = x, y
        out = np.empty((1, len(angles)))
        s = self.s
        self.kernel(self._x, self._y, angles.reshape(1, -1), float(max_range), s.ax, s.ay, s.dx, s.dy, out)
        return out[0]

    def cast_many(self, xs: np.ndarray, ys: np.ndarray, angles: np.ndarray, max_range: float) -> np.ndarray:
        """`cast` for many robots at once: row k from (xs[k], ys[k]) along angles[k]."""
        if self.kernel is None:
            return np.array([self.cast(float(x), float(y), a, max_range) for x, y, a in zip(xs, ys, angles)]).reshape(
                angles.shape
            )
        out = np.empty(angles.shape)
        s = self.s
        self.kernel(
            np.ascontiguousarray(xs, float),
            np.ascontiguousarray(ys, float),
            np.ascontiguousarray(angles, float),
            float(max_range),
            s.ax,
            s.ay,
            s.dx,
            s.dy,
            out,
        )
        return out
