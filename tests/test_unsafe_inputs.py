"""Inputs found late, accepted silently, or unsafe: each defect pinned by the test that found
it (docs/reliability.md rows 89-97)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from oneline import invoke, one_line

import opnav
from opnav.core.errors import OpnavError
from opnav.core.hookspecs import hookimpl
from opnav.core.registry import build_registry

# ------------------------------------------------------------------ 19: reproduce checks first


@pytest.fixture
def no_training(monkeypatch):
    """`opnav reproduce` with its training replaced by a failure: a check made after it fails the test."""
    from opnav.experiments.reproduce import run as rp

    def trained(*args, **kwargs):
        raise AssertionError("trained before the check")

    monkeypatch.setattr(rp, "reproduce", trained)


def test_reproduce_checks_its_out_and_anchor_before_training(tmp_path, no_training):
    """Found: an unwritable --out and a damaged --anchor were found after all the training."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    args = ("reproduce", "--seed-count", "2", "--episodes", "2")
    one_line(invoke(*args, "--out", str(blocker / "out")), 1, "--out", str(blocker))
    one_line(invoke(*args, "--out", str(tmp_path / "o"), "--doc", str(blocker / "r.md")), 1, "--doc")
    for damaged in ('{"runs": [{"steps": "x"}]}', '{"runs": [5]}', '{"runs": [], "config": 3}', "{"):
        anchor = tmp_path / "anchor.json"
        anchor.write_text(damaged)
        one_line(invoke(*args, "--out", str(tmp_path / "o"), "--anchor", str(anchor)), 2, f"--anchor {anchor}")


@pytest.mark.parametrize("workers", ["0", "-5"])
def test_reproduce_refuses_fewer_than_one_worker(workers, no_training):
    one_line(invoke("reproduce", "--workers", workers), 2, "--workers")


# ------------------------------------------------------------------ 20: names stay inside --out


@pytest.mark.parametrize("name", ["../../x", "a/b", "..", "/tmp/x", "a\\b"])
def test_a_run_name_that_leaves_the_output_folder_is_refused(tmp_path, name):
    """Found: `--name ../../x` wrote outside the output folder."""
    out = tmp_path / "deep" / "er" / "out"
    r = invoke("run", "--name", name, "--episodes", "1", "-o", "world.max_steps=5", "--out", str(out), "-q")
    one_line(r, 2, "name:", "one folder inside the output folder")
    assert sorted(p.name for p in tmp_path.rglob("*")) == []


def test_a_sweep_name_that_leaves_runs_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "s.toml"
    path.write_text('[sweep]\nname = "../../x"\nseeds = 1\n[base.world]\nname = "arena"\nmax_steps = 5\n[factors]\n')
    one_line(invoke("sweep", str(path), "--backend", "serial"), 2, f"sweep file {path}: sweep.name")
    assert list(tmp_path.iterdir()) == [path]


# ------------------------------------------------------------------ 21: non-finite values


class NaNValues:
    """A learning core whose values are NaN while its updates stay finite."""

    @hookimpl
    def opnav_register_learners(self):
        from opnav.core.specs import LearnerSpec
        from opnav.plugins.q_learning import QLearning, QLearningConfig

        class NaNQ(QLearning):
            def values(self, state, percept=None):
                return np.full(self.q.shape[1], np.nan)

        return [
            LearnerSpec(
                name="nan-values", factory=lambda c, ctx: NaNQ(ctx.n_states, ctx.n_actions, c), config=QLearningConfig
            )
        ]


def test_nan_values_stop_the_run_as_incomplete(tmp_path):
    """Found: exit 0, `complete`, `converged in round 1`."""
    from opnav.core import config as cfg
    from opnav.core.runner import execute

    reg = build_registry(load_entry_points=False, extra_plugins=[NaNValues()])
    data = cfg.compose(None, {"learner": "nan-values"}, ["world.max_steps=20"], episodes=3)
    with pytest.raises(OpnavError, match="non-finite in round 1"):
        execute(cfg.resolve({**data, "out": str(tmp_path), "name": "nan"}, reg), reg)
    assert json.loads((tmp_path / "nan" / "summary.json").read_text())["complete"] is False


