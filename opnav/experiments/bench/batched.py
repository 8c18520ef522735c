"""Lockstep seeds (`opnav.core.lockstep.train_lockstep`) against the same seeds one by one,
and one learning core fed by many robots (`opnav.core.fleet.train_fleet`)."""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable, Sequence
from typing import Any

from opnav.core.entries import Registry
from opnav.core.lifecycle import Outcome
from opnav.core.runner import build, train
from opnav.experiments.bench.figures import Figure, labelled, ratio
from opnav.experiments.bench.shared import paper_config

#: Robot counts of the lockstep figures.
LOCKSTEP_ROBOTS = (1, 4, 8, 64, 256)

#: Robots of the one-learner figures (issue 24's throughput targets).
FLEET_ROBOTS = 64

#: The learning cores of the one-learner figures: the configuration each is measured in
#: (None: the paper's) and the steps of its rounds (neural-q's gradient steps make its
#: rounds about a hundred times dearer, so shorter rounds keep its timing to seconds).
FLEET_CORES: dict[str, tuple[str | None, int]] = {"sigmoid-q": (None, 1000), "neural-q": ("neural-q", 100)}
#: The cores that need torch.
TORCH_CORES = ("neural-q", "actor-critic")
#: examples/generalize.toml's world: a fresh random layout, start and goal every round, its
#: density rising from 0 to 0.15 (tests/plugins/test_generated.py holds them equal).
GENERALIZE_WORLD = (
    "world=generated",
    "world.scenario='random'",
    "world.size=[14.0, 10.0]",
    "world.density=0.15",
    "world.curriculum_from=0.0",
    "world.redraw='round'",
    "world.min_start_goal=6.0",
)
#: examples/generalize-ac-grids.toml's world and evaluator: every round each robot on a fresh
#: 32 x 32 m layout of cells, a maze or rooms, rewarded for progress towards the goal (held
#: equal to the example by tests/plugins/test_generated.py).
GRID_WORLD = (
    "world=generated",
    "world.scenario='cells'",
    "world.mix=['cells', 'maze', 'rooms']",
    "world.size=[32.0, 32.0]",
    "world.density=0.1",
    "world.cell=1.0",
    "world.corridor=2.0",
    "world.wall=1.0",
    "world.rooms=[6, 6]",
    "world.door=1.0",
    "world.redraw='round'",
    "world.min_start_goal=6.0",
    "world.max_steps=1500",
    "evaluator=progress",
)
#: The cores of the one-learner figures on the grid worlds: configuration and round length
#: (neural-q's gradient steps: shorter rounds, as `FLEET_CORES`).
GRID_CORES: dict[str, tuple[str | None, int]] = {
    "sigmoid-q": ("oc-nav", 1500),
    "neural-q": ("neural-q", 100),
    "actor-critic": ("actor-critic", 1500),
}
#: Seeds of the generated world's lockstep figure.
GENERATED_ROBOTS = 64

#: The CPU clock's resolution: a difference of two timings not above it is not measured.
RESOLUTION_S = time.get_clock_info("process_time").resolution
NOT_MEASURED = "not measured"


def extra_rounds_rate(
    short_cpu_s: Sequence[float], short_steps: int, long_cpu_s: Sequence[float], long_steps: int
) -> tuple[float | None, float | None]:
    """(robot-steps per CPU s of the long run's extra rounds, CPU s of the rest of the short
    run), from the fastest of each run's repeated timings; (None, None), not measured, when
    the long run's fastest is not above the short run's by more than the clock's resolution
    (a larger run that took no more CPU time says nothing of the rate)."""
    short_s, extra_s = min(short_cpu_s), min(long_cpu_s) - min(short_cpu_s)
    if extra_s <= RESOLUTION_S:
        return None, None
    per_s = (long_steps - short_steps) / extra_s
    return per_s, short_s - short_steps / per_s


