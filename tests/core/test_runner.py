from __future__ import annotations

import json
import os

import numpy as np
import pytest

from opnav.core import config as cfg
from opnav.core import records
from opnav.core.errors import OpnavError, WorldError
from opnav.core.hookspecs import hookimpl
from opnav.core.registry import build_registry
from opnav.core.runner import build, execute, run_episode, slot_streams

FAST = ["world.max_steps=60"]


def resolved(registry, tmp_path, components=None, overrides=(), **top):
    top.setdefault("episodes", 2)
    return cfg.resolve(cfg.compose(None, components, [*FAST, *overrides], out=str(tmp_path), **top), registry)


def test_a_run_writes_a_complete_run_directory(registry, tmp_path):
    run = resolved(registry, tmp_path, name="r")
    result = execute(run, registry)
    d = result.run_dir
    assert d == tmp_path / "r"
    assert {p.name for p in d.iterdir()} == {
        "config.toml",
        "versions.json",
        "episodes.jsonl",
        "summary.json",
        "trajectory.json",
        "checkpoint.npz",
    }
    lines = [json.loads(x) for x in (d / "episodes.jsonl").read_text().splitlines()]
    assert [x["phase"] for x in lines] == ["train", "train", "eval"]
    assert {"steps", "collisions", "reached", "path_length", "return", "entropy", "max_dq", "temperature"} <= set(
        lines[0]
    )
    summary = json.loads((d / "summary.json").read_text())
    assert summary["complete"] and summary["episodes"] == 2
    assert summary["evaluation"]["optimal_length"] > 0
    v = json.loads((d / "versions.json").read_text())
    assert {"opnav", "python", "numpy", "pymunk", "plugins"} <= set(v)
    traj = json.loads((d / "trajectory.json").read_text())
    assert set(traj) == {"first", "last", "eval"} and len(traj["eval"][0]) == 3
    q = records.load_checkpoint(d / "checkpoint.npz")["q"]
    assert q.shape == (3125, 5) and np.isfinite(q).all()
    again = cfg.resolve(cfg.load_toml(d / "config.toml"), registry)
    assert again.to_dict() == run.to_dict()


def test_an_existing_run_directory_is_never_overwritten(registry, tmp_path):
    a = execute(resolved(registry, tmp_path, name="same", episodes=1), registry).run_dir
    b = execute(resolved(registry, tmp_path, name="same", episodes=1), registry).run_dir
    assert a != b and (a / "summary.json").exists() and b.name == "same-1"


def test_same_seed_gives_byte_identical_episodes(registry, tmp_path):
    a = execute(resolved(registry, tmp_path, seed=3, name="a"), registry).run_dir
    b = execute(resolved(registry, tmp_path, seed=3, name="b"), registry).run_dir
    assert (a / "episodes.jsonl").read_bytes() == (b / "episodes.jsonl").read_bytes()
    c = execute(resolved(registry, tmp_path, seed=4, name="c"), registry).run_dir
    assert (a / "episodes.jsonl").read_bytes() != (c / "episodes.jsonl").read_bytes()


def test_slot_streams_are_independent_of_the_components(registry, tmp_path):
    a = build(resolved(registry, tmp_path, seed=7), registry)
    b = build(
        resolved(registry, tmp_path, {"learner": "q-learning", "state_editor": "table1-signed"}, seed=7), registry
    )
    assert a.selector.rng.random(8).tolist() == b.selector.rng.random(8).tolist()
    streams = slot_streams(7)
    draws = {k: g.random() for k, g in streams.items()}
    assert len(set(draws.values())) == len(draws)  # one distinct stream per slot


class InterruptAfter:
    def __init__(self, n: int) -> None:
        self.n = n

    @hookimpl
    def opnav_episode_end(self, stats):
        if stats.episode == self.n:
            raise KeyboardInterrupt


def test_ctrl_c_keeps_finished_episodes_and_marks_the_run_incomplete(tmp_path):
    reg = build_registry(load_entry_points=False, extra_plugins=[InterruptAfter(2)])
    with pytest.raises(KeyboardInterrupt):
        execute(resolved(reg, tmp_path, episodes=5, name="cut"), reg)
    d = tmp_path / "cut"
    assert len((d / "episodes.jsonl").read_text().splitlines()) == 2
    summary = json.loads((d / "summary.json").read_text())
    assert summary["complete"] is False and summary["episodes"] == 2


class Recorder:
    def __init__(self) -> None:
        self.calls: list[str] = []

    @hookimpl
    def opnav_run_start(self, run):
        self.calls.append(f"start:{run.run_dir.name}")

    @hookimpl
    def opnav_episode_end(self, run, stats):
        self.calls.append(f"{stats.phase}:{stats.episode}")

    @hookimpl
    def opnav_run_end(self, outcome):
        self.calls.append(f"end:{outcome.complete}")


def test_lifecycle_hooks_are_called_in_order(tmp_path):
    rec = Recorder()
    reg = build_registry(load_entry_points=False, extra_plugins=[rec])
    execute(resolved(reg, tmp_path, name="h"), reg)
    assert rec.calls == ["start:h", "train:1", "train:2", "eval:3", "end:True"]


