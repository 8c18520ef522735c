"""The `opnav reproduce` command: the paper's Figs. 5-9 over many seeds and a claim table."""

from __future__ import annotations

import json
from pathlib import Path

import click

from opnav.commands.options import GeneratedHelp, chosen_seeds, seed_options
from opnav.core.hookspecs import hookimpl


def _backend_help() -> str:
    from opnav.experiments.sweep.backends import BACKENDS

    return f"Where runs execute: {', '.join(BACKENDS)}."


DEFAULT_SEEDS = 20
MIN_SEEDS = 2  # the claims compare seeds: one seed has no spread


@click.command("reproduce")
@seed_options(f"Seeds per variant, FIRST .. FIRST+N-1 (default {DEFAULT_SEEDS}; at least {MIN_SEEDS}).")
@click.option(
    "--first-seed", type=click.IntRange(min=0), default=0, show_default=True, help="The first seed of --seed-count."
)
@click.option(  # Fig. 7 sets the first round beside the last: one round has no last
    "--episodes", type=click.IntRange(min=2), default=20, show_default=True, help="Training rounds per run (>= 2)."
)
@click.option(
    "--out", default="runs/reproduce", show_default=True, help="Directory receiving figures and results.json."
)
@click.option("--doc", default=None, help="Where to write the Markdown (default: OUT/reproduction.md).")
@click.option(
    "--anchor",
    type=click.Path(dir_okay=False, exists=True),
    default=None,
    help="Results of examples/ppo_anchor.py to report beside the configuration they were run for.",
)
@click.option("--backend", default="local", show_default=True, cls=GeneratedHelp, generate=_backend_help)
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Worker processes (default: one per core).")
def reproduce(
    seed_list: str | None,
    seed_count: int | None,
    first_seed: int,
    episodes: int,
    out: str,
    doc: str | None,
    anchor: str | None,
    backend: str,
    workers: int | None,
) -> None:
    """Train the paper's method and table1-signed over many seeds; write Figs. 5-9 and the claims.

    Needs the `report` extra (matplotlib) for the figures.
    """
    from rich.progress import Progress

    from opnav.core.errors import ConfigError
    from opnav.core.registry import get_registry
    from opnav.experiments.report import require_matplotlib
    from opnav.experiments.reproduce import run as rp
    from opnav.experiments.reproduce.render import write_all
    from opnav.experiments.sweep.backends import make_backend

    if seed_list is not None and first_seed:
        raise ConfigError("--first-seed: goes with --seed-count; --seeds names the seeds themselves")
    picked = chosen_seeds(seed_list, seed_count, first_seed) or range(first_seed, first_seed + DEFAULT_SEEDS)
    if len(picked) < MIN_SEEDS:
        option = "--seeds" if seed_list is not None else "--seed-count"
        raise ConfigError(f"{option}: reproduce compares seeds: give at least {MIN_SEEDS}")
    seeds = len(picked)
    require_matplotlib()
    # what the end writes is checked first: found after all the training, it lost the training
    anchored = _read_anchor(anchor) if anchor else None
    _check_writable("--out", Path(out) / "results.json")
    _check_writable("--doc" if doc else "--out", Path(doc) if doc else Path(out) / "reproduction.md")
    registry = get_registry()
    chosen = make_backend(backend, workers)
    total = len(rp.VARIANTS) * (len(rp.TRAIN_WORLDS) + len(rp.TRANSFER_WORLDS)) * seeds
    total += len(rp.CONFIGURATIONS) * (6 * seeds + 3)  # the cells of opnav.experiments.reproduce.controls
    total += seeds + len(rp.TRANSFER_WORLDS)  # opnav.experiments.reproduce.distribution's runs and worlds
    from opnav.commands.terminal import Heartbeat, make_console

    console = make_console()
    heartbeat = Heartbeat(console, "reproduce", total)
    with Progress(transient=True, console=console) as bar:
        task = bar.add_task("reproduce", total=total)

        def advance() -> None:
            bar.advance(task)
            heartbeat.tick()

        results = rp.reproduce(registry, picked, chosen, episodes, advance)
    for path in write_all(results, registry, Path(out), Path(doc) if doc else None, anchored):
        click.echo(f"wrote {path}")
    click.echo(f"{seeds} seeds in {results.wall_s:.0f} s")


def _check_writable(option: str, target: Path) -> None:
    """Raise the one-line error that writing `target` at the end would meet (its folder is made)."""
    from opnav.core import records
    from opnav.core.errors import OpnavError, os_reason

    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        records.check_writable(target)
    except OSError as exc:
        raise OpnavError(f"{option} {target}: cannot write ({os_reason(exc)})") from None


def _read_anchor(path: str) -> dict:
    from opnav.core.errors import ConfigError
    from opnav.core.nesting import parse_bounded
    from opnav.core.records import read_bytes

    try:
        data = parse_bounded(json.loads, read_bytes(path).decode("utf-8"))
        if not (isinstance(data, dict) and isinstance(data.get("runs"), list) and data["runs"]):
            raise ValueError("no runs")
        if not isinstance(data.get("config", ""), str):
            raise ValueError("'config' must be a string")
        for i, run in enumerate(data["runs"]):
            problem = _anchor_run_problem(run)
            if problem:
                raise ValueError(f"runs[{i}]: {problem}")
    except (OSError, ValueError) as exc:
        raise ConfigError(f"--anchor {path}: not a results file of examples/ppo_anchor.py ({exc})") from None
    return data


#: what `anchor_section` reads of each run: key -> whether it may be null.
ANCHOR_RUN_FIELDS = {"steps": False, "seed": False, "success": False, "length_ratio": True, "train_wall_s": False}


def _anchor_run_problem(run: object) -> str | None:
    """What is wrong with one run of an anchor file (found: a damaged one failed after training)."""
    if not isinstance(run, dict):
        return "not an object"
    for key, nullable in ANCHOR_RUN_FIELDS.items():
        value = run.get(key)
        if not (value is None and nullable) and not (isinstance(value, int | float) and value == value):
            return f"'{key}' must be a number (got {json.dumps(value)[:40]})"
    return None


@hookimpl
def opnav_register_commands(cli: click.Group) -> None:
    """Add `reproduce` to the `opnav` command group."""
    cli.add_command(reproduce)
