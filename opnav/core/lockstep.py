"""Lockstep seeds: many seeds of one configuration at once, each component in its batched form.

`train_lockstep(resolved, registry, seeds)` gives, for each seed, the `Outcome` that
`opnav.core.runner.train` gives for that seed alone: the same episodes (identical
`episodes.jsonl` records), trajectories and learned values, wherever every batched form is
exact. Rounds are lockstep: every robot runs round i (Sec. III-F, Steps 2-7) in the same
loop, one batched step for all robots at a time; a robot whose round has ended (goal,
budget) leaves the loop, and round i + 1 starts when every robot has finished round i, so
each robot's round boundaries are its own.

Each seed's components are built by `runner.build`, with the streams of
`runner.slot_streams`; the batched forms (`opnav.core.batched`) are made from them, slot by
slot, and every step goes through them: `opnav.core.episode.BatchedStepper`, the runner's
episode stepper for many robots, or its fused step where one runs all of its forms
(`BatchedStepper.fused`: the paper pipeline's, one compiled call per step). What happens
once per round (the tendency cell's round, the selector's report) is done by each seed's
own components. This module imports no component: a configuration runs in lockstep
exactly when every component it uses has a batched form (`lockstep_problem`).
"""

from __future__ import annotations

import contextlib
import math
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import make_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import ValidationError

from opnav.core import compiled, interrupts, records
from opnav.core.batchable import batched_form
from opnav.core.batched import (
    BatchedSelector,
)
from opnav.core.config import MAX_RUNS, ProcedureConfig, Resolved, RunConfig
from opnav.core.entries import Registry
from opnav.core.episode import BatchedStepper
from opnav.core.errors import ConfigError, OpnavError
from opnav.core.interfaces import World
from opnav.core.kinds import KINDS
from opnav.core.lifecycle import Components, Outcome, RunContext
from opnav.core.metrics import turn
from opnav.core.runner import (
    Episode,
    Reporter,
    RunResult,
    RunWriter,
    build,
    confined,
    default_run_name,
    deployed_episode,
    end_run,
    execute,
    optimal_length,
    start_reporters,
)
from opnav.core.types import EpisodeStats

#: Below this many seeds `opnav run --seeds` and `opnav sweep` run the seeds one by one:
#: a per-component lockstep step has a fixed cost (about ten compiled calls and the runner's
#: bookkeeping, ~0.15 ms CPU on the paper's pipeline) against ~70 us per robot-step one by
#: one, so it pays from about 3 robots, measured (1.4-1.7x at 4; docs/performance.md). The
#: paper pipeline's fused step pays from 1; the bound is the per-component step's.
MIN_ROBOTS = 4

#: slot -> the batched ABC its component's form must be.
FORMS: dict[str, type] = {name: kind.batched_class() for name, kind in KINDS.items()}

if TYPE_CHECKING:
    # The fields come from the table of kinds at run time, which a type checker cannot run:
    # it sees each kind's form as Any, and the one field that is not a kind.
    class Forms:
        evaluation_selector: BatchedSelector | None

        def __init__(self, *, evaluation_selector: BatchedSelector | None, **forms: Any) -> None: ...
        def __getattr__(self, kind: str) -> Any: ...

else:
    Forms = make_dataclass(
        "Forms",
        [*FORMS.items(), ("evaluation_selector", BatchedSelector | None)],
        namespace={"__module__": __name__},
    )
Forms.__doc__ = """The batched form of every slot, over the seeds' components; `evaluation_selector`
None: each seed deploys alone."""


def forms_of(comps: Sequence[Components], resolved: Resolved) -> Forms | str:
    """The batched forms of the seeds' components, or why there are none (one line)."""
    made: dict[str, Any] = {}
    for slot, form in FORMS.items():
        members = [getattr(c, slot) for c in comps]
        made[slot] = batched_form(members)
        if not isinstance(made[slot], form):
            name = resolved.components[slot][0].spec.name
            why = type(members[0]).unbatched(members)
            return f"{KINDS[slot].label} '{name}' has no batched form" + (f" with {why}" if why else "")
    # The deployed episode is one per seed after training: without a batched form of the
    # deployed selector each seed runs it alone (`runner.deployed_episode`), the same numbers.
    evaluation = batched_form([c.evaluation_selector for c in comps])
    if not isinstance(evaluation, BatchedSelector):
        evaluation = None
    if not all(c.learner.trainable for c in comps):
        return f"learner '{resolved.components['learner'][0].spec.name}' does not learn"
    return Forms(**made, evaluation_selector=evaluation)


