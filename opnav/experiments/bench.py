"""`python -m opnav.bench [--json FILE] [--quick]`: opnav's performance figures and their targets.

Every figure of issue 9 is measured in one run and printed with its target and PASS / MISS;
`--json FILE` writes them (atomically) for comparison across commits. Outside the test
suite: timings are noisy on a shared machine, so per-step costs are CPU time of this
process (`time.process_time`, one core), repeated and reported as medians, and every ratio
is taken between measurements interleaved in the same run.

- pipeline: the paper's full pipeline built through the registry (arena, sonar-16, table1,
  entropy, paper, sigmoid-q, boltzmann), `runner.run_episode` training rounds;
- modules: each module's per-step call alone, replayed on inputs recorded from that pipeline;
- reference: the least a step can do with public pymunk, its 16 ray casts
  (`Arena.cast_rays_pymunk`) and a plain numpy Q update;
- CartPole: a Gymnasium CartPole-v1 step, when gymnasium is installed;
- IR-SIM: 457-850 us per step, quoted, not measured;
- batched: `opnav.core.lockstep.train_lockstep` on 1, 4, 8, 64 and 256 seeds of the paper config,
  robot-steps per CPU s, against the same seeds one by one;
- sweep: N short paper runs one after the other, then on a 2-process pool (wall time);
- start-up: `opnav --help`, median of 5 subprocesses;
- paper run: a 20-round paper run by the CLI in a subprocess with OPNAV_LOAD_PLUGINS='',
  its wall time and peak resident memory (ru_maxrss), and whether torch was imported.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from opnav.core import config as cfg
from opnav.core import records
from opnav.core.registry import Registry, build_registry
from opnav.core.runner import Components, build, policy_of, run_episode, train
from opnav.core.types import Percept, Pose, StepResult, Transition

IRSIM_US = (457.0, 850.0)  # IR-SIM's step, quoted from its own benchmark, not measured here


@dataclass
class Figure:
    """One printed figure: its value, and its target when it has one (ok None: no target)."""

    key: str
    label: str
    value: float | None
    unit: str
    target: str = ""
    ok: bool | None = None

    def line(self) -> str:
        value = "n/a" if self.value is None else f"{self.value:,.3g}" if abs(self.value) < 100 else f"{self.value:,.0f}"
        verdict = {True: "PASS", False: "MISS", None: ""}[self.ok]
        return f"  {self.label:<46} {value:>10} {self.unit:<14} {self.target:<22} {verdict}"


def paper_config(registry: Registry, episodes: int, seed: int = 0, overrides: tuple[str, ...] = ()) -> cfg.Resolved:
    """The paper's configuration, all defaults (Sec. IV-A), with `episodes` rounds."""
    return cfg.resolve(cfg.compose(None, None, list(overrides), episodes=episodes, seed=seed), registry)


def cpu_us(fn: Callable[[], int]) -> float:
    """CPU microseconds per unit of `fn()`, which returns how many units it did."""
    t0 = time.process_time()
    n = fn()
    return (time.process_time() - t0) * 1e6 / max(n, 1)


# ---------------------------------------------------------------- pipeline, reference, CartPole


@dataclass
class Recorded:
    """Inputs met by the pipeline, replayed to time each module alone."""

    poses: list[Pose]
    percepts: list[Percept]
    states: list[int]
    actions: list[int]
    results: list[StepResult]
    transitions: list[Transition]


def record(comp: Components, steps: int) -> Recorded:
    """`steps` learning steps of the pipeline (as `run_episode` takes them), with their inputs."""
    world, sensor, editor, learner, selector = comp.world, comp.sensor, comp.state_editor, comp.learner, comp.selector
    rec = Recorded([], [], [], [], [], [])
    pose = world.reset()
    percept = sensor.sense(world)
    state = editor.encode(percept)
    for _ in range(steps):
        action = selector.select(learner.values(state, percept))
        result = world.step(action)
        after = sensor.sense(world)
        next_state = editor.encode(after)
        value = comp.evaluator.evaluate(percept, after, result)
        transition = Transition(state, percept, action, value, next_state, after, result.reached)
        learner.update(transition, selector)
        rec.poses.append(pose)
        rec.percepts.append(percept)
        rec.states.append(state)
        rec.actions.append(action)
        rec.results.append(result)
        rec.transitions.append(transition)
        pose, percept, state = result.pose, after, next_state
        if result.reached:
            pose = world.reset()
            percept = sensor.sense(world)
            state = editor.encode(percept)
    return rec


