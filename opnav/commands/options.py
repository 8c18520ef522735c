"""Parameter types and option groups shared by the commands."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import click

from opnav.core.kinds import KINDS


class Pair(click.ParamType):
    """An ``X,Y`` option: two finite numbers of type `cast` (float metres, or int cells)."""

    name = "X,Y"

    def __init__(self, cast: type = float, unit: str = "metres") -> None:
        self.cast, self.unit = cast, unit

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> tuple:
        if isinstance(value, tuple):
            return value
        parts = str(value).split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            pair = tuple(self.cast(p) for p in parts)
        except ValueError:
            self.fail(f"expected X,Y in {self.unit}, got {value!r}", param, ctx)
        if not all(math.isfinite(v) for v in pair):
            self.fail(f"expected finite X,Y, got {value!r}", param, ctx)
        return pair


class GeneratedHelp(click.Option):
    """An option whose help is written by `generate` when it is shown, from the constant or
    list it quotes, so the text cannot drift from the code; the module holding that constant
    is imported only then, not by every command line (`opnav --help` imports no numpy)."""

    def __init__(self, *args: Any, generate: Callable[[], str], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.generate = generate

    def get_help_record(self, ctx: click.Context) -> tuple[str, str] | None:
        self.help = self.generate()
        return super().get_help_record(ctx)


def slot_options(fn):
    """One `--<slot>` flag per slot of Fig. 2."""
    for slot, kind in reversed(KINDS.items()):
        flag = "--" + slot.replace("_", "-")
        fn = click.option(flag, slot, default=None, metavar="NAME", help=f"{kind.label} component")(fn)
    return fn


def json_option(fn):
    """`--json`: the command's result as one JSON document on stdout instead of tables."""
    return click.option("--json", "as_json", is_flag=True, help="Print the result as JSON instead of tables.")(fn)


def override_option(help: str):
    """`-o/--option KEY=VALUE`, repeatable, into the parameter `overrides`."""
    return click.option("-o", "--option", "overrides", multiple=True, metavar="KEY=VALUE", help=help)


SEEDS_HELP = "Run these seeds, e.g. 0-19 or 0,3,5-7 (one number: that seed alone)."


def seed_options(count_help: str):
    """`--seeds RANGES` (the seeds themselves, as `opnav run --seeds`) and `--seed-count N`
    (seeds 0..N-1), into the parameters `seed_list` and `seed_count` (`chosen_seeds`)."""

    def add(fn):
        fn = click.option("--seed-count", type=click.IntRange(min=1), default=None, help=count_help)(fn)
        return click.option("--seeds", "seed_list", default=None, metavar="RANGES", help=SEEDS_HELP)(fn)

    return add


def chosen_seeds(seed_list: str | None, seed_count: int | None, first: int = 0) -> Sequence[int] | None:
    """The seeds of `seed_options`: `--seeds` parsed (`opnav.core.lockstep.parse_seeds`), else
    `range(first, first + seed_count)`, else None. `--seeds N`, which counted seeds in
    these commands before, is refused in one line naming both new spellings."""
    from opnav.core.errors import ConfigError
    from opnav.core.lockstep import parse_seeds

    if seed_list is None:
        return None if seed_count is None else range(first, first + seed_count)
    if seed_count is not None:
        raise ConfigError("--seeds: give --seeds or --seed-count, not both")
    text = seed_list.strip()
    if text.isdigit():
        n = int(text)
        raise ConfigError(
            f"--seeds {text}: one number no longer counts seeds; write --seed-count {text} for seeds "
            f"0-{max(n - 1, 0)}, or --seeds {n}-{n} for seed {n} alone"
        )
    return parse_seeds(seed_list)
