"""Bad input files and oversized options: one line, exit 1 or 2, nothing allocated or run."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.core.errors import WorldError
from opnav.maps.occupancy import load_grid_scenario
from opnav.maps.ros import read_pgm

BINARY = b"\xff\xfe\x00\x9c binary garbage \x00\x01"
WORLD = 'name = "b"\nsize = [4, 4]\nstart = [1, 1]\ngoal = [3.5, 3.5]\n'


def invoke(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False, env={"OPNAV_LOAD_PLUGINS": ""})


def one_line(result, code: int, *needles: str) -> str:
    assert result.exit_code == code, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in result.output, result.output
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def test_binary_garbage_as_a_config_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_bytes(BINARY)
    one_line(invoke("run", "-c", str(path), "--out", str(tmp_path / "o")), 2, str(path), "not UTF-8")
    assert not (tmp_path / "o").exists()


def test_binary_garbage_as_a_sweep_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_bytes(BINARY)
    one_line(invoke("sweep", str(path), "--dry-run"), 2, str(path), "not UTF-8")


@pytest.mark.parametrize(
    "text, needle",
    [
        (None, "not UTF-8"),
        (WORLD + "obstacles = 5\n", "'obstacles' must be a list"),
        (WORLD + '[[obstacles]]\npoints = [[1, 2], ["a", 2], [2, 3]]\n', "obstacles[0].points"),
        (WORLD + "[[obstacles]]\npoints = [[1, 2], [true, 2], [2, 3]]\n", "obstacles[0].points"),
        (WORLD + "obstacles = []\ncolour = 3\n", "unknown key 'colour'"),
        (WORLD + "obstacles = []\nstrat = [1, 1]\n", "did you mean 'start'"),
        (WORLD + 'start_heading_deg = "north"\n', "'start_heading_deg' must be a finite number"),
        (WORLD.replace('units = "m"', "") + 'units = "cells"\ncell_size = "big"\n', "'cell_size'"),
    ],
)
def test_bad_world_files_are_one_line_naming_the_file(tmp_path, text, needle):
    path = tmp_path / "w.toml"
    path.write_bytes(BINARY) if text is None else path.write_text(text)
    r = invoke("run", "-o", f"world.scenario={path}", "--episodes", "1", "--out", str(tmp_path / "o"))
    one_line(r, 2, str(path), needle)
    assert not (tmp_path / "o").exists()


def test_a_plain_pgm_value_too_large_for_any_integer_type(tmp_path):
    path = tmp_path / "m.pgm"
    path.write_text("P2\n2 2\n255\n0 99999999999999999999999 0 0\n")
    with pytest.raises(WorldError, match=r"m\.pgm: PGM pixel value 9+ exceeds maxval 255"):
        read_pgm(path)


def test_a_scen_naming_another_map_is_refused(tmp_path):
    (tmp_path / "tiny.map").write_text("type octile\nheight 3\nwidth 4\nmap\n....\n....\n....\n")
    scen = tmp_path / "other.scen"
    scen.write_text("version 1\n0\tmaps/other.map\t4\t3\t0\t0\t3\t2\t3.41421356\n")
    with pytest.raises(WorldError, match=r"other\.scen: task 0 is for the map 'maps/other.map'.*'tiny.map'"):
        load_grid_scenario(tmp_path / "tiny.map", resolution=1.0, scen=str(scen))
    scen.write_text("version 1\n0\tmaps/tiny.map\t4\t3\t0\t0\t3\t2\t3.41421356\n")
    assert load_grid_scenario(tmp_path / "tiny.map", resolution=1.0, scen=str(scen)).start


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("trained")
    r = invoke("run", "--episodes", "1", "-o", "world.max_steps=20", "--out", str(out), "--name", "r", "-q")
    assert r.exit_code == 0, r.output
    return out / "r"


@pytest.mark.parametrize(
    "arrays, needle",
    [
        ({"z": np.zeros(3)}, "no array 'q'"),
        ({"q": "nan"}, "non-finite"),
        ({"q": "complex"}, "complex128 values, expected floating point"),
        ({"q": "int8"}, "int8 values, expected floating point"),
    ],
)
def test_a_bad_q_table_in_a_checkpoint_is_refused_by_eval(trained, tmp_path, arrays, needle):
    import shutil

    from opnav.core import records

    run = tmp_path / "r"
    shutil.copytree(trained, run)
    q = records.load_checkpoint(run / "checkpoint.npz")["q"]
    kind = arrays.get("q")
    if kind == "nan":
        arrays = {"q": np.where(np.arange(q.size).reshape(q.shape) == 3, np.nan, q)}
    elif kind == "complex":
        arrays = {"q": q.astype(complex)}
    elif kind == "int8":
        arrays = {"q": q.astype(np.int8)}
    records.save_checkpoint(run / "checkpoint.npz", arrays)
    before = (run / "checkpoint.npz").read_bytes()
    r = invoke("eval", str(run), "--world-file", "paper", "--out", str(tmp_path / "e.json"))
    one_line(r, 1, "checkpoint.npz", needle)
    assert (run / "checkpoint.npz").read_bytes() == before


def test_neural_q_widths_beyond_the_limit_are_refused_naming_the_option(tmp_path):
    r = invoke("run", "--learner", "neural-q", "-o", "learner.hidden=[1e8]", "--out", str(tmp_path / "o"))
    one_line(r, 2, "learner.hidden")


def test_a_neural_q_buffer_larger_than_memory_is_refused_before_allocating(tmp_path):
    pytest.importorskip("torch", reason="neural-q needs torch")
    r = invoke("run", "--learner", "neural-q", "-o", "learner.buffer_size=1e10", "--episodes", "1")
    one_line(r, 2, "learner.buffer_size: 10000000000 needs", "GiB of memory")


def test_a_sweep_of_a_billion_seeds_is_refused_at_once(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[sweep]\nname = "big"\nseeds = 1e9\n[factors]\nselector = ["boltzmann"]\n')
    one_line(invoke("sweep", str(path), "--dry-run"), 2, "sweep.seeds: 1000000000 seeds")
    path.write_text('[sweep]\nname = "big"\nseeds = 60000\n[factors]\nselector = ["boltzmann", "epsilon-greedy"]\n')
    one_line(invoke("sweep", str(path), "--dry-run"), 2, "sweep.seeds: 60000 seeds x 3 points = 180000 runs")
    one_line(invoke("sweep", str(path), "--dry-run", "--seed-count", "1000000000"), 2, "1000000000 seeds")


@pytest.mark.parametrize("where", ["missing/e.json", "file/e.json"])
def test_an_unwritable_eval_out_is_found_before_evaluating(tmp_path, where):
    (tmp_path / "file").write_text("a file, not a folder")
    (tmp_path / "folder").mkdir()
    target = tmp_path / where
    r = invoke(
        "eval", "--world-file", "open", "--learner", "apf", "--start", "2,2", "--goal", "6,5", "--out", str(target)
    )
    one_line(r, 1, f"--out {target}: cannot write")
    assert "SPL" not in r.stdout and "success" not in r.stdout  # nothing was evaluated


DEEP = {
    "lists": "x = " + "[" * 100_000 + "]" * 100_000 + "\n",
    "inline tables": "x = " + "{a = " * 5_000 + "1" + "}" * 5_000 + "\n",
    "table headers": "[" + ".".join(["a"] * 5_000) + "]\nx = 1\n",
}


@pytest.mark.parametrize("shape", DEEP)
def test_documents_nested_too_deep_are_one_line_naming_the_file(tmp_path, shape):
    """Found: RecursionError, a traceback, from every parser (100,000 `[`, 5,000 tables)."""
    deep = tmp_path / "deep.toml"
    deep.write_text(DEEP[shape])
    out = str(tmp_path / "o")
    needle = "nested deeper than 100 levels"
    one_line(invoke("run", "-c", str(deep), "--out", out), 2, f"config file {deep}", needle)
    one_line(invoke("run", "-o", f"world.scenario={deep}", "--out", out), 2, str(deep), needle)
    one_line(invoke("sweep", str(deep), "--dry-run"), 2, str(deep), needle)
    one_line(invoke("compare", str(deep), "paper", "--out", out), 2, str(deep), needle)
    one_line(invoke("run", "-o", f"selector.t0={'[' * 3000}{']' * 3000}", "--out", out), 2, "-o selector.t0", needle)
    assert not (tmp_path / "o").exists()


def test_a_json_world_file_nested_too_deep_is_one_line_naming_it(tmp_path):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    r = invoke("run", "-o", f"world.scenario={deep}", "--out", str(tmp_path / "o"))
    one_line(r, 2, f"{deep}: invalid JSON: nested deeper than 100 levels")


def test_a_runs_config_nested_too_deep_is_named_by_eval_and_report_and_rerun_by_the_sweep(tmp_path):
    """Found: RecursionError from `opnav eval` and `opnav report`; the sweep crashed instead of
    rerunning the run (catalogue row 47)."""
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        '[sweep]\nname = "deep"\nseeds = 1\n[base.procedure]\nepisodes = 1\n[base.world]\nname = "arena"\n'
        'max_steps = 20\n[factors]\nselector = ["boltzmann"]\n'
    )
    out = tmp_path / "out"
    assert invoke("sweep", str(sweep), "--backend", "serial", "--out", str(out), "-q").exit_code == 0
    run = sorted((out / "runs").iterdir())[0]
    config = run / "config.toml"
    config.write_text(DEEP["lists"])
    needle = f"{config}: damaged: invalid TOML (nested deeper than 100 levels"
    one_line(invoke("report", str(run), "--out", str(tmp_path / "report")), 1, needle)
    r = invoke("eval", str(run), "--world-file", "paper", "--out", str(tmp_path / "e.json"))
    one_line(r, 2, f"config file {config}: invalid TOML: nested deeper than 100 levels")
    again = invoke("sweep", str(sweep), "--backend", "serial", "--out", str(out), "-q")
    assert again.exit_code == 0 and f"rerun {run.name}" in " ".join(again.output.split()), again.output
    assert "nested deeper" not in config.read_text()


def test_a_file_that_never_ends_is_refused_at_the_size_limit(tmp_path, monkeypatch):
    """Found: `--config /dev/zero` and `oracle /dev/zero` read until memory ran out."""
    from opnav.core import records

    monkeypatch.setattr(records, "TEXT_LIMIT", 1 << 20)
    needle = "over 1,048,576 bytes, more than any file opnav reads as text"
    one_line(invoke("run", "--config", "/dev/zero", "--out", str(tmp_path / "o")), 2, "config file /dev/zero", needle)
    one_line(invoke("oracle", "/dev/zero", "--start", "1,1", "--goal", "2,2"), 2, "/dev/zero", needle)
    big = tmp_path / "w.toml"
    big.write_text("# " + "x" * (1 << 20) + "\n")
    one_line(invoke("run", "-o", f"world.scenario={big}", "--out", str(tmp_path / "o")), 2, str(big), needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "seeds, needle",
    [
        ("0-99999999999", "names 100000000000 seeds, more than one command may run (at most 100000)"),
        ("0-18446744073709551616", "names 18446744073709551617 seeds"),
        ("0-9999999", "names 10000000 seeds"),
        ("0-99999,100000", "names 100001 seeds"),
        ("1-" + "9" * 5000, "is not a seed or a range low-high of seeds from 0 to 2**64 - 1"),
    ],
)
def test_seed_ranges_beyond_the_runs_a_command_may_make_are_refused_at_once(tmp_path, seeds, needle):
    """Found: MemoryError, OverflowError (the range was expanded before it was counted), a
    ValueError for 5,000 digits, and 10,000,000 seeds accepted (a sweep stops at 100,000)."""
    one_line(invoke("run", "--seeds", seeds, "--out", str(tmp_path / "o")), 2, f"error: --seeds: '{seeds[:30]}", needle)
    assert not (tmp_path / "o").exists()


def test_reproduce_refuses_one_round_before_training(tmp_path):
    """Found: `--episodes 1` trained for 35 s, then `KeyError: 'last'`: Fig. 7 sets the first
    round beside the last, and one round has no last."""
    r = invoke("reproduce", "--seed-count", "2", "--episodes", "1", "--out", str(tmp_path / "o"))
    one_line(r, 2, "--episodes", "1 is not in the range x>=2")
    assert not (tmp_path / "o").exists()
    from opnav.core.errors import ConfigError
    from opnav.core.registry import get_registry
    from opnav.experiments.reproduce.run import reproduce

    with pytest.raises(ConfigError, match="episodes: 1 rounds has no last round"):
        reproduce(get_registry(), [0, 1], None, episodes=1)  # refused before the backend is used


@pytest.mark.parametrize(
    "table, needle",
    [
        (
            '[world]\nname = "arena"\nturns_deg = ['
            + ", ".join(f"{-90 + 180 * i / 10**5:.5f}" for i in range(10**5))
            + "]\n",
            "x 100000 actions",
        ),
        (
            '[state_editor]\nname = "table1"\nobstacle_edges = ['
            + ", ".join(f"{0.01 * i:.2f}" for i in range(1, 301))
            + "]\n",
            "states x 5 actions",
        ),
    ],
    ids=["100,000 turns", "300 obstacle edges"],
)
def test_a_q_table_larger_than_memory_is_refused_before_allocating(tmp_path, monkeypatch, table, needle):
    """Found: 10**6 `turns_deg` tried 23.3 GiB (10**5 need 2.3 GiB here) and 300 `obstacle_edges` 25.4 GiB; the
    out-of-memory killer ended the run. The memory is pinned to 1 GiB so the test is the same
    on every machine."""
    from opnav.core import config as cfg

    monkeypatch.setattr(cfg, "machine_memory", lambda: 2**30)
    config = tmp_path / "c.toml"
    config.write_text(table)
    r = invoke("run", "-c", str(config), "--episodes", "1", "--out", str(tmp_path / "o"))
    one_line(r, 2, "learner: a Q table of", needle, "more than this machine's 1 GiB available", "world.turns_deg")
    assert not (tmp_path / "o").exists()


def test_a_replay_buffer_larger_than_memory_is_refused_before_allocating(tmp_path):
    r = invoke("run", "--learner", "sigmoid-q-replay", "-o", "learner.capacity=1e12", "--out", str(tmp_path / "o"))
    one_line(r, 2, "learner.capacity: 1000000000000 needs", "GiB of memory")
    assert not (tmp_path / "o").exists()


def _png_header(path, width: int, height: int) -> None:
    """A PNG declaring `width` x `height` grey pixels, with almost no pixel data."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(bytes(10))))


