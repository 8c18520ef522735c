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
    "world_files",
    required=True,
    multiple=True,
    metavar="WORLD",
    help=(
        "Map (.yaml/.yml ROS, .map MovingAI), polygon .toml or shipped scenario name; repeat it, or give a quoted "
        "glob ('maps/*.map'), for a suite."
    ),
)
@click.option("--start", type=Pair(float), metavar="X,Y", help="Start in metres, map frame (with --goal).")
@click.option("--goal", type=Pair(float), metavar="X,Y", help="Goal in metres, map frame (with --start).")
@click.option(
    "--scen",
    "scen_files",
    multiple=True,
    type=click.Path(dir_okay=False, exists=True),
    help="MovingAI .scen file of a map (default: MAP.scen or the one MAP-*.scen beside it); repeatable.",
)
@click.option(
    "--limit",
    type=click.IntRange(min=1),
    default=10,
    show_default=True,
    help="Tasks per .scen, spread evenly over its buckets.",
)
@click.option("--learner", default=None, metavar="NAME", help="A controller to evaluate without a run (e.g. apf).")
@click.option(
    "-c", "--config", "config_file", type=click.Path(dir_okay=False), help="TOML run config (with --learner)."
)
@override_option("Set an option after the swap, e.g. world.max_steps=500.")
@click.option("--seed", type=int, default=None, help="Root seed (default: the run's).")
@click.option(
    "--out",
    type=click.Path(),
    default=None,
    help=(
        "Directory receiving the JSON results, eval-WORLD.json (eval-suite.json for several worlds; default: "
        "RUN_DIR, else runs/eval). A path ending .json that is no directory names the file itself."
    ),
)
@json_option
def eval_cmd(
    run_dir: str | None,
    world_files: tuple[str, ...],
    start: tuple[float, float] | None,
    goal: tuple[float, float] | None,
    scen_files: tuple[str, ...],
    limit: int,
    learner: str | None,
    config_file: str | None,
    overrides: tuple[str, ...],
    seed: int | None,
    out: str | None,
    as_json: bool,
) -> None:
    """Evaluate a trained RUN_DIR, or a controller (--learner), on each WORLD.

    Tasks come from each map's .scen (--limit of them), from --start and --goal, or from the
    world file itself. One world: one row per episode (success, collisions, path length, the
    oracle's optimal length, SPL) and their means. Several worlds (a suite): one row per
    world and an overall row (success k/n with its 95% interval, SPL, collisions, path /
    optimal, tasks unsolvable for this robot). The results are written as JSON, after each
    world of a suite. Exit status 1 when no task could be evaluated.
    """
    _check_arguments(run_dir, learner, config_file, start is not None, goal is not None, bool(scen_files))

    from opnav.core import records
    from opnav.core.errors import OpnavError, os_reason
    from opnav.core.registry import get_registry
    from opnav.experiments import evaluate as ev

    suite = len(world_files) > 1 or any(ev.is_pattern(w) for w in world_files)
    if suite and start is not None:
        raise click.UsageError("--start and --goal are for one world: a suite takes each world's own tasks")
    target = _writable_target(out, run_dir, "suite" if suite else Path(world_files[0]).stem)

    def write(report: dict) -> None:
        try:
            records.write_json(target, report if suite else report["maps"][0])
        except OSError as exc:
            raise OpnavError(f"--out {target}: cannot write ({os_reason(exc)})") from None

    registry = get_registry()
    from rich.markup import escape
    from rich.progress import Progress

    from opnav.commands.console import print_report, print_suite
    from opnav.commands.terminal import Heartbeat, make_console
    from opnav.core.errors import ConfigError

    console = make_console()
    progress = make_console(stderr=as_json)  # stdout is the JSON's alone
    data = None
    try:
        data = ev.evaluation_config(
            run_dir=run_dir, learner=learner, config_file=config_file, overrides=overrides, seed=seed
        )
        plans = ev.plan_suite(world_files, data, registry, scens=scen_files, start=start, goal=goal, limit=limit)
        warning = _unfinished_training(Path(run_dir), data) if run_dir else None
        if warning:
            click.echo(f"opnav: warning: {warning}", err=True)
        total = sum(len(p.tasks) for p in plans)
        heartbeat = Heartbeat(progress, "eval tasks", total)
        with Progress(transient=True, console=progress) as bar:
            bar_task = bar.add_task("tasks", total=total)

            def task_done() -> None:
                bar.advance(bar_task)
                heartbeat.tick()

            def map_done(report: dict) -> None:  # a suite's finished worlds outlast a Ctrl-C
                if suite:
                    write(report)
                    progress.print(_map_line(report, len(plans)))

            report = ev.evaluate_suite(
                plans, registry, run_dir=run_dir, on_task=task_done, on_map=map_done, warning=warning
            )
    except ConfigError as exc:  # a bad value in the run's config.toml (or --config): name that file
        source = Path(run_dir) / "config.toml" if run_dir else (Path(config_file) if config_file else None)
        raise ConfigError(_blame(str(exc), source, data)) from None
    shown = report if suite else report["maps"][0]
    if as_json:
        click.echo(json.dumps(shown, indent=1))
    elif suite:
        print_suite(report, console)
    else:
        print_report(shown, console)
    write(report)
    if not as_json:
        console.print(f"wrote {escape(str(target))}")
    failure = ev.nothing_evaluated(report)
    if failure is not None:
        raise OpnavError(failure)


