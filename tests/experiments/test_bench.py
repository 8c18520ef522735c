"""`python -m opnav.bench` is not part of the suite; its parts are, on tiny sizes, so the
benchmark keeps running as the code under it changes."""

from __future__ import annotations

import json
import math

from opnav.core import records
from opnav.experiments import bench


def test_module_costs_time_every_per_step_method(registry):
    costs = bench.module_costs(registry, 30, 1)
    assert {"sensor.sense", "learner.update", "selector.select"} <= set(costs)
    assert all(v > 0 and math.isfinite(v) for v in costs.values())


def test_batched_throughput_counts_the_extra_rounds_only(registry):
    got = bench.batched(registry, (2,), 1, 20)
    assert got[2] > 0 and got["one_by_one_per_cpu_s"] > 0
    assert set(got["build_ms_per_seed"]) == {2}


def test_raw_figures_are_written_as_json_with_numbered_keys(tmp_path):
    path = tmp_path / "bench.json"
    records.write_json(path, bench._finite({"batched": {"one_by_one": 1.0, 4: math.inf, 64: (1, 2)}}))
    assert json.loads(path.read_text()) == {"batched": {"4": None, "64": [1, 2], "one_by_one": 1.0}}
