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


def test_the_vector_env_takes_each_robots_v_and_omega_as_the_single_env_does():
    """Robot i of the vector env is the single env of root seed i, command for command."""
    from opnav.gym.vector import OpnavVectorEnv

    env = OpnavVectorEnv(2, config=str(CONTINUOUS))
    assert env.single_action_space == OpnavEnv(str(CONTINUOUS)).action_space and env.action_space.shape == (2, 2)
    singles = [OpnavEnv(str(CONTINUOUS)) for _ in range(2)]
    obs, _ = env.reset(seed=0)
    assert np.array_equal(obs, np.stack([e.reset(seed=i)[0] for i, e in enumerate(singles)]))
    rng = np.random.default_rng(0)
    for _ in range(30):
        actions = env.action_space.sample() if rng.random() < 0.5 else np.array([[0.5, 0.0], [0.5, 1.0]], np.float32)
        got = env.step(actions)
        want = [e.step(a) for e, a in zip(singles, actions, strict=True)]
        assert np.array_equal(got[0], np.stack([w[0] for w in want]))
        assert got[1].tolist() == [w[1] for w in want]
    with pytest.raises(ValueError, match=r"opnav vector env: actions are 2 rows of \(v, omega\)"):
        env.step(np.array([6, 6]))
    with pytest.raises(ValueError, match=r"opnav vector env: actions are \(v, omega\) with v in \[0, 0.5\]"):
        env.step(np.array([[0.9, 0.0], [0.1, 0.0]]))
    env.close()


def test_the_vector_env_keeps_discrete_commands_without_continuous():
    from opnav.gym.vector import OpnavVectorEnv

    env = OpnavVectorEnv(2, config=str(CONTINUOUS), overrides=["world.continuous=false"])
    assert env.single_action_space == gymnasium.spaces.Discrete(8)
    env.reset(seed=0)
    env.step(np.array([6, 6]))  # (0.5 m/s, 0): one period at the first window's 0.1 m/s
    assert [w.drive.v for w in (c.world for c in env.comps)] == pytest.approx([0.1, 0.1])
    env.close()


def test_sb3_sac_trains_on_the_continuous_robot():
    """SAC, which needs a Box, learns through the vector env's SB3 adapter (a smoke run)."""
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import SAC

    from opnav.gym.sb3 import OpnavVecEnv

    torch.set_num_threads(1)
    env = OpnavVecEnv(2, config=str(CONTINUOUS))
    model = SAC("MlpPolicy", env, learning_starts=50, batch_size=32, buffer_size=1000, seed=0, device="cpu")
    model.learn(total_timesteps=200)
    assert model.num_timesteps == 200
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (2, 2) and env.action_space.contains(action[0])
    env.close()
