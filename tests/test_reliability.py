"""Faults and bad inputs not covered next to the feature they concern (see docs/reliability.md)."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from opnav.cli import cli
from opnav.core import config as cfg
from opnav.core import records
from opnav.core.errors import ConfigError, WorldError
from opnav.plugins.boltzmann import Boltzmann, BoltzmannConfig
from opnav.plugins.selectors import EpsilonGreedy, EpsilonGreedyConfig, Greedy, Uniform

NARROW = (
    "size = [10, 4]\nstart = [1, 2]\ngoal = [9, 2]\n[[obstacles]]\npoints = [[5, 0], [5.5, 0], [5.5, 1.8], [5, "
    "1.8]]\n[[obstacles]]\npoints = [[5, 2.2], [5.5, 2.2], [5.5, 4], [5, 4]]\n"
)


def test_a_robot_too_large_for_every_passage_is_refused_before_training(tmp_path):
    world = tmp_path / "narrow.toml"
    world.write_text(NARROW)  # one 0.4 m door; the robot is 0.5 m across
    r = CliRunner().invoke(
        cli, ["run", "--out", str(tmp_path / "runs"), "-o", f"world.scenario={json.dumps(str(world))}"]
    )
    assert r.exit_code == 2 and "cannot be reached" in r.output and len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
    ok = CliRunner().invoke(
        cli,
        [
            "run",
            "--out",
            str(tmp_path / "runs"),
            "--episodes",
            "1",
            "-q",
            "-o",
            f"world.scenario={json.dumps(str(world))}",
            "-o",
            "world.robot_radius=0.15",
            "-o",
            "world.max_steps=20",
        ],
    )
    assert ok.exit_code == 0, ok.output


def test_a_full_disk_mid_run_is_one_line_and_keeps_what_was_written(tmp_path, disk_fills):
    """The disk fills in the middle of the third line of episodes.jsonl: the half line is
    cut away again, the two finished lines stand, the summary says incomplete."""
    disk_fills(lambda path: path.name == "episodes.jsonl")
    r = CliRunner().invoke(
        cli, ["run", "--out", str(tmp_path), "--name", "full", "--episodes", "5", "-q", "-o", "world.max_steps=30"]
    )
    assert r.exit_code == 1 and "episodes.jsonl: disk full (no space left on device)" in r.output
    assert "Traceback" not in r.output and str(tmp_path / "full" / "episodes.jsonl") in r.output
    d = tmp_path / "full"
    text = (d / "episodes.jsonl").read_text()
    assert len(text.splitlines()) == 2 and text.endswith("\n")  # the half line is gone
    assert len(records.read_episodes(d / "episodes.jsonl")) == 2
    assert (d / "config.toml").exists() and json.loads((d / "summary.json").read_text())["complete"] is False


def test_debug_shows_the_traceback(tmp_path):
    r = CliRunner().invoke(cli, ["--debug", "run", "--out", str(tmp_path), "--learner", "nope"])
    assert r.exit_code != 0 and isinstance(r.exception, ConfigError)


def test_bad_input_exits_2_and_failures_exit_1(tmp_path):
    bad = CliRunner().invoke(cli, ["run", "--out", str(tmp_path), "-o", "procedure.episodes=0"])
    assert bad.exit_code == 2
    ckpt_run = tmp_path / "r"
    assert (
        CliRunner()
        .invoke(
            cli, ["run", "--out", str(tmp_path), "--name", "r", "--episodes", "1", "-q", "-o", "world.max_steps=20"]
        )
        .exit_code
        == 0
    )
    (ckpt_run / "checkpoint.npz").write_bytes(b"PK\x03\x04 truncated")
    r = CliRunner().invoke(cli, ["eval", str(ckpt_run), "--world-file", "open"])
    assert r.exit_code == 1 and "checkpoint" in r.output and "not loaded" in r.output


def test_unknown_world_file_in_a_run(tmp_path):
    r = CliRunner().invoke(cli, ["run", "--out", str(tmp_path), "-o", 'world.scenario="/nowhere/w.toml"'])
    assert r.exit_code == 2 and r.output.startswith("error: ") and "world file /nowhere/w.toml: not found" in r.output


# ------------------------------------------------------------------ properties

values = st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), min_size=1, max_size=9)


def selectors(rng):
    yield Boltzmann(BoltzmannConfig(t0=1.0, phi=2.0), rng)
    yield Boltzmann(BoltzmannConfig(t0=1e-3, phi=1.0, t_min=1e-6), rng)
    yield Greedy(rng)
    yield EpsilonGreedy(EpsilonGreedyConfig(epsilon=0.3), rng)
    yield Uniform(rng)


@settings(max_examples=60, deadline=None)
@given(values, st.integers(0, 2**31))
def test_every_selector_gives_a_distribution_and_a_valid_action(vals, seed):
    q = np.array(vals)
    for sel in selectors(np.random.default_rng(seed)):
        p = sel.probabilities(q)
        assert np.isfinite(p).all() and (p >= 0).all() and math.isclose(p.sum(), 1.0, rel_tol=1e-9)
        a = sel.select(q)
        assert 0 <= a < len(vals) and p[a] > 0
        assert math.isclose(sel.probability(vals, a), float(p[a]), rel_tol=1e-9, abs_tol=1e-300)


keys = st.sampled_from(
    [
        "seed",
        "procedure.episodes",
        "selector.t0",
        "selector.phi",
        "learner.eta",
        "world.max_steps",
        "sensor.max_range",
        "evaluator.beta1",
        "tendency.prune_after",
        "selector.t00",
        "nope.x",
        "learner",
    ]
)
raw = st.one_of(
    st.integers(-5, 50).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", "true", "paper", "[1, 2]", '"x"', "{a = 1}", "nan", "-inf", "1e400"]),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(keys, raw), max_size=4))
def test_the_config_parser_accepts_or_refuses_in_one_line(registry, pairs):
    overrides = [f"{k}={v}" for k, v in pairs]
    try:
        resolved = cfg.resolve(cfg.compose(None, None, overrides), registry)
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc)
    else:
        assert resolved.run.procedure.episodes >= 1


def test_determinism_across_processes(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys; from opnav.cli import main; sys.argv = ['opnav', 'run', '--out', sys.argv[1], '--name', 'x', "
        "'--episodes', '2', '--seed', '5', '-q', '-o', 'world.max_steps=80']; main()"
    )
    for d in ("a", "b"):
        subprocess.run([sys.executable, "-c", code, str(tmp_path / d)], check=True, capture_output=True)
    assert (tmp_path / "a/x/episodes.jsonl").read_bytes() == (tmp_path / "b/x/episodes.jsonl").read_bytes()


def test_world_error_is_config_error():
    assert issubclass(WorldError, ConfigError)


BROKEN_AT_RUN_TIME = """
import os
import re

