"""The Q table shared by the tabular learning cores (`sigmoid-q`, `q-learning`)."""

from __future__ import annotations

import numpy as np

from opnav.core.interfaces import LearningCore
from opnav.core.types import Percept


class TabularCore(LearningCore):
    """Q(s, a) in an (n_states, n_actions) array, initialised to `q_init` (Step 1)."""

    def __init__(self, n_states: int, n_actions: int, q_init: float) -> None:
        self.q_init = q_init
        self.q = np.full((n_states, n_actions), float(q_init))

    def values(self, state: int, percept: Percept | None = None) -> np.ndarray:
        return self.q[state]

    def target(self, value: float, next_state: int, done: bool, eta: float) -> float:
        """V_t + eta * max_a Q(s(t+1), a); a terminal state has no future."""
        return value if done else value + eta * max(self.q[next_state].tolist())

    def forget(self, state: int) -> None:
        self.q[state] = self.q_init

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"q": self.q.copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        q = np.asarray(state["q"], dtype=float)
        if q.shape != self.q.shape:
            raise ValueError(f"checkpoint Q table has shape {q.shape}, expected {self.q.shape}")
        self.q = q.copy()