@pytest.mark.parametrize("side", [50_000, 12_000])
def test_a_map_image_declaring_too_many_pixels_is_one_line_before_decoding(tmp_path, side):
    """Found: 50000 x 50000 gave Pillow's DecompressionBombError (a traceback); 12000 x 12000
    printed two DecompressionBombWarning lines before the error."""
    pytest.importorskip("PIL", reason="PNG maps need Pillow")
    _png_header(tmp_path / "m.png", side, side)
    (tmp_path / "m.yaml").write_text(
        "image: m.png\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
        "free_thresh: 0.196\nstart: [1, 1]\ngoal: [2, 2]\n"
    )
    with warnings.catch_warnings(record=True) as leaked:  # what would reach stderr outside pytest
        warnings.simplefilter("always")
        r = invoke(
            "run", "-o", f"world.scenario={tmp_path / 'm.yaml'}", "--episodes", "1", "--out", str(tmp_path / "o")
        )
    one_line(r, 2, f"{tmp_path / 'm.png'}: the image has more than 50,000,000 pixels")
    assert not leaked, [str(w.message) for w in leaked]
    (tmp_path / "m.pgm").write_bytes(f"P5\n{side} {side}\n255\n".encode() + bytes(10))
    with pytest.raises(WorldError, match="more than 50,000,000 pixels"):
        read_pgm(tmp_path / "m.pgm")