def lockstep_problem(resolved: Resolved, registry: Registry) -> str | None:
    """Why `resolved` cannot run in lockstep (one line), or None when it can."""
    if resolved.run.procedure.robots > 1:
        return f"procedure.robots = {resolved.run.procedure.robots}: each run steps its own robots in lockstep"
    comps = build(resolved, registry)
    try:
        forms = forms_of([comps], resolved)
    finally:
        comps.world.close()
    return forms if isinstance(forms, str) else None


Mode = Literal["auto", "lockstep", "one-by-one"]


def parse_seeds(text: str) -> list[int]:
    """Seeds written as ranges and lists, e.g. ``0-19`` or ``0,3,5-7`` (ConfigError naming --seeds);
    at most `MAX_RUNS` of them, counted before any range is expanded."""
    bounds = []
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d{1,20})\s*(?:-\s*(\d{1,20})\s*)?", part)  # seeds are 64-bit: 20 digits
        low, high = (int(match[1]), int(match[2] or match[1])) if match else (1, 0)
        if low > high:
            raise ConfigError(
                f"--seeds: '{part.strip()}' is not a seed or a range low-high of seeds from 0 to 2**64 - 1; "
                "write e.g. 0-19 or 0,3,5-7"
            )
        bounds.append((low, high))
    count = sum(high - low + 1 for low, high in bounds)
    if count > MAX_RUNS:
        raise ConfigError(f"--seeds: '{text}' names {count} seeds, more than one command may run (at most {MAX_RUNS})")
    seeds = [seed for low, high in bounds for seed in range(low, high + 1)]
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds: '{text}' names a seed twice; name each seed once")
    return seeds


def choose_mode(resolved: Resolved, registry: Registry, n_seeds: int, mode: Mode = "auto") -> str | None:
    """Why `n_seeds` seeds of `resolved` run one by one (one line), or None: in lockstep.

    `auto` runs in lockstep from `MIN_ROBOTS` seeds on, when every component has a batched
    form; `lockstep` insists (a ConfigError when a component has none); `one-by-one` never.
    """
    if mode == "one-by-one":
        return "asked for"
    problem = lockstep_problem(resolved, registry)
    if mode == "lockstep":
        if problem:
            raise ConfigError(f"--batch lockstep: {problem}; run these seeds one by one")
        return None
    if problem:
        return problem
    if n_seeds < MIN_ROBOTS:
        return f"{n_seeds} seed(s), fewer than the {MIN_ROBOTS} from which lockstep pays"
    return None


def execute_seeds(
    resolved: Resolved,
    registry: Registry,
    seeds: Sequence[int],
    *,
    mode: Mode = "auto",
    reporter: Callable[[], Reporter | None] = lambda: None,
    say: Callable[[str], None] = print,
) -> list[RunResult]:
    """`runner.execute` for each seed, in lockstep or one by one (`choose_mode`, said once).

    Each seed gets its run directory under `run.out`, named ``<name>-s<seed>`` (with
    `run.name`) or by `runner.default_run_name`; the files are the same either way, and so
    is what a run keeps at every moment. In lockstep every seed's run directory is made
    before the first round (an unwritable `--out` is refused before any training), its
    episodes.jsonl grows by a flushed line as each of its rounds ends, and Ctrl-C, SIGTERM
    or a full disk leaves every seed its finished rounds and its summary, marked incomplete,
    as `execute` leaves one run. The `reporter` of each seed (the progress display) is shown
    the seeds one after another, each once it has ended (`Replayed`).
    """
    runs = [with_seed(resolved, seed) for seed in seeds]
    runs = [_named(run, resolved.run.name) for run in runs]
    why = choose_mode(resolved, registry, len(seeds), mode)
    if why is not None:
        say(f"{len(seeds)} seeds one by one: {why}")
        return [execute(run, registry, reporter()) for run in runs]
    say(f"{len(seeds)} seeds in lockstep: every component has a batched form")
    records.remove_dead_temporaries(resolved.run.out)
    writers = [RunWriter(registry) for _ in runs]
    shown = [[Replayed(r)] if (r := reporter()) else [] for _ in runs]
    outcomes = train_runs(runs, registry, [[w, *s] for w, s in zip(writers, shown, strict=True)], _run_dir)
    return [RunResult(w.run_dir, o.summary, o.episodes) for w, o in zip(writers, outcomes, strict=True)]


def _named(run: Resolved, name: str | None) -> Resolved:
    """`run` with its run directory's name: ``<name>-s<seed>``, or the default name."""
    named = f"{name}-s{run.run.seed}" if name else default_run_name(run)
    return Resolved(run.run.model_copy(update={"name": named}), run.components)


