"""Killed and terminated processes: a sweep's workers die with their parent; SIGTERM is Ctrl-C.

Each test drives a real `python -m opnav` subprocess and is bounded in time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")

ENV = {**os.environ, "OPNAV_LOAD_PLUGINS": "", "COLUMNS": "200"}


def _stat(pid: int) -> tuple[str, int] | None:
    """A process's state letter and parent pid, or None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()
    return fields[0], int(fields[1])


def descendants(root: int) -> set[int]:
    """Every living process below `root`."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (st := _stat(int(entry.name))) is not None and st[0] != "Z":
            parents[int(entry.name)] = st[1]
    found, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    return {pid for pid in pids if (st := _stat(pid)) is not None and st[0] != "Z"}


def long_sweep(tmp_path: Path) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(
        '[sweep]\nname = "long"\ndesign = "one-at-a-time"\nseeds = 4\n'
        '[base.procedure]\nepisodes = 200\n[base.world]\nname = "arena"\nmax_steps = 2000\n'
        '[factors]\nselector = ["boltzmann", "epsilon-greedy"]\n'
    )
    return path


def start_sweep(tmp_path: Path) -> tuple[subprocess.Popen, set[int]]:
    """A sweep with two local workers, returned once both workers are running."""
    cmd = [sys.executable, "-m", "opnav", "sweep", str(long_sweep(tmp_path)), "--workers", "2"]
    proc = subprocess.Popen(
        [*cmd, "--out", str(tmp_path / "out"), "-q"],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    workers: set[int] = set()
    while time.monotonic() < deadline and proc.poll() is None:
        workers = {p for p in descendants(proc.pid) if b"spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes()}
        if len(workers) >= 2:
            break
        time.sleep(0.1)
    if len(workers) < 2:
        proc.kill()
        pytest.fail(f"the sweep's workers never started: {proc.communicate(timeout=10)[1]}")
    time.sleep(1.0)  # the workers are past their initializer, computing
    return proc, descendants(proc.pid)


def wait_gone(pids: set[int], seconds: float) -> set[int]:
    deadline = time.monotonic() + seconds
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return alive(pids)


def _reap_leftovers(pids: set[int]) -> None:
    for pid in alive(pids):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.slow
def test_kill_9_of_a_sweeps_parent_leaves_no_opnav_process_after_10_s(tmp_path):
    proc, children = start_sweep(tmp_path)
    try:
        proc.kill()
        proc.wait(timeout=10)
        left = wait_gone(children, 10)
        assert not left, f"processes left after kill -9 of the sweep: {sorted(left)}"
    finally:
        _reap_leftovers(children)


@pytest.mark.slow
def test_sigterm_of_a_sweep_stops_its_workers_and_exits_143(tmp_path):
    proc, children = start_sweep(tmp_path)
    try:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 143, err
        assert err.strip().splitlines()[-1] == "terminated" and "Traceback" not in err
        assert not wait_gone(children, 10)
    finally:
        _reap_leftovers(children)


@pytest.mark.slow
def test_sigterm_of_opnav_run_keeps_the_summary_and_the_checkpoint(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "opnav", "run", "--out", str(out), "--name", "r", "--episodes", "5000", "-q"]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "r" / "episodes.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    assert err.strip() == "terminated"
    summary = json.loads((out / "r" / "summary.json").read_text())
    assert summary["complete"] is False and summary["episodes"] >= 1
    assert (out / "r" / "checkpoint.npz").is_file()


def test_the_next_run_removes_temporaries_of_dead_writers_only(tmp_path):
    """`.NAME.HOST-PID.*.tmp` files: a dead writer's are removed, a live one's (another run
    into the same --out), another host's and untagged ones stay."""
    import socket

    from opnav.core import records

    host = socket.gethostname()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    run = tmp_path / "r"
    run.mkdir()
    stale = run / f".episodes.jsonl.{host}-{dead.pid}.abc123.tmp"
    live = run / f".episodes.jsonl.{host}-{os.getpid()}.def456.tmp"
    other_host = run / f".episodes.jsonl.{host}x-{dead.pid}.ghi789.tmp"
    untagged = run / ".summary.json.jkl012.tmp"
    for p in (stale, live, other_host, untagged):
        p.write_text("half a file")
    assert records.remove_dead_temporaries(tmp_path) == [stale]
    assert not stale.exists() and live.exists() and other_host.exists() and untagged.exists()
    # write_atomic tags its temporary file with this host and pid.
    names = []
    real = os.replace
    try:
        os.replace = lambda src, dst: (names.append(Path(src).name), real(src, dst))[1]
        records.write_atomic(tmp_path / "x.json", "{}")
    finally:
        os.replace = real
    assert names and names[0].startswith(f".x.json.{host}-{os.getpid()}.") and names[0].endswith(".tmp")


@pytest.mark.slow
def test_kill_9_mid_write_leaves_no_temporary_after_the_next_run(tmp_path, box_world):
    """A real `kill -9` of `opnav run` while it writes episodes.jsonl (polled until a kill
    lands mid-write): the killed run's directory keeps a `.episodes.jsonl.HOST-PID.*.tmp`
    (and no summary.json); the next `opnav run` into the same --out removes it."""
    out = tmp_path / "out"
    base = [sys.executable, "-m", "opnav", "run", "--out", str(out), "--name", "r", "-q"]
    world = ["-o", f"world.scenario={box_world}", "-o", "world.max_steps=3"]
    left: list[Path] = []
    for _attempt in range(10):
        proc = subprocess.Popen([*base, *world, "--episodes", "100000"], env=ENV, stderr=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and proc.poll() is None:
                if list(out.glob("*/.episodes.jsonl.*.tmp")):
                    proc.kill()  # SIGKILL: no handler, no clean-up
                    break
        finally:
            proc.kill()
            proc.wait(timeout=30)
        left = list(out.glob("*/.*.tmp"))
        if left:
            break
    assert left, "no kill landed while episodes.jsonl was being written in 10 tries"
    assert all(not (p.parent / "summary.json").exists() for p in left)
    r = subprocess.run([*base, *world, "--episodes", "1"], env=ENV, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert not list(out.glob("*/.*.tmp")) and not list(out.glob(".*.tmp"))
