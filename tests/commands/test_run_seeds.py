"""`opnav run --seeds`: one run directory per seed, in lockstep or one by one, the same files."""

from __future__ import annotations

import json
import tomllib

import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.core.errors import ConfigError
from opnav.core.lockstep import MIN_ROBOTS, parse_seeds

TINY = ("--episodes", "2", "-o", "world.max_steps=40", "-q")


@pytest.fixture
def invoke(monkeypatch):
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    monkeypatch.setenv("COLUMNS", "200")

    def call(*args):
        result = CliRunner().invoke(cli, list(args), catch_exceptions=False)
        result.text = " ".join(result.output.split())
        return result

    return call


def comparable(summary_path):
    """A summary without its timings, which differ between any two runs."""
    summary = json.loads(summary_path.read_text())
    return {k: v for k, v in summary.items() if k not in ("wall_s", "steps_per_s")}


def test_seeds_in_lockstep_write_the_files_of_seeds_one_by_one(invoke, tmp_path):
    for mode in ("lockstep", "one-by-one"):
        r = invoke("run", "--seeds", "0-1,4,6", "--batch", mode, "--out", str(tmp_path / mode), "--name", "x", *TINY)
        assert r.exit_code == 0, r.output
    names = sorted(p.name for p in (tmp_path / "lockstep").iterdir())
    assert names == ["x-s0", "x-s1", "x-s4", "x-s6"] == sorted(p.name for p in (tmp_path / "one-by-one").iterdir())
    for name in names:
        a, b = tmp_path / "lockstep" / name, tmp_path / "one-by-one" / name
        for file in ("episodes.jsonl", "trajectory.json"):
            assert (a / file).read_bytes() == (b / file).read_bytes(), f"{name}/{file}"
        config_a, config_b = (tomllib.loads((d / "config.toml").read_text()) for d in (a, b))
        assert config_a["name"] == name and config_a["out"] != config_b["out"]
        assert config_a | {"out": ""} == config_b | {"out": ""}
        assert comparable(a / "summary.json") == comparable(b / "summary.json")
        assert json.loads((a / "summary.json").read_text())["complete"]


def test_auto_says_once_which_it_chose_and_why(invoke, tmp_path):
    r = invoke("run", "--seeds", f"0-{MIN_ROBOTS - 1}", "--out", str(tmp_path / "a"), *TINY)
    assert r.exit_code == 0, r.output
    assert r.text.count(f"{MIN_ROBOTS} seeds in lockstep: every component has a batched form") == 1
    assert len(list((tmp_path / "a").iterdir())) == MIN_ROBOTS
    r = invoke("run", "--seeds", "0,1", "--out", str(tmp_path / "b"), *TINY)
    assert r.text.count(f"2 seeds one by one: 2 seed(s), fewer than the {MIN_ROBOTS} from which lockstep pays") == 1
    r = invoke("run", "--seeds", "0-3", "--selector", "greedy-unblocked", "--out", str(tmp_path / "c"), *TINY)
    assert r.exit_code == 0, r.output
    assert "4 seeds one by one: selector 'greedy-unblocked' has no batched form" in r.text
    assert len(list((tmp_path / "c").iterdir())) == 4


@pytest.mark.parametrize(
    "args, message",
    [
        (("--seeds", "5-3"), "error: --seeds: '5-3' is not a seed or a range"),
        (("--seeds", "0,x"), "error: --seeds: 'x' is not a seed or a range"),
        (("--seeds", "0-2,2"), "error: --seeds: '0-2,2' names a seed twice"),
        (("--seeds", "0-3", "--seed", "1"), "error: --seeds: give --seed or --seeds, not both"),
        (("--seeds", "0-3", "--batch", "lockstep", "--selector", "greedy-unblocked"), "error: --batch lockstep:"),
    ],
)
def test_bad_seeds_are_one_line_errors_with_exit_status_2(invoke, tmp_path, args, message):
    r = CliRunner().invoke(cli, ["run", *args, "--out", str(tmp_path)])
    assert r.exit_code == 2
    assert r.output.strip().startswith(message) and len(r.output.strip().splitlines()) == 1, r.output
    assert not any(tmp_path.iterdir())


def test_parse_seeds_reads_ranges_and_lists():
    assert parse_seeds("0-19") == list(range(20))
    assert parse_seeds("0,3,5-7") == [0, 3, 5, 6, 7]
    assert parse_seeds(" 4 ") == [4]
    for bad in ("", "-1", "1-", "a-b", "3-1", "1,,2"):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)