def _run_dir(run: Resolved) -> Path:
    """A fresh run directory for the seed's run, named by `_named`."""
    assert run.run.name is not None, "every seed's run is named (`_named`)"
    return records.make_run_dir(run.run.out, run.run.name)


class Replayed(Reporter):
    """`reporter`, shown a seed's run once it has ended: its start, each of its episodes and
    its end, as one run. The seeds train together, and a progress display follows one run at
    a time: it sees one seed after another."""

    def __init__(self, reporter: Reporter) -> None:
        self.reporter = reporter

    def start(self, resolved: Resolved, run_dir: Path | None) -> None:
        self.started = (resolved, run_dir)

    def end(self, outcome: Outcome) -> None:
        self.reporter.start(*self.started)
        for stats in outcome.episodes:
            self.reporter.episode(stats)
        self.reporter.end(outcome)


def train_lockstep(resolved: Resolved, registry: Registry, seeds: Sequence[int]) -> list[Outcome]:
    """Train and evaluate `resolved` once per seed, all seeds in lockstep (see module doc).

    Returns one Outcome per seed, in order, equal in its episodes, trajectories and
    checkpoint to `runner.train` with that seed. A configuration without batched forms is a
    ConfigError naming the component.
    """
    return train_runs([with_seed(resolved, seed) for seed in seeds], registry)


def train_runs(
    runs: Sequence[Resolved],
    registry: Registry,
    reporters: Sequence[Sequence[Reporter]] = (),
    make_run_dir: Callable[[Resolved], Path] | None = None,
) -> list[Outcome]:
    """`train_lockstep` of `runs`, one configuration over several seeds, each run as
    `runner.train` runs it alone: its run directory (`make_run_dir`) made once every world
    is known to be solvable, the run lifecycle hooks, and its `reporters` (one list per run)
    started before the first round, shown each of its episodes as it ends and its outcome
    at the end, also after Ctrl-C or a failure (the summary then says `complete: false`).
    """
    if not runs:
        return []
    comps = [build(run, registry) for run in runs]
    try:
        forms = forms_of(comps, runs[0])
        if isinstance(forms, str):
            raise ConfigError(f"lockstep seeds: {forms}; run these seeds one by one")
        optimal = [optimal_length(c.world) for c in comps]  # a generated world's differs per seed
        run_dirs = _run_dirs(runs, make_run_dir)
    except BaseException:
        for comp in comps:
            comp.world.close()
        raise
    proc = runs[0].run.procedure
    hook = registry.pm.hook
    contexts = [RunContext(*made) for made in zip(runs, comps, run_dirs, strict=True)]
    for context in contexts:
        hook.opnav_run_start(run=context)
    started: list[list[Reporter]] = [[] for _ in runs]  # each run's reporters, once started
    episodes: list[list[EpisodeStats]] = [[] for _ in runs]
    trajectories: list[dict[str, np.ndarray]] = [{} for _ in runs]
    rounds = Rounds(comps, forms, [run.run.seed for run in runs])
    worlds = [c.world for c in comps]
    complete = False
    raised = True
    t0 = time.perf_counter()

    def finished(k: int, ep: Episode[np.ndarray], key: str) -> None:
        with interrupts.held():  # written and counted together; a line a full disk refused is not counted
            for r in started[k]:
                r.episode(ep.stats)
            episodes[k].append(ep.stats)
            trajectories[k][key] = ep.trajectory
        hook.opnav_episode_end(run=contexts[k], stats=ep.stats)

    try:
        start_reporters(contexts, reporters or [()] * len(runs), started)
        robots = np.arange(len(runs))
        for i in range(1, proc.episodes + 1):
            _begin(worlds, robots, i, proc.episodes)
            still = []
            round_episodes = rounds.episode(robots, np.full(len(robots), i), True, forms.selector)
            for k, ep in zip(robots.tolist(), round_episodes, strict=True):
                finished(k, ep, "first" if i == 1 else "last")
                if not (proc.stop_at_convergence and ep.stats.extras.get("max_dq", math.inf) < proc.epsilon):
                    still.append(k)
            robots = np.array(still, dtype=np.int64)
            if not len(robots):
                break
        if proc.evaluate:
            for k, ep in enumerate(_deployed(rounds, proc, [len(e) + 1 for e in episodes])):
                finished(k, ep, "eval")
        complete = True
        raised = False
    finally:
        kept = [{key: list(map(tuple, poses.tolist())) for key, poses in t.items()} for t in trajectories]
        receivers = [[r.end for r in begun] for begun in started]
        runs_ended = list(zip(contexts, episodes, kept, strict=True))
        outcomes = end_run(runs_ended, hook, optimal, time.perf_counter() - t0, complete, receivers, raised)
    return outcomes


