"""Running sweeps: identical results on every backend, resume, Ctrl-C, dead workers."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.experiments.sweep import engine
from opnav.experiments.sweep.backends import Finished, LocalBackend, SerialBackend, Task, execute_task
from opnav.experiments.sweep.design import load_plan
from opnav.experiments.sweep.engine import run_sweep


def write_sweep(
    tmp_path: Path,
    factors: str,
    *,
    design: str = "one-at-a-time",
    seeds: str = "2",
    max_steps: int = 30,
    episodes: int = 2,
    base_extra: str = "",
    sweep_extra: str = "",
) -> Path:
    """A tiny sweep file: the paper's defaults with short rounds, and the given [factors] lines."""
    path = tmp_path / "sweep.toml"
    path.write_text(
        f'[sweep]\nname = "tiny"\ndesign = "{design}"\nseeds = {seeds}\n{sweep_extra}'
        f'[base.procedure]\nepisodes = {episodes}\n[base.world]\nname = "arena"\nmax_steps = {max_steps}\n'
        f"{base_extra}[factors]\n{factors}"
    )
    return path


@pytest.fixture
def invoke(monkeypatch):
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    monkeypatch.setenv("COLUMNS", "200")

    def call(*args: str):
        result = CliRunner().invoke(cli, list(args), catch_exceptions=False)
        # Long temporary paths wrap rich's lines; compare the words.
        result.text = " ".join(result.output.split())
        return result

    return call


@pytest.fixture
def tiny(tmp_path) -> Path:
    return write_sweep(tmp_path, 'selector = ["boltzmann", "epsilon-greedy"]\n')


def run_files(out: Path, name: str) -> dict[str, bytes]:
    return {d.name: (d / name).read_bytes() for d in sorted((out / "runs").iterdir())}


def test_serial_and_local_pool_write_identical_runs(invoke, tiny, tmp_path):
    serial, local = tmp_path / "serial", tmp_path / "local"
    r = invoke("sweep", str(tiny), "--backend", "serial", "--out", str(serial))
    assert r.exit_code == 0, r.output
    assert "4 runs" in r.text and "backend serial;" in r.text and "selector=epsilon-greedy seed 1: " in r.text
    r = invoke("sweep", str(tiny), "--workers", "2", "--out", str(local), "-q")
    assert r.exit_code == 0, r.output
    for name in ("episodes.jsonl", "trajectory.json"):
        assert run_files(serial, name) == run_files(local, name)
    assert len(run_files(serial, "summary.json")) == 4
    agg = json.loads((local / "aggregate.json").read_text())
    assert [p["label"] for p in agg["points"]] == ["base", "selector=epsilon-greedy"]
    assert agg["complete"] and agg["points"][0]["metrics"]["train_success"]["n"] == 2
    header = (local / "aggregate.csv").read_text().splitlines()[0]
    assert header.startswith("point,levels,runs,finished,train_success_n,train_success_mean")


def test_a_resume_skips_finished_runs_and_reruns_unfinished_ones(invoke, tiny, tmp_path):
    out = tmp_path / "out"
    assert invoke("sweep", str(tiny), "--backend", "serial", "--out", str(out), "-q").exit_code == 0
    first, second, *_ = sorted((out / "runs").iterdir())
    (second / "summary.json").unlink()  # as if the parent died before writing it
    kept = (first / "episodes.jsonl").stat().st_mtime_ns
    before = (second / "episodes.jsonl").read_bytes()
    r = invoke("sweep", str(tiny), "--backend", "serial", "--out", str(out))
    assert r.exit_code == 0, r.output
    assert "3 already finished" in r.text and "(1 runs run now, 3 found finished)" in r.text
    assert (second / "summary.json").is_file() and (second / "episodes.jsonl").read_bytes() == before
    assert (first / "episodes.jsonl").stat().st_mtime_ns == kept


class _Interrupting:
    """A task function that raises KeyboardInterrupt on its `at`-th call."""

    def __init__(self, at: int) -> None:
        self.at, self.calls = at, 0

    def __call__(self, task: Task) -> Finished:
        self.calls += 1
        if self.calls == self.at:
            raise KeyboardInterrupt
        return execute_task(task)


def test_ctrl_c_keeps_every_finished_run_and_the_resume_completes(tiny, tmp_path, registry):
    plan = load_plan(tiny, registry, out=tmp_path / "out")
    with pytest.raises(KeyboardInterrupt):
        run_sweep(plan, SerialBackend(fn=_Interrupting(at=3)), registry, load_entry_points=False)
    finished = sorted(p.parent.name for p in (plan.out / "runs").glob("*/summary.json"))
    assert finished == sorted(r.id for r in plan.runs[:2])
    outcome = run_sweep(plan, SerialBackend(), registry, load_entry_points=False)
    assert (outcome.skipped, outcome.written, outcome.failures) == (2, 2, {})