def test_unreachable_goal_is_refused_before_training(registry, tmp_path):
    wall = tmp_path / "wall.toml"
    wall.write_text(
        "size = [10, 4]\nstart = [1, 2]\ngoal = [9, 2]\n[[obstacles]]\npoints = [[5, 0], [5.5, 0], [5.5, 4], [5, 4]]\n"
    )
    with pytest.raises(WorldError, match="cannot be reached"):
        execute(resolved(registry, tmp_path, overrides=[f"world.scenario={json.dumps(str(wall))}"]), registry)
    assert not list(tmp_path.glob("*/episodes.jsonl"))


class Exploding:
    """A learning core whose values turn to NaN at its fifth update."""

    @hookimpl
    def opnav_register_learners(self):
        from opnav.core.specs import LearnerSpec
        from opnav.plugins.q_learning import QLearning, QLearningConfig

        class NaNQ(QLearning):
            n = 0

            def update(self, t, selector):
                self.n += 1
                return float("nan") if self.n == 5 else super().update(t, selector)

        return [
            LearnerSpec(
                name="nan-q", factory=lambda c, ctx: NaNQ(ctx.n_states, ctx.n_actions, c), config=QLearningConfig
            )
        ]


def test_non_finite_learned_values_stop_the_run_naming_round_and_step(tmp_path):
    reg = build_registry(load_entry_points=False, extra_plugins=[Exploding()])
    with pytest.raises(OpnavError, match="round 1, step 5"):
        execute(resolved(reg, tmp_path, {"learner": "nan-q"}, name="nan"), reg)
    assert json.loads((tmp_path / "nan" / "summary.json").read_text())["complete"] is False


def test_every_part_of_the_step_hears_each_reset(registry, tmp_path):
    # The paper's editor and selector have no per-episode memory: they are told all the same.
    comp = build(resolved(registry, tmp_path, overrides=["world.max_steps=5"]), registry)
    heard: list[str] = []
    for name in ("learner", "state_editor", "selector", "evaluation_selector"):
        getattr(comp, name).begin_episode = lambda name=name: heard.append(name)
    run_episode(comp, 1, learn=True)
    run_episode(comp, 2, learn=False, selector=comp.evaluation_selector)
    assert heard == ["learner", "state_editor", "selector", "learner", "state_editor", "evaluation_selector"]


def test_write_atomic_leaves_the_old_file_when_the_write_fails(tmp_path, monkeypatch):
    path = tmp_path / "f.json"
    records.write_atomic(path, "old")

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        records.write_atomic(path, "new")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["f.json"]


def test_checkpoints_refuse_pickles_and_corrupt_files(tmp_path):
    good = tmp_path / "good.npz"
    records.save_checkpoint(good, {"q": np.arange(6.0).reshape(2, 3)})
    assert records.load_checkpoint(good)["q"].tolist() == [[0, 1, 2], [3, 4, 5]]
    pickled = tmp_path / "obj.npz"
    np.savez(pickled, q=np.array([{"a": 1}], dtype=object))
    with pytest.raises(OpnavError, match="not loaded"):
        records.load_checkpoint(pickled)
    truncated = tmp_path / "cut.npz"
    truncated.write_bytes(good.read_bytes()[:40])
    with pytest.raises(OpnavError, match="not loaded"):
        records.load_checkpoint(truncated)


def test_unwritable_output_directory(registry, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = cfg.resolve(cfg.compose(None, None, FAST, out=str(blocker / "runs"), episodes=1), registry)
    with pytest.raises(OpnavError, match="cannot write"):
        execute(r, registry)


def test_the_deployed_selector_takes_its_options_from_deploy_options(registry):
    over = ["procedure.deploy='sample-escape'", "procedure.deploy_options.temperature=0.05"]
    comp = build(cfg.resolve(cfg.compose(None, None, over), registry), registry)
    assert comp.evaluation_selector.temperature == 0.05
    plain = build(cfg.resolve(cfg.compose(None, None, over[:1]), registry), registry)
    assert plain.evaluation_selector.temperature == 0.5


@pytest.mark.parametrize(
    "over, message",
    [
        (
            ["procedure.deploy='sample-escape'", "procedure.deploy_options.temprature=0.05"],
            r"^procedure\.deploy_options\.temprature: not an option of sample-escape; did you mean 'temperature'\?",
        ),
        (
            ["procedure.deploy='sample-escape'", "procedure.deploy_options.temperature=0"],
            r"^procedure\.deploy_options\.temperature: input should be greater than 0 \(got 0\)",
        ),
        (
            ["procedure.deploy='final'", "procedure.deploy_options.temperature=0.05"],
            r"^procedure\.deploy_options: 'final' deploys the training selector as it ended",
        ),
    ],
)
def test_bad_deploy_options_are_one_line_naming_the_field(registry, over, message):
    with pytest.raises(OpnavError, match=message):
        cfg.resolve(cfg.compose(None, None, over), registry)
