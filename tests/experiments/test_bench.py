"""`python -m opnav.bench` is not part of the suite; its parts are, on tiny sizes, so the
benchmark keeps running as the code under it changes."""

from __future__ import annotations

import json
import math
import string

import pytest

from opnav.core import records
from opnav.core.runner import build, run_episode
from opnav.experiments.bench import batched, drive, maps, modules, pipeline, processes
from opnav.experiments.bench.figures import TARGETS, Figure, Target, against, judge
from opnav.experiments.bench.record import record
from opnav.experiments.bench.shared import paper_config, program
from opnav.experiments.finite import finite


def test_the_recorded_steps_are_a_learning_round_s_steps(registry):
    resolved = paper_config(registry, 1, overrides=("world.max_steps=40",))
    rec = record(build(resolved, registry), 40)
    episode = run_episode(build(resolved, registry), 0, learn=True)
    assert not episode.stats.reached and [r.pose for r in rec.results] == episode.trajectory[1:]
    assert rec.poses == episode.trajectory[:-1] and rec.states[1:] == [t.next_state for t in rec.transitions[:-1]]


def test_module_costs_time_every_per_step_method(registry):
    costs = modules.module_costs(registry, 30, 1)
    assert {"sensor.sense", "learner.update", "selector.select"} <= set(costs)
    assert all(v > 0 and math.isfinite(v) for v in costs.values())


def test_batched_throughput_counts_the_extra_rounds_only(registry):
    got = batched.batched(registry, (2,), 1, 200)
    assert got[2] > 0 and got["one_by_one_per_cpu_s"] > 0
    assert set(got["build_ms_per_seed"]) == {2}


def test_the_generated_world_s_throughput_counts_the_extra_rounds_and_times_a_draw(registry):
    got = batched.generated(registry, 1, 20, n=2, repeats=1)
    assert set(got) == {"per_s", "build_ms_per_seed", "draw_ms_per_round"} and got["draw_ms_per_round"] > 0
    figures = batched.generated_figures(got, {batched.GENERATED_ROBOTS: 1.0})
    assert [f.key for f in figures][-1] == "generated_over_paper:64"


def test_the_extra_rounds_rate_is_taken_from_the_fastest_timings_of_each_run():
    assert batched.extra_rounds_rate([1.0, 0.5], 100, [0.9, 1.5], 300) == pytest.approx((500.0, 0.3))
    assert batched.extra_rounds_rate([1.0, 0.5], 100, [0.5, 0.6], 300) == (None, None)


def test_a_lockstep_rate_whose_longer_run_took_no_more_cpu_time_is_not_measured_and_has_no_verdict(
    registry, monkeypatch
):
    monkeypatch.setattr(batched.time, "process_time", lambda: 0.0)  # every run takes no CPU time
    got = batched.batched(registry, (4,), 1, 5, repeats=1)
    assert got[4] is None and got["one_by_one_per_cpu_s"] is None and got["build_ms_per_seed"] == {4: None}
    figures = batched.figures(got, robots=(4,))
    judge(figures)  # batched_per_s:4 has a target: a rate from a zero difference passed it
    assert all(f.value is None and f.ok is None for f in figures)
    assert next(f for f in figures if f.key == "batched_per_s:4").label == "lockstep, 4 seeds: not measured"


def test_the_pipeline_is_timed_between_its_references(registry, tmp_path):
    got = pipeline.pipeline_and_references(registry, 1, 30, tmp_path)
    assert got["pipeline_us"] > 0 and got["reference_us"] > 0 and got["pipeline_steps"] > 0
    keys = {f.key for f in pipeline.figures(got)}
    assert {"pipeline_us", "reference_over_pipeline", "irsim_over_pipeline"} <= keys


def test_map_costs_time_each_world_and_its_sensing(registry, tmp_path):
    got = maps.map_costs(registry, 1, 20, tmp_path, sides=(64,))
    assert set(got) == {"paper", "64x64"} and got["64x64"]["segments"] > got["paper"]["segments"]
    ratio = next(f for f in maps.figures(got) if f.key == "map_over_paper")
    assert ratio.value == pytest.approx(got["64x64"]["us"] / got["paper"]["us"])


@pytest.mark.slow
def test_the_paper_run_program_runs_the_cli_in_a_fresh_process():
    got = processes.paper_run(1)
    assert got["wall_s"] > 0 and got["peak_mb"] > 0 and got["torch_loaded"] is False


