from __future__ import annotations

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from opnav.cli import cli


@pytest.fixture
def invoke(monkeypatch):
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    monkeypatch.setenv("COLUMNS", "200")
    runner = CliRunner()

    def call(*args):
        return runner.invoke(cli, list(args), catch_exceptions=False)

    return call


def test_run_writes_a_run_directory(invoke, tmp_path):
    r = invoke(
        "run", "--episodes", "2", "--seed", "3", "--out", str(tmp_path), "--name", "x", "-o", "world.max_steps=50"
    )
    assert r.exit_code == 0, r.output
    assert "train   1" in r.output and "entropy" in r.output and "deployed (greedy)" in r.output
    summary = json.loads((tmp_path / "x" / "summary.json").read_text())
    assert summary["complete"]


def test_run_with_every_slot_flag(invoke, tmp_path):
    r = invoke(
        "run",
        "--world",
        "arena",
        "--sensor",
        "sonar-16",
        "--state-editor",
        "table1-signed",
        "--tendency",
        "none",
        "--evaluator",
        "progress",
        "--learner",
        "q-learning",
        "--selector",
        "epsilon-greedy",
        "--episodes",
        "1",
        "--out",
        str(tmp_path),
        "-q",
        "-o",
        "world.max_steps=30",
    )
    assert r.exit_code == 0, r.output


def test_run_from_a_config_file(invoke, tmp_path):
    conf = tmp_path / "c.toml"
    conf.write_text(
        'seed = 2\n[procedure]\nepisodes = 1\n[world]\nname = "arena"\nmax_steps = 20\n[selector]\nname = '
        '"boltzmann"\nt0 = 0.5\n'
    )
    r = invoke("run", "--config", str(conf), "--out", str(tmp_path), "--name", "f", "-q")
    assert r.exit_code == 0, r.output
    written = (tmp_path / "f" / "config.toml").read_text()
    assert "t0 = 0.5" in written and "max_steps = 20" in written


@pytest.mark.parametrize(
    "args, needle",
    [
        (["-o", "selector.t00=2"], "error: selector.t00: not an option of boltzmann; did you mean 't0'?"),
        (["--learner", "sigmoidq"], "did you mean 'sigmoid-q'"),
        (["-o", "selector.t0=-1"], "selector.t0: input should be greater than 0"),
        (["-o", "selector.t0"], "expected KEY=VALUE"),
        (["--config", "/nonexistent/c.toml"], "not found"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(invoke, tmp_path, args, needle):
    r = CliRunner().invoke(cli, ["run", "--out", str(tmp_path), *args])
    assert r.exit_code == 2
    assert needle in r.output and "Traceback" not in r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_misspelled_key_in_a_config_file(tmp_path):
    conf = tmp_path / "c.toml"
    conf.write_text("[procedure]\nepisodse = 3\n")
    r = CliRunner().invoke(cli, ["run", "--config", str(conf), "--out", str(tmp_path)])
    assert r.exit_code == 2 and r.output.strip() == (  # the line names the file (found by tests/test_fuzz.py)
        f"error: config file {conf}: procedure.episodse: unknown key; did you mean 'episodes'? "
        "(valid: deploy, deploy_options, episodes, epsilon, evaluate, "
        "robots, stop_at_convergence, stuck_radius, stuck_window)"
    )


def test_components_lists_arena_and_sonar_with_options(invoke):
    r = invoke("components")
    assert r.exit_code == 0
    for word in ("arena", "sonar-16", "robot_radius", "max_range", "sigmoid-q", "paper", "boltzmann", "table1"):
        assert word in r.output
    r = invoke("components", "sensor")
    assert "angles_deg" in r.output and "mounting angles" in r.output and "arena" not in r.output


def test_components_unknown_kind_is_exit_2(invoke):
    r = CliRunner().invoke(cli, ["components", "planner"])
    assert r.exit_code == 2 and "known: world" in r.output


def test_plugins_lists_builtins_and_hooks(invoke):
    r = invoke("plugins")
    assert r.exit_code == 0 and "opnav.plugins.arena" in r.output and "opnav_register_worlds" in r.output


@pytest.mark.parametrize("args", [["--help"], ["components"]])
def test_help_and_listing_do_not_import_torch(args):
    code = (
        f"import sys; from opnav.cli import main; sys.argv=['opnav', *{args!r}]\ntry: main()\nexcept SystemExit: "
        "pass\nprint('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False"


def test_help_lists_plugin_commands_without_importing_the_components_or_pydantic():
    import os

    code = (
        "import sys; from opnav.cli import main; sys.argv=['opnav', '--help']\ntry: main()\nexcept SystemExit: pass\n"
        "print(sorted(m for m in ('numpy', 'pydantic', 'pymunk', 'torch') if m in sys.modules))"
    )
    env = {**os.environ, "OPNAV_LOAD_PLUGINS": ""}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
    assert out.strip().splitlines()[-1] == "[]"
    for command in ("check", "eval", "oracle", "reproduce", "sweep", "report", "run"):
        assert f"  {command} " in out


def test_help_texts_quote_the_code_not_a_copy_of_it(invoke):
    from opnav.core.config import named_configs
    from opnav.core.lockstep import MIN_ROBOTS
    from opnav.experiments.sweep.backends import BACKENDS

    def text(*args: str) -> str:  # unwrapped: click may break a line at a hyphen
        return "".join(invoke(*args, "--help").output.split())

    assert f"inlockstepfrom{MIN_ROBOTS}seeds" in text("run")
    assert f"anamedone:{','.join(named_configs())}." in text("run")
    assert f"Whererunsexecute:{','.join(BACKENDS)}." in text("reproduce")
