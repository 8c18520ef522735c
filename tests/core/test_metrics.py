"""The metrics of docs/metrics.md on hand-built trajectories and episodes (exact numbers)."""

from __future__ import annotations

import json
import math

import pytest

from opnav.core.metrics import (
    converged_round,
    episode_metrics,
    settled_round,
    smoothness,
    spl,
    summarize,
)
from opnav.core.types import EpisodeStats


def episode(
    n: int, *, phase: str = "train", reached: bool = True, steps: int = 50, path: float = 5.0, **extras
) -> EpisodeStats:
    return EpisodeStats(
        episode=n,
        phase=phase,
        steps=steps,
        collisions=n % 3,
        reached=reached,
        path_length=path,
        ret=0.0,
        wall_s=0.1,
        extras=extras,
    )


def test_smoothness_sums_wrapped_heading_changes():
    # Turns: +0.5; -1.0 made in place (a blocked move); -0.5 -> 3.0 is +3.5, whose short
    # way is 2 pi - 3.5 clockwise; 3.0 -> -3.0 is the short turn of 2 pi - 6 through pi.
    trajectory = [(0.0, 0.0, 0.0), (0.1, 0.0, 0.5), (0.1, 0.0, -0.5), (0.2, 0.0, 3.0), (0.3, 0.0, -3.0)]
    expected = 0.5 + 1.0 + (math.tau - 3.5) + (math.tau - 6.0)
    assert smoothness(trajectory) == pytest.approx(expected, abs=1e-12)
    assert expected == pytest.approx(2 * math.tau - 8.0)


def test_smoothness_of_straight_and_trivial_trajectories_is_zero():
    assert smoothness([(0.0, 0.0, 1.0), (0.1, 0.1, 1.0), (0.2, 0.2, 1.0)]) == 0.0
    assert smoothness([(0.0, 0.0, 1.0)]) == 0.0
    assert smoothness([]) == 0.0


def test_successful_episode_metrics():
    e = episode(3, phase="eval", steps=120, path=12.0, stuck=False, smoothness=4.283185)
    assert episode_metrics(e, max_steps=1000, optimal=10.0) == {
        "success": True,
        "collisions": 0,
        "timeout": False,
        "stuck": False,
        "steps": 120,
        "path_length": 12.0,
        "optimal_length": 10.0,
        "length_ratio": 1.2,
        "spl": 0.833333,
        "smoothness": 4.283185,
    }


def test_timeout_and_stuck_are_exclusive_failures():
    timeout = episode_metrics(episode(1, reached=False, steps=1000, path=100.0, stuck=False), 1000, 10.0)
    assert (timeout["timeout"], timeout["stuck"], timeout["spl"], timeout["length_ratio"]) == (True, False, 0.0, None)
    stuck = episode_metrics(episode(1, reached=False, steps=140, path=14.0, stuck=True), 1000, 10.0)
    assert (stuck["timeout"], stuck["stuck"], stuck["spl"]) == (False, True, 0.0)
    # Ended early without reaching and without the runner saying stuck: neither.
    other = episode_metrics(episode(1, reached=False, steps=10, path=1.0), 1000, 10.0)
    assert (other["timeout"], other["stuck"]) == (False, False)


@pytest.mark.parametrize(
    ("success", "optimal", "path", "expected"),
    [
        (True, 8.0, 10.0, 0.8),
        (True, 8.0, 7.0, 1.0),  # shorter than the oracle (its 16-gon over-estimates): capped at 1
        (False, 8.0, 10.0, 0.0),
        (True, 0.0, 0.0, 1.0),  # started inside the goal disc
        (True, None, 10.0, None),
        (True, math.inf, 10.0, None),
    ],
)
def test_spl(success, optimal, path, expected):
    assert spl(success, optimal, path) == expected


def test_no_optimal_length_leaves_ratio_and_spl_null():
    m = episode_metrics(episode(1, phase="eval"), 1000, None)
    assert (m["optimal_length"], m["length_ratio"], m["spl"]) == (None, None, None)


def test_convergence_criteria():
    reached = [False, True, False, True, True]
    dq = [0.5, 0.02, 0.005, 0.3, 0.001]
    train = [episode(i + 1, reached=r, max_dq=d) for i, (r, d) in enumerate(zip(reached, dq, strict=True))]
    assert converged_round(train, epsilon=0.01) == 3
    assert converged_round(train, epsilon=0.0001) is None
    assert settled_round(train) == 4
    assert settled_round([*train, episode(6, reached=False)]) is None
    assert settled_round([episode(1), episode(2)]) == 1
    # Evaluation episodes do not count for either criterion.
    assert settled_round([*train, episode(6, phase="eval", reached=False)]) == 4
    assert converged_round([episode(1, phase="eval", max_dq=0.0)], 0.01) is None


def test_summarize():
    reached = [False, True, False, True, True]
    train = [
        episode(i + 1, reached=r, steps=s, max_dq=d)
        for i, (r, s, d) in enumerate(zip(reached, [100, 80, 100, 60, 40], [0.5, 0.02, 0.005, 0.3, 0.001], strict=True))
    ]
    evaluation = episode(6, phase="eval", steps=45, path=4.5, stuck=False, smoothness=1.5)
    summary = summarize([*train, evaluation], 100, 0.01, 4.0, complete=True, wall_s=2.0)
    assert summary == {
        "complete": True,
        "episodes": 5,
        "wall_s": 2.0,
        "steps_total": 425,
        "steps_per_s": 212.5,
        "training": {
            "success_rate": 0.6,
            "collisions": 1 + 2 + 0 + 1 + 2,
            "steps_first": 100,
            "steps_last": 40,
            "first_success": 2,
            "rounds_to_converge": 3,
            "rounds_to_converge_success": 4,
        },
        "evaluation": {
            "success": True,
            "collisions": 0,
            "timeout": False,
            "stuck": False,
            "steps": 45,
            "path_length": 4.5,
            "optimal_length": 4.0,
            "length_ratio": 1.125,
            "spl": 0.888889,
            "smoothness": 1.5,
        },
    }
    json.dumps(summary, allow_nan=False)


def test_summarize_without_episodes():
    summary = summarize([], 100, 0.01, None, complete=False, wall_s=0.0)
    assert summary["episodes"] == 0 and summary["steps_per_s"] is None and "evaluation" not in summary
    assert summary["training"]["success_rate"] is None
    assert summary["training"]["rounds_to_converge"] is None
    assert summary["training"]["rounds_to_converge_success"] is None


def test_time_and_barn_score_with_the_robots_clock():
    from opnav.core.metrics import Clock, barn_score

    # 10 m at 1 m/s: t* = 10 s. 30 s is 3 t*, inside the clip [2 t*, 8 t*].
    assert barn_score(True, 10.0, 30.0, 1.0) == pytest.approx(1 / 3)
    assert barn_score(True, 10.0, 12.0, 1.0) == pytest.approx(0.5)  # faster than 2 t* counts as 2 t*
    assert barn_score(True, 10.0, 500.0, 1.0) == pytest.approx(1 / 8)
    assert barn_score(False, 10.0, 30.0, 1.0) == 0.0 and barn_score(True, None, 30.0, 1.0) is None
    e = episode(3, phase="eval", steps=300, path=12.0)
    m = episode_metrics(e, max_steps=1000, optimal=10.0, clock=Clock(0.1, 1.0))
    assert (m["time_s"], m["barn"]) == (30.0, pytest.approx(0.333333))
    assert "time_s" not in episode_metrics(e, max_steps=1000, optimal=10.0)
