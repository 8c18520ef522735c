"""Killed and terminated processes: a sweep's workers die with their parent; SIGTERM is Ctrl-C.

Each test drives a real `python -m opnav` subprocess. A signal is sent at a known point of a
run, where the test-only gate plugin holds it (tests/conftest.py `gate`), never after a
guessed delay: the runs are past their start-up however slow it is, and still unfinished
however fast the machine.
"""

from __future__ import annotations

import contextlib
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


def start_sweep(tmp_path: Path, gate) -> tuple[subprocess.Popen, set[int]]:
    """A sweep with two local workers, returned once both are held in a run by the gate
    (past their start-up, inside a run), with every process below the sweep."""
    path = tmp_path / "sweep.toml"
    path.write_text(
        '[sweep]\nname = "held"\ndesign = "one-at-a-time"\nseeds = 2\n'
        '[base.procedure]\nepisodes = 3\n[base.world]\nname = "arena"\nmax_steps = 50\n'
        '[factors]\nselector = ["boltzmann", "epsilon-greedy"]\n'
    )
    cmd = [sys.executable, "-m", "opnav", "sweep", str(path), "--workers", "2", "--out", str(tmp_path / "out"), "-q"]
    proc = subprocess.Popen(cmd, env=gate.env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    workers = gate.wait_held(2, proc)
    children = descendants(proc.pid)
    if not workers <= children:
        proc.kill()
        pytest.fail(f"held processes {sorted(workers)} are not the sweep's workers {sorted(children)}")
    return proc, children


def wait_gone(pids: set[int], seconds: float) -> set[int]:
    deadline = time.monotonic() + seconds
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return alive(pids)


def _reap_leftovers(pids: set[int]) -> None:
    for pid in alive(pids):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_kill_9_of_a_sweeps_parent_leaves_no_opnav_process_after_10_s(tmp_path, gate):
    proc, children = start_sweep(tmp_path, gate)
    try:
        proc.kill()
        proc.wait(timeout=10)
        left = wait_gone(children, 10)
        assert not left, f"processes left after kill -9 of the sweep: {sorted(left)}"
    finally:
        _reap_leftovers(children)


@pytest.mark.slow
def test_sigterm_of_a_sweep_stops_its_workers_and_exits_143(tmp_path, gate):
    proc, children = start_sweep(tmp_path, gate)
    try:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 143, err
        assert err.strip().splitlines()[-1] == "terminated" and "Traceback" not in err
        assert not wait_gone(children, 10)
    finally:
        _reap_leftovers(children)


@pytest.mark.slow
def test_sigterm_of_opnav_run_keeps_the_summary_and_the_checkpoint(tmp_path, gate):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "opnav", "run", "--out", str(out), "--name", "r", "--episodes", "3", "-q"]
    proc = subprocess.Popen(cmd, env=gate.env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        gate.wait_held(1, proc)  # after its first episode
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143, err
    assert err.strip() == "terminated"
    summary = json.loads((out / "r" / "summary.json").read_text())
    assert summary["complete"] is False and summary["episodes"] == 1
    assert (out / "r" / "checkpoint.npz").is_file()


@pytest.mark.slow
def test_sigterm_in_a_runs_final_writes_still_writes_its_summary(tmp_path, gate):
    """Held as the run ends (its rounds done, its files not yet written): the summary was
    lost to the signal; it is written, marked incomplete, with the rest of the files."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "opnav", "run", "--out", str(out), "--name", "r", "--episodes", "2", "-q"]
    proc = subprocess.Popen(cmd, env=gate.env(at="run-end"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        gate.wait_held(1, proc)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143 and err.strip() == "terminated", err
    summary = json.loads((out / "r" / "summary.json").read_text())
    assert summary["complete"] is False and summary["episodes"] == 2
    assert (out / "r" / "checkpoint.npz").is_file() and not list((out / "r").glob(".*.tmp"))


def test_ctrl_c_while_a_runs_files_are_written_leaves_its_summary(tmp_path, monkeypatch, registry):
    """Ctrl-C as the checkpoint is being written: the checkpoint's temporary is removed and
    the summary still written, marked incomplete, before the interruption goes on."""
    from opnav.core import config as cfg
    from opnav.core import records
    from opnav.core.runner import execute

    def interrupted(path, arrays):
        raise KeyboardInterrupt

    monkeypatch.setattr(records, "save_checkpoint", interrupted)
    data = cfg.compose(None, {}, ["world.max_steps=20"], episodes=2, out=str(tmp_path), name="r")
    with pytest.raises(KeyboardInterrupt):
        execute(cfg.resolve(data, registry), registry)
    run = tmp_path / "r"
    assert records.read_summary(run)["complete"] is False and (run / "trajectory.json").is_file()
    assert not (run / "checkpoint.npz").exists() and not list(run.glob(".*.tmp"))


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
def test_kill_9_mid_run_leaves_whole_episode_lines_and_the_next_run_no_temporary(tmp_path, box_world):
    """Real `kill -9`s of `opnav run` at moments spread over its rounds (3-step rounds, so a
    line of episodes.jsonl is appended every few hundred microseconds): each killed run's
    directory has no summary.json, every line of its episodes.jsonl but a cut-short last one
    is a whole record, and the next `opnav run` into the same --out leaves no temporary."""
    from opnav.core import records

    out = tmp_path / "out"
    base = [sys.executable, "-m", "opnav", "run", "--out", str(out), "-q"]
    world = ["-o", f"world.scenario={box_world}", "-o", "world.max_steps=3"]
    for attempt in range(4):
        run = out / f"k{attempt}"
        proc = subprocess.Popen([*base, "--name", run.name, *world, "--episodes", "100000"], env=ENV)
        try:
            # The moment is the size episodes.jsonl has reached, not a time: bounded only
            # against a hang, as a cold start on a loaded machine takes tens of seconds.
            deadline = time.monotonic() + 300
            while not (run / "episodes.jsonl").is_file() or (run / "episodes.jsonl").stat().st_size <= 2000 * attempt:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"run {run.name} ended or hung before its kill (exit {proc.returncode})")
                time.sleep(0.001)
            proc.kill()  # SIGKILL: no handler, no clean-up
        finally:
            proc.kill()
            proc.wait(timeout=30)
        assert not (run / "summary.json").exists()
        torn: list[str] = []
        episodes = records.read_episodes(run / "episodes.jsonl", torn)
        assert episodes and [e["episode"] for e in episodes] == list(range(1, len(episodes) + 1))
        assert len(torn) <= 1
    r = subprocess.run([*base, "--name", "next", *world, "--episodes", "1"], env=ENV, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert not list(out.glob("*/.*.tmp")) and not list(out.glob(".*.tmp"))


_KILLED_MID_LINE = """
import os, signal, sys
from pathlib import Path
from opnav.core import records
path = Path(sys.argv[1])
for n in (1, 2):
    records.append_line(path, '{"episode": %d, "phase": "train", "steps": 10, "collisions": 0, "reached": false}' % n)
fd = os.open(path, os.O_WRONLY | os.O_APPEND)
os.write(fd, b'{"episode": 3, "st')  # the first bytes of the third line, then the kill
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_writer_killed_mid_line_leaves_a_torn_line_the_readers_recognize(tmp_path, box_world):
    """A process killed with -9 between the bytes of a line: the finished lines read back, the
    cut-short one is dropped and named for an unfinished run (`opnav report` says so on its
    page), and is damage in a finished one (a sweep reruns it)."""
    from click.testing import CliRunner

    from opnav.cli import cli
    from opnav.core import records
    from opnav.core.errors import DamagedFileError

    path = tmp_path / "episodes.jsonl"
    proc = subprocess.run([sys.executable, "-c", _KILLED_MID_LINE, str(path)], env=ENV)
    assert proc.returncode == -signal.SIGKILL and path.read_bytes().endswith(b'"st')
    torn: list[str] = []
    assert [e["episode"] for e in records.read_episodes(path, torn)] == [1, 2]
    assert torn == [f"{path}:3: the last line was cut short (a write interrupted), 18 bytes dropped."]
    with pytest.raises(DamagedFileError, match=r"episodes.jsonl:3: damaged: its last line is cut short"):
        records.read_episodes(path)

    # The same in a run directory: a finished run whose summary.json is then removed.
    out = tmp_path / "runs"
    ok = CliRunner().invoke(
        cli,
        [
            "run",
            "--out",
            str(out),
            "--name",
            "r",
            "--episodes",
            "2",
            "-q",
            "-o",
            f"world.scenario={box_world}",
            "-o",
            "world.max_steps=20",
        ],
    )
    assert ok.exit_code == 0, ok.output
    run = out / "r"
    with open(run / "episodes.jsonl", "ab") as fh:
        fh.write(b'{"episode": 3, "st')
    problem = records.run_problem(run)  # finished: damage, and a sweep reruns it
    assert problem == f"{run / 'episodes.jsonl'}:4: damaged: its last line is cut short (no newline)"
    (run / "summary.json").unlink()
    report = CliRunner().invoke(cli, ["report", str(run), "--out", str(tmp_path / "report")])
    assert report.exit_code == 0, report.output
    page = (tmp_path / "report" / "report.html").read_text()
    assert "the last line was cut short" in page and "not finished" in page


#: Four seeds in lockstep (`--batch lockstep`: below `lockstep.MIN_ROBOTS` auto would run them one by one).
LOCKSTEP = ["--seeds", "0-3", "--batch", "lockstep", "--episodes", "3", "-o", "world.max_steps=50", "-q"]
SEEDS = ("r-s0", "r-s1", "r-s2", "r-s3")


def start_lockstep(out: Path, gate, seeds: str, at: str = "episode") -> subprocess.Popen:
    """`opnav run --seeds 0-3` in lockstep, returned once the gate holds it: after round 1 of
    every seed (`seeds` "3", the last seed), or (`at` "run-end") as seed `seeds` ends."""
    cmd = [sys.executable, "-m", "opnav", "run", "--out", str(out), "--name", "r", *LOCKSTEP]
    proc = subprocess.Popen(
        cmd,
        env=gate.env(seeds, at),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    gate.wait_held(1, proc)
    return proc


@pytest.fixture
def ctrl_c_raises():
    """Ctrl-C raises KeyboardInterrupt in this process, as in a terminal, even where the
    tests run with SIGINT ignored (a background job, which Python keeps ignoring); the
    handler the tests had is put back after."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def _default_sigint() -> None:
    """Ctrl-C raises KeyboardInterrupt in the child even where the tests run with SIGINT
    ignored (a background job), which Python would otherwise keep ignoring."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_kill_9_of_a_lockstep_run_keeps_every_seeds_finished_rounds(tmp_path, gate):
    """Found: `kill -9` of `opnav run --seeds 0-7 --batch lockstep` after 14 rounds of every
    seed left no run directory at all. Each seed's directory is made as training starts and
    its episodes.jsonl grows by a flushed line per round, as a single run's."""
    from opnav.core import records

    out = tmp_path / "out"
    proc = start_lockstep(out, gate, "3")
    proc.kill()
    proc.communicate(timeout=30)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == list(SEEDS)
    for name in SEEDS:
        run = out / name
        assert (run / "config.toml").is_file() and not (run / "summary.json").exists()
        assert [e["episode"] for e in records.read_episodes(run / "episodes.jsonl")] == [1]
    r = subprocess.run(
        [sys.executable, "-m", "opnav", "run", "--out", str(out), "--name", "next", "--episodes", "1", "-q"],
        env=ENV,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert not list(out.glob("*/.*.tmp")), "the next run removes the killed run's temporaries"


@pytest.mark.slow
@pytest.mark.parametrize(
    "sig, status, said",
    [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")],
    ids=["SIGTERM", "SIGINT"],
)
@pytest.mark.parametrize("moment", ["training", "final writes"])
def test_a_signal_to_a_lockstep_run_leaves_every_seeds_summary(tmp_path, gate, sig, status, said, moment):
    """SIGTERM or Ctrl-C after round 1 of every seed, or as the seeds' files are written (held
    at seed 1's run end: seed 0 written, seeds 1-3 not). Found: in the final writes only seed
    0 was kept, seeds 1-3 were lost and a `.summary.json.*.tmp` stayed, with exit 143 / 130
    as if kept. Every seed now keeps its rounds and its summary (incomplete where the signal
    came before it was written), and no temporary stays."""
    from opnav.core import records

    out = tmp_path / "out"
    training = moment == "training"
    proc = start_lockstep(out, gate, "3" if training else "1", "episode" if training else "run-end")
    try:
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == status, err
    assert err.strip().splitlines()[-1] == said and "Traceback" not in err
    for name in SEEDS:
        run = out / name
        summary = records.read_summary(run)
        assert summary is not None, f"{name}: no summary.json"
        assert summary["complete"] is (not training and name == "r-s0"), name
        trained = [e for e in records.read_episodes(run / "episodes.jsonl") if e["phase"] == "train"]
        assert summary["episodes"] == len(trained) == (1 if training else 3), name
        assert (run / "checkpoint.npz").is_file() and not list(run.glob(".*.tmp")), name


@pytest.mark.parametrize(
    "how",
    [[], ["--seeds", "0-1", "--batch", "lockstep"], ["--robots", "2"]],
    ids=["one run", "lockstep", "a fleet of robots"],
)
def test_ctrl_c_just_after_a_rounds_line_is_written_keeps_and_counts_it(tmp_path, monkeypatch, how, ctrl_c_raises):
    """Found by the process-fault fuzz (tests/test_fuzz.py): SIGTERM as round 39's line was
    flushed (its `fsync`) cut the whole line away again, a round reported finished then
    lost. A signal while a round is written and counted now takes effect once it is both:
    the line stays and the summary counts it, one run, seeds in lockstep or a fleet."""
    from click.testing import CliRunner

    from opnav.cli import cli
    from opnav.core import records

    real_fsync = os.fsync
    flushed = {"lines": 0}

    def fsync(fd):
        real_fsync(fd)
        if os.readlink(f"/proc/self/fd/{fd}").endswith("episodes.jsonl"):
            flushed["lines"] += 1
            if flushed["lines"] == 3:
                os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C lands here, the line whole

    monkeypatch.setattr(records.os, "fsync", fsync)
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    args = ["--episodes", "5", "-q", "-o", "world.max_steps=20", "--out", str(tmp_path), "--name", "x", *how]
    r = CliRunner().invoke(cli, ["run", *args])
    assert r.exit_code == 130 and r.stderr.strip() == "interrupted", r.output
    lines = 0
    for run in (p for p in tmp_path.iterdir() if p.is_dir()):
        summary, episodes = records.read_summary(run), records.read_episodes(run / "episodes.jsonl")
        assert summary["complete"] is False, run
        assert records.episode_count_problem(run, summary, episodes) is None, run
        lines += len(episodes)
    assert lines == 3


@pytest.mark.parametrize(
    "how",
    [[], ["--seeds", "0-1", "--batch", "lockstep"], ["--robots", "2"]],
    ids=["one run", "lockstep", "a fleet of robots"],
)
def test_ctrl_c_as_a_run_directory_is_begun_still_leaves_its_summary(tmp_path, monkeypatch, how, ctrl_c_raises):
    """Found by the process-fault fuzz: SIGTERM 13 ms after the first config.toml (the run
    directories' first files being written) left a seed's directory without a summary and
    one with its held-back summary space. Every run directory made now gets its summary."""
    from click.testing import CliRunner

    from opnav.cli import cli
    from opnav.core import records

    real_reserve = records.reserve

    def reserve(path, size):
        held = real_reserve(path, size)
        if path.parent.name in ("x", "x-s0"):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C lands as the first run directory is begun
        return held

    monkeypatch.setattr(records, "reserve", reserve)
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    args = ["--episodes", "5", "-q", "-o", "world.max_steps=20", "--out", str(tmp_path), "--name", "x", *how]
    r = CliRunner().invoke(cli, ["run", *args])
    assert r.exit_code == 130 and r.stderr.strip() == "interrupted", r.output
    runs = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert len(runs) == (2 if "--seeds" in how else 1)
    for run in runs:
        summary = records.read_summary(run)
        assert summary is not None and summary["complete"] is False and summary["episodes"] == 0, run
        assert not list(run.glob(".*.tmp")), run


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_during_a_finalizer_still_stops_the_command(sig):
    """Found by the process-fault fuzz: SIGTERM while a finalizer ran (llvmlite's
    `ObjectRef.__del__`, collected mid-run) raised `Terminated` inside `__del__`, where Python
    prints `Exception ignored in ...` and a traceback and drops it: the run went on and
    exited 0. The handlers wait for the finalizer to end, then stop the command."""
    from opnav import cli

    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    ran = []

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), sig)
            ran.extend(range(100))  # the handler runs here, inside __del__
            ran.append("finished")

    try:
        cli.handle_signals()
        with pytest.raises(cli.Terminated if sig == signal.SIGTERM else KeyboardInterrupt):
            Finalized()  # collected at once
            deadline = time.monotonic() + 30  # against a hang only: the signal comes again soon
            while time.monotonic() < deadline:
                time.sleep(0.001)
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
    assert ran[-1] == "finished", "the finalizer ran to its end, and the command stopped after it"
