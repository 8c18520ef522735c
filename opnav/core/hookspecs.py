"""The hooks a plugin may implement, grouped by lifecycle.

Registration hooks return a list of spec dataclasses (see `opnav.core.specs`); a plugin
implements only the ones it needs, and may take fewer arguments than the spec.
There is deliberately no per-step hook: a pluggy call costs about a microsecond, more than
a whole tabular update.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:  # annotations only: the hooks module imports nothing of opnav at run time
    import click

    from opnav.core.runner import Outcome, RunContext
    from opnav.core.specs import (
        EvaluatorSpec,
        LearnerSpec,
        SelectorSpec,
        SensorSpec,
        StateEditorSpec,
        TendencySpec,
        WorldSpec,
    )
    from opnav.core.types import EpisodeStats

hookspec = pluggy.HookspecMarker("opnav")
hookimpl = pluggy.HookimplMarker("opnav")

# ---------------------------------------------------------------- components (Fig. 2)


@hookspec
def opnav_register_worlds() -> list[WorldSpec]:
    """Return a list of `WorldSpec`: environments the robot moves in."""


@hookspec
def opnav_register_sensors() -> list[SensorSpec]:
    """Return a list of `SensorSpec`: sensing models turning a world into a `Percept`."""


@hookspec
def opnav_register_state_editors() -> list[StateEditorSpec]:
    """Return a list of `StateEditorSpec`: percept -> discrete state (Sec. III-A)."""


@hookspec
def opnav_register_tendencies() -> list[TendencySpec]:
    """Return a list of `TendencySpec`: tendency cells tracking state entropy (Sec. III-C)."""


@hookspec
def opnav_register_evaluators() -> list[EvaluatorSpec]:
    """Return a list of `EvaluatorSpec`: evaluation signals V from two percepts (eq. 2-6)."""


@hookspec
def opnav_register_learners() -> list[LearnerSpec]:
    """Return a list of `LearnerSpec`: learning cores giving action values (eq. 7-8)."""


@hookspec
def opnav_register_selectors() -> list[SelectorSpec]:
    """Return a list of `SelectorSpec`: action selectors over action values (eq. 9)."""


# ---------------------------------------------------------------- command line


@hookspec
def opnav_register_commands(cli: click.Group) -> None:
    """Add click commands to the `opnav` group `cli`."""


# ---------------------------------------------------------------- run lifecycle


@hookspec
def opnav_run_start(run: RunContext) -> None:
    """Called once the components of `run` (an `opnav.core.runner.RunContext`) are built.

    `run.run_dir` is None for runs kept in memory (sweep workers)."""


@hookspec
def opnav_episode_end(run: RunContext, stats: EpisodeStats) -> None:
    """Called after each episode with its `EpisodeStats`."""


@hookspec
def opnav_run_end(run: RunContext, outcome: Outcome) -> None:
    """Called when a run ends, complete or interrupted, with its `Outcome` (episodes,
    trajectories, `summary` dict, checkpoint; `outcome.complete` says whether it finished)."""
