"""The one way every command prints a number: metres and seconds with their unit, rates and
ratios to two places, so a run's summary and the tables of `compare` and `eval` agree."""

from __future__ import annotations

from typing import Any


def metres(v: Any) -> str:
    """A length: `10.37 m`; `-` when there is none (nothing was evaluated)."""
    return "-" if v is None else f"{v:.2f} m"


def seconds(v: float) -> str:
    """A duration: `6.7 s`."""
    return f"{v:.1f} s"


def fraction(v: Any) -> str:
    """A rate, a ratio or an SPL in [0, 1]: `0.67`; `-` when there is none."""
    return "-" if v is None else f"{v:.2f}"


def per_second(v: Any) -> str:
    """A throughput: `12,345 steps/s`; `- steps/s` for a run that took no time."""
    return f"{'-' if v is None else format(v, ',.0f')} steps/s"