def test_the_shipped_templates_fill_in():
    world = string.Template(program("irsim-paper.yaml")).substitute(
        w=14, h=10, sx=2, sy=2, gx=11, gy=7, obstacles="  - {}"
    )
    assert "width: 14" in world and "{name: 'diff'}" in world
    sweep = string.Template(program("sweep.toml")).substitute(seeds=2, rounds=3, max_steps=40)
    assert "seeds = 2" in sweep and "max_steps = 40" in sweep
    compile(program("paper_run.py"), "paper_run.py", "exec")
    compile(program("launcher.py"), "launcher.py", "exec")


def test_a_target_passes_within_its_bound_misses_outside_and_has_no_verdict_without_a_value():
    figures = [
        Figure("a", "a", 3.0, "x"),
        Figure("b", "b", 1.0, "x"),
        Figure("c", "c", None, "x"),
        Figure("base", "base", 10.0, "/s"),
        Figure("rel", "rel", 9.0, "/s"),
        Figure("failed", "failed", 1.0, "MB", ok=False),
        Figure("free", "free", 1.0, "x"),
    ]
    targets = (
        Target("a", ">=", 2, "x"),
        Target("b", ">=", 2, "x"),
        Target("c", "<=", 3, "x"),
        Target("rel", ">=", 1, "x base", per="base"),
        Target("failed", "<=", 150, "MB"),
    )
    judge(figures, targets)
    assert [f.ok for f in figures] == [True, False, None, None, False, False, None]
    assert [f.target for f in figures] == [">= 2x", ">= 2x", "<= 3x", "", ">= 1x base", "<= 150 MB", ""]


def test_the_one_learner_figures_are_environment_steps_per_cpu_second(registry):
    rates = batched.fleet(registry, 2, 1, 20, repeats=1)
    assert set(rates) == set(batched.FLEET_CORES)
    assert rates["sigmoid-q"] is None or rates["sigmoid-q"] > 0
    figures = batched.fleet_figures(rates, robots=2)
    judge(figures)
    assert [f.key for f in figures] == ["fleet_per_s:sigmoid-q", "fleet_per_s:neural-q"]
    assert figures[0].label == "one sigmoid-q fed by 2 robots, paper world" + (
        "" if rates["sigmoid-q"] else ": not measured"
    )


def test_the_one_learner_figures_on_the_grid_worlds_count_every_core(registry):
    pytest.importorskip("torch")
    small = [o for o in batched.GRID_WORLD if not o.startswith(("world.size", "world.max_steps"))]
    world = [*small, "world.size=[8.0, 8.0]", "world.min_start_goal=3.0"]
    rates = batched.fleet(registry, 2, 1, 20, repeats=1, cores=batched.GRID_CORES, world=world)
    assert set(rates) == set(batched.GRID_CORES) and all(r is None or r > 0 for r in rates.values())
    figures = batched.fleet_figures(rates, robots=2, key="fleet_grid_per_s", where="grid worlds")
    judge(figures)
    assert [f.key for f in figures] == [f"fleet_grid_per_s:{c}" for c in batched.GRID_CORES]
    assert all(f.target for f in figures)


def test_every_target_judges_a_figure_the_benchmark_prints():
    stat = {"us": 2.0, "sense_us": 1.0, "segments": 4}
    start = {"wall_s": 0.1, "cpu_s": 0.1}
    keys = {
        f.key
        for f in [
            *pipeline.figures({"pipeline_us": 1.0, "reference_us": 2.0, "cartpole_us": None, "irsim_us": None}),
            *maps.figures({"paper": stat, "256x256": stat}),
            *drive.figures({name: {"us": 1.0, "step_us": 1.0} for name in ("paper", "diff", "pymunk")}),
            *batched.figures(
                {"one_by_one_per_cpu_s": 1.0, "build_ms_per_seed": {256: 1.0}, 1: 1, 4: 1, 8: 1, 64: 1, 256: 1}
            ),
            *batched.fleet_figures({"sigmoid-q": 1.0, "neural-q": 1.0}),
            *batched.fleet_figures({c: 1.0 for c in batched.GRID_CORES}, key="fleet_grid_per_s", where="grids"),
            *batched.generated_figures({"per_s": 1.0, "build_ms_per_seed": 1.0, "draw_ms_per_round": 1.0}, {64: 1}),
            *processes.figures(
                {"runs": 2, "speedup": 1.0, "one_worker_s": [2.0], "two_workers_s": [1.0]},
                {"wall_s": 0.1, "cpu_s": 0.1},
                {"wall_s": 1.0, "peak_mb": 1.0, "torch_loaded": False},
                {"wall_s": 1.0, "peak_mb": 1.0},
                {"contrib": True, **dict.fromkeys(("first_help", "help", "run_help", "components"), start)},
            ),
        ]
    }
    assert {t.key for t in TARGETS} <= keys
    assert all(t.per is None or t.per in keys for t in TARGETS)


