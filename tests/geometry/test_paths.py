"""The optimal-path oracle (grid A* and disc visibility graph) and `opnav oracle`."""

from __future__ import annotations

import json
import math
import time
from decimal import ROUND_HALF_EVEN, Decimal
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.commands.oracle import oracle
from opnav.core.errors import WorldError
from opnav.geometry.paths import PathResult, grid_shortest_path, path_length, polygon_shortest_path
from opnav.geometry.paths.result import remaining_along, rests
from opnav.maps.movingai import read_map, read_scen

MAPS = ("maze-32-32-2", "random-32-32-10", "room-32-32-4")


SQRT2 = math.sqrt(2.0)


def grid(rows: str) -> np.ndarray:
    """A passable array from rows of '.' (free) and '@' (blocked)."""
    return np.array([[ch == "." for ch in row] for row in rows.split()])


# ----------------------------------------------------------------------------- grid


def test_path_length() -> None:
    assert path_length([(0, 0), (3, 4), (3, 5)]) == 6.0
    assert path_length([(1, 1)]) == 0.0
    assert path_length([]) == 0.0


def test_remaining_along_a_polyline_is_the_offset_plus_the_rest_from_the_nearest_point() -> None:
    xs, ys = np.array([0.0, 4.0, 4.0]), np.array([0.0, 0.0, 3.0])  # 4 m east, then 3 m north
    rest = rests(xs, ys)
    np.testing.assert_allclose(rest, [7.0, 3.0, 0.0])

    def along(x, y, lo=0, hi=3):
        return remaining_along(xs, ys, rest, lo, hi, x, y)

    assert along(0.0, 0.0) == pytest.approx(7.0)
    assert along(1.0, 0.0) == pytest.approx(6.0)  # on the route: the rest of it
    assert along(1.0, -0.5) == pytest.approx(6.5)  # off it: plus the offset
    assert along(4.0, 3.0) == pytest.approx(0.0)
    # nearer the second leg than the first: measured from there, not through the corner
    assert along(3.5, 2.0) == pytest.approx(0.5 + 1.0)
    assert remaining_along(xs, ys, rests(xs[:1], ys[:1]), 0, 1, 3.0, 4.0) == pytest.approx(5.0)
    assert along(4.0, 4.0, lo=1) == pytest.approx(1.0)  # a polyline of vertices 1 and 2 of the arrays


def test_grid_straight_line() -> None:
    result = grid_shortest_path(np.ones((3, 6), bool), (0, 1), (5, 1))
    assert result.length == 5.0
    assert result.path == tuple((x, 1) for x in range(6))
    assert result.reachable


def test_grid_pure_diagonal() -> None:
    result = grid_shortest_path(np.ones((5, 5), bool), (0, 4), (4, 0))
    assert result.length == pytest.approx(4 * SQRT2, abs=1e-12)
    assert result.path == ((0, 4), (1, 3), (2, 2), (3, 1), (4, 0))


def test_grid_start_is_goal() -> None:
    assert grid_shortest_path(np.ones((2, 2), bool), (1, 0), (1, 0)) == PathResult(0.0, ((1, 0),))


def test_grid_mixed_moves_use_octile_distance() -> None:
    # 7 columns and 3 rows apart: 3 diagonal moves and 4 straight ones.
    result = grid_shortest_path(np.ones((4, 8), bool), (0, 0), (7, 3))
    assert result.length == pytest.approx(4 + 3 * SQRT2, abs=1e-12)


def test_grid_no_corner_cutting() -> None:
    # The diagonal (0,0) -> (1,1) cuts past the blocked (1,0): it is not allowed, so the
    # path goes (0,0) -> (0,1) -> (1,1) with two unit moves.
    passable = grid(
        """
        .@
        ..
        """
    )
    result = grid_shortest_path(passable, (0, 0), (1, 1))
    assert result.length == 2.0
    assert result.path == ((0, 0), (0, 1), (1, 1))


def test_grid_diagonal_gap_between_two_blocks_is_closed() -> None:
    # Two cells touching only at a corner: the diagonal squeeze between them is blocked.
    passable = grid(
        """
        .@.
        @..
        ...
        """
    )
    assert grid_shortest_path(passable, (0, 0), (1, 1)) == PathResult(math.inf, ())


