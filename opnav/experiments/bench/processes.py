"""What is measured in fresh processes, in wall time: a small `opnav sweep` with one and two
workers, `opnav --help`'s start-up (with the plugins installed, and with the contrib package
and a plugin that takes 0.5 s to import: `opnav --help`, `opnav run --help`, `opnav
components`), and a 20-round paper run by the CLI (its wall time, peak resident memory, and
whether torch was imported)."""

from __future__ import annotations

import json
import os
import resource
import shutil
import statistics
import string
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from opnav.experiments.bench.figures import Figure
from opnav.experiments.bench.shared import program


def _opnav_command() -> list[str]:
    script = Path(sys.executable).with_name("opnav")
    return [str(script)] if script.exists() else [sys.executable, "-m", "opnav"]


def sweep(seeds: int, rounds: int, max_steps: int, repeats: int, folder: Path) -> dict[str, Any]:
    """Wall time of the same small `opnav sweep` (2 points x `seeds` paper runs) with
    --workers 1 and --workers 2, each a fresh subprocess into a fresh directory, alternated
    `repeats` times; the speed-up is the median of the repeats' ratios."""
    path = folder / "bench-sweep.toml"
    path.write_text(string.Template(program("sweep.toml")).substitute(seeds=seeds, rounds=rounds, max_steps=max_steps))
    env = {**os.environ, "OPNAV_LOAD_PLUGINS": ""}
    times: dict[int, list[float]] = {1: [], 2: []}
    for r in range(repeats):
        for workers in (1, 2):
            out = folder / f"sweep-{r}-{workers}"
            command = [*_opnav_command(), "sweep", str(path), "--workers", str(workers), "--out", str(out), "-q"]
            t0 = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True, env=env)
            times[workers].append(time.perf_counter() - t0)
            shutil.rmtree(out, ignore_errors=True)
    ratios = [one / two for one, two in zip(times[1], times[2], strict=True)]
    return {
        "runs": 2 * seeds,
        "one_worker_s": times[1],
        "two_workers_s": times[2],
        "speedup": statistics.median(ratios),
    }


def startup(*args: str, env: dict[str, str] | None = None, repeats: int = 5) -> dict[str, float]:
    """Median wall seconds of `opnav ARGS` (default `--help`) in a fresh process, and its median
    CPU seconds (user + system, which another process on the same core does not inflate)."""
    wall, cpu = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([*_opnav_command(), *(args or ["--help"])], check=True, capture_output=True, env=env)
        wall.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return {"wall_s": statistics.median(wall), "cpu_s": statistics.median(cpu)}


def with_plugins(folder: Path, repeats: int = 5) -> dict[str, Any]:
    """Start-up with the contrib package (when installed) and `programs/slow_plugin.py`, a
    plugin that sleeps 0.5 s at import, installed as a distribution in `folder`, and a plugin
    cache of its own: the first `opnav --help` (which writes the cache), then `opnav --help`,
    `opnav run --help` and `opnav components` (`startup`)."""
    import importlib.metadata as md

    site = folder / "slow-plugin"
    info = site / "opnav_bench_slow-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: opnav-bench-slow\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[opnav]\nbench-slow = opnav_bench_slow\n")
    (site / "opnav_bench_slow.py").write_text(program("slow_plugin.py"))
    path = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))
    env = {k: v for k, v in os.environ.items() if k not in ("OPNAV_LOAD_PLUGINS", "OPNAV_DISABLE_PLUGINS")}
    env |= {"PYTHONPATH": path, "OPNAV_CACHE_DIR": str(folder / "cache")}
    first = startup(env=env, repeats=1)
    return {
        "contrib": bool(md.entry_points(group="opnav", name="wallfollow")),
        "first_help": first,
        "help": startup(env=env, repeats=repeats),
        "run_help": startup("run", "--help", env=env, repeats=repeats),
        "components": startup("components", env=env, repeats=repeats),
    }


def paper_run(episodes: int, **env_extra: str) -> dict[str, Any]:
    """A paper run by the CLI in a fresh process with built-in plugins only: its wall time
    (interpreter start-up included), peak resident memory, and whether torch was imported."""
    out = tempfile.mkdtemp(prefix="opnav-bench-")
    report = Path(out) / "report.json"
    try:
        env = {**os.environ, "OPNAV_LOAD_PLUGINS": "", **env_extra}
        run = [sys.executable, "-c", program("paper_run.py"), str(episodes), out, str(report)]
        done = subprocess.run(
            [sys.executable, "-c", program("launcher.py"), *run],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        result = json.loads(done.stdout.strip().splitlines()[-1]) if done.stdout.strip() else {"code": done.returncode}
        if result["code"] != 0 or not report.exists():
            raise RuntimeError(f"the paper run failed (exit {result['code']}): {done.stderr[-500:]}")
        return {
            "wall_s": result["wall_s"],
            "peak_mb": result["peak_mb"],
            "torch_loaded": json.loads(report.read_text())["torch"],
        }
    finally:
        shutil.rmtree(out, ignore_errors=True)


def figures(
    sw: dict[str, Any], start: dict[str, float], run: dict[str, Any], plain: dict[str, Any], plugins: dict[str, Any]
) -> list[Figure]:
    """The sweep's speed-up, the start-up (with the plugins installed, and with the contrib
    and a slow plugin), and the paper run with and without numba."""
    also = "contrib + " if plugins["contrib"] else "contrib not installed; "
    return [
        Figure("sweep_speedup", f"`opnav sweep` --workers 2 / 1 ({sw['runs']} runs, wall)", sw["speedup"], "x"),
        Figure("sweep_one_worker_s", "  --workers 1 (wall, median)", statistics.median(sw["one_worker_s"]), "s"),
        Figure("sweep_two_workers_s", "  --workers 2 (wall, median)", statistics.median(sw["two_workers_s"]), "s"),
        Figure("startup_s", "`opnav --help` start-up (wall, median of 5)", start["wall_s"], "s"),
        Figure("startup_cpu_s", "  its CPU time (user + system)", start["cpu_s"], "s"),
        Figure("startup_plugins_s", f"`opnav --help`, {also}0.5 s plugin (wall)", plugins["help"]["wall_s"], "s"),
        Figure("startup_plugins_cpu_s", "  its CPU time (user + system)", plugins["help"]["cpu_s"], "s"),
        Figure(
            "startup_plugins_first_s",
            "  the first, which writes the plugin cache",
            plugins["first_help"]["wall_s"],
            "s",
        ),
        Figure("run_help_plugins_s", "  `opnav run --help` (wall)", plugins["run_help"]["wall_s"], "s"),
        Figure("components_plugins_s", "  `opnav components` (wall)", plugins["components"]["wall_s"], "s"),
        Figure("paper_run_s", "20-round paper run, CLI subprocess (wall)", run["wall_s"], "s"),
        Figure(
            "paper_run_peak_mb",
            "  its peak memory (ru_maxrss), torch not loaded",
            run["peak_mb"],
            "MB",
            ok=False if run["torch_loaded"] else None,  # a run that imports torch misses its target at any size
        ),
        Figure("paper_run_no_numba_s", "  the same with OPNAV_NO_NUMBA=1 (wall)", plain["wall_s"], "s"),
        Figure("paper_run_no_numba_peak_mb", "  its peak memory", plain["peak_mb"], "MB"),
    ]
