"""Optimal-path oracle: the length of the shortest collision-free path, to score runs against.

Two worlds are covered:

- `grid_shortest_path`: 8-connected grids with the MovingAI benchmark convention
  (N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", IEEE TCIAIG 4(2), 2012):
  orthogonal moves cost 1, diagonal moves sqrt(2), and a diagonal move is allowed only
  when both orthogonal cells it cuts past are passable (no corner cutting);
- `polygon_shortest_path`: a disc robot among polygon obstacles inside a walled
  rectangle, solved as a point among obstacles inflated by the radius (visibility graph).
"""

from __future__ import annotations

import heapq
import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from opnav.core.errors import WorldError

__all__ = ["PathResult", "grid_shortest_path", "path_length", "polygon_shortest_path"]

SQRT2 = math.sqrt(2.0)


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


# ======================================================================= grid (MovingAI)


def _grid_cell(grid: np.ndarray, cell: Sequence[int], label: str) -> tuple[int, int]:
    """Validate a (x=column, y=row) cell: integer, inside the grid and passable."""
    try:
        x, y = (operator.index(c) for c in cell)
    except (TypeError, ValueError):
        raise WorldError(f"{label} must be two integer cell coordinates (x, y), got {cell!r}") from None
    height, width = grid.shape
    if not (0 <= x < width and 0 <= y < height):
        raise WorldError(f"{label} ({x}, {y}) is outside the {width}x{height} grid")
    if not grid[y, x]:
        raise WorldError(f"{label} ({x}, {y}) is on a blocked cell")
    return x, y


