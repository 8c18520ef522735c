"""The report's figures, drawn with matplotlib's object API on the Agg canvas.

No pyplot: figures are plain `Figure` objects, so nothing global (backend, current figure)
is touched and a report can be built inside any program. Each function returns the encoded
image (PNG, or GIF for the animation).
"""

from __future__ import annotations

import io
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle
from matplotlib.ticker import MaxNLocator

from opnav.core.interfaces import World
from opnav.experiments.sweep.aggregate import METRIC, Stat, bounded, mean_ci

Trajectory = Sequence[Sequence[float]]

#: trajectory key in trajectory.json -> panel title.
PANELS = {"first": "first round", "last": "last round", "eval": "greedy episode"}
COLORS = {"first": "tab:orange", "last": "tab:blue", "eval": "tab:green"}
DPI = 100


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _train(episodes: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [e for e in episodes if e["phase"] == "train"]


def _round_stat(values: Sequence[float], high: float | None = None) -> Stat:
    """Mean and 95% interval over seeds of a per-round quantity (steps, entropy, collisions),
    none of which is negative: the interval is clipped to [0, high] (`bounded`)."""
    return bounded(mean_ci(values), 0.0, high)


def _integer_ticks(axis: Any) -> None:
    """Ticks on whole numbers only (training rounds, counts): no round 2.5."""
    axis.set_major_locator(MaxNLocator(integer=True))


# ---------------------------------------------------------------- one run


def steps_per_round(episodes: Sequence[dict[str, Any]], max_steps: int | None) -> bytes:
    """Steps (filled: reached the goal) and collisions per training round; the greedy episode dashed."""
    train = _train(episodes)
    evals = [e for e in episodes if e["phase"] == "eval"]
    fig = _figure(7, 4.2)
    ax_steps, ax_coll = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    x = [e["episode"] for e in train]
    ax_steps.plot(x, [e["steps"] for e in train], color="tab:blue", lw=1)
    for reached, face in ((True, "tab:blue"), (False, "white")):
        pts = [(e["episode"], e["steps"]) for e in train if e["reached"] == reached]
        if pts:
            label = "reached the goal" if reached else "did not reach the goal"
            ax_steps.scatter(*zip(*pts, strict=True), facecolor=face, edgecolor="tab:blue", zorder=3, label=label)
    if evals:
        ev = evals[-1]
        state = "reached" if ev["reached"] else "not reached"
        ax_steps.axhline(ev["steps"], color="tab:green", ls="--", label=f"greedy episode ({state})")
    if max_steps:
        ax_steps.axhline(max_steps, color="0.6", ls=":", lw=1, label="round budget")
    ax_steps.set_ylabel("steps")
    ax_steps.set_title("steps per round")
    ax_steps.legend(fontsize="small", loc="best")
    ax_coll.bar(x, [e["collisions"] for e in train], color="tab:red")
    ax_coll.set_ylabel("collisions")
    ax_coll.set_xlabel("training round")
    _integer_ticks(ax_coll.xaxis)
    _integer_ticks(ax_coll.yaxis)
    return _png(fig)


def entropy_per_round(episodes: Sequence[dict[str, Any]], n_actions: int | None) -> bytes | None:
    """Mean state entropy per training round (eq. 1); None when the run recorded none."""
    train = [e for e in _train(episodes) if e.get("entropy") is not None]
    if not train:
        return None
    fig = _figure(7, 3.2)
    ax = fig.subplots()
    x = [e["episode"] for e in train]
    ax.plot(x, [e["entropy"] for e in train], marker="o", label="states met in the round")
    if any(e.get("entropy_visited") is not None for e in train):
        ax.plot(x, [e.get("entropy_visited") for e in train], marker=".", ls="--", label="active states met so far")
    if n_actions:
        ax.axhline(math.log2(n_actions), color="0.6", ls=":", label=f"maximum, log2({n_actions})")
    ax.set_xlabel("training round")
    _integer_ticks(ax.xaxis)
    ax.set_ylabel("entropy (bits)")
    ax.set_title("entropy per round")
    ax.legend(fontsize="small")
    return _png(fig)


def draw_world(ax: Any, world: World | None) -> None:
    """Obstacles, walls, start and goal disc on `ax`, in metres."""
    if world is None:
        ax.set_aspect("equal")
        return
    x0, y0, x1, y1 = world.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.2", lw=1.5))
    for poly in world.obstacles:
        ax.add_patch(Polygon(poly, closed=True, fc="0.65", ec="0.35"))
    ax.add_patch(Circle(world.goal, world.goal_radius, fc="tab:green", alpha=0.35, ec="tab:green"))
    ax.plot([world.start.x], [world.start.y], marker="s", color="k", ms=5)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")


def trajectories(trajs: dict[str, Trajectory], world: World | None) -> bytes:
    """The first and last training rounds and the greedy episode, one panel each, on the world."""
    keys = [k for k in PANELS if k in trajs]
    fig = _figure(4.2 * len(keys), 3.6)
    axes = np.atleast_1d(fig.subplots(1, len(keys)))
    for ax, key in zip(axes, keys, strict=True):
        draw_world(ax, world)
        pts = np.asarray(trajs[key], dtype=float)
        ax.plot(pts[:, 0], pts[:, 1], color=COLORS[key], lw=1)
        ax.plot(pts[-1, 0], pts[-1, 1], marker="o", color=COLORS[key])
        ax.set_title(f"{PANELS[key]} ({len(pts) - 1} steps)")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    return _png(fig)


def animation(traj: Trajectory, world: World | None, robot_radius: float, frames: int = 80, fps: int = 12) -> bytes:
    """A GIF of one episode: the robot disc, its heading and its trail, `frames` frames at most."""
    pts = np.asarray(traj, dtype=float)
    stride = max(1, math.ceil(len(pts) / frames))
    indices = [*range(0, len(pts), stride)]
    if indices[-1] != len(pts) - 1:
        indices.append(len(pts) - 1)
    fig = _figure(5.6, 4.2)
    ax = fig.subplots()
    draw_world(ax, world)
    # No axes: the walls frame the world, and tick labels would cost most of every frame.
    ax.set_axis_off()
    ax.set_title("greedy episode")
    (trail,) = ax.plot([], [], color="tab:green", lw=1)
    robot = ax.add_patch(Circle((pts[0, 0], pts[0, 1]), robot_radius, fc="tab:blue", ec="k"))
    (heading,) = ax.plot([], [], color="k", lw=1.5)
    label = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize="small")
    # Lay the figure out once: the constrained layout would be solved again for every frame.
    fig.canvas.draw()
    fig.set_layout_engine("none")
    writer = PillowWriter(fps=fps)
    # PillowWriter writes to a path; write it beside nothing we keep, then hand back bytes.
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "episode.gif"
        with writer.saving(fig, str(path), dpi=70):
            for i in indices:
                x, y, h = pts[i]
                trail.set_data(pts[: i + 1, 0], pts[: i + 1, 1])
                robot.center = (x, y)
                reach = 2 * robot_radius
                heading.set_data([x, x + reach * math.cos(h)], [y, y + reach * math.sin(h)])
                label.set_text(f"step {i}")
                writer.grab_frame()
        return path.read_bytes()


