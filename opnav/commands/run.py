"""The `opnav run` command: train and evaluate one configuration, written as a run directory."""

from __future__ import annotations

import sys

import click

from opnav.commands.options import SEEDS_HELP, GeneratedHelp, override_option, slot_options
from opnav.core.hookspecs import hookimpl


def _config_help() -> str:
    from opnav.core.config import named_configs

    return f"TOML run config, or a named one: {', '.join(named_configs())}."


def _batch_help() -> str:
    from opnav.core.lockstep import MIN_ROBOTS

    return f"--seeds: auto runs them in lockstep from {MIN_ROBOTS} seeds when every component has a batched form."


@click.command("run")
@slot_options
@click.option("-c", "--config", "config_file", cls=GeneratedHelp, generate=_config_help)
@override_option("Set an option, e.g. selector.t0=2.")
@click.option("--episodes", type=int, default=None, help="Training rounds.")
@click.option("--seed", type=int, default=None, help="Root seed.")
@click.option("--seeds", "seed_list", default=None, metavar="RANGES", help=f"{SEEDS_HELP} One run directory each.")
@click.option(
    "--batch",
    type=click.Choice(["auto", "lockstep", "one-by-one"]),
    default="auto",
    show_default=True,
    cls=GeneratedHelp,
    generate=_batch_help,
)
@click.option(
    "--robots",
    type=int,
    default=None,
    help="Robots feeding the one learner, each in its own world stream (procedure.robots; default 1).",
)
@click.option("--out", default=None, help="Directory receiving the run directory (default runs/).")
@click.option("--name", default=None, help="Run directory name.")
@click.option("-q", "--quiet", is_flag=True, help="No per-episode lines.")
@click.option(
    "--control",
    type=click.Choice(["none", "goal-blind"]),
    default=None,
    help="Run a control of the configuration: goal-blind zeroes the evaluator's goal terms.",
)
def run(
    config_file, overrides, episodes, seed, seed_list, batch, robots, out, name, quiet, control, **components
) -> None:
    """Train and evaluate one configuration; writes a run directory (one per seed with --seeds)."""
    from opnav.commands.console import RichReporter
    from opnav.core import config as cfg
    from opnav.core.errors import ConfigError
    from opnav.core.fleet import execute_runs
    from opnav.core.lockstep import parse_seeds
    from opnav.core.registry import get_registry, plugin_failures

    if seed_list is not None and seed is not None:
        raise ConfigError("--seeds: give --seed or --seeds, not both")
    seeds = parse_seeds(seed_list) if seed_list is not None else None
    registry = get_registry()
    file_data = cfg.load_config(config_file) if config_file else None
    if robots is not None:
        overrides = (*overrides, f"procedure.robots={robots}")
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
    with plugin_failures(registry):  # an option validator's
        resolved = cfg.resolve_file(data, registry, source, file_data)
    if source is not None and resolved.run.name is None:  # named after the configuration, as by compare
        resolved = _named_after(resolved, source.stem, per_seed=seeds is not None)
    with (
        cfg.blamed(source, file_data, data),
        plugin_failures(registry, [entry for entry, _ in resolved.components.values()]),
    ):
        say = RichReporter(quiet=quiet).console.print
        results = execute_runs(
            resolved, registry, seeds, mode=batch, reporter=lambda: RichReporter(quiet=quiet), say=say
        )
    if not all(result.summary["complete"] for result in results):
        sys.exit(1)


def _named_after(resolved, label: str, per_seed: bool):
    """`resolved` with its run directory named after its configuration `label`:
    `<stamp>-<label>-s<seed>`, or its stem `<stamp>-<label>` when each seed's run adds its own
    `-s<seed>` (`--seeds`)."""
    from opnav.core.config import Resolved
    from opnav.core.runner import default_run_name, run_stem

    name = run_stem(resolved, label) if per_seed else default_run_name(resolved, label)
    return Resolved(resolved.run.model_copy(update={"name": name}), resolved.components)


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    cli.add_command(run)