@pytest.mark.parametrize("batch", ["one-by-one", "lockstep"])
def test_nan_values_stop_a_fleet_of_robots(tmp_path, monkeypatch, batch):
    from opnav.core import config as cfg
    from opnav.core.fleet import train_fleet
    from opnav.plugins.q_learning import BatchedTabular

    monkeypatch.setattr(BatchedTabular, "values", lambda self, ids, states, percepts: np.full((len(ids), 5), np.nan))
    reg = build_registry(load_entry_points=False, extra_plugins=[NaNValues()])
    learner = "nan-values" if batch == "one-by-one" else "q-learning"
    components = {"state_editor": "table1-signed", "learner": learner, "selector": "epsilon-greedy"}
    data = cfg.compose(None, components, ["world.max_steps=20", "procedure.robots=4"], episodes=3)
    resolved = cfg.resolve({**data, "out": str(tmp_path), "name": "fleet"}, reg)
    with pytest.raises(OpnavError, match="non-finite in round 1"):
        train_fleet(resolved, reg, mode=batch, say=lambda line: None)


def test_nan_values_stop_a_lockstep_run(monkeypatch):
    from opnav.core import config as cfg
    from opnav.core.lockstep import train_runs, with_seed
    from opnav.core.runner import Reporter
    from opnav.plugins.q_learning import BatchedTabular

    class Ended(Reporter):
        def end(self, outcome):
            ended.append(outcome)

    monkeypatch.setattr(BatchedTabular, "values", lambda self, ids, states, percepts: np.full((len(ids), 5), np.nan))
    reg = build_registry(load_entry_points=False)
    components = {"state_editor": "table1-signed", "learner": "q-learning", "selector": "epsilon-greedy"}
    resolved = cfg.resolve(cfg.compose(None, components, ["world.max_steps=20"], episodes=3), reg)
    ended = []
    with pytest.raises(OpnavError, match="non-finite in round 1"):
        train_runs([with_seed(resolved, seed) for seed in (0, 1, 2)], reg, [[Ended()] for _ in range(3)])
    assert [o.summary["complete"] for o in ended] == [False] * 3


# ------------------------------------------------------------------ 22: plugins at the command line


def _dist(root: Path, name: str, source: str) -> None:
    info = root / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[opnav]\n{name} = {name}_mod\n")
    (root / f"{name}_mod.py").write_text(textwrap.dedent(source))


def _opnav(root: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("OPNAV_") or k == "OPNAV_CACHE_DIR"}
    clean["PYTHONPATH"] = os.pathsep.join([str(root), str(Path(opnav.__file__).parents[1])])
    return subprocess.run(
        [sys.executable, "-m", "opnav", *args], env={**clean, **env}, capture_output=True, text=True, timeout=60
    )


SHADOW_RUN = """
import click
from opnav.plugin import hookimpl

@click.command("run")
def run():
    print("the plugin's run")

@hookimpl
def opnav_register_commands(cli):
    cli.add_command(run)
"""


def test_a_plugin_command_named_run_does_not_replace_the_built_in(tmp_path):
    """Found: a plugin's `run` silently replaced opnav's."""
    _dist(tmp_path, "shadow", SHADOW_RUN)
    r = _opnav(tmp_path, "run", "--help")
    assert r.returncode == 0 and "--episodes" in r.stdout, r.stdout + r.stderr
    assert "opnav: warning: plugin 'shadow' (shadow) may not replace the command 'run': ignored" in r.stderr
    r = _opnav(tmp_path, "run", "--help", OPNAV_STRICT_PLUGINS="1")
    assert r.returncode == 1 and "shadow" in r.stderr and "Traceback" not in r.stderr


def test_a_plugin_printing_at_import_leaves_json_output_whole(tmp_path):
    """Found: a plugin that printed at import corrupted `--json` output."""
    _dist(tmp_path, "chatty", 'print("hello from a plugin")\n')
    grid = tmp_path / "tiny.map"
    grid.write_text("type octile\nheight 3\nwidth 4\nmap\n....\n....\n....\n")
    r = _opnav(tmp_path, "oracle", str(grid), "--start", "0,0", "--goal", "3,2", "--json")
    assert r.returncode == 0, r.stderr
    json.loads(r.stdout)
    assert "hello from a plugin" in r.stderr


def test_a_plugin_hanging_at_import_is_skipped_after_the_time_limit(tmp_path):
    """Found: a plugin that hung at import hung `opnav --help`."""
    _dist(tmp_path, "sleepy", "import time\ntime.sleep(3600)\n")
    r = _opnav(tmp_path, "--help", OPNAV_PLUGIN_TIMEOUT="1")
    assert r.returncode == 0 and "sweep" in r.stdout, r.stderr
    assert [line for line in r.stderr.splitlines() if "sleepy" in line] == [
        "opnav: warning: plugin 'sleepy' (sleepy) skipped: PluginError: still importing after 1 s "
        "(OPNAV_PLUGIN_TIMEOUT sets the limit)"
    ]


