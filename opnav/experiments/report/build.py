"""Build the report of a run directory or a sweep directory into `DIR/report/`.

A run: steps and entropy per round, the first / last / greedy trajectories on the world
(rebuilt from the run's config.toml through the registry), a GIF of the greedy episode.
A sweep: the aggregate table, ablation bars with 95% intervals, learning curves per point.
Every file is written atomically; `report.html` embeds all of it and loads nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from opnav.core import config as cfg
from opnav.core import records
from opnav.core.entries import Registry
from opnav.core.errors import ConfigError, DamagedFileError, OpnavError, os_reason
from opnav.core.interfaces import BuildContext, World
from opnav.experiments.report import figures
from opnav.experiments.report.page import Image, Section, render
from opnav.experiments.sweep.aggregate import aggregate, format_stat, read_manifest, read_summary


@dataclass(frozen=True)
class RunFiles:
    """A run directory's records; `summary` and `trajectories` are empty while it is unfinished."""

    path: Path
    config_text: str
    config: dict[str, Any]
    episodes: list[dict[str, Any]]
    trajectories: dict[str, list[list[float]]]
    summary: dict[str, Any] | None
    notes: list[str] = field(default_factory=list)  # what reading them dropped (a cut-short last line)


def load_run(path: Path) -> RunFiles:
    """A run directory's records, each read back strictly: a damaged file (truncated,
    binary, of the wrong shape) is one `DamagedFileError` naming it."""
    try:
        config_text, config = records.read_toml(path / "config.toml")
        summary = read_summary(path)
        # An unfinished run's last line may be cut short by the kill that stopped it.
        torn: list[str] | None = [] if summary is None else None
        episodes = records.read_episodes(path / "episodes.jsonl", torn)
    except FileNotFoundError as exc:
        raise OpnavError(f"{path}: not a run directory ({Path(exc.filename).name} missing)") from None
    problem = summary and summary["complete"] and records.episode_count_problem(path, summary, episodes)
    if problem:
        raise DamagedFileError(problem)
    traj_path = path / "trajectory.json"
    trajectories = records.read_trajectories(traj_path) if traj_path.is_file() else {}
    return RunFiles(path, config_text, config, episodes, trajectories, summary, torn or [])


def rebuild_world(config: dict[str, Any], registry: Registry) -> tuple[World | None, str | None]:
    """The run's world, built from its config; or None and why, so figures go on without it."""
    try:
        entry, options = cfg.resolve(config, registry).components["world"]
        return entry.spec.build(options, BuildContext(rng=np.random.default_rng(0))), None
    except OpnavError as exc:
        return None, f"The world could not be rebuilt ({exc}); trajectories are drawn without obstacles."


def build_report(
    path: str | Path, registry: Registry, out: str | Path | None = None, animate: bool = True
) -> list[Path]:
    """Write the report of a run or sweep directory; returns the files written, report.html last."""
    path = Path(path)
    out_dir = Path(out) if out else path / "report"
    if (path / "sweep.json").is_file():
        files, html = _sweep(path, registry)
    elif (path / "episodes.jsonl").is_file():
        files, html = _run(path, registry, animate)
    elif not path.exists():
        raise ConfigError(f"{path}: not found")
    else:  # bad input, as a missing file is: exit 2
        raise ConfigError(f"{path}: neither a run directory (episodes.jsonl) nor a sweep directory (sweep.json)")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OpnavError(f"report directory {out_dir}: cannot write ({os_reason(exc)})") from None
    written = []
    for name, data in [*files.items(), ("report.html", html.encode())]:
        records.write_atomic(out_dir / name, data)
        written.append(out_dir / name)
    return written


def _summary_tables(summary: dict[str, Any]) -> list[tuple[list[str], list[list[str]]]]:
    """The summary as one-row tables: the run, its training, its greedy episode (docs/metrics.md)."""
    blocks = {
        "run": {k: v for k, v in summary.items() if not isinstance(v, dict)},
        "training": summary["training"],
        "greedy episode": summary.get("evaluation"),
    }
    return [
        (["", *(k.replace("_", " ") for k in block)], [[name, *(_text(v) for v in block.values())]])
        for name, block in blocks.items()
        if block
    ]


def _text(value: Any) -> str:
    return "-" if value is None else str(value)


