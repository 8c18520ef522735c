"""The `opnav oracle` command: optimal path lengths on MovingAI maps, checked against a
scenario file's published ones (MovingAI benchmark, Sturtevant 2012)."""

from __future__ import annotations

import math
from collections import defaultdict

import click

from opnav.commands.options import Pair
from opnav.core.errors import OpnavError, WorldError
from opnav.core.hookspecs import hookimpl

MATCH_TOLERANCE = 1e-6
"""Largest |oracle - published| counted as a match; the published lengths carry 8 decimals."""


@click.command("oracle")
# Plain strings: a missing file or a directory is checked when read, one line naming it
# (`error: FILE: not found`, exit 2), not click's three-line usage error.
@click.argument("map_path", metavar="MAP")
@click.option("--scen", "scen_path", help="MovingAI .scen file to check.")
@click.option("--start", type=Pair(int, "integer cells"), metavar="X,Y", help="Start cell (column,row).")
@click.option("--goal", type=Pair(int, "integer cells"), metavar="X,Y", help="Goal cell (column,row).")
@click.option("-v", "--verbose", is_flag=True, help="One line per scenario instead of a table per bucket.")
@click.pass_context
def oracle(
    ctx: click.Context,
    map_path: str,
    scen_path: str | None,
    start: tuple[int, int] | None,
    goal: tuple[int, int] | None,
    verbose: bool,
) -> None:
    """Shortest 8-connected path lengths on a MovingAI MAP.

    With --scen, computes every scenario and compares it with the published optimal
    length, ending with the line `N/M scenarios match`; the exit status is 1 when some
    do not. With --start and --goal, prints the length of that one path.
    """
    if scen_path is None and (start is None or goal is None):
        raise click.UsageError("give --scen SCEN, or both --start X,Y and --goal X,Y")
    if scen_path is not None and (start is not None or goal is not None):
        raise click.UsageError("--scen cannot be combined with --start/--goal")
    try:
        if scen_path is None:
            _single(map_path, start, goal)
            all_match = True
        else:
            all_match = _check_scenarios(map_path, scen_path, verbose)
    except (OpnavError, OSError) as exc:
        click.echo(f"error: {exc}", err=True)
        ctx.exit(2)
    else:
        ctx.exit(0 if all_match else 1)


def _single(map_path: str, start: tuple[int, int], goal: tuple[int, int]) -> None:
    """Print the shortest length between two cells of a map."""
    from opnav.geometry.paths import grid_shortest_path
    from opnav.maps.movingai import read_map

    grid = read_map(map_path)
    result = grid_shortest_path(grid.passable, start, goal)
    shown = f"{result.length:.8f}" if result.reachable else "unreachable"
    click.echo(f"{grid.name} {start} -> {goal}: {shown}")


def _check_scenarios(map_path: str, scen_path: str, verbose: bool) -> bool:
    """Compare every scenario of `scen_path` with the oracle; True when all match."""
    from opnav.geometry.paths import grid_shortest_path
    from opnav.maps.movingai import read_map, read_scen

    grid = read_map(map_path)
    scenarios = read_scen(scen_path)
    for number, sc in enumerate(scenarios, start=1):
        if (sc.width, sc.height) != (grid.width, grid.height):
            raise WorldError(
                f"{scen_path}: scenario {number} is for a {sc.width}x{sc.height} map, "
                f"but {grid.name} is {grid.width}x{grid.height}"
            )

    # bucket -> [count, matches, largest |difference|]
    buckets: dict[int, list[float]] = defaultdict(lambda: [0, 0, 0.0])
    matches = 0
    for number, sc in enumerate(scenarios, start=1):
        length = grid_shortest_path(grid.passable, sc.start, sc.goal).length
        diff = abs(length - sc.optimal_length) if math.isfinite(length) else math.inf
        ok = diff <= MATCH_TOLERANCE
        matches += ok
        stats = buckets[sc.bucket]
        stats[0] += 1
        stats[1] += ok
        stats[2] = max(stats[2], diff)
        # Mismatches are always listed: they are what the user needs to see.
        if verbose or not ok:
            click.echo(
                f"{number:5d}  bucket {sc.bucket:3d}  {sc.start} -> {sc.goal}  "
                f"oracle {length:12.8f}  published {sc.optimal_length:12.8f}  "
                f"diff {diff:.1e}  {'ok' if ok else 'MISMATCH'}"
            )
    if not verbose:
        click.echo(f"{'bucket':>6}  {'tasks':>5}  {'match':>5}  {'max |diff|':>10}")
        for bucket in sorted(buckets):
            count, good, worst = buckets[bucket]
            click.echo(f"{bucket:6d}  {count:5d}  {good:5d}  {worst:10.1e}")
    click.echo(f"{matches}/{len(scenarios)} scenarios match")
    return matches == len(scenarios)


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    """Add `oracle` to the `opnav` command group."""
    cli.add_command(oracle)