class _Told:
    """A sweep listener that notes what it is told."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def __getattr__(self, name: str):
        return lambda *args: self.calls.append((name, *args))


def test_a_sweep_tells_its_listener_what_happens_and_draws_nothing(tiny, tmp_path, registry, capsys):
    plan = load_plan(tiny, registry, out=tmp_path / "out")
    told = _Told()
    run_sweep(plan, SerialBackend(), registry, listener=told, load_entry_points=False)
    names = [c[0] for c in told.calls]
    assert names == ["begin", "batching", "done", "done", "done", "done", "end"]
    assert told.calls[1][1:] == (0, 2, (f"fewer than {engine.MIN_ROBOTS} seeds left in a cell",))
    assert {c[1].id for c in told.calls if c[0] == "done"} == {r.id for r in plan.runs}
    assert capsys.readouterr().out == ""


def _fake(task: Task) -> Finished:
    return Finished([], {}, {"task": task.id}, None)


def _die_once(task: Task) -> Finished:
    """Kill this worker (-9) the first time a task with a `marker` file in its config runs."""
    marker = task.config.get("marker")
    if marker and not Path(marker).exists():
        Path(marker).write_text("died")
        os.kill(os.getpid(), signal.SIGKILL)
    return _fake(task)


def _die_always(task: Task) -> Finished:
    os.kill(os.getpid(), signal.SIGKILL)
    raise AssertionError("unreachable")


def _listener() -> tuple[object, dict[str, list]]:
    log: dict[str, list] = {"done": [], "failed": [], "retry": []}

    class Listener:
        def done(self, task: Task, result: Finished) -> None:
            log["done"].append(result.summary["task"])

        def failed(self, task: Task, message: str) -> None:
            log["failed"].append((task.id, message))

        def retry(self, task: Task, message: str) -> None:
            log["retry"].append(task.id)

    return Listener(), log


def test_the_local_pool_survives_a_killed_worker_and_retries_what_was_lost(tmp_path):
    marker = tmp_path / "marker"
    tasks = [Task("a", {}), Task("b", {"marker": str(marker)}), Task("c", {}), Task("d", {})]
    listener, log = _listener()
    LocalBackend(workers=2, retries=2, fn=_die_once).run(tasks, listener)
    assert sorted(log["done"]) == ["a", "b", "c", "d"] and not log["failed"]
    assert "b" in log["retry"] and marker.read_text() == "died"


def _where(task: Task) -> Finished:
    """A fake run saying which worker ran it and what that worker had ready before it."""
    from opnav.core import compiled
    from opnav.experiments.sweep import backends

    warm = {"registries": sorted(backends._REGISTRIES), "numba": "numba" in sys.modules}
    return Finished(
        [], {}, {"task": task.id, "pid": os.getpid(), **warm, "uses_numba": compiled.numba() is not None}, None
    )


def test_a_pool_worker_runs_run_after_run_and_is_warm_before_the_first():
    results = []

    class Listener:
        def done(self, task: Task, result: Finished) -> None:
            results.append(result.summary)

        def failed(self, task: Task, message: str) -> None:
            raise AssertionError(message)

        retry = failed

    backend = LocalBackend(workers=2, retries=0, fn=_where)
    backend.start(load_entry_points=False)
    backend.run([Task(str(i), {}, load_entry_points=False) for i in range(6)], Listener())
    assert sorted(r["task"] for r in results) == [str(i) for i in range(6)]
    assert len({r["pid"] for r in results}) <= 2  # the workers live for the whole sweep
    assert all(r["registries"] == [False] and r["numba"] == r["uses_numba"] for r in results)


def test_a_started_pool_that_runs_nothing_is_stopped():
    backend = LocalBackend(workers=1, fn=_where)
    backend.start(load_entry_points=False)
    (process,) = backend._started._processes.values()
    backend.close()
    assert backend._started is None and not process.is_alive()


def test_a_sweep_file_refused_after_the_workers_started_stops_them(invoke, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\nname = "bad"\nseeds = "many"\n')
    r = invoke("sweep", str(bad), "--workers", "2", "--out", str(tmp_path / "out"))
    assert r.exit_code == 2 and "seeds" in r.output, r.output
    assert not multiprocessing.active_children()  # the pool started before the file was read is gone


def test_a_run_that_always_kills_its_worker_fails_after_its_retries():
    listener, log = _listener()
    LocalBackend(workers=1, retries=1, fn=_die_always).run([Task("x", {})], listener)
    assert log["failed"] == [("x", "its worker died (attempt 2 of 2)")] and log["retry"] == ["x"]


def test_a_run_that_raises_fails_alone_and_the_sweep_exits_1(invoke, tmp_path):
    # A goal inside the first obstacle of the paper scenario: the world refuses it when built.
    path = write_sweep(tmp_path, '"world.goal" = [[3.8, 3.0]]\n', seeds="1")
    r = invoke("sweep", str(path), "--backend", "serial", "--out", str(tmp_path / "out"))
    assert r.exit_code == 1
    assert (
        "failed" in r.text and "1 run(s) failed" in r.text and "WorldError: world: goal (3.8, 3) m is inside" in r.text
    )
    agg = json.loads((tmp_path / "out" / "aggregate.json").read_text())
    assert [p["finished"] for p in agg["points"]] == [1, 0] and not agg["complete"]


def test_missing_ray_is_one_line_naming_the_extra(invoke, tiny, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    r = CliRunner().invoke(cli, ["sweep", str(tiny), "--backend", "ray"])
    assert r.exit_code == 2 and r.output.strip() == "error: --backend ray needs ray: pip install 'opnav[ray]'"


def test_address_is_only_for_ray(invoke, tiny):
    r = CliRunner().invoke(cli, ["sweep", str(tiny), "--address", "auto"])
    assert r.exit_code == 2 and "--address: only for --backend ray" in r.output


def test_dry_run_lists_the_runs_and_writes_nothing(invoke, tiny, tmp_path):
    r = invoke("sweep", str(tiny), "--dry-run", "--out", str(tmp_path / "out"))
    assert r.exit_code == 0 and r.output.count("to run") == 4 and not (tmp_path / "out").exists()


@pytest.mark.slow
def test_sigint_mid_sweep_exits_130_keeps_finished_runs_and_resumes(tmp_path, gate):
    # The gate holds the runs of seeds 1 and 2 after an episode: at the signal, the seed-0
    # runs handed out before them are finished and both workers are mid-run, on any machine.
    path = write_sweep(tmp_path, 'selector = ["boltzmann", "epsilon-greedy"]\n', seeds="3", max_steps=400, episodes=3)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "opnav", "sweep", str(path), "--workers", "2", "--out", str(out), "-q"]
    env = gate.env(seeds="1,2")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        gate.wait_held(2, proc)
        deadline = time.monotonic() + 300  # against a hang only
        while not list(out.glob("runs/*/summary.json")) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # the parent writes a finished run once its worker sent it back
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, output
    assert "interrupted:" in output and "run the same command again to resume" in output
    kept = {p.parent.name for p in out.glob("runs/*/summary.json")}
    assert 1 <= len(kept) <= 2
    gate.open()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"{len(kept)} already finished" in done.stdout
    assert len(list(out.glob("runs/*/summary.json"))) == 6


def test_a_cells_seeds_run_in_lockstep_write_the_runs_of_seeds_one_by_one(invoke, tmp_path, monkeypatch):
    sweep = write_sweep(tmp_path, 'selector = ["boltzmann", "greedy-unblocked"]\n', seeds="4")
    monkeypatch.setattr(engine, "MIN_ROBOTS", 4)
    r = invoke("sweep", str(sweep), "--backend", "serial", "--out", str(tmp_path / "lockstep"), "-q")
    assert r.exit_code == 0, r.output
    assert "lockstep: the seeds of 1 of 2 cells run together" in r.text
    assert "one by one: selector 'greedy-unblocked' has no batched form" in r.text
    monkeypatch.setattr(engine, "MIN_ROBOTS", 100)
    r = invoke("sweep", str(sweep), "--workers", "2", "--out", str(tmp_path / "alone"), "-q")
    assert r.exit_code == 0, r.output
    assert "lockstep" not in r.text and "fewer than 100 seeds left in a cell" in r.text
    for name in ("episodes.jsonl", "trajectory.json", "checkpoint.npz"):
        assert run_files(tmp_path / "lockstep", name) == run_files(tmp_path / "alone", name)
    # A resume finds every lockstep run finished, each written on its own.
    r = invoke("sweep", str(sweep), "--backend", "serial", "--out", str(tmp_path / "lockstep"))
    assert "(0 runs run now, 8 found finished)" in r.text


def test_a_run_of_many_robots_trains_them_in_one_learner_and_never_joins_a_lockstep_cell(invoke, tmp_path, monkeypatch):
    """A sweep's run of `procedure.robots` robots is what `opnav run --robots` trains."""
    sweep = write_sweep(tmp_path, 'selector = ["boltzmann"]\n', seeds="4")
    sweep.write_text(sweep.read_text().replace("episodes = 2\n", "episodes = 2\nrobots = 3\n"))
    monkeypatch.setattr(engine, "MIN_ROBOTS", 4)
    r = invoke("sweep", str(sweep), "--backend", "serial", "--out", str(tmp_path / "out"), "-q")
    assert r.exit_code == 0, r.output
    assert "procedure.robots = 3: each run steps its own robots in lockstep" in r.text
    runs = sorted((tmp_path / "out" / "runs").iterdir())
    assert len(runs) == 4
    run = runs[-1]
    records = [json.loads(x) for x in (run / "episodes.jsonl").read_text().splitlines()]
    assert all(len(x["robot_reached"]) == 3 for x in records if x["phase"] == "train")
    alone = tmp_path / "alone"
    r = invoke("run", "--config", str(run / "config.toml"), "--out", str(alone), "--name", "alone", "-q")
    assert r.exit_code == 0, r.output
    assert (alone / "alone" / "episodes.jsonl").read_bytes() == (run / "episodes.jsonl").read_bytes()
