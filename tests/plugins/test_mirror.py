"""The mirror image of percepts and actions (`opnav.plugins.mirror`) and `actor-critic`'s
`mirror` option: the images of the shipped ring and action sets, one-line refusals of
asymmetric ones, and a policy and value that are exactly symmetric before and after training."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from opnav.core import config as cfg
from opnav.core.errors import ConfigError
from opnav.core.runner import build, run_episode
from opnav.core.types import Percept
from opnav.plugins.drive import Move, paper_moves
from opnav.plugins.mirror import action_image, beam_image
from opnav.plugins.sonar import PIONEER_RING

needs_torch = pytest.mark.skipif(
    importlib.util.find_spec("torch") is None, reason="actor-critic needs torch: pip install 'opnav[torch]'"
)


def test_the_pioneer_ring_maps_each_sonar_to_one_at_the_opposite_angle():
    index = beam_image(np.radians(PIONEER_RING), "learner.mirror")
    assert [PIONEER_RING[j] for j in index] == [-a if abs(a) != 180 else a for a in PIONEER_RING]


def test_the_paper_moves_map_each_turn_to_its_negative():
    moves = paper_moves(tuple(math.radians(t) for t in (30, 10, 0, -10, -30)), 0.1)
    assert action_image(moves, "learner.mirror").tolist() == [4, 3, 2, 1, 0]


def test_a_turn_in_place_and_an_arc_keep_their_advance():
    moves = (Move(0.0, 0.0, 0.5), Move(0.1, 0.2, 0.4), Move(0.0, 0.0, -0.5), Move(0.1, -0.2, -0.4))
    assert action_image(moves, "learner.mirror").tolist() == [2, 3, 0, 1]
    with pytest.raises(ConfigError, match=r"learner\.mirror"):
        action_image((Move(0.1, 0.2, 0.4), Move(0.05, -0.2, -0.4)), "learner.mirror")  # a slower mirror


def test_an_asymmetric_ring_is_refused_in_one_line_naming_the_option():
    with pytest.raises(ConfigError, match=r"^learner\.mirror: .*45") as error:
        beam_image(np.radians([0.0, 45.0, -30.0]), "learner.mirror")
    assert "\n" not in str(error.value)


def make(registry, *overrides: str, seed: int = 0):
    data = cfg.compose(
        None,
        {"learner": "actor-critic", "selector": "sample"},
        ["world.scenario=open", "world.goal=[4.5, 4.5]", "world.max_steps=100", "learner.mirror=true", *overrides],
        seed=seed,
    )
    return build(cfg.resolve(data, registry), registry)


def mirrored(p: Percept) -> Percept:
    ranges = np.asarray(p.ranges)[beam_image(np.radians(PIONEER_RING), "learner.mirror")]
    return Percept(p.right, p.front, p.left, p.target_distance, -p.target_bearing, tuple(ranges))


def assert_symmetric(core, rng: np.random.Generator) -> None:
    for _ in range(20):
        p = Percept(1.0, 2.0, 3.0, rng.uniform(0, 10), rng.uniform(-math.pi, math.pi), tuple(rng.uniform(0.1, 5, 16)))
        core.begin_episode()  # each percept its own episode's first: its frames all itself
        own = core.values(0, p)
        core.begin_episode()
        image = core.values(0, mirrored(p))
        np.testing.assert_allclose(own, image[::-1], atol=1e-6)  # the paper's turns, mirrored, are reversed
        rows = np.stack([np.tile(core.encoder.row(0, q), core.c.frames) for q in (p, mirrored(p))])
        v = core._forward(core.critic, rows)[:, 0].detach().numpy()
        assert v[0] == pytest.approx(v[1], abs=1e-6)


@needs_torch
def test_the_mirrored_policy_and_value_are_symmetric_before_and_after_training(registry):
    comp = make(registry, "learner.rollout_steps=32", "learner.frames=2")
    rng = np.random.default_rng(0)
    assert_symmetric(comp.learner, rng)
    for i in (1, 2, 3):
        run_episode(comp, i, learn=True)
    assert comp.learner.updates > 0
    assert_symmetric(comp.learner, rng)


@needs_torch
def test_the_mirror_changes_the_policy_of_the_same_weights(registry):
    plain, mirror = make(registry, "learner.mirror=false"), make(registry)
    p = Percept(1.0, 2.0, 3.0, 4.0, 0.7, tuple(np.linspace(0.5, 4.0, 16)))
    want = 0.5 * (plain.learner.values(0, p) + plain.learner.values(0, mirrored(p))[::-1])
    np.testing.assert_allclose(mirror.learner.values(0, p), want, atol=1e-6)


@needs_torch
def test_an_asymmetric_sonar_ring_is_refused_at_build(registry):
    with pytest.raises(ConfigError, match=r"learner\.mirror"):
        make(registry, "sensor.angles_deg=[90, 30, 0, -20, -90]")
