"""Damaged result files: one line naming the file, no traceback; a damaged run is rerun;
another sweep is not written into a sweep directory."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_sweep import write_sweep

from opnav.cli import cli
from opnav.core import records


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, Path]:
    """A finished two-run sweep (serial) and its sweep file, built once; copy before damaging."""
    tmp = tmp_path_factory.mktemp("finished")
    path = write_sweep(tmp, 'selector = ["boltzmann", "epsilon-greedy"]\n', seeds="1", max_steps=20, episodes=1)
    out = tmp / "out"
    r = _invoke("sweep", str(path), "--backend", "serial", "--out", str(out), "-q")
    assert r.exit_code == 0, r.output
    return path, out


@pytest.fixture
def sweep(finished, tmp_path) -> tuple[Path, Path]:
    path, out = finished
    shutil.copytree(out, tmp_path / "out")
    return path, tmp_path / "out"


def _invoke(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False, env={"OPNAV_LOAD_PLUGINS": ""})


def one_line_naming(result, path: Path, code: int = 1) -> str:
    assert result.exit_code == code, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output and str(path) in lines[0], lines[0]
    return lines[0]


def first_run(out: Path) -> Path:
    return sorted((out / "runs").iterdir())[0]


SUMMARY_DAMAGE = {
    "truncated": lambda text: text[: len(text) // 2],
    "empty": lambda text: "",
    "list": lambda text: "[]",
    "null": lambda text: "null",
    "string": lambda text: '"finished"',
    "binary": lambda text: "\udcff",  # written as the byte 0xff below
    "nan": lambda text: text.replace('"wall_s": ', '"wall_s": NaN, "x": '),
    "out of range": lambda text: text.replace('"wall_s": ', '"wall_s": 1e999, "x": '),
    "huge int": lambda text: text.replace('"wall_s": ', '"wall_s": ' + "9" * 400 + ', "x": '),
    "string metric": lambda text: text.replace('"success_rate": ', '"success_rate": "high", "x": '),
    "list metric": lambda text: text.replace('"spl": ', '"spl": [1], "x": '),
    "complete not bool": lambda text: text.replace('"complete": true', '"complete": "yes"'),
    "no training": lambda text: json.dumps({"complete": True, "wall_s": 1.0}),
    # found by tests/test_fuzz.py (a flipped byte: "episodzs"): KeyError from `opnav sweep`
    "no episodes": lambda text: text.replace('"episodes": ', '"episodzs": '),
}


def _damage(path: Path, how: str) -> None:
    text = path.read_text()
    if how == "binary":
        path.write_bytes(b"\xff\xfe\x00garbage")
    else:
        path.write_text(SUMMARY_DAMAGE[how](text))


@pytest.mark.parametrize("how", list(SUMMARY_DAMAGE))
def test_a_damaged_summary_is_named_by_report_and_rerun_by_the_sweep(sweep, how):
    path, out = sweep
    summary = first_run(out) / "summary.json"
    _damage(summary, how)
    report = _invoke("report", str(out), "--out", str(out.parent / "report"))
    assert "damaged" in one_line_naming(report, summary)
    again = _invoke("sweep", str(path), "--backend", "serial", "--out", str(out), "-q")
    assert again.exit_code == 0, again.output
    assert "1 found finished" in " ".join(again.output.split())
    assert records.read_summary(summary.parent)["complete"] is True


@pytest.mark.parametrize(
    "name, damage",
    [
        ("episodes.jsonl", lambda t: t[: len(t) // 2]),
        ("episodes.jsonl", lambda t: "5\n"),
        ("trajectory.json", lambda t: t[: len(t) // 2]),
        ("trajectory.json", lambda t: '{"eval": [[1, 2]]}'),
        ("config.toml", lambda t: t + "\n[[[not toml\n"),
    ],
)
def test_a_damaged_run_record_is_named_by_report_and_rerun_by_the_sweep(sweep, name, damage):
    path, out = sweep
    run = first_run(out)
    target = run / name
    target.write_text(damage(target.read_text()))
    report = _invoke("report", str(run), "--out", str(out.parent / "report"))
    assert "damaged" in one_line_naming(report, target)
    again = _invoke("sweep", str(path), "--backend", "serial", "--out", str(out), "-q")
    assert again.exit_code == 0, again.output
    assert f"rerun {run.name}" in " ".join(again.output.split())
    assert records.run_problem(run) is None


def test_a_summary_saying_incomplete_is_rerun(sweep):
    path, out = sweep
    summary = first_run(out) / "summary.json"
    summary.write_text(summary.read_text().replace('"complete": true', '"complete": false'))
    again = _invoke("sweep", str(path), "--backend", "serial", "--out", str(out), "-q")
    assert again.exit_code == 0 and "1 found finished" in " ".join(again.output.split())
    assert records.read_summary(summary.parent)["complete"] is True


@pytest.mark.parametrize(
    "text", ["{", "{}", '{"points": 5}', "[]", "\xff", '{"name": "t", "design": "x", "seeds": []}']
)
def test_a_damaged_sweep_json_is_one_line_naming_it_and_left_alone(sweep, text):
    path, out = sweep
    manifest = out / "sweep.json"
    manifest.write_bytes(text.encode("latin-1"))
    for args in (
        ("sweep", str(path), "--backend", "serial", "--out", str(out), "-q"),
        ("report", str(out), "--out", str(out.parent / "report")),
    ):
        assert "damaged" in one_line_naming(_invoke(*args), manifest)
        assert manifest.read_bytes() == text.encode("latin-1")


def test_a_run_id_too_long_for_a_folder_name_is_a_damaged_sweep_json(sweep):
    """Found by tests/test_fuzz.py (a digit of a run id in sweep.json made 400 long): `opnav
    report` said `RUN/summary.json: cannot read (file name too long)`, not naming sweep.json.
    A run id names a folder: at most 255 characters."""
    _, out = sweep
    manifest = out / "sweep.json"
    text = manifest.read_text()
    run_id = json.loads(text)["points"][0]["runs"][0]["id"]
    manifest.write_text(text.replace(run_id, run_id + "9" * 400, 1))
    line = one_line_naming(_invoke("report", str(out), "--out", str(out.parent / "report")), manifest)
    assert "damaged: points[0].runs[0] needs an 'id' naming a run directory" in line


def test_another_sweep_into_the_same_out_is_refused(sweep, tmp_path):
    path, out = sweep
    before = (out / "sweep.json").read_bytes()
    (tmp_path / "other").mkdir()
    other = write_sweep(tmp_path / "other", '"selector.t0" = [1.0]\n')
    for extra in ((), ("--dry-run",)):
        r = _invoke("sweep", str(other), "--backend", "serial", "--out", str(out), "-q", *extra)
        assert "holds another sweep" in one_line_naming(r, out / "sweep.json")
    more_seeds = _invoke("sweep", str(path), "--backend", "serial", "--out", str(out), "--seed-count", "3", "-q")
    assert "holds another sweep" in one_line_naming(more_seeds, out / "sweep.json")
    assert (out / "sweep.json").read_bytes() == before


def test_the_same_sweep_from_a_moved_file_resumes(sweep, tmp_path):
    path, out = sweep
    moved = tmp_path / "moved.toml"
    shutil.copy(path, moved)
    r = _invoke("sweep", str(moved), "--backend", "serial", "--out", str(out), "-q")
    assert r.exit_code == 0 and "2 found finished" in " ".join(r.output.split())
