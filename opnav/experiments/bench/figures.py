"""What the benchmark prints: each figure, and the targets that judge some of them.

The targets are one table (`TARGETS`): the figure each judges, the bound and its unit. A
figure's verdict is PASS when its value is within the bound, MISS when not, none without a
target or without a value (a comparison whose package is missing).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal


@dataclass
class Figure:
    """One printed figure: its value, and its target when it has one (ok None: no target)."""

    key: str
    label: str
    value: float | None
    unit: str
    target: str = ""
    ok: bool | None = None

    def line(self) -> str:
        value = shown(self.value)
        verdict = {True: "PASS", False: "MISS", None: ""}[self.ok]
        return f"  {self.label:<46} {value:>10} {self.unit:<14} {self.target:<22} {verdict}"


def shown(value: float | None) -> str:
    """A figure's value as printed: three significant digits, whole numbers from 100."""
    return "n/a" if value is None else f"{value:,.3g}" if abs(value) < 100 else f"{value:,.0f}"


def labelled(key: str, label: str, value: float | None, unit: str, why_none: str) -> Figure:
    """The figure, its label saying `why_none` when it has no value (its package is missing,
    it was not measured)."""
    return Figure(key, label if value is not None else f"{label}: {why_none}", value, unit)


def ratio(key: str, label: str, num: float | None, den: float | None) -> Figure:
    """The figure num / den, without a value when either is missing."""
    return Figure(key, label, None if num is None or den is None else num / den, "x")


@dataclass(frozen=True)
class Target:
    """A bound on the figure `key`: at least (`>=`) or at most (`<=`) `threshold` `unit`,
    times the value of the figure `per` when given (a bound relative to another figure)."""

    key: str
    bound: Literal[">=", "<="]
    threshold: float
    unit: str
    per: str | None = None

    @property
    def text(self) -> str:
        gap = "" if self.unit.startswith("x") else " "
        return f"{self.bound} {self.threshold:,g}{gap}{self.unit}"

    def holds(self, value: float, per: float | None = None) -> bool | None:
        """Whether `value` is within the bound (`per`: the value of the figure `self.per`);
        None when the bound is relative and `per` is missing."""
        if self.per is not None and per is None:
            return None
        bound = self.threshold * (1.0 if per is None else per)
        return value >= bound if self.bound == ">=" else value <= bound


TARGETS = (
    Target("reference_over_pipeline", ">=", 2, "x"),
    Target("pipeline_over_cartpole", "<=", 3, "x"),
    Target("irsim_over_pipeline", ">=", 20, "x"),
    Target("map_over_paper", "<=", 2, "x"),
    Target("diff_over_paper", "<=", 1.5, "x"),
    Target("batched_per_s:4", ">=", 1, "x one-by-one", per="one_by_one_per_s"),
    Target("batched_per_s:64", ">=", 200_000, "/core"),
    Target("batched_per_s:256", ">=", 300_000, "/core"),
    Target("fleet_per_s:sigmoid-q", ">=", 10_000, "/CPU s"),
    Target("fleet_per_s:neural-q", ">=", 3_000, "/CPU s"),
    Target("fleet_grid_per_s:sigmoid-q", ">=", 10_000, "/CPU s"),
    Target("fleet_grid_per_s:neural-q", ">=", 3_000, "/CPU s"),
    Target("fleet_grid_per_s:actor-critic", ">=", 3_000, "/CPU s"),
    Target("generated_per_s:64", ">=", 10_000, "/core"),
    Target("sweep_speedup", ">=", 1.8, "x"),
    Target("startup_s", "<=", 0.2, "s"),
    Target("startup_plugins_s", "<=", 0.2, "s"),
    Target("paper_run_peak_mb", "<=", 150, "MB"),
)
"""The performance targets of issues 9, 16, 24, 25 and 27, each on the figure it judges."""


def judge(figures: Sequence[Figure], targets: Sequence[Target] = TARGETS) -> None:
    """Give each figure that has a target its target's text and verdict. A figure its family
    already failed (`ok` False: the paper run imported torch) stays failed."""
    values = {f.key: f.value for f in figures}
    by_key = {t.key: t for t in targets}
    for f in figures:
        target = by_key.get(f.key)
        if target is None:
            continue
        f.target = target.text
        verdict = None if f.value is None else target.holds(f.value, values.get(target.per))
        f.ok = False if f.ok is False else verdict


def against(figures: Sequence[Figure], saved: dict[str, float | None]) -> list[str]:
    """One line per figure: its value, its value in a saved run (`saved`: key -> value, as
    `--json` wrote it) and their ratio, now / then; n/a where either is missing or then is 0."""
    lines = []
    for f in figures:
        then = saved.get(f.key)
        ratio = "n/a" if f.value is None or not then else f"{f.value / then:.3g}x"
        lines.append(f"  {f.label:<46} {shown(f.value):>10} {shown(then):>10} {f.unit:<14} {ratio:>8}")
    return lines