def test_grid_detour_around_wall() -> None:
    # Every diagonal shortcut round the wall would cut past one of its cells, so the
    # only shortest path is the 10 unit moves along the outside.
    passable = grid(
        """
        .....
        .@@@.
        ..@..
        """
    )
    result = grid_shortest_path(passable, (1, 2), (3, 2))
    assert result.length == 10.0
    assert result.path == ((1, 2), (0, 2), (0, 1), (0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (4, 1), (4, 2), (3, 2))


def test_grid_unreachable_goal() -> None:
    passable = grid(
        """
        ..@..
        ..@..
        ..@..
        """
    )
    result = grid_shortest_path(passable, (0, 0), (4, 2))
    assert result.length == math.inf
    assert result.path == ()
    assert not result.reachable


@pytest.mark.parametrize(
    ("start", "goal", "fragment"),
    [
        ((1, 0), (0, 0), r"start \(1, 0\) is on a blocked cell"),
        ((0, 0), (1, 0), r"goal \(1, 0\) is on a blocked cell"),
        ((2, 0), (0, 0), r"start \(2, 0\) is outside the 2x2 grid"),
        ((0, 0), (0, -1), r"goal \(0, -1\) is outside the 2x2 grid"),
        ((0.5, 0), (0, 0), r"start must be two integer cell coordinates"),
    ],
)
def test_grid_bad_ends(start, goal, fragment) -> None:
    with pytest.raises(WorldError, match=fragment):
        grid_shortest_path(grid(".@ .."), start, goal)


@pytest.mark.parametrize("name", MAPS)
def test_grid_matches_every_published_scenario(movingai: Path, name: str) -> None:
    grid_map = read_map(movingai / f"{name}.map")
    scenarios = read_scen(movingai / f"{name}-random-1.scen")
    began = time.perf_counter()
    wrong = []
    for sc in scenarios:
        result = grid_shortest_path(grid_map.passable, sc.start, sc.goal)
        if abs(result.length - sc.optimal_length) > 1e-6:
            wrong.append((sc, result.length))
    elapsed = time.perf_counter() - began
    assert not wrong, wrong[:5]
    assert elapsed < 30.0, f"{len(scenarios)} scenarios took {elapsed:.1f} s"


@pytest.mark.parametrize("name", MAPS)
def test_published_lengths_use_a_nine_decimal_sqrt2(movingai: Path, name: str) -> None:
    # Why the published lengths differ from ours by up to ~1e-8 rather than the 5e-9 of
    # 8-decimal rounding: they are a + b * 1.414213562 rounded to 8 decimals, a and b the
    # straight and diagonal moves (unique, sqrt(2) being irrational). The gap grows by
    # 3.7e-10 per diagonal move, far below the 1e-6 tolerance on maps of this size.
    grid_map = read_map(movingai / f"{name}.map")
    for sc in read_scen(movingai / f"{name}-random-1.scen"):
        path = grid_shortest_path(grid_map.passable, sc.start, sc.goal).path
        diagonal = sum(1 for a, b in pairwise(path) if a[0] != b[0] and a[1] != b[1])
        straight = len(path) - 1 - diagonal
        published = Decimal(straight) + Decimal(diagonal) * Decimal("1.414213562")
        assert float(published.quantize(Decimal("1e-8"), ROUND_HALF_EVEN)) == sc.optimal_length


# ----------------------------------------------------------------------------- polygons

SQUARE = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
BIG = (-10.0, -10.0, 10.0, 10.0)


def wrapped_length(start, corners, goal, radius: float) -> float:
    """Exact length of the path from `start` to `goal` wrapping, clockwise, circles of
    `radius` centred on the obstacle `corners`: two end tangents, the straight runs
    between consecutive circles (equal radii: as long as the centre distance) and
    radius times the total turning angle."""
    s, g = np.asarray(start, float), np.asarray(goal, float)
    c = np.asarray(corners, float)
    d_first, d_last = np.linalg.norm(c[0] - s), np.linalg.norm(g - c[-1])
    heading_in = math.atan2(*(c[0] - s)[::-1]) + math.asin(radius / d_first)
    heading_out = math.atan2(*(g - c[-1])[::-1]) - math.asin(radius / d_last)
    turn = (heading_in - heading_out) % (2 * math.pi)
    straight = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())
    return math.sqrt(d_first**2 - radius**2) + straight + math.sqrt(d_last**2 - radius**2) + radius * turn


