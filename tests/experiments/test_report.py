"""`opnav report`: figures and a self-contained HTML page for a run and for a sweep."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_sweep import write_sweep

from opnav.cli import cli
from opnav.core import config as cfg
from opnav.core.runner import execute
from opnav.experiments.sweep.aggregate import METRIC, mean_ci, read_manifest, read_summary
from opnav.experiments.sweep.backends import SerialBackend
from opnav.experiments.sweep.design import load_plan
from opnav.experiments.sweep.engine import run_sweep

pytest.importorskip("matplotlib", reason="matplotlib is not installed (the `report` extra)")

from matplotlib.ticker import MaxNLocator

from opnav.experiments.report import figures
from opnav.experiments.report.build import build_report

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, registry) -> Path:
    data = cfg.compose(
        None, None, ["world.max_steps=40"], episodes=2, seed=1, out=str(tmp_path_factory.mktemp("runs")), name="r"
    )
    return execute(cfg.resolve(data, registry), registry).run_dir


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory, registry) -> Path:
    tmp = tmp_path_factory.mktemp("sweep")
    plan = load_plan(write_sweep(tmp, 'tendency = ["entropy", "none"]\n'), registry, out=tmp / "out")
    run_sweep(plan, SerialBackend(), registry, load_entry_points=False)
    return plan.out


class Page(HTMLParser):
    """Collects what a self-contained page must not have, and its data block."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.external: list[str] = []
        self.data: list[str] = []
        self._in_data = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "img":
            self.images.append(a.get("src") or "")
        if tag in ("link", "iframe") or (tag == "script" and "src" in a):
            self.external.append(tag)
        self._in_data = tag == "script" and a.get("type") == "application/json"

    def handle_endtag(self, tag: str) -> None:
        self._in_data = False

    def handle_data(self, data: str) -> None:
        if self._in_data:
            self.data.append(data)


def parse(html_path: Path) -> tuple[Page, dict]:
    page = Page()
    page.feed(html_path.read_text())
    return page, json.loads("".join(page.data))


class Tables(HTMLParser):
    """Every table's rows of cell texts."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self._in_cell = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self.tables[-1][-1].append("")
            self._in_cell = True

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th"):
            self._in_cell = False

    def handle_data(self, data: str) -> None:
        if self._in_cell:
            self.tables[-1][-1][-1] += data


NUMBER = r"-?[0-9.]+(?:e[+-]?[0-9]+)?"
CELL = re.compile(rf"({NUMBER})(?: ±({NUMBER})| \[({NUMBER}), ({NUMBER})\])?(?: n=\d+)?")


def cell_intervals(html: str, labels: dict[str, str]) -> list[tuple[str, float, float]]:
    """The aggregate table's intervals as shown: (metric key, low, high) of every cell with one."""
    parser = Tables()
    parser.feed(html)
    head, *rows = parser.tables[0]
    keys = {label: key for key, label in labels.items()}
    out = []
    for row in rows:
        for label, text in zip(head[2:], row[2:], strict=True):
            match = CELL.fullmatch(text.strip())
            assert text == "-" or match, text
            if match and match[2]:
                mean, half = float(match[1]), float(match[2])
                out.append((keys[label], mean - half, mean + half))
            elif match and match[3]:
                out.append((keys[label], float(match[3]), float(match[4])))
    return out


def assert_in_bounds(key: str, low: float, high: float, slack: float = 0.0) -> None:
    """`low`..`high` inside metric `key`'s range (`slack`: the table's rounding)."""
    m = METRIC[key]
    assert low <= high, (key, low, high)
    assert m.low is None or low >= m.low - slack, (key, low, high)
    assert m.high is None or high <= m.high + slack, (key, low, high)


def assert_every_interval_in_bounds(html: str, agg: dict) -> int:
    """Every interval of the page's data and of its table inside its quantity's range;
    returns how many the table shows."""
    for p in agg["points"]:
        for key, stat in p["metrics"].items():
            if stat["ci_low"] is not None:
                assert_in_bounds(key, stat["ci_low"], stat["ci_high"])
                assert stat["ci_low"] <= stat["mean"] <= stat["ci_high"]
    shown = cell_intervals(html, agg["metrics"])
    for key, low, high in shown:
        assert_in_bounds(key, low, high, slack=0.005 * max(1.0, abs(high)))
    return len(shown)


