"""Exact ray casts against a world's static segments, over a uniform grid of cells when it pays.

A polygon world's static geometry (obstacle edges and walls) is read once from its pymunk
space into flat arrays of segments. Ray i from (x, y) along angle a_i hits segment j =
(p, p + d) where
    (x, y) + t (cos a_i, sin a_i) = p + u d,  t in [0, max_range], u in [0, 1],
solved by Cramer's rule; the distance is the smallest t over the segments.

Two kernels give the same numbers: a compiled one (numba, cached on disk, used when numba is
installed: `pip install 'opnav[fast]'`) and a numpy one. pymunk's own `segment_query_first`
stays the reference the tests compare both against (within 1e-9 m).

With many segments (an occupancy map's thousands of rectangle edges) the compiled caster
walks each ray through a uniform grid of cells (`SegmentGrid`, the traversal of J. Amanatides
and A. Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987), testing
each segment of a cell once and stopping after the first cell whose nearest hit lies before
the ray leaves it. Each test is the same expression as the brute-force loop's, and the hit
it keeps is the brute force's minimum (see `SegmentGrid`), so both give the same distances
bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pymunk

from opnav.core import compiled

GRID_MIN_SEGMENTS = 100
"""From this many segments the compiled caster walks the grid (fewer: every segment is
tested, which is faster for a room of a few dozen edges; docs/performance.md)."""

SEGMENTS_PER_CELL = 1.0
"""The grid has about one cell per this many segments (docs/performance.md)."""


@dataclass(frozen=True)
class Segments:
    """Static segments as one (4, n) array `rows`: start points (ax, ay) and directions (dx, dy)."""

    rows: np.ndarray

    ax = property(lambda self: self.rows[0], doc="start points' x")
    ay = property(lambda self: self.rows[1], doc="start points' y")
    dx = property(lambda self: self.rows[2], doc="directions' x")
    dy = property(lambda self: self.rows[3], doc="directions' y")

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
        return cls.from_endpoints(np.array(pts, dtype=float).reshape(-1, 4))

    @classmethod
    def from_endpoints(cls, arr: np.ndarray) -> Segments:
        """Segments from rows (x0, y0, x1, y1)."""
        return cls(np.ascontiguousarray([arr[:, 0], arr[:, 1], arr[:, 2] - arr[:, 0], arr[:, 3] - arr[:, 1]]))

    def __len__(self) -> int:
        return self.rows.shape[1]


@dataclass(frozen=True)
class SegmentGrid:
    """Square cells over the segments' bounding box; `items[start[c]:start[c + 1]]` are the
    segments whose bounding box, widened by `pad`, overlaps cell c = row * nx + col.

    Why the walk finds the brute force's minimum: every point of a segment lies in a cell
    that lists it (the widening covers the rounding of cell indices), and the cells a ray
    has visited cover it up to the distance at which it leaves the last one. So once the
    nearest hit so far lies more than `pad` before that distance, any segment not yet tested
    would be hit farther along: the minimum is found. Rounding errors of the distances are
    ~1e-16 of the map's size; `pad` is 1e-9 of it.
    """

    origin: tuple[float, float]
    cell: float
    nx: int
    ny: int
    pad: float
    start: np.ndarray  # int64, nx * ny + 1
    items: np.ndarray  # int64

    @classmethod
    def build(cls, s: Segments, per_cell: float = SEGMENTS_PER_CELL) -> SegmentGrid:
        x0s, x1s = np.minimum(s.ax, s.ax + s.dx), np.maximum(s.ax, s.ax + s.dx)
        y0s, y1s = np.minimum(s.ay, s.ay + s.dy), np.maximum(s.ay, s.ay + s.dy)
        size = max(float(x1s.max() - x0s.min()), float(y1s.max() - y0s.min()), 1e-300)
        pad = 1e-9 * size
        ox, oy = float(x0s.min()) - pad, float(y0s.min()) - pad
        w, h = float(x1s.max()) + pad - ox, float(y1s.max()) + pad - oy
        cell = max(math.sqrt(w * h * per_cell / len(s)), 1e-9 * size)
        nx, ny = int(w // cell) + 1, int(h // cell) + 1
        c0 = np.clip(((x0s - pad - ox) / cell).astype(np.int64), 0, nx - 1)
        c1 = np.clip(((x1s + pad - ox) / cell).astype(np.int64), 0, nx - 1)
        r0 = np.clip(((y0s - pad - oy) / cell).astype(np.int64), 0, ny - 1)
        r1 = np.clip(((y1s + pad - oy) / cell).astype(np.int64), 0, ny - 1)
        cells, owners = [], []
        for j in range(len(s)):
            rows, cols = np.mgrid[r0[j] : r1[j] + 1, c0[j] : c1[j] + 1]
            cells.append((rows * nx + cols).ravel())
            owners.append(np.full(cells[-1].size, j))
        cell_of, owner = np.concatenate(cells), np.concatenate(owners)
        order = np.argsort(cell_of, kind="stable")
        start = np.zeros(nx * ny + 1, dtype=np.int64)
        np.cumsum(np.bincount(cell_of, minlength=nx * ny), out=start[1:])
        return cls((ox, oy), cell, nx, ny, pad, start, owner[order].astype(np.int64))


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


# ---------------------------------------------------------------- compiled kernels
#
# `_rays_all` and `_rays_grid` fill best[i] (set to max_range by the caller) with the
# distance of ray i, from (x[i], y[i]) along (c[i], s[i]), to the first segment; the kernels
# below call them. A ray is a lane: `_rays_all` tests the rays of many poses (every beam of
# a block of robots) against each segment in one loop. `_rays_grid` walks the rays of one
# pose, (x[0], y[0]). `seg` holds the segments' rows (ax, ay, dx, dy), `grid` (origin x,
# origin y, cell, pad, nx, ny) as floats, `start`/`items` the cells' segments, `seen[j]` the
# last ray that tested segment j (seen[-1] counts the rays). Few arguments: a compiled call
# costs ~0.1 us per argument.

#: Robots whose beams `_ring_many` casts in one `_rays_all` loop (docs/performance.md).
LANE_ROBOTS = 16


def _rays_all(x, y, c, s, best, seg):  # pragma: no cover - compiled
    # Segments form the outer loop so the rays are the inner, vectorizable one (over the
    # lanes, whatever pose each ray starts from); the minimum over the hits does not depend
    # on their order.
    ax, ay, dx, dy = seg[0], seg[1], seg[2], seg[3]
    for j in range(ax.shape[0]):
        axj, ayj, dxj, dyj = ax[j], ay[j], dx[j], dy[j]
        for i in range(c.shape[0]):
            ox = axj - x[i]
            oy = ayj - y[i]
            num = ox * dyj - oy * dxj
            denom = c[i] * dyj - s[i] * dxj
            t = num / denom
            u = (ox * s[i] - oy * c[i]) / denom
            if (denom != 0.0) & (t >= 0.0) & (t < best[i]) & (u >= 0.0) & (u <= 1.0):
                best[i] = t


def _boundary(origin, index, cell, position, direction):  # pragma: no cover - compiled
    # Amanatides-Woo along one axis, for a ray in cell `index` moving by `direction`: the
    # step of the index, the distance to the next cell boundary, and between boundaries.
    if direction > 0.0:
        return 1, (origin + (index + 1) * cell - position) / direction, cell / direction
    if direction < 0.0:
        return -1, (origin + index * cell - position) / direction, -cell / direction
    return 0, np.inf, np.inf


def _rays_grid(xs, ys, c, s, best, seg, grid, start, items, seen):  # pragma: no cover - compiled
    ax, ay, dx, dy = seg[0], seg[1], seg[2], seg[3]
    x, y = xs[0], ys[0]
    gx, gy, cell, pad = grid[0], grid[1], grid[2], grid[3]
    nx, ny = int(grid[4]), int(grid[5])
    fx, fy = (x - gx) / cell, (y - gy) / cell
    if not ((0.0 <= fx < nx) & (0.0 <= fy < ny)):
        _rays_all(xs, ys, c, s, best, seg)  # outside the grid: every segment
        return
    for i in range(c.shape[0]):
        ci, si = c[i], s[i]
        seen[-1] += 1
        ray = seen[-1]
        col, row = int(fx), int(fy)
        step_c, next_c, delta_c = _boundary(gx, col, cell, x, ci)
        step_r, next_r, delta_r = _boundary(gy, row, cell, y, si)
        b = best[i]
        while True:
            k = row * nx + col
            for m in range(start[k], start[k + 1]):
                j = items[m]
                if seen[j] == ray:
                    continue
                seen[j] = ray
                ox = ax[j] - x
                oy = ay[j] - y
                num = ox * dy[j] - oy * dx[j]
                denom = ci * dy[j] - si * dx[j]
                t = num / denom
                u = (ox * si - oy * ci) / denom
                if (denom != 0.0) & (t >= 0.0) & (t < b) & (u >= 0.0) & (u <= 1.0):
                    b = t
            leave = min(next_c, next_r)
            if b < leave - pad:
                break
            if next_c < next_r:
                col += step_c
                next_c += delta_c
            else:
                row += step_r
                next_r += delta_r
            if (col < 0) | (col >= nx) | (row < 0) | (row >= ny):
                break
        best[i] = b


def _cast_loops(xs, ys, angles, max_range, seg, grid, start, items, seen, out):  # pragma: no cover - compiled
    # Row k: robot k's rays along angles[k]. An empty grid (nx = 0) tests every segment.
    n_rays = angles.shape[1]
    lanes = np.empty((5, n_rays))
    c, s, best, x, y = lanes[0], lanes[1], lanes[2], lanes[3], lanes[4]
    for k in range(xs.shape[0]):
        for i in range(n_rays):
            c[i] = math.cos(angles[k, i])
            s[i] = math.sin(angles[k, i])
            best[i] = max_range
            x[i], y[i] = xs[k], ys[k]
        if grid[4] > 0.0:
            _rays_grid(x, y, c, s, best, seg, grid, start, items, seen)
        else:
            _rays_all(x, y, c, s, best, seg)
        for i in range(n_rays):
            out[k, i] = best[i]


def _aim(x, y, heading, spec, lanes, at):  # pragma: no cover - compiled
    # A sonar ring's rays from the pose (x, y, heading) as the lanes at .. at + n of
    # `lanes` (rows cos, sin, best, x, y): best starts at max_range + radius, a ray's
    # reach from the centre; spec[3:6] = (radius, min_range, max_range), spec[6:] the
    # beams' distinct angles, one ray each.
    reach = spec[5] + spec[3]
    for i in range(spec.shape[0] - 6):
        a = heading + spec[6 + i]
        lanes[0, at + i] = math.cos(a)
        lanes[1, at + i] = math.sin(a)
        lanes[2, at + i] = reach
        lanes[3, at + i], lanes[4, at + i] = x, y


def _readings(best, spec, beams, ranges, minima):  # pragma: no cover - compiled
    # Each beam's reading from its ray's distance from the centre, best[beams[1, i]]: the
    # distance from the rim clipped to [min_range, max_range] (ranges[i]), and minima[g] the
    # least reading of the beams in group g (beams[0, i]; -1: in no group).
    r, lo, hi = spec[3], spec[4], spec[5]
    group = beams[0]
    for g in range(minima.shape[0]):
        minima[g] = np.inf
    for i in range(ranges.shape[0]):
        v = best[beams[1, i]] - r
        v = lo if v < lo else (hi if v > hi else v)
        ranges[i] = v
        g = group[i]
        if g >= 0 and v < minima[g]:
            minima[g] = v


def _ring_loop(spec, beams, seg, grid, start, items, seen, buf, minima):  # pragma: no cover - compiled
    # A sonar ring read at the pose spec[0:3] = (x, y, heading) (`_aim`): each ray is cast
    # from the centre to max_range + radius; buf[5] gets the beams' readings and minima the
    # groups' least (`_readings`); buf[0:5] holds the rays' lanes.
    n = spec.shape[0] - 6
    _aim(spec[0], spec[1], spec[2], spec, buf, 0)
    c, s, best, x, y = buf[0, :n], buf[1, :n], buf[2, :n], buf[3, :n], buf[4, :n]
    if grid[4] > 0.0:
        _rays_grid(x, y, c, s, best, seg, grid, start, items, seen)
    else:
        _rays_all(x, y, c, s, best, seg)
    _readings(best, spec, beams, buf[5, : beams.shape[1]], minima)


def _ring_many(
    ids, which, xs, ys, headings, spec, beams, seg, grids, start, items, seen, at, buf, minima, ranges, mins
):  # pragma: no cover - compiled
    # _ring_loop for many poses: row k of ranges and mins for the pose (xs[k], ys[k],
    # headings[k]) of robot ids[k], in its layout l = which[ids[k]] of a `Layouts` (the
    # arrays seg ... seen packed end to end, layout l's slices starting at row l of `at`).
    # Consecutive robots in one layout without a grid are cast together, up to
    # buf.shape[1] // n of them (the lanes of buf[0:5], `_rays_all`); on a grid, one by one.
    n = spec.shape[0] - 6
    k = 0
    while k < xs.shape[0]:
        w = which[ids[k]]
        s0, c0, i0, n0 = at[w, 0], at[w, 1], at[w, 2], at[w, 3]
        s1, c1, i1, n1 = at[w + 1, 0], at[w + 1, 1], at[w + 1, 2], at[w + 1, 3]
        if grids[w, 4] > 0.0:
            spec[0], spec[1], spec[2] = xs[k], ys[k], headings[k]
            _ring_loop(spec, beams, seg[:, s0:s1], grids[w], start[c0:c1], items[i0:i1], seen[n0:n1], buf, minima)
            for i in range(ranges.shape[1]):
                ranges[k, i] = buf[5, i]
            for g in range(mins.shape[1]):
                mins[k, g] = minima[g]
            k += 1
            continue
        end = k
        while end < xs.shape[0] and end - k < buf.shape[1] // n and which[ids[end]] == w:
            _aim(xs[end], ys[end], headings[end], spec, buf, (end - k) * n)
            end += 1
        m = (end - k) * n
        _rays_all(buf[3, :m], buf[4, :m], buf[0, :m], buf[1, :m], buf[2, :m], seg[:, s0:s1])
        for b in range(k, end):
            _readings(buf[2, (b - k) * n : (b - k + 1) * n], spec, beams, ranges[b], mins[b])
        k = end


#: (cast, ring, ring for many poses), compiled; None without numba (or with OPNAV_NO_NUMBA=1).
_kernel = compiled.Kernels(
    globals(),
    ["_cast_loops", "_ring_loop", "_ring_many"],
    formulas=[_rays_all, _boundary, _rays_grid, _aim, _readings, _ring_loop],
)


class RayCaster:
    """Casts rays against fixed segments, with the compiled kernels when available.

    `grid` walks the rays through a `SegmentGrid`: None decides by the number of segments
    (`GRID_MIN_SEGMENTS`), True or False forces it (the grid needs the compiled kernels).
    """

    def __init__(self, segments: Segments, grid: bool | None = None) -> None:
        self.s = segments
        kernels = _kernel()
        self.kernel, self._ring, self._ring_many = kernels if kernels is not None else (None, None, None)
        use_grid = kernels is not None and (len(segments) >= GRID_MIN_SEGMENTS if grid is None else grid)
        self.grid = SegmentGrid.build(segments) if use_grid else None
        g = self.grid
        self._grid = np.array([*g.origin, g.cell, g.pad, g.nx, g.ny]) if g else np.zeros(6)
        self._start = g.start if g else np.zeros(1, dtype=np.int64)
        self._items = g.items if g else np.zeros(0, dtype=np.int64)
        self._seen = np.zeros(len(segments) + 1, dtype=np.int64)
        self._x, self._y = np.empty(1), np.empty(1)
        if self.kernel is not None:
            self.cast(0.0, 0.0, np.zeros(1), 1.0)  # load or compile now, not inside a timed episode

    @property
    def compiled(self) -> bool:
        return self.kernel is not None

    def _args(self) -> tuple:
        return self.s.rows, self._grid, self._start, self._items, self._seen

    def cast(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Distance along each absolute angle to the first segment, capped at `max_range`."""
        if self.kernel is None:
            return _cast_numpy(x, y, np.cos(angles), np.sin(angles), max_range, self.s)
        self._x[0], self._y[0] = x, y
        out = np.empty((1, len(angles)))
        self.kernel(self._x, self._y, angles.reshape(1, -1), float(max_range), *self._args(), out)
        return out[0]

    def cast_many(self, xs: np.ndarray, ys: np.ndarray, angles: np.ndarray, max_range: float) -> np.ndarray:
        """`cast` for many robots at once: row k from (xs[k], ys[k]) along angles[k]."""
        if self.kernel is None:
            return np.array(
                [self.cast(float(x), float(y), a, max_range) for x, y, a in zip(xs, ys, angles, strict=True)]
            ).reshape(angles.shape)
        out = np.empty(angles.shape)
        xs, ys = np.ascontiguousarray(xs, float), np.ascontiguousarray(ys, float)
        self.kernel(xs, ys, np.ascontiguousarray(angles, float), float(max_range), *self._args(), out)
        return out

    def ring(self, angles: np.ndarray, groups: tuple[tuple[int, ...], ...], radius: float, lo: float, hi: float):
        """A `Ring` of beams at `angles` (relative to the heading) read through this caster,
        or None without the compiled kernels."""
        return None if self._ring is None else Ring(Layouts([self]), angles, groups, radius, lo, hi)


