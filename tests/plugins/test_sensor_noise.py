"""The range sensors' noise (opnav/plugins/beams.py): off by default, its statistics from a
fixed seed, each kind from its own stream, reproducible, and its options' one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from opnav.core.batched import Poses
from opnav.core.compiled import numba
from opnav.core.types import Pose
from opnav.plugins.arena import Arena, ArenaConfig
from opnav.plugins.lidar import Lidar, LidarConfig
from opnav.plugins.sonar import Sonar16, SonarConfig
from tests.oneline import invoke, one_line

READS = 2000
#: The box's four beams from its centre: 2 m to each wall, minus the robot's 0.25 m radius.
EXACT = 1.75


@pytest.fixture
def box(box_world):
    w = Arena.from_config(ArenaConfig(scenario=str(box_world), start_heading_deg=0.0))
    w.reset()
    return w


def lidar(seed=0, **noise):
    return Lidar(LidarConfig(beams=4, **noise), np.random.default_rng(seed))


def readings(sensor, world, reads=READS):
    return np.array([sensor.sense(world).ranges for _ in range(reads)])


def test_exact_by_default_and_drawing_nothing(box):
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    seeded, plain = Sonar16(SonarConfig(), rng), Sonar16(SonarConfig())
    assert seeded.noise is None and seeded.sense(box) == plain.sense(box)
    assert rng.bit_generator.state == state
    assert set(readings(lidar(), box, 5)[:, 1:].ravel().tolist()) == {EXACT}


def test_range_noise_is_gaussian_with_the_given_std(box):
    r = readings(lidar(range_noise=0.05), box)[:, 1:]  # the beams 2 m from a wall (not the one behind)
    assert abs(r.mean() - EXACT) < 0.003 and abs(r.std() - 0.05) < 0.003


def test_dropouts_read_max_range_at_the_given_rate(box):
    r = readings(lidar(dropout=0.2), box)
    dropped = r == 12.0
    assert abs(dropped.mean() - 0.2) < 0.015
    assert set(r[~dropped].tolist()) == {EXACT}


def test_angle_jitter_turns_each_beam_by_a_gaussian_error(box):
    r = readings(lidar(angle_jitter_deg=5.0), box)[:, 1:]
    # A beam off by e from a wall's normal, 2 m away, reads 2 / cos(e) - 0.25.
    error = np.arccos(np.clip(2.0 / (r + 0.25), -1, 1))
    assert r.min() >= EXACT - 1e-12
    assert abs(math.degrees(math.sqrt((error**2).mean())) - 5.0) < 0.25


def test_the_sonar_has_the_same_noise(box):
    sonar = Sonar16(SonarConfig(dropout=0.3, max_range=1.0), np.random.default_rng(1))
    r = readings(sonar, box, 500)
    assert (r == 1.0).all()  # every wall is beyond 1 m: dropped or not, max_range
    noisy = readings(Sonar16(SonarConfig(range_noise=0.05), np.random.default_rng(1)), box, 500)
    exact = Sonar16(SonarConfig()).sense(box).ranges
    assert abs((noisy - exact).mean()) < 0.005 and abs((noisy - exact).std() - 0.05) < 0.005


def test_a_seed_gives_the_same_readings_and_another_seed_others(box):
    noise = {"range_noise": 0.05, "dropout": 0.1, "angle_jitter_deg": 2.0}
    a, b, c = (readings(lidar(seed, **noise), box, 100) for seed in (7, 7, 8))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_each_kind_draws_from_its_own_stream(box):
    """Turning dropouts on leaves the range noise's draws as they were."""
    noisy = readings(lidar(5, range_noise=0.05), box, 200)
    both = readings(lidar(5, range_noise=0.05, dropout=0.3), box, 200)
    kept = both != 12.0
    assert kept.mean() < 0.8 and np.array_equal(both[kept], noisy[kept])


def test_a_noisy_sensor_needs_a_stream():
    with pytest.raises(ValueError, match="draws from its own random stream"):
        Lidar(LidarConfig(dropout=0.1))


@pytest.mark.parametrize(
    ("sensor", "option", "needle"),
    [
        ("lidar", "sensor.dropout=1.5", "sensor.dropout: input should be less than or equal to 1"),
        ("lidar", "sensor.fov_deg=40", "no beam falls in the left group; change beams, fov_deg"),
        ("lidar", "sensor.resolution=20", "resolution (20.0) must be below max_range"),
        ("sonar-16", "sensor.range_noise=-0.1", "sensor.range_noise: input should be greater than or equal to 0"),
        ("sonar-16", "sensor.angle_jitter_deg=100", "sensor.angle_jitter_deg: input should be less than or equal"),
    ],
)
def test_bad_sensor_options_are_one_line_naming_the_option(tmp_path, sensor, option, needle):
    r = invoke("run", "--sensor", sensor, "-o", option, "--episodes", "1", "--out", str(tmp_path / "o"))
    one_line(r, 2, needle)


@pytest.mark.parametrize("noise", [{"range_noise": 0.05, "dropout": 0.2}, {"angle_jitter_deg": 3.0, "dropout": 0.1}])
def test_the_batched_form_in_an_arena_reads_what_each_robot_reads_alone(noise):
    """Through the arena's compiled ring (or its batched casts, with jitter): each robot's
    noise is its own member's, the same numbers as the scalar sensor of the same seed."""
    worlds = [Arena.from_config(ArenaConfig(scenario="dense")) for _ in range(3)]
    batched_world = Arena.batched(worlds)
    config = LidarConfig(beams=30, resolution=0.05, **noise)
    form = Lidar.batched([Lidar(config, np.random.default_rng(k)) for k in range(3)])
    alone = [Lidar(config, np.random.default_rng(k)) for k in range(3)]
    rng = np.random.default_rng(9)
    ids = np.arange(3)
    x0, y0, x1, y1 = worlds[0].bounds
    for _ in range(50):
        poses = Poses(rng.uniform(x0, x1, 3), rng.uniform(y0, y1, 3), rng.uniform(-math.pi, math.pi, 3))
        got = form.sense(ids, batched_world, poses)
        for k, (world, sensor) in enumerate(zip(worlds, alone, strict=True)):
            world._pose = Pose(poses.x[k], poses.y[k], poses.heading[k])
            want = sensor.sense(world)
            assert got.ranges[k].tolist() == list(want.ranges)
            assert (got.left[k], got.front[k], got.right[k]) == (want.left, want.front, want.right)
    assert (form._ring is not None) == ("angle_jitter_deg" not in noise and numba() is not None)
