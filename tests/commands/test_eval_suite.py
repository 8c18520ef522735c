"""`opnav eval` over a suite of worlds: per-world rows and the overall row (table and JSON),
`--limit`, glob patterns, tasks unsolvable for this robot, bad maps, and Ctrl-C."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.experiments import evaluate as ev
from opnav.experiments.sweep.aggregate import wilson

#: two rooms joined by a one-cell door in column 4, row 2.
DOOR_MAP = "type octile\nheight 5\nwidth 9\nmap\n....@....\n....@....\n.........\n....@....\n....@....\n"
#: task 0 stays in the left room; task 1 goes through the door.
DOOR_SCEN = "version 1\n0\tdoor.map\t9\t5\t1\t1\t2\t3\t2.41421356\n1\tdoor.map\t9\t5\t1\t2\t7\t2\t6.00000000\n"


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), env={"OPNAV_LOAD_PLUGINS": "", "COLUMNS": "200"})


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished run of two 100-step rounds on the paper world."""
    out = tmp_path_factory.mktemp("trained")
    r = invoke("run", "--episodes", "2", "-o", "world.max_steps=100", "--out", str(out), "--name", "p", "-q")
    assert r.exit_code == 0, r.output
    return out / "p"


@pytest.fixture
def door(tmp_path: Path) -> Path:
    """The door map with its scenario beside it (`door.scen`, found by convention)."""
    (tmp_path / "door.scen").write_text(DOOR_SCEN)
    path = tmp_path / "door.map"
    path.write_text(DOOR_MAP)
    return path


def two_maps(movingai: Path) -> list[str]:
    return ["--world-file", str(movingai / "maze-32-32-2.map"), "--world-file", str(movingai / "room-32-32-4.map")]


def test_a_two_map_suite_gives_per_map_rows_and_the_overall_row(trained: Path, movingai: Path, tmp_path: Path) -> None:
    out = tmp_path / "suite.json"
    r = invoke("eval", str(trained), *two_maps(movingai), "--limit", "2", "--json", "--out", str(out))
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)
    assert report == json.loads(out.read_text()) and report["complete"]
    assert report["learner"] == "sigmoid-q" and report["run_dir"] == str(trained)
    maps = report["maps"]
    assert [Path(m["world_file"]).name for m in maps] == ["maze-32-32-2.map", "room-32-32-4.map"]
    # Each map's tasks come from the .scen beside it (by convention), two of them.
    assert [Path(m["scen"]).name for m in maps] == ["maze-32-32-2-random-1.scen", "room-32-32-4-random-1.scen"]
    for m in maps:
        a, episodes = m["aggregate"], m["episodes"]
        assert a["tasks"] == 2 == len(episodes) + len(m["unsolvable"])
        assert a["successes"] == sum(e["success"] for e in episodes)
        assert all(e["steps"] <= 100 for e in episodes)  # the run's step budget was kept
        assert all(e["scen_optimal_length"] > 0 and e["optimal_length"] > 0 for e in episodes)
    overall = report["overall"]
    assert overall["tasks"] == 4 and overall["evaluated"] == sum(m["aggregate"]["evaluated"] for m in maps)
    k, n = overall["successes"], overall["evaluated"]
    assert overall["success_ci95"] == pytest.approx(wilson(k, n), abs=1e-6)
    spls = [e["spl"] for m in maps for e in m["episodes"]]
    assert overall["spl"] == pytest.approx(sum(spls) / len(spls), abs=1e-6)

    r = invoke("eval", str(trained), *two_maps(movingai), "--limit", "2", "--out", str(out))
    assert r.exit_code == 0, r.output
    rows = {line.split("│")[1].strip(): line for line in r.stdout.splitlines() if line.count("│") > 5}
    assert set(rows) == {"maze-32-32-2.map", "room-32-32-4.map", "overall (2 worlds)"}
    low, high = wilson(k, n)
    assert f" {k}/{n} " in rows["overall (2 worlds)"] and f"{low:.2f}-{high:.2f}" in rows["overall (2 worlds)"]
    assert "world 1/2 maze-32-32-2.map:" in r.stdout and "world 2/2 room-32-32-4.map:" in r.stdout  # progress
    assert json.loads(out.read_text())["overall"] == overall


