"""Per design point, over seeds: mean and 95% confidence interval of each sweep metric.

The interval is mean +- t(0.975, n-1) * sd / sqrt(n), Student's t with the sample standard
deviation, clipped to the quantity's range (`bounded`: counts, rounds and times are not
negative, SPL lies in [0, 1]), and for the success rates Wilson's score interval
(`proportion_ci`), which stays inside [0, 1]; one seed gives a mean and no interval. A
metric a run does not have (the path ratio of a failed greedy episode, the convergence round
of a run that never converged) is left out of that metric's mean, and `n` says how many runs
it is over.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from opnav.core import records
from opnav.core.errors import DamagedFileError, OpnavError

#: t(0.975, df) for df = 1..30, the two-sided 95% quantiles of Student's t.
T975 = (
    12.706204736, 4.302652730, 3.182446305, 2.776445105, 2.570581836,
    2.446911851, 2.364624252, 2.306004135, 2.262157163, 2.228138852,
    2.200985160, 2.178812830, 2.160368656, 2.144786688, 2.131449546,
    2.119905299, 2.109815578, 2.100922040, 2.093024054, 2.085963447,
    2.079613845, 2.073873068, 2.068657610, 2.063898562, 2.059538553,
    2.055529439, 2.051830516, 2.048407142, 2.045229642, 2.042272456,
)  # fmt: skip
Z975 = 1.959963984540054


def t_quantile_975(df: int) -> float:
    """t(0.975, df): the table up to 30 degrees of freedom, then the Cornish-Fisher
    expansion around the normal quantile (error below 1e-5 beyond 30)."""
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1 (got {df})")
    if df <= len(T975):
        return T975[df - 1]
    z = Z975
    return (
        z
        + (z**3 + z) / (4 * df)
        + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
        + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3)
    )


@dataclass(frozen=True)
class Stat:
    """Mean and 95% interval of one metric over `n` runs (None where undefined)."""

    n: int
    mean: float | None
    sd: float | None
    ci_low: float | None
    ci_high: float | None


def mean_ci(values: Sequence[float | None]) -> Stat:
    """Mean, sample standard deviation and t interval of the values that are not None."""
    xs = [float(v) for v in values if v is not None]
    n = len(xs)
    if n == 0:
        return Stat(0, None, None, None, None)
    mean = math.fsum(xs) / n
    if n == 1:
        return Stat(1, mean, None, None, None)
    sd = math.sqrt(math.fsum((x - mean) ** 2 for x in xs) / (n - 1))
    half = t_quantile_975(n - 1) * sd / math.sqrt(n)
    return Stat(n, mean, sd, mean - half, mean + half)


def bounded(stat: Stat, low: float | None, high: float | None = None) -> Stat:
    """`stat` with its interval clipped to the quantity's range [low, high] (None: no bound).
    With few seeds the t interval leaves it (2 seeds: t = 12.7, so collisions of 3 and 40
    gave -214 to 257); the range holds every value, so the clipped interval loses none of
    its coverage and still holds the mean."""
    if stat.ci_low is None or stat.ci_high is None:
        return stat
    lo = stat.ci_low if low is None else max(float(low), stat.ci_low)
    hi = stat.ci_high if high is None else min(float(high), stat.ci_high)
    return Stat(stat.n, stat.mean, stat.sd, lo, hi)


def proportion_ci(values: Sequence[float | None]) -> Stat:
    """`mean_ci` of values in [0, 1] with the Wilson interval of their mean over the `n` runs
    in place of the t interval, which left [0, 1] (-0.075 to 1.075 for 7 of 8 seeds). For
    0/1 values it is Wilson's own; for per-run rates it errs wide, since a value in [0, 1]
    with mean p has a variance of at most p (1 - p) (the Bhatia-Davis inequality)."""
    stat = mean_ci(values)
    if stat.mean is None or stat.ci_low is None:
        return stat
    low, high = wilson(stat.mean * stat.n, stat.n)
    return Stat(stat.n, stat.mean, stat.sd, low, high)


def wilson(successes: float, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95% Wilson score interval of a proportion (E. B. Wilson, 1927): unlike the normal
    interval it stays inside [0, 1] and does not shrink to a point at 0/n or n/n."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class Metric:
    """A number read from a run's summary.json at `path`, within `low`..`high` (None: no
    bound); `integer` when it counts (collisions, rounds)."""

    key: str
    label: str
    short: str
    path: tuple[str, ...]
    proportion: bool = False  # a value in [0, 1]: its interval is `proportion_ci`'s
    low: float | None = 0.0
    high: float | None = None
    integer: bool = False

    def stat(self, summaries: Sequence[dict[str, Any]]) -> Stat:
        values = [self.read(s) for s in summaries]
        return proportion_ci(values) if self.proportion else bounded(mean_ci(values), self.low, self.high)

    def read(self, summary: dict[str, Any]) -> float | None:
        node: Any = summary
        for part in self.path:
            node = node.get(part) if isinstance(node, dict) else None
        return None if node is None else float(node)


#: what a sweep compares; names and definitions in docs/metrics.md.
METRICS: tuple[Metric, ...] = (
    Metric(
        "train_success", "training success rate", "train ok", ("training", "success_rate"), proportion=True, high=1.0
    ),
    Metric("greedy_success", "greedy success rate", "greedy ok", ("evaluation", "success"), proportion=True, high=1.0),
    Metric("length_ratio", "path-length ratio (greedy)", "len ratio", ("evaluation", "length_ratio")),
    Metric("spl", "SPL (greedy)", "SPL", ("evaluation", "spl"), high=1.0),
    Metric("time_s", "episode time, s (greedy)", "time s", ("evaluation", "time_s")),
    Metric("barn", "BARN score (greedy)", "BARN", ("evaluation", "barn"), high=1.0),
    Metric(
        "rounds_to_converge",
        "rounds to converge (max |dQ| < epsilon)",
        "conv dQ",
        ("training", "rounds_to_converge"),
        low=1.0,
        integer=True,
    ),
    Metric(
        "rounds_to_converge_success",
        "rounds to converge (success from then on)",
        "conv ok",
        ("training", "rounds_to_converge_success"),
        low=1.0,
        integer=True,
    ),
    Metric("train_collisions", "collisions during training", "collisions", ("training", "collisions"), integer=True),
    Metric("wall_s", "wall time (s)", "wall s", ("wall_s",)),
)

#: key -> Metric.
METRIC = {m.key: m for m in METRICS}


_RUN_ID = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,254}")
"""A run id names its folder: at most 255 characters (found: 416, `file name too long`)."""


def read_manifest(sweep_dir: Path) -> dict[str, Any]:
    """A sweep directory's schema-checked `sweep.json`; a damaged one is a `DamagedFileError`."""
    path = Path(sweep_dir) / "sweep.json"
    try:
        manifest = records.read_json(path)
    except FileNotFoundError:
        raise OpnavError(f"{sweep_dir}: not a sweep directory (no sweep.json)") from None
    problem = _manifest_problem(manifest)
    if problem:
        raise DamagedFileError(f"{path}: damaged: {problem}")
    return manifest


