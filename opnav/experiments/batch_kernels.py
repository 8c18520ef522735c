"""Vectorized twins of the paper modules' scalar formulas, for `opnav.experiments.batch`.

Batched mode must give, seed for seed, the very numbers of a one-by-one run, so every twin
here reproduces its scalar original bit for bit, and `tests/experiments/test_batch.py` checks each one
against that original. Three rules make that hold:

- Arithmetic (+, -, *, /, min, max, comparisons) is IEEE-exact elementwise, in numpy as in
  Python, so twins use numpy for it, in the scalar code's order of operations.
- Transcendental functions are not: on a machine with AVX-512, numpy's `exp`, `cos`, ...
  differ from the C library's in the last bit, `math.hypot` is CPython's own algorithm and
  `math.remainder` has no numpy twin. `exact` therefore maps the very `math` function over
  the elements (for 64 robots that costs less than a chain of numpy calls).
- The totals a draw divides by are Python's `sum` of the weights, as in
  `opnav.plugins.boltzmann.draw` (`row_sums`: its left-to-right order before Python 3.12,
  `sum` itself from 3.12, which compensates).

Two numba kernels (compiled when numba is installed, like `opnav.geometry.raycast`) do the per-robot
geometry: `cast_many` is the ray caster's formula for many robots (checked against the
caster's own kernel), and `clearance_many` sorts moves into clear hits, clear misses and
the few that pass within a hair of touching, which pymunk decides.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from itertools import repeat

import numpy as np

from opnav.geometry import raycast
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
        return Percepts(
            *(a[keep] for a in (self.left, self.front, self.right, self.target_distance, self.target_bearing))
        )


def exact(fn: Callable[..., float], first: np.ndarray, *rest: np.ndarray | float) -> np.ndarray:
    """`fn` (a `math` function) applied elementwise, scalars in `rest` broadcast: the very
    numbers of the scalar code, which calls `fn`."""
    args = [first.ravel().tolist()] + [repeat(float(a)) if np.isscalar(a) else a.ravel().tolist() for a in rest]
    return np.fromiter(map(fn, *args), dtype=float, count=first.size).reshape(first.shape)


if sys.version_info >= (3, 12):

    def row_sums(rows: np.ndarray) -> np.ndarray:
        """Python's `sum` of each row: the total `draw` and `Boltzmann.probability` divide by.

        Python 3.12 sums floats with compensation, so its own `sum` is called.
        """
        return np.fromiter(map(sum, rows.tolist()), dtype=float, count=len(rows))

else:

    def row_sums(rows: np.ndarray) -> np.ndarray:
        """Python's `sum` of each row: the total `draw` and `Boltzmann.probability` divide by.

        Before 3.12, `sum` adds left to right, as the running sum `cumsum` does.
        """
        return np.cumsum(rows, axis=1)[:, -1]


def draw_rows(u: np.ndarray, weights: np.ndarray, totals: np.ndarray) -> np.ndarray:
    """`opnav.plugins.boltzmann.draw` for each row, given its uniform number `u` and its
    `row_sums` total: the first index whose running sum exceeds u * total, else the last."""
    threshold = u * totals
    acc = np.cumsum(weights, axis=1)  # the running sum, added left to right as draw adds it
    above = threshold[:, None] < acc
    return np.where(above.any(axis=1), above.argmax(axis=1), weights.shape[1] - 1)


def boltzmann_weights(values: np.ndarray, temperature: np.ndarray) -> np.ndarray:
    """`opnav.plugins.boltzmann._weights` per row: exp((Q - max Q) / T), eq. 9's numerators."""
    z = (values - values.max(axis=1, keepdims=True)) / temperature[:, None]
    return exact(math.exp, z)


def boltzmann_temperature(t: np.ndarray, t0: float, phi: float, t_min: float) -> np.ndarray:
    """`Boltzmann.select`'s T = max(t_min, T0 t^(-1/phi)) for integer clocks `t` (eq. 9)."""
    power = exact(pow, t.astype(float), -1.0 / phi)
    return np.maximum(t_min, t0 * power)


def gamma(p_now: np.ndarray, p_next: np.ndarray) -> np.ndarray:
    """`opnav.plugins.sigmoid_q.gamma` elementwise (eq. 8); needs p_now > 0."""
    with np.errstate(over="ignore"):  # a subnormal p_now: x is -inf, as in Python
        x = (p_now - p_next) / p_now
    return np.where(x < 700, 1.0 / (1.0 + exact(math.exp, np.minimum(x, 700.0))), 0.0)


