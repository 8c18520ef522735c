"""Real write failures: a file-size limit and a full tmpfs leave a summary and name the file."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys

import pytest

ENV = {**os.environ, "OPNAV_LOAD_PLUGINS": "", "COLUMNS": "200"}
RUN = [sys.executable, "-m", "opnav", "run", "--name", "r", "-q"]


def _limit_file_size(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_checkpoint_too_large_to_write_still_leaves_the_summary(tmp_path):
    # The kernel refuses any file over 64 KiB (EFBIG): the checkpoint (~125 KiB) cannot be
    # written, every other file can.
    out = tmp_path / "out"
    proc = subprocess.run(
        [*RUN, "--out", str(out), "--episodes", "2", "-o", "world.max_steps=60"],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=_limit_file_size(64 * 1024),
    )
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert str(out / "r" / "checkpoint.npz") in lines[0] and "files already written are kept" in lines[0]
    summary = json.loads((out / "r" / "summary.json").read_text())
    assert summary["complete"] is False and summary["unwritten"] == ["checkpoint.npz"]
    assert summary["episodes"] == 2
    assert not list((out / "r").glob(".*.tmp"))


@pytest.fixture
def tiny_tmpfs(tmpfs):
    """A real 100 KB tmpfs."""
    return tmpfs("100k")


@pytest.fixture
def small_tmpfs(tmpfs):
    """A real 256 KB tmpfs: room for the start of four runs (their config, versions and
    held-back summary space), and a few hundred rounds."""
    return tmpfs("256k")


def _disk_full_line(out, *args: str) -> str:
    """`opnav run --out OUT ARGS` onto a disk that fills: exit 1 and one error line saying so."""
    proc = subprocess.run([*RUN, "--out", str(out), *args], env=ENV, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "disk full" in lines[0], proc.stderr
    return lines[0]


@pytest.mark.slow
def test_a_really_full_disk_leaves_a_summary_and_names_the_file(tiny_tmpfs):
    assert str(tiny_tmpfs / "r") in _disk_full_line(tiny_tmpfs, "--episodes", "2000", "-o", "world.max_steps=100")
    summary = json.loads((tiny_tmpfs / "r" / "summary.json").read_text())
    assert summary["complete"] is False
    assert not list((tiny_tmpfs / "r").glob(".*.tmp"))


def test_a_temporary_file_left_by_a_killed_writer_is_removed_by_the_next_write(tmp_path):
    from opnav.core import records

    stale = tmp_path / ".episodes.jsonl.abc123.tmp"
    stale.write_text("half a file")
    other = tmp_path / ".summary.json.abc123.tmp"
    other.write_text("another file's")
    records.write_atomic(tmp_path / "episodes.jsonl", "{}\n")
    assert not stale.exists() and other.exists()
    assert (tmp_path / "episodes.jsonl").read_text() == "{}\n"


@pytest.mark.slow
def test_a_really_full_disk_in_lockstep_leaves_every_seeds_summary_and_names_the_file(small_tmpfs):
    """Found: four seeds in lockstep on a full tmpfs left one seed with a 12 KB temporary of
    NULs (its held-back summary space, cut short by the full disk) and an empty
    episodes.jsonl, and named another seed's failure. As a single run: the file that met the
    full disk is named, every seed keeps its whole lines and a summary, and no temporary stays."""
    from opnav.core import records

    seeds = ["--seeds", "0-3", "--batch", "lockstep"]
    line = _disk_full_line(small_tmpfs, *seeds, "--episodes", "2000", "-o", "world.max_steps=10")
    assert str(small_tmpfs / "r-s") in line
    for seed in range(4):
        run = small_tmpfs / f"r-s{seed}"
        assert json.loads((run / "summary.json").read_text())["complete"] is False, run
        assert records.read_episodes(run / "episodes.jsonl"), run  # whole lines only
        assert not list(run.glob(".*.tmp")), run
    assert not list(small_tmpfs.glob(".*.tmp"))


def test_a_full_disk_mid_lockstep_run_names_the_seeds_file_and_keeps_every_summary(tmp_path, monkeypatch, disk_fills):
    """The disk fills in the middle of seed 2's third line of episodes.jsonl, four seeds in
    lockstep: as a single run, the half line is cut away, the file is named, and every seed
    keeps its finished lines and an incomplete summary. Found: seed 2 kept no summary and its
    held-back summary space stayed, a temporary, as the seeds were written only at the end."""
    from click.testing import CliRunner

    from opnav.cli import cli
    from opnav.core import records

    disk_fills(lambda path: path.parent.name == "x-s2")
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    args = ["--seeds", "0-3", "--batch", "lockstep", "--episodes", "5", "-q", "-o", "world.max_steps=30"]
    r = CliRunner().invoke(cli, ["run", "--out", str(tmp_path), "--name", "x", *args])
    failed = tmp_path / "x-s2" / "episodes.jsonl"
    assert (
        r.exit_code == 1
        and r.stderr.strip() == f"error: {failed}: disk full (no space left on device); files already written are kept"
    ), r.output
    for seed, lines in enumerate([3, 3, 2, 2]):  # the seeds before seed 2 had finished round 3
        d = tmp_path / f"x-s{seed}"
        text = (d / "episodes.jsonl").read_text()
        assert len(text.splitlines()) == lines and text.endswith("\n"), d
        assert records.read_summary(d)["complete"] is False and not list(d.glob(".*.tmp")), d


def test_an_unwritable_out_is_found_before_a_lockstep_run_trains(tmp_path, monkeypatch):
    """Found: `--out` a regular file was refused after every seed had trained (17 s; a single
    run refuses it in 1.9 s). The seeds' run directories are made before the first round."""
    from click.testing import CliRunner

    from opnav.cli import cli
    from opnav.core import lockstep

    def trained(*args, **kwargs):
        raise AssertionError("a round ran before --out was checked")

    monkeypatch.setattr(lockstep.Rounds, "episode", trained)
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    regular = tmp_path / "a-file"
    regular.write_text("not a folder")
    for out in (regular, regular / "below"):
        args = ["--seeds", "0-3", "--batch", "lockstep", "--episodes", "5", "-q", "--out", str(out)]
        r = CliRunner().invoke(cli, ["run", *args])
        assert r.exit_code == 1, r.output
        assert r.stderr.strip().startswith("error: output directory ") and "cannot write" in r.stderr, r.output
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.output


