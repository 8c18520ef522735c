"""Learning core `q-learning`: textbook tabular Q-learning with a constant rate.

Q(s, a) <- (1 - alpha) Q(s, a) + alpha [V + eta max_a' Q(s', a')] -- eq. 7 with gamma(p)
replaced by a constant, the reference point for the paper's eq. 8.
"""

from __future__ import annotations

from pydantic import Field

from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import ActionSelector
from opnav.core.specs import ComponentConfig, LearnerSpec
from opnav.core.types import Transition
from opnav.plugins.tabular import TabularCore


class QLearningConfig(ComponentConfig):
    alpha: float = Field(0.5, gt=0, le=1, description="constant learning rate (0.5: eq. 8's neutral rate)")
    eta: float = Field(0.14, ge=0, lt=1, description="discount factor, as the paper's eta")
    q_init: float = Field(0.0, description="initial Q")


class QLearning(TabularCore):
    def __init__(self, n_states: int, n_actions: int, c: QLearningConfig) -> None:
        super().__init__(n_states, n_actions, c.q_init)
        self.alpha, self.eta = c.alpha, c.eta

    def update(self, t: Transition, selector: ActionSelector) -> float:
        old = self.q[t.state, t.action]
        new = old + self.alpha * (self.target(t.value, t.next_state, t.done, self.eta) - old)
        self.q[t.state, t.action] = new
        return abs(new - old)


@hookimpl
def opnav_register_learners():
    return [
        LearnerSpec(
            name="q-learning",
            factory=lambda c, ctx: QLearning(ctx.n_states, ctx.n_actions, c),
            config=QLearningConfig,
            summary="textbook tabular Q-learning, constant rate (reference for eq. 8)",
        )
    ]
