"""Vectorized twins of the paper modules' scalar formulas, for `opnav.batch`.

Batched mode must give, seed for seed, the very numbers of a one-by-one run, so every twin
here reproduces its scalar original bit for bit, and `tests/test_batch.py` checks each one
against that original. Three rules make that hold:

- Arithmetic (+, -, *, /, min, max, comparisons) is IEEE-exact elementwise, in numpy as in
  Python, so twins use numpy for it, in the scalar code's order of operations.
- Transcendental functions are not: on a machine with AVX-512, numpy's `exp`, `cos`, ...
  differ from the C library's in the last bit, and `math.hypot` is CPython's own algorithm.
  `exact` therefore maps the very `math` function over the elements.
- Sums that decide a draw are taken with Python's `sum`, whose summation order is the one
  `opnav.plugins.boltzmann.draw` uses (and changes between Python versions).

Two numba kernels (compiled when numba is installed, like `opnav.raycast`) do the per-robot
geometry: `cast_many` runs the ray caster's own compiled kernel once per robot, and
`near_many` is a conservative clearance test that spares most robots a pymunk query.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from opnav import raycast
from opnav.plugins.evaluation import PaperEvaluatorConfig, ProgressConfig
from opnav.plugins.table1 import Table1


@dataclass(frozen=True)
class Percepts:
    """`opnav.core.types.Percept` for many robots: one array per field (metres, radians)."""

    left: np.ndarray
    front: np.ndarray
    right: np.ndarray
    target_distance: np.ndarray
    target_bearing: np.ndarray

    @property
    def obstacle_distance(self) -> np.ndarray:
        """`Percept.obstacle_distance`: the nearest of the three groups, d_rob_obs of eq. 5-6."""
        return np.minimum(np.minimum(self.left, self.front), self.right)

    def take(self, keep: np.ndarray) -> Percepts:
        """The robots selected by the boolean mask `keep`."""
        return Percepts(*(a[keep] for a in (self.left, self.front, self.right, self.target_distance, self.target_bearing)))


def exact(fn: Callable[..., float], *arrays: np.ndarray) -> np.ndarray:
    """`fn` (a `math` function) applied elementwise: the scalar code's very numbers."""
    shape = np.shape(arrays[0])
    flat = [np.ravel(a).tolist() for a in arrays]
    return np.fromiter(map(fn, *flat), dtype=float, count=len(flat[0])).reshape(shape)


def remainder(x: np.ndarray, y: float) -> np.ndarray:
    """`math.remainder(x, y)` elementwise: x - n y with n the integer nearest x / y, ties to even.

    The IEEE remainder is exactly representable, so computing it exactly gives the same bits
    as CPython: fmod (exact) leaves m in [0, |y|); the nearer of m and m - |y| wins, and on a
    tie the one whose quotient is even.
    """
    ax = np.abs(x)
    ay = abs(y)
    m = np.fmod(ax, ay)
    c = ay - m
    # On a tie, fmod((|x| - m) / 2, |y|) is 0 for an even quotient and |y| / 2 for an odd one.
    tie = m - 2.0 * np.fmod(0.5 * (ax - m), ay)
    r = np.where(m < c, m, np.where(m > c, -c, tie))
    return np.copysign(1.0, x) * r


def row_sums(rows: np.ndarray) -> np.ndarray:
    """Python's `sum` of each row: the total `draw` and `Boltzmann.probability` divide by."""
    return np.fromiter(map(sum, rows.tolist()), dtype=float, count=len(rows))


