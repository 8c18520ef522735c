"""The pure parts of examples/generalization.py: its intervals, tables and verdict on made-up reports."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "generalization.py"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("generalization_study", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def episode(task: int, spl: float, collisions: int = 0) -> dict:
    return {"task": task, "success": spl > 0, "spl": spl, "collisions": collisions, "stuck": False, "timeout": False}


def report(maze: list[float], dense: float) -> dict:
    """A suite report: tasks 0.. of a MovingAI maze with SPLs `maze`, and the dense world."""
    return {
        "maps": [
            {"world_file": "maps/maze-32-32-2.map", "episodes": [episode(i, s) for i, s in enumerate(maze)]},
            {"world_file": "dense", "episodes": [episode(0, dense, collisions=3)]},
        ]
    }


def test_bootstrap_of_constant_values_is_that_constant(study):
    rng = np.random.default_rng(1)
    draws = study.bootstrap_means(np.full((4, 3), 0.25), rng, draws=200)
    assert np.allclose(draws, 0.25)


def test_bootstrap_resamples_tasks_then_seeds(study):
    rng = np.random.default_rng(2)
    one_task = np.array([[0.0, 1.0]])  # one task, two seeds: only the seeds vary
    draws = study.bootstrap_means(one_task, rng, draws=2000)
    assert set(np.unique(draws)) == {0.0, 0.5, 1.0}
    tasks = np.array([[0.0], [1.0]])  # two tasks, one seed each: only the tasks vary
    assert set(np.unique(study.bootstrap_means(tasks, rng, draws=2000))) == {0.0, 0.5, 1.0}


def test_tables_pool_seeds_per_group_and_overall(study):
    t = study.tables({"oc-nav": [report([1.0, 0.0], 0.5), report([1.0, 1.0], 0.5)], "apf": [report([0.0, 0.0], 0.0)]})
    assert t["groups"] == ["MovingAI maze", "dense", "overall"]
    maze = t["rows"]["oc-nav"]["MovingAI maze"]
    assert (maze["episodes"], maze["tasks"], maze["successes"]) == (4, 2, 3)
    assert maze["spl"] == pytest.approx(0.75)
    overall = t["rows"]["oc-nav"]["overall"]
    assert (overall["episodes"], overall["tasks"]) == (6, 3)
    assert overall["spl"] == pytest.approx((1 + 0 + 0.5 + 1 + 1 + 0.5) / 6, abs=1e-4)
    assert overall["collisions"] == pytest.approx(1.0)
    low, high = overall["success_ci95"]
    assert low < 5 / 6 < high
    assert t["world_means"]["oc-nav"] == pytest.approx((0.75 + 0.5) / 2, abs=1e-4)  # each world weighs the same
    d = t["differences"]["oc-nav - apf"]
    assert d["tasks"] == 3 and d["spl_difference"] == pytest.approx(overall["spl"], abs=1e-4)
    assert d["ci95"][0] > 0


def test_verdict_says_met_only_when_a_learned_policy_is_ahead(study):
    ahead = study.tables({"oc-nav": [report([1.0, 0.9], 0.8)] * 2, "wall-follow": [report([0.1, 0.0], 0.1)]})
    assert study.verdict(ahead).startswith("**Target met**")
    behind = study.tables({"oc-nav": [report([0.1, 0.0], 0.1)] * 2, "wall-follow": [report([1.0, 0.9], 0.8)]})
    assert study.verdict(behind).startswith("**Target not met**")
    assert "wall-follow" in study.verdict(behind)


def test_the_map_aware_reference_is_tabled_but_left_out_of_the_target(study):
    reports = {
        "oc-nav": [report([1.0, 0.9], 0.8)] * 2,
        "wall-follow": [report([0.1, 0.0], 0.1)],
        "planner": [report([1.0, 1.0], 0.99)],
    }
    t = study.tables(reports)
    assert "planner" in t["rows"] and not any("planner" in pair for pair in t["differences"])
    assert study.verdict(t).startswith("**Target met**")
    lines = study.reference_lines(t)
    assert lines[0] == "## Map-aware reference: planner"
    assert any("**met**, 3/3 reached, mean SPL 0.997" in line for line in lines)
    assert "| **overall** | 3/3" in "\n".join(lines)
    slow = study.tables({"planner": [report([1.0, 0.0], 0.99)]})
    assert any("**not met**, 2/3 reached" in line for line in study.reference_lines(slow))


def test_dwa_is_a_hand_written_controller_on_its_own_robot(study, registry):
    from opnav.core import config as cfg

    method = study.BY_NAME["dwa"]
    assert (method.kind, method.learner, study.competing(method)) == ("hand", "dwa", True)
    resolved = cfg.resolve(study.hand_config(method, 0), registry)
    world = resolved.components["world"][1]
    assert resolved.components["learner"][0].spec.name == "dwa"
    assert (world.drive, world.max_steps) == ("diff", study.MAX_STEPS)
    assert resolved.components["sensor"][0].spec.name == "lidar"
    # Every other hand-written controller keeps the paper's robot.
    apf = cfg.resolve(study.hand_config(study.BY_NAME["apf"], 0), registry).components["world"][1]
    assert apf.drive == "paper"


def test_add_keeps_the_methods_not_run_again_and_refuses_other_seeds(study, tmp_path):
    suite = {"worlds": ["maze"], "limit": 10, "max_steps": 3000}
    row = {**episode(0, 0.5), "steps": 9, "path_length": 1.0, "bucket": 1}
    slim = {"maps": [{"world": "maze-32-32-2.map", "episodes": [row], "unsolvable": [3]}]}
    earlier = {
        "seeds": [200], "seeds_arg": "200", "suite": suite,
        "methods": {"apf": {"what": "apf"}, "dwa": {"what": "dwa"}},
        "reports": {"apf": [slim], "dwa": [slim]},
    }  # fmt: skip
    path = tmp_path / "results.json"
    path.write_text(__import__("json").dumps(earlier))
    facts, reports = study.kept_results(path, [200], suite, [study.BY_NAME["dwa"]])
    assert list(facts) == ["apf"] and list(reports) == ["apf"]
    assert study.slim(reports["apf"][0]) == slim  # back to what was written
    assert study.outcomes(reports["apf"])[("MovingAI maze", 0)][0]["spl"] == 0.5
    with pytest.raises(SystemExit, match=r"--add: .*--seeds 200"):
        study.kept_results(path, [201], suite, [])
    assert study.kept_results(tmp_path / "none.json", [200], suite, []) == ({}, {})
