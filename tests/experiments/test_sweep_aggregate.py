"""Aggregation: the t quantile, mean and interval, and the files a sweep writes."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest

from opnav.core import records
from opnav.experiments.sweep.aggregate import (
    METRICS,
    aggregate,
    format_stat,
    mean_ci,
    t_quantile_975,
    to_csv,
    write_aggregate,
)


def t_cdf(x: float, df: int) -> float:
    """Student's t CDF by integrating its density from 0 (the density is symmetric)."""
    grid = np.linspace(0.0, x, 400_001)
    log_c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    density = np.exp(log_c - (df + 1) / 2 * np.log1p(grid**2 / df))
    return 0.5 + float(np.sum((density[1:] + density[:-1]) / 2 * np.diff(grid)))


@pytest.mark.parametrize("df", [1, 2, 3, 5, 10, 19, 30, 31, 45, 100, 1000])
def test_the_t_quantile_puts_97_5_percent_below_it(df):
    assert t_cdf(t_quantile_975(df), df) == pytest.approx(0.975, abs=2e-6)


def test_mean_and_interval():
    s = mean_ci([1.0, 2.0, 3.0, 4.0])
    sd = math.sqrt(5 / 3)
    assert (s.n, s.mean, s.sd) == (4, 2.5, pytest.approx(sd))
    assert s.ci_high - s.mean == pytest.approx(3.182446305 * sd / 2)
    assert mean_ci([None, 2.0]) == mean_ci([2.0]) and mean_ci([2.0]).ci_low is None
    assert mean_ci([]).mean is None and mean_ci([None]).n == 0


def test_intervals_are_clipped_to_each_quantitys_range():
    """2 seeds: t(0.975, 1) = 12.7, so the t interval of 3 and 40 collisions ran from -214."""
    from opnav.experiments.sweep.aggregate import METRIC, bounded

    raw = mean_ci([3.0, 40.0])
    assert raw.ci_low == pytest.approx(-213.565, abs=1e-3)
    clipped = bounded(raw, 0.0)
    assert (clipped.n, clipped.mean, clipped.sd, clipped.ci_low, clipped.ci_high) == (
        2, 21.5, raw.sd, 0.0, raw.ci_high
    )  # fmt: skip
    assert bounded(mean_ci([0.2, 0.9]), 0.0, 1.0).ci_high == 1.0 and bounded(mean_ci([2.0]), 0.0) == mean_ci([2.0])
    summaries = [{"training": {"collisions": 3, "rounds_to_converge": 1}, "wall_s": 0.01},
                 {"training": {"collisions": 40, "rounds_to_converge": 9}, "wall_s": 0.2}]  # fmt: skip
    for key, low in (("train_collisions", 0.0), ("rounds_to_converge", 1.0), ("wall_s", 0.0)):
        stat = METRIC[key].stat(summaries)
        assert stat.ci_low == low and stat.ci_low <= stat.mean <= stat.ci_high
    assert METRIC["spl"].high == 1.0 and METRIC["train_collisions"].integer


def test_format_stat_shows_the_half_width_and_a_short_count():
    assert format_stat({"n": 3, "mean": 0.5, "ci_low": 0.25, "ci_high": 0.75}, 3) == "0.5 ±0.25"
    assert format_stat({"n": 1, "mean": 1234.4, "ci_low": None, "ci_high": None}, 4) == "1234 n=1"
    assert format_stat({"n": 0, "mean": None, "ci_low": None, "ci_high": None}, 4) == "-"
    # an interval clipped to its range (or Wilson's) is not centred: a ± would reach past the bound
    assert format_stat({"n": 2, "mean": 21.5, "ci_low": 0.0, "ci_high": 256.56}, 2) == "21.5 [0, 257]"
    assert format_stat({"n": 2, "mean": 1.0, "ci_low": 0.342, "ci_high": 1.0}, 3) == "1 [0.34, 1] n=2"


def _summary(success_rate: float, reached: bool, ratio: float | None) -> dict:
    return {
        "complete": True,
        "wall_s": 1.5,
        "episodes": 10,
        "training": {
            "success_rate": success_rate,
            "collisions": 4,
            "rounds_to_converge": None,
            "rounds_to_converge_success": 3,
        },
        "evaluation": {"success": reached, "length_ratio": ratio, "spl": 1 / ratio if ratio else 0.0},
    }


def test_aggregate_reads_finished_runs_and_writes_csv_and_json(tmp_path):
    manifest = {
        "name": "t",
        "design": "one-at-a-time",
        "seeds": [0, 1, 2],
        "points": [
            {"label": "base", "levels": {}, "same_as": [], "runs": [{"id": f"r{i}", "seed": i} for i in range(3)]},
            {"label": "x=1", "levels": {"x": "1"}, "same_as": [], "runs": [{"id": "q0", "seed": 0}]},
        ],
    }
    records.write_json(tmp_path / "sweep.json", manifest)
    for rid, summary in {
        "r0": _summary(0.5, True, 1.2),
        "r1": _summary(0.7, False, None),
        "r2": _summary(0.6, True, 1.4),
    }.items():
        (tmp_path / "runs" / rid).mkdir(parents=True)
        records.write_json(tmp_path / "runs" / rid / "summary.json", summary)
    (tmp_path / "runs" / "q0").mkdir()  # started, not finished: no summary.json
    agg = aggregate(tmp_path)
    base, other = agg["points"]
    assert (base["finished"], other["finished"], agg["complete"]) == (3, 0, False)
    assert base["metrics"]["train_success"]["mean"] == pytest.approx(0.6)
    assert base["metrics"]["greedy_success"]["mean"] == pytest.approx(2 / 3)
    assert base["metrics"]["length_ratio"]["n"] == 2 and base["metrics"]["rounds_to_converge"]["n"] == 0
    assert set(agg["metrics"]) == {m.key for m in METRICS}
    csv_path, json_path = write_aggregate(tmp_path, agg)
    assert json.loads(json_path.read_text()) == agg
    rows = list(csv.DictReader(io.StringIO(csv_path.read_text())))
    assert rows[0]["point"] == "base" and float(rows[0]["length_ratio_mean"]) == pytest.approx(1.3)
    assert rows[1]["levels"] == "x=1" and rows[1]["spl_mean"] == ""
    assert csv_path.read_text() == to_csv(agg)
