"""The runner: builds the components of a resolved config and runs the procedure of Sec. III-F.

One root seed is split with `numpy.random.SeedSequence` into one stream per slot (in the fixed
order of `opnav.core.kinds.KINDS`), so swapping one module leaves every other module's random
draws unchanged.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from opnav.core import interrupts, records
from opnav.core.config import ProcedureConfig, Resolved
from opnav.core.entries import Registry
from opnav.core.episode import Stepper
from opnav.core.errors import ConfigError, OpnavError, WorldError
from opnav.core.interfaces import (
    ActionSelector,
    SelectorContext,
    World,
)
from opnav.core.kinds import KINDS
from opnav.core.lifecycle import Components, Outcome, RunContext
from opnav.core.metrics import Clock, smoothness, summarize
from opnav.core.types import EpisodeStats

#: the stream after the slots' streams: the evaluation selector's.
EVAL_STREAM = len(KINDS)

#: the slots every robot of a run shares (`procedure.robots`): one policy, learned from all.
SHARED = ("tendency", "learner")


def slot_streams(seed: int) -> dict[str, np.random.Generator]:
    """One independent generator per slot, plus `"evaluation"`, from one root seed."""
    children = np.random.SeedSequence(seed).spawn(len(KINDS) + 1)
    names = [*KINDS, "evaluation"]
    return {name: np.random.default_rng(child) for name, child in zip(names, children, strict=True)}


def robot_streams(seed: int, robot: int) -> dict[str, np.random.Generator]:
    """`slot_streams` of robot `robot` of a run fed by many (`procedure.robots`): robot 0's
    are the run's own, so one robot is the paper's run; robot k > 0 takes the root seed's
    child number len(KINDS) + k, the first children no slot uses, split as a root seed is."""
    if robot == 0:
        return slot_streams(seed)
    root = np.random.SeedSequence(seed, spawn_key=(len(KINDS) + robot,))
    return {
        name: np.random.default_rng(child)
        for name, child in zip([*KINDS, "evaluation"], root.spawn(len(KINDS) + 1), strict=True)
    }


def build(resolved: Resolved, registry: Registry, robot: int = 0, shared: Components | None = None) -> Components:
    """Build every slot in data-flow order, each with its own random stream and the context
    its kind declares (`opnav.core.interfaces.BuildContext.of`).

    `robot` k > 0 is one more robot of the run (its streams `robot_streams`), whose learning
    core and tendency cell are `shared`'s: the one learner every robot feeds."""
    rngs = robot_streams(resolved.run.seed, robot)
    parts: dict[str, Any] = {}
    for kind in KINDS.values():
        if shared is not None and kind.name in SHARED:
            parts[kind.name] = getattr(shared, kind.name)
            continue
        entry, options = resolved.components[kind.name]
        parts[kind.name] = entry.spec.build(options, kind.context_class().of(rngs[kind.name], parts))
    training = parts["selector"]
    procedure = resolved.run.procedure
    evaluation = deployed_selector(
        procedure.deploy, training, registry, rngs["evaluation"], parts, procedure.deploy_options
    )
    return Components(**parts, evaluation_selector=evaluation)


def deployed_selector(
    deploy: str,
    training: ActionSelector,
    registry: Registry,
    rng: np.random.Generator,
    parts: dict[str, Any],
    options: dict[str, Any],
) -> ActionSelector:
    """The selector of the episode after training (`procedure.deploy`): a registered selector
    with `options` (`procedure.deploy_options`, validated by `resolve`), built from the run's
    `parts` (kind -> component), or ``final``, the training selector frozen as training ends."""
    if deploy == "final":
        return training.final(rng)
    spec = registry.get("selector", deploy).spec
    return spec.build(spec.config.model_validate(options), SelectorContext.of(rng, parts))


#: The poses (x, y, heading) of a round: a list, or the rows of an array in the lockstep runner.
Trajectory = TypeVar("Trajectory", list[tuple[float, float, float]], np.ndarray)


