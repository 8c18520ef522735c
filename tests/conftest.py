from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import settings

from opnav.core.entries import Registry
from opnav.core.registry import build_registry

# A loaded 2-core machine can stall any example; properties are about values, not time.
settings.register_profile("opnav", deadline=None)
settings.load_profile("opnav")

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"


@pytest.fixture(autouse=True)
def plugin_cache(tmp_path_factory, monkeypatch) -> Path:
    """Each test's own plugin cache (the user's is left alone): tests install plugins of the
    same name and version with other code."""
    folder = tmp_path_factory.mktemp("plugin-cache")
    monkeypatch.setenv("OPNAV_CACHE_DIR", str(folder))
    return folder


@pytest.fixture(scope="session")
def movingai() -> Path:
    """Three MovingAI benchmark maps with their published optimal lengths, shipped in
    tests/data/movingai (their terms are in the README beside them)."""
    return DATA / "movingai"


@pytest.fixture(scope="session")
def registry() -> Registry:
    """Built-ins only: installed third-party plugins must not change test outcomes."""
    return build_registry(load_entry_points=False)


@pytest.fixture
def box_world(tmp_path: Path) -> Path:
    """A 4 m x 4 m walled room with nothing inside, start at its centre."""
    path = tmp_path / "box.toml"
    path.write_text('name = "box"\nsize = [4, 4]\nstart = [2, 2]\ngoal = [3.5, 3.5]\nobstacles = []\n')
    return path


@pytest.fixture
def numba_switch(monkeypatch):
    """`numba_switch(on)`: the compiled kernels on (numba must be installed) or off for this
    test, through OPNAV_NO_NUMBA; every kernel is made again, and again after the test."""
    from opnav.core import compiled

    def switch(on: bool) -> None:
        monkeypatch.setenv("OPNAV_NO_NUMBA", "0" if on else "1")
        compiled.reset()

    yield switch
    monkeypatch.undo()
    compiled.reset()


class Gate:
    """The test-only plugin of tests/data/gate for `opnav` subprocesses: every run started
    with `env()` stops after an episode (of the `seeds` given, else of every seed; `at`
    "run-end": at the end of the run instead) until `open()`; `wait_held(n, proc)` returns
    once `n` processes wait there."""

    def __init__(self, folder: Path) -> None:
        folder.mkdir()
        self.folder = folder

    def env(self, seeds: str = "", at: str = "episode") -> dict[str, str]:
        path = [str(DATA / "gate"), *filter(None, [os.environ.get("PYTHONPATH")])]
        return {
            **os.environ,
            "OPNAV_LOAD_PLUGINS": "gate",
            "OPNAV_GATE": str(self.folder),
            "OPNAV_GATE_SEEDS": seeds,
            "OPNAV_GATE_AT": at,
            "PYTHONPATH": os.pathsep.join(path),
            "COLUMNS": "200",
        }

    def held(self) -> set[int]:
        """The pids waiting at the gate."""
        return {int(p.name.removeprefix("held-")) for p in self.folder.glob("held-*")}

    def wait_held(self, count: int, proc: subprocess.Popen, seconds: float = 300.0) -> set[int]:
        # Bounded only against a hang: a cold start (numba compiling) on a loaded machine
        # takes tens of seconds, and nothing here depends on how long it takes.
        deadline = time.monotonic() + seconds
        while len(self.held()) < count:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                out, err = proc.communicate(timeout=30)
                said = (out or "") + (err or "")
                pytest.fail(f"{len(self.held())} of {count} runs reached the gate (exit {proc.returncode}): {said}")
            time.sleep(0.05)
        return self.held()

    def open(self) -> None:
        (self.folder / "open").touch()


@pytest.fixture
def gate(tmp_path: Path) -> Gate:
    return Gate(tmp_path / "gate")


@pytest.fixture
def disk_fills(monkeypatch):
    """`disk_fills(counts)`: the disk fills in the middle of the nth line appended to a file
    that `counts(path)` counts (True for the lines to count), n = `at` (default 3): half the
    line is written, then ENOSPC; every other write goes through."""
    import errno

    from opnav.core import records

    real_append, real_write = records.append_line, os.write

    def half_then_full(fd, data):
        real_write(fd, bytes(data[: len(data) // 2]))
        raise OSError(errno.ENOSPC, "No space left on device")

    def fill(counts, at: int = 3) -> None:
        seen = {"lines": 0}

        def failing(path, line):
            seen["lines"] += bool(counts(path))
            if seen["lines"] == at:
                monkeypatch.setattr(os, "write", half_then_full)
            try:
                return real_append(path, line)
            finally:
                monkeypatch.setattr(os, "write", real_write)

        monkeypatch.setattr(records, "append_line", failing)

    return fill


@pytest.fixture
def tmpfs(tmp_path):
    """`tmpfs(size)`: a real tmpfs of `size` (bytes, or "100k") (needs root and mount; skipped otherwise)."""
    mounted: list[Path] = []

    def mount(size: int | str) -> Path:
        if not sys.platform.startswith("linux") or os.geteuid() != 0:
            pytest.skip("mounting a tmpfs needs root on Linux")
        mnt = tmp_path / f"tmpfs-{len(mounted)}"
        mnt.mkdir()
        made = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True)
        if made.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs: {made.stderr.decode().strip()}")
        mounted.append(mnt)
        return mnt

    yield mount
    for mnt in mounted:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)