class Layouts:
    """The segments and cell grids of several casters, packed end to end for the kernels
    that give each robot its own layout: layout l (the caster `casters[l]`) is the slices
    from row l to row l + 1 of `at`, whose columns are the offsets into the segments'
    columns, the cells' `start`, the cells' `items` and the `seen` marks (its ray count last).
    `args` holds the packed arrays and `at`, in the order the kernels take them."""

    def __init__(self, casters: Sequence[RayCaster]) -> None:
        self.pack(casters)

    def pack(self, casters: Sequence[RayCaster]) -> None:
        """Make `casters` the layouts; the arrays are replaced, so kernels read `args` anew."""
        self.casters = list(casters)
        parts = [c._args() for c in self.casters]
        sizes = [(rows.shape[1], len(start), len(items), len(seen)) for rows, _, start, items, seen in parts]
        self.at = np.zeros((len(parts) + 1, 4), dtype=np.int64)
        np.cumsum(np.array(sizes, dtype=np.int64), axis=0, out=self.at[1:])
        if len(parts) == 1:  # the caster's own arrays: a shared layout is not copied
            rows, grid, start, items, seen = parts[0]
            self.args = (rows, grid[None], start, items, seen, self.at)
        else:
            columns = list(zip(*parts, strict=True))
            seg = np.ascontiguousarray(np.concatenate(columns[0], axis=1))
            self.args = (seg, np.stack(columns[1]), *(np.concatenate(c) for c in columns[2:]), self.at)

    @property
    def nbytes(self) -> int:
        """The bytes of the packed arrays."""
        return sum(a.nbytes for a in self.args)