def test_limit_spreads_the_tasks_over_each_scen(movingai: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    args = ("--learner", "apf", "-o", "world.max_steps=30", "--json", "--out", str(out))
    r = invoke("eval", *two_maps(movingai), "--limit", "4", *args)
    assert r.exit_code == 0, r.output
    for m in json.loads(r.stdout)["maps"]:
        buckets = [e["bucket"] for e in m["episodes"]]
        assert len(buckets) == 4 and buckets == sorted(buckets) and buckets[0] < buckets[-1]
    (tmp_path / "tiny.map").write_text(DOOR_MAP.replace("door", "tiny"))
    (tmp_path / "tiny.scen").write_text(DOOR_SCEN.replace("door.map", "tiny.map"))
    r = invoke("eval", "--world-file", str(tmp_path / "tiny.map"), "--world-file", "open", "--limit", "9", *args)
    assert r.exit_code == 0, r.output
    tiny, polygon = json.loads(r.stdout)["maps"]
    assert [e["task"] for e in tiny["episodes"]] == [0, 1]  # a limit above the scen's size: all of it
    assert polygon["scen"] is None and [e["task"] for e in polygon["episodes"]] == [0]  # its own start and goal


def test_a_glob_is_expanded_sorted_and_one_matching_nothing_is_an_error(movingai: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    r = invoke("eval", "--world-file", str(movingai / "*-32-*.map"), "--learner", "apf", "--limit", "1",
               "-o", "world.max_steps=20", "--json", "--out", str(out))  # fmt: skip
    assert r.exit_code == 0, r.output
    names = [Path(m["world_file"]).name for m in json.loads(r.stdout)["maps"]]
    assert names == ["maze-32-32-2.map", "random-32-32-10.map", "room-32-32-4.map"]
    pattern = str(tmp_path / "*.nothing")
    r = invoke("eval", "--world-file", pattern, "--learner", "apf", "--out", str(out))
    assert r.exit_code == 2 and r.stderr == f"error: --world-file {pattern}: no file matches this pattern\n"


def test_tasks_unsolvable_for_this_robot_are_counted_apart(door: Path, tmp_path: Path) -> None:
    # At 0.4 m per cell the door is 0.4 m wide and the robot 0.5 m across: task 1 has no path.
    out = tmp_path / "s.json"
    args = ("eval", "--world-file", str(door), "--world-file", "open", "--learner", "apf", "--out", str(out))
    r = invoke(*args, "-o", "world.map_resolution=0.4", "-o", "world.max_steps=200")
    assert r.exit_code == 0, r.output
    report = json.loads(out.read_text())
    door_map, polygon = report["maps"]
    assert door_map["resolution"] == 0.4 and polygon["resolution"] is None  # polygon worlds keep their scale
    (unsolvable,) = door_map["unsolvable"]
    assert unsolvable["task"] == 1 and "cannot be reached" in unsolvable["reason"]
    assert unsolvable["scen_optimal_length"] == pytest.approx(2.4)  # the point's 6 cells, at 0.4 m
    assert [e["task"] for e in door_map["episodes"]] == [0]
    a = door_map["aggregate"]
    assert (a["tasks"], a["unsolvable"], a["evaluated"]) == (2, 1, 1)  # not a failure of the policy
    assert report["overall"]["unsolvable"] == 1 and report["overall"]["evaluated"] == 2
    row = next(line for line in r.stdout.splitlines() if line.startswith("│ door.map"))
    assert [c.strip() for c in row.split("│")[2:4]] == ["2", "1"]  # tasks, unsolvable
    # At 1 m per cell the door fits the robot: the same task is solvable.
    r = invoke(*args, "-o", "world.max_steps=200")
    assert r.exit_code == 0, r.output
    door_map = json.loads(out.read_text())["maps"][0]
    assert door_map["unsolvable"] == [] and door_map["episodes"][1]["optimal_length"] >= 6.0 - 0.3


@pytest.mark.parametrize("broken", ["missing map", "damaged map", "damaged scen"])
def test_a_missing_or_damaged_map_is_one_line_and_keeps_what_was_written(
    movingai: Path, door: Path, tmp_path: Path, broken: str
) -> None:
    out = tmp_path / "s.json"
    out.write_text('{"earlier": "results"}\n')
    bad = tmp_path / "bad.map"
    if broken == "damaged map":
        bad.write_text(DOOR_MAP.replace("height 5", "height 6"))
    elif broken == "damaged scen":
        bad.write_text(DOOR_MAP)
        (tmp_path / "bad.scen").write_text(DOOR_SCEN.replace("\t6.00000000", ""))
    r = invoke("eval", *two_maps(movingai), "--world-file", str(bad), "--learner", "apf", "--out", str(out))
    assert r.exit_code == 2 and len(r.stderr.splitlines()) == 1, r.output
    named = tmp_path / "bad.scen" if broken == "damaged scen" else bad
    assert r.stderr.startswith("error: ") and str(named) in r.stderr
    assert "world 1/" not in r.stdout  # found before the first episode
    assert out.read_text() == '{"earlier": "results"}\n'


def test_ctrl_c_keeps_the_finished_worlds(movingai: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = ev.evaluate_map

    def interrupted_second(plan, *args, **kwargs):
        if "room" in plan.world_file:
            raise KeyboardInterrupt
        return real(plan, *args, **kwargs)

    monkeypatch.setattr(ev, "evaluate_map", interrupted_second)
    out = tmp_path / "s.json"
    r = invoke("eval", *two_maps(movingai), "--learner", "apf", "--limit", "1", "-o", "world.max_steps=20",
               "--out", str(out))  # fmt: skip
    assert r.exit_code == 130
    report = json.loads(out.read_text())
    assert not report["complete"] and [Path(m["world_file"]).name for m in report["maps"]] == ["maze-32-32-2.map"]
    assert report["overall"]["tasks"] == 1


def test_map_resolution_without_a_movingai_map_is_refused(tmp_path):
    result = CliRunner().invoke(
        cli,
        [
            "eval",
            "--learner",
            "apf",
            "--world-file",
            "paper",
            "-o",
            "world.map_resolution=0.5",
            "--out",
            str(tmp_path / "e.json"),
        ],
    )
    assert result.exit_code == 2
    assert "world.map_resolution" in result.output and "has none" in result.output
    assert not (tmp_path / "e.json").exists()
