"""The `opnav sweep` command: run an ablation sweep file, resumably, then aggregate it."""

from __future__ import annotations

import click

from opnav.commands.options import chosen_seeds, override_option, seed_options
from opnav.core.hookspecs import hookimpl


@click.command("sweep")
@click.argument("sweep_file", metavar="SWEEP.toml", type=click.Path(dir_okay=False))
@click.option("--out", default=None, help="Sweep directory (default: the file's sweep.out, else runs/<name>).")
@click.option(
    "--backend",
    default="local",
    show_default=True,
    type=click.Choice(["local", "serial", "ray"]),
    help="Where runs execute.",
)
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Parallel runs (default: CPU count).")
@click.option("--address", default=None, help="Ray cluster address (--backend ray; default: start a local one).")
@click.option(
    "--retries", type=click.IntRange(min=0), default=2, show_default=True, help="Retries of a run whose worker died."
)
@seed_options("Replace the file's seeds by seeds 0..N-1.")
@click.option("--episodes", type=click.IntRange(min=1), default=None, help="Training rounds of the base.")
@override_option("Set a base option, e.g. world.max_steps=30.")
@click.option("--dry-run", is_flag=True, help="Validate and list the runs; run nothing.")
@click.option("-q", "--quiet", is_flag=True, help="No line per finished run.")
def sweep(
    sweep_file: str,
    out: str | None,
    backend: str,
    workers: int | None,
    address: str | None,
    retries: int,
    seed_list: str | None,
    seed_count: int | None,
    episodes: int | None,
    overrides: tuple[str, ...],
    dry_run: bool,
    quiet: bool,
) -> None:
    """Run every point of SWEEP.toml over its seeds; finished runs are skipped.

    Writes SWEEP_OUT/runs/<id>/ per run (written by this process only, summary.json last),
    then aggregate.csv and aggregate.json. Ctrl-C keeps every finished run; run the same
    command again to resume. Exit status: 0 when every run finished, 1 when some failed,
    2 for a bad sweep file, 130 after Ctrl-C.
    """
    from opnav.commands.terminal import make_console
    from opnav.experiments.sweep.backends import make_backend

    console = make_console()
    runner = make_backend(backend, workers, retries, address)
    if not dry_run:  # its workers start while this process plans the sweep
        runner.start(load_entry_points=True)  # as get_registry() builds this process's registry
    try:
        _sweep(console, runner, sweep_file, out, seed_list, seed_count, episodes, overrides, dry_run, quiet)
    finally:
        runner.close()


def _sweep(console, runner, sweep_file, out, seed_list, seed_count, episodes, overrides, dry_run, quiet) -> None:
    """The command itself, `runner`'s workers already starting."""
    from rich.markup import escape

    from opnav.commands.console import SweepProgress, print_aggregate
    from opnav.core.errors import OpnavError
    from opnav.core.registry import get_registry
    from opnav.experiments.sweep import aggregate
    from opnav.experiments.sweep.design import load_plan
    from opnav.experiments.sweep.engine import check_same_sweep, is_finished, run_sweep

    registry = get_registry()
    seeds = seed_count if seed_list is None else list(chosen_seeds(seed_list, seed_count) or ())
    plan = load_plan(sweep_file, registry, out=out, seeds=seeds, overrides=overrides, episodes=episodes)
    if dry_run:
        check_same_sweep(plan)
        for point in plan.points:
            for run in point.runs:
                state = "finished" if is_finished(plan, run) else "to run"
                click.echo(f"{run.id}  {point.label}  seed {run.seed}  {state}")
        click.echo(f"{len(plan.runs)} runs in {len(plan.points)} points; sweep directory {plan.out}")
        return
    # Workers rebuild the registry the way get_registry() built this one.
    outcome = run_sweep(plan, runner, registry, listener=SweepProgress(console, quiet), load_entry_points=True)
    agg = aggregate.aggregate(plan.out)
    print_aggregate(agg, console)
    csv_path, json_path = aggregate.write_aggregate(plan.out, agg)
    console.print(
        f"wrote {escape(str(csv_path))} and {escape(str(json_path))} ({outcome.written} runs run now, "
        f"{outcome.skipped} found finished)"
    )
    if outcome.failures:
        first_id, first = next(iter(outcome.failures.items()))
        raise OpnavError(f"{len(outcome.failures)} run(s) failed, e.g. {first_id}: {first}; rerun to retry them")


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    """Add `sweep` to the `opnav` command group."""
    cli.add_command(sweep)
