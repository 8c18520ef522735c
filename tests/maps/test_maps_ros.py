"""ROS map_server maps: PGM (P5, P2) and PNG images, the YAML (with and without PyYAML),
map_server's thresholds, frames, and one-line errors for broken files."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

from opnav.core.errors import WorldError
from opnav.core.runner import optimal_length
from opnav.maps.grid import OccupancyGrid
from opnav.maps.load import load_scenario
from opnav.maps.ros import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    classify,
    parse_simple_yaml,
    read_pgm,
    read_ros_map,
    write_pgm,
    write_ros_map,
)
from opnav.plugins.arena import Arena, ArenaConfig

#: a 5 x 4 map: black = wall, 205 = unknown (map_saver's grey), 254 = free.
PIXELS = np.array(
    [
        [0, 0, 0, 0, 0],
        [0, 254, 254, 205, 0],
        [0, 254, 0, 254, 0],
        [0, 0, 0, 0, 0],
    ],
    dtype=np.uint8,
)

YAML = (
    "image: {image}\nresolution: 0.5\norigin: [-1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def write_map(tmp_path: Path, yaml_text: str = YAML, image: str = "map.pgm", pixels: np.ndarray = PIXELS) -> Path:
    write_pgm(tmp_path / image, pixels)
    path = tmp_path / "map.yaml"
    path.write_text(yaml_text.format(image=image))
    return path


def test_p5_and_p2_with_comments_read_alike(tmp_path: Path) -> None:
    binary = tmp_path / "b.pgm"
    binary.write_bytes(b"P5\n# CREATOR: map_saver\n5 4\n255\n" + PIXELS.tobytes())
    plain = tmp_path / "p.pgm"
    rows = "\n".join(" ".join(str(v) for v in row) for row in PIXELS)
    plain.write_text(f"P2 # plain\n5 4 # size\n255\n{rows}\n")
    for path in (binary, plain):
        values, maxval = read_pgm(path)
        assert maxval == 255 and values.shape == (4, 5)
        assert (values == PIXELS).all()


def test_sixteen_bit_pgm(tmp_path: Path) -> None:
    values = np.array([[0, 65535], [40000, 1]])
    write_pgm(tmp_path / "w.pgm", values, maxval=65535)
    read, maxval = read_pgm(tmp_path / "w.pgm")
    assert maxval == 65535 and (read == values).all()


def test_map_server_thresholds_and_negate() -> None:
    cells = classify(PIXELS, 255, negate=False, occupied_thresh=0.65, free_thresh=0.196)
    assert cells[0, 0] == OCCUPIED and cells[1, 1] == FREE and cells[1, 3] == UNKNOWN
    negated = classify(PIXELS, 255, negate=True, occupied_thresh=0.65, free_thresh=0.196)
    assert negated[0, 0] == FREE and negated[1, 1] == OCCUPIED


def test_reads_a_ros_map_with_its_frame(tmp_path: Path) -> None:
    ros = read_ros_map(write_map(tmp_path))
    grid = ros.grid
    assert (grid.width, grid.height, grid.resolution, grid.origin) == (5, 4, 0.5, (-1.0, -2.0))
    # Unknown pixels are obstacles for the robot; row 0 is the image's top row.
    assert grid.occupied.tolist() == (PIXELS != 254).tolist()
    assert ros.start is None and ros.goal is None
    # The image's lower-left corner is the origin: cell (col 1, row 2) spans x 0.5..1, y 0.5..1 (arena).
    assert grid.cell_centre((1, 2)) == (0.75, 0.75)
    assert grid.to_map(grid.cell_centre((1, 2))) == (-0.25, -1.25)


def test_round_trip_through_the_writer(tmp_path: Path) -> None:
    occupied = np.zeros((6, 9), dtype=bool)
    occupied[2, 1:6] = occupied[4, 7] = True
    grid = OccupancyGrid(occupied, 0.25, (3.0, -1.5))
    write_ros_map(tmp_path / "w.yaml", grid, start=(3.5, -1.0, 0.5), goal=(5.0, -0.5))
    back = read_ros_map(tmp_path / "w.yaml")
    assert (back.grid.occupied == occupied).all() and back.grid.origin == (3.0, -1.5)
    assert back.start == (3.5, -1.0, 0.5) and back.goal == (5.0, -0.5)


def test_a_ros_map_is_an_arena_world_in_the_map_frame(tmp_path: Path) -> None:
    occupied = np.zeros((20, 30), dtype=bool)
    occupied[8:12, 5:25] = True  # a bar across the middle
    grid = OccupancyGrid(occupied, 0.2, (-3.0, -2.0))
    write_ros_map(tmp_path / "bar.yaml", grid, start=(-2.0, -1.0, 1.5707963), goal=(2.0, 1.5))
    scenario = load_scenario(str(tmp_path / "bar.yaml"))
    assert scenario.grid is not None and len(scenario.obstacles) == 1
    assert scenario.size == pytest.approx((6.0, 4.0))
    assert scenario.start == pytest.approx((1.0, 1.0)) and scenario.goal == pytest.approx((5.0, 3.5))
    assert scenario.start_heading == pytest.approx(1.5707963)
    world = Arena(scenario, ArenaConfig(scenario=str(tmp_path / "bar.yaml")))
    straight = float(np.hypot(4.0, 2.5))
    assert straight < optimal_length(world) + world.goal_radius < straight * 1.3  # around the bar


def test_png_reads_like_pgm(tmp_path: Path) -> None:
    image = pytest.importorskip("PIL.Image")
    image.fromarray(PIXELS).save(tmp_path / "map.png")
    png = read_ros_map(_yaml(tmp_path, "map.png"))
    pgm = read_ros_map(write_map(tmp_path))
    assert (png.grid.occupied == pgm.grid.occupied).all()


def _yaml(tmp_path: Path, image: str) -> Path:
    path = tmp_path / "png.yaml"
    path.write_text(YAML.format(image=image))
    return path


def test_png_without_pillow_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "map.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    monkeypatch.setitem(sys.modules, "PIL", None)
    with pytest.raises(WorldError, match=re.escape("needs Pillow (pip install pillow")):
        read_ros_map(_yaml(tmp_path, "map.png"))


def test_yaml_without_pyyaml(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_map(
        tmp_path,
        "# a map\nimage: '{image}'  # quoted\nresolution: 5e-1\norigin: [-1, -2, 0]\nstart: [0.25, -0.75]\n---\n",
    )
    monkeypatch.setitem(sys.modules, "yaml", None)
    ros = read_ros_map(path)
    assert ros.grid.resolution == 0.5 and ros.grid.origin == (-1.0, -2.0) and ros.start == (0.25, -0.75, 0.0)


def test_simple_yaml_agrees_with_pyyaml() -> None:
    yaml = pytest.importorskip("yaml")
    text = (
        'image: "a b.pgm"\nresolution: 0.05\norigin: [-10.5, 3, 0.0]\nnegate: 1\nflag: true\nname: plain words # '
        "comment\nempty: []\n"
    )
    assert parse_simple_yaml(text, "t") == yaml.safe_load(text)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("origin:\n  - 1\n  - 2\n", "only top-level `key: value` lines"),
        ("a: 1\na: 2\n", "duplicate key 'a'"),
        ("origin: [1, 2\n", "unterminated list"),
        ("image: {x: 1}\n", "unsupported YAML value"),
    ],
)
def test_simple_yaml_refuses_what_it_does_not_understand(text: str, needle: str) -> None:
    with pytest.raises(WorldError, match=needle):
        parse_simple_yaml(text, "m.yaml")


@pytest.mark.parametrize(
    "yaml_text, image_bytes, needle",
    [
        (YAML.replace("{image}", "nothere.pgm"), None, "image 'nothere.pgm' not found"),
        (YAML, b"P6\n5 4\n255\n", "not a PGM image: expected the header P5 or P2, got 'P6'"),
        (YAML, b"P5\n5 x\n255\n", "bad PGM header: expected the height, got 'x'"),
        (YAML, b"P5\n5 4\n255\n\x00\x00", "truncated PGM: 5x4 pixels need 20 bytes, found 2"),
        (YAML, b"P2\n2 1\n10\n3 11\n", "PGM pixel value 11 exceeds maxval 10"),
        (YAML.replace("0.5", "0"), None, "resolution must be > 0 metres per pixel (got 0)"),
        (YAML.replace("0.5", "-1"), None, "resolution must be > 0"),
        (YAML.replace("resolution: 0.5\n", ""), None, "missing key 'resolution'"),
        (YAML.replace("0.0]", "0.3]"), None, "rotated maps are not supported"),
        (YAML.replace("negate: 0", "negate: 2"), None, "negate must be 0 or 1"),
        (YAML.replace("0.196", "0.9"), None, "0 <= free_thresh <= occupied_thresh <= 1"),
        (YAML + "mode: raw\n", None, "mode 'raw' is not supported"),
        (YAML + "strat: [0, 0]\n", None, "unknown key 'strat'; did you mean 'start'?"),
        (YAML + "goal: [1, 2, 3]\n", None, "'goal' must be a list [x, y]"),
        ("- just a list\n", None, "`key: value` lines"),
    ],
)
def test_bad_files_fail_in_one_line(tmp_path: Path, yaml_text: str, image_bytes: bytes | None, needle: str) -> None:
    path = write_map(tmp_path, yaml_text)
    if image_bytes is not None:
        (tmp_path / "map.pgm").write_bytes(image_bytes)
    with pytest.raises(WorldError) as info:
        read_ros_map(path)
    message = str(info.value)
    assert needle in message, message
    assert "\n" not in message and str(tmp_path) in message


@pytest.mark.parametrize(
    "extra, needle",
    [
        (
            "start: [0.25, -0.75]\ngoal: [-1.5, 0]\n",
            "goal (-0.5, 2) m (map frame (-1.5, 0) m) is outside the 2.5 x 2 m map",
        ),
        (
            "start: [-0.75, -1.75]\ngoal: [0.25, -0.75]\n",
            "start (0.25, 0.25) m (map frame (-0.75, -1.75) m) lies in occupied cell (col 0, row 3)",
        ),
        ("", "the map gives no start"),
    ],
)
def test_start_and_goal_are_checked(tmp_path: Path, extra: str, needle: str) -> None:
    path = write_map(tmp_path, YAML + extra)
    with pytest.raises(WorldError) as info:
        load_scenario(str(path))
    assert needle in str(info.value)
