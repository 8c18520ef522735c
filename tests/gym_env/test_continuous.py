"""The continuous robot's Gymnasium env: a Box of (v, omega), each step the world's command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from opnav.gym import OpnavEnv  # noqa: E402

CONTINUOUS = Path(__file__).resolve().parents[2] / "examples" / "continuous.toml"


def test_the_continuous_robot_has_a_box_of_v_and_omega():
    env = OpnavEnv(str(CONTINUOUS))
    space = env.action_space
    assert isinstance(space, gymnasium.spaces.Box) and space.shape == (2,)
    assert space.low.tolist() == pytest.approx([0.0, -np.pi / 2]) and space.high[0] == pytest.approx(0.5)
    env.reset(seed=1)
    x0, y0, _ = env.components.world.pose
    _, _, _, _, info = env.step(np.array([0.5, 0.0], np.float32))
    drive = env.components.world.drive
    assert (drive.v, drive.omega) == pytest.approx((0.1, 0.0))  # max_accel 1 m/s^2 over 0.1 s
    assert np.hypot(info["pose"][0] - x0, info["pose"][1] - y0) == pytest.approx(0.01)
    with pytest.raises(ValueError, match=r"opnav env: actions are \(v, omega\) with v in \[0, 0.5\] m/s"):
        env.step(np.array([0.9, 0.0], np.float32))
    with pytest.raises(ValueError, match="actions are"):
        env.step(3)
    env.close()


def test_the_same_robot_without_continuous_keeps_its_commands_discrete():
    env = OpnavEnv(str(CONTINUOUS), overrides=["world.continuous=false"])
    assert env.action_space == gymnasium.spaces.Discrete(8)
    env.close()


def test_the_vector_env_takes_the_continuous_robots_discrete_commands():
    from opnav.gym.vector import OpnavVectorEnv

    env = OpnavVectorEnv(2, config=str(CONTINUOUS))
    assert env.single_action_space == gymnasium.spaces.Discrete(8)
    env.reset(seed=0)
    env.step(np.array([6, 6]))  # (0.5 m/s, 0): one period at the first window's 0.1 m/s
    assert [w.drive.v for w in (c.world for c in env.comps)] == pytest.approx([0.1, 0.1])
    env.close()
