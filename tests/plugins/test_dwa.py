"""The dwa controller: it needs a differential drive, keeps its window, and reaches an open goal."""

from __future__ import annotations

from pathlib import Path

import pytest

import opnav
from opnav.core import config as cfg
from opnav.core.errors import ConfigError
from opnav.core.runner import build

DWA = Path(__file__).resolve().parents[2] / "examples" / "dwa.toml"


def components(registry, *overrides: str):
    data = cfg.compose(cfg.load_config(DWA), None, ("world.scenario=open", *overrides))
    return build(cfg.resolve(data, registry), registry)


def test_dwa_refuses_the_paper_robot(registry):
    data = cfg.compose({"learner": "dwa", "sensor": "lidar"}, None, ())
    with pytest.raises(ConfigError, match=r"learner dwa: the world Arena has no differential drive; set world\.drive"):
        build(cfg.resolve(data, registry), registry)


def test_dwa_refuses_a_horizon_below_one_period(registry):
    with pytest.raises(ConfigError, match=r"learner.horizon: 0.05 s is shorter than one control period \(0.1 s\)"):
        components(registry, "learner.horizon=0.05")


def test_dwa_gives_one_value_per_command_and_ranks_a_collision_last(registry):
    comp = components(registry, "world.start=[0.4, 5.0]", "world.start_heading_deg=180")
    comp.world.reset()
    values = comp.learner.values(0, comp.sensor.sense(comp.world))
    assert values.shape == (comp.world.n_actions,)
    # Facing the wall 0.15 m away: driving on is refused, turning in place is not.
    commands = comp.world.drive.commands
    assert max(values[i] for i, (v, _) in enumerate(commands) if v > 0) < max(
        values[i] for i, (v, w) in enumerate(commands) if v == 0 and w != 0
    )


def test_dwa_reaches_the_open_arenas_goal_without_a_collision(tmp_path):
    out = opnav.run(str(DWA), out=tmp_path, episodes=1, **{"world.scenario": "open"})
    ev = out.summary["evaluation"]
    assert ev["success"] and ev["collisions"] == 0
    assert ev["time_s"] == pytest.approx(0.1 * ev["steps"])
    assert 0 < ev["barn"] <= 0.5  # clipped at twice the optimal time