from pydantic import field_validator

from opnav.core.hookspecs import hookimpl
from opnav.core.specs import ComponentConfig, LearnerSpec, NoOptions, SelectorSpec
from opnav.plugins.q_learning import QLearning, QLearningConfig
from opnav.plugins.selectors import Greedy


class Checked(ComponentConfig):
    t: float = 1.0

    @field_validator("t")
    @classmethod
    def _check(cls, value):
        raise RuntimeError("the validator broke")


def _raising(config, context):
    raise RuntimeError("the factory broke")


class ShortValues(QLearning):
    def values(self, state, percept=None):
        return super().values(state, percept)[:3]


@hookimpl
def opnav_register_learners():
    def build(config, ctx):
        return ShortValues(ctx.n_states, ctx.n_actions, config)

    return [LearnerSpec(name="short-values", factory=build, config=QLearningConfig)]


@hookimpl
def opnav_register_selectors():
    return [
        SelectorSpec(name="raises-when-built", factory=_raising, config=NoOptions),
        SelectorSpec(name="lazy-and-missing", factory="no_such_module_anywhere:build", config=NoOptions),
        SelectorSpec(name="checked", factory=lambda c, ctx: Greedy(ctx.rng), config=Checked),
    ]


@hookimpl
def opnav_run_start(run):
    if os.environ.get("BREAK") == "start":
        raise RuntimeError("run start broke")


@hookimpl
def opnav_episode_end(run, stats):
    if os.environ.get("BREAK") == "episode" and stats.episode == 2:
        raise RuntimeError("episode end broke")


@hookimpl
def opnav_run_end(run, outcome):
    if os.environ.get("BREAK") == "end":
        raise RuntimeError("run end broke")
