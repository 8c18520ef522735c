"""Every built-in component passes the conformance kit, and a meta-test keeps it that way:
a built-in registered without a class here fails `test_every_builtin_has_a_conformance_test`."""

from __future__ import annotations

from typing import ClassVar

import pytest

from opnav.core.registry import build_registry
from opnav.core.specs import KINDS
from opnav.core.registry import BUILTIN_COMPONENTS
from opnav.testing import (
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
    kind_name = "arena"


class TestArenaOpen(WorldConformance):
    kind_name = "arena"
    options: ClassVar = {"scenario": "open"}


class TestSonar16(SensorConformance):
    kind_name = "sonar-16"


class TestTable1(StateEditorConformance):
    kind_name = "table1"


class TestTable1Signed(StateEditorConformance):
    kind_name = "table1-signed"


class TestEntropy(TendencyConformance):
    kind_name = "entropy"


class TestNoTendency(TendencyConformance):
    kind_name = "none"


class TestPaperEvaluator(EvaluatorConformance):
    kind_name = "paper"


class TestProgressEvaluator(EvaluatorConformance):
    kind_name = "progress"


class TestSigmoidQ(LearnerConformance):
    kind_name = "sigmoid-q"


class TestSigmoidQSolve(LearnerConformance):
    kind_name = "sigmoid-q"
    options: ClassVar = {"p_next": "solve"}


class TestQLearning(LearnerConformance):
    kind_name = "q-learning"


class TestApf(LearnerConformance):
    kind_name = "apf"


class TestApfEscape(LearnerConformance):
    kind_name = "apf-escape"


class TestNeuralQ(LearnerConformance):
    kind_name = "neural-q"
    requires_modules = ("torch",)


class TestBoltzmann(SelectorConformance):
    kind_name = "boltzmann"
    limit_options: ClassVar = {"t0": 1e-6}


class TestGreedy(SelectorConformance):
    kind_name = "greedy"


class TestEpsilonGreedy(SelectorConformance):
    kind_name = "epsilon-greedy"
    limit_options: ClassVar = {"epsilon": 0.0}


class TestRandom(SelectorConformance):
    kind_name = "random"


def _conformance_classes() -> list[type[Conformance]]:
    return [c for c in globals().values() if isinstance(c, type) and issubclass(c, Conformance) and "kind_name" in c.__dict__]


def test_every_builtin_has_a_conformance_test() -> None:
    covered = {(c.kind, c.kind_name) for c in _conformance_classes()}
    missing = [
        f"{kind} '{name}'"
        for kind in KINDS
        for name in BUILTINS.names(kind)
        if BUILTINS.get(kind, name).plugin in BUILTIN_COMPONENTS and (kind, name) not in covered
    ]
    assert not missing, f"built-in components without a conformance class in {__name__}: {', '.join(missing)}"


@pytest.mark.parametrize("cls", _conformance_classes(), ids=lambda c: c.__name__)
def test_every_conformance_class_names_a_builtin(cls: type[Conformance]) -> None:
    assert cls.kind_name in BUILTINS.names(cls.kind), f"{cls.__name__}: no built-in {cls.kind} '{cls.kind_name}'"