def batched(
    registry: Registry, robots: tuple[int, ...], rounds: int, max_steps: int, repeats: int = 3
) -> dict[str, Any]:
    """Robot-steps per CPU second of training rounds, in lockstep (`train_lockstep`, seeds
    0..n-1) at each robot count and one by one (`train`, seeds 0-3), every run timed
    `repeats` times, interleaved.

    Each figure is the difference of two runs of the same seeds, of 1 + `rounds` rounds and
    of 1 round (no deployed episode): the extra rounds' steps over their extra CPU time, the
    fastest timings of each run (`extra_rounds_rate`), so building the seeds' components
    (reported apart, CPU ms per seed) does not count. None where it was not measured.
    """
    from opnav.core.lockstep import train_lockstep

    train_lockstep(paper_config(registry, 1, overrides=("world.max_steps=5",)), registry, [0, 1])  # warm-up
    over = (f"world.max_steps={max_steps}", "procedure.evaluate=false", "procedure.stop_at_convergence=false")
    configs = {(r, seed): paper_config(registry, r, seed, over) for r in (1, 1 + rounds) for seed in range(4)}

    def one_by_one(r: int) -> list[Outcome]:
        return [train(configs[r, seed], registry) for seed in range(4)]

    def lockstep(n: int) -> Callable[[int], list[Outcome]]:
        return lambda r: train_lockstep(configs[r, 0], registry, list(range(n)))

    runs: dict[str | int, Callable[[int], list[Outcome]]] = {"one_by_one": one_by_one}
    runs.update((n, lockstep(n)) for n in robots)
    cpu_s: dict[tuple[str | int, int], list[float]] = {(k, r): [] for k in runs for r in (1, 1 + rounds)}
    steps: dict[tuple[str | int, int], int] = {}
    for _ in range(repeats):
        for k, r in cpu_s:
            t0 = time.process_time()
            outcomes = runs[k](r)
            cpu_s[k, r].append(time.process_time() - t0)
            steps[k, r] = sum(e.steps for o in outcomes for e in o.episodes)
    rates = {k: extra_rounds_rate(cpu_s[k, 1], steps[k, 1], cpu_s[k, 1 + rounds], steps[k, 1 + rounds]) for k in runs}
    return {
        "one_by_one_per_cpu_s": rates["one_by_one"][0],
        "build_ms_per_seed": {n: None if rates[n][1] is None else rates[n][1] * 1e3 / n for n in robots},
        **{n: rates[n][0] for n in robots},
    }


def fleet(
    registry: Registry,
    robots: int,
    rounds: int,
    max_steps: int | None = None,
    repeats: int = 3,
    cores: dict[str, tuple[str | None, int]] = FLEET_CORES,
    world: Sequence[str] = (),
) -> dict[str, float | None]:
    """Environment steps per CPU second of one learning core fed by `robots` robots
    (`opnav.core.fleet.train_fleet`, seed 0, the paper world or the overrides `world`), for
    each core of `cores` whose packages are installed (None otherwise): as `batched`, the
    extra rounds of a run of 1 + `rounds` rounds over a run of 1 round, the fastest of
    `repeats` timings each. `max_steps` replaces the cores' round lengths (a quick benchmark)."""
    from opnav.core import config as cfg
    from opnav.core.fleet import train_fleet

    out: dict[str, float | None] = {}
    for core, (named, steps) in cores.items():
        if core in TORCH_CORES and importlib.util.find_spec("torch") is None:
            out[core] = None
            continue
        over = [*world, f"procedure.robots={robots}", f"world.max_steps={max_steps or steps}"]
        over.append("procedure.evaluate=false")
        over.append("procedure.stop_at_convergence=false")
        data = cfg.load_config(named) if named else None
        configs = {r: cfg.resolve(cfg.compose(data, None, over, episodes=r, seed=0), registry) for r in (1, 1 + rounds)}
        train_fleet(configs[1], registry, say=_silent)  # warm-up: the compiled loops, torch
        cpu_s: dict[int, list[float]] = {1: [], 1 + rounds: []}
        done: dict[int, int] = {}
        for _ in range(repeats):
            for r in cpu_s:
                t0 = time.process_time()
                outcome = train_fleet(configs[r], registry, say=_silent)
                cpu_s[r].append(time.process_time() - t0)
                done[r] = sum(e.steps for e in outcome.episodes)
        out[core] = extra_rounds_rate(cpu_s[1], done[1], cpu_s[1 + rounds], done[1 + rounds])[0]
    return out


def _silent(line: str) -> None:
    """How the robots run (in lockstep or one at a time) is the fleet's line, not a figure."""


def fleet_figures(
    rates: dict[str, float | None], robots: int = FLEET_ROBOTS, key: str = "fleet_per_s", where: str = "paper world"
) -> list[Figure]:
    """Environment steps per CPU s of one learner fed by `robots` robots, per core."""
    return [
        labelled(
            f"{key}:{core}",
            f"one {core} fed by {robots} robots, {where}",
            rate,
            "env steps/s",
            "torch not installed" if core in TORCH_CORES and rate is None else NOT_MEASURED,
        )
        for core, rate in rates.items()
    ]