"""


@pytest.fixture
def broken_plugin(tmp_path, monkeypatch):
    """`opnav run`'s registry with the plugin `brokenrt` (distribution brokenrt 0.1) installed."""
    from opnav.core import registry

    site = tmp_path / "site"
    info = site / "brokenrt-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: brokenrt\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[opnav]\nbrokenrt = brokenrt_mod\n")
    (site / "brokenrt_mod.py").write_text(BROKEN_AT_RUN_TIME)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "brokenrt")
    monkeypatch.setattr(registry, "_REGISTRY", registry.build_registry())
    return tmp_path


#: a learning core's values of 3 actions in a world of 5 (found: the run ended complete, two turns never taken)
SHORT = (
    "InterfaceError: learning core ShortValues: values gave shape (3,), not one value for each of the world's 5 actions"
)


@pytest.mark.parametrize(
    "args, env, needle",
    [
        (["--selector", "raises-when-built"], "", "RuntimeError: the factory broke"),
        (["--selector", "lazy-and-missing"], "", "ModuleNotFoundError: No module named 'no_such_module_anywhere'"),
        (["--selector", "checked", "-o", "selector.t=2"], "", "RuntimeError: the validator broke"),
        ([], "start", "RuntimeError: run start broke"),
        ([], "episode", "RuntimeError: episode end broke"),
        (["--seeds", "0-1", "--batch", "one-by-one"], "episode", "RuntimeError: episode end broke"),
        (["--seeds", "0-1", "--batch", "lockstep"], "episode", "RuntimeError: episode end broke"),
        ([], "end", "RuntimeError: run end broke"),
        (["--seeds", "0-3", "--batch", "lockstep"], "end", "RuntimeError: run end broke"),
        (["--learner", "short-values"], "", SHORT),
        (["--learner", "short-values", "--robots", "2"], "", SHORT),
    ],
    ids=[
        "factory",
        "lazy factory",
        "option validator",
        "opnav_run_start",
        "opnav_episode_end",
        "two seeds",
        "lockstep",
        "opnav_run_end",
        "opnav_run_end in lockstep",
        "values of the wrong length",
        "values of the wrong length, two robots",
    ],
)
def test_a_plugin_failing_at_run_time_is_one_line_naming_it_and_keeps_what_finished(
    broken_plugin, monkeypatch, args, env, needle
):
    """Found: tracebacks from `opnav run` (the sweep gave one line)."""
    monkeypatch.setenv("BREAK", env)
    out = broken_plugin / "runs"
    r = CliRunner().invoke(cli, ["run", *args, "--episodes", "3", "-o", "world.max_steps=10", "--out", str(out)])
    assert r.exit_code == 1, r.output
    lines = r.stderr.strip().splitlines()
    assert lines == [f"error: plugin 'brokenrt' (brokenrt==0.1) failed: {needle}"], r.stderr
    if env == "episode":  # rounds 1 and 2 finished: kept, the summary says incomplete
        (run,) = sorted(out.iterdir())[:1]
        assert len(records.read_episodes(run / "episodes.jsonl")) == 2
        assert records.read_summary(run)["complete"] is False
    if env == "end":  # every round finished: every run's files are written, its summary incomplete
        for run in sorted(out.iterdir()):
            assert len(records.read_episodes(run / "episodes.jsonl")) == 4 and (run / "checkpoint.npz").is_file()
            assert records.read_summary(run)["complete"] is False


def test_a_long_shortest_path_search_says_how_far_it_got(monkeypatch, capsys):
    """Found: a world of 2,690 obstacles printed nothing for over 60 s before training (the
    oracle's visibility graph; 600 obstacles take 48 s). The search says how far it got
    every PROGRESS_PERIOD_S, here pinned to 0 so that every expansion says it."""
    from opnav.geometry.paths import polygon_shortest_path, visibility

    squares = [[(x, y), (x + 0.5, y), (x + 0.5, y + 0.5), (x, y + 0.5)] for x in (2, 4, 6) for y in (2, 4, 6)]
    quiet = polygon_shortest_path(squares, (0, 0, 9, 9), 0.2, (1, 1), (8, 8))
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(visibility, "PROGRESS_PERIOD_S", 0.0)
    said = polygon_shortest_path(squares, (0, 0, 9, 9), 0.2, (1, 1), (8, 8))
    lines = capsys.readouterr().err.splitlines()
    assert said == quiet and lines
    assert all(
        re.fullmatch(r"opnav: shortest path among the obstacles: \d+ of at most \d+ graph nodes searched in \d+ s", x)
        for x in lines
    )