class _Posed:
    """The arena seen by a sensor at a recorded pose, so `sense` can be timed alone."""

    def __init__(self, world: Any) -> None:
        self.robot_radius, self.goal, self.cast_rays = world.robot_radius, world.goal, world.cast_rays
        self.pose = world.start


def module_costs(registry: Registry, steps: int, repeats: int) -> dict[str, float]:
    """CPU us per call of each module's per-step method, alone, on recorded inputs (medians)."""
    comp = build(paper_config(registry, 1), registry)
    rec = record(comp, steps)
    world, sensor, editor, learner, tendency = comp.world, comp.sensor, comp.state_editor, comp.learner, comp.tendency
    selector = build(paper_config(registry, 1, seed=1), registry).selector
    evaluate = comp.evaluator.evaluate
    posed = _Posed(world)
    n = len(rec.actions)
    rows = [learner.values(s, p) for s, p in zip(rec.states, rec.percepts)]

    def world_step() -> int:
        world.reset()
        for a, r in zip(rec.actions, rec.results):
            world.step(a)
            if r.reached:
                world.reset()
        return n

    def sense() -> int:
        for pose in rec.poses:
            posed.pose = pose
            sensor.sense(posed)
        return n

    def encode() -> int:
        for p in rec.percepts:
            editor.encode(p)
        return n

    def values() -> int:
        for s, p in zip(rec.states, rec.percepts):
            learner.values(s, p)
        return n

    def select() -> int:
        for row in rows:
            selector.select(row)
        return n

    def evaluation() -> int:
        for t, r in zip(rec.transitions, rec.results):
            evaluate(t.percept, t.next_percept, r)
        return n

    def update() -> int:
        for t in rec.transitions:
            learner.update(t, selector)
        return n

    def observe() -> int:
        tendency.begin_round()
        for s, p in zip(rec.states, rec.percepts):
            tendency.observe(s, p)
        return n

    def end_round() -> int:
        tendency.end_round(policy_of(learner, selector))
        return n  # per step of a round of n steps

    parts = {
        "world.step": world_step,
        "sensor.sense": sense,
        "state_editor.encode": encode,
        "learner.values": values,
        "selector.select": select,
        "evaluator.evaluate": evaluation,
        "learner.update": update,
        "tendency.observe": observe,
        "tendency.end_round (per step of a round)": end_round,
    }
    return {name: statistics.median(cpu_us(fn) for _ in range(repeats)) for name, fn in parts.items()}


def reference_step(world: Any, sensor: Any, rec: Recorded) -> Callable[[], int]:
    """The reference loop: 16 public pymunk ray casts and a plain Q update per step."""
    q = np.zeros((3125, world.n_actions))
    angles, reach = sensor.angles, sensor.max_range + world.robot_radius

    def loop() -> int:
        for pose, t in zip(rec.poses, rec.transitions):
            world.cast_rays_pymunk(pose.x, pose.y, pose.heading + angles, reach)
            s, a = t.state, t.action
            q[s, a] += 0.5 * (t.value + 0.14 * q[t.next_state].max() - q[s, a])
        return len(rec.poses)

    return loop


def cartpole_step(steps: int) -> Callable[[], int] | None:
    """Gymnasium CartPole-v1 steps (random actions, reset when an episode ends); None without gymnasium."""
    try:
        import gymnasium as gym
    except ImportError:
        return None
    env = gym.make("CartPole-v1")
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 2, steps).tolist()

    def loop() -> int:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        return steps

    return loop


