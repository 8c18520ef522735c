"""Action selector `boltzmann`: Boltzmann (softmax) selection with annealing (Sec. III-E, eq. 9).

p(a_k | s) = exp(Q(s, a_k) / T) / sum_a exp(Q(s, a) / T),   T = T0 * t^(-1/phi)

t counts the actions selected so far during training, starting at t = 1 for the first one
(the paper's t = 0 would make T infinite), across rounds: the temperature keeps falling from
one round to the next. T never drops below `t_min`, so probabilities stay defined; as T
tends to 0 the selection tends to argmax (Theorem 1). Computed as a shifted log-sum-exp, so
Q = 1e6 does not overflow. The per-step paths (`select`, `probability`) use plain floats:
for five actions that is several times faster than numpy, with the same numbers.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

import numpy as np
from pydantic import Field

from opnav.core import compiled
from opnav.core.batched import BatchedSelector, Uniforms, exact
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, SelectorContext
from opnav.core.specs import ComponentConfig, SelectorSpec


class BoltzmannConfig(ComponentConfig):
    t0: float = Field(
        1.0, gt=0, description="initial temperature T0 (not given in the paper; see docs/paper-mapping.md)"
    )
    phi: float = Field(2.0, gt=0, description="annealing speed phi: T = T0 t^(-1/phi) (not given in the paper)")
    t_min: float = Field(1e-3, gt=0, description="temperature floor")


def softmax(values: np.ndarray, temperature: float) -> np.ndarray:
    """Eq. 9 over the last axis, stable for any finite values."""
    z = (values - values.max(axis=-1, keepdims=True)) / temperature
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def draw(rng: np.random.Generator, weights: Sequence[float]) -> int:
    """One index drawn with probability proportional to `weights` (one uniform number per draw)."""
    u = rng.random() * sum(weights)
    acc = 0.0
    for i, w in enumerate(weights):
        acc += w
        if u < acc:
            return i
    return len(weights) - 1


if sys.version_info >= (3, 12):

    def row_sums(rows: np.ndarray) -> np.ndarray:
        """Python's `sum` of each row: the total `draw` divides by. Python 3.12 sums floats
        with compensation, so its own `sum` is called."""
        return np.fromiter(map(sum, rows.tolist()), dtype=float, count=len(rows))

else:

    def row_sums(rows: np.ndarray) -> np.ndarray:
        """Python's `sum` of each row: the total `draw` divides by. Before 3.12, `sum` adds
        left to right, as the running sum `cumsum` does."""
        return np.cumsum(rows, axis=1)[:, -1]


def draw_rows(u: np.ndarray, weights: np.ndarray, totals: np.ndarray) -> np.ndarray:
    """`draw` for each row, given its uniform number `u` and its `row_sums` total: the first
    index whose running sum exceeds u * total, else the last."""
    threshold = u * totals
    acc = np.cumsum(weights, axis=1)  # the running sum, added left to right as draw adds it
    above = threshold[:, None] < acc
    return np.where(above.any(axis=1), above.argmax(axis=1), weights.shape[1] - 1)


def _weights(values: Sequence[float], temperature: float) -> list[float]:
    """exp((Q - max Q) / T): eq. 9's numerators, shifted so the largest is 1."""
    m = max(values)
    return [math.exp((v - m) / temperature) for v in values]