def figures(batch: dict[str, Any], robots: tuple[int, ...] = LOCKSTEP_ROBOTS) -> list[Figure]:
    """Robot-steps per CPU s one by one and at each robot count, and building a seed; a
    figure not measured says so and has no verdict."""
    alone, build_ms = batch["one_by_one_per_cpu_s"], batch["build_ms_per_seed"][max(robots)]
    out = [
        labelled(
            "one_by_one_per_s",
            "training rounds one by one, robot-steps per CPU s",
            alone,
            "robot-steps/s",
            NOT_MEASURED,
        ),
        labelled("lockstep_build_ms", "  lockstep: building a seed, apart", build_ms, "ms (CPU)", NOT_MEASURED),
    ]
    for n in robots:
        out.append(labelled(f"batched_per_s:{n}", f"lockstep, {n} seeds", batch[n], "robot-steps/s", NOT_MEASURED))
        out.append(ratio(f"batched_over_one_by_one:{n}", "  / one-by-one", batch[n], alone))
    return out


def generated(
    registry: Registry, rounds: int, max_steps: int, n: int = GENERATED_ROBOTS, repeats: int = 3
) -> dict[str, float | None]:
    """Robot-steps per CPU second of training rounds, `n` seeds in lockstep on
    examples/generalize.toml's world (`GENERALIZE_WORLD`; the rest the paper's
    configuration), measured as `batched` measures its lockstep figures: the extra rounds of
    a run of 2 + `rounds` rounds over a run of 2 (both curricula then start empty and end at
    the full density: the extra rounds are drawn at about the curriculum's mean), so drawing
    each round's layouts counts, and building the seeds (their held-out layouts and optimal
    paths) is reported apart; and the CPU ms of drawing one round's layout (`begin_round`
    of up to 8 seeds' worlds over the long run's rounds)."""
    from opnav.core.lockstep import train_lockstep

    over = (*GENERALIZE_WORLD, f"world.max_steps={max_steps}", "procedure.evaluate=false")
    configs = {r: paper_config(registry, r, 0, (*over, "procedure.stop_at_convergence=false")) for r in (2, 2 + rounds)}
    cpu_s: dict[int, list[float]] = {r: [] for r in configs}
    steps: dict[int, int] = {}
    for _ in range(repeats):
        for r, config in configs.items():
            t0 = time.process_time()
            outcomes = train_lockstep(config, registry, list(range(n)))
            cpu_s[r].append(time.process_time() - t0)
            steps[r] = sum(e.steps for o in outcomes for e in o.episodes)
    per_s, build_s = extra_rounds_rate(cpu_s[2], steps[2], cpu_s[2 + rounds], steps[2 + rounds])
    worlds = [build(paper_config(registry, 2 + rounds, seed, over), registry).world for seed in range(min(n, 8))]
    t0 = time.process_time()
    for world in worlds:
        for i in range(1, 3 + rounds):
            world.begin_round(i, 2 + rounds)
    draw_ms = (time.process_time() - t0) * 1e3 / (len(worlds) * (2 + rounds))
    for world in worlds:
        world.close()
    return {
        "per_s": per_s,
        "build_ms_per_seed": None if build_s is None else build_s * 1e3 / n,
        "draw_ms_per_round": draw_ms,
    }


def generated_figures(gen: dict[str, float | None], batch: dict[str, Any]) -> list[Figure]:
    """The generated world's lockstep figure, its seeds' building and a round's layout
    apart, and its ratio to the paper world's at the same robot count (`batch`, from `batched`)."""
    n = GENERATED_ROBOTS
    per_s = gen["per_s"]
    return [
        labelled(f"generated_per_s:{n}", f"lockstep, {n} seeds, generated world", per_s, "robot-steps/s", NOT_MEASURED),
        labelled("generated_build_ms", "  building a seed, apart", gen["build_ms_per_seed"], "ms (CPU)", NOT_MEASURED),
        labelled("generated_draw_ms", "  drawing a round's layout", gen["draw_ms_per_round"], "ms (CPU)", NOT_MEASURED),
        ratio(f"generated_over_paper:{n}", "  / paper world", per_s, batch.get(n)),
    ]
