"""The tendency-cell checks (`TendencyCell`): rounds end in finite statistics and valid deletions."""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np

from opnav.core.interfaces import TendencyReport
from opnav.core.types import Percept
from opnav.testing.checks.framework import (
    check,
    exercise,
    fail,
    finite,
)
from opnav.testing.rig import Rig, Subject, walk


def _tendency_rounds(rig: Rig, rounds: int = 7) -> list[TendencyReport]:
    """Rounds over a walk's states, with a policy peaked on odd states and uniform on even ones
    (so a pruning cell has states at maximum entropy to delete)."""
    cell, editor = rig.subject, rig.parts["state_editor"]
    n = rig.world.n_actions
    peaked = np.full(n, 0.1 / max(n - 1, 1))
    peaked[0] = 0.9 if n > 1 else 1.0

    def policy(states: Sequence[int], percepts: Sequence[Percept | None]) -> np.ndarray:
        return np.array([peaked if s % 2 else np.full(n, 1.0 / n) for s in states]).reshape(len(states), n)

    steps = walk(rig.world, rig.sensor, 60)
    reports = []
    for r in range(rounds):
        cell.begin_round()
        for s in steps[r * 5 :] + steps[: r * 5]:
            cell.observe(editor.encode(s.after), s.after)
        reports.append(cell.end_round(policy))
    return reports


def _report_row(report: TendencyReport) -> np.ndarray:
    stats = [float("nan") if v is None else float(v) for _, v in sorted(report.stats.items())]
    return np.asarray([*stats, -1.0, *map(float, report.deleted)])


@exercise("tendency")
def exercise_tendency(rig: Rig) -> list[np.ndarray]:
    return [_report_row(r) for r in _tendency_rounds(rig)]


@check("rounds", "tendency")
def check_tendency_rounds(subject: Subject) -> None:
    """Rounds end in a TendencyReport of finite statistics, deleting only valid states."""
    rig = subject.build()
    n = rig.parts["state_editor"].n_states
    for i, report in enumerate(_tendency_rounds(rig), 1):
        if not isinstance(report, TendencyReport):
            fail(f"round {i}: end_round() returned {type(report).__name__}, not a TendencyReport")
        for key, value in report.stats.items():
            if not isinstance(key, str) or not (value is None or finite(value) or isinstance(value, bool)):
                fail(f"round {i}: statistic {key!r} = {value!r} is not a finite number or None")
        for state in report.deleted:
            if not (isinstance(state, numbers.Integral) and 0 <= state < n):
                fail(f"round {i}: deleted state {state!r} is outside [0, {n})")
