"""The scripting functions (`opnav.run`, `opnav.compose`...): the same runs as `opnav run`,
bad input as one line naming the field, and `import opnav` still cheap."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

import opnav
from opnav.cli import cli
from opnav.core.errors import OpnavError

README = Path(__file__).resolve().parents[1] / "README.md"
SHORT = {"world.max_steps": 40}


@pytest.fixture(autouse=True)
def builtins_only(monkeypatch):
    """Installed third-party plugins must not change what a name resolves to."""
    from opnav.core import registry

    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    monkeypatch.setattr(registry, "_REGISTRY", None)


def test_import_opnav_imports_neither_the_facade_nor_the_core() -> None:
    code = "import sys, opnav; print(sorted(m for m in ('opnav.api', 'opnav.core', 'numpy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.strip() == "[]"
    assert {"run", "run_seeds", "compose", "resolve", "load_config"} <= set(dir(opnav))
    with pytest.raises(AttributeError, match="no attribute 'rnu'"):
        opnav.rnu  # noqa: B018


def test_a_run_writes_the_files_opnav_run_writes(tmp_path: Path) -> None:
    result = opnav.run("paper", seed=3, episodes=2, out=tmp_path / "py", name="r", **SHORT, **{"selector.t0": 2.0})
    cli_run = CliRunner().invoke(
        cli,
        [
            *("run", "-c", "paper", "--seed", "3", "--episodes", "2", "--out", str(tmp_path / "cli"), "--name", "r"),
            *("-q", "-o", "world.max_steps=40", "-o", "selector.t0=2.0"),
        ],
    )
    assert cli_run.exit_code == 0, cli_run.output
    assert result.run_dir == tmp_path / "py" / "r" and len(result.episodes) == 3
    assert result.summary["episodes"] == 2 and result.summary["complete"]
    for name in ("episodes.jsonl", "trajectory.json", "checkpoint.npz"):
        assert (result.run_dir / name).read_bytes() == (tmp_path / "cli" / "r" / name).read_bytes(), name
    py, by_cli = (tomllib.loads((d / "r" / "config.toml").read_text()) for d in (tmp_path / "py", tmp_path / "cli"))
    assert {**py, "out": ""} == {**by_cli, "out": ""}


def test_compose_takes_slot_names_dotted_options_and_top_level_fields(tmp_path: Path) -> None:
    data = opnav.compose("oc-nav", learner="q-learning", seed=3, episodes=7, **{"learner.alpha": 0.3})
    assert data["learner"] == {"name": "q-learning", "alpha": 0.3}  # oc-nav's own learner options are dropped
    assert (data["seed"], data["procedure"]["episodes"]) == (3, 7)
    assert data["selector"] == opnav.load_config("oc-nav")["selector"]
    nested = opnav.compose({"seed": 1}, **{"world": "arena", "world.goal": [3.0, 3.5], "procedure": {"episodes": 2}})
    assert nested == {"seed": 1, "world": {"name": "arena", "goal": [3.0, 3.5]}, "procedure": {"episodes": 2}}
    given = {"selector": {"name": "boltzmann", "t0": 1.0}}
    assert opnav.compose(given, **{"selector.t0": 2.0})["selector"]["t0"] == 2.0 and given["selector"]["t0"] == 1.0
    toml = tmp_path / "c.toml"
    toml.write_text("seed = 5\n[learner]\nname = 'q-learning'\n")
    assert opnav.resolve(toml).run.seed == opnav.resolve(str(toml), seed=6).run.seed - 1 == 5


def test_run_seeds_gives_one_result_per_seed_in_order(tmp_path: Path) -> None:
    results = opnav.run_seeds("paper", [2, 0], episodes=1, out=tmp_path, name="p", batch="one-by-one", **SHORT)
    assert [r.run_dir.name for r in results] == ["p-s2", "p-s0"]
    alone = opnav.run("paper", seed=2, episodes=1, out=tmp_path, name="alone", **SHORT)
    assert (results[0].run_dir / "episodes.jsonl").read_bytes() == (alone.run_dir / "episodes.jsonl").read_bytes()


@pytest.mark.parametrize(
    ("config", "overrides", "message"),
    [
        (
            42,
            {},
            "config: expected a named configuration (actor-critic, neural-q, oc-nav, oc-nav-scale, paper), a .toml "
            "path or a dict (got int)",
        ),
        ("nope", {}, "config 'nope': no such file and no such named configuration"),
        ("paper", {"sede": 1}, "sede: unknown key; did you mean 'seed'?"),
        ("paper", {"seed": "x"}, "seed: input should be a valid integer"),
        ("paper", {"learner": "q-lerning"}, "learner: unknown learner 'q-lerning'"),
        ("paper", {"selector.t0": -1}, "selector.t0: input should be greater than 0 (got -1)"),
        ("paper", {"selector.t0": None}, "selector.t0: None is not a value an option can take"),
        (None, {"learner.alpha": {1, 2}}, "learner.alpha: {1, 2} is not a value an option can take"),
    ],
)
def test_bad_input_is_one_line_naming_the_field(config, overrides, message) -> None:
    with pytest.raises(OpnavError) as caught:
        opnav.run(config, **overrides)
    assert str(caught.value).startswith(message) and "\n" not in str(caught.value)


def test_an_error_from_a_config_file_names_the_file(tmp_path: Path) -> None:
    toml = tmp_path / "c.toml"
    toml.write_text("[selector]\nname = 'boltzmann'\nt0 = -1\n")
    with pytest.raises(OpnavError, match=f"^config file {re.escape(str(toml))}: selector.t0: "):
        opnav.resolve(toml)
    missing = tmp_path / "world.toml"
    toml.write_text(f"[world]\nname = 'arena'\nscenario = '{missing}'\n")
    with pytest.raises(OpnavError, match=f"^config file {re.escape(str(toml))}: .*{re.escape(str(missing))}"):
        opnav.run(toml, episodes=1, out=tmp_path)


def test_the_readme_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (code,) = re.findall(r"### From Python\n.*?```python\n(.*?)```", README.read_text(), re.S)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, str(README), "exec"), scope)
    assert scope["result"].run_dir.parent == Path("runs/py") and (scope["result"].run_dir / "summary.json").is_file()
    assert [r.run_dir for r in scope["results"]] == [Path(f"runs/py/q-s{seed}") for seed in range(4)]


def test_a_registry_given_is_the_one_the_components_come_from() -> None:
    from opnav.core.registry import build_registry

    own = build_registry(load_entry_points=False)
    resolved = opnav.resolve("paper", registry=own, learner="q-learning")
    assert resolved.components["learner"][0] is own.get("learner", "q-learning")