def pipeline_and_references(registry: Registry, rounds: int, max_steps: int) -> dict[str, Any]:
    """Median CPU us per step of the pipeline, the reference loop and CartPole, interleaved."""
    resolved = paper_config(registry, rounds, overrides=(f"world.max_steps={max_steps}",))
    comp = build(resolved, registry)
    run_episode(comp, 0, learn=True)  # warm-up: loads the compiled caster
    rec = record(build(resolved, registry), max_steps)
    reference = reference_step(comp.world, comp.sensor, rec)
    cartpole = cartpole_step(max_steps)
    pipe, ref, cart = [], [], []
    steps = 0
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    for i in range(1, rounds + 1):
        t0 = time.process_time()
        n = run_episode(comp, i, learn=True).stats.steps
        pipe.append((time.process_time() - t0) * 1e6 / n)
        steps += n
        ref.append(cpu_us(reference))
        if cartpole is not None:
            cart.append(cpu_us(cartpole))
    return {
        "pipeline_us": statistics.median(pipe),
        "reference_us": statistics.median(ref),
        "cartpole_us": statistics.median(cart) if cart else None,
        "pipeline_steps": steps,
        "pipeline_wall_s": time.perf_counter() - wall0,
        "pipeline_cpu_s": time.process_time() - cpu0,
    }


# ---------------------------------------------------------------- batched, sweep


#: Robot counts of the lockstep figures.
LOCKSTEP_ROBOTS = (1, 4, 8, 64, 256)


def batched(registry: Registry, robots: tuple[int, ...], rounds: int, max_steps: int) -> dict[str, Any]:
    """Robot-steps per CPU second of `train_lockstep` at each robot count (seeds 0..n-1, build
    included), and of the first four seeds one by one (`train`), interleaved, medians of 3."""
    from opnav.core.lockstep import train_lockstep

    resolved = paper_config(registry, rounds, overrides=(f"world.max_steps={max_steps}",))
    train_lockstep(paper_config(registry, 1, overrides=("world.max_steps=5",)), registry, [0, 1])  # warm-up

    def lockstep(n: int) -> int:
        return sum(e.steps for o in train_lockstep(resolved, registry, list(range(n))) for e in o.episodes)

    def one_by_one() -> int:
        over = (f"world.max_steps={max_steps}",)
        runs = (train(paper_config(registry, rounds, seed, over), registry) for seed in range(4))
        return sum(e.steps for o in runs for e in o.episodes)

    per_s: dict[int, list[float]] = {n: [] for n in robots}
    alone: list[float] = []
    for _ in range(3):
        alone.append(1e6 / cpu_us(one_by_one))
        for n in robots:
            per_s[n].append(1e6 / cpu_us(lambda n=n: lockstep(n)))
    return {"one_by_one_per_cpu_s": statistics.median(alone), **{n: statistics.median(v) for n, v in per_s.items()}}


_WORKER_REGISTRY: Registry | None = None


def _sweep_job(seed: int, rounds: int, max_steps: int) -> int:
    """One short paper run (a sweep's unit of work); returns its steps."""
    global _WORKER_REGISTRY
    if _WORKER_REGISTRY is None:
        _WORKER_REGISTRY = build_registry(load_entry_points=False)
    resolved = paper_config(_WORKER_REGISTRY, rounds, seed, (f"world.max_steps={max_steps}",))
    return sum(e.steps for e in train(resolved, _WORKER_REGISTRY).episodes)


def _warm(seconds: float) -> int:
    _sweep_job(0, 1, 5)
    time.sleep(seconds)  # holds this worker, so the other one warms up too
    return os.getpid()


def sweep(jobs: int, rounds: int, max_steps: int, repeats: int) -> dict[str, Any]:
    """Wall time of `jobs` independent paper runs serially and on a warmed 2-process pool,
    alternated `repeats` times; the speed-up is the median of the repeats' ratios."""
    _sweep_job(0, 1, 5)
    serial, parallel = [], []
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_warm, [0.3, 0.3]))
        for _ in range(repeats):
            t0 = time.perf_counter()
            for seed in range(jobs):
                _sweep_job(seed, rounds, max_steps)
            serial.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            list(pool.map(_sweep_job, range(jobs), [rounds] * jobs, [max_steps] * jobs))
            parallel.append(time.perf_counter() - t0)
    ratios = [s / p for s, p in zip(serial, parallel)]
    return {"serial_s": serial, "parallel_s": parallel, "speedup": statistics.median(ratios)}