# ---------------------------------------------------------------- a sweep


def ablation_bars(agg: dict[str, Any]) -> bytes:
    """`ablation_figure` as PNG."""
    return _png(ablation_figure(agg))


def ablation_figure(agg: dict[str, Any]) -> Figure:
    """One panel per metric: each point's mean with its 95% interval; the base in orange.
    A panel's axis spans its metric's range (rates and SPL: 0 to 1) or starts at its lower
    bound (0 for counts and times, 1 for rounds); counts and rounds get whole-number ticks, a
    panel whose values are all 0 spans 0 to 1 (not matplotlib's +-0.05 around nothing), and
    one no run has, no ticks."""
    metrics = agg["metrics"]
    points = agg["points"]
    cols = 4
    rows = math.ceil(len(metrics) / cols)
    fig = _figure(3.6 * cols, 0.9 + 0.32 * len(points) * rows + 0.6 * rows)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharey=True)).ravel()
    labels = [p["label"] for p in points]
    y = np.arange(len(points))
    for ax, (key, title) in zip(axes[: len(metrics)], metrics.items(), strict=True):
        stats = [p["metrics"][key] for p in points]
        means = [s["mean"] if s["mean"] is not None else np.nan for s in stats]
        lo = [s["mean"] - s["ci_low"] if s["ci_low"] is not None else 0 for s in stats]
        hi = [s["ci_high"] - s["mean"] if s["ci_high"] is not None else 0 for s in stats]
        colors = ["tab:orange" if not p["levels"] else "tab:blue" for p in points]
        ax.barh(y, means, xerr=[lo, hi], color=colors, capsize=3, ecolor="k")
        if all(s["mean"] is None for s in stats):
            ax.text(0.5, 0.5, "no run has this metric", transform=ax.transAxes, ha="center", color="0.4")
        _bound_axis(ax, METRIC.get(key), stats)
        ax.set_title(title, fontsize="small")
        ax.tick_params(labelsize="small")
    for ax in axes[len(metrics) :]:
        ax.set_visible(False)
    for ax in axes[::cols]:
        ax.set_yticks(y, labels)
    axes[0].invert_yaxis()
    return fig


def _bound_axis(ax: Any, metric: Any, stats: Sequence[dict[str, Any]]) -> None:
    """A panel's value axis within its metric's range (`ablation_bars`)."""
    ends = [v for s in stats for v in (s["mean"], s["ci_low"], s["ci_high"]) if v is not None]
    if not ends:  # no run has it: no axis either
        ax.set_xticks([])
        return
    if metric is None or metric.low is None:
        return
    if metric.high is not None:  # rates and SPL: the whole range
        ax.set_xlim(metric.low, metric.high)
    else:  # every value at the bound (all 0): a unit span, not +-0.05 around nothing
        ax.set_xlim(metric.low, max(ends) * 1.05 if max(ends) > metric.low else metric.low + 1.0)
    if metric.integer:
        _integer_ticks(ax.xaxis)