def smoothness(headings: np.ndarray) -> float:
    """`opnav.core.metrics.smoothness` of a trajectory with these headings: sum |dheading|.

    The running sum is added left to right from 0.0, as the scalar loop adds it.
    """
    if len(headings) < 2:
        return 0.0
    return float(np.cumsum(np.abs(exact(math.remainder, np.diff(headings), math.tau)))[-1])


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


def _point_segment_d2(px, py, ax, ay, dx, dy):  # pragma: no cover - compiled
    # Squared distance from P to the segment A + u D, u in [0, 1].
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else ((px - ax) * dx + (py - ay) * dy) / length2
    u = min(1.0, max(0.0, u))
    ex = ax + u * dx - px
    ey = ay + u * dy - py
    return ex * ex + ey * ey


def _clearance_many_loops(x0, y0, x1, y1, radius, band, ax, ay, dx, dy, out):  # pragma: no cover - compiled
    # out[k]: -1 when the disc swept from (x0, y0) to (x1, y1) clearly hits a segment (its
    # path passes closer than radius - band), +1 when it clearly misses (farther than
    # radius + band from every segment), 0 in between.
    hit2 = (radius - band) ** 2 if radius > band else -1.0
    miss2 = (radius + band) ** 2
    for k in range(x0.shape[0]):
        px, py = x0[k], y0[k]
        qx, qy = x1[k], y1[k]
        mx, my = qx - px, qy - py
        # A segment farther than radius + band + |PQ| from P is clear of the whole move.
        far2 = (radius + band + 2.0 * math.sqrt(mx * mx + my * my)) ** 2
        best = math.inf
        for j in range(ax.shape[0]):
            if _point_segment_d2(px, py, ax[j], ay[j], dx[j], dy[j]) > far2:
                continue
            bx, by = ax[j] + dx[j], ay[j] + dy[j]
            # A proper crossing: each segment's ends strictly on both sides of the other's line
            # (touching and collinear cases fall to the distances below).
            s1 = dx[j] * (py - ay[j]) - dy[j] * (px - ax[j])
            s2 = dx[j] * (qy - ay[j]) - dy[j] * (qx - ax[j])
            s3 = mx * (ay[j] - py) - my * (ax[j] - px)
            s4 = mx * (by - py) - my * (bx - px)
            if s1 * s2 < 0.0 and s3 * s4 < 0.0:
                best = 0.0
                break
            d2 = min(
                _point_segment_d2(px, py, ax[j], ay[j], dx[j], dy[j]),
                _point_segment_d2(qx, qy, ax[j], ay[j], dx[j], dy[j]),
                _point_segment_d2(ax[j], ay[j], px, py, mx, my),
                _point_segment_d2(bx, by, px, py, mx, my),
            )
            if d2 < best:
                best = d2
                if best < hit2:
                    break
        out[k] = -1 if best < hit2 else (1 if best > miss2 else 0)


_KERNELS: tuple | None = None


def _kernels() -> tuple | None:
    """(clearance_many,) compiled, or None without numba (or with OPNAV_NO_NUMBA=1)."""
    global _KERNELS, _point_segment_d2
    if _KERNELS is None:
        if raycast._kernel() is None:
            return None
        import numba

        jit = numba.njit(cache=True, nogil=True, error_model="numpy")  # IEEE division, no checks
        # numba resolves the kernels' globals when it compiles them: the helper first.
        _point_segment_d2 = jit(getattr(_point_segment_d2, "py_func", _point_segment_d2))
        _KERNELS = (jit(_clearance_many_loops),)
    return _KERNELS


def clearance_many(
    segments: raycast.Segments,
    x0: np.ndarray,
    y0: np.ndarray,
    x1: np.ndarray,
    y1: np.ndarray,
    radius: float,
    band: float,
) -> np.ndarray | None:
    """For each move (x0, y0) -> (x1, y1) of a disc of `radius`: -1 when it clearly hits a
    segment, +1 when it clearly misses every one, 0 when it passes within `band` of touching;
    None without numba.

    The segment-to-segment distance is taken in floating point, off by ~1e-15 m on arenas
    of metres: with a band far above that, "clearly" holds for any exact test.
    """
    kernels = _kernels()
    if kernels is None:
        return None
    out = np.empty(len(x0), dtype=np.int8)
    s = segments
    kernels[0](x0, y0, x1, y1, float(radius), float(band), s.ax, s.ay, s.dx, s.dy, out)
    return out
