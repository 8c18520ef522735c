"""The slots of the paper's Fig. 2 and their default components (no heavy imports: the CLI
builds its flags from them at start-up)."""

from __future__ import annotations

#: slot -> component kind, in the data-flow order of Fig. 2 (also the seed-stream order).
SLOTS: dict[str, str] = {
    "world": "world",
    "sensor": "sensor",
    "state_editor": "state-editor",
    "tendency": "tendency",
    "evaluator": "evaluator",
    "learner": "learner",
    "selector": "selector",
}

DEFAULTS: dict[str, str] = {
    "world": "arena",
    "sensor": "sonar-16",
    "state_editor": "table1",
    "tendency": "entropy",
    "evaluator": "paper",
    "learner": "sigmoid-q",
    "selector": "boltzmann",
}