def test_a_two_seed_sweeps_intervals_stay_in_each_quantitys_range(sweep_dir, registry, tmp_path):
    """With 2 seeds (t = 12.7) the t interval left the quantities' ranges: collisions and wall
    times below 0. Each interval is now clipped to its range (Wilson's for success rates),
    in the aggregate and in the table, where a clipped one reads `mean [low, high]`."""
    html = build_report(sweep_dir, registry, out=tmp_path / "rep", animate=False)[-1]
    _, data = parse(html)
    agg = data["aggregate"]
    assert len(agg["seeds"]) == 2
    assert assert_every_interval_in_bounds(html.read_text(), agg) >= 8
    manifest = read_manifest(sweep_dir)
    left = set()
    for point in manifest["points"]:
        summaries = [read_summary(sweep_dir / "runs" / r["id"]) for r in point["runs"]]
        for key, m in METRIC.items():
            raw = mean_ci([m.read(s) for s in summaries])
            if raw.ci_low is not None and m.low is not None and raw.ci_low < m.low:
                left.add(key)
    # what the t interval alone gave: collisions are the seeded runs' own, so this holds on
    # every machine (wall times leave the range only when the two runs' times differ enough)
    assert "train_collisions" in left


def test_an_all_zero_panel_spans_0_to_1_and_counts_get_whole_ticks(sweep_dir):
    from opnav.experiments.sweep.aggregate import aggregate

    agg = aggregate(sweep_dir)
    for p in agg["points"]:
        p["metrics"]["spl"] = {"n": 2, "mean": 0.0, "sd": 0.0, "ci_low": 0.0, "ci_high": 0.0}
    fig = figures.ablation_figure(agg)
    panels = {ax.get_title(): ax for ax in fig.axes if ax.get_visible()}
    assert panels[agg["metrics"]["spl"]].get_xlim() == (0.0, 1.0)  # was -0.055..0.055
    assert panels[agg["metrics"]["train_success"]].get_xlim() == (0.0, 1.0)
    for key in ("train_collisions", "wall_s"):
        assert panels[agg["metrics"][key]].get_xlim()[0] == 0.0
    assert list(panels[agg["metrics"]["length_ratio"]].get_xticks()) == []  # no run has it: no axis
    assert isinstance(panels[agg["metrics"]["train_collisions"]].xaxis.get_major_locator(), MaxNLocator)

    def run(steps: tuple[int, int], entropy: float) -> list[dict]:
        return [
            {"phase": "train", "episode": r, "steps": s, "entropy": entropy, "reached": False}
            for r, s in zip((1, 2), steps, strict=True)
        ]

    runs = [run((2, 30), 0.1), run((40, 1), 0.0)]
    fig = figures.curves_figure({"base": runs}, {"base": {"steps": 40.0, "entropy": math.log2(5)}})
    for ax, top in zip(fig.axes, (40.0, math.log2(5)), strict=True):
        (band,) = ax.collections
        ys = band.get_paths()[0].vertices[:, 1]
        assert ys.min() >= 0.0 and ys.max() <= top + 1e-9  # the t band went from -220 to 262 steps
        ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks)  # rounds 1 and 2, no 1.5


def test_run_report_draws_every_figure_into_one_self_contained_page(run_dir, registry):
    written = build_report(run_dir, registry)
    names = [p.name for p in written]
    assert names == ["steps.png", "entropy.png", "trajectories.png", "greedy.gif", "report.html"]
    signatures = {".png": b"\x89PNG\r\n\x1a\n", ".gif": b"GIF89a"}
    for p in written[:-1]:
        assert p.read_bytes().startswith(signatures[p.suffix])
    page, data = parse(run_dir / "report" / "report.html")
    assert len(page.images) == 4 and not page.external
    assert all(src.startswith(("data:image/png;base64,", "data:image/gif;base64,")) for src in page.images)
    episodes = (run_dir / "episodes.jsonl").read_text().splitlines()
    assert data["kind"] == "run" and len(data["episodes"]) == len(episodes) == 3
    assert data["summary"] == json.loads((run_dir / "summary.json").read_text())


def test_an_unfinished_run_is_drawn_from_its_recorded_rounds(run_dir, registry, tmp_path):
    partial = tmp_path / "partial"
    partial.mkdir()
    for name in ("config.toml", "episodes.jsonl"):
        shutil.copy(run_dir / name, partial / name)
    written = build_report(partial, registry, animate=False)
    assert [p.name for p in written] == ["steps.png", "entropy.png", "report.html"]
    assert "not finished" in written[-1].read_text()


def test_sweep_report_has_ablation_bars_curves_and_the_aggregate(sweep_dir, registry):
    written = build_report(sweep_dir, registry, out=sweep_dir / "rep")
    assert [p.name for p in written] == ["ablation.png", "curves.png", "report.html"]
    page, data = parse(written[-1])
    assert len(page.images) == 2 and all(src.startswith("data:image/png;base64,") for src in page.images)
    assert data["kind"] == "sweep" and [p["label"] for p in data["aggregate"]["points"]] == ["base", "tendency=none"]
    assert data["manifest"] == json.loads((sweep_dir / "sweep.json").read_text())