def grid_shortest_path(passable: np.ndarray, start: Sequence[int], goal: Sequence[int]) -> PathResult:
    """Shortest 8-connected path on a grid, by A* with the octile-distance heuristic.

    `passable[y, x]` is True for free cells; `start` and `goal` are (x=column, y=row) as
    in MovingAI `.scen` files. Moves follow the MovingAI convention: cost 1 orthogonally,
    sqrt(2) diagonally, and a diagonal move only when both orthogonal cells it cuts past
    are free. The returned path lists the visited cells, start and goal included; the
    length is counted as (orthogonal moves) + sqrt(2) * (diagonal moves), so it does not
    carry the rounding of a running sum. Raises `WorldError` if start or goal is outside
    the grid or on a blocked cell.
    """
    grid = np.asarray(passable, dtype=bool)
    if grid.ndim != 2:
        raise WorldError(f"a grid must be a 2-D array, got shape {grid.shape}")
    sx, sy = _grid_cell(grid, start, "start")
    gx, gy = _grid_cell(grid, goal, "goal")
    if (sx, sy) == (gx, gy):
        return PathResult(length=0.0, path=((sx, sy),))

    height, width = grid.shape
    stride = width + 2
    # A blocked border of one cell lets neighbour look-ups skip bounds checks; plain
    # Python lists index far faster than numpy scalars in the inner loop.
    free = np.pad(grid, 1, constant_values=False).ravel().tolist()
    ys, xs = np.divmod(np.arange((height + 2) * stride), stride)
    dx = np.abs(xs - (gx + 1))
    dy = np.abs(ys - (gy + 1))
    heuristic = (np.maximum(dx, dy) + (SQRT2 - 1.0) * np.minimum(dx, dy)).tolist()

    source = (sy + 1) * stride + sx + 1
    target = (gy + 1) * stride + gx + 1
    orthogonal = (1, -1, stride, -stride)
    # Each diagonal step with the two orthogonal steps it cuts past.
    diagonal = tuple((ox + oy, ox, oy) for ox in (1, -1) for oy in (stride, -stride))

    size = len(free)
    cost = [math.inf] * size
    parent = [-1] * size
    closed = bytearray(size)
    cost[source] = 0.0
    # Entries are (f, -g, cell): among equal f, the deeper node first (fewer expansions).
    heap = [(heuristic[source], -0.0, source)]
    push, pop = heapq.heappush, heapq.heappop
    while heap:
        _, neg_g, cell = pop(heap)
        if closed[cell]:
            continue
        if cell == target:
            break
        closed[cell] = 1
        g = -neg_g
        step = g + 1.0
        for offset in orthogonal:
            nxt = cell + offset
            if free[nxt] and step < cost[nxt]:
                cost[nxt] = step
                parent[nxt] = cell
                push(heap, (step + heuristic[nxt], -step, nxt))
        step = g + SQRT2
        for offset, ox, oy in diagonal:
            nxt = cell + offset
            if free[nxt] and free[cell + ox] and free[cell + oy] and step < cost[nxt]:
                cost[nxt] = step
                parent[nxt] = cell
                push(heap, (step + heuristic[nxt], -step, nxt))
    else:
        return UNREACHABLE

    cells = [target]
    while cells[-1] != source:
        cells.append(parent[cells[-1]])
    cells.reverse()
    path = tuple((c % stride - 1, c // stride - 1) for c in cells)
    diagonal_moves = sum(1 for a, b in zip(path, path[1:]) if a[0] != b[0] and a[1] != b[1])
    length = (len(path) - 1 - diagonal_moves) + SQRT2 * diagonal_moves
    return PathResult(length=length, path=path)


# ======================================================================= polygons


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """z of (a - o) x (b - o): positive when o -> a -> b turns left."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _turn_sine(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Sine of the turn a -> b -> c (positive left), independent of the edge lengths."""
    return _cross(a, b, c) / (math.dist(a, b) * math.dist(b, c))


def _clean_polygon(vertices: Sequence[Sequence[float]], index: int, eps: float) -> np.ndarray:
    """An obstacle as a counter-clockwise (n, 2) array without repeated or collinear
    vertices; raises `WorldError` for fewer than three distinct vertices or no area."""
    try:
        pts = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise WorldError(f"obstacle {index}: vertices must be (x, y) number pairs") from None
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.isfinite(pts).all():
        raise WorldError(f"obstacle {index}: vertices must be finite (x, y) pairs")
    kept = [p for i, p in enumerate(pts) if math.dist(p, pts[i - 1]) > eps]
    # A vertex on the line through its neighbours adds nothing to the shape and would
    # stall ear clipping; drop such vertices until none is left.
    changed = True
    while changed and len(kept) >= 3:
        changed = False
        for i in range(len(kept)):
            a, b, c = kept[i - 1], kept[i], kept[(i + 1) % len(kept)]
            base = math.dist(a, c)
            if base <= eps or abs(_cross(a, b, c)) <= eps * base:
                del kept[i]
                changed = True
                break
    if len(kept) < 3:
        raise WorldError(f"obstacle {index}: needs at least three non-collinear vertices")
    poly = np.array(kept)
    _check_simple(poly, index, eps)
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    return poly if area > 0 else poly[::-1].copy()


def _check_simple(poly: np.ndarray, index: int, eps: float) -> None:
    """Raise `WorldError` if two non-adjacent edges of the polygon cross or touch.

    Ear clipping and the inner-seam logic assume a simple polygon; a bow tie would be
    triangulated into something meaningless without this check.
    """
    n = len(poly)
    a, b = poly, np.roll(poly, -1, axis=0)
    i, j = np.triu_indices(n, k=2)
    keep = (j - i) != n - 1  # edge n-1 is adjacent to edge 0
    i, j = i[keep], j[keep]
    if len(i) == 0:
        return
    p, q, u, v = a[i], b[i], a[j], b[j]

    def orient(o: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        return (s[:, 0] - o[:, 0]) * (t[:, 1] - o[:, 1]) - (s[:, 1] - o[:, 1]) * (t[:, 0] - o[:, 0])

    def point_segment(x: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        st = t - s
        f = np.clip(np.einsum("ij,ij->i", x - s, st) / np.einsum("ij,ij->i", st, st), 0.0, 1.0)
        return np.hypot(*(s + f[:, None] * st - x).T)

    crossing = (orient(p, q, u) * orient(p, q, v) < 0) & (orient(u, v, p) * orient(u, v, q) < 0)
    gap = np.minimum.reduce(
        [point_segment(p, u, v), point_segment(q, u, v), point_segment(u, p, q), point_segment(v, p, q)]
    )
    bad = np.flatnonzero(crossing | (gap <= eps))
    if len(bad):
        raise WorldError(f"obstacle {index} intersects itself (edges {i[bad[0]]} and {j[bad[0]]} meet)")


def _in_triangle(q: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, eps: float) -> bool:
    """Whether q lies inside or on the counter-clockwise triangle abc (within eps)."""
    for u, v in ((a, b), (b, c), (c, a)):
        if _cross(u, v, q) < -eps * math.dist(u, v):
            return False
    return True


def _triangulate(poly: np.ndarray, index: int, eps: float) -> list[list[int]]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon (vertex indices)."""
    remaining = list(range(len(poly)))
    triangles = []
    while len(remaining) > 3:
        m = len(remaining)
        for t in range(m):
            a, b, c = remaining[t - 1], remaining[t], remaining[(t + 1) % m]
            # A reflex tip is no ear, nor is a tip clipping has made flat: cutting it would
            # leave a vertex inside an edge of a later triangle, where the seam between
            # pieces could no longer be told from the outline. Another ear always exists.
            if _turn_sine(poly[a], poly[b], poly[c]) <= 1e-12:
                continue
            if any(_in_triangle(poly[q], poly[a], poly[b], poly[c], eps) for q in remaining if q not in (a, b, c)):
                continue
            triangles.append([a, b, c])
            del remaining[t]
            break
        else:
            raise WorldError(f"obstacle {index}: ear clipping found no ear to cut")
    triangles.append(remaining)
    return triangles


def _merge_convex(poly: np.ndarray, triangles: list[list[int]]) -> list[list[int]]:
    """Hertel-Mehlhorn: greedily drop diagonals whose removal keeps both sides convex,
    so a convex obstacle ends up as one piece and a non-convex one as few pieces."""
    pieces = [list(t) for t in triangles]
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                union = _merge_pair(poly, pieces[i], pieces[j])
                if union is not None:
                    pieces[i] = union
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return pieces


def _merge_pair(poly: np.ndarray, p: list[int], q: list[int]) -> list[int] | None:
    """The union of two counter-clockwise pieces sharing an edge, if it is convex."""
    p_edges = {(p[t], p[(t + 1) % len(p)]): t for t in range(len(p))}
    for t in range(len(q)):
        a, b = q[(t + 1) % len(q)], q[t]  # q has b -> a, so p must have a -> b
        if (a, b) in p_edges:
            break
    else:
        return None
    tp = p_edges[(a, b)]
    p_from_b = p[tp + 1 :] + p[: tp + 1]  # b ... a
    tq = q.index(a)
    q_from_a = q[tq:] + q[:tq]  # a ... b
    union = p_from_b + q_from_a[1:-1]
    n = len(union)
    if all(_turn_sine(poly[union[i - 1]], poly[union[i]], poly[union[(i + 1) % n]]) >= -1e-12 for i in range(n)):
        return union
    return None


def _convex_hull(points: np.ndarray, tol: float) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain), collinear points dropped."""
    pts = points[np.lexsort((points[:, 1], points[:, 0]))]
    hull: list[np.ndarray] = []
    for sweep in (pts, pts[::-1]):
        chain: list[np.ndarray] = []
        for p in sweep:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= tol:
                chain.pop()
            chain.append(p)
        hull.extend(chain[:-1])
    return np.array(hull)


def _arc_polygon(radius: float, segments: int) -> np.ndarray:
    """Offsets of the regular `segments`-gon circumscribing the circle of `radius`.

    Its edges touch the circle, so it contains the disc (conservative); the half-step
    phase puts edges, not vertices, facing the axes so that axis-aligned walls and edges
    are inflated by exactly `radius` when `segments` is a multiple of 4.
    """
    if radius == 0.0:
        return np.zeros((1, 2))
    angles = (np.arange(segments) + 0.5) * (2.0 * math.pi / segments)
    outer = radius / math.cos(math.pi / segments)
    return outer * np.column_stack((np.cos(angles), np.sin(angles)))


@dataclass
class _Pieces:
    """Convex inflated pieces, padded to a common vertex count for vectorised tests.

    `vertices[p, i]` are the counter-clockwise vertices (padding repeats vertex 0),
    `normals[p, i]` the unit outward normal of edge i and `offsets[p, i]` its line offset
    (a point x is strictly inside piece p when normals . x - offsets < 0 on every edge;
    padding uses normal 0 and offset 1 so it never separates). `owner[p]` is the obstacle
    a piece comes from; `seams` are the (a, b) end points of the inner diagonals.
    """

    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    counts: list[int]
    owner: list[int]
    seams: np.ndarray


def _inflate(polygons: list[np.ndarray], radius: float, segments: int, eps: float) -> _Pieces:
    """Decompose each obstacle into convex pieces and inflate each by the arc polygon."""
    arc = _arc_polygon(radius, segments)
    hulls, owner, seams = [], [], []
    tol = eps * eps
    for index, poly in enumerate(polygons):
        pieces = _merge_convex(poly, _triangulate(poly, index, eps))
        directed = {(p[t], p[(t + 1) % len(p)]) for p in pieces for t in range(len(p))}
        seams.extend((poly[a], poly[b]) for a, b in directed if a < b and (b, a) in directed)
        for piece in pieces:
            # Minkowski sum of two convex polygons = hull of all pairwise vertex sums.
            sums = (poly[piece][:, None, :] + arc[None, :, :]).reshape(-1, 2)
            hulls.append(_convex_hull(sums, tol))
            owner.append(index)
    size = max((len(h) for h in hulls), default=1)
    count = len(hulls)
    vertices = np.zeros((count, size, 2))
    normals = np.zeros((count, size, 2))
    offsets = np.ones((count, size))
    for p, hull in enumerate(hulls):
        n = len(hull)
        vertices[p, :n] = hull
        vertices[p, n:] = hull[0]
        edge = np.roll(hull, -1, axis=0) - hull
        normal = np.column_stack((edge[:, 1], -edge[:, 0]))
        normal /= np.hypot(normal[:, 0], normal[:, 1])[:, None]
        normals[p, :n] = normal
        offsets[p, :n] = np.einsum("ij,ij->i", normal, hull)
    seam_array = np.array(seams).reshape(-1, 2, 2)
    return _Pieces(vertices, normals, offsets, [len(h) for h in hulls], owner, seam_array)


def _point_polygon_distance(point: np.ndarray, poly: np.ndarray) -> tuple[float, bool]:
    """Distance from `point` to the boundary of `poly`, and whether it is inside."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    closest = a + t[:, None] * ab
    distance = float(np.hypot(*(closest - point).T).min())
    # Crossing number: count edges straddling the horizontal through the point.
    straddle = (a[:, 1] > point[1]) != (b[:, 1] > point[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (point[1] - a[:, 1]) * ab[:, 0] / ab[:, 1]
    inside = bool(np.count_nonzero(straddle & (x_cross > point[0])) % 2)
    return distance, inside


class _VisibilityGraph:
    """Nodes and a lazily evaluated visibility relation over the inflated obstacles."""

    def __init__(self, pieces: _Pieces, nodes: np.ndarray, wedges: np.ndarray, eps: float):
        self.pieces = pieces
        self.nodes = nodes
        # wedges[n] holds the neighbours of node n along the boundary of every piece it is
        # a vertex of, padded with the node itself (which constrains nothing).
        self.wedges = wedges
        self.eps = eps

    def neighbours(self, u: int, candidates: np.ndarray) -> np.ndarray:
        """The candidates joined to node u by a useful, collision-free segment."""
        if len(candidates) == 0:
            return candidates
        origin = self.nodes[u]
        delta = self.nodes[candidates] - origin
        length = np.hypot(delta[:, 0], delta[:, 1])
        # Zero-length segments (a start on an obstacle vertex) have no direction and
        # pass every test below, as they should: they cross nothing.
        direction = delta / np.where(length > 0.0, length, 1.0)[:, None]
        keep = self._tangent(origin[None], self.wedges[u][None], direction) & self._tangent(
            self.nodes[candidates], self.wedges[candidates], direction
        )
        candidates, direction, length = candidates[keep], direction[keep], length[keep]
        free = self._clear(origin, self.nodes[candidates], direction, length)
        return candidates[free]

    def _tangent(self, at: np.ndarray, wedge: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """Whether the line along `direction` through `at` leaves all the obstacle
        boundary next to `at` on one side (`at` and `wedge` broadcast against the rows
        of `direction`).

        A shortest path only bends at a convex corner of the obstacles and only leaves it
        along a supporting line, so segments failing this at either end can be skipped;
        at a vertex shared by two pieces of one obstacle it also rejects segments running
        along the seam between them.
        """
        rel = wedge - at[:, None, :]  # (T or 1, W, 2)
        side = direction[:, None, 0] * rel[..., 1] - direction[:, None, 1] * rel[..., 0]
        return (side >= -self.eps).all(axis=1) | (side <= self.eps).all(axis=1)

    def _clear(self, a: np.ndarray, b: np.ndarray, direction: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Whether each segment a -> b[t] misses the interior of every inflated piece.

        Separating-axis test against each convex piece: the segment is clear of a piece
        when both end points lie outside (or within eps of) one edge line of it, or when
        all of its vertices lie on one side (within eps) of the segment's line; grazing an
        edge or touching a vertex is thus free. Segments running along an inner seam of a
        non-convex obstacle (inside it, yet on the boundary of two pieces) are blocked too.
        """
        eps = self.eps
        pc = self.pieces
        side_a = np.einsum("pij,j->pi", pc.normals, a) - pc.offsets  # (P, E)
        side_b = np.einsum("pij,tj->tpi", pc.normals, b) - pc.offsets  # (T, P, E)
        separated = ((side_a >= -eps)[None] & (side_b >= -eps)).any(axis=2)
        normal = np.column_stack((-direction[:, 1], direction[:, 0]))
        rel = pc.vertices - a  # (P, V, 2)
        spread = np.einsum("pvj,tj->tpv", rel, normal)  # (T, P, V)
        separated |= (spread.max(axis=2) <= eps) | (spread.min(axis=2) >= -eps)
        clear = separated.all(axis=1)
        if len(pc.seams):
            rel0 = pc.seams[:, 0] - a
            rel1 = pc.seams[:, 1] - a
            off0 = normal @ rel0.T  # (T, S)
            off1 = normal @ rel1.T
            along0 = direction @ rel0.T
            along1 = direction @ rel1.T
            overlap = np.minimum(np.maximum(along0, along1), length[:, None]) - np.maximum(
                np.minimum(along0, along1), 0.0
            )
            on_seam = (np.abs(off0) <= eps) & (np.abs(off1) <= eps) & (overlap > eps)
            clear &= ~on_seam.any(axis=1)
        return clear


def polygon_shortest_path(
    obstacles: Sequence[Sequence[Sequence[float]]],
    bounds: Sequence[float],
    radius: float,
    start: Sequence[float],
    goal: Sequence[float],
    arc_segments: int = 16,
) -> PathResult:
    """Shortest collision-free path of a disc robot among polygon obstacles.

    `obstacles` are simple polygons (lists of (x, y) vertices in metres, either
    orientation, convex or not); `bounds = (xmin, ymin, xmax, ymax)` is a rectangle
    whose walls are obstacles too; `radius` is the robot's (0 for a point robot).

    Method: a disc's shortest paths are a point's shortest paths among the obstacles
    inflated by the radius (Minkowski sum with the disc), the rectangle shrunk by the
    radius. Each obstacle is cut into convex pieces (ear clipping, then Hertel-Mehlhorn
    merging) and each piece is inflated by the regular `arc_segments`-gon that
    *circumscribes* the disc, so the inflated obstacles contain the exact ones and no
    path ever comes closer than `radius` to an obstacle. The path is then the shortest
    in the visibility graph whose nodes are start, goal and the inflated vertices in free
    space, searched by A* with edges computed when a node is expanded. Touching or
    grazing an obstacle counts as free; so, for a point robot (radius 0) only, does the
    zero-width seam between two obstacles that share an edge (give one polygon instead).

    Accuracy: the k-gon lies between the disc of radius r and that of radius
    R = r / cos(pi / k), so the length is bracketed by the exact lengths for obstacles
    inflated by r and by R: exact(r) <= length <= exact(R). It thus converges to the
    exact length from above as `arc_segments` grows, with an error of the order of
    r * (1 / cos(pi / k) - 1) (about r * pi^2 / (2 k^2)) per corner the path wraps.
    Multiplying `arc_segments` by an integer never lengthens the path: the finer polygon's
    tangent lines include the coarser one's, so it lies inside it.
    The same approximation means a start or goal closer than R (but not r) to a corner
    can be refused; more arc segments help then.

    Raises `WorldError` naming the start or goal when it lies outside the shrunk bounds
    or inside an inflated obstacle, and for malformed input. An unreachable goal gives
    `PathResult(length=inf, path=())`.
    """
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise WorldError(f"bounds must be (xmin, ymin, xmax, ymax), got {bounds!r}") from None
    if not all(map(math.isfinite, (xmin, ymin, xmax, ymax))) or xmin >= xmax or ymin >= ymax:
        raise WorldError(f"bounds must be finite with xmin < xmax and ymin < ymax, got {bounds!r}")
    r = float(radius)
    if not (0.0 <= r < math.inf):
        raise WorldError(f"the robot radius must be finite and non-negative, got {radius!r}")
    segments = operator.index(arc_segments)
    if segments < 3:
        raise WorldError(f"arc_segments must be at least 3, got {arc_segments!r}")
    inner = (xmin + r, ymin + r, xmax - r, ymax - r)
    if inner[0] > inner[2] or inner[1] > inner[3]:
        raise WorldError(f"a robot of radius {r} does not fit inside the bounds {bounds!r}")
    # Tolerances scale with the world so that metres and millimetres behave alike.
    eps = 1e-9 * max(xmax - xmin, ymax - ymin)

    polygons = [_clean_polygon(poly, i, eps) for i, poly in enumerate(obstacles)]
    pieces = _inflate(polygons, r, segments, eps)
    points = [
        _free_point(p, label, inner, r, polygons, pieces, segments, eps)
        for label, p in (("start", start), ("goal", goal))
    ]
    if math.dist(points[0], points[1]) <= eps:
        return PathResult(length=0.0, path=((float(points[0][0]), float(points[0][1])),))

    nodes, wedges = _graph_nodes(pieces, points, inner, eps)
    graph = _VisibilityGraph(pieces, nodes, wedges, eps)
    parent = _astar(graph)
    if parent is None:
        return UNREACHABLE
    chain = [1]
    while chain[-1] != 0:
        chain.append(parent[chain[-1]])
    path = tuple((float(nodes[n, 0]), float(nodes[n, 1])) for n in reversed(chain))
    return PathResult(length=path_length(path), path=path)


def _free_point(
    point: Sequence[float],
    label: str,
    inner: tuple[float, float, float, float],
    radius: float,
    polygons: list[np.ndarray],
    pieces: _Pieces,
    segments: int,
    eps: float,
) -> np.ndarray:
    """Validate start or goal: inside the shrunk bounds and clear of inflated obstacles."""
    try:
        p = np.array([float(v) for v in point])
    except (TypeError, ValueError):
        raise WorldError(f"{label} must be an (x, y) pair, got {point!r}") from None
    if p.shape != (2,) or not np.isfinite(p).all():
        raise WorldError(f"{label} must be a finite (x, y) pair, got {point!r}")
    shown = f"{label} ({p[0]:g}, {p[1]:g})"
    if not (inner[0] - eps <= p[0] <= inner[2] + eps and inner[1] - eps <= p[1] <= inner[3] + eps):
        raise WorldError(f"{shown} is outside the bounds shrunk by the robot radius {radius:g}")
    for index, poly in enumerate(polygons):
        distance, inside = _point_polygon_distance(p, poly)
        if distance < radius - eps or (inside and distance > eps):
            raise WorldError(f"{shown} is inside obstacle {index} inflated by the robot radius {radius:g}")
    depth = (np.einsum("pij,j->pi", pieces.normals, p) - pieces.offsets).max(axis=1)
    hit = np.flatnonzero(depth < -eps)
    if len(hit):
        raise WorldError(
            f"{shown} is clear of obstacle {pieces.owner[hit[0]]} but inside its "
            f"{segments}-segment arc approximation; use more arc_segments"
        )
    return p


def _graph_nodes(
    pieces: _Pieces, points: list[np.ndarray], inner: tuple[float, float, float, float], eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Graph nodes (0 = start, 1 = goal, then free inflated vertices) and their wedges.

    A vertex strictly inside another piece or outside the shrunk bounds is never on a
    shortest path. Vertices shared by several pieces are merged into one node whose
    wedge gathers the boundary neighbours from all of them.
    """
    index: dict[tuple[float, float], int] = {}
    coords = [tuple(points[0]), tuple(points[1])]
    wedge_lists: list[list[np.ndarray]] = [[], []]
    for p, count in enumerate(pieces.counts):
        hull = pieces.vertices[p, :count]
        depth = (np.einsum("pij,vj->vpi", pieces.normals, hull) - pieces.offsets[None]).max(
            axis=2
        )  # (V, P): negative when strictly inside that piece
        buried = (depth < -eps).any(axis=1)
        for v in range(count):
            x, y = hull[v]
            if buried[v] or not (inner[0] - eps <= x <= inner[2] + eps and inner[1] - eps <= y <= inner[3] + eps):
                continue
            # Rounding makes the key for vertices computed along different pieces equal.
            key = (round(x, 9), round(y, 9))
            if key not in index:
                index[key] = len(coords)
                coords.append((x, y))
                wedge_lists.append([])
            wedge_lists[index[key]].extend((hull[v - 1], hull[(v + 1) % count]))
    nodes = np.array(coords)
    width = max(len(w) for w in wedge_lists)
    wedges = np.repeat(nodes[:, None, :], max(width, 1), axis=1)
    for n, wedge in enumerate(wedge_lists):
        if wedge:
            wedges[n, : len(wedge)] = wedge
    return nodes, wedges


def _astar(graph: _VisibilityGraph) -> list[int] | None:
    """A* from node 0 to node 1 with the straight-line heuristic; the parent of each
    reached node, or None when node 1 cannot be reached."""
    nodes = graph.nodes
    heuristic = np.hypot(*(nodes - nodes[1]).T)
    count = len(nodes)
    cost = np.full(count, math.inf)
    cost[0] = 0.0
    parent = [-1] * count
    closed = np.zeros(count, dtype=bool)
    heap = [(float(heuristic[0]), 0)]
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        if u == 1:
            return parent
        closed[u] = True
        candidates = graph.neighbours(u, np.flatnonzero(~closed))
        step = np.hypot(*(nodes[candidates] - nodes[u]).T)
        new_cost = cost[u] + step
        better = new_cost < cost[candidates]
        for v, c in zip(candidates[better].tolist(), new_cost[better].tolist()):
            cost[v] = c
            parent[v] = u
            heapq.heappush(heap, (c + float(heuristic[v]), v))
    return None