def learning_curves(
    curves: dict[str, list[list[dict[str, Any]]]], ceilings: dict[str, dict[str, float]] | None = None
) -> bytes:
    """`curves_figure` as PNG."""
    return _png(curves_figure(curves, ceilings))


def curves_figure(
    curves: dict[str, list[list[dict[str, Any]]]], ceilings: dict[str, dict[str, float]] | None = None
) -> Figure:
    """Steps and entropy per training round, mean over seeds with a 95% band, one line per
    point; a band is clipped to [0, the point's ceiling] (`ceilings[label]`: its world's
    `max_steps` and log2 of its number of actions, where known); whole-number round ticks."""
    fig = _figure(11, 4)
    ax_steps, ax_h = fig.subplots(1, 2)
    for label, runs in curves.items():
        for ax, key in ((ax_steps, "steps"), (ax_h, "entropy")):
            x, stats = _by_round(runs, key, high=(ceilings or {}).get(label, {}).get(key))
            if not x:
                continue
            (line,) = ax.plot(x, [s.mean for s in stats], label=label, lw=1.2)
            if all(s.ci_low is not None for s in stats):
                lows, highs = [s.ci_low for s in stats], [s.ci_high for s in stats]
                ax.fill_between(x, lows, highs, color=line.get_color(), alpha=0.15)
    ax_steps.set_title("steps per round (mean, 95% CI)")
    ax_steps.set_xlabel("training round")
    ax_steps.set_ylabel("steps")
    ax_h.set_title("entropy per round (mean, 95% CI)")
    ax_h.set_xlabel("training round")
    ax_h.set_ylabel("entropy (bits)")
    for ax in (ax_steps, ax_h):
        _integer_ticks(ax.xaxis)
    ax_steps.legend(fontsize="x-small")
    return fig


# ---------------------------------------------------------------- over seeds (opnav reproduce)


def band_per_round(curves: dict[str, list[list[dict[str, Any]]]], key: str, title: str, ylabel: str) -> bytes:
    """One training-round metric, mean over seeds with a 95% band, one line per variant."""
    fig = _figure(6.4, 3.6)
    ax = fig.subplots()
    for label, runs in curves.items():
        x, stats = _by_round(runs, key)
        if not x:
            continue
        (line,) = ax.plot(x, [s.mean for s in stats], label=label, lw=1.4, marker=".")
        if all(s.ci_low is not None for s in stats):
            ax.fill_between(
                x, [s.ci_low for s in stats], [s.ci_high for s in stats], color=line.get_color(), alpha=0.18
            )
    ax.set_title(title)
    ax.set_xlabel("training round")
    _integer_ticks(ax.xaxis)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize="small")
    return _png(fig)


def _by_round(
    runs: list[list[dict[str, Any]]], key: str, only_reached: bool = False, high: float | None = None
) -> tuple[list[int], list[Any]]:
    by_round: dict[int, list[float]] = {}
    for episodes in runs:
        for e in _train(episodes):
            if e.get(key) is not None and (e["reached"] or not only_reached):
                by_round.setdefault(e["episode"], []).append(e[key])
    x = sorted(by_round)
    return x, [_round_stat(by_round[r], high) for r in x]


def ending_steps(curves: dict[str, list[list[dict[str, Any]]]]) -> bytes:
    """Fig. 5(b): the ending step of each successful round, every seed a dot, the mean a line."""
    fig = _figure(6.4, 3.6)
    ax = fig.subplots()
    for i, (label, runs) in enumerate(curves.items()):
        color = f"C{i}"
        pts = [
            (e["episode"] + 0.15 * (i - 0.5), e["steps"]) for episodes in runs for e in _train(episodes) if e["reached"]
        ]
        if pts:
            ax.scatter(*zip(*pts, strict=True), s=9, color=color, alpha=0.5)
        x, stats = _by_round(runs, "steps", only_reached=True)
        ax.plot(x, [s.mean for s in stats], color=color, lw=1.4, label=f"{label} ({len(pts)} successful rounds)")
    ax.set_title("ending step of successful rounds")
    ax.set_xlabel("training round")
    _integer_ticks(ax.xaxis)
    ax.set_ylabel("steps to the goal")
    ax.legend(fontsize="small")
    return _png(fig)


def paths_on_worlds(panels: Sequence[tuple[str, World | None, Trajectory]]) -> bytes:
    """One panel per (title, world, trajectory)."""
    fig = _figure(4.2 * len(panels), 3.6)
    axes = np.atleast_1d(fig.subplots(1, len(panels)))
    for i, (ax, (title, world, traj)) in enumerate(zip(axes, panels, strict=True)):
        draw_world(ax, world)
        pts = np.asarray(traj, dtype=float)
        ax.plot(pts[:, 0], pts[:, 1], color=f"C{i}", lw=1)
        ax.plot(pts[-1, 0], pts[-1, 1], marker="o", color=f"C{i}")
        ax.set_title(title, fontsize="small")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    return _png(fig)
