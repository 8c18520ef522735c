"""The dwa controller: it needs a differential drive, keeps its window, reaches an open goal, and
with the sensed route leaves a pocket of cylinders that traps it without."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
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


def test_with_the_route_off_it_drives_as_it_did_before_the_route_existed(registry):
    # The pose after 150 steps in the U-trap, recorded before `learner.route` was added.
    comp = components(registry, "world.scenario=u-trap")
    comp.world.reset()
    comp.learner.begin_episode()
    for _ in range(150):
        comp.world.step(int(np.argmax(comp.learner.values(0, comp.sensor.sense(comp.world)))))
    assert tuple(comp.world.pose) == (3.932073011948798, 5.192616885955057, 0.19634954084936423)


def cup_of_cylinders(path: Path, start_y: float) -> Path:
    """A U of 0.3 m cylinders 0.4 m apart (gaps of 0.1 m), open towards -x, the robot inside
    it facing its closed end and the goal 2 m behind it: plain DWA's local minimum."""
    centres = [(5.0, 3.4 + 0.4 * i) for i in range(9)] + [(5.0 - 0.4 * i, y) for i in range(1, 5) for y in (3.4, 6.6)]
    lines = ['name = "cup"', "size = [8.0, 8.0]", f"start = [4.2, {start_y}]", "start_heading_deg = 0.0"]
    lines.append("goal = [7.0, 5.0]")
    for cx, cy in centres:
        ring = (k * math.tau / 16 for k in range(16))
        points = ", ".join(f"[{cx + 0.15 * math.cos(a):.4f}, {cy + 0.15 * math.sin(a):.4f}]" for a in ring)
        lines += ["", "[[obstacles]]", f"points = [{points}]"]
    path.write_text("\n".join(lines) + "\n")
    return path


def episode(comp, steps: int) -> tuple[bool, int]:
    """(reached within `steps`, collisions) of the greedy controller's episode."""
    world, learner = comp.world, comp.learner
    world.reset()
    learner.begin_episode()
    collisions = 0
    for _ in range(steps):
        result = world.step(int(np.argmax(learner.values(0, comp.sensor.sense(world)))))
        collisions += result.collided
        if result.reached:
            return True, collisions
    return False, collisions


@pytest.mark.parametrize("start_y", [4.6, 5.0, 5.4])
def test_the_sensed_route_leads_out_of_a_cup_of_cylinders_that_traps_plain_dwa(registry, tmp_path, start_y):
    world = f"world.scenario={cup_of_cylinders(tmp_path / 'cup.toml', start_y)}"
    # 300 steps: 15 m at the top speed, for a way round of about 7 m.
    assert episode(components(registry, world), 300) == (False, 0)
    assert episode(components(registry, world, "learner.route=sensed"), 300) == (True, 0)
