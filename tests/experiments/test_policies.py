"""`opnav.experiments.policies`: a Gymnasium-trained policy on `opnav eval`'s tasks, ended as a deployed episode is."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from opnav.experiments import evaluate as ev
from opnav.experiments.policies import policy_suite

CONTINUOUS = Path(__file__).resolve().parents[2] / "examples" / "continuous.toml"


class Always:
    """A policy that takes one action whatever it sees."""

    def __init__(self, action: int) -> None:
        self.action = action

    def predict(self, observation, deterministic=True):
        return self.action, None


def _plans(registry):
    data = ev.evaluation_config(overrides=("world.max_steps=500",))
    return ev.plan_suite(["open"], data, registry, start=(2.0, 5.0), goal=(8.0, 5.0))


def test_a_policy_that_drives_at_the_goal_reaches_it(registry) -> None:
    report = policy_suite(Always(2), _plans(registry), "straight")  # turn 0, then 0.1 m: heading 0 is the goal's
    (episode,) = report["maps"][0]["episodes"]
    assert report["learner"] == "straight" and report["overall"]["successes"] == 1
    assert episode["success"] and episode["collisions"] == 0 and not episode["stuck"]
    assert episode["path_length"] == pytest.approx(0.1 * episode["steps"])
    assert episode["optimal_length"] == pytest.approx(6.0 - 0.25, abs=0.3)  # to the goal disc
    assert episode["time_s"] == pytest.approx(0.1 * episode["steps"]) and 0 < episode["spl"] <= 1


def test_a_policy_that_circles_is_ended_by_the_stuck_watch(registry) -> None:
    (episode,) = policy_suite(Always(0), _plans(registry), "circle")["maps"][0]["episodes"]
    assert episode["stuck"] and not episode["success"] and episode["steps"] == 100  # procedure.stuck_window


def test_a_continuous_policy_commands_the_differential_drive(registry) -> None:
    """examples/continuous.toml's Box: (0.5 m/s, 0) every period, the acceleration limit first."""
    data = ev.evaluation_config(config_file=str(CONTINUOUS), overrides=("world.max_steps=500",))
    plans = ev.plan_suite(["open"], data, registry, start=(2.0, 5.0), goal=(8.0, 5.0))
    (episode,) = policy_suite(Always(np.array([0.5, 0.0], np.float32)), plans, "ahead")["maps"][0]["episodes"]
    assert episode["success"] and episode["collisions"] == 0
    assert 0.05 * episode["steps"] > episode["path_length"] > 0.05 * (episode["steps"] - 5)  # 5 periods to 0.5 m/s
