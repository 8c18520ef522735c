"""Action selectors `greedy`, `epsilon-greedy` and `random`: the usual reference points.

`greedy` takes the best action (ties broken at random) and is used for evaluation;
`epsilon-greedy` explores uniformly with probability epsilon, which decays geometrically
to a floor; `random` ignores the values (the "better than random" baseline).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector, SelectorContext
from opnav.core.specs import ComponentConfig, NoOptions, SelectorSpec
from opnav.plugins.boltzmann import draw


def argmax_set(values: np.ndarray) -> np.ndarray:
    """Uniform probabilities over the maxima of the last axis."""
    values = np.asarray(values, dtype=float)
    best = values == values.max(axis=-1, keepdims=True)
    return best / best.sum(axis=-1, keepdims=True)


class Greedy(ActionSelector):
    greedy_limit = True

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        return argmax_set(values)

    def select(self, values: np.ndarray) -> int:
        return draw(self.rng, self.probabilities(values).tolist())


class EpsilonGreedyConfig(ComponentConfig):
    epsilon: float = Field(0.1, ge=0, le=1, description="initial exploration probability")
    decay: float = Field(1.0, gt=0, le=1, description="epsilon is multiplied by this after each selection")
    epsilon_min: float = Field(0.0, ge=0, le=1, description="exploration floor")


class EpsilonGreedy(Greedy):
    greedy_limit = True

    def __init__(self, config: EpsilonGreedyConfig, rng: np.random.Generator) -> None:
        super().__init__(rng)
        self.epsilon, self.decay, self.floor = config.epsilon, config.decay, config.epsilon_min

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        n = np.shape(values)[-1]
        return (1.0 - self.epsilon) * argmax_set(values) + self.epsilon / n

    def select(self, values: np.ndarray) -> int:
        action = draw(self.rng, self.probabilities(values).tolist())
        self.epsilon = max(self.floor, self.epsilon * self.decay)
        return action

    def report(self) -> dict[str, float]:
        return {"epsilon": round(self.epsilon, 9)}


class Uniform(ActionSelector):
    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        return np.full(values.shape, 1.0 / values.shape[-1])

    def select(self, values: np.ndarray) -> int:
        return int(self.rng.integers(np.shape(values)[-1]))


def build_greedy(config: NoOptions, context: SelectorContext) -> Greedy:
    return Greedy(context.rng)


def build_epsilon_greedy(config: EpsilonGreedyConfig, context: SelectorContext) -> EpsilonGreedy:
    return EpsilonGreedy(config, context.rng)


def build_random(config: NoOptions, context: SelectorContext) -> Uniform:
    return Uniform(context.rng)


@hookimpl
def opnav_register_selectors():
    return [
        SelectorSpec(
            name="greedy", factory=build_greedy, config=NoOptions, summary="argmax, ties at random (evaluation)"
        ),
        SelectorSpec(
            name="epsilon-greedy",
            factory=build_epsilon_greedy,
            config=EpsilonGreedyConfig,
            summary="argmax, uniform exploration with probability epsilon (geometric decay to a floor)",
        ),
        SelectorSpec(
            name="random",
            factory=build_random,
            config=NoOptions,
            summary="uniform over actions, ignores values (baseline)",
        ),
    ]
