"""Swept-disc clearance of a move against segments, compiled when numba is installed.

`clearance` sorts a move of a disc into a clear hit, a clear miss or one that passes within
a hair of touching, which an exact test (the arena's pymunk query) decides: the first part
of `opnav.plugins.arena.Arena.step`'s collision test. Kernels (the arena's batched step)
call `clearance_of` itself.
"""

from __future__ import annotations

import math

from opnav.core import compiled
from opnav.geometry import raycast


def point_segment_d2(px, py, ax, ay, dx, dy):  # pragma: no cover - compiled
    # Squared distance from P to the segment A + u D, u in [0, 1].
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else ((px - ax) * dx + (py - ay) * dy) / length2
    u = min(1.0, max(0.0, u))
    ex = ax + u * dx - px
    ey = ay + u * dy - py
    return ex * ex + ey * ey


def clearance_of(px, py, qx, qy, radius, band, ax, ay, dx, dy):  # pragma: no cover - compiled
    # -1 when the disc swept from P to Q clearly hits a segment (its path passes closer than
    # radius - band), +1 when it clearly misses (farther than radius + band from every
    # segment), 0 in between. Kernels may call it (their `Kernels` list `FORMULAS`).
    hit2 = (radius - band) ** 2 if radius > band else -1.0
    miss2 = (radius + band) ** 2
    mx, my = qx - px, qy - py
    # A segment farther than radius + band + |PQ| from P is clear of the whole move.
    far2 = (radius + band + 2.0 * math.sqrt(mx * mx + my * my)) ** 2
    best = math.inf
    for j in range(ax.shape[0]):
        if point_segment_d2(px, py, ax[j], ay[j], dx[j], dy[j]) > far2:
            continue
        bx, by = ax[j] + dx[j], ay[j] + dy[j]
        # A proper crossing: each segment's ends strictly on both sides of the other's line
        # (touching and collinear cases fall to the distances below).
        s1 = dx[j] * (py - ay[j]) - dy[j] * (px - ax[j])
        s2 = dx[j] * (qy - ay[j]) - dy[j] * (qx - ax[j])
        s3 = mx * (ay[j] - py) - my * (ax[j] - px)
        s4 = mx * (by - py) - my * (bx - px)
        if s1 * s2 < 0.0 and s3 * s4 < 0.0:
            return -1
        d2 = min(
            point_segment_d2(px, py, ax[j], ay[j], dx[j], dy[j]),
            point_segment_d2(qx, qy, ax[j], ay[j], dx[j], dy[j]),
            point_segment_d2(ax[j], ay[j], px, py, mx, my),
            point_segment_d2(bx, by, px, py, mx, my),
        )
        if d2 < best:
            best = d2
            if best < hit2:
                return -1
    return -1 if best < hit2 else (1 if best > miss2 else 0)


#: The functions kernels call: a module's `Kernels` that calls `clearance_of` lists them.
FORMULAS = (point_segment_d2, clearance_of)


def _clearance_loop(px, py, qx, qy, radius, band, seg):  # pragma: no cover - compiled
    return clearance_of(px, py, qx, qy, radius, band, seg[0], seg[1], seg[2], seg[3])


#: (_clearance_loop,) compiled, or None without numba (or with OPNAV_NO_NUMBA=1).
_kernels = compiled.Kernels(globals(), ["_clearance_loop"], formulas=FORMULAS)


def clearance(
    segments: raycast.Segments, x0: float, y0: float, x1: float, y1: float, radius: float, band: float
) -> int | None:
    """For the move (x0, y0) -> (x1, y1) of a disc of `radius`: -1 when it clearly hits a
    segment, +1 when it clearly misses every one, 0 when it passes within `band` of touching;
    None without numba.

    The segment-to-segment distance is taken in floating point, off by ~1e-15 m on arenas
    of metres: with a band far above that, "clearly" holds for any exact test.
    """
    kernels = _kernels()
    return None if kernels is None else kernels[0](x0, y0, x1, y1, radius, band, segments.rows)
