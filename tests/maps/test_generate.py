"""The generators of `opnav.maps.generate`: every layout solvable, reproducible from its seed,
and options that cannot be met refused in one line naming the option."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pytest

from opnav.core.errors import WorldError
from opnav.geometry.paths import UNREACHABLE
from opnav.geometry.polygons import distance_to_polygon
from opnav.maps import generate
from opnav.maps.generate import (
    CLEARANCE,
    GENERATORS,
    LayoutOptions,
    cells_world,
    maze_world,
    random_world,
    rooms_world,
)
from opnav.maps.load import oracle_path

RADIUS = 0.25


def draw(name: str, seed: int, **options) -> object:
    return GENERATORS[name](LayoutOptions(**options), np.random.default_rng(seed), RADIUS)


def layout(s) -> tuple:
    return (s.obstacles, s.start, s.goal, s.start_heading)


SMALL = {"size": (9.0, 7.0), "min_start_goal": 4.0}
"""A smaller arena than the default 14 x 10 m, for tests that draw many layouts (the exact
oracle takes about 0.3 s on a default random world)."""


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_every_drawn_layout_is_solvable_with_clear_distant_ends(name):
    for seed in range(50):
        s = draw(name, seed, **SMALL)
        assert oracle_path(s, RADIUS).reachable, (name, seed)
        assert math.dist(s.start, s.goal) >= 4.0
        w, h = s.size
        for x, y in (s.start, s.goal):
            assert min(x, y, w - x, h - y) >= CLEARANCE * RADIUS
            assert all(distance_to_polygon((x, y), poly) >= CLEARANCE * RADIUS for poly in s.obstacles)
        assert all(0 <= x <= w and 0 <= y <= h for poly in s.obstacles for x, y in poly)


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_same_seed_same_layout_other_seeds_differ(name):
    assert layout(draw(name, 3, **SMALL)) == layout(draw(name, 3, **SMALL))
    assert len({layout(draw(name, seed, **SMALL)) for seed in range(5)}) == 5


def test_random_polygons_do_not_overlap_and_cover_the_density():
    for seed in range(3):
        s = draw("random", seed, density=0.25, **SMALL)
        polys = [np.array(p) for p in s.obstacles]
        assert sum(generate._area(p) for p in polys) >= 0.25 * 9 * 7
        assert not any(generate._overlap(a, b) for a, b in combinations(polys, 2))
    assert len(draw("random", 0, count=7, **SMALL).obstacles) == 7
    assert draw("random", 0, density=0.0, **SMALL).obstacles == ()


def test_random_shapes_are_the_ones_asked_for():
    boxes = draw("random", 1, shapes=("box",), **SMALL).obstacles
    triangles = draw("random", 1, shapes=("triangle",), **SMALL).obstacles
    assert {len(p) for p in boxes} == {4} and {len(p) for p in triangles} == {3}
    assert {len(p) for p in draw("random", 1, shapes=("ngon",), **SMALL).obstacles} <= {5, 6, 7, 8}
    sizes = [
        max(math.dist(a, b) for a, b in combinations(p, 2))
        for p in draw("random", 2, sizes=(0.6, 0.9), **SMALL).obstacles
    ]
    assert min(sizes) > 0.6 * 0.8 and max(sizes) <= 0.9 + 1e-9


def test_a_maze_is_a_perfect_maze_of_corridors_the_robot_fits():
    passages = generate._carve(6, 4, np.random.default_rng(0))
    cells = {c for p in passages for c in p}
    assert len(passages) == 6 * 4 - 1 and len(cells) == 6 * 4  # a spanning tree: one route between two cells
    s = draw("maze", 0, corridor=1.0, wall=0.2)
    assert s.grid is not None and s.size == pytest.approx((13.0, 9.4))  # 11 x 8 cells of 1.2 m, less one wall


def test_cells_are_a_grid_of_the_cell_size_blocked_at_the_density():
    for seed in range(3):
        s = draw("cells", seed, size=(32.0, 32.0), density=0.1, cell=1.0, min_start_goal=10.0)
        assert s.grid is not None and s.grid.resolution == 1.0 and s.grid.occupied.shape == (32, 32)
        assert 0.05 <= s.grid.occupied.mean() <= 0.15
        assert s.solved is not None and s.solved[0] == RADIUS and s.solved[1] == oracle_path(s, RADIUS)
    assert not draw("cells", 0, density=0.0, **SMALL).obstacles


def test_rooms_have_a_door_in_every_wall_between_neighbours():
    s = draw("rooms", 0, rooms=(2, 1), door=1.0, wall=0.2)
    # One partition wall, one door cut into it: the wall is two rectangles.
    assert len(s.obstacles) == 2 and s.grid is not None


@pytest.mark.parametrize(
    ("generator", "options", "needle"),
    [
        (random_world, {"density": 0.7, "size": (6.0, 5.0)}, "world.density: 0.7 cannot be placed"),
        (random_world, {"count": 500, "size": (6.0, 5.0)}, "world.count: 500 cannot be placed"),
        (random_world, {"sizes": (1.0, 12.0)}, "world.sizes:"),
        (random_world, {"min_start_goal": 30.0}, "world.min_start_goal: 30 m does not fit"),
        (maze_world, {"corridor": 0.5}, "world.corridor: 0.5 m is too narrow"),
        (maze_world, {"size": (1.0, 1.0)}, "world.size:"),
        (rooms_world, {"door": 0.4}, "world.door: 0.4 m is too narrow"),
        (rooms_world, {"rooms": (20, 2)}, "world.rooms: 20 rooms do not fit"),
        (cells_world, {"cell": 0.4}, "world.cell: 0.4 m is too narrow"),
        (cells_world, {"size": (1.0, 1.0)}, "world.cell: a 1 x 1 m arena holds 1 cell"),
    ],
)
def test_options_that_cannot_be_met_are_one_line_naming_the_option(generator, options, needle):
    with pytest.raises(WorldError) as exc:
        generator(LayoutOptions(**options), np.random.default_rng(0), RADIUS)
    assert str(exc.value).startswith(needle) and "\n" not in str(exc.value)


def test_an_unsolvable_draw_is_redrawn_then_refused(monkeypatch):
    calls = []

    def never(scenario, radius):
        calls.append(scenario)
        return UNREACHABLE

    monkeypatch.setattr(generate, "oracle_path", never)
    with pytest.raises(
        WorldError, match=r"^world: no solvable rooms layout in 4 draws .*; widen world.door, .* raise world.tries$"
    ):
        rooms_world(LayoutOptions(tries=4), np.random.default_rng(0), RADIUS)
    assert len(calls) == 4 and len({c.start for c in calls}) == 4


@pytest.mark.parametrize(
    ("options", "needle"),
    [({"sizes": (2.0, 1.0)}, "sizes must be"), ({"size": (0.0, 5.0)}, "size must be"), ({"rooms": (0, 2)}, "rooms")],
)
def test_malformed_options_are_validation_errors(options, needle):
    with pytest.raises(ValueError, match=needle):
        LayoutOptions(**options)