@dataclass
class Episode(Generic[Trajectory]):
    stats: EpisodeStats
    trajectory: Trajectory = field(repr=False)


def run_episode(
    comp: Components,
    index: int,
    *,
    learn: bool,
    selector: ActionSelector | None = None,
    stuck_window: int = 0,
    stuck_radius: float = 0.0,
) -> Episode[list[tuple[float, float, float]]]:
    """One round: from the start until the goal or the world's step budget (Steps 2-7, each
    a step of `opnav.core.episode.Stepper`).

    A collision keeps Q and goes on (Step 7); while learning, every transition updates the
    learning core and the tendency cell sees every state met. An episode without learning
    (an evaluation, or a controller such as APF) ends as `stuck` when the robot's last
    `stuck_window` positions all lie within `stuck_radius` of their centroid (checked every
    10 steps): trapped, looping or oscillating.
    """
    selector = selector or comp.selector
    stepper = Stepper(comp, learn=learn, selector=selector)
    learn = stepper.learn
    step = stepper.step
    t0 = time.perf_counter()
    trajectory: list[tuple[float, float, float]] = [stepper.begin()]  # a Pose is the tuple (x, y, heading)
    steps = collisions = 0
    path = ret = max_dq = 0.0
    reached = stuck = False
    watch_stuck = stuck_window > 0 and not learn
    for steps in range(1, comp.world.max_steps + 1):
        _, (pose, collided, at_goal, moved), value, dq = step()  # the action, the StepResult, V, |dQ|
        if learn and not 0.0 <= dq <= max_dq:  # most steps: this one comparison
            if not math.isfinite(dq):
                raise OpnavError(f"learned values became non-finite in round {index}, step {steps}: stopped")
            max_dq = max(max_dq, dq)
        collisions += collided
        path += moved
        ret += value
        trajectory.append(pose)
        if at_goal:
            reached = True
            break
        if (
            watch_stuck
            and steps >= stuck_window
            and steps % 10 == 0
            and confined(trajectory, stuck_window, stuck_radius)
        ):
            stuck = True
            break
    extras: dict[str, Any] = {"stuck": stuck}
    if learn:
        # values that are NaN while every |dQ| is finite passed as converged in round 1 (eq. 9 needs numbers)
        if not np.isfinite(stepper.learner.values(stepper.state, stepper.percept)).all():
            raise OpnavError(f"learned values became non-finite in round {index}: stopped")
        extras.update(stepper.end().stats)
        extras["max_dq"] = round(max_dq, 9)
    extras["smoothness"] = round(smoothness(trajectory), 6)
    extras.update(selector.report())
    stats = EpisodeStats(
        episode=index,
        phase="train" if learn else "eval",
        steps=steps,
        collisions=collisions,
        reached=reached,
        path_length=path,
        ret=ret,
        wall_s=time.perf_counter() - t0,
        extras=extras,
    )
    return Episode(stats, trajectory)


def deployed_episode(
    comp: Components, procedure: ProcedureConfig, index: int = 1
) -> Episode[list[tuple[float, float, float]]]:
    """One episode of the deployed policy (`comp.evaluation_selector`) without learning,
    ended as stuck by the procedure's watch: what follows training, and what `opnav eval`
    and the reproduction run on other worlds."""
    return run_episode(
        comp,
        index,
        learn=False,
        selector=comp.evaluation_selector,
        stuck_window=procedure.stuck_window,
        stuck_radius=procedure.stuck_radius,
    )


def confined(trajectory: list[tuple[float, float, float]], window: int, radius: float) -> bool:
    """Whether the last `window` positions all lie within `radius` of their centroid (the stuck watch)."""
    pts = np.asarray(trajectory[-window:])[:, :2]
    return float(np.max(np.hypot(*(pts - pts.mean(axis=0)).T))) < radius


