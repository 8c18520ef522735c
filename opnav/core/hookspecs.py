"""The hooks a plugin may implement, grouped by lifecycle.

Registration hooks return a list of spec dataclasses (see `opnav.core.specs`); a plugin
implements only the ones it needs, and may take fewer arguments than the spec.
There is deliberately no per-step hook: a pluggy call costs about a microsecond, more than
a whole tabular update.
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("opnav")
hookimpl = pluggy.HookimplMarker("opnav")

# ---------------------------------------------------------------- components (Fig. 2)


@hookspec
def opnav_register_worlds():
    """Return a list of `WorldSpec`: environments the robot moves in."""


@hookspec
def opnav_register_sensors():
    """Return a list of `SensorSpec`: sensing models turning a world into a `Percept`."""


@hookspec
def opnav_register_state_editors():
    """Return a list of `StateEditorSpec`: percept -> discrete state (Sec. III-A)."""


@hookspec
def opnav_register_tendencies():
    """Return a list of `TendencySpec`: tendency cells tracking state entropy (Sec. III-C)."""


@hookspec
def opnav_register_evaluators():
    """Return a list of `EvaluatorSpec`: evaluation signals V from two percepts (eq. 2-6)."""


@hookspec
def opnav_register_learners():
    """Return a list of `LearnerSpec`: learning cores giving action values (eq. 7-8)."""


@hookspec
def opnav_register_selectors():
    """Return a list of `SelectorSpec`: action selectors over action values (eq. 9)."""


# ---------------------------------------------------------------- command line


@hookspec
def opnav_register_commands(cli):
    """Add click commands to the `opnav` group `cli`."""


# ---------------------------------------------------------------- run lifecycle


@hookspec
def opnav_run_start(run):
    """Called once the components of `run` (an `opnav.core.runner.RunContext`) are built.

    `run.run_dir` is None for runs kept in memory (sweep workers)."""


@hookspec
def opnav_episode_end(run, stats):
    """Called after each episode with its `EpisodeStats`."""


@hookspec
def opnav_run_end(run, summary):
    """Called when a run ends, complete or interrupted, with its summary dict."""
