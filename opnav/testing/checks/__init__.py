"""The conformance checks, one module per kind of component beside the framework.

A plugin author opens the module of their kind (`world.py`, `sensor.py`, `state_editor.py`,
`tendency.py`, `evaluator.py`, `learner.py`, `selector.py`) to read exactly the contract its
components are held to; `common.py` holds the checks of every kind (spec, build,
determinism, RNG isolation) and `batched.py` the batched-form check of every kind.
Importing this package registers them all.
"""

from opnav.testing.checks import (  # noqa: F401 - importing a kind's module registers its checks
    batched,
    common,
    evaluator,
    learner,
    selector,
    sensor,
    state_editor,
    tendency,
    world,
)