def _manifest_problem(m: Any) -> str | None:
    if not isinstance(m, dict):
        return f"expected a JSON object, found {type(m).__name__}"
    for key, kind in (("name", str), ("design", str), ("seeds", list), ("points", list)):
        if not isinstance(m.get(key), kind):
            return f"'{key}' must be a {'string' if kind is str else 'list'}"
    for i, p in enumerate(m["points"]):
        if not isinstance(p, dict):
            return f"points[{i}] must be an object"
        if not isinstance(p.get("label"), str) or not isinstance(p.get("levels"), dict):
            return f"points[{i}] needs a 'label' string and a 'levels' object"
        if not isinstance(p.get("same_as", []), list) or not isinstance(p.get("runs"), list):
            return f"points[{i}] needs 'runs' and 'same_as' lists"
        for j, r in enumerate(p["runs"]):
            if not (isinstance(r, dict) and isinstance(r.get("id"), str) and _RUN_ID.fullmatch(r["id"])):
                return f"points[{i}].runs[{j}] needs an 'id' naming a run directory"
    return None


def read_summary(run_dir: Path) -> dict[str, Any] | None:
    """A finished run's schema-checked summary; None while the run is not finished (no
    summary.json). A damaged one raises `DamagedFileError` naming the file."""
    return records.read_summary(run_dir)


