"""The grid walk of the ray caster against its brute force: the same distances, bit for bit.

Both test a segment with the same expression, and the walk keeps the brute force's minimum
(`SegmentGrid`), so the floats must be identical, not merely close: any difference means
the walk skipped the nearest segment or stopped early.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from opnav.core import compiled
from opnav.geometry import raycast
from opnav.geometry.raycast import RayCaster, Segments
from opnav.maps.grid import OccupancyGrid

if compiled.numba() is None:
    pytest.skip("the grid walk is compiled (the 'fast' extra, OPNAV_NO_NUMBA unset)", allow_module_level=True)


def map_segments(cells: int, density: float, seed: int, resolution: float = 1.0) -> tuple[Segments, float]:
    """The rectangle edges of a random occupancy map, its walls, and a few slanted triangles."""
    rng = np.random.default_rng(seed)
    grid = OccupancyGrid(rng.random((cells, cells)) < density, resolution)
    rows = [(*p[i], *p[(i + 1) % len(p)]) for p in grid.rectangles() for i in range(len(p))]
    size = cells * resolution
    rows += [(0, 0, size, 0), (size, 0, size, size), (size, size, 0, size), (0, size, 0, 0)]
    for _ in range(cells):  # slanted edges: bounding boxes larger than the segments
        x, y = rng.uniform(0, size, 2)
        pts = np.array([x, y]) + rng.uniform(-2, 2, (3, 2)) * resolution
        rows += [(*pts[i], *pts[(i + 1) % 3]) for i in range(3)]
    return Segments.from_endpoints(np.array(rows, dtype=float)), size


def rays(size: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Origins inside and outside the map, on cell corners, and angles along the axes and diagonals."""
    rng = np.random.default_rng(seed)
    xs, ys = rng.uniform(-2, size + 2, n), rng.uniform(-2, size + 2, n)
    xs[: n // 4], ys[: n // 4] = np.round(xs[: n // 4]), np.round(ys[: n // 4])  # on cell corners
    angles = rng.uniform(-math.pi, math.pi, (n, 16))
    angles[: n // 3] = np.round(angles[: n // 3] / (math.pi / 4)) * (math.pi / 4)  # axes and diagonals
    return xs, ys, angles


@pytest.mark.parametrize("cells, density, seed", [(16, 0.2, 0), (48, 0.1, 1), (96, 0.3, 2), (64, 0.02, 3)])
def test_grid_walk_gives_the_brute_force_distances_bit_for_bit(cells, density, seed):
    segments, size = map_segments(cells, density, seed, resolution=0.2 + seed * 0.4)
    walk, brute = RayCaster(segments, grid=True), RayCaster(segments, grid=False)
    assert walk.grid is not None and brute.grid is None
    xs, ys, angles = rays(size, 1500, seed + 10)
    for reach in (0.3, 5.25, 2 * size):  # within a cell, a few cells, the whole map
        got = walk.cast_many(xs, ys, angles, reach)
        want = brute.cast_many(xs, ys, angles, reach)
        assert got.tolist() == want.tolist()
        assert (got < reach).any() and (got == reach).any()
    for k in range(0, 1500, 97):  # one robot at a time: the same kernel
        assert walk.cast(xs[k], ys[k], angles[k], reach).tolist() == want[k].tolist()


def test_grid_walk_matches_pymunk_on_a_map_world():
    from opnav.maps.occupancy import grid_scenario
    from opnav.plugins.arena import Arena, ArenaConfig

    rng = np.random.default_rng(4)
    occupied = rng.random((40, 40)) < 0.15
    occupied[19:22, 19:22] = occupied[9:12, 29:32] = False  # around the start and the goal
    grid = OccupancyGrid(occupied, 1.0)
    scenario = grid_scenario(
        grid, name="t", source="t", start=grid.cell_centre((20, 20)), goal=grid.cell_centre((30, 10))
    )
    w = Arena(scenario, ArenaConfig())
    assert w.caster.grid is not None  # hundreds of segments: the walk is on by default
    checked = 0
    while checked < 200:
        x, y = rng.uniform(0.3, 39.7, 2)
        col, row = grid.cell_of((x, y))
        if occupied[row, col]:  # pymunk reports a cast from inside a shape differently
            continue
        checked += 1
        angles = rng.uniform(-math.pi, math.pi, 16)
        assert w.cast_rays(x, y, angles, 5.25) == pytest.approx(w.cast_rays_pymunk(x, y, angles, 5.25), abs=1e-9)


def test_few_segments_keep_the_brute_force():
    segments, _ = map_segments(2, 0.0, 0)
    assert len(segments) < raycast.GRID_MIN_SEGMENTS and RayCaster(segments).grid is None


def test_a_ring_over_a_table_of_layouts_reads_each_robot_as_its_own_caster_bit_for_bit():
    """Layouts with and without a grid, packed end to end: robot k's pose, read in its layout
    `which[k]`, gives the numbers of that layout's own ring."""
    casters = [
        RayCaster(map_segments(16, 0.2, 0)[0], grid=True),
        RayCaster(map_segments(2, 0.0, 1)[0], grid=False),
        RayCaster(map_segments(48, 0.1, 2)[0], grid=True),
    ]
    angles, groups = np.radians([90.0, 30.0, 0.0, -30.0, -90.0, 180.0]), ((0, 1), (2,), (3, 4))
    table = raycast.Layouts(casters)
    assert table.at[-1, 0] == sum(len(c.s) for c in casters)
    which = np.array([2, 0, 1, 0, 2, 1])
    ring = raycast.Ring(table, angles, groups, 0.25, 0.1, 5.0, which)
    rng = np.random.default_rng(5)
    ids = np.array([5, 0, 3, 1, 4, 2])  # robots in any order
    x, y, heading = rng.uniform(0, 10, (3, len(ids)))
    ranges, minima = ring.read_many(ids, x, y, heading)
    assert (ranges < 5.0).any()
    for k, robot in enumerate(ids.tolist()):
        own = casters[which[robot]].ring(angles, groups, 0.25, 0.1, 5.0)
        own.read(x[k], y[k], heading[k])
        assert ranges[k].tolist() == own.ranges.tolist() and minima[k].tolist() == own.minima.tolist()


def test_a_ring_casts_many_robots_of_one_layout_in_blocks_as_each_alone():
    """More robots than a block of lanes (`LANE_ROBOTS`), all in one layout without a grid:
    each robot's readings are those of the ring read at its pose alone."""
    caster = RayCaster(map_segments(3, 0.3, 6)[0], grid=False)
    angles, groups = np.radians([90.0, 30.0, 0.0, -30.0, -90.0, 180.0]), ((0, 1), (2,), (3, 4))
    ring = raycast.Ring(raycast.Layouts([caster]), angles, groups, 0.25, 0.1, 5.0, np.zeros(50, dtype=np.int64))
    n = 2 * raycast.LANE_ROBOTS + 5
    rng = np.random.default_rng(7)
    ids = rng.permutation(50)[:n]
    x, y, heading = rng.uniform(-1, 4, (3, n))
    ranges, minima = ring.read_many(ids, x, y, heading)
    assert (ranges < 5.0).any() and (ranges == 5.0).any()
    own = caster.ring(angles, groups, 0.25, 0.1, 5.0)
    for k in range(n):
        own.read(x[k], y[k], heading[k])
        assert ranges[k].tolist() == own.ranges.tolist() and minima[k].tolist() == own.minima.tolist()