def segment_distance(p, q, a, b) -> float:
    """Distance between segments pq and ab (0 when they cross)."""
    p, q, a, b = (np.asarray(v, float) for v in (p, q, a, b))

    def orient(o, u, v):
        return (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])

    if orient(p, q, a) * orient(p, q, b) < 0 and orient(a, b, p) * orient(a, b, q) < 0:
        return 0.0

    def point_segment(x, u, v):
        t = np.clip(np.dot(x - u, v - u) / max(np.dot(v - u, v - u), 1e-300), 0.0, 1.0)
        return float(np.linalg.norm(x - (u + t * (v - u))))

    return min(point_segment(p, a, b), point_segment(q, a, b), point_segment(a, p, q), point_segment(b, p, q))


def clearance(path, obstacles) -> float:
    """Smallest distance from the polyline to any obstacle edge."""
    return min(
        segment_distance(p, q, poly[i - 1], poly[i])
        for p, q in pairwise(path)
        for poly in obstacles
        for i in range(len(poly))
    )


def test_polygon_free_space_is_a_straight_line() -> None:
    result = polygon_shortest_path([], (0, 0, 10, 10), 0.5, (1, 1), (9, 4))
    assert result.length == pytest.approx(math.hypot(8, 3), abs=1e-12)
    assert result.path == ((1.0, 1.0), (9.0, 4.0))


def test_polygon_start_is_goal() -> None:
    result = polygon_shortest_path([SQUARE], BIG, 0.5, (5, 5), (5, 5))
    assert result == PathResult(0.0, ((5.0, 5.0),))


@pytest.mark.parametrize("segments", [4, 8, 16, 64, 256])
def test_polygon_square_brackets_exact_disc_path(segments: int) -> None:
    radius = 0.5
    start, goal = (-5.0, 0.0), (5.0, 0.0)
    result = polygon_shortest_path([SQUARE], BIG, radius, start, goal, arc_segments=segments)
    # Over (or under) the square: tangent, arc round (-1, 1), the top side, arc round
    # (1, 1), tangent. The circumscribing k-gon lies between the discs of radius r and
    # R = r / cos(pi / k), so the oracle is between the exact lengths for r and R.
    exact = wrapped_length(start, [(-1, 1), (1, 1)], goal, radius)
    outer = wrapped_length(start, [(-1, 1), (1, 1)], goal, radius / math.cos(math.pi / segments))
    assert exact - 1e-9 <= result.length <= outer + 1e-9
    assert result.path[0] == start and result.path[-1] == goal
    assert result.length == pytest.approx(path_length(result.path))
    assert clearance(result.path, [SQUARE]) >= radius - 1e-9


def test_polygon_square_converges_to_exact() -> None:
    exact = wrapped_length((-5, 0), [(-1, 1), (1, 1)], (5, 0), 0.5)
    errors = [
        polygon_shortest_path([SQUARE], BIG, 0.5, (-5, 0), (5, 0), arc_segments=k).length - exact for k in (8, 32, 128)
    ]
    assert errors[0] > errors[1] > errors[2] >= -1e-12
    assert errors[2] < 1e-4


def test_polygon_point_robot_is_exact() -> None:
    result = polygon_shortest_path([SQUARE], BIG, 0.0, (-5, 0), (5, 0))
    assert result.length == pytest.approx(2 * math.hypot(4, 1) + 2, abs=1e-12)
    assert result.path in (
        ((-5, 0), (-1, 1), (1, 1), (5, 0)),
        ((-5, 0), (-1, -1), (1, -1), (5, 0)),
    )


def test_polygon_point_robot_cannot_slip_along_an_inner_diagonal() -> None:
    # A square is cut into two triangles along a diagonal; a point robot travelling along
    # that diagonal would be inside the square.
    unit = [(0, 0), (1, 0), (1, 1), (0, 1)]
    result = polygon_shortest_path([unit], (-3, -3, 3, 3), 0.0, (-1, -1), (2, 2))
    assert result.length == pytest.approx(2 * math.sqrt(5), abs=1e-12)


def test_polygon_point_robot_cannot_slide_along_a_seam_in_line_with_edges() -> None:
    # An inverted T: the stem's base (1, 1)-(2, 1) is a seam between the convex pieces,
    # in line with the bar's top edges on which a point robot may slide. Sliding along
    # y = 1 from one side to the other would go through the stem: the way is under the bar.
    tee = [(0, 0), (4, 0), (4, 1), (2, 1), (2, 3), (1, 3), (1, 1), (0, 1)]
    result = polygon_shortest_path([tee], (-5, -5, 9, 9), 0.0, (-1, 1), (5, 1))
    assert result.length == pytest.approx(2 * SQRT2 + 4, abs=1e-12)
    grazing = polygon_shortest_path([tee], (-5, -5, 9, 9), 0.0, (-1, 1), (1, 1))
    assert grazing.length == pytest.approx(2.0, abs=1e-12)