def test_raw_figures_are_written_as_json_with_numbered_keys(tmp_path):
    path = tmp_path / "bench.json"
    records.write_json(path, finite({"batched": {"one_by_one": 1.0, 4: math.inf, 64: (1, 2)}}))
    assert json.loads(path.read_text()) == {"batched": {"4": None, "64": [1, 2], "one_by_one": 1.0}}


def test_the_entry_point_prints_each_figure_and_the_verdicts_and_writes_json(monkeypatch, capsys, tmp_path):
    import opnav.bench

    figures = [Figure("a", "a", 3.0, "x", ">= 2x", True), Figure("b", "b", 1.0, "x", ">= 2x", False)]
    raw = {"machine": {"cpus": 2, "load_avg": (0.5, 0, 0), "load_avg_end": (0.7, 0, 0)}, "x": math.nan}
    monkeypatch.setattr(opnav.bench, "measure", lambda quick: (figures, raw))
    assert opnav.bench.main(["--quick", "--json", str(tmp_path / "b.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "opnav benchmark (quick): 2 CPUs, load average 0.50 -> 0.70"
    assert out[1:3] == [f.line() for f in figures] and out[3] == "1 targets met, 1 missed: b"
    written = json.loads((tmp_path / "b.json").read_text())
    assert [f["key"] for f in written["figures"]] == ["a", "b"] and written["raw"]["x"] is None


def test_against_prints_each_figure_beside_its_saved_value_and_their_ratio():
    figures = [Figure("a", "alpha", 3.0, "s"), Figure("b", "beta", None, "x"), Figure("c", "gamma", 2.0, "x")]
    lines = against(figures, {"a": 1.5, "b": 2.0, "d": 1.0})
    assert [line.split() for line in lines] == [
        ["alpha", "3", "1.5", "s", "2x"],
        ["beta", "n/a", "2", "x", "n/a"],
        ["gamma", "2", "n/a", "x", "n/a"],
    ]


def test_the_entry_point_against_a_saved_run_prints_a_ratio_per_figure(monkeypatch, capsys, tmp_path):
    import opnav.bench

    figures = [Figure("a", "a", 3.0, "x"), Figure("b", "b", 1.0, "s")]
    raw = {"machine": {"cpus": 2, "load_avg": (0.5, 0, 0), "load_avg_end": (0.7, 0, 0)}}
    monkeypatch.setattr(opnav.bench, "measure", lambda quick: (figures, raw))
    assert opnav.bench.main(["--json", str(tmp_path / "then.json")]) == 0
    figures[1].value = 2.0  # b got twice as slow
    capsys.readouterr()
    assert opnav.bench.main(["--against", str(tmp_path / "then.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    at = out.index(next(line for line in out if line.startswith("against ")))
    assert [line.split()[-1] for line in out[at + 1 :]] == ["1x", "2x"]


@pytest.mark.parametrize(
    ("content", "said"),
    [
        (None, "then.json: not found"),
        ("{not json", "then.json: damaged"),
        ('{"figures": [{"key": "a", "value": "fast"}]}', "then.json: not a benchmark file"),
        ("[1, 2]", "then.json: not a benchmark file"),
    ],
)
def test_against_a_missing_or_malformed_file_is_one_line_naming_it_before_measuring(
    monkeypatch, capsys, tmp_path, content, said
):
    import opnav.bench

    path = tmp_path / "then.json"
    if content is not None:
        path.write_text(content)
    monkeypatch.setattr(opnav.bench, "measure", lambda quick: pytest.fail("measured before the file was read"))
    assert opnav.bench.main(["--against", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --against: ") and said in err, err


def test_start_up_is_timed_with_a_slow_plugin_installed_that_it_does_not_import(tmp_path):
    got = processes.with_plugins(tmp_path, repeats=1)
    assert set(got) == {"contrib", "first_help", "help", "run_help", "components"}
    assert all(got[k]["wall_s"] > 0 for k in ("first_help", "help", "run_help", "components"))
    assert json.loads((tmp_path / "cache" / "plugins.json").read_text())["records"]["bench-slow"]["commands"] == []
