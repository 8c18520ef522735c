"""The `opnav` command line (click, rendered with rich).

Errors are one line on stderr: exit status 2 for bad input (`ConfigError`), 1 for other
failures, 130 after Ctrl-C; `--debug` shows the traceback instead.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import click

from opnav.core.slots import SLOTS

_DEBUG = False


class OpnavGroup(click.Group):
    """Adds plugin commands on first use, and turns opnav errors into one-line messages."""

    _plugins_loaded = False

    def _load_plugin_commands(self) -> None:
        if not self._plugins_loaded:
            type(self)._plugins_loaded = True
            from opnav.core.registry import command_plugin_manager

            command_plugin_manager().hook.opnav_register_commands(cli=self)

    def list_commands(self, ctx: click.Context) -> list[str]:
        self._guarded(self._load_plugin_commands)
        return super().list_commands(ctx)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in self.commands:
            self._guarded(self._load_plugin_commands)
        return super().get_command(ctx, name)

    def invoke(self, ctx: click.Context) -> Any:
        return self._guarded(super().invoke, ctx)

    @staticmethod
    def _guarded(fn, *args):
        from opnav.core.errors import OpnavError

        try:
            return fn(*args)
        except OpnavError as exc:
            if _DEBUG:
                raise
            click.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except OSError as exc:  # a full disk, a read-only directory: what was written stays
            if _DEBUG:
                raise
            where = f" ({exc.filename})" if exc.filename else ""
            click.echo(f"error: {exc.strerror or exc}{where}; files already written are kept", err=True)
            sys.exit(1)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)


@click.group(cls=OpnavGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="opnav")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """opnav: learn robot navigation by operant conditioning, one swappable module at a time."""
    global _DEBUG
    _DEBUG = debug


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


def slot_options(fn):
    """One `--<slot>` flag per slot of Fig. 2."""
    for slot in reversed(SLOTS):
        flag = "--" + slot.replace("_", "-")
        fn = click.option(flag, slot, default=None, metavar="NAME", help=f"{SLOTS[slot]} component")(fn)
    return fn


@cli.command()
@slot_options
@click.option("-c", "--config", "config_file", type=click.Path(dir_okay=False), help="TOML run config.")
@click.option("-o", "--option", "overrides", multiple=True, metavar="KEY=VALUE", help="Set an option, e.g. selector.t0=2.")
@click.option("--episodes", type=int, default=None, help="Training rounds.")
@click.option("--seed", type=int, default=None, help="Root seed.")
@click.option("--out", default=None, help="Directory receiving the run directory (default runs/).")
@click.option("--name", default=None, help="Run directory name.")
@click.option("-q", "--quiet", is_flag=True, help="No per-episode lines.")
def run(config_file, overrides, episodes, seed, out, name, quiet, **components) -> None:
    """Train and evaluate one configuration; writes a run directory."""
    from opnav.core import config as cfg
    from opnav.core.registry import get_registry
    from opnav.core.runner import execute
    from opnav.reporting import RichReporter

    registry = get_registry()
    data = cfg.compose(
        cfg.load_toml(config_file) if config_file else None,
        components,
        overrides,
        episodes=episodes,
        seed=seed,
        out=out,
        name=name,
    )
    resolved = cfg.resolve(data, registry)
    result = execute(resolved, registry, RichReporter(quiet=quiet))
    if not result.summary["complete"]:
        sys.exit(1)


@cli.command()
@click.argument("kind", required=False)
@click.option("-v", "--verbose", is_flag=True, help="Describe every option (always so with a KIND).")
def components(kind: str | None, verbose: bool) -> None:
    """List registered components: kind, name, aliases, plugin, summary, options.

    With KIND (world, sensor, state-editor, tendency, evaluator, learner, selector), each
    option is shown with its type, default and description.
    """
    from opnav.core.registry import get_registry
    from opnav.reporting import print_components

    print_components(get_registry(), kind, verbose or kind is not None)


@cli.command()
def plugins() -> None:
    """List loaded plugins: distribution, version and the hooks each implements."""
    from opnav.core.registry import get_registry
    from opnav.reporting import print_plugins

    print_plugins(get_registry())


def main() -> None:
    cli(prog_name="opnav")


if __name__ == "__main__":
    main()
