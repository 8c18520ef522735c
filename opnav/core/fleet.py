"""Many robots, one learner: `procedure.robots = N` (`opnav run --robots N`).

One run, N robots, each with its own world, sensor, state editor, evaluator and selector,
built from its own streams (`runner.robot_streams`: robot 0's are the run's, so one robot
is the paper's run, bit for bit), all feeding the one learning core and the one tendency
cell (`runner.SHARED`). A round is every robot's episode of it, stepped together: at each
step every robot still in the round draws its action from the values as they stand, moves
and is evaluated; then the learning core learns from the step's transitions one by one,
robot 0 first (eq. 7-8 per transition). The tendency cell's round (eq. 1) is the round of
every robot: it notes, step by step, each robot's state before its move, robot by robot,
then the last state of each robot whose episode ended at that step, and ends once the last
robot has.

Two paths give the same numbers: in lockstep, where every component has a batched form
(`lockstep.forms_of`; a learning core fed by many robots is the batched form of one core
repeated, `members[k] is members[0]`), and one robot at a time through the scalar `Stepper`
in the same order otherwise. Each robot keeps its own annealing clock (its selector's `t`,
eq. 9): docs/paper-mapping.md, "Many robots, one learner".

The round's record (one line of episodes.jsonl) counts over all robots: steps, collisions,
path length and return are sums, `reached` says every robot reached the goal, `max_dq` is
the largest |dQ| of any robot and `smoothness` the robots' total; with more than one robot
it adds `robots`, `robots_reached` and each robot's `robot_steps` and `robot_reached`
(docs/metrics.md). The selector's report is robot 0's. After training robot 0 deploys the
learned policy, as a run of one robot does; the checkpoint is the one learning core.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from opnav.core import interrupts, records
from opnav.core.config import ProcedureConfig, Resolved
from opnav.core.entries import Registry
from opnav.core.episode import Stepper, end_round
from opnav.core.errors import ConfigError, OpnavError
from opnav.core.interfaces import LearningCore
from opnav.core.lifecycle import Components, Outcome, RunContext
from opnav.core.lockstep import MIN_ROBOTS, Forms, Mode, Rounds, execute_seeds, forms_of, with_seed
from opnav.core.metrics import turning
from opnav.core.runner import (
    Episode,
    Reporter,
    RunResult,
    RunWriter,
    build,
    default_run_name,
    deployed_episode,
    end_run,
    execute,
    optimal_length,
    start_reporters,
)
from opnav.core.types import EpisodeStats


def build_fleet(resolved: Resolved, registry: Registry) -> list[Components]:
    """The components of every robot of `resolved` (`procedure.robots`), robot 0's learning
    core and tendency cell shared by all; a learner that cannot be shared is a ConfigError."""
    first = build(resolved, registry)
    comps = [first]
    try:
        problem = sharing_problem(first.learner, resolved)
        if problem:
            raise ConfigError(problem)
        comps.extend(build(resolved, registry, k, first) for k in range(1, resolved.run.procedure.robots))
    except BaseException:
        for comp in comps:
            comp.world.close()
        raise
    return comps


def sharing_problem(learner: LearningCore, resolved: Resolved) -> str | None:
    """Why robots cannot feed `learner` (one line), or None."""
    name = resolved.components["learner"][0].spec.name
    n = resolved.run.procedure.robots
    if not learner.trainable:
        return (
            f"procedure.robots = {n}: learner '{name}' does not learn, so robots have nothing to feed; set robots = 1"
        )
    if n > 1 and type(learner).begin_episode is not LearningCore.begin_episode and not learner.robot_memory:
        return (
            f"procedure.robots = {n}: learner '{name}' keeps memory of its robot's episode (begin_episode), "
            "which robots cannot share; set robots = 1"
        )
    return None


def observed(met: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The states of a fleet's round in the order its tendency cell notes them (module doc):
    `met[j, k]` robot k's state after j steps, `steps[k]` its episode's steps."""
    robots = np.arange(len(steps))
    out = []
    for j in range(1, int(steps.max()) + 1):
        out.append(met[j - 1, robots[steps >= j]])
        out.append(met[j, robots[steps == j]])
    return np.concatenate(out)


