"""World `generated`: the `arena` on a layout drawn by a generator (`opnav.maps.generate`).

`scenario` picks the generator (`random`, `maze`, `rooms`, `cells`); its options are the
world's. `mix` names the generators the training rounds draw from instead, one drawn
uniformly from the training stream each round.
The world's own random stream is split in two: the layout the world is built with (its
`optimal_length()`, and the one deployed after training) is drawn from one, every training
layout from the other, so the deployed layout is held out from training. With
`redraw = "run"` training and deployment share the built layout, like a fixed world; with
`redraw = "round"` each training round (`begin_round`) draws a fresh layout, start and goal,
never equal to the held-out one, and `begin_deployment` puts the held-out layout back.
`curriculum_from` makes the random world's density (or count) rise linearly over the
training rounds, from its value in round 1 to `density` (`count`) in the last.

Seeds run in lockstep (`opnav run --seeds`) through the arena's batched form, each robot on
its own layout (`opnav.plugins.arena.BatchedArena`).

The learner sees percepts only: nothing of a layout enters its state or its checkpoint.
Generated worlds are not the paper's (docs/worlds.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from opnav.core.errors import WorldError
from opnav.core.hookspecs import hookimpl
from opnav.core.interfaces import BuildContext
from opnav.core.specs import WorldSpec
from opnav.maps.generate import GENERATORS, LayoutOptions
from opnav.maps.scenario import Scenario
from opnav.plugins.arena import Arena, BatchedArena, MemberArenas, RobotConfig, paper_moves_only

Scenarios = Literal["random", "maze", "rooms", "cells"]


class GeneratedConfig(RobotConfig, LayoutOptions):
    scenario: Scenarios = Field(
        "random", description="generator: random polygons, a maze, rooms with doorways or random cells (docs/worlds.md)"
    )
    mix: tuple[Scenarios, ...] = Field(
        (),
        description=(
            "redraw = 'round': each training round's generator, drawn from these alike (empty: scenario's); the "
            "held-out layout stays scenario's"
        ),
    )
    redraw: Literal["run", "round"] = Field(
        "run",
        description=(
            "run: one layout for training and deployment; round: a fresh layout, start and goal every training "
            "round, then deployment on the held-out layout"
        ),
    )
    curriculum_from: float | None = Field(
        None,
        ge=0,
        description=(
            "random, redraw = 'round': density (count, when count is set) of round 1, rising linearly to "
            "density (count) by the last round"
        ),
    )

    @model_validator(mode="after")
    def _check_curriculum(self) -> GeneratedConfig:
        if self.mix and self.redraw != "round":
            raise ValueError("mix needs redraw = 'round' (it draws each training round's generator)")
        if self.curriculum_from is not None:
            if self.scenario != "random" or self.redraw != "round":
                raise ValueError("curriculum_from needs scenario = 'random' and redraw = 'round'")
            if self.mix:
                raise ValueError("curriculum_from raises the random world's density: drop mix, or curriculum_from")
            if self.count is None and self.curriculum_from >= 1:
                raise ValueError(
                    f"curriculum_from is a density below 1 when count is not set (got {self.curriculum_from})"
                )
        return self


class GeneratedWorld(Arena):
    """An arena whose layout is drawn by `config.scenario`'s generator (see the module doc)."""

    def __init__(self, config: GeneratedConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.generate = GENERATORS[config.scenario]
        held_out, self.training = rng.spawn(2)
        # a third stream, apart from the layouts', so that movers leave every layout as it was
        (movers,) = rng.spawn(1)
        self.held_out = self.generate(config, held_out, config.robot_radius)
        """The layout built with, and deployed after training."""
        super().__init__(self.held_out, config, rng=movers if config.mover_count else None)
        self.held_out_movers = () if self.movers is None else self.movers.movers
        """The movers of the held-out layout, put back with it (`begin_deployment`)."""

    def round_options(self, index: int, rounds: int) -> LayoutOptions:
        """The options of training round `index` of `rounds`: the curriculum's density (or
        count) `curriculum_from + (final - curriculum_from) * (index - 1) / (rounds - 1)`."""
        c = self.config
        if c.curriculum_from is None:
            return c
        share = (index - 1) / (rounds - 1) if rounds > 1 else 1.0
        if c.count is not None:
            return c.model_copy(update={"count": round(c.curriculum_from + (c.count - c.curriculum_from) * share)})
        return c.model_copy(update={"density": c.curriculum_from + (c.density - c.curriculum_from) * share})

    def begin_round(self, index: int, rounds: int) -> None:
        """With `redraw = "round"`, lay out a fresh training layout (never the held-out one)."""
        if self.config.redraw != "round":
            return
        options, mix = self.round_options(index, rounds), self.config.mix
        generate = GENERATORS[mix[int(self.training.integers(len(mix)))]] if mix else self.generate
        for _ in range(options.tries):
            scenario = generate(options, self.training, self.robot_radius)
            if not _same_layout(scenario, self.held_out):
                self.lay_out(scenario)
                return
        raise WorldError(f"world: every layout drawn for round {index} was the held-out one; enlarge world.size")

    def begin_deployment(self) -> None:
        if self.scenario is not self.held_out:
            self.lay_out(self.held_out, self.held_out_movers)

    @classmethod
    def batched(cls, members: Sequence[Arena]) -> BatchedArena | MemberArenas | None:
        """The arena's batched form, each robot on its member's own layout (taken up again
        when a member lays out a new one); None unless every member is this class with the
        same robot. With a differential drive, movers or dynamics, each member steps itself
        (`MemberArenas`)."""
        if cls is not GeneratedWorld:
            return None
        if not paper_moves_only(members):
            return MemberArenas(members)
        return BatchedArena(members) if len({m.robot_options() for m in members}) == 1 else None


def _same_layout(a: Scenario, b: Scenario) -> bool:
    return (a.obstacles, a.start, a.goal, a.size) == (b.obstacles, b.start, b.goal, b.size)


def build_generated(config: GeneratedConfig, context: BuildContext) -> GeneratedWorld:
    return GeneratedWorld(config, context.rng)


@hookimpl
def opnav_register_worlds():
    return [
        WorldSpec(
            name="generated",
            factory=build_generated,
            config=GeneratedConfig,
            summary="the arena on a drawn layout (random polygons, maze, rooms), optionally redrawn every round",
        )
    ]