# ------------------------------------------------------------------ 23: the envs validate


@pytest.fixture(scope="module")
def envs():
    from opnav.gym import OpnavEnv
    from opnav.gym.vector import OpnavVectorEnv

    reg = build_registry(load_entry_points=False)
    return lambda n=0, **kw: (
        OpnavVectorEnv(n, overrides=["world.max_steps=5"], registry=reg, **kw)
        if n
        else OpnavEnv(overrides=["world.max_steps=5"], registry=reg, **kw)
    )


@pytest.mark.parametrize("action", [2.9, -0.5, "2", True, np.bool_(True), 5, [2], np.array([2])])
def test_the_env_refuses_actions_outside_its_space(envs, action):
    """Found: `2.9` was taken as 2, `-0.5` as 0, `'2'` and `True` as actions."""
    env = envs()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 5\), an integer"):
        env.step(action)
    for good in (2, np.int64(1), np.array(3)):
        env.step(good)


@pytest.mark.parametrize(
    "actions", [np.ones((2, 2), dtype=int), [2.9] * 4, [True] * 4, ["2"] * 4, [0, 1, 2, 5], [0, 1, 2], [[0, 1, 2, 3]]]
)
def test_the_vector_env_refuses_actions_outside_its_space(envs, actions):
    """Found: a (2, 2) array was taken for 4 robots, and floats, booleans and strings too."""
    env = envs(4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 5\), 4 integers, one per robot"):
        env.step(actions)
    env.step([0, 1, 2, 3])


def test_the_envs_refuse_a_deployment_flag_that_is_not_a_bool_and_a_step_after_close(envs):
    """Found: `deployment="no"` meant True; the vector env stepped after close()."""
    for env, action in ((envs(), 1), (envs(2), [1, 1])):
        with pytest.raises(ValueError, match="takes True or False"):
            env.reset(options={"deployment": "no"})
        env.reset(seed=0, options={"deployment": np.bool_(True)})
        env.step(action)
        env.close()
        for call in (lambda e=env, a=action: e.step(a), lambda e=env: e.reset()):
            with pytest.raises(RuntimeError, match="after close"):
                call()


def test_the_vector_env_deploys_on_the_held_out_layout_as_the_env_does(envs):
    """Found: the vector env ignored `reset(options={"deployment": True})`."""
    generated = ["world.name=generated", "world.redraw=round"]
    vector, single = envs(2, config={"world": {"name": "generated", "redraw": "round"}}), envs()
    single = type(single)(overrides=[*generated, "world.max_steps=5"], registry=single.registry)
    deployed, _ = vector.reset(seed=3, options={"deployment": True})
    alone, _ = single.reset(seed=3, options={"deployment": True})
    np.testing.assert_array_equal(deployed[0], alone)
    trained, _ = single.reset(seed=3)
    assert not np.array_equal(trained, alone)


# ------------------------------------------------------------------ 24: intervals of proportions


def test_success_rate_intervals_stay_inside_0_and_1():
    """Found: 7 of 8 seeds' greedy success gave the t interval -0.075 .. 1.075 (at 1/8 and 8/8 too)."""
    from opnav.experiments.sweep.aggregate import METRICS, mean_ci, proportion_ci, wilson

    for ones in range(9):
        values = [1.0] * ones + [0.0] * (8 - ones)
        stat = proportion_ci(values)
        assert 0.0 <= stat.ci_low <= stat.mean <= stat.ci_high <= 1.0
        assert (stat.ci_low, stat.ci_high) == wilson(ones, 8)
        assert (stat.n, stat.mean, stat.sd) == (mean_ci(values).n, mean_ci(values).mean, mean_ci(values).sd)
    assert mean_ci([1.0] * 7 + [0.0]).ci_high > 1.0  # what the t interval gave
    rates = proportion_ci([0.9, 1.0, 0.95, 1.0])
    assert rates.ci_low >= 0.0 and rates.ci_high <= 1.0
    assert {m.key for m in METRICS if m.proportion} == {"train_success", "greedy_success"}
    assert proportion_ci([1.0]).ci_low is None and proportion_ci([]).mean is None
