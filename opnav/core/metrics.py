"""Navigation metrics shared by every evaluation; every name and unit is in docs/metrics.md.

Per episode: success, collisions, timeout, stuck, steps, path length, optimal length,
length ratio, SPL and smoothness; given the robot's clock (its control period and top
speed), the episode's time in seconds and the BARN score. Per run (training): success rate, first success and two
convergence criteria -- Step 8's (max |dQ| below epsilon) and a behavioural one (the round
from which every later round reaches the goal).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise
from typing import Any, NamedTuple

from opnav.core.types import EpisodeStats


def smoothness(trajectory: Sequence[Sequence[float]]) -> float:
    """Sum of |heading change| in radians along a trajectory of (x, y, heading) (`turning`)."""
    return turning([pose[2] for pose in trajectory])


def turning(headings: Sequence[float]) -> float:
    """Sum of |heading change| in radians over successive headings.

    Each change is wrapped to [-pi, pi] first, so crossing +-pi counts as the short turn.
    Turns made while a blocked move kept the robot in place count too.
    """
    total = 0.0
    for a, b in pairwise(headings):
        total += turn(a, b)
    return total


def turn(a: float, b: float) -> float:
    """|heading change| from heading a to heading b, wrapped to [-pi, pi] (`turning`'s term;
    the lockstep runner adds it step by step, compiled)."""
    return abs(math.remainder(b - a, math.tau))


def spl(success: bool, optimal: float | None, path: float) -> float | None:
    """Success weighted by path length (P. Anderson et al., "On evaluation of embodied
    navigation agents", 2018): S * l / max(p, l); None when no optimal length is known."""
    if optimal is None or not math.isfinite(optimal):
        return None
    if not success:
        return 0.0
    return optimal / max(path, optimal) if optimal > 0 else 1.0


#: The BARN score's clip of the actual time, in multiples of the optimal time (docs/metrics.md).
BARN_CLIP = (2.0, 8.0)


class Clock(NamedTuple):
    """A robot's control period (s per step) and top speed (m/s): what turns steps into seconds."""

    period: float
    top_speed: float


def barn_score(success: bool, optimal: float | None, time_s: float, top_speed: float) -> float | None:
    """The BARN score: success x t* / clip(t, 2 t*, 8 t*), t* = the optimal length over the
    top speed (the least time the robot could take), t the episode's time; None when no
    optimal length is known."""
    if optimal is None or not math.isfinite(optimal):
        return None
    if not success:
        return 0.0
    best = optimal / top_speed
    if best <= 0:
        return 1.0
    low, high = BARN_CLIP
    return best / min(max(time_s, low * best), high * best)


def converged_round(episodes: Sequence[EpisodeStats], epsilon: float) -> int | None:
    """Step 8's criterion: the first training round whose max |dQ| is below epsilon."""
    for e in episodes:
        if e.phase == "train" and e.extras.get("max_dq", math.inf) < epsilon:
            return e.episode
    return None


def settled_round(episodes: Sequence[EpisodeStats]) -> int | None:
    """Behavioural criterion: the first training round from which every later training
    round reaches the goal (the start of the final run of successes); None when the last
    training round failed."""
    first = None
    for e in episodes:
        if e.phase != "train":
            continue
        if not e.reached:
            first = None
        elif first is None:
            first = e.episode
    return first


def episode_metrics(
    e: EpisodeStats, max_steps: int, optimal: float | None, clock: Clock | None = None
) -> dict[str, Any]:
    """The stable per-episode metric names of docs/metrics.md; with `clock`, the episode's
    time (`time_s`, period x steps) and its BARN score (`barn`) too."""
    stuck = bool(e.extras.get("stuck", False))
    timeout = not e.reached and not stuck and e.steps >= max_steps
    ratio = e.path_length / optimal if (e.reached and optimal and math.isfinite(optimal)) else None
    s = spl(e.reached, optimal, e.path_length)
    metrics = {
        "success": e.reached,
        "collisions": e.collisions,
        "timeout": timeout,
        "stuck": stuck,
        "steps": e.steps,
        "path_length": round(e.path_length, 6),
        "optimal_length": None if optimal is None else round(optimal, 6),
        "length_ratio": None if ratio is None else round(ratio, 6),
        "spl": None if s is None else round(s, 6),
        "smoothness": e.extras.get("smoothness"),
    }
    if clock is not None:
        time_s = clock.period * e.steps
        barn = barn_score(e.reached, optimal, time_s, clock.top_speed)
        metrics.update(time_s=round(time_s, 6), barn=None if barn is None else round(barn, 6))
    return metrics


def summarize(
    episodes: Sequence[EpisodeStats],
    max_steps: int,
    epsilon: float,
    optimal: float | None,
    *,
    complete: bool,
    wall_s: float,
    clock: Clock | None = None,
) -> dict[str, Any]:
    """The run's `summary.json`: training statistics and the last evaluation's metrics (with
    its time and BARN score, given the robot's `clock`)."""
    train = [e for e in episodes if e.phase == "train"]
    evals = [e for e in episodes if e.phase == "eval"]
    steps = sum(e.steps for e in episodes)
    summary: dict[str, Any] = {
        "complete": complete,
        "episodes": len(train),
        "wall_s": round(wall_s, 3),
        "steps_total": steps,
        "steps_per_s": round(steps / wall_s, 1) if wall_s > 0 else None,
        "training": {
            "success_rate": round(sum(e.reached for e in train) / len(train), 6) if train else None,
            "collisions": sum(e.collisions for e in train),
            "steps_first": train[0].steps if train else None,
            "steps_last": train[-1].steps if train else None,
            "first_success": next((e.episode for e in train if e.reached), None),
            "rounds_to_converge": converged_round(train, epsilon),
            "rounds_to_converge_success": settled_round(train),
        },
    }
    if evals:
        summary["evaluation"] = episode_metrics(evals[-1], max_steps, optimal, clock)
    return summary
