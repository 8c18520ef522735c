"""The `opnav eval` command: a controller or a trained policy on other worlds, scored by SPL.

The work is in `opnav.experiments.evaluate`, imported when the command runs, so that listing the
commands (`opnav --help`) stays cheap.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from opnav.commands.options import Pair, json_option, override_option
from opnav.core.hookspecs import hookimpl


@click.command("eval")
@click.argument("run_dir", required=False, type=click.Path(file_okay=False, exists=True))
@click.option(
    "--world-file",
    required=True,
    metavar="WORLD",
    help="Map (.yaml/.yml ROS, .map MovingAI), polygon .toml or shipped scenario name.",
)
@click.option("--start", type=Pair(float), metavar="X,Y", help="Start in metres, map frame (with --goal).")
@click.option("--goal", type=Pair(float), metavar="X,Y", help="Goal in metres, map frame (with --start).")
@click.option(
    "--scen",
    "scen_file",
    type=click.Path(dir_okay=False, exists=True),
    help="MovingAI .scen file: one episode per task.",
)
@click.option(
    "--limit", type=click.IntRange(min=1), default=10, show_default=True, help="Run the first N tasks of --scen."
)
@click.option("--learner", default=None, metavar="NAME", help="A controller to evaluate without a run (e.g. apf).")
@click.option(
    "-c", "--config", "config_file", type=click.Path(dir_okay=False), help="TOML run config (with --learner)."
)
@override_option("Set an option after the swap, e.g. world.max_steps=500.")
@click.option("--seed", type=int, default=None, help="Root seed (default: the run's).")
@click.option(
    "--out",
    "out_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="JSON results (default: RUN_DIR/eval-WORLD.json, else runs/eval/eval-WORLD.json).",
)
@json_option
def eval_cmd(
    run_dir: str | None,
    world_file: str,
    start: tuple[float, float] | None,
    goal: tuple[float, float] | None,
    scen_file: str | None,
    limit: int,
    learner: str | None,
    config_file: str | None,
    overrides: tuple[str, ...],
    seed: int | None,
    out_file: str | None,
    as_json: bool,
) -> None:
    """Evaluate a trained RUN_DIR, or a controller (--learner), on WORLD.

    Tasks come from --scen (the first --limit tasks), from --start and --goal, or from the
    world file itself. Prints one row per episode (success, collisions, path length, the
    oracle's optimal length, SPL) and their means, and writes them as JSON. Exit status 1
    when no task could be evaluated.
    """
    if run_dir is None and learner is None:
        raise click.UsageError("give RUN_DIR (a trained run) or --learner NAME (a controller such as apf)")
    if run_dir is not None and (learner is not None or config_file is not None):
        raise click.UsageError("RUN_DIR brings its own learner and config: drop --learner and --config")
    if (start is None) != (goal is None):
        raise click.UsageError("--start and --goal go together")
    if scen_file is not None and start is not None:
        raise click.UsageError("--scen cannot be combined with --start/--goal")

    from opnav.core import records
    from opnav.core.errors import OpnavError
    from opnav.core.registry import get_registry
    from opnav.experiments import evaluate as ev

    stem = Path(world_file).stem
    target = Path(out_file) if out_file else (Path(run_dir) if run_dir else Path("runs") / "eval") / f"eval-{stem}.json"
    try:  # before evaluating: an unwritable --out is found in a moment, not after the episodes
        if out_file is None:  # the default folder; a given --out's folder must exist
            target.parent.mkdir(parents=True, exist_ok=True)
        records.check_writable(target)
    except OSError as exc:
        raise OpnavError(f"--out {target}: cannot write ({exc.strerror or exc})") from None
    registry = get_registry()
    from opnav.commands.terminal import make_console
    from opnav.core.errors import ConfigError

    console = make_console()
    data = None
    try:
        data = ev.evaluation_config(
            world_file, run_dir=run_dir, learner=learner, config_file=config_file, overrides=overrides, seed=seed
        )
        report = ev.evaluate(
            data, world_file, registry, run_dir=run_dir, start=start, goal=goal, scen=scen_file, limit=limit
        )
    except ConfigError as exc:  # a bad value in the run's config.toml (or --config): name that file
        source = Path(run_dir) / "config.toml" if run_dir else (Path(config_file) if config_file else None)
        raise ConfigError(_blame(str(exc), source, data)) from None
    if as_json:
        click.echo(json.dumps(report, indent=1))
    else:
        ev.print_report(report, console)
    try:
        records.write_json(target, report)
    except OSError as exc:
        raise OpnavError(f"--out {target}: cannot write ({exc.strerror or exc})") from None
    if not as_json:
        console.print(f"wrote {target}")


def _blame(message: str, source: Path | None, data) -> str:
    """`message` naming `source` when the key it is about has the file's value."""
    from opnav.core import config as cfg
    from opnav.core.errors import ConfigError

    if source is None or message.startswith(f"{source}") or str(source) in message:
        return message
    try:
        file_data = cfg.load_toml(source)
    except ConfigError:
        return message
    return cfg.blame_file(message, source, file_data, data if isinstance(data, dict) else file_data)


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    """Add `eval` to the `opnav` command group."""
    cli.add_command(eval_cmd, name="eval")