def run_stem(resolved: Resolved, label: str | None = None) -> str:
    """`<stamp>-<label>`, the run directory's name before `-s<seed>`: `label` is the name of
    the configuration run (`oc-nav`, a config file's stem, as `opnav compare` names its
    runs), else the learner and the selector (`sigmoid-q-boltzmann`)."""
    c = resolved.components
    label = label or f"{c['learner'][0].spec.name}-{c['selector'][0].spec.name}"
    return f"{time.strftime('%Y%m%d-%H%M%S')}-{label}"


def default_run_name(resolved: Resolved, label: str | None = None) -> str:
    """`<stamp>-<label>-s<seed>` (`run_stem`)."""
    return f"{run_stem(resolved, label)}-s{resolved.run.seed}"


def optimal_length(world: World) -> float:
    """The world's optimal path length to the goal disc (metres), the reference of path /
    optimal and SPL. The goal counts as reached within `goal_radius`, so the optimum ends
    that far short of the goal point. An unreachable goal refuses the world before anything
    is trained."""
    length = world.optimal_length()
    if not math.isfinite(length):
        where = f" (world file {world.source})" if world.source else ""
        raise WorldError(
            f"world: the goal {world.goal} cannot be reached from the start by a robot of radius "
            f"{world.robot_radius} m: no collision-free path exists{where}"
        )
    return max(0.0, length - world.goal_radius)


def optimum_note(world: World) -> dict[str, str]:
    """`optimal_of`, the map the optimum is of, for a world whose obstacles move (the static
    map: docs/metrics.md); nothing for any other world."""
    n = world.moving_obstacles
    return {"optimal_of": f"the static map, without its {n} movers"} if n else {}


def clock_of(world: World) -> Clock:
    """The world's control period and its robot's top speed: the episode's time and BARN score."""
    return Clock(world.period, world.top_speed)


class Reporter:
    """Receives a run's progress: the run writer and the CLI's rich reporter. Not per step."""

    def start(self, resolved: Resolved, run_dir: Path | None) -> None: ...

    def episode(self, stats: EpisodeStats) -> None: ...

    def end(self, outcome: Outcome) -> None: ...


def train(
    resolved: Resolved,
    registry: Registry,
    reporters: tuple[Reporter, ...] = (),
    make_run_dir: Callable[[], Path] | None = None,
) -> Outcome:
    """Train for `procedure.episodes` rounds, then evaluate greedily (Sec. III-F, Sec. IV-B).

    A controller that does not learn (APF) skips training: it is evaluated once. The run
    directory, if any, is made only once the components are built and the world is known
    to be solvable. Every reporter sees each episode as it ends and the outcome at the end,
    also after Ctrl-C or a failure (the summary then says `complete: false`), before the
    exception propagates.
    """
    proc = resolved.run.procedure
    if proc.robots > 1:
        raise ConfigError(
            f"procedure.robots = {proc.robots}: many robots are trained by opnav.core.fleet.train_fleet "
            "(opnav run --robots), not by runner.train; set procedure.robots = 1 here"
        )
    comp = build(resolved, registry)
    optimal = optimal_length(comp.world)
    run_dir = make_run_dir() if make_run_dir else None
    rounds = proc.episodes if comp.learner.trainable else 0
    hook = registry.pm.hook
    context = RunContext(resolved, comp, run_dir)
    hook.opnav_run_start(run=context)
    started: list[list[Reporter]] = [[]]
    episodes: list[EpisodeStats] = []
    trajectories: dict[str, list[tuple[float, float, float]]] = {}
    watch: dict[str, Any] = {"stuck_window": proc.stuck_window, "stuck_radius": proc.stuck_radius}
    complete = False
    t0 = time.perf_counter()

    def finished(ep: Episode[list[tuple[float, float, float]]], key: str) -> None:
        with interrupts.held():  # written and counted together; a line a full disk refused is not counted
            for r in reporters:
                r.episode(ep.stats)
            episodes.append(ep.stats)
            trajectories[key] = ep.trajectory
        hook.opnav_episode_end(run=context, stats=ep.stats)

    raised = True
    try:
        start_reporters([context], [reporters], started)
        for i in range(1, rounds + 1):
            comp.world.begin_round(i, rounds)
            ep = run_episode(comp, i, learn=True, **watch)
            finished(ep, "first" if i == 1 else "last")
            if proc.stop_at_convergence and ep.stats.extras.get("max_dq", math.inf) < proc.epsilon:
                break
        if proc.evaluate or not rounds:
            comp.world.begin_deployment()  # the layout of `optimal`
            finished(deployed_episode(comp, proc, len(episodes) + 1), "eval")
        complete = True
        raised = False
    finally:
        wall = time.perf_counter() - t0
        receivers = [[r.end for r in started[0]]]
        (outcome,) = end_run([(context, episodes, trajectories)], hook, [optimal], wall, complete, receivers, raised)
    return outcome


