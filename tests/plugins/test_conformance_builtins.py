"""Every built-in component passes the conformance kit, and a meta-test keeps it that way:
a built-in registered without a class here fails `test_every_builtin_has_a_conformance_test`."""

from __future__ import annotations

from typing import ClassVar

import pytest

from opnav.core.kinds import KINDS
from opnav.core.registry import BUILTIN_COMPONENTS, build_registry
from opnav.testing import (
    Bench,
    Conformance,
    EvaluatorConformance,
    LearnerConformance,
    SelectorConformance,
    SensorConformance,
    StateEditorConformance,
    TendencyConformance,
    WorldConformance,
)

BUILTINS = build_registry(load_entry_points=False)


class TestArena(WorldConformance):
    component = "arena"


class TestArenaOpen(WorldConformance):
    component = "arena"
    options: ClassVar = {"scenario": "open"}


DIFF: dict = {"drive": "diff", "max_speed": 0.5, "max_turn_rate_deg": 90.0, "max_accel": 1.0}


class TestArenaDifferentialDrive(WorldConformance):
    component = "arena"
    options: ClassVar = {"scenario": "dense", **DIFF, "continuous": True}


class TestArenaPymunkDynamics(WorldConformance):
    component = "arena"
    options: ClassVar = {"scenario": "dense", **DIFF, "continuous": True, "dynamics": "pymunk"}


#: Moving obstacles of each motion, on the paper's arena: one comes at the robot from ahead of its start (2, 2) m.
MOVERS: tuple = (
    {"radius": 0.4, "speed": 0.6, "start": [3.5, 1.2], "heading_deg": 150.0},
    {"radius": 0.3, "speed": 0.4, "motion": "loop", "waypoints": [[1.0, 0.8], [5.0, 0.8], [5.0, 1.4], [1.0, 1.4]]},
    {"radius": 0.3, "speed": 0.8, "motion": "ping-pong", "waypoints": [[10.0, 1.0], [13.0, 1.0]]},
)


class TestArenaMovers(WorldConformance):
    component = "arena"
    options: ClassVar = {"movers": MOVERS, "mover_count": 2}


class TestArenaMoversDifferentialDrive(WorldConformance):
    component = "arena"
    options: ClassVar = {"movers": MOVERS, **DIFF, "continuous": True}


class TestGeneratedMovers(WorldConformance):
    component = "generated"
    options: ClassVar = {"size": [9.0, 7.0], "min_start_goal": 4.0, "mover_count": 3, "redraw": "round"}


class TestGeneratedCylinders(WorldConformance):
    component = "generated"
    options: ClassVar = {"shapes": ["cylinder"], "sizes": [0.15, 0.3], "density": 0.05, **DIFF}


class TestGeneratedRandom(WorldConformance):
    component = "generated"
    options: ClassVar = {"size": [9.0, 7.0], "min_start_goal": 4.0}


class TestGeneratedMaze(WorldConformance):
    component = "generated"
    options: ClassVar = {"scenario": "maze", "redraw": "round"}


class TestGeneratedRooms(WorldConformance):
    component = "generated"
    options: ClassVar = {"scenario": "rooms"}


class TestGeneratedCells(WorldConformance):
    component = "generated"
    options: ClassVar = {"scenario": "cells", "mix": ["cells", "maze"], "redraw": "round"}


class TestSonar16(SensorConformance):
    component = "sonar-16"


class TestSonar16Noisy(SensorConformance):
    component = "sonar-16"
    options: ClassVar = {"range_noise": 0.05, "dropout": 0.1, "angle_jitter_deg": 2.0}


class TestLidar(SensorConformance):
    component = "lidar"
    options: ClassVar = {"beams": 90, "fov_deg": 270.0, "resolution": 0.01}


class TestLidarNoisy(SensorConformance):
    component = "lidar"
    options: ClassVar = {"range_noise": 0.02, "dropout": 0.05, "angle_jitter_deg": 0.5}
    bench: ClassVar = Bench(world=(BUILTINS.get("world", "arena").spec, {"scenario": "dense"}))


class TestTable1(StateEditorConformance):
    component = "table1"


class TestTable1Signed(StateEditorConformance):
    component = "table1-signed"


