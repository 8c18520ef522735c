"""One convention each across the commands: hints print their brackets, names are never split
in a table, and numbers are printed one way (`opnav.commands.numbers`)."""

from __future__ import annotations

import io
import re
import tomllib

from click.testing import CliRunner
from rich.console import Console

from opnav.cli import cli
from opnav.commands import compare, numbers
from opnav.commands.console import print_components, print_plugins
from opnav.core import extras
from opnav.core.registry import get_registry
from opnav.plugin import SelectorSpec, hookimpl
from opnav.testing import registry_with


def test_the_missing_figure_hint_keeps_the_extra_in_brackets(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(compare, "_figure", lambda *args: None)  # as without matplotlib
    args = ["compare", "paper", "--out", str(tmp_path), "-o", "procedure.episodes=1", "-o", "world.max_steps=20"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    hint = next(line for line in r.output.splitlines() if "no trajectory figure" in line)
    assert "[report]" in hint and hint.endswith(f"{extras.install_hint('report')})")


def test_from_a_checkout_the_hint_is_the_editable_install_of_the_extra(monkeypatch) -> None:
    monkeypatch.chdir(extras.CHECKOUT)
    assert re.fullmatch(r"\S*pip install -e '\.\[gym\]'", extras.install_hint("gym"))
    monkeypatch.setattr(extras, "CHECKOUT", extras.CHECKOUT / "no-such-folder")
    assert extras.install_hint("gym") == "pip install 'opnav[gym]'"


class _Bracketed:
    """A plugin whose selector's summary names an extra in brackets."""

    @hookimpl
    def opnav_register_selectors(self):
        return [SelectorSpec(name="bracketed", factory=lambda config, context: None, summary="needs opnav[report]")]


def test_listings_print_their_brackets() -> None:
    registry = registry_with(_Bracketed())
    registry.problems.append("plugin 'x' skipped: pip install 'opnav[gym]'")
    out = io.StringIO()
    console = Console(file=out, width=200)
    print_components(registry, "selector", False, console)
    print_plugins(registry, console)
    assert "needs opnav[report]" in out.getvalue() and "pip install 'opnav[gym]'" in out.getvalue()


def test_a_100_column_table_never_splits_a_name() -> None:
    out = io.StringIO()
    registry = get_registry()
    print_components(registry, "selector", True, Console(file=out, width=100))
    text = out.getvalue()
    for name in registry.names("selector"):
        entry = registry.get("selector", name)
        assert re.search(rf"│ {re.escape(name)} +│", text), name
        assert re.search(rf"│ {re.escape(entry.plugin)} +│", text), entry.plugin


def test_numbers_are_printed_one_way() -> None:
    assert numbers.metres(10.370436) == "10.37 m" and numbers.metres(None) == "-"
    assert numbers.fraction(0.666667) == "0.67" and numbers.fraction(None) == "-"
    assert numbers.seconds(6.71) == "6.7 s" and numbers.per_second(12345.6) == "12,346 steps/s"


def test_a_run_summary_prints_rounded_numbers(tmp_path) -> None:
    args = ["run", "--episodes", "2", "-o", "world.max_steps=30", "--out", str(tmp_path), "-q"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    summary = next(line for line in r.output.splitlines() if line.startswith("complete: "))
    shape = r"complete: 2 rounds, success rate \d\.\d\d, \d+ steps in \d+\.\d s \([\d,-]+ steps/s\)"
    assert re.fullmatch(shape, summary), summary
    deployed = next(line for line in r.output.splitlines() if line.startswith("deployed "))
    assert re.search(r"path \d+\.\d\d m \(optimal \d+\.\d\d m\), SPL (\d\.\d\d|-)$", deployed), deployed
    heartbeat = next(line for line in r.output.splitlines() if line.startswith("rounds: "))
    assert re.fullmatch(r"rounds: 2/2 \(\d+\.\d s\)", heartbeat)


SWEEP = '[sweep]\nname = "s"\nseeds = 1\n[base.world]\nname = "arena"\n[factors]\nselector = ["boltzmann"]\n'


def _dry_run(tmp_path, *args: str):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    return CliRunner().invoke(cli, ["sweep", str(path), "--dry-run", "--out", str(tmp_path / "out"), *args])


def _seeds_listed(output: str) -> list[int]:
    return [int(m) for m in re.findall(r"  seed (\d+)  ", output)]


def test_seeds_are_ranges_everywhere_and_a_count_is_seed_count(tmp_path) -> None:
    r = _dry_run(tmp_path, "--seeds", "2-4,7")
    assert r.exit_code == 0, r.output
    assert _seeds_listed(r.output) == [2, 3, 4, 7]
    r = _dry_run(tmp_path, "--seed-count", "2")
    assert r.exit_code == 0 and _seeds_listed(r.output) == [0, 1]


def test_the_old_count_spelling_is_one_line_naming_the_new_ones(tmp_path) -> None:
    for r in (_dry_run(tmp_path, "--seeds", "3"), CliRunner().invoke(cli, ["reproduce", "--seeds", "3"])):
        assert r.exit_code == 2 and r.output.count("\n") == 1, r.output
        assert "--seed-count 3 for seeds 0-2" in r.output and "--seeds 3-3" in r.output
    r = _dry_run(tmp_path, "--seeds", "0-1", "--seed-count", "2")
    assert r.exit_code == 2 and r.output == "error: --seeds: give --seeds or --seed-count, not both\n"
    r = CliRunner().invoke(cli, ["reproduce", "--seeds", "0-3", "--first-seed", "2"])
    assert r.exit_code == 2 and r.output.startswith("error: --first-seed: goes with --seed-count")


def _eval_apf(*args: str):
    task = ["--world-file", "open", "--learner", "apf", "--start", "2,2", "--goal", "6,5", "-o", "world.max_steps=5"]
    return CliRunner().invoke(cli, ["eval", *task, *args])


def test_evals_out_is_a_folder_as_everywhere(tmp_path) -> None:
    r = _eval_apf("--out", str(tmp_path / "made"))
    assert r.exit_code == 0, r.output
    assert [p.name for p in (tmp_path / "made").iterdir()] == ["eval-open.json"]
    r = _eval_apf("--out", str(tmp_path / "e.json"))  # the first spelling, a file: kept
    assert r.exit_code == 0 and (tmp_path / "e.json").is_file()


def test_checks_key_value_limit_is_greedy_limit_and_evals_limit_a_count() -> None:
    r = CliRunner().invoke(cli, ["check", "selector", "boltzmann", "--greedy-limit", "t0=1e-6"])
    assert r.exit_code == 0 and "  pass  greedy_limit" in r.output
    shown = CliRunner().invoke(cli, ["check", "--help"]).output
    assert "--greedy-limit KEY=VALUE" in shown and "--limit" not in shown
    assert "--limit INTEGER RANGE" in CliRunner().invoke(cli, ["eval", "--help"]).output


def _run_names(folder) -> list[str]:
    """The run directories in `folder`, without their time stamp."""
    return sorted(p.name.split("-", 2)[2] for p in folder.iterdir() if p.is_dir())


def test_run_names_its_directories_after_the_configuration_as_compare_does(tmp_path) -> None:
    tiny = ["--episodes", "1", "-o", "world.max_steps=20", "-q"]
    for out, more in (("one", ()), ("seeds", ("--seeds", "0-1", "--batch", "one-by-one"))):
        r = CliRunner().invoke(cli, ["run", "--config", "oc-nav", "--out", str(tmp_path / out), *tiny, *more])
        assert r.exit_code == 0, r.output
    assert _run_names(tmp_path / "one") == ["oc-nav-s0"]
    assert _run_names(tmp_path / "seeds") == ["oc-nav-s0", "oc-nav-s1"]
    r = CliRunner().invoke(cli, ["run", "--out", str(tmp_path / "flags"), *tiny])
    assert r.exit_code == 0 and _run_names(tmp_path / "flags") == ["sigmoid-q-boltzmann-s0"]  # no config: its modules


def test_the_readme_gives_one_quiet_install_line_per_extra() -> None:
    project = tomllib.loads((extras.CHECKOUT / "pyproject.toml").read_text())["project"]
    extras_declared = project["optional-dependencies"]
    readme = (extras.CHECKOUT / "README.md").read_text()
    quiet = 'PYTHONWARNINGS="ignore:Editable installation" .venv/bin/pip install -e '
    listed = re.findall(rf"^{re.escape(quiet)}'\.\[(\w+)\]'", readme, flags=re.MULTILINE)
    assert sorted(listed) == sorted(extras_declared)