def draw_rows(u: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """`opnav.plugins.boltzmann.draw` for each row, given each row's uniform number `u`.

    draw picks the first index whose running sum exceeds u * sum(weights), else the last.
    """
    threshold = u * row_sums(weights)
    acc = np.cumsum(weights, axis=1)  # the running sum, added left to right as draw adds it
    above = threshold[:, None] < acc
    return np.where(above.any(axis=1), above.argmax(axis=1), weights.shape[1] - 1)


def boltzmann_weights(values: np.ndarray, temperature: np.ndarray) -> np.ndarray:
    """`opnav.plugins.boltzmann._weights` per row: exp((Q - max Q) / T), eq. 9's numerators."""
    z = (values - values.max(axis=1, keepdims=True)) / temperature[:, None]
    return exact(math.exp, z)


def boltzmann_temperature(t: np.ndarray, t0: float, phi: float, t_min: float) -> np.ndarray:
    """`Boltzmann.select`'s T = max(t_min, T0 t^(-1/phi)) for integer clocks `t` (eq. 9)."""
    power = exact(pow, t.astype(float), np.full(len(t), -1.0 / phi))
    return np.maximum(t_min, t0 * power)


def gamma(p_now: np.ndarray, p_next: np.ndarray) -> np.ndarray:
    """`opnav.plugins.sigmoid_q.gamma` elementwise (eq. 8); needs p_now > 0."""
    x = (p_now - p_next) / p_now
    return np.where(x < 700, 1.0 / (1.0 + exact(math.exp, np.minimum(x, 700.0))), 0.0)


def signed_square(x: np.ndarray) -> np.ndarray:
    """`opnav.plugins.evaluation.signed_square` elementwise: sign(x) x^2."""
    return np.copysign(x * x, x)


def paper_values(c: PaperEvaluatorConfig, before: Percepts, after: Percepts, collided: np.ndarray) -> np.ndarray:
    """`PaperEvaluator.evaluate` per robot: eq. 4, eq. 6 or the punishment of case 3."""
    d_after = after.obstacle_distance
    d_before = before.obstacle_distance
    d_case = d_after if c.case_by == "after" else d_before
    punished = collided | (d_after <= c.d_min) | (d_case <= c.d_min)
    dd_tar = after.target_distance - before.target_distance
    dtheta = np.abs(after.target_bearing) - np.abs(before.target_bearing)
    if c.theta_unit == "deg":
        dtheta = exact(math.degrees, dtheta)
    far = -c.beta1 * signed_square(dd_tar) - c.beta2 * signed_square(dtheta)
    near = c.beta3 * signed_square(d_after - d_before) - c.beta4 * signed_square(dd_tar)
    return np.where(punished, c.punishment, np.where(d_case >= c.d_max, far, near))


def progress_values(
    c: ProgressConfig, before: Percepts, after: Percepts, collided: np.ndarray, reached: np.ndarray
) -> np.ndarray:
    """`ProgressEvaluator.evaluate` per robot: k times the progress, plus the goal reward."""
    punished = collided | (after.obstacle_distance <= c.d_min)
    progress = c.k * (before.target_distance - after.target_distance)
    return np.where(punished, c.punishment, progress + np.where(reached, c.goal_reward, 0.0))


def table1_states(editor: Table1, p: Percepts) -> np.ndarray:
    """`Table1.encode` per robot, from the editor's own edges and radix (Table I).

    `bisect_right` on the edges is `searchsorted(side="right")`: a value on an edge goes up.
    """
    ob = np.asarray(editor.obstacle_edges)
    bearing = p.target_bearing
    theta = np.searchsorted(np.asarray(editor.theta_edges), np.abs(bearing), side="right")
    if editor.signed:
        half = len(editor.theta_edges)
        theta = np.where(bearing >= 0, half + theta, half - theta)
    levels = (
        np.searchsorted(ob, p.left, side="right"),
        np.searchsorted(ob, p.front, side="right"),
        np.searchsorted(ob, p.right, side="right"),
        np.searchsorted(np.asarray(editor.target_edges), p.target_distance, side="right"),
        theta,
    )
    index = np.zeros(len(bearing), dtype=np.int64)
    for level, base in zip(levels, editor.radix):
        index = index * base + level
    return index


# ---------------------------------------------------------------- compiled geometry


def _cast_many_loops(xs, ys, angles, max_range, ax, ay, dx, dy, out):  # pragma: no cover - compiled
    for k in range(xs.shape[0]):
        _CAST_ONE(xs[k], ys[k], angles[k], max_range, ax, ay, dx, dy, out[k])


def _point_segment_d2(px, py, ax, ay, dx, dy):  # pragma: no cover - compiled
    # Squared distance from P to the segment A + u D, u in [0, 1].
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else ((px - ax) * dx + (py - ay) * dy) / length2
    u = min(1.0, max(0.0, u))
    ex = ax + u * dx - px
    ey = ay + u * dy - py
    return ex * ex + ey * ey


def _near_many_loops(x0, y0, x1, y1, reach, ax, ay, dx, dy, out):  # pragma: no cover - compiled
    reach2 = reach * reach
    for k in range(x0.shape[0]):
        px, py = x0[k], y0[k]
        mx, my = x1[k] - px, y1[k] - py
        near = False
        for j in range(ax.shape[0]):
            # The segments cross when each one's ends lie on both sides of the other (or on it).
            s1 = dx[j] * (py - ay[j]) - dy[j] * (px - ax[j])
            s2 = dx[j] * (y1[k] - ay[j]) - dy[j] * (x1[k] - ax[j])
            s3 = mx * (ay[j] - py) - my * (ax[j] - px)
            s4 = mx * (ay[j] + dy[j] - py) - my * (ax[j] + dx[j] - px)
            if s1 * s2 <= 0.0 and s3 * s4 <= 0.0:
                near = True
                break
            d2 = min(
                _point_segment_d2(px, py, ax[j], ay[j], dx[j], dy[j]),
                _point_segment_d2(x1[k], y1[k], ax[j], ay[j], dx[j], dy[j]),
                _point_segment_d2(ax[j], ay[j], px, py, mx, my),
                _point_segment_d2(ax[j] + dx[j], ay[j] + dy[j], px, py, mx, my),
            )
            if d2 <= reach2:
                near = True
                break
        out[k] = near


_CAST_ONE = None
_KERNELS: tuple | None = None


def _kernels() -> tuple | None:
    """(cast_many, near_many) compiled, or None when the ray caster has no compiled kernel."""
    global _CAST_ONE, _KERNELS, _point_segment_d2
    if _KERNELS is None:
        one = raycast._kernel()
        if one is None:
            return None
        import numba

        # The batched caster calls the single caster's own compiled kernel, so each robot's
        # ranges are computed by the same machine code as a one-by-one run's.
        _CAST_ONE = one
        jit = numba.njit(cache=True, nogil=True)
        _point_segment_d2 = jit(_point_segment_d2)  # numba resolves the kernels' globals at compile time
        _KERNELS = (jit(_cast_many_loops), jit(_near_many_loops))
    return _KERNELS


def cast_many(
    caster: raycast.RayCaster, x: np.ndarray, y: np.ndarray, angles: np.ndarray, max_range: float
) -> np.ndarray:
    """`caster.cast` for each robot: row k holds the ranges from (x[k], y[k]) along angles[k]."""
    out = np.empty(angles.shape)
    kernels = _kernels() if caster.compiled else None
    if kernels is None:
        for k in range(len(x)):
            out[k] = caster.cast(float(x[k]), float(y[k]), angles[k], max_range)
        return out
    s = caster.s
    kernels[0](x, y, np.ascontiguousarray(angles), float(max_range), s.ax, s.ay, s.dx, s.dy, out)
    return out


def near_many(
    segments: raycast.Segments, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray, reach: float
) -> np.ndarray | None:
    """Which moves (x0, y0) -> (x1, y1) pass within `reach` of a static segment; None uncompiled.

    Conservative: rounding can only add robots, never drop one within `reach`.
    """
    kernels = _kernels()
    if kernels is None:
        return None
    out = np.empty(len(x0), dtype=np.bool_)
    s = segments
    kernels[1](x0, y0, x1, y1, float(reach), s.ax, s.ay, s.dx, s.dy, out)
    return out
