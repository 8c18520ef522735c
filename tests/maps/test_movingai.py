"""The MovingAI `.map` / `.scen` reader, on the shared benchmark maps and broken files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from opnav.core.errors import WorldError
from opnav.maps.movingai import GridMap, Scenario, read_map, read_scen

MAPS = ("maze-32-32-2", "random-32-32-10", "room-32-32-4")


GOOD_MAP = "type octile\nheight 3\nwidth 4\nmap\n.@..\nGSTW\n..O.\n"


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", MAPS)
def test_shared_maps_read_with_their_size(movingai: Path, name: str) -> None:
    grid = read_map(movingai / f"{name}.map")
    assert isinstance(grid, GridMap)
    assert grid.name == f"{name}.map"
    assert grid.passable.shape == (32, 32) == (grid.height, grid.width)
    assert grid.passable.dtype == bool
    assert 0 < grid.passable.sum() < 32 * 32


@pytest.mark.parametrize("name", MAPS)
def test_shared_scenarios_refer_to_their_map(movingai: Path, name: str) -> None:
    scenarios = read_scen(movingai / f"{name}-random-1.scen")
    assert len(scenarios) > 300
    grid = read_map(movingai / f"{name}.map")
    for sc in scenarios:
        assert sc.map_name == f"{name}.map"
        assert (sc.width, sc.height) == (32, 32)
        # x is the column, y the row: both ends are on passable cells.
        assert grid.passable[sc.start[1], sc.start[0]]
        assert grid.passable[sc.goal[1], sc.goal[0]]


def test_terrain_characters(tmp_path: Path) -> None:
    grid = read_map(write(tmp_path, "tiny.map", GOOD_MAP))
    expected = [
        [True, False, True, True],
        [True, True, False, False],
        [True, True, False, True],
    ]
    np.testing.assert_array_equal(grid.passable, expected)
    assert not grid.passable.flags.writeable


def test_trailing_blank_lines_and_crlf_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "crlf.map"
    path.write_bytes(GOOD_MAP.replace("\n", "\r\n").encode() + b"\r\n\r\n")
    assert read_map(path).passable.shape == (3, 4)


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        (GOOD_MAP.replace("type octile", "type square"), 1, "expected 'type octile'"),
        (GOOD_MAP.replace("width 4", "widht 4"), 3, "expected 'width W', got 'widht 4'"),
        (GOOD_MAP.replace("height 3", "height three"), 2, "expected 'height H'"),
        (GOOD_MAP.replace("\nmap\n", "\nmaps\n"), 4, "expected 'map'"),
        (GOOD_MAP.replace("GSTW", "GST"), 6, "expected a row of 4 characters, got 3"),
        (GOOD_MAP.replace("..O.", "..X."), 7, "unknown terrain character 'X' in column 2"),
        (GOOD_MAP.replace("..O.\n", ""), 7, "expected 3 map rows, the file ends after 2"),
        (GOOD_MAP + "....\n", 8, "expected 3 map rows, found more"),
        ("type octile\nheight 3\n", 3, "expected 'width W', got end of file"),
    ],
)
def test_broken_map_names_file_and_line(tmp_path: Path, text: str, line: int, fragment: str) -> None:
    path = write(tmp_path, "broken.map", text)
    with pytest.raises(WorldError) as info:
        read_map(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert fragment in message
    assert "\n" not in message


def test_binary_map_is_a_world_error(tmp_path: Path) -> None:
    path = tmp_path / "binary.map"
    path.write_bytes(b"type octile\n\xff\xfe")
    with pytest.raises(WorldError, match=r"binary\.map:2: not an ASCII text file"):
        read_map(path)


def test_a_missing_map_or_a_directory_is_one_line_naming_it(tmp_path: Path) -> None:
    """Was the raw OSError (`[Errno 2] No such file or directory: ...`, shown by `opnav oracle`)."""
    with pytest.raises(WorldError, match=r"absent\.map: not found$"):
        read_map(tmp_path / "absent.map")
    with pytest.raises(WorldError, match="is a directory"):
        read_scen(tmp_path)


SCEN = "version 1\n0\ttiny.map\t4\t3\t0\t0\t3\t2\t3.41421356\n\n7\tmaps/tiny.map\t4\t3\t3\t0\t0\t1\t0\n"


@pytest.mark.parametrize("version", ["version 1", "version 1.0"])
def test_scen_parsing(tmp_path: Path, version: str) -> None:
    path = write(tmp_path, "tiny.scen", SCEN.replace("version 1", version))
    assert read_scen(path) == [
        Scenario(0, "tiny.map", 4, 3, (0, 0), (3, 2), 3.41421356),
        Scenario(7, "maps/tiny.map", 4, 3, (3, 0), (0, 1), 0.0),
    ]


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        (SCEN.replace("version 1", "version 2"), 1, "expected 'version 1', got 'version 2'"),
        ("", 1, "expected 'version 1', got end of file"),
        (SCEN.replace("\t3.41421356", ""), 2, "expected 9 tab-separated fields, got 8"),
        (SCEN.replace("\t3\t2\t", "\t3\tx\t"), 2, "goal y must be a non-negative integer, got 'x'"),
        (SCEN.replace("\t3\t2\t", "\t4\t2\t"), 2, "goal (4, 2) is outside the 4x3 map"),
        (SCEN.replace("3.41421356", "long"), 2, "optimal length must be a finite non-negative number"),
        (SCEN.replace("\t0\n", "\t-1\n"), 4, "optimal length must be a finite non-negative number"),
        (SCEN.replace("7\tmaps", "7 maps"), 4, "expected 9 tab-separated fields, got 8"),
    ],
)
def test_broken_scen_names_file_and_line(tmp_path: Path, text: str, line: int, fragment: str) -> None:
    path = write(tmp_path, "broken.scen", text)
    with pytest.raises(WorldError) as info:
        read_scen(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    assert fragment in message
