"""The `lidar` sensing model: its beams' layout, their readings and groups, quantization."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from pydantic import ValidationError

from opnav.core.batched import BatchedWorld, Poses
from opnav.plugins.arena import Arena, ArenaConfig
from opnav.plugins.lidar import Lidar, LidarConfig


def world(path, **kw):
    w = Arena.from_config(ArenaConfig(scenario=str(path), start_heading_deg=0.0, **kw))
    w.reset()
    return w


def test_a_wall_at_a_known_distance_is_read_by_the_beams_facing_it(box_world):
    # 4 m box, robot 1 m from the wall ahead (x = 4), 3 m from the one behind, 2 m from the sides.
    p = Lidar(LidarConfig(beams=4)).sense(world(box_world, start=(3.0, 2.0)))
    assert np.degrees(Lidar(LidarConfig(beams=4)).angles).tolist() == [180, 90, 0, -90]
    assert p.ranges == pytest.approx((2.75, 1.75, 0.75, 1.75))
    assert (p.left, p.front, p.right) == pytest.approx((1.75, 0.75, 1.75))


def test_beams_spread_over_the_field_of_view_and_fall_into_the_sonar_groups():
    lidar = Lidar(LidarConfig(beams=5, fov_deg=90))
    assert np.degrees(lidar.angles) == pytest.approx([45, 22.5, 0, -22.5, -45])
    assert lidar.groups == ((0,), (1, 2, 3), (4,))
    full = Lidar(LidarConfig())
    assert len(full.angles) == 360 and np.diff(np.degrees(full.angles)) == pytest.approx(-1.0)
    assert 0.0 in np.degrees(full.angles).tolist()


def test_a_field_of_view_too_narrow_for_the_side_groups_is_refused():
    with pytest.raises(ValidationError, match="no beam falls in the left group; change beams, fov_deg"):
        LidarConfig(fov_deg=40)


def test_readings_are_rounded_to_the_resolution_and_clipped(box_world):
    # 0.8 m ahead: 0.8 / 0.3 = 2.67 rounds to 3, so 0.9 m; the others 1.75 -> 1.8, 2.75 -> 2.7.
    p = Lidar(LidarConfig(beams=4, resolution=0.3)).sense(world(box_world, start=(2.95, 2.0)))
    assert p.ranges == pytest.approx((2.7, 1.8, 0.9, 1.8))
    assert p.front == pytest.approx(0.9)
    near = Lidar(LidarConfig(beams=4, resolution=1.0, max_range=2.5)).sense(world(box_world, start=(3.7, 2.0)))
    # 0.05 m ahead rounds to 0, below min_range: the reading is min_range. Behind, 3.45 m is
    # beyond max_range: the beam saw nothing and reads max_range, not max_range rounded (2 m).
    assert near.ranges[2] == 0.15 and near.ranges[0] == 2.5


def test_the_target_is_read_as_the_sonar_reads_it(box_world):
    p = Lidar(LidarConfig()).sense(world(box_world, goal=(2.0, 3.5)))
    assert p.target_bearing == pytest.approx(math.pi / 2) and p.target_distance == pytest.approx(1.5)


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"resolution": 12.0}, "resolution (12.0) must be below max_range (12.0)"),
        ({"fov_deg": 400}, "less than or equal to 360"),
        ({"min_range": 13.0}, "min_range (13.0) must be below max_range"),
        ({"beams": 2}, "greater than or equal to 3"),
    ],
)
def test_bad_options(options, needle):
    with pytest.raises(ValidationError, match=re.escape(needle)):
        LidarConfig(**options)


def test_the_batched_form_needs_a_world_that_casts_rays():
    class Walker(BatchedWorld):  # moves robots, casts no rays
        def reset(self, ids):
            raise AssertionError("not called")

        def step(self, ids, poses, actions):
            raise AssertionError("not called")

    form = Lidar.batched([Lidar(LidarConfig()), Lidar(LidarConfig())])
    poses = Poses(np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(TypeError, match=r"sensor lidar casts rays, and the batched world \(Walker\) cannot"):
        form.sense(np.arange(2), Walker([]), poses)