def test_held_back_space_cut_short_by_a_full_disk_is_refused_and_removed(tmp_path, monkeypatch):
    """A nearly full disk takes part of a write and refuses the rest only at the next: the
    summary's held-back space (`records.reserve`) was kept as 12 KB of NULs, its 16 KB not
    held. Now the rest is written too, and the refusal names the file and leaves nothing."""
    import errno

    from opnav.core import records

    real_write = os.write
    room = {"bytes": 12 * 1024}

    def filling(fd, data):
        if room["bytes"] <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        taken = real_write(fd, bytes(data[: room["bytes"]]))
        room["bytes"] -= taken
        return taken

    monkeypatch.setattr(os, "write", filling)
    with pytest.raises(OSError, match="No space left on device") as caught:
        records.reserve(tmp_path / "summary.json", 16 * 1024)
    monkeypatch.undo()
    assert caught.value.filename == str(tmp_path / "summary.json")
    assert list(tmp_path.iterdir()) == []


def test_a_lockstep_run_whose_third_run_directory_cannot_be_made_leaves_none(tmp_path, monkeypatch):
    """The third seed's run directory is refused (a disk out of inodes): the two made before
    it are removed again, nothing has trained, and the error is its one line."""
    from click.testing import CliRunner

    from opnav.cli import cli
    from opnav.core import records
    from opnav.core.errors import OpnavError

    real = records.make_run_dir
    made = []

    def third_refused(out, name):
        made.append(name)
        if len(made) == 3:
            raise OpnavError(f"output directory {out}: cannot write (no space left on device)")
        return real(out, name)

    monkeypatch.setattr(records, "make_run_dir", third_refused)
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    args = ["--seeds", "0-3", "--batch", "lockstep", "--episodes", "5", "-q", "--out", str(tmp_path / "out")]
    r = CliRunner().invoke(cli, ["run", "--name", "x", *args])
    assert r.exit_code == 1 and r.stderr.strip().startswith("error: output directory "), r.output
    assert made == ["x-s0", "x-s1", "x-s2"] and list((tmp_path / "out").iterdir()) == []


@pytest.mark.parametrize(
    "how",
    [[], ["--seeds", "0-1", "--batch", "lockstep"], ["--robots", "2"]],
    ids=["one run", "lockstep", "a fleet of robots"],
)
def test_a_round_whose_line_the_full_disk_refused_is_not_counted(tmp_path, monkeypatch, how):
    """Found by the process-fault fuzz (tests/test_fuzz.py): after a full disk refused round
    553's line, summary.json counted 553 rounds and episodes.jsonl held 552. The summary
    counts the rounds written, one run, seeds in lockstep or a fleet of robots."""
    import errno

    from click.testing import CliRunner

    from opnav.cli import cli
    from opnav.core import records

    real_append = records.append_line
    lines = {"written": 0}

    def third_refused(path, line):
        if "--seeds" not in how or path.parent.name == "x-s1":  # the run's, or the second seed's
            lines["written"] += 1
            if lines["written"] == 3:
                raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real_append(path, line)

    monkeypatch.setattr(records, "append_line", third_refused)
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    args = ["--episodes", "5", "-q", "-o", "world.max_steps=20", "--out", str(tmp_path), "--name", "x", *how]
    r = CliRunner().invoke(cli, ["run", *args])
    assert r.exit_code == 1 and "disk full" in r.stderr, r.output
    for run in (p for p in tmp_path.iterdir() if p.is_dir()):
        summary, episodes = records.read_summary(run), records.read_episodes(run / "episodes.jsonl")
        assert summary["complete"] is False, run
        assert records.episode_count_problem(run, summary, episodes) is None, run
