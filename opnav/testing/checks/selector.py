"""The action-selector checks (`ActionSelector`): valid probabilities, valid draws, the greedy limit."""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from opnav.core.interfaces import ActionSelector
from opnav.testing.checks.framework import (
    NotApplicable,
    check,
    exercise,
    fail,
)
from opnav.testing.rig import KIT_SEED, Rig, Subject


def _value_vectors(n: int, count: int, seed: int = KIT_SEED) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.normal(0.0, 1.0, n) for _ in range(count)]


@exercise("selector")
def exercise_selector(rig: Rig) -> list[np.ndarray]:
    sel = rig.subject
    out = []
    for v in _value_vectors(rig.world.n_actions, 200):
        out.append(np.asarray(sel.probabilities(v), dtype=float))
        out.append(np.asarray([sel.select(v)], dtype=float))
    return out


_EDGE_CASES: dict[str, Callable[[int], np.ndarray]] = {
    "all zero (a tie)": lambda n: np.zeros(n),
    "all equal (a tie)": lambda n: np.full(n, 3.5),
    "a tie at the maximum": lambda n: np.r_[1.0, 1.0, np.zeros(n - 2)] if n > 1 else np.ones(1),
    "huge (1e6)": lambda n: np.r_[1e6, -1e6, np.linspace(-1e6, 1e6 - 1.0, n - 2)][:n],
    "all huge (1e6)": lambda n: np.full(n, 1e6),
    "tiny (1e-300)": lambda n: np.r_[1e-300, -1e-300, np.full(n - 2, 5e-324)][:n],
    "negative": lambda n: -np.arange(1.0, n + 1.0),
}


def _check_distribution(sel: ActionSelector, when: str, n: int) -> None:
    cases = {name: make(n) for name, make in _EDGE_CASES.items()}
    batch = np.stack(list(cases.values()))
    cases["a batch of every case (2-D)"] = batch
    for name, values in cases.items():
        p = np.asarray(sel.probabilities(values), dtype=float)
        if p.shape != values.shape:
            fail(f"{when}, values {name}: probabilities have shape {p.shape}, expected {values.shape}")
        if not (np.isfinite(p).all() and (p >= 0).all()):
            fail(f"{when}, values {name}: probabilities {p.tolist()} are not finite and >= 0")
        if not np.allclose(p.sum(axis=-1), 1.0, rtol=0, atol=1e-9):
            fail(f"{when}, values {name}: probabilities {p.tolist()} sum to {p.sum(axis=-1).tolist()}, not 1")
        for row_v, row_p in zip(np.atleast_2d(values), np.atleast_2d(p), strict=True):
            for value in np.unique(row_v):
                tied = row_p[row_v == value]
                if np.ptp(tied) > 1e-12:
                    fail(f"{when}, values {name}: tied actions get different probabilities {row_p.tolist()}")
        if values.ndim == 1:
            # The per-step path: a plain list of floats, as the learning cores pass it.
            one = [sel.probability(values.tolist(), a) for a in range(n)]
            if not np.allclose(one, p, rtol=0, atol=1e-12):
                fail(f"{when}, values {name}: probability(values, a) gives {one}, probabilities(values) {p.tolist()}")


@check("probabilities", "selector")
def check_selector_probabilities(subject: Subject) -> None:
    """Probabilities are valid (finite, >= 0, sum to 1, equal for ties, `probability` agreeing
    with `probabilities`) for ties, huge (1e6), tiny (1e-300) and batched values, before and
    after 1000 selections."""
    rig = subject.build()
    sel, n = rig.subject, rig.world.n_actions
    _check_distribution(sel, "before any selection", n)
    for v in _value_vectors(n, 1000):
        sel.select(v)
    _check_distribution(sel, "after 1000 selections", n)


@check("select", "selector")
def check_selector_select(subject: Subject) -> None:
    """select() returns an action index in range, one its probabilities allow."""
    rig = subject.build()
    sel, n = rig.subject, rig.world.n_actions
    vectors = _value_vectors(n, 300) + [make(n) for make in _EDGE_CASES.values()] * 10
    for v in vectors:
        p = np.asarray(sel.probabilities(v), dtype=float)
        a = sel.select(v)
        if not isinstance(a, numbers.Integral) or isinstance(a, bool) or not 0 <= int(a) < n:
            fail(f"select({v.tolist()}) returned {a!r}, not an action index in [0, {n})")
        if p[a] <= 0:
            fail(f"select({v.tolist()}) returned {a}, an action of probability 0 ({p.tolist()})")


@check("greedy_limit", "selector")
def check_selector_greedy_limit(subject: Subject) -> None:
    """A selector claiming greedy_limit is greedy with its limit options (e.g. a tiny temperature).

    Without limit options the claim is checked on the options as given: greedy there passes;
    otherwise the claim cannot be told apart from a selector that needs its limit options,
    and the check is skipped saying so.
    """
    if not subject.build().subject.greedy_limit:
        raise NotApplicable("the selector does not claim a greedy limit (greedy_limit = False)")
    problem = _not_greedy(subject, subject.limit_options or {})
    if problem is None:
        return
    if subject.limit_options is None:
        raise NotApplicable(
            "it claims greedy_limit but is not greedy with its options as given; name the options of its limit "
            "(limit_options / --greedy-limit KEY=VALUE, e.g. a tiny temperature) to check the claim"
        )
    fail(problem)


def _not_greedy(subject: Subject, limit_options: Mapping[str, Any]) -> str | None:
    """Why the selector built with `limit_options` merged in is not greedy, or None."""
    rig = subject.build(extra_options=limit_options)
    sel, n = rig.subject, rig.world.n_actions
    rng = np.random.default_rng(KIT_SEED)
    for _ in range(100):
        # Distinct values 0.1 apart at least, so the argmax is unambiguous.
        v = rng.permutation(n) * 0.1 + rng.uniform(-1.0, 1.0)
        best = int(np.argmax(v))
        p = np.asarray(sel.probabilities(v), dtype=float)
        a = sel.select(v)
        if p[best] < 1.0 - 1e-6 or a != best:
            return (
                f"with options {dict(limit_options)} merged in, values {np.round(v, 3).tolist()} give probabilities "
                f"{np.round(p, 6).tolist()} and select() = {a}: not greedy (argmax {best})"
            )
    return None