def aggregate(sweep_dir: Path) -> dict[str, Any]:
    """`aggregate.json`: the manifest's points with each metric's Stat over finished runs.

    A run whose summary.json is damaged counts as unfinished; its file is listed under
    `damaged` (present only when some are)."""
    sweep_dir = Path(sweep_dir)
    manifest = read_manifest(sweep_dir)
    points = []
    damaged: list[str] = []
    for point in manifest["points"]:
        summaries = []
        for r in point["runs"]:
            try:
                s = read_summary(sweep_dir / "runs" / r["id"])
            except DamagedFileError as exc:
                damaged.append(str(exc))
                continue
            if s is not None and s["complete"]:
                summaries.append(s)
        points.append(
            {
                "label": point["label"],
                "levels": point["levels"],
                "same_as": point.get("same_as", []),
                "runs": len(point["runs"]),
                "finished": len(summaries),
                "metrics": {m.key: asdict(m.stat(summaries)) for m in METRICS},
            }
        )
    agg = {
        "sweep": manifest["name"],
        "design": manifest["design"],
        "seeds": manifest["seeds"],
        "confidence": 0.95,
        "metrics": {m.key: m.label for m in METRICS},
        "complete": all(p["finished"] == p["runs"] for p in points),
        "points": points,
    }
    if damaged:
        agg["damaged"] = damaged
    return agg


def to_csv(agg: dict[str, Any]) -> str:
    """One row per point: its levels, run counts, and n / mean / interval per metric."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    stats = ("n", "mean", "ci_low", "ci_high")
    writer.writerow(["point", "levels", "runs", "finished", *(f"{m}_{s}" for m in agg["metrics"] for s in stats)])
    for p in agg["points"]:
        levels = "; ".join(f"{k}={v}" for k, v in p["levels"].items())
        cells = [_cell(p["metrics"][m][s]) for m in agg["metrics"] for s in stats]
        writer.writerow([p["label"], levels, p["runs"], p["finished"], *cells])
    return buf.getvalue()


def _cell(value: float | None) -> str:
    return "" if value is None else f"{value:.6g}"


def write_aggregate(sweep_dir: Path, agg: dict[str, Any]) -> tuple[Path, Path]:
    """Write aggregate.csv and aggregate.json into the sweep directory, each atomically."""
    csv_path, json_path = Path(sweep_dir) / "aggregate.csv", Path(sweep_dir) / "aggregate.json"
    records.write_atomic(csv_path, to_csv(agg))
    records.write_json(json_path, agg)
    return csv_path, json_path


def _num(x: float, digits: int = 3) -> str:
    return f"{x:.0f}" if abs(x) >= 10**digits else f"{x:.{digits}g}"


def format_stat(stat: dict[str, Any], finished: int) -> str:
    """`mean ±half-width` (so a narrow column wraps at the ±), or `mean [low, high]` for an
    interval not centred on the mean (Wilson's, one clipped to its range: a ± would reach
    past the bound), with the count when some finished runs lack the metric."""
    if stat["mean"] is None:
        return "-"
    mean, low, high = stat["mean"], stat["ci_low"], stat["ci_high"]
    text = _num(mean)
    if low is not None and high is not None:
        half = (high - low) / 2
        centred = math.isclose(mean - low, high - mean, rel_tol=1e-6, abs_tol=1e-12)
        text += f" ±{_num(half, 2)}" if centred else f" [{_num(low, 2)}, {_num(high, 2)}]"
    if stat["n"] < finished:
        text += f" n={stat['n']}"
    return text
