"""Terminal rendering with rich: run and sweep progress, component and plugin listings, the
sweep aggregate and the evaluation tables."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich import box
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from opnav.commands import numbers
from opnav.commands.terminal import Heartbeat, make_console
from opnav.core.config import Resolved
from opnav.core.entries import Registry
from opnav.core.kinds import KINDS, kind_named
from opnav.core.lifecycle import Outcome
from opnav.core.runner import Reporter
from opnav.core.types import EpisodeStats

if TYPE_CHECKING:
    from opnav.experiments.sweep.design import Plan, RunPlan
    from opnav.experiments.sweep.engine import SweepOutcome


class RichReporter(Reporter):
    """A progress bar over the rounds and one compact line per episode."""

    def __init__(self, console: Console | None = None, quiet: bool = False) -> None:
        self.console = console or make_console()
        self.quiet = quiet
        self.progress: Progress | None = None

    def start(self, resolved: Resolved, run_dir: Path | None) -> None:
        self.deploy = resolved.run.procedure.deploy
        names = ", ".join(f"{slot}={e.spec.name}" for slot, (e, _) in resolved.components.items())
        self.console.print(f"[bold]opnav run[/] seed={resolved.run.seed} {escape(names)}")
        if run_dir is not None:
            self.console.print(f"run directory: {escape(str(run_dir))}")
        episodes = resolved.run.procedure.episodes
        self.heartbeat = Heartbeat(self.console, "rounds", episodes)
        if not self.console.is_terminal:  # the heartbeat says how far; a bar would leave an empty line
            return
        self.progress = Progress(
            TextColumn("rounds"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=self.console,
            transient=True,
        )
        self.progress.start()
        self.task = self.progress.add_task("rounds", total=episodes)

    def episode(self, stats: EpisodeStats) -> None:
        x = stats.extras
        parts = [
            f"{stats.phase} {stats.episode:>3}",
            f"steps {stats.steps:>5}",
            f"collisions {stats.collisions:>4}",
            "[green]reached[/]" if stats.reached else "[red]not reached[/]",
            f"path {numbers.metres(stats.path_length):>8}",
        ]
        if "entropy" in x:
            parts.append(f"entropy {x['entropy']:.3f}")
        if "temperature" in x:
            parts.append(f"T {x['temperature']:.3g}")
        if "robots" in x:
            parts.append(f"{x['robots_reached']}/{x['robots']} robots reached")
        if stats.phase == "train" and stats.wall_s > 0:
            parts.append(numbers.per_second(stats.steps / stats.wall_s))
        if not self.quiet:
            self.console.print("  ".join(parts))
        if stats.phase == "train":
            if self.progress is not None:
                self.progress.advance(self.task)
            if self.quiet:
                self.heartbeat.tick()

    def end(self, outcome: Outcome) -> None:
        if self.progress is not None:
            self.progress.stop()
        summary = outcome.summary
        t = summary["training"]
        state = "complete" if summary["complete"] else "[red]incomplete[/]"
        rate = numbers.fraction(t["success_rate"])
        rounds = f"{summary['episodes']} rounds, success rate {rate}, " if summary["episodes"] else ""
        self.console.print(
            f"{state}: {rounds}{summary['steps_total']} steps in {numbers.seconds(summary['wall_s'])} "
            f"({numbers.per_second(summary['steps_per_s'])})"
        )
        ev = summary.get("evaluation")
        if ev:
            self.console.print(
                f"deployed ({self.deploy}): {'reached' if ev['success'] else 'not reached'}, "
                f"collisions {ev['collisions']}, path {numbers.metres(ev['path_length'])} "
                f"(optimal {numbers.metres(ev['optimal_length'])}), SPL {numbers.fraction(ev['spl'])}"
            )


def components_data(registry: Registry, kind: str | None) -> list[dict[str, Any]]:
    """Every component (of `kind`, when given) as data: what `opnav components --json` prints."""
    out = []
    for k in [kind_named(kind).name] if kind else list(KINDS):
        for name in registry.names(k):
            plugin, distribution = registry.provider(k, name)
            about = registry.describe(k, name)
            options = {o: {f: v for f, v in about["options"][o].items() if f != "shown"} for o in about["options"]}
            out.append(
                {
                    "kind": k,
                    "name": name,
                    "aliases": about["aliases"],
                    "plugin": plugin,
                    "distribution": distribution,
                    "summary": about["summary"],
                    "options": options,
                }
            )
    return out


def plugins_data(registry: Registry) -> dict[str, Any]:
    """The loaded plugins and the problems met loading them: what `opnav plugins --json` prints."""
    plugins = [
        {
            "plugin": name,
            "distribution": registry.distributions.get(name, "?"),
            "hooks": sorted(h.name for h in registry.pm.get_hookcallers(plugin) or ()),
            "import_s": round(registry.import_s[name], 3) if name in registry.import_s else None,
        }
        for name, plugin in sorted(registry.pm.list_name_plugin(), key=lambda p: p[0])
    ]
    return {"plugins": plugins, "problems": list(registry.problems)}


def slow_imports(registry: Registry) -> list[str]:
    """One line per installed plugin whose import took more than `SLOW_IMPORT_S` (its time),
    which every `opnav` command using one of its components or commands pays."""
    from opnav.core.registry import SLOW_IMPORT_S

    return [
        f"plugin '{name}' took {numbers.seconds(s)} to import, which every opnav command using it pays: import "
        "numpy, pydantic and the like inside the hook and the factory (docs/plugins/tutorial.md, Part 1, step 3)"
        for name, s in sorted(registry.import_s.items())
        if s > SLOW_IMPORT_S
    ]


def print_components(registry: Registry, kind: str | None, verbose: bool, console: Console | None = None) -> None:
    console = console or make_console()
    for k in [kind_named(kind).name] if kind else list(KINDS):
        table = Table(title=KINDS[k].plural.replace("_", " "), title_justify="left", show_lines=verbose)
        for col in ("name", "aliases", "plugin"):  # names are never split: the prose columns wrap instead
            table.add_column(col, no_wrap=True)
        for col in ("summary", "options"):
            table.add_column(col, overflow="fold")
        for name in registry.names(k):
            about = registry.describe(k, name)
            plugin = registry.provider(k, name)[0]
            cells = (name, ", ".join(about["aliases"]), plugin, about["summary"], _options(about["options"], verbose))
            table.add_row(*map(escape, cells))
        console.print(table)


def _options(options: dict[str, dict[str, Any]], verbose: bool) -> str:
    lines = []
    for name, option in options.items():
        line = f"{name}: {option['type']} = {option['shown']}"
        if verbose and option["description"]:
            line += f"  - {option['description']}"
        lines.append(line)
    return "\n".join(lines) or "-"


def print_plugins(registry: Registry, console: Console | None = None) -> None:
    console = console or make_console()
    table = Table(title="plugins", title_justify="left")
    for col in ("plugin", "distribution", "import", "hooks"):
        table.add_column(col, overflow="fold")
    data = plugins_data(registry)
    for p in data["plugins"]:
        took = "-" if p["import_s"] is None else numbers.seconds(p["import_s"])
        table.add_row(*map(escape, (p["plugin"], p["distribution"], took, ", ".join(p["hooks"]))))
    console.print(table)
    for line in data["problems"]:
        console.print(f"[yellow]skipped:[/] {escape(line)}")
    for line in slow_imports(registry):
        console.print(f"[yellow]slow import:[/] {escape(line)}")


# ---------------------------------------------------------------- opnav sweep


class SweepProgress:
    """A sweep's `SweepListener` (`opnav.experiments.sweep.engine`): a progress bar over its
    runs and one line per finished run (`quiet`: none), failure, retry and rerun."""

    def __init__(self, console: Console, quiet: bool = False) -> None:
        self.console, self.quiet = console, quiet
        self.progress: Progress | None = None

    def rerun(self, run_id: str, problem: str) -> None:
        self.console.print(f"[yellow]rerun[/] {run_id}: {escape(problem)}")

    def begin(self, plan: Plan, outcome: SweepOutcome, backend: str) -> None:
        self.console.print(
            f"[bold]opnav sweep[/] {escape(plan.name)}: {len(plan.points)} points x {len(plan.seeds)} seeds = "
            f"{outcome.total} runs, {outcome.skipped} already finished; backend {backend}; {escape(str(plan.out))}"
        )
        columns = (TextColumn("runs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
        self.progress = Progress(*columns, console=self.console)
        self.progress.start()
        self.bar = self.progress.add_task("runs", total=outcome.total, completed=outcome.skipped)

    def batching(self, lockstep: int, cells: int, one_by_one: Sequence[str]) -> None:
        if lockstep:
            self.console.print(f"lockstep: the seeds of {lockstep} of {cells} cells run together")
        if one_by_one:
            self.console.print(f"one by one: {escape('; '.join(one_by_one))}")

    def done(self, run: RunPlan, label: str, summary: dict[str, Any]) -> None:
        if self.progress is not None:
            self.progress.advance(self.bar)
        if not self.quiet:
            rate = summary["training"]["success_rate"]
            greedy = "reached" if (summary.get("evaluation") or {}).get("success") else "not reached"
            train = "-" if rate is None else f"{rate:.2f}"
            self._line("done", run, label, f"{summary['wall_s']:.1f} s, training success {train}, greedy {greedy}")

    def failed(self, run: RunPlan, label: str, message: str) -> None:
        self._line("[red]failed[/]", run, label, message)

    def retry(self, run: RunPlan, label: str, message: str) -> None:
        self._line("[yellow]retry[/]", run, label, message)

    def interrupted(self, outcome: SweepOutcome, out: Path) -> None:
        self.console.print(
            f"interrupted: {outcome.skipped + outcome.written}/{outcome.total} runs finished and kept in {out}; "
            "run the same command again to resume"
        )

    def end(self) -> None:
        if self.progress is not None:
            self.progress.stop()

    def _line(self, head: str, run: RunPlan, label: str, tail: str) -> None:
        self.console.print(f"{head}  {run.id}  {escape(label)}  seed {run.seed}: {escape(tail)}")


def print_aggregate(agg: dict[str, Any], console: Console | None = None) -> None:
    """The aggregate as a rich table: one row per point, mean±95% half-width per metric."""
    from opnav.experiments.sweep.aggregate import METRICS, format_stat

    console = console or Console()
    shorts = {m.key: m.short for m in METRICS}
    table = Table(
        title=escape(f"sweep {agg['sweep']}: {agg['design']}, {len(agg['seeds'])} seeds, mean±95% CI"),
        title_justify="left",
        caption=escape("; ".join(f"{p['label']} = {', '.join(p['same_as'])}" for p in agg["points"] if p["same_as"]))
        or None,
        caption_justify="left",
        box=box.SIMPLE_HEAD,
    )
    table.add_column("point", overflow="fold", min_width=8)
    table.add_column("runs", justify="right", no_wrap=True)
    for key in agg["metrics"]:
        table.add_column(shorts.get(key, key), justify="right")
    for p in agg["points"]:
        cells = [format_stat(p["metrics"][m], p["finished"]) for m in agg["metrics"]]
        table.add_row(escape(p["label"]), f"{p['finished']}/{p['runs']}", *cells)
    console.print(table)


# ---------------------------------------------------------------- opnav eval


def _num(v: Any, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _success(a: dict[str, Any]) -> tuple[str, str]:
    """`k/n` and the Wilson interval of an aggregate, as table cells."""
    if not a["evaluated"]:
        return "-", "-"
    low, high = a["success_ci95"]
    return f"{a['successes']}/{a['evaluated']}", f"{low:.2f}-{high:.2f}"


def print_report(report: dict[str, Any], console: Console) -> None:
    """A one-world report as a rich table: one row per episode, then the means, the success
    rate with its interval and the unsolvable tasks."""
    source = f"run {report['run_dir']}" if report["run_dir"] else "controller"
    title = escape(f"opnav eval: {report['learner']} ({source}) on {report['world_file']}")
    table = Table(title=title, title_justify="left")
    columns = ("task", "start (m)", "goal (m)", "success", "collisions", "steps", "time (s)", "path (m)", "optimal (m)")
    for col in (*columns, "SPL", "BARN"):
        table.add_column(col, justify="left" if col in ("start (m)", "goal (m)") else "right")
    for row in report["episodes"]:
        table.add_row(
            str(row["task"]),
            "{:.2f}, {:.2f}".format(*row["start"]),
            "{:.2f}, {:.2f}".format(*row["goal"]),
            "[green]yes[/]" if row["success"] else ("[red]stuck[/]" if row["stuck"] else "[red]no[/]"),
            str(row["collisions"]),
            str(row["steps"]),
            _num(row.get("time_s"), ".1f"),
            _num(row["path_length"], ".2f"),
            _num(row["optimal_length"], ".2f"),
            numbers.fraction(row["spl"]),
            numbers.fraction(row.get("barn")),
        )
    m = report["mean"]
    table.add_section()
    table.add_row(
        f"mean of {len(report['episodes'])}",
        "",
        "",
        numbers.fraction(m["success"]),
        _num(m["collisions"], ".1f"),
        _num(m["steps"], ".0f"),
        _num(m.get("time_s"), ".1f"),
        _num(m["path_length"], ".2f"),
        _num(m["optimal_length"], ".2f"),
        numbers.fraction(m["spl"]),
        numbers.fraction(m.get("barn")),
    )
    console.print(table)
    a = report["aggregate"]
    if a["evaluated"]:
        k_n, ci = _success(a)
        console.print(f"success {k_n} (95% interval {ci})")
    for u in report["unsolvable"]:
        console.print(f"[yellow]task {u['task']} unsolvable for this robot:[/] {escape(u['reason'])}")


def print_suite(report: dict[str, Any], console: Console) -> None:
    """A suite report as a rich table: one row per world, then the overall row."""
    source = f"run {report['run_dir']}" if report["run_dir"] else "controller"
    title = escape(f"opnav eval: {report['learner']} ({source}) on {len(report['maps'])} worlds")
    table = Table(title=title, title_justify="left")
    columns = ("world", "tasks", "unsolvable", "success", "95% interval", "SPL", "BARN", "collisions", "path/opt")
    for col in (*columns, "path/scen", "stuck"):
        table.add_column(col, justify="left" if col == "world" else "right")
    labels = _labels([m["world_file"] for m in report["maps"]])

    def row(label: str, a: dict[str, Any]) -> None:
        table.add_row(
            label,
            str(a["tasks"]),
            str(a["unsolvable"]),
            *_success(a),
            numbers.fraction(a["spl"]),
            numbers.fraction(a.get("barn")),
            _num(a["collisions"], ".1f"),
            _num(a["length_ratio"], ".2f"),
            _num(a["scen_length_ratio"], ".2f"),
            str(a["stuck"]),
        )

    for label, m in zip(labels, report["maps"], strict=True):
        row(escape(label), m["aggregate"])
    table.add_section()
    row(f"overall ({len(report['maps'])} worlds)", report["overall"])
    console.print(table)


def _labels(worlds: Sequence[str]) -> list[str]:
    """Each world by its file name, or by its whole path where two share a name."""
    names = [Path(w).name for w in worlds]
    return [n if names.count(n) == 1 else w for n, w in zip(names, worlds, strict=True)]
