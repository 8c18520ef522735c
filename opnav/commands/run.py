"""The `opnav run` command: train and evaluate one configuration, written as a run directory."""

from __future__ import annotations

import sys

import click

from opnav.commands.options import override_option, slot_options
from opnav.core.hookspecs import hookimpl


@click.command("run")
@slot_options
@click.option("-c", "--config", "config_file", help="TOML run config, or a named one: paper, oc-nav.")
@override_option("Set an option, e.g. selector.t0=2.")
@click.option("--episodes", type=int, default=None, help="Training rounds.")
@click.option("--seed", type=int, default=None, help="Root seed.")
@click.option("--out", default=None, help="Directory receiving the run directory (default runs/).")
@click.option("--name", default=None, help="Run directory name.")
@click.option("-q", "--quiet", is_flag=True, help="No per-episode lines.")
@click.option(
    "--control",
    type=click.Choice(["none", "goal-blind"]),
    default=None,
    help="Run a control of the configuration: goal-blind zeroes the evaluator's goal terms.",
)
def run(config_file, overrides, episodes, seed, out, name, quiet, control, **components) -> None:
    """Train and evaluate one configuration; writes a run directory."""
    from opnav.commands.console import RichReporter
    from opnav.core import config as cfg
    from opnav.core.errors import ConfigError
    from opnav.core.registry import get_registry
    from opnav.core.runner import execute

    registry = get_registry()
    file_data = cfg.load_config(config_file) if config_file else None
    data = cfg.compose(
        file_data,
        components,
        overrides,
        episodes=episodes,
        seed=seed,
        out=out,
        name=name,
        control=control,
    )
    source = cfg.config_path(config_file) if config_file else None
    resolved = cfg.resolve_file(data, registry, source, file_data)
    try:
        result = execute(resolved, registry, RichReporter(quiet=quiet))
    except ConfigError as exc:  # the world file a config file names: name the config file too
        raise ConfigError(cfg.blame_file(str(exc), source, file_data, data)) from None
    if not result.summary["complete"]:
        sys.exit(1)


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    cli.add_command(run)