class _OneByOne:
    """A fleet's round one robot at a time, through each robot's scalar `Stepper`."""

    def __init__(self, comps: list[Components]) -> None:
        self.comps = comps
        self.steppers = [Stepper(c, learn=True, selector=c.selector, rounds=False) for c in comps]

    def deployed(self, proc: ProcedureConfig, index: int) -> Episode:
        """Robot 0's deployed episode (`runner.deployed_episode`)."""
        return deployed_episode(self.comps[0], proc, index)

    def round(self, index: int) -> tuple[list[dict[str, Any]], dict[str, Any], list]:
        """(each robot's figures, the tendency cell's round statistics, robot 0's trajectory)."""
        steppers, lead = self.steppers, self.comps[0]
        lead.tendency.begin_round()
        trajectory = [steppers[0].begin()]
        headings = [[trajectory[0][2]], *([s.begin()[2]] for s in steppers[1:])]
        figures = [dict(steps=0, collisions=0, reached=False, path=0.0, ret=0.0, max_dq=0.0) for _ in steppers]
        active = list(range(len(steppers)))
        step = 0
        while active:
            step += 1
            acted = [(k, steppers[k].act()) for k in active]
            ended = []
            for k, (_, result, value, t) in acted:
                assert t is not None  # every robot learns
                dq, f = steppers[k].update(t), figures[k]
                if not 0.0 <= dq <= f["max_dq"]:
                    if not math.isfinite(dq):
                        raise OpnavError(f"learned values became non-finite in round {index}, step {step}: stopped")
                    f["max_dq"] = max(f["max_dq"], dq)
                f["collisions"] += result.collided
                f["path"] += result.moved
                f["ret"] += value
                headings[k].append(result.pose[2])
                if k == 0:
                    trajectory.append(result.pose)
                if result.reached or step == self.comps[k].world.max_steps:
                    f["steps"], f["reached"] = step, result.reached
                    ended.append(k)
            for k in ended:
                steppers[k].close()
            active = [k for k in active if k not in ended]
        # as run_episode: values that are NaN while every |dQ| is finite end the run
        if not np.isfinite(lead.learner.values(steppers[0].state, steppers[0].percept)).all():
            raise OpnavError(f"learned values became non-finite in round {index}: stopped")
        report = end_round(lead.tendency, lead.learner, lead.selector)
        for f, h in zip(figures, headings, strict=True):
            f["max_dq"] = round(f["max_dq"], 9)
            f["smoothness"] = round(turning(h), 6)
        return figures, report.stats, trajectory


class _Lockstep:
    """A fleet's round in lockstep, through the robots' batched forms (`lockstep.Rounds`)."""

    def __init__(self, comps: list[Components], forms: Forms, seed: int) -> None:
        self.comps, self.forms = comps, forms
        self.rounds = Rounds(comps, forms, [seed] * len(comps))

    def round(self, index: int) -> tuple[list[dict[str, Any]], dict[str, Any], list]:
        robots = np.arange(len(self.comps))
        rounds = self.rounds
        eps = rounds.episode(robots, np.full(len(robots), index), True, self.forms.selector, own_rounds=False)
        report = rounds.stepper.end(0, observed(rounds.met, rounds.steps))
        figures = [
            dict(
                steps=e.stats.steps,
                collisions=e.stats.collisions,
                reached=e.stats.reached,
                path=e.stats.path_length,
                ret=e.stats.ret,
                max_dq=e.stats.extras["max_dq"],
                smoothness=e.stats.extras["smoothness"],
            )
            for e in eps
        ]
        return figures, report.stats, [tuple(p) for p in np.asarray(eps[0].trajectory).tolist()]

    def deployed(self, proc: ProcedureConfig, index: int) -> Episode:
        """Robot 0's deployed episode, through the batched forms as the training (as
        `lockstep.train_lockstep` deploys), or alone where its selector has none."""
        if self.forms.evaluation_selector is None:
            return deployed_episode(self.comps[0], proc, index)
        robot, selector = np.zeros(1, dtype=np.int64), self.forms.evaluation_selector
        (ep,) = self.rounds.episode(robot, np.full(1, index), False, selector, proc.stuck_window, proc.stuck_radius)
        return Episode(ep.stats, [tuple(p) for p in np.asarray(ep.trajectory).tolist()])