class Boltzmann(ActionSelector):
    greedy_limit = True

    def __init__(self, config: BoltzmannConfig, rng: np.random.Generator) -> None:
        self.t0, self.phi, self.t_min = config.t0, config.phi, config.t_min
        self.rng = rng
        self.t = 1
        self.temperature = self.t0
        # The last selection's (temperature, values, their max, weights): eq. 8 asks next for
        # p(t) of that very row, which then costs no exp, and for p(t+1) of the row with one
        # value changed, which costs one when the maximum stays (`probability`).
        self._last: tuple[float, list[float], float, list[float]] | None = None

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        return softmax(np.asarray(values, dtype=float), self.temperature)

    def probability(self, values: Sequence[float], action: int) -> float:
        """Eq. 9's p(action | values), from the last selection's weights where they are exact.

        The weights are exp((Q - max Q) / T). For the selected row itself they are reused;
        for that row with only `values[action]` changed and the same maximum, every other
        weight is the same float, so only the action's own is recomputed: the same list, and
        the same sum, as `_weights` would give."""
        last = self._last
        t = self.temperature
        if last is not None and last[0] == t:
            _, row, top, weights = last
            if row == values:
                return weights[action] / sum(weights)
            if max(values) == top and row[:action] == values[:action] and row[action + 1 :] == values[action + 1 :]:
                weights = weights.copy()
                weights[action] = w = math.exp((values[action] - top) / t)
                return w / sum(weights)
        weights = _weights(values, t)
        return weights[action] / sum(weights)

    def select(self, values: np.ndarray) -> int:
        self.temperature = t = max(self.t_min, self.t0 * self.t ** (-1.0 / self.phi))
        self.t += 1
        vals = values.tolist()
        weights = _weights(vals, t)
        self._last = (t, vals, max(vals), weights)
        return draw(self.rng, weights)

    def report(self) -> dict[str, float]:
        return {"temperature": round(self.temperature, 9)}

    @classmethod
    def batched(cls, members: Sequence[Boltzmann]) -> BatchedBoltzmann | None:
        if cls is not Boltzmann or len({(m.t0, m.phi, m.t_min) for m in members}) != 1:
            return None
        return BatchedBoltzmann(members)

    def final(self, rng: np.random.Generator) -> FinalBoltzmann:
        return FinalBoltzmann(self, rng)