def _run_dirs(runs: Sequence[Resolved], make: Callable[[Resolved], Path] | None) -> list[Path | None]:
    """Each run's fresh run directory (`make`; None without it). Should one fail, those made
    are removed again: a refused `--out` leaves nothing, as it leaves nothing of a run alone."""
    if make is None:
        return [None] * len(runs)
    made: list[Path | None] = []
    try:
        for run in runs:
            made.append(make(run))
    except BaseException:
        for run_dir in filter(None, made):
            with contextlib.suppress(OSError):
                run_dir.rmdir()
        raise
    return made


def _deployed(rounds: Rounds, proc: ProcedureConfig, index: list[int]) -> Iterator[Episode[np.ndarray]]:
    """Every seed's deployed episode (numbered `index`) after training, in order: in lockstep
    through the deployed selector's batched form, or each seed alone where it has none
    (`runner.deployed_episode`), each given as it ends."""
    selector = rounds.forms.evaluation_selector
    if selector is None:
        for comp, number in zip(rounds.comps, index, strict=True):
            comp.world.begin_deployment()
            ep = deployed_episode(comp, proc, number)
            yield Episode(ep.stats, np.asarray(ep.trajectory, dtype=float))
        return
    everyone = np.arange(len(rounds.comps))
    _begin([c.world for c in rounds.comps], everyone, None, proc.episodes)
    yield from rounds.episode(everyone, np.array(index), False, selector, proc.stuck_window, proc.stuck_radius)


def _begin(worlds: Sequence[World], robots: np.ndarray, index: int | None, rounds: int) -> None:
    """Tell the worlds of `robots` (indices into `worlds`) that training round `index` of `rounds` begins, or (index
    None) their deployment, as `runner.train` tells its world (a generated world lays out
    the round's layout, or the held-out one)."""
    for k in robots.tolist():
        world = worlds[k]
        if index is None:
            world.begin_deployment()
        else:
            world.begin_round(index, rounds)


def with_seed(resolved: Resolved, seed: int) -> Resolved:
    try:
        run = RunConfig.model_validate({**resolved.run.model_dump(), "seed": seed})
    except ValidationError as exc:
        raise ConfigError(f"seed {seed!r}: {exc.errors()[0]['msg'].lower()}") from None
    return Resolved(run, resolved.components)


def _record(
    step, ids, x, y, heading, collided, reached, moved, value, dq, next_state, learn, traj, met, totals
):  # pragma: no cover - compiled
    # One lockstep step's bookkeeping, robot by robot as run_episode keeps it: the pose,
    # the state met, the running totals (collisions, path, ret, max |dQ|, and the turning
    # of the headings so far, summed in `metrics.turning`'s order: totals' rows).
    # Returns how many robots reached the goal, and the first whose |dQ| is not finite (-1).
    reached_n, bad = 0, -1
    for k in range(ids.shape[0]):
        r = ids[k]
        traj[step, r, 0], traj[step, r, 1], traj[step, r, 2] = x[k], y[k], heading[k]
        totals[0, r] += collided[k]
        totals[1, r] += moved[k]
        totals[2, r] += value[k]
        totals[4, r] += turn(traj[step - 1, r, 2], heading[k])
        if learn:
            if not math.isfinite(dq[k]) and bad < 0:
                bad = k
            if dq[k] > totals[3, r]:
                totals[3, r] = dq[k]
            met[step, r] = next_state[k]
        if reached[k]:
            reached_n += 1
    return reached_n, bad


#: (_record,) compiled, or None without numba (`_record` then runs as Python).
_kernels = compiled.Kernels(globals(), ["_record"], formulas=[turn])