def test_an_out_folder_that_is_not_utf8_is_refused_before_anything_is_made(tmp_path):
    """Found: `--out $'bad\\xff'` gave UnicodeEncodeError writing config.toml, which records
    the path, and left the run directory behind."""
    out = str(tmp_path / "bad\udcff")  # the byte 0xff, as Python keeps it from the command line
    one_line(invoke("run", "--episodes", "1", "--out", out), 2, f"{tmp_path}/bad\\xff: not UTF-8 text", "rename it")
    assert list(tmp_path.iterdir()) == []


def test_a_path_the_terminals_encoding_lacks_is_escaped_not_a_traceback(tmp_path):
    """Found: with an ASCII-only PYTHONIOENCODING, printing a non-ASCII path raised
    UnicodeEncodeError from rich's console (a traceback)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONIOENCODING": "ascii", "OPNAV_LOAD_PLUGINS": ""}
    args = [sys.executable, "-m", "opnav", "run", "--episodes", "1", "-o", "world.max_steps=10"]
    done = subprocess.run([*args, "--out", str(tmp_path / "bädé")], capture_output=True, env=env, timeout=120)
    assert done.returncode == 0 and b"Traceback" not in done.stderr, done.stderr.decode(errors="replace")
    assert b"b\\xe4d\\xe9" in done.stdout, done.stdout
    assert [p.name for p in tmp_path.iterdir()] == ["bädé"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (("-o", "world.max_speed=1"), "world.max_speed: a differential-drive option; set drive = 'diff'"),
        (("-c", "examples/dwa.toml", "-o", "world.commands=[[0.6, 0.0]]"), "world.commands[0]: (0.6, 0) lies outside"),
        (("-c", "examples/dwa.toml", "-o", "world.drive=fast"), "world.drive: input should be 'paper' or 'diff'"),
        (("-c", "examples/dwa.toml", "-o", "world.period=0"), "world.period: input should be greater than 0"),
        (("-o", "world.dynamics=pymunk"), "world.dynamics: a differential-drive option; set drive = 'diff'"),
        (("-c", "examples/dwa.toml", "-o", "world.mass=5"), "world.mass: a pymunk-dynamics option; set dynamics"),
        (
            ("-c", "examples/dwa.toml", "-o", "world.dynamics=pymunk", "-o", "world.mass=0"),
            "world.mass: input should be greater than 0",
        ),
        (("-c", "examples/dwa.toml", "-o", "world.dynamics=rigid"), "world.dynamics: input should be 'kinematic' or"),
        (("--learner", "dwa"), "learner dwa: the world Arena has no differential drive; set world.drive = 'diff'"),
        (("-c", "examples/dwa.toml", "-o", "learner.horizon=0.01"), "learner.horizon: 0.01 s is shorter than one"),
        (
            ("-c", "examples/dwa.toml", "-o", "learner.carrot=2"),
            "learner.carrot: a sensed-route option; set route = 'sensed' to use it, or drop it",
        ),
        (("-c", "examples/dwa.toml", "-o", "learner.route=map"), "learner.route: input should be 'goal' or 'sensed'"),
        (
            ("-c", "examples/dwa.toml", "-o", "learner.route=sensed", "-o", "learner.route_resolution=0"),
            "learner.route_resolution: input should be greater than 0",
        ),
        (
            ("-c", "examples/dwa.toml", "-o", "learner.route=sensed", "-o", "learner.replan_steps=0"),
            "learner.replan_steps: input should be greater than or equal to 1",
        ),
    ],
)
def test_bad_drive_and_dwa_options_are_one_line_naming_the_field(tmp_path, args, needle):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    args = tuple(str(root / a) if a.startswith("examples/") else a for a in args)
    one_line(invoke("run", *args, "--out", str(tmp_path / "o")), 2, needle)
    assert not (tmp_path / "o").exists()