def round_record(
    index: int, figures: Sequence[dict[str, Any]], tendency: dict[str, Any], wall_s: float, **extras: Any
) -> EpisodeStats:
    """A fleet's round as one record (module doc): sums over the robots, and per robot."""
    first, rest = figures[0], figures[1:]
    path, ret, smooth = first["path"], first["ret"], first["smoothness"]
    for f in rest:  # added left to right from robot 0's, so one robot's figures are its own
        path += f["path"]
        ret += f["ret"]
        smooth += f["smoothness"]
    out = {"stuck": False, **tendency, "max_dq": max(f["max_dq"] for f in figures), "smoothness": round(smooth, 6)}
    if rest:
        out.update(
            robots=len(figures),
            robots_reached=sum(bool(f["reached"]) for f in figures),
            robot_steps=[int(f["steps"]) for f in figures],
            robot_reached=[bool(f["reached"]) for f in figures],
        )
    return EpisodeStats(
        episode=index,
        phase="train",
        steps=sum(int(f["steps"]) for f in figures),
        collisions=sum(int(f["collisions"]) for f in figures),
        reached=all(f["reached"] for f in figures),
        path_length=path,
        ret=ret,
        wall_s=wall_s,
        extras={**out, **extras},
    )


def fleet_mode(comps: list[Components], resolved: Resolved, mode: Mode) -> Forms | str:
    """The fleet's batched forms, or why it runs one robot at a time (one line): `auto` runs
    in lockstep from `lockstep.MIN_ROBOTS` robots on, as seeds; `lockstep` insists (a
    ConfigError when a component has no batched form). Both give the same numbers. A core
    that keeps each robot's memory in its batched form (`LearningCore.robot_memory`) always
    runs its robots in lockstep, where only that form tells them apart."""
    remembers = len(comps) > 1 and comps[0].learner.robot_memory
    if mode == "one-by-one" and not remembers:
        return "asked for"
    forms = forms_of(comps, resolved)
    if remembers and (mode == "one-by-one" or isinstance(forms, str)):
        why = "one by one was asked for" if mode == "one-by-one" else forms
        raise ConfigError(
            f"procedure.robots = {len(comps)}: learner '{resolved.components['learner'][0].spec.name}' keeps "
            f"each robot's memory in its batched form, so its robots run in lockstep, but {why}"
        )
    if mode == "lockstep" and isinstance(forms, str):
        raise ConfigError(f"--batch lockstep: {forms}; run the robots one by one")
    if mode == "auto" and not isinstance(forms, str) and len(comps) < MIN_ROBOTS and not remembers:
        return f"{len(comps)} robot(s), fewer than the {MIN_ROBOTS} from which lockstep pays"
    return forms