def _run(path: Path, registry: Registry, animate: bool) -> tuple[dict[str, bytes], str]:
    run = load_run(path)
    world, problem = rebuild_world(run.config, registry)
    try:
        max_steps = world.max_steps if world else run.config.get("world", {}).get("max_steps")
        files = {"steps.png": figures.steps_per_round(run.episodes, max_steps)}
        entropy = figures.entropy_per_round(run.episodes, world.n_actions if world else None)
        if entropy is not None:
            files["entropy.png"] = entropy
        if run.trajectories:
            files["trajectories.png"] = figures.trajectories(run.trajectories, world)
        greedy = run.trajectories.get("eval") or run.trajectories.get("last")
        if animate and greedy:
            radius = world.robot_radius if world else run.config.get("world", {}).get("robot_radius", 0.25)
            files["greedy.gif"] = figures.animation(greedy, world, radius)
    finally:
        if world is not None:
            world.close()
    captions = {
        "steps.png": "Steps per training round (filled: the round reached the goal) and collisions per round.",
        "entropy.png": "Mean entropy of the action probabilities of the states met (eq. 1).",
        "trajectories.png": "The first and last training rounds and the greedy episode after training.",
        "greedy.gif": "The final greedy episode, animated."
        if "eval" in run.trajectories
        else "The last training round, animated.",
    }
    mimes = {"gif": "image/gif", "png": "image/png"}
    images = [Image(captions[n], data, mimes[n.rsplit(".", 1)[1]]) for n, data in files.items()]
    notes = [problem] if problem else []
    notes += run.notes
    if run.summary is None:
        notes.append("The run is not finished (no summary.json): the figures show the rounds recorded so far.")
    summary_section = Section("Summary", notes, _summary_tables(run.summary) if run.summary else [])
    sections = [
        summary_section,
        Section("Figures", images=images),
        Section("Configuration (config.toml)", pre=run.config_text),
    ]
    data = {"kind": "run", "config": run.config, "summary": run.summary, "episodes": run.episodes}
    return files, render(f"opnav run {path.name}", str(path), sections, data)


def round_ceilings(config: dict[str, Any], registry: Registry) -> dict[str, float]:
    """The most a training round of `config` can record: its world's step budget and, for the
    entropy of a choice among its actions, log2 of their number; {} when the world cannot
    be rebuilt."""
    world, _ = rebuild_world(config, registry)
    if world is None:
        return {}
    try:
        return {"steps": float(world.max_steps), "entropy": math.log2(world.n_actions)}
    finally:
        world.close()


def _sweep(path: Path, registry: Registry) -> tuple[dict[str, bytes], str]:
    manifest = read_manifest(path)
    agg = aggregate(path)
    if agg.get("damaged"):
        more = f" (and {len(agg['damaged']) - 1} more)" if len(agg["damaged"]) > 1 else ""
        raise DamagedFileError(f"{agg['damaged'][0]}{more}; run the sweep again to repair it")
    curves: dict[str, list[list[dict[str, Any]]]] = {}
    ceilings: dict[str, dict[str, float]] = {}
    for point in manifest["points"]:
        runs = [load_run(d) for r in point["runs"] if read_summary(d := path / "runs" / r["id"]) is not None]
        curves[point["label"]] = [run.episodes for run in runs]
        if runs:  # the point's runs differ in their seed only
            ceilings[point["label"]] = round_ceilings(runs[0].config, registry)
    files = {"ablation.png": figures.ablation_bars(agg), "curves.png": figures.learning_curves(curves, ceilings)}
    head = ["point", "runs", *agg["metrics"].values()]
    rows = [
        [
            p["label"],
            f"{p['finished']}/{p['runs']}",
            *(format_stat(p["metrics"][m], p["finished"]) for m in agg["metrics"]),
        ]
        for p in agg["points"]
    ]
    seeds = ", ".join(map(str, agg["seeds"]))
    notes = [
        (
            f"Design {agg['design']}, seeds {seeds}. Each cell: the mean over seeds and its 95% interval, "
            "Student's t clipped to the quantity's range (counts, rounds and times are not negative) or, for "
            "success rates, Wilson's: mean ± half-width, or mean [low, high] where the interval is not centred "
            "on the mean; n= when fewer runs have the metric."
        )
    ]
    notes += [f"{p['label']} is also {', '.join(p['same_as'])}." for p in agg["points"] if p["same_as"]]
    if not agg["complete"]:
        notes.append("The sweep is not finished: the numbers are over the runs finished so far.")
    images = [
        Image(
            "Each point's mean with its 95% interval, one panel per metric (orange: the base of a one-at-a-time "
            "design).",
            files["ablation.png"],
        ),
        Image("Steps and entropy per training round, mean over seeds with a 95% band.", files["curves.png"]),
    ]
    points = [[p["label"], ", ".join(f"{r['id']} (seed {r['seed']})" for r in p["runs"])] for p in manifest["points"]]
    sections = [
        Section("Aggregate", notes, [(head, rows)]),
        Section("Figures", images=images),
        Section(
            "Runs",
            ["Each run's directory is runs/<id>/; opnav report runs/<id> draws it."],
            [(["point", "runs"], points)],
        ),
    ]
    data = {"kind": "sweep", "manifest": manifest, "aggregate": agg}
    return files, render(f"opnav sweep {manifest['name']}", str(path), sections, data)