def test_report_cli_and_its_one_line_errors(run_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("OPNAV_LOAD_PLUGINS", "")
    r = CliRunner().invoke(cli, ["report", str(run_dir), "--out", str(tmp_path / "rep"), "--no-animation"])
    assert r.exit_code == 0, r.output
    assert f"wrote {tmp_path / 'rep' / 'report.html'}" in r.output
    r = CliRunner().invoke(cli, ["report", str(tmp_path)])
    assert (
        r.exit_code == 2
        and r.output.strip()
        == f"error: {tmp_path}: neither a run directory (episodes.jsonl) nor a sweep directory (sweep.json)"
    )
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    r = CliRunner().invoke(cli, ["report", str(run_dir)])
    assert r.exit_code == 2 and r.output.strip() == "error: opnav report needs matplotlib: pip install 'opnav[report]'"


needs_chromium = pytest.mark.skipif(
    not Path(CHROMIUM).exists(), reason="no chromium at /usr/bin/chromium (.ci/run installs it where apt can)"
)


def read_netlog(path: Path) -> dict:
    """Chromium's net log; one cut short at exit lacks its closing `]}`."""
    text = path.read_text().rstrip()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return json.loads(text.rstrip(",") + "]}")


def dump_dom(page: Path, tmp: Path) -> str:
    """The page's DOM as headless Chromium laid it out."""
    done = subprocess.run(
        [
            CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
            "--host-resolver-rules=MAP * ~NOTFOUND", f"--user-data-dir={tmp / 'dom-profile'}",
            "--virtual-time-budget=3000", "--dump-dom", page.as_uri(),
        ],
        check=True, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    return done.stdout


def browse(page: Path, tmp: Path) -> tuple[Path, list[str], list[str]]:
    """Load `page` in headless Chromium: its screenshot, its console messages and every URL the
    page asked the network for (from Chromium's own net log), besides file: and data: URLs."""
    shot, netlog = tmp / "shot.png", tmp / "netlog.json"
    done = subprocess.run(
        [
            CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run", "--enable-logging=stderr", "--v=0",
            # Nothing leaves the machine: every host name fails to resolve (IP literals stay).
            "--host-resolver-rules=MAP * ~NOTFOUND", "--no-pings", "--disable-domain-reliability",
            f"--log-net-log={netlog}", f"--user-data-dir={tmp / 'profile'}", f"--screenshot={shot}",
            "--window-size=1200,900", "--virtual-time-budget=3000", page.as_uri(),
        ],
        check=True, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    console = [line for line in done.stderr.splitlines() if ":CONSOLE" in line]
    log = read_netlog(netlog)
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    # The page's own requests; the browser's background ones have no origin.
    urls = {
        e["params"]["url"]
        for e in log.get("events", [])
        if e.get("type") == start and e.get("params", {}).get("initiator", "not an origin") != "not an origin"
    }
    requests = sorted(u for u in urls if not u.startswith(("file:", "data:")))
    return shot, console, requests


@pytest.mark.slow
@needs_chromium
@pytest.mark.parametrize("which", ["run", "sweep"])
def test_headless_chromium_renders_each_report_page(which, run_dir, sweep_dir, registry, tmp_path):
    html = build_report(run_dir if which == "run" else sweep_dir, registry, out=tmp_path / "rep", animate=False)[-1]
    shot, console, requests = browse(html, tmp_path)
    assert console == [], f"console messages: {console}"
    assert requests == [], f"the page asked the network for {requests}"
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (1200, 900)
        # A blank or error page is (almost) one colour; the report has text, tables and figures.
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or ()) > 50


@pytest.mark.slow
@needs_chromium
def test_headless_chromium_shows_a_two_seed_sweep_report_with_every_interval_in_its_bounds(
    sweep_dir, registry, tmp_path
):
    html = build_report(sweep_dir, registry, out=tmp_path / "rep", animate=False)[-1]
    _, data = parse(html)
    assert len(data["aggregate"]["seeds"]) == 2
    shot, console, requests = browse(html, tmp_path)
    assert console == [] and requests == []
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (1200, 900) and len(im.convert("RGB").getcolors(maxcolors=1 << 20) or ()) > 50
    assert assert_every_interval_in_bounds(dump_dom(html, tmp_path), data["aggregate"]) >= 8


@pytest.mark.slow
@needs_chromium
def test_the_browser_check_sees_console_errors_network_requests_and_blank_pages(tmp_path):
    broken = tmp_path / "broken.html"
    broken.write_text(
        "<html><body><script>console.error('boom'); fetch('http://127.0.0.1:9/x');</script></body></html>"
    )
    shot, console, requests = browse(broken, tmp_path)
    assert any("boom" in line for line in console)
    assert "http://127.0.0.1:9/x" in requests
    from PIL import Image

    with Image.open(shot) as im:
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or ()) <= 50
