"""Defects the fuzz test (tests/test_fuzz.py) found, each pinned by a regression test, and
`opnav oracle`'s bad inputs: one line `error: ...` naming the file, exit 2."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from opnav.cli import cli

TINY_MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n....\n....\n"
SCEN = "version 1\n0\ttiny.map\t4\t3\t0\t0\t3\t2\t3.82842712\n"


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), env={"OPNAV_LOAD_PLUGINS": ""})


def tiny_run(tmp_path, world, episodes: int = 1):
    """A finished run `r` of a few 10-step rounds on `world`, under tmp_path/runs (returned)."""
    out = tmp_path / "runs"
    args = ["-o", f"world.scenario={world}", "-o", "world.max_steps=10", "--episodes", str(episodes)]
    r = invoke("run", *args, "--out", str(out), "--name", "r", "-q")
    assert r.exit_code == 0, r.stderr
    return out


def one_line(result, code: int, *needles: str) -> str:
    assert result.exit_code == code, (result.output, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output + result.stderr and "Errno" not in lines[0], lines[0]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------ opnav oracle


def test_oracle_on_a_missing_map_or_scen_is_one_line_naming_it(tmp_path):
    (tmp_path / "tiny.map").write_text(TINY_MAP)
    missing = str(tmp_path / "nope.map")
    one_line(invoke("oracle", missing, "--start", "0,0", "--goal", "1,1"), 2, f"{missing}: not found")
    one_line(invoke("oracle", str(tmp_path / "tiny.map"), "--scen", missing), 2, f"{missing}: not found")


def test_oracle_on_a_directory_is_one_line_naming_it(tmp_path):
    (tmp_path / "tiny.map").write_text(TINY_MAP)
    one_line(invoke("oracle", str(tmp_path), "--start", "0,0", "--goal", "1,1"), 2, str(tmp_path), "is a directory")
    r = invoke("oracle", str(tmp_path / "tiny.map"), "--scen", str(tmp_path))
    one_line(r, 2, str(tmp_path), "is a directory")


def test_oracle_on_binary_garbage_is_one_line_naming_it(tmp_path):
    path = tmp_path / "g.map"
    path.write_bytes(b"\xff\xfe\x00\x9c binary garbage\n\x00\x01")
    one_line(invoke("oracle", str(path), "--start", "0,0", "--goal", "1,1"), 2, str(path), "not an ASCII text file")
    (tmp_path / "tiny.map").write_text(TINY_MAP)
    one_line(invoke("oracle", str(tmp_path / "tiny.map"), "--scen", str(path)), 2, str(path))


def test_oracle_on_a_malformed_scen_is_one_line_naming_it(tmp_path):
    (tmp_path / "tiny.map").write_text(TINY_MAP)
    scen = tmp_path / "bad.scen"
    for text, needle in [
        ("version 1\n0\ttiny.map\t4\tx\n", ":2: expected 9 tab-separated fields"),
        ("version 2\n", ":1: expected 'version 1'"),
        (SCEN.replace("3.82842712", "nan"), ":2: optimal length must be a finite"),
        (SCEN.replace("\t3\t2\t", "\t9\t2\t"), "outside the 4x3 map"),
    ]:
        scen.write_text(text)
        one_line(invoke("oracle", str(tmp_path / "tiny.map"), "--scen", str(scen)), 2, str(scen), needle)
    scen.write_text(SCEN)
    assert invoke("oracle", str(tmp_path / "tiny.map"), "--scen", str(scen)).exit_code == 0


# ------------------------------------------------------------------ found by the fuzzer


def test_an_error_in_a_config_file_names_the_file(tmp_path, box_world):
    """Found: `reed = 3` (a flipped byte) gave `error: reed: unknown key` without the file."""
    config = tmp_path / "c.toml"
    config.write_text(f'reed = 3\n[world]\nname = "arena"\nscenario = "{box_world}"\nmax_steps = -3\n')
    out = str(tmp_path / "o")
    one_line(invoke("run", "-c", str(config), "--out", out), 2, f"config file {config}: reed: unknown key")
    config.write_text(f'[world]\nname = "arena"\nscenario = "{box_world}"\nmax_steps = -3\n')
    one_line(invoke("run", "-c", str(config), "--out", out), 2, f"config file {config}: world.max_steps")
    # A value a flag replaced is the flag's: the file is not blamed for it.
    line = one_line(invoke("run", "-c", str(config), "-o", "world.max_steps=0", "--out", out), 2, "world.max_steps")
    assert "config file" not in line
    assert not (tmp_path / "o").exists()


def test_a_missing_world_file_named_by_a_config_file_names_both(tmp_path):
    """Found: `scenario = "wor]d.toml"` gave `world file wor]d.toml: not found` alone."""
    config = tmp_path / "c.toml"
    missing = tmp_path / "wor]d.toml"
    config.write_text(f'[world]\nname = "arena"\nscenario = "{missing}"\nmax_steps = 5\n')
    r = invoke("run", "-c", str(config), "--out", str(tmp_path / "o"), "--episodes", "1")
    one_line(r, 2, f"config file {config}: world.scenario: world file {missing}: not found")


def test_a_start_or_goal_outside_the_arena_names_the_world_file(tmp_path):
    """Found: a world file's goal damaged to (3, -0) gave `world: goal (3, -0) m is outside
    the arena` without the file."""
    world = tmp_path / "w.toml"
    world.write_text('name = "b"\nsize = [4, 4]\nstart = [1, 1]\ngoal = [3, 0]\nobstacles = []\n')
    r = invoke("run", "-o", f"world.scenario={world}", "--out", str(tmp_path / "o"), "--episodes", "1")
    one_line(r, 2, "goal (3, 0) m is outside the arena", f"(world file {world})")
    world.write_text(
        'name = "b"\nsize = [4, 4]\nstart = [1, 1]\ngoal = [3, 3]\n'
        "[[obstacles]]\npoints = [[2, 0], [2.2, 0], [2.2, 4], [2, 4]]\n"
    )
    r = invoke("run", "-o", f"world.scenario={world}", "--out", str(tmp_path / "o"), "--episodes", "1")
    one_line(r, 2, "cannot be reached", f"(world file {world})")


def test_an_empty_world_scenario_is_refused_naming_the_option(tmp_path):
    """Found: `scenario = ""` in a config file gave `world file .: not found`."""
    config = tmp_path / "c.toml"
    config.write_text('[world]\nname = "arena"\nscenario = ""\n')
    r = invoke("run", "-c", str(config), "--out", str(tmp_path / "o"), "--episodes", "1")
    one_line(r, 2, f"config file {config}: world.scenario")


def test_a_map_header_with_a_huge_width_is_one_line(tmp_path):
    """Found: `width 99999999999999999999999` gave numpy's ValueError 'Maximum allowed
    dimension exceeded' (a traceback) from `opnav oracle`, before the rows were checked."""
    path = tmp_path / "tiny.map"
    path.write_text(TINY_MAP.replace("width 4", "width 99999999999999999999999"))
    r = invoke("oracle", str(path), "--start", "0,0", "--goal", "1,1")
    one_line(r, 2, f"{path}:5: expected a row of 99999999999999999999999 characters, got 4")


def test_a_bad_value_in_a_runs_config_names_it_in_eval(tmp_path, box_world):
    """Found: a run's config.toml with `max_range = 0` gave `error: sensor.max_range: ...`
    from `opnav eval`, without naming the file."""
    out = tiny_run(tmp_path, box_world, episodes=1)
    config = out / "r" / "config.toml"
    config.write_text(config.read_text().replace("max_range = 5.0", "max_range = 0"))
    before = config.read_bytes()
    r = invoke("eval", str(out / "r"), "--world-file", str(box_world), "--out", str(tmp_path / "e.json"))
    one_line(r, 2, f"config file {config}: sensor.max_range")
    assert config.read_bytes() == before


def test_a_huge_seed_in_a_config_file_is_refused_naming_the_file(tmp_path, box_world):
    """Found: a 400-digit seed gave `output directory X: cannot write (File name too long)`:
    the run directory's name carries the seed. Seeds are 64-bit."""
    config = tmp_path / "c.toml"
    config.write_text(f'seed = {"9" * 400}\n[world]\nname = "arena"\nscenario = "{box_world}"\n')
    r = invoke("run", "-c", str(config), "--out", str(tmp_path / "o"), "--episodes", "1")
    one_line(r, 2, f"config file {config}: seed: input should be less than or equal to 18446744073709551615")
    assert not (tmp_path / "o").exists()


def test_a_bad_list_item_in_a_config_file_names_the_file(tmp_path, box_world):
    """Found: `angles_deg = [nan, ...]` gave `sensor.angles_deg.0: ...` without the file."""
    config = tmp_path / "c.toml"
    config.write_text(
        f'[world]\nname = "arena"\nscenario = "{box_world}"\n[sensor]\nname = "sonar-16"\n'
        "angles_deg = [nan, 50, 30, 10, -10, -30, -50, -90, -90, -130, -150, -170, 170, 150, 130, 90]\n"
    )
    r = invoke("run", "-c", str(config), "--out", str(tmp_path / "o"), "--episodes", "1")
    one_line(r, 2, f"config file {config}: sensor.angles_deg.0: input should be a finite number")


def test_huge_numbers_in_a_world_file_are_one_line_naming_it(tmp_path):
    """Found: a goal of 10**400 gave OverflowError (`math.isfinite` of a huge int, a
    traceback from `opnav eval`), a size of 1e23 m `obstacle 0: needs at least three
    non-collinear vertices` (every obstacle lost to rounding), without the file."""
    world = tmp_path / "w.toml"
    base = 'name = "b"\nsize = [4, 4]\nstart = [1, 1]\ngoal = [3, 3]\nobstacles = []\n'
    for text, needle in [
        (base.replace("goal = [3, 3]", f"goal = [{'9' * 400}, 3]"), "'goal' must be a list of 2 numbers"),
        (base.replace("size = [4, 4]", "size = [99999999999999999999999, 4]"), "is larger than 100000 m a side"),
        (base.replace("start = [1, 1]", "start = [1e300, 1]"), "'start' (1e+300, 1) m is beyond 100000 m"),
        (base + 'units = "cells"\ncell_size = ' + "9" * 400 + "\n", "'cell_size' must be a finite number"),
    ]:
        world.write_text(text)
        r = invoke("run", "-o", f"world.scenario={world}", "--out", str(tmp_path / "o"), "--episodes", "1")
        one_line(r, 2, str(world), needle)
        r = invoke("eval", "--learner", "apf", "--world-file", str(world), "--out", str(tmp_path / "e.json"))
        one_line(r, 2, str(world), needle)
    assert not (tmp_path / "o").exists()


def test_a_billion_billion_episodes_is_refused_not_run(tmp_path, box_world):
    """Found: `episodes = 99999999999999999999999` in a config file trained until the fuzz
    test's 60 s guard stopped it. Rounds are at most 10**7, a round's steps at most 10**8."""
    config = tmp_path / "c.toml"
    config.write_text(f'[procedure]\nepisodes = {"9" * 23}\n[world]\nname = "arena"\nscenario = "{box_world}"\n')
    r = invoke("run", "-c", str(config), "--out", str(tmp_path / "o"))
    one_line(r, 2, f"config file {config}: procedure.episodes: input should be less than or equal to 10000000")
    r = invoke("run", "-o", f"world.scenario={box_world}", "-o", f"world.max_steps={'9' * 23}", "--out", str(tmp_path))
    one_line(r, 2, "world.max_steps: input should be less than or equal to 100000000")


def test_an_error_in_a_sweep_point_names_the_sweep_file(tmp_path, box_world):
    """Found: `scenario = [[1]]` in a sweep's base gave `sweep point base: world.scenario: ...`."""
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        '[sweep]\nname = "s"\nseeds = 1\n[base.world]\nname = "arena"\nscenario = [[1]]\n'
        '[factors]\nselector = ["boltzmann", "epsilon-greedy"]\n'
    )
    r = invoke("sweep", str(sweep), "--out", str(tmp_path / "o"), "--dry-run")
    one_line(r, 2, f"sweep file {sweep}: sweep point base: world.scenario: input should be a valid string")


def test_a_huge_integer_in_a_ros_map_yaml_is_one_line(tmp_path):
    """Found: `origin: [0.0, 10**400, 0.0]` gave OverflowError (a traceback from eval)."""
    (tmp_path / "m.pgm").write_text("P2\n3 3\n255\n254 254 254\n254 254 254\n254 254 254\n")
    yaml = tmp_path / "m.yaml"
    for line in (
        f"origin: [0.0, {'9' * 400}, 0.0]\nfree_thresh: 0.196\n",
        f"origin: [0, 0, 0]\nfree_thresh: {'9' * 400}\n",
    ):
        yaml.write_text("image: m.pgm\nresolution: 0.5\nnegate: 0\noccupied_thresh: 0.65\n" + line)
        r = invoke("eval", "--learner", "apf", "--world-file", str(yaml), "--start", "0.5,0.5", "--goal", "1,1",
                   "--out", str(tmp_path / "e.json"))  # fmt: skip
        one_line(r, 2, str(yaml), "must be a finite number (got 9999")


def test_a_nan_seed_in_a_runs_config_names_it_in_eval(tmp_path, box_world):
    """Found: `seed = nan` in a run's config.toml gave `error: seed: ...` from eval: the file
    is read twice and NaN != NaN, so the value did not look like the file's."""
    out = tiny_run(tmp_path, box_world, episodes=1)
    config = out / "r" / "config.toml"
    config.write_text("seed = nan\n" + "\n".join(config.read_text().splitlines()[1:]) + "\n")
    r = invoke("eval", str(out / "r"), "--world-file", str(box_world), "--out", str(tmp_path / "e.json"))
    one_line(r, 2, f"config file {config}: seed: input should be a finite number")


def test_several_errors_from_a_config_file_name_it(tmp_path):
    """Found: `[world] nameJ= "arena"` gave `world.name: field required; world.nameJ: unknown
    key; ...`: the first key is not in the file, the others are."""
    config = tmp_path / "c.toml"
    config.write_text('[world]\nnameJ = "arena"\nmaF_steps = 30\n')
    r = invoke("run", "-c", str(config), "--out", str(tmp_path / "o"))
    one_line(r, 2, f"config file {config}: world.name: field required; world.nameJ: unknown key")


def test_eval_on_a_scen_without_tasks_names_it(tmp_path):
    """Found: a .scen truncated to its version line gave `no task could be evaluated ()`."""
    (tmp_path / "tiny.map").write_text(TINY_MAP)
    scen = tmp_path / "t.scen"
    scen.write_text("version 1\n")
    r = invoke("eval", "--learner", "apf", "--world-file", str(tmp_path / "tiny.map"), "--scen", str(scen),
               "-o", "world.map_resolution=1", "--out", str(tmp_path / "e.json"))  # fmt: skip
    one_line(r, 2, f"{scen}: no tasks")


def test_a_table_missing_its_name_names_the_config_file(tmp_path):
    """Found: a config file truncated after `[world]` gave `world.name: field required`."""
    config = tmp_path / "c.toml"
    config.write_text("seed = 3\n[world]\n")
    r = invoke("run", "-c", str(config), "--out", str(tmp_path / "o"))
    one_line(r, 2, f"config file {config}: world.name: field required")


def test_a_wrong_typed_field_in_episodes_jsonl_is_named_by_report(tmp_path, box_world):
    """Found: `"entropy": "x"` in a run's episodes.jsonl gave ValueError from `opnav report`."""
    out = tiny_run(tmp_path, box_world, episodes=2)
    episodes = out / "r" / "episodes.jsonl"
    lines = episodes.read_text().splitlines()
    for key, bad in (("steps", '"x"'), ("reached", "1"), ("phase", "[]")):
        fixed = list(lines)
        fixed[0] = __import__("re").sub(rf'"{key}": [^,}}]+', f'"{key}": {bad}', fixed[0])
        episodes.write_text("\n".join(fixed) + "\n")
        r = invoke("report", str(out / "r"), "--out", str(tmp_path / "rep"), "--no-animation")
        one_line(r, 1, f"{episodes}:1: damaged: '{key}' must be")


def test_a_nan_in_a_runs_config_toml_is_a_damaged_file(tmp_path) -> None:
    """Fuzz finding: `report` on a run whose config.toml holds `beta3 = nan` raised ValueError."""
    from opnav.core.errors import DamagedFileError
    from opnav.core.records import read_toml

    path = tmp_path / "config.toml"
    path.write_text('seed = 3\n[evaluator]\nname = "paper"\nbeta3 = nan\nturns = [1.0, inf]\n')
    with pytest.raises(DamagedFileError, match=r"config.toml: damaged: evaluator.beta3 is not a finite number"):
        read_toml(path)


def test_an_error_in_a_config_file_given_to_compare_names_the_file(tmp_path, box_world):
    """Found (a run's config.toml edited, then given to `opnav compare`): `reed = 3` gave
    `error: reed: unknown key` without the file, and a missing world file named by the
    config gave the world file alone; `opnav run` names the config file in both."""
    config = tmp_path / "c.toml"
    config.write_text(f'reed = 3\n[world]\nname = "arena"\nscenario = "{box_world}"\nmax_steps = 5\n')
    out = str(tmp_path / "o")
    one_line(invoke("compare", "paper", str(config), "--out", out), 2, f"config file {config}: reed: unknown key")
    missing = tmp_path / "wor]d.toml"
    config.write_text(f'[world]\nname = "arena"\nscenario = "{missing}"\nmax_steps = 5\n')
    line = one_line(invoke("compare", str(config), "--out", out), 2)
    assert line == f"error: config file {config}: world.scenario: world file {missing}: not found", line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("key", ["episode", "phase", "steps", "collisions", "reached"])
def test_a_field_missing_from_episodes_jsonl_is_named_by_report(tmp_path, box_world, key):
    """Found (a flipped byte: `"Jeached"`): KeyError from `opnav report`, a traceback. The
    fields every round's record has, which the report reads, are required."""
    out = tiny_run(tmp_path, box_world, episodes=2)
    episodes = out / "r" / "episodes.jsonl"
    lines = episodes.read_text().splitlines()
    lines[0] = lines[0].replace(f'"{key}": ', f'"{key}x": ', 1)
    episodes.write_text("\n".join(lines) + "\n")
    r = invoke("report", str(out / "r"), "--out", str(tmp_path / "rep"), "--no-animation")
    one_line(r, 1, f"{episodes}:1: damaged: '{key}' is missing")