# ---------------------------------------------------------------- subprocesses


def _opnav_command() -> list[str]:
    script = Path(sys.executable).with_name("opnav")
    return [str(script)] if script.exists() else [sys.executable, "-m", "opnav"]


def startup(repeats: int = 5) -> float:
    """Median wall seconds of `opnav --help` in a fresh process."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([*_opnav_command(), "--help"], check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


_PAPER_RUN = """
import json, sys
from opnav.cli import main
sys.argv = ["opnav", "run", "--learner", "paper", "--selector", "boltzmann",
            "--episodes", "{episodes}", "--out", {out!r}, "-q"]
try:
    main()
except SystemExit as exc:
    if exc.code:
        raise
with open({report!r}, "w") as fh:
    json.dump({{"torch": "torch" in sys.modules}}, fh)
"""

# Linux counts the memory a process had when it was forked into its child's ru_maxrss, so the
# run is started by this small launcher, not by the benchmark's own (large) process; wait4
# gives that one child's peak.
_LAUNCHER = """
import json, os, subprocess, sys, time
t0 = time.perf_counter()
child = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL)
_, status, usage = os.wait4(child.pid, 0)
wall = time.perf_counter() - t0
scale = 1 if sys.platform == "darwin" else 1024  # ru_maxrss: bytes on macOS, kilobytes on Linux
peak_mb = usage.ru_maxrss * scale / 2**20
print(json.dumps({"code": os.waitstatus_to_exitcode(status), "wall_s": wall, "peak_mb": peak_mb}))
"""


def paper_run(episodes: int, **env_extra: str) -> dict[str, Any]:
    """A paper run by the CLI in a fresh process with built-in plugins only: its wall time
    (interpreter start-up included), peak resident memory, and whether torch was imported."""
    out = tempfile.mkdtemp(prefix="opnav-bench-")
    report = Path(out) / "report.json"
    try:
        env = {**os.environ, "OPNAV_LOAD_PLUGINS": "", **env_extra}
        script = _PAPER_RUN.format(episodes=episodes, out=out, report=str(report))
        done = subprocess.run(
            [sys.executable, "-c", _LAUNCHER, sys.executable, "-c", script],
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


# ---------------------------------------------------------------- report


def measure(quick: bool) -> tuple[list[Figure], dict[str, Any]]:
    registry = build_registry(load_entry_points=False)
    rounds, max_steps = (3, 400) if quick else (7, 1000)
    raw: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "load_avg": os.getloadavg()},
        "versions": records.versions(registry.distributions),  # the commit, to compare across commits
        "quick": quick,
    }
    raw["pipeline"] = pipe = pipeline_and_references(registry, rounds, max_steps)
    raw["modules_us"] = modules = module_costs(registry, max_steps, 3 if quick else 5)
    raw["batched"] = batch = batched(registry, LOCKSTEP_ROBOTS, 1 if quick else 2, 300 if quick else 1000)
    raw["sweep"] = sw = sweep(4, 2 if quick else 3, max_steps, 1 if quick else 3)
    raw["startup_s"] = start = startup()
    raw["paper_run"] = run = paper_run(20)
    raw["paper_run_no_numba"] = plain = paper_run(20, OPNAV_NO_NUMBA="1")
    raw["machine"]["load_avg_end"] = os.getloadavg()

    us, ref, cart = pipe["pipeline_us"], pipe["reference_us"], pipe["cartpole_us"]
    figures = [
        Figure("pipeline_us", "full paper pipeline, per step", us, "us (CPU)", "<= 25 us", us <= 25),
        Figure(
            "pipeline_steps_per_s", "full paper pipeline", 1e6 / us, "steps/s", ">= 40,000 /core", 1e6 / us >= 40_000
        ),
        Figure("reference_us", "reference: 16 pymunk casts + Q update", ref, "us (CPU)"),
        Figure("pipeline_over_reference", "pipeline / reference", us / ref, "x"),
        Figure("cartpole_us", "Gymnasium CartPole-v1 step", cart, "us (CPU)"),
        Figure(
            "pipeline_over_cartpole",
            "pipeline / CartPole",
            None if cart is None else us / cart,
            "x",
            "<= 3x",
            None if cart is None else us / cart <= 3,
        ),
        Figure(
            "irsim_over_pipeline",
            f"IR-SIM step ({IRSIM_US[0]:.0f}-{IRSIM_US[1]:.0f} us, quoted) / pipeline",
            IRSIM_US[0] / us,
            "x",
            ">= 20x",
            IRSIM_US[0] / us >= 20,
        ),
    ]
    total = sum(modules.values())
    figures += [Figure(f"module:{k}", f"  {k}", v, "us (CPU)") for k, v in modules.items()]
    # What the modules cost more when interleaved (caches, branch predictors), and the runner's bookkeeping.
    figures.append(Figure("module:rest", "  rest: pipeline - the modules alone", us - total, "us (CPU)"))
    alone = batch["one_by_one_per_cpu_s"]
    figures.append(Figure("one_by_one_per_s", "seeds one by one, robot-steps per CPU s", alone, "robot-steps/s"))
    for n in LOCKSTEP_ROBOTS:
        target = {64: (">= 200,000 /core", batch[n] >= 200_000), 4: (">= 1x one-by-one", batch[n] >= alone)}
        figures.append(
            Figure(f"batched_per_s:{n}", f"lockstep, {n} seeds", batch[n], "robot-steps/s", *target.get(n, ()))
        )
        figures.append(Figure(f"batched_over_one_by_one:{n}", "  / one-by-one", batch[n] / alone, "x"))
    figures += [
        Figure("sweep_speedup", "2-worker sweep speed-up (wall)", sw["speedup"], "x", ">= 1.8x", sw["speedup"] >= 1.8),
        Figure("startup_s", "`opnav --help` start-up (wall, median of 5)", start, "s", "<= 0.3 s", start <= 0.3),
        Figure(
            "paper_run_s", "20-round paper run, CLI subprocess (wall)", run["wall_s"], "s", "< 2 s", run["wall_s"] < 2
        ),
        Figure(
            "paper_run_peak_mb",
            "  its peak memory (ru_maxrss), torch not loaded",
            run["peak_mb"],
            "MB",
            "<= 150 MB",
            run["peak_mb"] <= 150 and not run["torch_loaded"],
        ),
        Figure("paper_run_no_numba_s", "  the same with OPNAV_NO_NUMBA=1 (wall)", plain["wall_s"], "s"),
        Figure("paper_run_no_numba_peak_mb", "  its peak memory", plain["peak_mb"], "MB"),
    ]
    return figures, raw


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m opnav.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument("--quick", action="store_true", help="shorter measurements (noisier)")
    args = parser.parse_args(argv)
    figures, raw = measure(args.quick)
    m = raw["machine"]
    print(
        f"opnav benchmark ({'quick' if args.quick else 'full'}): {m['cpus']} CPUs, load average "
        f"{m['load_avg'][0]:.2f} -> {m['load_avg_end'][0]:.2f}"
    )
    for f in figures:
        print(f.line())
    missed = [f.key for f in figures if f.ok is False]
    print(
        f"{sum(f.ok is True for f in figures)} targets met, {len(missed)} missed"
        + (f": {', '.join(missed)}" if missed else "")
    )
    if args.json:
        records.write_json(args.json, {"figures": [asdict(f) for f in figures], "raw": _finite(raw)})
    return 0


def _finite(obj: Any) -> Any:
    """JSON-safe: tuples as lists, non-finite floats as None."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


if __name__ == "__main__":
    sys.exit(main())