def start_reporters(
    contexts: Sequence[RunContext], reporters: Sequence[Sequence[Reporter]], started: list[list[Reporter]]
) -> None:
    """Start each run's reporters, each noted in `started` once started: those, and only
    those, see the run's end (a writer whose start met a full disk has nothing to end).
    Ctrl-C or SIGTERM meanwhile comes once every one has started, so that each run
    directory made gets its summary (found: none, and its held-back space left behind)."""
    with interrupts.held():
        for context, own, begun in zip(contexts, reporters, started, strict=True):
            for r in own:
                r.start(context.resolved, context.run_dir)
                begun.append(r)


def end_run(
    runs: Sequence[tuple[RunContext, list[EpisodeStats], dict[str, list[tuple[float, float, float]]]]],
    hook: Any,
    optimal: Sequence[float],
    wall: float,
    complete: bool,
    receivers: Sequence[Sequence[Callable[[Outcome], None]]],
    raised: bool,
) -> list[Outcome]:
    """The end of a run of one seed or of many in lockstep, also after Ctrl-C or a failure
    (`complete` False): run by run, its summary (with its own `optimal` length) and
    `Outcome`, its `opnav_run_end` hook and its `receivers` (one list per run) given the
    outcome; then each world closed.

    Every run is ended even after one of them failed (the writer on a full disk, a plugin's
    hook) or Ctrl-C / SIGTERM came meanwhile: the runs not yet ended then say `complete:
    false` (as the runs after it would be missing one by one), and the interruption is
    raised once all are. Otherwise the first failure is raised unless another exception is
    already on its way (`raised`).
    """
    outcomes = []
    failures: list[Exception] = []
    stopped: list[KeyboardInterrupt] = []

    def attempt(call: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        try:
            call(*args, **kwargs)
        except Exception as exc:
            failures.append(exc)
        except KeyboardInterrupt as exc:
            stopped.append(exc)

    for (context, episodes, trajectories), best, receive in zip(runs, optimal, receivers, strict=True):
        comp, proc = context.components, context.resolved.run.procedure
        world = comp.world
        summary = summarize(
            episodes, world.max_steps, proc.epsilon, best, complete=complete, wall_s=wall, clock=clock_of(world)
        )
        if "evaluation" in summary:
            summary["evaluation"].update(optimum_note(world))
        checkpoint = comp.learner.state_dict() if comp.learner.trainable else None
        outcome = Outcome(context.resolved, episodes, trajectories, summary, checkpoint)
        outcomes.append(outcome)
        attempt(hook.opnav_run_end, run=context, outcome=outcome)
        for receiver in receive:
            if (stopped or failures) and outcome.complete:
                outcome.summary = {**outcome.summary, "complete": False}
            attempt(receiver, outcome)
    for context, _, _ in runs:
        context.components.world.close()
    if stopped:
        raise stopped[0]
    if failures and not raised:
        raise failures[0]
    return outcomes


SUMMARY_RESERVE = 16 * 1024
"""Bytes of disk a run holds back for its summary.json (a summary is about 2 KB)."""


class RunWriter(Reporter):
    """Writes a run directory, each file atomically, and a line of episodes.jsonl after every
    episode (appended and flushed: `records.append_line`)."""

    run_dir: Path
    """The run directory, from `start` on."""

    def __init__(self, registry: Registry) -> None:
        self.registry = registry

    def start(self, resolved: Resolved, run_dir: Path | None) -> None:
        assert run_dir is not None, "RunWriter needs a run directory"
        self.run_dir = run_dir
        records.write_atomic(self.run_dir / "config.toml", records.to_toml(resolved.to_dict()))
        records.write_json(self.run_dir / "versions.json", records.versions(self.registry.distributions))
        # episodes.jsonl grows in place: should it fill the disk, the summary still has room.
        self._reserve = records.reserve(self.run_dir / "summary.json", SUMMARY_RESERVE)

    def episode(self, stats: EpisodeStats) -> None:
        records.append_line(self.run_dir / "episodes.jsonl", episode_line(stats))

    def end(self, outcome: Outcome) -> None:
        """The end-of-run files (`write_outcome`); Ctrl-C or SIGTERM among them still leaves
        the summary, marked incomplete."""
        self._reserve.unlink(missing_ok=True)
        try:
            write_outcome(self.run_dir, outcome)
        except KeyboardInterrupt:
            outcome.summary = {**outcome.summary, "complete": False}
            records.write_json(self.run_dir / "summary.json", outcome.summary)
            raise


def episode_line(stats: EpisodeStats) -> str:
    """One round's line of episodes.jsonl, without its newline."""
    return json.dumps(stats.as_record(), sort_keys=True, allow_nan=False)


def episodes_jsonl(episodes: list[EpisodeStats]) -> str:
    return "".join(episode_line(e) + "\n" for e in episodes)


def write_outcome(run_dir: Path, outcome: Outcome) -> None:
    """The end-of-run files; `summary.json` last, so a complete summary means the rest is there.

    A file that cannot be written (a full disk) does not stop the summary: it is still
    written, with `complete: false` and the file named under `unwritten`, and then the
    first failure is raised (an `OSError` naming its file).
    """
    traj = {k: [[round(float(x), 6) for x in p] for p in v] for k, v in outcome.trajectories.items()}
    writes: list[tuple[str, Callable[[Path], None]]] = [("trajectory.json", lambda p: records.write_json(p, traj))]
    checkpoint = outcome.checkpoint
    if checkpoint is not None:
        writes.append(("checkpoint.npz", lambda p: records.save_checkpoint(p, checkpoint)))
    failures: list[tuple[str, OSError]] = []
    for name, write in writes:
        try:
            write(run_dir / name)
        except OSError as exc:
            failures.append((name, exc))
    summary = outcome.summary
    if failures:
        summary = {**summary, "complete": False, "unwritten": [name for name, _ in failures]}
        outcome.summary = summary
    records.write_json(run_dir / "summary.json", summary)
    if failures:
        raise failures[0][1]


@dataclass
class RunResult:
    run_dir: Path
    summary: dict[str, Any]
    episodes: list[EpisodeStats]


def execute(resolved: Resolved, registry: Registry, reporter: Reporter | None = None) -> RunResult:
    """Train, evaluate and write a fresh run directory under `run.out` (see `train`)."""
    writer = RunWriter(registry)
    reporters = (writer,) + ((reporter,) if reporter else ())
    name = resolved.run.name or default_run_name(resolved)
    # What an earlier `opnav run` killed with -9 mid-write left beside its files (its run
    # directory has no summary.json and is never written again): removed here.
    records.remove_dead_temporaries(resolved.run.out)
    outcome = train(resolved, registry, reporters, lambda: records.make_run_dir(resolved.run.out, name))
    return RunResult(writer.run_dir, outcome.summary, outcome.episodes)
