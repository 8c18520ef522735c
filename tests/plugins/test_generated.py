"""World `generated`: built from the world's own stream, redrawn per round, deployed on a
held-out layout, its seeds in lockstep each on its own layouts, and its options checked in one line."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.core import config as cfg
from opnav.core import records
from opnav.core.hookspecs import hookimpl
from opnav.core.lockstep import lockstep_problem, train_lockstep
from opnav.core.runner import build, episodes_jsonl, execute, train
from opnav.experiments.bench.batched import GENERALIZE_WORLD, GRID_WORLD
from opnav.experiments.evaluate import evaluation_config, with_world
from opnav.maps.load import oracle_path
from opnav.plugins.arena import BatchedArena
from opnav.plugins.generated import GeneratedConfig, GeneratedWorld
from opnav.plugins.sonar import Sonar16, SonarConfig

SMALL = {"size": [9.0, 7.0], "min_start_goal": 4.0}


def world(seed: int = 0, **options) -> GeneratedWorld:
    return GeneratedWorld(GeneratedConfig(**{**SMALL, **options}), np.random.default_rng(seed))


def layout(w: GeneratedWorld) -> tuple:
    return (w.obstacles, (w.start.x, w.start.y), w.goal)


@pytest.mark.parametrize("scenario", ["random", "maze", "rooms"])
def test_each_round_draws_a_fresh_layout_and_deployment_puts_the_held_out_one_back(scenario):
    w = world(scenario=scenario, redraw="round")
    held_out = layout(w)
    optimum = w.optimal_length()
    seen = []
    for i in range(1, 4):
        w.begin_round(i, 3)
        w.reset()
        seen.append(layout(w))
        assert oracle_path(w.scenario, w.robot_radius).reachable
        assert w.caster is not None and w.cast_rays(w.start.x, w.start.y, np.zeros(1), 5.0).shape == (1,)
    assert len(set(seen)) == 3 and held_out not in seen
    w.begin_deployment()
    assert layout(w) == held_out and w.optimal_length() == optimum


def test_mix_draws_each_rounds_generator_from_its_list_and_deploys_the_scenarios():
    w = world(scenario="random", mix=("maze", "rooms", "cells"), redraw="round")
    drawn = []
    for i in range(1, 13):
        w.begin_round(i, 12)
        drawn.append(w.scenario.name)
    assert set(drawn) == {"maze", "rooms", "cells"}
    w.begin_deployment()
    assert w.scenario.name == "random"
    with pytest.raises(ValueError, match="mix needs redraw = 'round'"):
        GeneratedConfig(mix=("maze",))


def test_a_drawn_layout_keeps_its_route_so_the_oracle_searches_once(monkeypatch):
    w = world(scenario="cells")
    route = w.oracle_route()
    assert w.scenario.solved == (w.robot_radius, route) and route == oracle_path(w.scenario, w.robot_radius)
    monkeypatch.setattr("opnav.plugins.arena.oracle_path", lambda *a: pytest.fail("searched again"))
    assert w.optimal_length() == route.length


def test_the_sonar_built_with_the_world_reads_each_new_layout():
    w = world(redraw="round")
    sonar = Sonar16(SonarConfig())
    angles = np.linspace(-np.pi, np.pi, 33)
    readings = []
    for i in (1, 2):
        w.begin_round(i, 2)
        w.reset()
        p = w.start
        exact = w.cast_rays(p.x, p.y, angles, 5.0)
        np.testing.assert_allclose(exact, w.cast_rays_pymunk(p.x, p.y, angles, 5.0), atol=1e-6)
        readings.append(sonar.sense(w))
        assert list(readings[-1].ranges) == sonar.read(w)  # this layout's obstacles, not the last one's
        assert readings[-1].target_distance == pytest.approx(np.hypot(w.goal[0] - p.x, w.goal[1] - p.y))
    assert readings[0] != readings[1]


def test_redraw_run_keeps_the_layout_it_was_built_with():
    w = world()
    first = layout(w)
    for i in range(1, 4):
        w.begin_round(i, 3)
    w.begin_deployment()
    assert layout(w) == first


def test_the_layout_comes_from_the_world_stream():
    assert layout(world(3)) == layout(world(3)) and layout(world(3)) != layout(world(4))


def test_the_curriculum_raises_density_or_count_linearly_over_the_rounds():
    w = world(redraw="round", density=0.2, curriculum_from=0.0)
    assert [round(w.round_options(i, 5).density, 6) for i in range(1, 6)] == [0.0, 0.05, 0.1, 0.15, 0.2]
    w = world(redraw="round", count=8, curriculum_from=2)
    assert [w.round_options(i, 4).count for i in range(1, 5)] == [2, 4, 6, 8]
    w.begin_round(1, 4)
    assert len(w.obstacles) == 2


def _resolve(registry, tmp_path, overrides=(), episodes=3, seed=0):
    options = [f"world.{k}={json.dumps(v)}" for k, v in SMALL.items()]
    overrides = [*options, "world.max_steps=60", *overrides]
    data = cfg.compose(None, {"world": "generated"}, overrides, out=str(tmp_path), episodes=episodes, seed=seed)
    return cfg.resolve(data, registry)


class LayoutRecorder:
    """Records each episode's layout through the lifecycle hook."""

    def __init__(self) -> None:
        self.layouts: list[tuple] = []

    @hookimpl
    def opnav_episode_end(self, run, stats):
        self.layouts.append((stats.phase, layout(run.components.world)))


