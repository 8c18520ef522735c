"""One error style across the commands: one line `error: ...` on stderr, exit 2 for bad
input and usage, 1 for failures at run time; no traceback, no raw `[Errno N]`, no click
usage block; a closed stdout ends quietly with 141 (opnav/cli.py)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys

import pytest
from click.testing import CliRunner

from opnav.cli import cli, usage_line
from opnav.core.errors import describe_os_error, os_reason

ENV = {"OPNAV_LOAD_PLUGINS": ""}
TINY_MAP = "type octile\nheight 3\nwidth 4\nmap\n....\n....\n....\n"
TINY_SCEN = "version 1\n0\ttiny.map\t4\t3\t0\t0\t3\t2\t3.82842712\n"

# (arguments, exit status, what the line says); {missing} does not exist, {dir} is an
# empty directory, {file} a text file, {map} and {scen} a valid MovingAI pair, {out} a
# writable --out.
CASES = [
    # click's usage errors, in one line with the option first and where to look
    (["run", "--foo"], 2, "no such option --foo (did you mean --robots, --option or --out?); see 'opnav run --help'"),
    (["run", "--selcetor", "x"], 2, "no such option --selcetor (did you mean --selector"),
    (["run", "--episodes", "abc"], 2, "--episodes: 'abc' is not a valid integer; see 'opnav run --help'"),
    (["run", "--seed"], 2, "option '--seed' requires an argument; see 'opnav run --help'"),
    (["run", "--control", "x"], 2, "--control: 'x' is not one of 'none', 'goal-blind'"),
    (["sweep", "{file}", "--workers", "0"], 2, "--workers: 0 is not in the range x>=1"),
    (["oracle"], 2, "missing argument 'MAP'; see 'opnav oracle --help'"),
    (["oracle", "{map}"], 2, "give --scen SCEN, or both --start X,Y and --goal X,Y; see 'opnav oracle --help'"),
    (["eval"], 2, "missing option '--world-file'; see 'opnav eval --help'"),
    (["eval", "{missing}", "--world-file", "open"], 2, "RUN_DIR: directory '{missing}' does not exist"),
    (["eval", "--learner", "apf", "--world-file", "open", "--scen", "{missing}"], 2, "--scen: file '{missing}'"),
    (["reproduce", "--anchor", "{dir}"], 2, "--anchor: file '{dir}' is a directory"),
    (["sweep", "{dir}"], 2, "SWEEP.toml: file '{dir}' is a directory"),
    (["report", "{file}"], 2, "DIR: directory '{file}' is a file"),
    (["components", "world", "extra"], 2, "got unexpected extra argument (extra)"),
    (["compare"], 2, "missing argument 'CONFIG...'; see 'opnav compare --help'"),
    (["compare", "paper", "--seed", "abc"], 2, "--seed: 'abc' is not a valid integer; see 'opnav compare --help'"),
    (["reproduce", "--seed-count", "1"], 2, "--seed-count: reproduce compares seeds: give at least 2"),
    (["plugins", "--foo"], 2, "no such option --foo; see 'opnav plugins --help'"),
    (["check", "planner", "x"], 2, "unknown component kind 'planner'"),
    (["check", "selector", "nope"], 2, "unknown selector 'nope'"),
    (["runn"], 2, "no such command 'runn' (did you mean 'run'?); see 'opnav --help'"),
    (["--foo"], 2, "no such option --foo; see 'opnav --help'"),
    # bad input files: named, with what is wrong
    (["run", "--config", "{missing}"], 2, "config file {missing}: not found"),
    (["run", "--config", "{dir}"], 2, "config file {dir}: a directory, not a file"),
    (["run", "--config", "{file}/c.toml"], 2, "{file}/c.toml: cannot read (a part of the path is not a directory)"),
    (["run", "-o", "world.scenario={dir}/w.toml"], 2, "world file {dir}/w.toml: is a directory, not a file"),
    (["compare", "{missing}"], 2, "config file {missing}: not found"),
    (["sweep", "{missing}"], 2, "config file {missing}: not found"),
    (["oracle", "{missing}", "--start", "0,0", "--goal", "1,1"], 2, "{missing}: not found"),
    (["oracle", "{missing}", "--scen", "{scen}"], 2, "{missing}: not found"),
    (["oracle", "{map}", "--scen", "{missing}"], 2, "{missing}: not found"),
    (["oracle", "{dir}", "--scen", "{scen}"], 2, "{dir}: is a directory"),
    (["report", "{missing}"], 2, "{missing}: not found"),
    (["report", "{dir}"], 2, "{dir}: neither a run directory (episodes.jsonl) nor a sweep directory"),
    (["eval", "{dir}", "--world-file", "open"], 2, "{dir}: not a run directory (no config.toml)"),
    (["eval", "--learner", "apf", "--world-file", "{missing}.map", "--out", "{out}"], 2, "{missing}.map: not found"),
    (["eval", "--learner", "apf", "--world-file", "{dir}/m.yaml", "--out", "{out}"], 2, "{dir}/m.yaml: is a directory"),
    # failures at run time
    (["run", "--out", "{file}", "--episodes", "1"], 1, "output directory {file}: cannot write (exists and is not"),
    (
        [
            "eval",
            "--learner",
            "apf",
            "--world-file",
            "open",
            "--start",
            "1,1",
            "--goal",
            "2,2",
            "--out",
            "{missing}/e.json",
        ],
        1,
        "--out {missing}/e.json: cannot write",
    ),
]


@pytest.fixture
def paths(tmp_path):
    (tmp_path / "dir").mkdir()
    (tmp_path / "dir" / "w.toml").mkdir()
    (tmp_path / "dir" / "m.yaml").mkdir()
    (tmp_path / "file.txt").write_text("not a directory\n")
    (tmp_path / "tiny.map").write_text(TINY_MAP)
    (tmp_path / "tiny.scen").write_text(TINY_SCEN)
    return {
        "missing": str(tmp_path / "missing"),
        "dir": str(tmp_path / "dir"),
        "file": str(tmp_path / "file.txt"),
        "map": str(tmp_path / "tiny.map"),
        "scen": str(tmp_path / "tiny.scen"),
        "out": str(tmp_path / "e.json"),
    }


@pytest.mark.parametrize("args, code, needle", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_every_error_is_one_line_with_its_exit_status(paths, args, code, needle):
    r = CliRunner().invoke(cli, [a.format(**paths) for a in args], env=ENV)
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == code, (r.output, r.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert needle.format(**paths) in lines[0]
    for raw in ("Traceback", "[Errno", "Usage:", "Error:"):
        assert raw not in r.output and raw not in r.stderr, r.stderr
    assert r.exception is None or isinstance(r.exception, SystemExit)


@pytest.mark.parametrize("command", [[], ["run"], ["oracle"], ["eval"], ["sweep"], ["report"], ["components"]])
def test_help_still_works_and_exits_0(command):
    r = CliRunner().invoke(cli, [*command, "--help"], env=ENV)
    assert r.exit_code == 0 and r.output.startswith("Usage: opnav") and r.stderr == ""


@pytest.mark.parametrize(
    "code, reason",
    [
        (errno.ENOENT, "not found"),
        (errno.EACCES, "permission denied"),
        (errno.EISDIR, "is a directory, not a file"),
        (errno.ENOSPC, "disk full (no space left on device)"),
        (errno.EIO, "input/output error"),  # the rarer ones in the system's words
    ],
)
def test_an_os_error_is_its_file_and_what_is_wrong(code, reason):
    exc = OSError(code, os.strerror(code), "/x/f.json")
    assert os_reason(exc) == reason and describe_os_error(exc) == f"/x/f.json: {reason}"
    assert describe_os_error(OSError(code, os.strerror(code))) == reason


def test_an_os_error_at_the_top_names_the_file(tmp_path, monkeypatch):
    from opnav.core import records

    def refused(path, data):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(records, "write_atomic", refused)
    r = CliRunner().invoke(cli, ["run", "--out", str(tmp_path), "--name", "r", "--episodes", "1", "-q"], env=ENV)
    assert r.exit_code == 1
    assert (
        r.stderr.strip()
        == f"error: {tmp_path / 'r' / 'config.toml'}: permission denied; files already written are kept"
    )


def test_a_usage_line_without_a_context_has_no_help_pointer():
    import click

    assert usage_line(click.UsageError("Give a map.")) == "give a map"


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_input_says_permission_denied(tmp_path):
    conf = tmp_path / "c.toml"
    conf.write_text("seed = 1\n")
    conf.chmod(0)
    r = CliRunner().invoke(cli, ["run", "--config", str(conf)], env=ENV)
    assert r.exit_code == 2 and r.stderr.strip() == f"error: config file {conf}: cannot read (permission denied)"


def _closed_stdout(args: list[str], cwd) -> tuple[int, bytes]:
    """Run `opnav ARGS` with a stdout whose reader is already gone: the first write fails."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "opnav", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=cwd,
        env={**os.environ, **ENV},
    )
    proc.stdout.close()
    err = proc.stderr.read()
    return proc.wait(timeout=120), err


@pytest.mark.parametrize(
    "args",
    [["components"], ["components", "--json"], ["plugins"], ["oracle", "tiny.map", "--scen", "tiny.scen", "--json"]],
)
def test_a_closed_pipe_ends_quietly_with_141(paths, args):
    code, err = _closed_stdout(args, os.path.dirname(paths["map"]))
    assert (code, err) == (141, b"")


def test_report_into_a_closed_pipe_ends_quietly_with_141(tmp_path):
    pytest.importorskip("matplotlib")
    r = CliRunner().invoke(cli, ["run", "--out", str(tmp_path), "--name", "r", "--episodes", "1", "-q"], env=ENV)
    assert r.exit_code == 0, r.stderr
    code, err = _closed_stdout(["report", "r", "--no-animation"], tmp_path)
    assert (code, err) == (141, b"")
    assert (tmp_path / "r" / "report" / "steps.png").is_file()  # the first figure, written before the line