def _unfinished_training(run_dir: Path, data: dict) -> str | None:
    """What to say when `run_dir`'s training did not finish (no summary.json, or one saying
    complete: false), or None: its results are of a partly trained policy (found: a run
    stopped at 14 of 200 rounds was evaluated without a word)."""
    from opnav.core import records

    summary = records.read_summary(run_dir)
    if summary is not None and summary["complete"]:
        return None
    planned = data.get("procedure", {}).get("episodes", "?")
    done = summary["episodes"] if summary is not None else "?"
    why = "summary.json says complete: false" if summary is not None else "it has no summary.json"
    return f"{run_dir}: training stopped at {done} of {planned} rounds ({why}); this evaluates a partly trained policy"


def _check_arguments(
    run_dir: str | None, learner: str | None, config_file: str | None, start: bool, goal: bool, scen: bool
) -> None:
    """The usage errors of argument combinations that cannot go together."""
    if run_dir is None and learner is None:
        raise click.UsageError("give RUN_DIR (a trained run) or --learner NAME (a controller such as apf)")
    if run_dir is not None and (learner is not None or config_file is not None):
        raise click.UsageError("RUN_DIR brings its own learner and config: drop --learner and --config")
    if start != goal:
        raise click.UsageError("--start and --goal go together")
    if scen and start:
        raise click.UsageError("--scen cannot be combined with --start/--goal")


def _writable_target(out: str | None, run_dir: str | None, stem: str) -> Path:
    """Where the results go: eval-STEM.json in the folder --out (made if missing, as every
    command's --out), else beside the run or under runs/eval; a --out ending .json that is no
    folder is the file itself (eval's first spelling of --out), whose folder must exist.
    Checked writable before evaluating: an unwritable --out is found in a moment, not after
    the episodes."""
    from opnav.core import records
    from opnav.core.errors import OpnavError, os_reason

    named_file = out is not None and out.endswith(".json") and not Path(out).is_dir()
    target = Path(out) if named_file else Path(out or run_dir or Path("runs") / "eval") / f"eval-{stem}.json"
    try:
        if not named_file:
            target.parent.mkdir(parents=True, exist_ok=True)
        records.check_writable(target)
    except OSError as exc:
        raise OpnavError(f"--out {target}: cannot write ({os_reason(exc)})") from None
    return target


def _map_line(report: dict, worlds: int) -> str:
    """The progress line of the world a suite just finished."""
    m = report["maps"][-1]
    a = m["aggregate"]
    unsolvable = f", {a['unsolvable']} unsolvable for this robot" if a["unsolvable"] else ""
    from opnav.commands.numbers import fraction

    name = Path(m["world_file"]).name
    return (
        f"world {len(report['maps'])}/{worlds} {name}: {a['successes']}/{a['evaluated']} reached{unsolvable}, "
        f"SPL {fraction(a['spl'])}"
    )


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