def test_polygon_walls_are_obstacles() -> None:
    # A bar from the bottom wall to y = 8 in a 10 x 10 room: the robot goes over it.
    bar = [(4, 0), (6, 0), (6, 8), (4, 8)]
    radius = 0.25
    result = polygon_shortest_path([bar], (0, 0, 10, 10), radius, (1, 1), (9, 1))
    exact = wrapped_length((1, 1), [(4, 8), (6, 8)], (9, 1), radius)
    bound = wrapped_length((1, 1), [(4, 8), (6, 8)], (9, 1), radius / math.cos(math.pi / 16))
    assert exact - 1e-9 <= result.length <= bound + 1e-9
    # The shrunk walls close the way round a bar reaching y = 9.9.
    tall = [(4, 0), (6, 0), (6, 9.9), (4, 9.9)]
    assert not polygon_shortest_path([tall], (0, 0, 10, 10), radius, (1, 1), (9, 1)).reachable


def test_polygon_narrow_passage() -> None:
    # Two blocks leave a gap of 1 m at y in [4.5, 5.5] across the whole room.
    blocks = [[(4, 0), (6, 0), (6, 4.5), (4, 4.5)], [(4, 5.5), (6, 5.5), (6, 10), (4, 10)]]
    bounds = (0, 0, 10, 10)
    through = polygon_shortest_path(blocks, bounds, 0.4, (1, 5), (9, 5))
    assert through.length == pytest.approx(8.0, abs=1e-12)
    blocked = polygon_shortest_path(blocks, bounds, 0.6, (1, 5), (9, 5))
    assert blocked == PathResult(math.inf, ())
    assert not blocked.reachable


U_SHAPE = [(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)]


@pytest.mark.parametrize("orientation", [1, -1])
def test_polygon_non_convex_u_shape(orientation: int) -> None:
    # From inside the U's slot, out over the right arm, down its outer side, to below.
    obstacle = U_SHAPE[::orientation]
    start, goal = (1.5, 2.5), (1.5, -2.0)
    corners = [(2, 3), (3, 3), (3, 0)]
    point = polygon_shortest_path([obstacle], BIG, 0.0, start, goal)
    assert point.length == pytest.approx(math.hypot(0.5, 0.5) + 1 + 3 + 2.5, abs=1e-12)
    radius = 0.1
    disc = polygon_shortest_path([obstacle], BIG, radius, start, goal, arc_segments=32)
    exact = wrapped_length(start, corners, goal, radius)
    bound = wrapped_length(start, corners, goal, radius / math.cos(math.pi / 32))
    assert exact - 1e-9 <= disc.length <= bound + 1e-9
    assert clearance(disc.path, [U_SHAPE]) >= radius - 1e-9


def test_polygon_slot_too_narrow_for_the_disc() -> None:
    # The U's slot is 1 m wide: a disc of radius 0.6 cannot be in it at all.
    with pytest.raises(WorldError, match=r"^start \(1.5, 2.5\) is inside obstacle 0 inflated"):
        polygon_shortest_path([U_SHAPE], BIG, 0.6, (1.5, 2.5), (1.5, -2.0))


@pytest.mark.parametrize(
    ("start", "goal", "pattern"),
    [
        ((0.0, 0.0), (5, 5), r"^start \(0, 0\) is inside obstacle 0 inflated by the robot radius 0.5"),
        ((5, 5), (1.2, 0.0), r"^goal \(1.2, 0\) is inside obstacle 0 inflated"),
        ((-9.8, 0), (5, 5), r"^start \(-9.8, 0\) is outside the bounds shrunk by the robot radius"),
        ((5, 5), (5, 11), r"^goal \(5, 11\) is outside the bounds"),
        # 0.51 m from the corner (1, 1) along the diagonal: clear of the disc, but inside
        # the 4-gon circumscribing it, whose vertices reach 0.5 * sqrt(2) m.
        ((1.3606, 1.3606), (5, 5), r"^start .* inside its 4-segment arc approximation"),
    ],
)
def test_polygon_bad_ends(start, goal, pattern) -> None:
    segments = 4 if "arc" in pattern else 16
    with pytest.raises(WorldError, match=pattern):
        polygon_shortest_path([SQUARE], BIG, 0.5, start, goal, arc_segments=segments)


