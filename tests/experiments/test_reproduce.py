from __future__ import annotations

import json

import pytest

pytest.importorskip("matplotlib", reason="opnav reproduce draws with the 'report' extra")

from opnav.experiments.reproduce import controls
from opnav.experiments.reproduce import run as rp
from opnav.experiments.reproduce.render import write_all
from opnav.experiments.sweep.backends import make_backend


@pytest.fixture(scope="module")
def results(registry):
    quick = ("procedure.episodes=2", "procedure.robots=2")
    return rp.reproduce(
        registry, range(2), make_backend("serial"), episodes=2, control_episodes=2, distribution_overrides=quick
    )


def test_every_run_and_evaluation_is_there(results):
    assert set(results.trained) == {(v, w, s) for v in rp.VARIANTS for w in rp.TRAIN_WORLDS for s in (0, 1)}
    assert set(results.transfer) == {(v, w, s) for v in rp.VARIANTS for w in rp.TRANSFER_WORLDS for s in (0, 1)}
    assert set(results.apf) == set(rp.APF_WORLDS)
    assert results.apf["dense"]["stuck"]  # Fig. 9(b): APF is trapped


def test_the_representative_seed_is_the_median_not_the_best(results):
    runs = {s: results.trained[("paper", "paper", s)] for s in (0, 1)}
    totals = {s: sum(e.steps for e in f.episodes if e.phase == "train") for s, f in runs.items()}
    assert results.representative["paper"] == min(totals, key=lambda s: (totals[s], s))


def test_figures_results_and_the_claim_table(results, registry, tmp_path):
    written = write_all(results, registry, tmp_path / "out", tmp_path / "doc.md")
    names = {p.name for p in written}
    assert {"fig5a-steps-per-round.png", "fig5b-ending-step.png", "fig6-entropy.png", "fig9-apf.png"} <= names
    assert all(p.stat().st_size > 0 for p in written)
    doc = (tmp_path / "doc.md").read_text()
    table = [line for line in doc.splitlines() if line.startswith("| ") and "**" in line]
    assert len(table) == 6 and all(("**yes**" in row) or ("**partly**" in row) or ("**no**" in row) for row in table)
    rows = [line for line in doc.splitlines() if line.startswith(("| paper |", "| oc-nav |"))]
    assert len(rows) == 2 * len(controls.CELL_ORDER)
    assert "- **oc-nav**: does not learn to reach the goal" in doc  # 2 rounds are not enough
    assert "](out/fig5a-steps-per-round.png)" in doc
    data = json.loads((tmp_path / "out" / "results.json").read_text())
    assert data["seeds"] == [0, 1] and "paper" in data["statistics"]
    assert data["controls"]["oc-nav"]["cells"]["goal-blind"]["n"] == 2
    assert "## Fig. 8 for oc-nav trained over a distribution" in doc
    assert [line for line in doc.splitlines() if line.startswith("| oc-nav-scale |")] == [
        results.distribution.table().splitlines()[2 + i] for i in range(len(rp.TRANSFER_WORLDS))
    ]
    assert set(data["distribution"]["cells"]) == set(rp.TRANSFER_WORLDS)
    assert all(cell["n"] == 2 for cell in data["distribution"]["cells"].values())


def test_the_distribution_is_trained_apart_and_deployed_on_the_transfer_worlds(results, registry):
    """Each seed's saved policy on each transfer world: what `opnav eval RUN --world-file` gives."""
    from opnav.core import config as cfg
    from opnav.core.fleet import train_fleet
    from opnav.experiments.evaluate import evaluation_data
    from opnav.experiments.reproduce import distribution

    over = results.distribution
    assert len(over.train_steps) == 2 and all(s > 0 for s in over.train_steps)
    data = cfg.compose(cfg.load_config(distribution.CONFIG), None, ("procedure.episodes=2", "procedure.robots=2"))
    assert data["world"]["name"] == "generated", "trained over drawn layouts, not the paper scenario"
    outcome = train_fleet(cfg.resolve({**data, "seed": 1}, registry), registry, say=lambda line: None)
    episode = controls.deploy_elsewhere(evaluation_data(data), registry, 1, "transfer-b", outcome.checkpoint)
    assert over.cells["transfer-b"].episodes[1] == episode


def test_the_anchor_is_reported_beside_its_configuration(results, registry, tmp_path):
    runs = [
        {"seed": s, "steps": 5000, "train_wall_s": 100.0, "success": s < 1, "length_ratio": 1.1 if s < 1 else None}
        for s in (0, 1)
    ]
    write_all(results, registry, tmp_path / "out", tmp_path / "doc.md", {"config": "oc-nav", "runs": runs})
    doc = (tmp_path / "doc.md").read_text()
    assert "## The anchor: Stable-Baselines3 PPO" in doc and "| SB3 PPO | 2 (0, 1) | 1/2 |" in doc
    assert "| oc-nav | 2 |" in doc and doc.index("## The anchor") < doc.index("## Figures")