def train_fleet(
    resolved: Resolved,
    registry: Registry,
    reporters: tuple[Reporter, ...] = (),
    make_run_dir: Callable[[], Path] | None = None,
    mode: Mode = "auto",
    say: Callable[[str], None] = print,
) -> Outcome:
    """`runner.train` for a run of `procedure.robots` robots feeding one learner (module doc):
    the rounds, then robot 0's deployed episode; the same lifecycle hooks, reporters and
    failure handling as `train`."""
    proc = resolved.run.procedure
    comps = build_fleet(resolved, registry)
    try:
        optimal = optimal_length(comps[0].world)
        forms = fleet_mode(comps, resolved, mode)
        run_dir = make_run_dir() if make_run_dir else None
    except BaseException:
        for comp in comps:
            comp.world.close()
        raise
    if isinstance(forms, str):
        say(f"{len(comps)} robots one at a time: {forms}")
        rounds: _OneByOne | _Lockstep = _OneByOne(comps)
    else:
        say(f"{len(comps)} robots in lockstep: every component has a batched form")
        rounds = _Lockstep(comps, forms, resolved.run.seed)
    hook = registry.pm.hook
    context = RunContext(resolved, comps[0], run_dir)
    hook.opnav_run_start(run=context)
    started: list[list[Reporter]] = [[]]
    episodes: list[EpisodeStats] = []
    trajectories: dict[str, list] = {}
    complete, raised = False, True
    t0 = time.perf_counter()

    def finished(stats: EpisodeStats, trajectory: list, key: str) -> None:
        with interrupts.held():  # written and counted together; a line a full disk refused is not counted
            for r in reporters:
                r.episode(stats)
            episodes.append(stats)
            trajectories[key] = trajectory
        hook.opnav_episode_end(run=context, stats=stats)

    try:
        start_reporters([context], [reporters], started)
        for i in range(1, proc.episodes + 1):
            for comp in comps:
                comp.world.begin_round(i, proc.episodes)
            start = time.perf_counter()
            figures, tendency, trajectory = rounds.round(i)
            wall = time.perf_counter() - start
            stats = round_record(i, figures, tendency, wall, **comps[0].selector.report())
            finished(stats, trajectory, "first" if i == 1 else "last")
            if proc.stop_at_convergence and stats.extras["max_dq"] < proc.epsilon:
                break
        if proc.evaluate:
            comps[0].world.begin_deployment()
            ep = rounds.deployed(proc, len(episodes) + 1)
            finished(ep.stats, ep.trajectory, "eval")
        complete, raised = True, False
    finally:
        wall = time.perf_counter() - t0
        receivers = [[r.end for r in started[0]]]
        try:
            run = (context, episodes, trajectories)
            (outcome,) = end_run([run], hook, [optimal], wall, complete, receivers, raised)
        finally:
            for comp in comps[1:]:
                comp.world.close()
    return outcome


def execute_fleet(
    resolved: Resolved,
    registry: Registry,
    reporter: Reporter | None = None,
    mode: Mode = "auto",
    say: Callable[[str], None] = print,
) -> RunResult:
    """`runner.execute` for a run of many robots: train, evaluate, write a fresh run directory."""
    writer = RunWriter(registry)
    reporters = (writer,) + ((reporter,) if reporter else ())
    name = resolved.run.name or default_run_name(resolved)
    records.remove_dead_temporaries(resolved.run.out)

    def make() -> Path:  # once the robots are built and the world is known to be solvable
        return records.make_run_dir(resolved.run.out, name)

    outcome = train_fleet(resolved, registry, reporters, make, mode, say)
    return RunResult(writer.run_dir, outcome.summary, outcome.episodes)


def execute_runs(
    resolved: Resolved,
    registry: Registry,
    seeds: Sequence[int] | None = None,
    *,
    mode: Mode = "auto",
    reporter: Callable[[], Reporter | None] = lambda: None,
    say: Callable[[str], None] = print,
) -> list[RunResult]:
    """What `opnav run` runs: one run (`seeds` None) or one per seed, each of
    `procedure.robots` robots; the seeds of runs of one robot in lockstep or one by one
    (`lockstep.execute_seeds`), runs of many robots one after another."""
    if resolved.run.procedure.robots == 1:
        if seeds is None:
            return [execute(resolved, registry, reporter())]
        return execute_seeds(resolved, registry, seeds, mode=mode, reporter=reporter, say=say)
    if seeds is None:
        return [execute_fleet(resolved, registry, reporter(), mode, say)]
    name = resolved.run.name
    runs = [with_seed(resolved, seed) for seed in seeds]
    runs = [
        Resolved(r.run.model_copy(update={"name": f"{name}-s{r.run.seed}" if name else None}), r.components)
        for r in runs
    ]
    return [execute_fleet(run, registry, reporter(), mode, say) for run in runs]
