"""The `opnav compare` command: configurations side by side, each trained and deployed once.

What `make paper` shows: the paper's configuration and oc-nav on the same seed, their deployed
episodes in one table (success, collisions, path / optimal, SPL, training time) and, when
matplotlib is installed, their trajectories in one figure.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import click

from opnav.commands.options import override_option
from opnav.core.hookspecs import hookimpl


@click.command("compare")
@click.argument("configs", nargs=-1, required=True, metavar="CONFIG...")
@click.option("--seed", type=int, default=0, show_default=True, help="Root seed of every run.")
@override_option("Set an option of every configuration, e.g. world.scenario=dense.")
@click.option("--out", default="runs", show_default=True, help="Directory receiving the run directories.")
def compare(configs: tuple[str, ...], seed: int, overrides: tuple[str, ...], out: str) -> None:
    """Train and deploy each CONFIG (a named configuration or a TOML file) once; compare them."""
    from rich.markup import escape
    from rich.table import Table

    from opnav.commands import numbers
    from opnav.commands.terminal import make_console
    from opnav.core import config as cfg
    from opnav.core import records
    from opnav.core.extras import install_hint
    from opnav.core.registry import get_registry
    from opnav.core.runner import execute

    registry = get_registry()
    console = make_console()
    stamp = time.strftime("%Y%m%d-%H%M%S")
    resolved, blamed = {}, {}
    for name in configs:  # an error about a value a config file set names the file, as `opnav run`'s
        source = cfg.config_path(name)
        file_data = cfg.load_toml(source)
        data = cfg.compose(file_data, None, overrides, seed=seed, out=out, name=f"{stamp}-{Path(name).stem}-s{seed}")
        resolved[name] = cfg.resolve_file(data, registry, source, file_data)
        blamed[name] = (source, file_data, data)
    table = Table(title=f"deployed policy, seed {seed}", title_justify="left")
    for column in ("configuration", "rounds", "deployed", "reached", "collisions", "path / optimal", "SPL", "train s"):
        table.add_column(column)
    results = {}
    for name, run in resolved.items():
        console.print(f"[bold]{escape(name)}[/]: {run.run.procedure.episodes} rounds ...")
        with cfg.blamed(*blamed[name]):
            result = execute(run, registry)
        results[name] = result
        ev, proc = result.summary["evaluation"], run.run.procedure
        train_s = sum(e.wall_s for e in result.episodes if e.phase == "train")
        table.add_row(
            name,
            str(proc.episodes),
            proc.deploy,
            "yes" if ev["success"] else "no",
            str(ev["collisions"]),
            numbers.fraction(ev["length_ratio"]),
            numbers.fraction(ev["spl"]),
            f"{train_s:.1f}",
        )
        console.print(f"  run directory: {escape(str(result.run_dir))}")
    console.print(table)
    figure = _figure(resolved, results, registry)
    if figure is None:
        console.print(escape(f"(no trajectory figure: matplotlib is not installed; {install_hint('report')})"))
        return
    path = Path(out) / f"{stamp}-compare-s{seed}.png"
    records.write_atomic(path, figure)
    console.print(f"trajectories: {escape(str(path))}")


def _figure(resolved, results, registry) -> bytes | None:
    """The deployed trajectories, one panel per configuration; None without matplotlib."""
    try:
        from opnav.experiments.report import figures
    except ImportError:
        return None
    from opnav.experiments.report.build import rebuild_world

    panels = []
    for name, result in results.items():
        world, _ = rebuild_world(resolved[name].to_dict(), registry)
        trajectory = json.loads((result.run_dir / "trajectory.json").read_text())["eval"]
        panels.append((f"{name}: deployed episode", world, trajectory))
    return figures.paths_on_worlds(panels)


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    cli.add_command(compare)
