"""Real write failures: a file-size limit and a full tmpfs leave a summary and name the file."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import uuid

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
def tiny_tmpfs(tmp_path):
    """A real 100 KB tmpfs (needs root and mount; skipped otherwise)."""
    if not sys.platform.startswith("linux") or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root on Linux")
    mnt = tmp_path / f"tmpfs-{uuid.uuid4().hex[:6]}"
    mnt.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=100k", "tmpfs", str(mnt)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {made.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.mark.slow
def test_a_really_full_disk_leaves_a_summary_and_names_the_file(tiny_tmpfs):
    proc = subprocess.run(
        [*RUN, "--out", str(tiny_tmpfs), "--episodes", "2000", "-o", "world.max_steps=100"],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "disk full" in lines[0], proc.stderr
    assert str(tiny_tmpfs / "r") in lines[0]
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