class TestTable1Blocked(StateEditorConformance):
    component = "table1-blocked"


class TestTable1PrevAction(StateEditorConformance):
    component = "table1-prev-action"


class TestEntropy(TendencyConformance):
    component = "entropy"


class TestNoTendency(TendencyConformance):
    component = "none"


class TestPaperEvaluator(EvaluatorConformance):
    component = "paper"


class TestProgressEvaluator(EvaluatorConformance):
    component = "progress"


class TestRouteEvaluator(EvaluatorConformance):
    component = "route"
    bench: ClassVar = Bench(world=(BUILTINS.get("world", "arena").spec, {"scenario": "u-trap"}))


class TestSigmoidQ(LearnerConformance):
    component = "sigmoid-q"


class TestSigmoidQSolve(LearnerConformance):
    component = "sigmoid-q"
    options: ClassVar = {"p_next": "solve"}


class TestSigmoidQReplay(LearnerConformance):
    component = "sigmoid-q-replay"


class TestQLearning(LearnerConformance):
    component = "q-learning"


class TestApf(LearnerConformance):
    component = "apf"


class TestApfEscape(LearnerConformance):
    component = "apf-escape"


class TestPlanner(LearnerConformance):
    component = "planner"
    bench: ClassVar = Bench(world=(BUILTINS.get("world", "arena").spec, {"scenario": "u-trap"}))


class TestDwa(LearnerConformance):
    component = "dwa"
    bench: ClassVar = Bench(
        world=(BUILTINS.get("world", "arena").spec, {"scenario": "open", **DIFF}),
        sensor=(BUILTINS.get("sensor", "lidar").spec, {"beams": 36, "min_range": 0.0, "max_range": 4.0}),
    )


class TestNeuralQ(LearnerConformance):
    component = "neural-q"
    requires_modules = ("torch",)


class TestActorCritic(LearnerConformance):
    component = "actor-critic"
    requires_modules = ("torch",)


class TestActorCriticMemory(LearnerConformance):
    component = "actor-critic"
    options: ClassVar = {"frames": 3, "normalize_observations": True, "scale_rewards": True, "rollout_steps": 32}
    requires_modules = ("torch",)


class TestActorCriticMirror(LearnerConformance):
    component = "actor-critic"
    options: ClassVar = {"mirror": True, "frames": 2, "normalize_observations": True, "rollout_steps": 32}
    requires_modules = ("torch",)


class TestBoltzmann(SelectorConformance):
    component = "boltzmann"
    limit_options: ClassVar = {"t0": 1e-6}


class TestGreedy(SelectorConformance):
    component = "greedy"


class TestGreedyUnblocked(SelectorConformance):
    component = "greedy-unblocked"


class TestEpsilonGreedy(SelectorConformance):
    component = "epsilon-greedy"
    limit_options: ClassVar = {"epsilon": 0.0}


class TestRandom(SelectorConformance):
    component = "random"


class TestSample(SelectorConformance):
    component = "sample"


class TestSampleEscape(SelectorConformance):
    component = "sample-escape"


class TestSampleEscapeShielded(SelectorConformance):
    component = "sample-escape-shielded"


class TestSampleEscapeLookahead(SelectorConformance):
    component = "sample-escape-lookahead"


def _conformance_classes() -> list[type[Conformance]]:
    return [
        c
        for c in globals().values()
        if isinstance(c, type) and issubclass(c, Conformance) and "component" in c.__dict__
    ]


def test_every_builtin_has_a_conformance_test() -> None:
    covered = {(c.kind, c.component) for c in _conformance_classes()}
    missing = [
        f"{kind} '{name}'"
        for kind in KINDS
        for name in BUILTINS.names(kind)
        if BUILTINS.get(kind, name).plugin in BUILTIN_COMPONENTS and (kind, name) not in covered
    ]
    assert not missing, f"built-in components without a conformance class in {__name__}: {', '.join(missing)}"


@pytest.mark.parametrize("cls", _conformance_classes(), ids=lambda c: c.__name__)
def test_every_conformance_class_names_a_builtin(cls: type[Conformance]) -> None:
    assert cls.component in BUILTINS.names(cls.kind), f"{cls.__name__}: no built-in {cls.kind} '{cls.component}'"
