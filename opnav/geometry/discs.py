"""Ray casts against discs: what the sensors read of the moving obstacles (`opnav.plugins.movers`).

Ray i from p = (x, y) along u_i = (cos a_i, sin a_i) enters disc j (centre c_j, radius R_j)
at the smaller root of |p + t u_i - c_j| = R_j:

    t = u_i . d_j - sqrt((u_i . d_j)^2 - |d_j|^2 + R_j^2),  d_j = c_j - p,

where the square root is real and t >= 0 (the disc lies ahead); from inside a disc
(|d_j| <= R_j) the distance is 0. The static segments' casts are `opnav.geometry.raycast`'s.
"""

from __future__ import annotations

import numpy as np


def cast_discs(
    x: float, y: float, angles: np.ndarray, max_range: float, cx: np.ndarray, cy: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Distance from (x, y) along each absolute angle to the first disc it meets (the module
    doc), capped at `max_range`: one per angle."""
    dx, dy, radii = np.asarray(cx) - x, np.asarray(cy) - y, np.asarray(radii)
    near = np.hypot(dx, dy) - radii < max_range  # only these can be met within the range
    angles = np.asarray(angles, dtype=float)
    if not near.any():
        return np.full(angles.shape, float(max_range))
    dx, dy, radii = dx[near], dy[near], radii[near]
    along = np.cos(angles)[:, None] * dx + np.sin(angles)[:, None] * dy  # (rays, discs)
    outside = dx * dx + dy * dy - radii * radii
    square = along * along - outside
    t = along - np.sqrt(np.maximum(square, 0.0))
    t = np.where((square >= 0) & (t >= 0), t, np.inf)
    t = np.where(outside <= 0, 0.0, t)
    return np.minimum(t.min(axis=1), max_range)
