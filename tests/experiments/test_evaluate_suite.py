"""The suite's worlds and tasks (`opnav.experiments.evaluate`): which tasks `--limit` takes,
which `.scen` each map gets, and how glob patterns expand."""

from __future__ import annotations

from pathlib import Path

import pytest

from opnav.core.errors import ConfigError
from opnav.experiments import evaluate as ev

SCEN_LINE = "0\t{map}\t4\t3\t0\t0\t3\t2\t3.82842712\n"


def scen(path: Path, map_name: str) -> Path:
    path.write_text("version 1\n" + SCEN_LINE.format(map=map_name))
    return path


def test_spread_tasks_takes_the_middle_of_equal_strata_in_bucket_order() -> None:
    buckets = [3, 0, 1, 0, 2, 1, 3, 2]  # in bucket order, ties in file order: 1 3 2 5 4 7 0 6
    assert ev.spread_tasks(buckets, 4) == [3, 5, 7, 6]  # sorted positions 1, 3, 5, 7
    assert ev.spread_tasks(buckets, 2) == [2, 0]  # positions 2 and 6
    assert ev.spread_tasks(buckets, 1) == [4]  # the median
    assert ev.spread_tasks(buckets, 8) == ev.spread_tasks(buckets, 100) == [1, 3, 2, 5, 4, 7, 0, 6]
    assert ev.spread_tasks(buckets, None) == [1, 3, 2, 5, 4, 7, 0, 6]


def test_the_scen_beside_a_map(tmp_path: Path) -> None:
    world = tmp_path / "a.map"
    assert ev.scen_beside(str(world)) is None and ev.scen_beside("paper") is None
    (tmp_path / "a-random-1.scen").touch()
    (tmp_path / "ab-random-1.scen").touch()  # another map's
    assert ev.scen_beside(str(world)) == str(tmp_path / "a-random-1.scen")
    (tmp_path / "a-even-1.scen").touch()
    with pytest.raises(ConfigError, match=r"a.map: 2 scenario files beside it \(a-even-1.scen, a-random-1.scen\)"):
        ev.scen_beside(str(world))
    (tmp_path / "a.map.scen").touch()
    assert ev.scen_beside(str(world)) == str(tmp_path / "a.map.scen")
    (tmp_path / "a.scen").touch()
    assert ev.scen_beside(str(world)) == str(tmp_path / "a.scen")


def test_each_given_scen_goes_to_the_map_it_names(tmp_path: Path) -> None:
    a, b = str(tmp_path / "a.map"), str(tmp_path / "b.map")
    sb = scen(tmp_path / "tasks-of-b.scen", "b.map")
    assert ev.pair_scens([a, b], [str(sb)]) == {b: str(sb)}
    assert ev.pair_scens([a], [str(sb)]) == {a: str(sb)}  # one world, one .scen: no matching by name
    other = scen(tmp_path / "c.scen", "maps\\c.map")
    with pytest.raises(ConfigError, match=r"c.scen: its tasks are for 'c.map', which no --world-file names"):
        ev.pair_scens([a, b], [str(sb), str(other)])
    with pytest.raises(ConfigError, match=r"both are for .*b.map"):
        ev.pair_scens([a, b], [str(sb), str(scen(tmp_path / "again.scen", "b.map"))])


def test_world_files_expand_patterns_sorted_and_list_each_world_once(tmp_path: Path) -> None:
    for name in ("b.map", "a.map", "c.toml"):
        (tmp_path / name).touch()
    pattern = str(tmp_path / "*.map")
    assert ev.is_pattern(pattern) and not ev.is_pattern("paper")
    assert ev.world_files(["paper", pattern, str(tmp_path / "a.map")]) == [
        "paper",
        str(tmp_path / "a.map"),
        str(tmp_path / "b.map"),
    ]
    literal = tmp_path / "odd[1].map"
    literal.touch()
    assert not ev.is_pattern(str(literal))  # an existing file is itself, brackets and all
