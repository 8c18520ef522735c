"""The `opnav report` command: figures and a self-contained HTML page for a run or a sweep."""

from __future__ import annotations

import click

from opnav.core.hookspecs import hookimpl


@click.command("report")
@click.argument("directory", metavar="DIR", type=click.Path(file_okay=False))
@click.option("--out", default=None, help="Directory receiving the report (default: DIR/report).")
@click.option("--no-animation", is_flag=True, help="Skip the GIF of the greedy episode (the slowest figure).")
def report(directory: str, out: str | None, no_animation: bool) -> None:
    """Draw DIR, a run directory or a sweep directory, into PNG figures and report.html.

    A run: steps and entropy per round, the first, last and greedy trajectories on the
    world, a GIF of the greedy episode. A sweep: ablation bars with 95% intervals and
    learning curves per point. report.html embeds every figure and the data; it loads
    nothing from the network. Needs the `report` extra (matplotlib).
    """
    from opnav.experiments.report import require_matplotlib

    require_matplotlib()
    from opnav.core.registry import get_registry
    from opnav.experiments.report.build import build_report

    for path in build_report(directory, get_registry(), out, animate=not no_animation):
        click.echo(f"wrote {path}")


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    """Add `report` to the `opnav` command group."""
    cli.add_command(report)