class BatchedBoltzmann(BatchedSelector):
    """`Boltzmann` for many robots: eq. 9 at each robot's temperature T = T0 t^(-1/phi)."""

    def __init__(self, members: Sequence[Boltzmann]) -> None:
        super().__init__(members)
        first = members[0]
        self.t0, self.phi, self.t_min = first.t0, first.phi, first.t_min
        self.t = np.array([m.t for m in members], dtype=np.int64)
        self.temperature = np.array([m.temperature for m in members], dtype=float)
        self.uniforms = Uniforms([m.rng for m in members])
        # The last selection's (ids, values, weights, totals), as `Boltzmann._last`.
        self.last: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def temperatures(self, t: np.ndarray) -> np.ndarray:
        """`select`'s T = max(t_min, T0 t^(-1/phi)) for integer clocks `t`."""
        return np.maximum(self.t_min, self.t0 * exact(pow, t.astype(float), -1.0 / self.phi))

    def select(self, ids: np.ndarray, values: np.ndarray) -> np.ndarray:
        u = self.uniforms.take(ids)
        kernels = _kernels()
        if kernels is None:
            self.temperature[ids] = temperature = self.temperatures(self.t[ids])
            self.t[ids] += 1
            weights = weights_many(values, temperature)
            totals = row_sums(weights)
            actions = draw_rows(u, weights, totals)
        else:
            n, m = values.shape
            weights, totals, actions = np.empty((n, m)), np.empty(n), np.empty(n, np.int64)
            schedule = (self.t0, -1.0 / self.phi, self.t_min)
            kernels[0](ids, self.t, self.temperature, *schedule, values, u, weights, totals, actions)
        self.last = (ids, values, weights, totals)
        return actions

    def probability(self, ids: np.ndarray, values: np.ndarray, actions: np.ndarray) -> np.ndarray:
        last = self.last
        if last is not None and _same(last[0], ids) and _same(last[1], values):
            weights, totals = last[2], last[3]  # the same temperatures too: no select since
            return weights[np.arange(len(ids)), actions] / totals
        kernels = _kernels()
        if kernels is None:
            weights = weights_many(values, self.temperature[ids])
            return weights[np.arange(len(ids)), actions] / row_sums(weights)
        p = np.empty(len(ids))
        kernels[1](values, self.temperature[ids], actions, p)
        return p

    def sync(self, ids: np.ndarray) -> None:
        for k in ids.tolist():
            self.members[k].t = int(self.t[k])
            self.members[k].temperature = float(self.temperature[k])
            self.members[k]._last = None


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two arrays of one shape hold the same numbers (`np.array_equal`)."""
    if a is b:
        return True
    kernels = _kernels()
    if kernels is None or a.shape != b.shape or a.dtype != b.dtype:
        return np.array_equal(a, b)
    return kernels[2](a.reshape(-1), b.reshape(-1))


def _equal_loop(a, b):  # pragma: no cover - compiled
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


def weights_many(values: np.ndarray, temperature: np.ndarray) -> np.ndarray:
    """`_weights` per row: exp((Q - max Q) / T) with each row's temperature, eq. 9's numerators."""
    return exact(math.exp, (values - values.max(axis=1, keepdims=True)) / temperature[:, None])


def _select_loop(
    ids, t, temperature, t0, power, t_min, values, u, weights, totals, actions
):  # pragma: no cover - compiled
    # Boltzmann.select for each robot ids[k]: T = max(t_min, T0 t^power) from its clock t,
    # which advances, the weights exp((Q - max Q) / T) and their sum added left to right,
    # and `draw` with the robot's u.
    n = values.shape[1]
    for k in range(values.shape[0]):
        tk = t0 * float(t[ids[k]]) ** power
        tk = tk if tk > t_min else t_min
        temperature[ids[k]] = tk
        t[ids[k]] += 1
        top = values[k, 0]
        for i in range(1, n):
            if values[k, i] > top:
                top = values[k, i]
        total = 0.0
        for i in range(n):
            w = math.exp((values[k, i] - top) / tk)
            weights[k, i] = w
            total += w
        totals[k] = total
        threshold = u[k] * total
        acc = 0.0
        actions[k] = n - 1
        for i in range(n):
            acc += weights[k, i]
            if threshold < acc:
                actions[k] = i
                break


def _probability_loop(values, temperature, actions, p):  # pragma: no cover - compiled
    # Boltzmann.probability for each robot: its action's weight over the weights' sum.
    n = values.shape[1]
    for k in range(values.shape[0]):
        top = values[k, 0]
        for i in range(1, n):
            if values[k, i] > top:
                top = values[k, i]
        total = 0.0
        mine = 0.0
        for i in range(n):
            w = math.exp((values[k, i] - top) / temperature[k])
            total += w
            if i == actions[k]:
                mine = w
        p[k] = mine / total


#: (_select_loop, _probability_loop, _equal_loop) compiled, or None: without numba, and from
#: Python 3.12 on, whose `sum` of floats compensates (the numpy forms call it).
_kernels = compiled.Kernels(
    globals(), ["_select_loop", "_probability_loop", "_equal_loop"], usable=sys.version_info < (3, 12)
)


class FinalBoltzmann(ActionSelector):
    """Eq. 9 at the temperature its training selector has reached, not annealed further: the
    stochastic policy of the last training round (the paper's Fig. 7(b)), deployed frozen."""

    def __init__(self, training: Boltzmann, rng: np.random.Generator) -> None:
        self.training, self.rng = training, rng

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        return softmax(np.asarray(values, dtype=float), self.training.temperature)

    def select(self, values: np.ndarray) -> int:
        return draw(self.rng, _weights(np.asarray(values, dtype=float).tolist(), self.training.temperature))

    def report(self) -> dict[str, float]:
        return {"temperature": round(self.training.temperature, 9)}


def build_boltzmann(config: BoltzmannConfig, context: SelectorContext) -> Boltzmann:
    return Boltzmann(config, context.rng)


@hookimpl
def opnav_register_selectors():
    return [
        SelectorSpec(
            name="boltzmann",
            factory=build_boltzmann,
            config=BoltzmannConfig,
            summary="eq. 9: softmax over Q at temperature T = T0 t^(-1/phi), annealed per step",
        )
    ]