class Ring:
    """A sonar ring's reading in one compiled call, into preallocated buffers: each beam's
    distance from the rim, clipped to [lo, hi] (`ranges`), and each group's minimum
    (`minima`) (Sec. III-A). `read` reads the first of `layouts`; `read_many` reads robot
    k's pose in its layout `which[k]` (without `which`, every pose in the first)."""

    def __init__(
        self,
        layouts: Layouts,
        angles,
        groups,
        radius: float,
        lo: float,
        hi: float,
        which: np.ndarray | None = None,
    ) -> None:
        n = len(angles)
        first = layouts.casters[0]
        self._kernel, self._many, self._args = first._ring, first._ring_many, first._args()
        self._layouts, self._which = layouts, which
        # One ray per distinct angle (the Pioneer ring mounts two sonars at 90 degrees and
        # two at -90: the same ray, the same reading); beams[1, i] is beam i's ray.
        distinct, ray = np.unique(np.asarray(angles, dtype=float), return_inverse=True)
        self._spec = np.array([0.0, 0.0, 0.0, radius, lo, hi, *distinct])
        self._beams = np.stack([np.full(n, -1, dtype=np.int64), ray.astype(np.int64)])
        for g, members in enumerate(groups):
            self._beams[0, list(members)] = g  # a beam in two groups: the later one (sonar groups are disjoint)
        # rows: the rays' lanes (cos, sin, best, x, y), `LANE_ROBOTS` robots' worth, then
        # one pose's readings
        self._buf = np.empty((6, max(len(distinct) * LANE_ROBOTS, n)))
        self.ranges = self._buf[5, :n]
        self.minima = np.empty(len(groups))

    def read(self, x: float, y: float, heading: float) -> None:
        """Fill `ranges` and `minima` for the pose (x, y, heading)."""
        spec = self._spec
        spec[0], spec[1], spec[2] = x, y, heading
        self._kernel(spec, self._beams, *self._args, self._buf, self.minima)

    def read_many(
        self, ids: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """`read` at the poses of robots `ids` (float64 arrays): each pose's ranges (one row)
        and minima (one row)."""
        which = self._which
        if which is None:
            ids, which = np.zeros(len(x), dtype=np.int64), np.zeros(1, dtype=np.int64)
        ranges, minima = np.empty((len(x), len(self.ranges))), np.empty((len(x), len(self.minima)))
        args = (*self._layouts.args, self._buf, self.minima, ranges, minima)
        self._many(ids, which, x, y, heading, self._spec, self._beams, *args)
        return ranges, minima
