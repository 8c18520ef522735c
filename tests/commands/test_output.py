"""Output off a terminal: never wrapped, tables whole, JSON where asked, a progress line every few seconds."""

from __future__ import annotations

import io
import json

from click.testing import CliRunner
from rich.console import Console

from opnav.cli import cli
from opnav.commands.terminal import Heartbeat, make_console


def test_off_a_terminal_lines_are_never_wrapped(tmp_path) -> None:
    r = CliRunner().invoke(cli, ["run", "--episodes", "1", "-o", "world.max_steps=30", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    record = [line for line in lines if line.startswith("train   1")]
    assert len(record) == 1 and "entropy" in record[0] and "T " in record[0]  # one record, one line
    deployed = [line for line in lines if line.startswith("deployed (greedy)")]
    assert len(deployed) == 1 and deployed[0].rstrip().endswith(tuple("0123456789"))
    assert make_console().width > 1000  # CliRunner is no terminal


def test_tables_are_whole_off_a_terminal() -> None:
    r = CliRunner().invoke(cli, ["components", "selector"])
    assert r.exit_code == 0
    assert "…" not in r.output and "summary" in r.output and "greedy-unblocked" in r.output


def test_json_listings_parse() -> None:
    comps = json.loads(CliRunner().invoke(cli, ["components", "--json"]).output)
    arena = next(c for c in comps if c["name"] == "arena")
    assert arena["kind"] == "world" and arena["options"]["robot_radius"]["default"] == 0.25
    plugins = json.loads(CliRunner().invoke(cli, ["plugins", "--json"]).output)
    assert any(p["plugin"] == "opnav.plugins.arena" for p in plugins["plugins"]) and "problems" in plugins
    check = CliRunner().invoke(cli, ["check", "selector", "greedy", "--json"])
    data = json.loads(check.output)
    assert check.exit_code == 0 and data["ok"] and {r["status"] for r in data["results"]} == {"passed"}


def test_a_heartbeat_prints_off_a_terminal_at_most_every_interval() -> None:
    out = io.StringIO()
    beat = Heartbeat(Console(file=out, force_terminal=False, soft_wrap=True), "runs", 4, every=3600)
    for _ in range(3):
        beat.tick()
    assert out.getvalue() == ""  # within the interval: silent
    beat.tick()
    assert out.getvalue().strip().startswith("runs: 4/4 (")  # the end always says so
    quiet = io.StringIO()
    on_tty = Heartbeat(Console(file=quiet, force_terminal=True), "runs", 1, every=0)
    on_tty.tick()
    assert quiet.getvalue() == ""  # a terminal has its progress bar