def test_a_run_trains_on_fresh_layouts_and_is_deployed_on_the_held_out_one(registry, tmp_path):
    recorder = LayoutRecorder()
    registry.pm.register(recorder)
    try:
        result = execute(_resolve(registry, tmp_path, ["world.redraw='round'"], episodes=4), registry)
    finally:
        registry.pm.unregister(recorder)
    train = [lay for phase, lay in recorder.layouts if phase == "train"]
    (deployed,) = [lay for phase, lay in recorder.layouts if phase == "eval"]
    assert len(set(train)) == 4 and deployed not in train
    again = build(_resolve(registry, tmp_path, ["world.redraw='round'"]), registry).world
    assert layout(again) == deployed
    optimum = max(0.0, again.optimal_length() - again.goal_radius)
    assert result.summary["evaluation"]["optimal_length"] == pytest.approx(optimum, abs=1e-6)
    checkpoint = records.load_checkpoint(result.run_dir / "checkpoint.npz")
    assert set(checkpoint) == {"q"} and checkpoint["q"].shape == (3125, 5) and checkpoint["q"].dtype == np.float64


@pytest.mark.parametrize(
    ("options", "deploy"),
    [
        (["world.curriculum_from=0.0", "world.density=0.15"], "greedy"),
        (["world.scenario='maze'"], "greedy-unblocked"),
        (["world.scenario='rooms'"], "greedy"),
        (["world.scenario='cells'", "world.mix=['maze', 'rooms', 'cells']", "evaluator.name='route'"], "greedy"),
    ],
)
def test_lockstep_seeds_give_the_records_of_each_seed_alone(registry, tmp_path, options, deploy):
    """Each robot on its own layout, a fresh one each round (and the curriculum's), then the
    held-out one: the episodes, trajectories, learned values and summaries of each seed run alone."""
    overrides = ["world.redraw='round'", f"procedure.deploy='{deploy}'", *options]
    resolved = _resolve(registry, tmp_path, overrides, episodes=4)
    assert lockstep_problem(resolved, registry) is None
    seeds = [0, 1, 2, 3]
    for seed, got in zip(seeds, train_lockstep(resolved, registry, seeds), strict=True):
        want = train(_resolve(registry, tmp_path, overrides, episodes=4, seed=seed), registry)
        assert episodes_jsonl(got.episodes) == episodes_jsonl(want.episodes), f"seed {seed}"
        assert got.trajectories == want.trajectories, f"seed {seed}"
        np.testing.assert_array_equal(got.checkpoint["q"], want.checkpoint["q"])
        assert got.summary["training"] == want.summary["training"]
        assert got.summary["evaluation"] == want.summary["evaluation"]


def test_the_batched_form_takes_up_each_robots_new_layout_at_its_reset():
    members = [world(seed, redraw="round") for seed in range(3)]
    form = GeneratedWorld.batched(members)
    assert isinstance(form, BatchedArena) and form.which.tolist() == [0, 1, 2]
    members[1].begin_round(1, 2)
    form.reset(np.array([1]))
    packed = form.layouts.casters
    assert packed[1] is members[1].caster and (form.goal_x[1], form.goal_y[1]) == members[1].goal
    rows, at = form.layouts.args[0], form.layouts.at
    np.testing.assert_array_equal(rows[:, at[1, 0] : at[2, 0]], members[1].caster.s.rows)


def test_a_generated_run_evaluates_on_a_shipped_world_with_its_robot(registry, tmp_path, monkeypatch):
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    run_dir = execute(_resolve(registry, tmp_path, ["world.robot_radius=0.2"], episodes=1), registry).run_dir
    out = tmp_path / "eval.json"
    r = CliRunner().invoke(cli, ["eval", str(run_dir), "--world-file", "open", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    report = json.loads(out.read_text())
    assert report["episodes"][0]["optimal_length"] > 0
    swapped = with_world(evaluation_config(run_dir=str(run_dir)), "open")["world"]
    assert swapped["name"] == "arena" and swapped["scenario"] == "open" and swapped["robot_radius"] == 0.2


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        (["-o", "world.density=0.7", "-o", "world.size=[6.0, 5.0]"], "error: world.density: 0.7 cannot be placed"),
        (["-o", "world.curriculum_from=0.1"], "curriculum_from needs scenario = 'random' and redraw = 'round'"),
        (["-o", "world.scenario=cave"], "world.scenario"),
        (["-o", "world.scenario=maze", "-o", "world.corridor=0.4"], "error: world.corridor: 0.4 m is too narrow"),
        (["-o", "world.redraw=often"], "world.redraw"),
    ],
)
def test_bad_options_are_one_line_through_the_cli(tmp_path, monkeypatch, options, needle):
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    r = CliRunner().invoke(cli, ["run", "--world", "generated", "--out", str(tmp_path), *options])
    assert r.exit_code == 2 and needle in r.output and "Traceback" not in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_the_benchmark_measures_examples_generalize_world():
    example = tomllib.loads((Path(__file__).parents[2] / "examples" / "generalize.toml").read_text())["world"]
    options = dict(o.removeprefix("world.").split("=", 1) for o in GENERALIZE_WORLD[1:])
    assert GENERALIZE_WORLD[0] == f"world={example['name']}"
    assert {k: tomllib.loads(f"v = {v}")["v"] for k, v in options.items()} == {k: example[k] for k in options}


def test_the_benchmark_measures_examples_grid_world():
    example = tomllib.loads((Path(__file__).parents[2] / "examples" / "generalize-ac-grids.toml").read_text())
    options = dict(o.removeprefix("world.").split("=", 1) for o in GRID_WORLD[1:-1])
    assert GRID_WORLD[0] == f"world={example['world']['name']}"
    assert GRID_WORLD[-1] == f"evaluator={example['evaluator']['name']}"
    world = {k: tomllib.loads(f"v = {v}")["v"] for k, v in options.items()}
    assert world == {k: example["world"][k] for k in options}
