"""`sample-escape`: eq. 9's draw between escapes, and a straight run out of a loop that
confines the robot (opnav/plugins/selectors.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from opnav.core import config as cfg
from opnav.core.config import ConfigError
from opnav.core.types import Pose, StepResult
from opnav.plugins.selectors import EscapeConfig, Sample, SampleEscape

TURNS = tuple(math.radians(t) for t in (30, 10, 0, -10, -30))
VALUES = np.array([0.3, -0.2, 0.1, 0.4, -1.0])


def _escape(**options) -> SampleEscape:
    return SampleEscape(EscapeConfig(**options), TURNS, np.random.default_rng(3))


def _step(sel: SampleEscape, x: float, collided: bool = False) -> int:
    action = sel.select(VALUES)
    sel.after_step(action, StepResult(Pose(x, 0.0, 0.0), collided, False, 0.0 if collided else 0.1))
    return action


def test_a_robot_that_moves_on_draws_as_sample_does() -> None:
    """Never confined, it is eq. 9 at its temperature: at T = 1 `sample`'s very draws."""
    sel, ref = _escape(temperature=1.0), Sample(np.random.default_rng(3))
    drawn = [_step(sel, 0.1 * i) for i in range(200)]
    assert drawn == [ref.select(VALUES) for _ in range(200)]
    assert sel.escapes == 0


def test_a_confined_robot_runs_straight_and_turns_one_way_at_each_blocked_move() -> None:
    sel = _escape(window=20, radius=0.5, escape_steps=6)
    taken = [_step(sel, 0.0) for _ in range(20)]  # 20 positions at one spot: confined at step 20
    assert sel.escapes == 0
    escape = [_step(sel, 0.0, collided=i in (1, 2)) for i in range(6)]
    assert sel.escapes == 1
    side = escape[2]
    assert side in (0, 4), "the widest turn"
    assert escape == [2, 2, side, side, 2, 2], "straight; after a blocked move the drawn side, then straight again"
    assert len(taken) == 20 and len(sel.positions) == 1, "the escape's end forgets the positions before its last move"
    _step(sel, 0.0)
    assert sel.left == 0 and sel.escapes == 1, "a new escape waits for a full window again"


def test_the_watch_looks_every_ten_steps_and_a_new_episode_forgets() -> None:
    sel = _escape(window=15, escape_steps=3)
    for _ in range(15):
        _step(sel, 0.0)
    sel.select(VALUES)  # step 15: no look
    assert sel.escapes == 0
    sel.begin_episode()
    assert len(sel.positions) == 0 and sel.left == 0 and sel.steps == 0


def test_a_robot_that_leaves_the_radius_is_not_confined() -> None:
    sel = _escape(window=20, radius=0.5)
    for i in range(60):
        _step(sel, 0.1 * i)  # each window of 20 positions spans 1.9 m: 0.95 m from its centroid
    assert sel.escapes == 0
    assert sel.report()["escapes"] == 0 and sel.report()["temperature"] == 0.5


@pytest.mark.parametrize("bad", ["selector.window=1", "selector.escape_steps=0", "selector.temperature=0"])
def test_options_are_checked(bad: str, registry) -> None:
    with pytest.raises(ConfigError, match=bad.split("=")[0]):
        cfg.resolve(cfg.compose(None, {"selector": "sample-escape"}, [bad], seed=0), registry)