@pytest.mark.parametrize(
    ("obstacles", "bounds", "radius", "pattern"),
    [
        ([[(0, 0), (1, 1), (2, 2)]], BIG, 0.1, "obstacle 0: needs at least three non-collinear"),
        ([[(0, 0), (1, 0)]], BIG, 0.1, "obstacle 0: needs at least three"),
        (
            [[(0, 0), (2, 2), (2, 0), (0, 2)]],
            BIG,
            0.1,
            r"obstacle 0 intersects itself \(edges 0 and 2 meet\)",
        ),
        ([], (0, 0, 0, 1), 0.1, "bounds must be finite with xmin < xmax"),
        ([], (0, 0, 1, 1), 0.6, "does not fit inside the bounds"),
        ([], BIG, -1.0, "radius must be finite and non-negative"),
    ],
)
def test_polygon_bad_world(obstacles, bounds, radius, pattern) -> None:
    with pytest.raises(WorldError, match=pattern):
        polygon_shortest_path(obstacles, bounds, radius, (0.5, 0.5), (0.5, 0.5))


def star_world(seed: int, count: int = 11, vertices: int = 10) -> list[list[tuple[float, float]]]:
    """`count` random star-shaped (so simple, mostly non-convex) polygons in a 20 m room;
    they may overlap each other."""
    rng = np.random.default_rng(seed)
    world = []
    for centre in rng.uniform(3.0, 17.0, size=(count, 2)):
        # Jittered but with every angular gap below pi, so the polygon stays star-shaped.
        angles = (np.arange(vertices) + rng.uniform(0.0, 0.8, vertices)) * (2 * math.pi / vertices)
        radii = rng.uniform(0.4, 1.3, vertices)
        world.append(
            [(centre[0] + r * math.cos(a), centre[1] + r * math.sin(a)) for a, r in zip(angles, radii, strict=True)]
        )
    return world


@pytest.mark.parametrize("seed", range(4))
def test_polygon_random_worlds_keep_clearance_and_are_fast(seed: int) -> None:
    world = star_world(seed)
    radius = 0.3
    start, goal = (0.5, 0.5), (19.5, 19.5)
    began = time.perf_counter()
    result = polygon_shortest_path(world, (0, 0, 20, 20), radius, start, goal)
    elapsed = time.perf_counter() - began
    assert result.reachable
    assert clearance(result.path, world) >= radius - 1e-9
    assert result.length >= math.dist(start, goal)
    # 128 is a multiple of 16: the finer arc polygon lies inside the coarser one.
    fine = polygon_shortest_path(world, (0, 0, 20, 20), radius, start, goal, arc_segments=128)
    assert fine.length <= result.length + 1e-9
    assert elapsed < 2.0


def test_polygon_unreachable_goal_explores_everything_quickly() -> None:
    # The goal's corner is walled off: A* must expand the whole graph before giving up.
    world = [
        *star_world(0, count=9),
        [(17, 17), (20, 17), (20, 17.3), (17, 17.3)],
        [(17, 17), (17.3, 17), (17.3, 20), (17, 20)],
    ]
    began = time.perf_counter()
    result = polygon_shortest_path(world, (0, 0, 20, 20), 0.3, (0.5, 0.5), (19.5, 19.5))
    assert not result.reachable
    assert time.perf_counter() - began < 2.0


# ----------------------------------------------------------------------------- command


def opnav_oracle(*args: str):
    """`opnav oracle ARGS` as the `opnav` script runs it (errors are the CLI group's)."""
    return CliRunner().invoke(cli, ["oracle", *args])


@pytest.mark.parametrize("name", MAPS)
def test_command_checks_a_scenario_file(movingai: Path, name: str) -> None:
    scen = movingai / f"{name}-random-1.scen"
    count = len(read_scen(scen))
    result = opnav_oracle(str(movingai / f"{name}.map"), "--scen", str(scen))
    assert result.exit_code == 0, result.output
    assert result.output.splitlines()[-1] == f"{count}/{count} scenarios match"
    assert "bucket" in result.output


def test_command_verbose_lists_every_scenario(movingai: Path) -> None:
    scen = movingai / "maze-32-32-2-random-1.scen"
    result = opnav_oracle(str(movingai / "maze-32-32-2.map"), "--scen", str(scen), "-v")
    assert result.exit_code == 0
    lines = result.output.splitlines()
    assert sum(line.endswith(" ok") for line in lines) == len(read_scen(scen))


