"""Learning on the paper scenario, over seeds (slow: about 3 s per 20-round run)."""

from __future__ import annotations

import statistics

import pytest

from opnav.core import config as cfg
from opnav.core.runner import execute

pytestmark = pytest.mark.slow


def train_steps(registry, tmp_path, components, seeds):
    out = []
    for seed in seeds:
        data = cfg.compose(None, components, ["procedure.evaluate=false"], seed=seed, out=str(tmp_path))
        out.append([e.steps for e in execute(cfg.resolve(data, registry), registry).episodes])
    return out


def test_steps_per_round_fall_with_a_goal_directed_signal(registry, tmp_path):
    runs = train_steps(registry, tmp_path, {"evaluator": "progress", "state_editor": "table1-signed"}, range(3))
    first = statistics.mean(s for r in runs for s in r[:5])
    last = statistics.mean(s for r in runs for s in r[-5:])
    assert last < 0.7 * first, (first, last)
    assert all(r[-1] < 1000 for r in runs)  # every seed's last round reaches the goal


def test_paper_configuration_entropy_falls_while_few_rounds_reach_the_goal(registry, tmp_path):
    """The honest result of docs/paper-mapping.md, held as a test so a change to it is seen."""
    data = cfg.compose(None, None, ["procedure.evaluate=false"], seed=0, out=str(tmp_path))
    episodes = execute(cfg.resolve(data, registry), registry).episodes
    entropy = [e.extras["entropy"] for e in episodes]
    assert entropy[-1] < entropy[0] - 0.5
    assert sum(e.reached for e in episodes) <= 10
