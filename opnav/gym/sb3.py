"""Stable-Baselines3's `VecEnv` over opnav's vector env: `opnav.gym.sb3.OpnavVecEnv`.

SB3 steps its own vector API (`step_async` / `step_wait`, one `dones` array, a list of
info dicts, the robot reset in the step that ends it with its last observation in
`infos[i]["terminal_observation"]`, `TimeLimit.truncated` for a budget's end), so its
algorithms cannot take a `gymnasium.vector.VectorEnv`. This adapter is that API over
`OpnavVectorEnv` in `same-step` autoreset: the robots still step together through their
batched forms.

    from stable_baselines3 import PPO
    from opnav.gym.sb3 import OpnavVecEnv

    PPO("MlpPolicy", OpnavVecEnv(16, config="oc-nav")).learn(50_000)

It answers as SB3's `DummyVecEnv` over `OpnavEnv`s seeded the same way does (the tests
hold it to that): each robot's info is its `OpnavEnv` step info (`pose`, `collided`,
`is_success`) with `TimeLimit.truncated`, `reset_infos` its reset info (`pose`);
`get_attr`, `set_attr` and `env_method` reach robot i as `Robot` (the single env's spaces,
`render_mode`, `metadata`, configuration and components, `render()`); `get_images()` every
robot's frame under `render_mode="rgb_array"`.

`seed(s)` (SB3's) makes the next `reset()` rebuild robot i from root seed s + i, as
`OpnavVectorEnv.reset(seed=s)` does. stable-baselines3 is an optional extra, imported by
this module only.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as exc:  # the optional extra: say which one
    raise ImportError("opnav.gym.sb3 needs stable-baselines3: pip install 'opnav[gym]'") from exc

from opnav.core.lifecycle import Components
from opnav.gym import OpnavEnv
from opnav.gym.vector import OpnavVectorEnv, plain

#: the step info keys of `OpnavEnv`.
STEP_INFO = ("pose", "collided", "is_success")


class Robot:
    """Robot i of a vector env, as `DummyVecEnv`'s `get_attr` and `env_method` reach one
    `OpnavEnv`: its single spaces, `render_mode`, `metadata`, `resolved`, `registry`,
    `observation`, `components` and `render()`."""

    def __init__(self, venv: OpnavVectorEnv, index: int) -> None:
        self.venv, self.index = venv, index
        self.observation_space, self.action_space = venv.single_observation_space, venv.single_action_space
        self.render_mode, self.metadata = venv.render_mode, dict(OpnavEnv.metadata)
        self.resolved, self.registry, self.observation = venv.resolved, venv.registry, venv.observation

    @property
    def components(self) -> Components:
        return self.venv.comps[self.index]

    def render(self) -> np.ndarray | None:
        return self.venv.frame(self.index) if self.render_mode == "rgb_array" else None

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)


def robot_info(infos: dict[str, Any], i: int) -> dict[str, Any]:
    """Robot i's `OpnavEnv` info out of the vector env's batched `infos`."""
    return {k: plain(infos[k][i]) for k in STEP_INFO if k in infos and infos[f"_{k}"][i]}


class OpnavVecEnv(VecEnv):
    """`num_envs` robots of one configuration, for SB3 (arguments as `OpnavVectorEnv`'s)."""

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        self.venv = OpnavVectorEnv(num_envs, autoreset="same-step", **kwargs)
        self.robots = [Robot(self.venv, i) for i in range(num_envs)]
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self.metadata = dict(OpnavEnv.metadata)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        root = self._seeds[0]
        obs, infos = self.venv.reset(seed=root)
        self._reset_seeds()
        self.reset_infos = [robot_info(infos, i) for i in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        out = []
        for i, done in enumerate(dones.tolist()):
            info = robot_info(infos["final_info"], i) if done else robot_info(infos, i)
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if done:  # as DummyVecEnv: the last observation kept, the reset's info stored
                info["terminal_observation"] = infos["final_obs"][i]
                self.reset_infos[i] = robot_info(infos, i)
            out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Every robot's frame, as `DummyVecEnv` gives its envs' `render()`."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"The render mode is {self.render_mode}, but this method assumes it is `rgb_array` to obtain images.",
                stacklevel=2,
            )
            return [None for _ in self.robots]
        return list(self.venv.render() or ())

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """Each robot's attribute (`Robot`), as `DummyVecEnv` reads each env's."""
        return [self.robots[i].get_wrapper_attr(attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for i in self._get_indices(indices):
            setattr(self.robots[i], attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        """Each robot's method (`Robot`) called, as `DummyVecEnv` calls each env's."""
        return [
            self.robots[i].get_wrapper_attr(method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> Sequence[bool]:
        return [False for _ in self._get_indices(indices)]