class Rounds:
    """The robots of one run config, one per seed (or the robots of one run feeding one
    learner, `opnav.core.fleet`), and their batched forms."""

    def __init__(self, comps: list[Components], forms: Forms, seeds: list[int]) -> None:
        self.comps, self.forms, self.seeds = comps, forms, seeds
        self.met, self.steps = np.empty((0, 0), dtype=np.int64), np.empty(0, dtype=np.int64)  # the last round's

    def episode(
        self,
        robots: np.ndarray,
        index: np.ndarray,
        learn: bool,
        selector: BatchedSelector,
        stuck_window: int = 0,
        stuck_radius: float = 0.0,
        own_rounds: bool = True,
    ) -> list[Episode[np.ndarray]]:
        """One round for each robot of `robots`, in lockstep: `runner.run_episode` per robot,
        its steps `BatchedStepper.step`, its bookkeeping robot by robot in `_record` (both in
        one call where the stepper has a fused step, `BatchedStepper.fused`).

        Returns the robots' episodes in the order of `robots`. `own_rounds` False: the robots
        feed one tendency cell, whose round the caller ends (`met`, `steps`: each robot's
        states met and steps, by robot, kept for it).
        """
        f = self.forms
        self.stepper = stepper = BatchedStepper(
            f.world, f.sensor, f.evaluator, f.state_editor, f.learner, selector, f.tendency, learn
        )
        max_steps = self.comps[0].world.max_steps
        n_all = len(self.comps)
        t0 = time.perf_counter()
        # The robots still in the round, one entry each; finished robots are dropped.
        lane = stepper.begin(robots)
        poses = lane.poses
        traj = np.empty((max_steps + 1, n_all, 3))
        traj[0, robots] = np.stack([poses.x, poses.y, poses.heading], axis=1)
        met = np.empty((max_steps + 1, n_all), dtype=np.int64)  # the states each robot met
        met[0, robots] = lane.state
        # collisions, path, ret, max |dQ|, turning of each robot (collisions are counted exactly in floats)
        totals = np.zeros((5, n_all))
        steps = np.zeros(n_all, dtype=np.int64)
        reached_at = np.zeros(n_all, dtype=bool)
        stuck_at = np.zeros(n_all, dtype=bool)
        watch_stuck = stuck_window > 0 and not learn
        record = (_kernels() or (_record,))[0]
        fused = stepper.fused()
        no_dq = np.zeros(0)
        for step in range(1, max_steps + 1):
            ids = lane.ids
            if fused is not None:
                moves, reached_n, bad = fused.step(step, lane, traj, met, totals)
            else:
                _, moves, value, dq = stepper.step(lane)
                m = moves
                reached_n, bad = record(
                    step,
                    ids,
                    m.x,
                    m.y,
                    m.heading,
                    m.collided,
                    m.reached,
                    m.moved,
                    value,
                    no_dq if dq is None else dq,
                    lane.state,
                    learn,
                    traj,
                    met,
                    totals,
                )
            if bad >= 0:
                raise OpnavError(
                    f"learned values became non-finite in round {int(index[0])}, step {step} "
                    f"(seed {self.seeds[int(ids[bad])]}): stopped"
                )
            stuck_check = watch_stuck and step >= stuck_window and step % 10 == 0
            if not (reached_n or stuck_check or step == max_steps):
                continue
            done = moves.reached.copy()
            if stuck_check:
                # run_episode's own test, on the same last stuck_window poses of each robot.
                recent = traj[step - stuck_window + 1 : step + 1]
                for i in np.flatnonzero(~moves.reached).tolist():
                    if confined(recent[:, ids[i]].tolist(), stuck_window, stuck_radius):
                        stuck_at[ids[i]] = done[i] = True
            if step == max_steps:
                done[:] = True
            if done.any():
                gone = ids[done]
                # as run_episode: values that are NaN while every |dQ| is finite end the run
                if learn and not np.isfinite(f.learner.values(gone, lane.state[done], lane.percept.take(done))).all():
                    raise OpnavError(f"learned values became non-finite in round {int(index[0])}: stopped")
                steps[gone] = step
                reached_at[gone] = moves.reached[done]
                lane = lane.take(~done)
                if not len(lane.ids):
                    break
        wall = time.perf_counter() - t0
        self.met, self.steps = met, steps
        total = max(1, int(steps[robots].sum()))
        selector.sync(robots)
        out = []
        for i, k in enumerate(robots.tolist()):
            trajectory = traj[: steps[k] + 1, k].copy()  # made a list of tuples only if kept
            extras: dict = {"stuck": bool(stuck_at[k])}
            member = selector.members[k]
            if learn and own_rounds:
                extras.update(stepper.end(k, met[: steps[k] + 1, k]).stats)
            if learn:
                # run_episode's max |dQ| is a numpy float, and numpy rounds it: so do we.
                extras["max_dq"] = float(round(np.float64(totals[3, k]), 9))
            extras["smoothness"] = round(float(totals[4, k]), 6)
            extras.update(member.report())
            stats = EpisodeStats(
                episode=int(index[i]),
                phase="train" if learn else "eval",
                steps=int(steps[k]),
                collisions=int(totals[0, k]),
                reached=bool(reached_at[k]),
                path_length=float(totals[1, k]),
                ret=float(totals[2, k]),
                wall_s=wall * int(steps[k]) / total,
                extras=extras,
            )
            out.append(Episode(stats, trajectory))
        return out