def test_command_reports_mismatches(tmp_path: Path) -> None:
    (tmp_path / "tiny.map").write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n")
    (tmp_path / "tiny.scen").write_text(
        "version 1\n0\ttiny.map\t3\t2\t0\t1\t2\t1\t4\n0\ttiny.map\t3\t2\t0\t0\t2\t0\t3\n"
    )
    result = opnav_oracle(str(tmp_path / "tiny.map"), "--scen", str(tmp_path / "tiny.scen"))
    assert result.exit_code == 1
    assert "MISMATCH" in result.output
    assert result.output.splitlines()[-1] == "1/2 scenarios match"


def test_command_single_path(tmp_path: Path) -> None:
    (tmp_path / "tiny.map").write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n")
    result = opnav_oracle(str(tmp_path / "tiny.map"), "--start", "0,1", "--goal", "2,1")
    assert result.exit_code == 0
    assert result.output.strip() == "tiny.map (0, 1) -> (2, 1): 4.00000000"


def test_json_gives_the_figures_of_the_table(movingai: Path) -> None:
    args = (str(movingai / "room-32-32-4.map"), "--scen", str(movingai / "room-32-32-4-random-1.scen"))
    table = opnav_oracle(*args)
    data = json.loads(opnav_oracle(*args, "--json").stdout)
    assert data["ok"] and data["matches"] == data["total"] == len(data["scenarios"]) > 0
    rows = table.output.splitlines()
    assert rows[-1] == f"{data['matches']}/{data['total']} scenarios match"
    shown = [[float(x) for x in row.split()] for row in rows[1:-1]]
    assert shown == [[b["bucket"], b["tasks"], b["matches"], float(f"{b['max_diff']:.1e}")] for b in data["buckets"]]
    first = data["scenarios"][0]
    assert abs(first["oracle"] - first["published"]) == pytest.approx(first["diff"]) and first["ok"]


def test_json_reports_mismatches_and_no_path_as_null(tmp_path: Path) -> None:
    (tmp_path / "tiny.map").write_text("type octile\nheight 2\nwidth 3\nmap\n.@.\n.@.\n")
    tasks = ["0\ttiny.map\t3\t2\t0\t0\t2\t0\t3", "0\ttiny.map\t3\t2\t0\t0\t0\t1\t2"]  # no path; a wrong length
    (tmp_path / "tiny.scen").write_text("version 1\n" + "\n".join(tasks) + "\n")
    result = opnav_oracle(str(tmp_path / "tiny.map"), "--scen", str(tmp_path / "tiny.scen"), "--json")
    assert result.exit_code == 1  # as the table: some scenarios do not match
    data = json.loads(result.stdout)
    blocked, wrong = data["scenarios"]
    assert blocked["oracle"] is None and blocked["diff"] is None and not blocked["ok"]
    assert wrong["oracle"] == 1.0 and wrong["diff"] == 1.0 and not wrong["ok"]
    assert data["buckets"] == [{"bucket": 0, "tasks": 2, "matches": 0, "max_diff": None}]
    assert not data["ok"] and data["matches"] == 0


def test_json_single_path(tmp_path: Path) -> None:
    (tmp_path / "tiny.map").write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n")
    result = opnav_oracle(str(tmp_path / "tiny.map"), "--start", "0,1", "--goal", "2,1", "--json")
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    assert data["reachable"] and data["length"] == 4.0 and data["start"] == [0, 1] and data["goal"] == [2, 1]


@pytest.mark.parametrize(
    "args",
    [
        ["{tmp}/absent.map", "--start", "0,0", "--goal", "1,1"],
        ["{tmp}/bad.map", "--start", "0,0", "--goal", "1,1"],
        ["{tmp}/tiny.map", "--scen", "{tmp}/absent.scen"],
        ["{tmp}/tiny.map", "--start", "1,1", "--goal", "0,0"],
    ],
)
def test_command_errors_are_one_line_exit_2(tmp_path: Path, args: list[str]) -> None:
    (tmp_path / "tiny.map").write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.@.\n")
    (tmp_path / "bad.map").write_text("type octile\nheight 2\nwidht 3\nmap\n")
    result = opnav_oracle(*(a.format(tmp=tmp_path) for a in args))
    assert result.exit_code == 2
    assert result.stdout == ""
    assert len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith("error: ")
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_command_needs_a_task() -> None:
    result = opnav_oracle("whatever.map")
    assert result.exit_code == 2
    assert "--scen" in result.output


def test_command_is_registered_through_the_hook() -> None:
    import click

    from opnav.commands.oracle import opnav_register_commands

    group = click.Group("opnav")
    opnav_register_commands(group)
    assert group.commands["oracle"] is oracle
