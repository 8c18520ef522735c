"""`opnav eval`: a controller and a trained run on ROS maps, MovingAI maps with scenarios and
polygon worlds; map-frame coordinates, the table, the JSON, and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.maps.grid import OccupancyGrid
from opnav.maps.movingai import read_scen
from opnav.maps.ros import write_ros_map


@pytest.fixture
def invoke(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    monkeypatch.setenv("COLUMNS", "200")
    monkeypatch.chdir(tmp_path)

    def call(*args: str):
        return CliRunner().invoke(cli, list(args), catch_exceptions=False)

    return call


@pytest.fixture
def ros_map(tmp_path: Path) -> Path:
    """An 8 m x 6 m room in a ROS map whose origin is (-2, -1), a pillar off the straight line."""
    occupied = np.zeros((30, 40), dtype=bool)
    occupied[8:12, 18:22] = True
    path = tmp_path / "room.yaml"
    write_ros_map(path, OccupancyGrid(occupied, 0.2, (-2.0, -1.0)), start=(-1.0, 0.0), goal=(5.0, 4.0))
    return path


def test_apf_on_a_ros_map(invoke, ros_map: Path, tmp_path: Path) -> None:
    r = invoke("eval", "--world-file", str(ros_map), "--learner", "apf", "-o", "world.max_steps=300")
    assert r.exit_code == 0, r.output
    assert "SPL" in r.output and "mean of 1" in r.output and "eval-room.json" in r.output
    assert not (tmp_path / "eval-room.json").exists()  # never into the current directory unasked
    report = json.loads((tmp_path / "runs" / "eval" / "eval-room.json").read_text())
    (episode,) = report["episodes"]
    assert report["learner"] == "apf" and report["frame"] == "map" and report["run_dir"] is None
    assert episode["start"] == [-1.0, 0.0] and episode["goal"] == [5.0, 4.0]  # the YAML's, map frame
    assert episode["success"] and 0.5 < episode["spl"] <= 1.0
    assert episode["optimal_length"] == pytest.approx(np.hypot(6.0, 4.0) - 0.3, rel=0.02)
    assert report["mean"]["spl"] == episode["spl"]


def test_start_and_goal_flags_are_in_the_map_frame(invoke, ros_map: Path, tmp_path: Path) -> None:
    out = tmp_path / "o.json"
    r = invoke(
        "eval",
        "--world-file",
        str(ros_map),
        "--learner",
        "apf",
        "--start",
        "4.5,-0.5",
        "--goal",
        "-1.5,4.5",
        "--out",
        str(out),
    )
    assert r.exit_code == 0, r.output
    (episode,) = json.loads(out.read_text())["episodes"]
    assert episode["start"] == [4.5, -0.5] and episode["goal"] == [-1.5, 4.5]


def test_a_trained_run_on_a_ros_map(invoke, ros_map: Path, tmp_path: Path) -> None:
    r = invoke("run", "--episodes", "2", "-o", "world.max_steps=100", "--out", str(tmp_path / "r"), "--name", "p", "-q")
    assert r.exit_code == 0, r.output
    run_dir = tmp_path / "r" / "p"
    r = invoke("eval", str(run_dir), "--world-file", str(ros_map))
    assert r.exit_code == 0, r.output
    report = json.loads((run_dir / "eval-room.json").read_text())
    (episode,) = report["episodes"]
    assert report["learner"] == "sigmoid-q" and report["run_dir"] == str(run_dir)
    # The run's robot and step budget are kept; only the world was swapped.
    assert episode["steps"] <= 100 and episode["optimal_length"] > 6.0
    assert episode["spl"] == (0.0 if not episode["success"] else episode["spl"])


def test_a_polygon_world_by_name(invoke, tmp_path: Path) -> None:
    r = invoke("eval", "--world-file", "open", "--learner", "apf", "--start", "2,2", "--goal", "6,5", "--out", "x.json")
    assert r.exit_code == 0, r.output
    (episode,) = json.loads((tmp_path / "x.json").read_text())["episodes"]
    assert episode["success"] and episode["spl"] > 0.9 and episode["optimal_length"] == pytest.approx(4.7)


def test_a_checkpoint_that_does_not_fit(invoke, ros_map: Path, tmp_path: Path) -> None:
    r = invoke("run", "--episodes", "1", "-o", "world.max_steps=20", "--out", str(tmp_path), "--name", "p", "-q")
    assert r.exit_code == 0, r.output
    r = invoke("eval", str(tmp_path / "p"), "--world-file", str(ros_map), "-o", "world.turns_deg=[10.0, -10.0]")
    assert r.exit_code == 1 and "checkpoint.npz does not fit learner 'sigmoid-q'" in r.output


@pytest.mark.parametrize(
    "args, code, needle",
    [
        ([], 2, "give RUN_DIR (a trained run) or --learner NAME"),
        (["--learner", "sigmoid-q"], 2, "learner 'sigmoid-q' learns: evaluate a trained run"),
        (["--learner", "apf", "--start", "1,1"], 2, "--start and --goal go together"),
        (["--learner", "apf", "--start", "1,x", "--goal", "1,1"], 2, "expected X,Y in metres"),
        (["--learner", "apf", "--scen", "__file__"], 2, "--scen needs a map world file"),
        (
            ["--learner", "apf", "-o", "world.max_steps=0"],
            2,
            "world.max_steps: input should be greater than or equal to 1",
        ),
        (
            ["--learner", "apf", "--start", "2,2", "--goal", "3,3", "--out", "/nonexistent/x.json"],
            1,
            "--out /nonexistent/x.json: cannot write",
        ),
    ],
)
def test_usage_errors(invoke, args: list[str], code: int, needle: str) -> None:
    args = [str(Path(__file__)) if a == "__file__" else a for a in args]
    r = invoke("eval", "--world-file", "open", *args)
    assert r.exit_code == code and needle in r.output, r.output


def test_a_folder_that_is_not_a_run(invoke, tmp_path: Path) -> None:
    r = invoke("eval", str(tmp_path), "--world-file", "open")
    assert r.exit_code == 2 and "not a run directory (no config.toml)" in r.output


def test_apf_on_movingai_scenarios(movingai: Path, invoke, tmp_path: Path) -> None:
    r = invoke(
        "eval",
        "--world-file",
        str(movingai / "random-32-32-10.map"),
        "--scen",
        str(movingai / "random-32-32-10-random-1.scen"),
        "--limit",
        "3",
        "--learner",
        "apf",
        "-o",
        "world.max_steps=400",
        "--out",
        "s.json",
    )
    assert r.exit_code == 0, r.output
    report = json.loads((tmp_path / "s.json").read_text())
    assert report["unsolvable"] == [] and report["aggregate"]["tasks"] == 3
    # 3 tasks spread over the 461 tasks sorted by bucket (0: 15 of them, 1: 40, 2: 72, 3: 81,
    # 4: 69, 5: 66, 6: 52, ...): sorted positions 76, 230 and 384, in buckets 2, 4 and 6.
    assert [e["bucket"] for e in report["episodes"]] == [2, 4, 6]
    first = report["episodes"][0]
    task = read_scen(movingai / "random-32-32-10-random-1.scen")[first["task"]]
    (col, row), (gcol, grow) = task.start, task.goal
    # Cell centres in the map frame at 1 m per cell; row 0 is the top of the 32-row map.
    assert first["start"] == [col + 0.5, 31.5 - row] and first["goal"] == [gcol + 0.5, 31.5 - grow]
    assert first["scen_optimal_length"] == pytest.approx(task.optimal_length)
    assert all(0.0 <= e["spl"] <= 1.0 for e in report["episodes"])


def test_scenario_tasks_the_robot_cannot_use_are_unsolvable(movingai: Path, invoke, tmp_path: Path) -> None:
    # At 0.4 m per cell the robot (0.5 m across) fits nowhere in a two-cell maze corridor.
    r = invoke(
        "eval",
        "--world-file",
        str(movingai / "maze-32-32-2.map"),
        "--scen",
        str(movingai / "maze-32-32-2-random-1.scen"),
        "--limit",
        "2",
        "--learner",
        "apf",
        "-o",
        "world.map_resolution=0.4",
        "--out",
        "s.json",
    )
    assert r.exit_code == 1 and "no task could be evaluated" in r.output
    assert "all 2 are unsolvable for this robot (radius 0.25 m)" in r.output
    report = json.loads((tmp_path / "s.json").read_text())  # written all the same, saying why
    assert report["episodes"] == [] and [u["task"] for u in report["unsolvable"]] == [58, 162]
