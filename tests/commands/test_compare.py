"""`opnav compare`: configurations side by side, each trained and deployed once."""

from __future__ import annotations

from click.testing import CliRunner

from opnav.cli import cli


def test_compare_trains_each_configuration_and_tabulates_the_deployed_episode(tmp_path) -> None:
    args = [
        "compare",
        "paper",
        "oc-nav",
        "--out",
        str(tmp_path),
        "-o",
        "procedure.episodes=2",
        "-o",
        "world.max_steps=40",
    ]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    rows = [line for line in r.output.splitlines() if line.startswith(("│ paper", "│ oc-nav"))]
    assert len(rows) == 2 and "greedy-unblocked" in rows[1]
    runs = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert [name.split("-", 2)[2] for name in runs] == ["oc-nav-s0", "paper-s0"]
    assert all((tmp_path / name / "summary.json").is_file() for name in runs)
    figures = list(tmp_path.glob("*-compare-s0.png"))
    if _has_matplotlib():
        assert len(figures) == 1 and figures[0].stat().st_size > 0
    else:
        assert "no trajectory figure" in r.output


def _has_matplotlib() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def test_an_unknown_configuration_is_one_line(tmp_path) -> None:
    r = CliRunner().invoke(cli, ["compare", "paper", "nope", "--out", str(tmp_path)])
    assert r.exit_code == 2 and r.output.strip().startswith("error: config 'nope': no such file")
