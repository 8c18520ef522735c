"""The Gymnasium environment: both env checkers, spaces, seeding, episode ends, configs
like `opnav run`'s, maps, and Stable-Baselines3 DQN training, saving and reloading."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from opnav.core.entries import Registry
from opnav.core.interfaces import ActionSelector
from opnav.core.runner import run_episode

gymnasium = pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install gymnasium)")

from gymnasium.utils.env_checker import check_env  # noqa: E402 - after the importorskip

from opnav.gym import ENV_ID, OpnavEnv, build_seed, register  # noqa: E402
from opnav.maps.grid import OccupancyGrid  # noqa: E402
from opnav.maps.ros import write_ros_map  # noqa: E402

OPEN = ("world.scenario=open", "world.max_steps=200")


@pytest.fixture
def make(registry: Registry):
    def env(*overrides: str, observation: str = "percept", config=None) -> OpnavEnv:
        return OpnavEnv(config, (*OPEN, *overrides), observation=observation, registry=registry)

    return env


@pytest.mark.parametrize("observation", ["percept", "state"])
def test_passes_the_gymnasium_checker(make, observation: str) -> None:
    env = make(observation=observation)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("observation", ["percept", "state"])
def test_passes_the_stable_baselines3_checker(make, observation: str) -> None:
    sb3_checker = pytest.importorskip(
        "stable_baselines3.common.env_checker", reason="stable-baselines3 is not installed"
    )
    sb3_checker.check_env(make(observation=observation), warn=True)


def test_spaces_and_honest_bounds(make) -> None:
    env = make()
    assert env.action_space.n == 5
    assert env.observation_space.shape == (19,)
    low, high = env.observation_space.low, env.observation_space.high
    assert low[:16].tolist() == [pytest.approx(0.1)] * 16 and high[:16].tolist() == [5.0] * 16
    assert high[16] == pytest.approx(np.hypot(10, 10))
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(150):
        obs, *_ = env.step(int(rng.integers(5)))
        assert env.observation_space.contains(obs)
    assert make(observation="state").observation_space.n == 3125


def test_reset_seed_is_deterministic(make) -> None:
    env = make("sensor.name=sonar-16")

    def rollout(seed: int) -> list:
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in [0, 1, 2, 3, 4] * 6:
            obs, reward, *_ = env.step(a)
            out += [obs, reward]
        return out

    first, again = rollout(7), rollout(7)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert env.resolved.run.seed == 0 and env.components is not None


def test_terminated_at_the_goal_with_the_evaluator_reward(make) -> None:
    env = make("world.goal=[3.0, 2.0]", "evaluator.name=progress")
    env.reset(seed=0)
    rewards, terminated, steps = [], False, 0
    while not terminated:
        _, reward, terminated, truncated, info = env.step(2)  # straight ahead, towards the goal
        rewards.append(reward)
        steps += 1
        assert not truncated and steps < 20
    assert info["is_success"] and not info["collided"]
    # progress: V = k (d(t) - d(t+1)) per step, plus the goal reward on arrival.
    assert rewards[0] == pytest.approx(0.1) and rewards[-1] == pytest.approx(1.1)


def test_truncated_after_max_steps(make) -> None:
    env = make("world.max_steps=5")
    env.reset()
    ends = [env.step(0)[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]


class Replay(ActionSelector):
    """Selects the given actions in turn, whatever the values."""

    def __init__(self, actions: list[int]) -> None:
        self.actions = iter(actions)

    def probabilities(self, values: np.ndarray) -> np.ndarray:
        return np.full(values.shape, 1 / values.shape[-1])

    def select(self, values: np.ndarray) -> int:
        return next(self.actions)


@pytest.mark.parametrize("editor", ["table1-blocked", "table1-prev-action"])
def test_an_editor_with_memory_gives_the_runners_states(registry: Registry, editor: str) -> None:
    actions = np.random.default_rng(5).choice(5, 80, p=[0.1, 0.1, 0.6, 0.1, 0.1]).tolist()  # mostly straight on
    env = OpnavEnv(None, [f"state_editor.name={editor}", "world.max_steps=80"], observation="state", registry=registry)
    states = [env.reset(seed=4)[0]]
    for a in actions:
        obs, _, terminated, truncated, _ = env.step(a)
        states.append(obs)
        if terminated or truncated:
            break
    comp = build_seed(env.resolved, registry, 4)
    comp.world.begin_round(1, env.resolved.run.procedure.episodes)
    met: list[int] = []
    values = comp.learner.values
    comp.learner.values = lambda state, percept: met.append(state) or values(state, percept)
    run_episode(comp, 1, learn=False, selector=Replay(actions))
    assert met == states[:-1]
    memory = {s % comp.state_editor.memory_levels for s in met}
    assert len(memory) > 1  # the memory of the last step changed the states (a blocked move, the actions)


def test_same_config_as_opnav_run(make, registry: Registry, tmp_path: Path) -> None:
    conf = tmp_path / "run.toml"
    conf.write_text(
        'seed = 3\n[world]\nname = "arena"\nscenario = "open"\nmax_steps = 9\n[evaluator]\nname = "progress"\nk = 2.0\n'
    )
    from_file = OpnavEnv(str(conf), registry=registry)
    from_dict = OpnavEnv(
        {"seed": 3, "world": {"name": "arena", "scenario": "open", "max_steps": 9}},
        ["evaluator.name=progress", "evaluator.k=2.0"],
        registry=registry,
    )
    for env in (from_file, from_dict):
        assert env.resolved.run.seed == 3 and env.components.world.max_steps == 9
        assert env.resolved.components["evaluator"][1].k == 2.0


def test_registered_lazily_under_its_id(registry: Registry) -> None:
    assert register() == register() == ENV_ID
    env = gymnasium.make(ENV_ID, overrides=list(OPEN), registry=registry)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (19,)
    env.close()


def test_import_opnav_and_help_do_not_import_gymnasium() -> None:
    code = (
        "import sys, opnav\n"
        "from opnav.cli import cli\n"
        "try:\n    cli(['--help'])\nexcept SystemExit:\n    pass\n"
        "print('gymnasium' in sys.modules, 'stable_baselines3' in sys.modules)\n"
    )
    env = {**os.environ, "OPNAV_LOAD_PLUGINS": ""}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False False"


def test_a_ros_map_world(registry: Registry, tmp_path: Path) -> None:
    occupied = np.zeros((30, 40), dtype=bool)
    occupied[10:20, 15:25] = True
    write_ros_map(tmp_path / "m.yaml", OccupancyGrid(occupied, 0.2, (-4.0, -3.0)), start=(-3.0, -2.0), goal=(3.0, 2.0))
    env = OpnavEnv(overrides=[f"world.scenario='{tmp_path / 'm.yaml'}'"], registry=registry)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
    assert env.observation_space.high[16] == pytest.approx(10.0)


@pytest.mark.slow
def test_sb3_dqn_trains_saves_and_reloads(make, tmp_path: Path) -> None:
    sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed")
    import torch

    torch.set_num_threads(1)
    env = make()
    model = sb3.DQN("MlpPolicy", env, seed=0, buffer_size=5_000, learning_starts=200, device="cpu", verbose=0)
    model.learn(total_timesteps=2_000)
    assert model.num_timesteps == 2_000
    model.save(tmp_path / "dqn")
    loaded = sb3.DQN.load(tmp_path / "dqn", device="cpu")
    rng = np.random.default_rng(0)
    observations = np.stack([env.observation_space.sample() for _ in range(64)])
    observations[:, :16] = rng.uniform(0.1, 5.0, size=(64, 16))
    actions, _ = model.predict(observations, deterministic=True)
    again, _ = loaded.predict(observations, deterministic=True)
    assert np.array_equal(actions, again)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(int(loaded.predict(obs, deterministic=True)[0]))


def test_the_env_takes_a_named_configuration_and_its_goal_blind_control(registry):
    env = OpnavEnv(config="oc-nav", overrides=["control=goal-blind", *OPEN], registry=registry)
    assert env.resolved.run.control == "goal-blind" and env.resolved.components["evaluator"][1].k == 0
    env.reset(seed=0)
    rewards = {env.step(2)[1] for _ in range(5)}
    assert rewards <= {0.0, -1.0}  # nothing rewards approaching the target


def test_importing_the_module_registers_every_shipped_scenario(registry: Registry) -> None:
    from opnav.gym import scenario_id
    from opnav.maps.scenario import shipped_scenarios

    assert scenario_id("transfer-a") == "opnav/TransferA-v0" and scenario_id("u-trap") == "opnav/UTrap-v0"
    for name in shipped_scenarios():
        assert scenario_id(name) in gymnasium.registry
    env = gymnasium.make("opnav.gym:opnav/Dense-v0", overrides=["world.max_steps=5"], registry=registry)
    assert env.unwrapped.resolved.components["world"][1].scenario == "dense"
    env.close()


def test_one_line_make_in_a_fresh_process() -> None:
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('opnav.gym:opnav/Paper-v0', config='oc-nav')\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(env.unwrapped.resolved.components['evaluator'][0].spec.name, obs.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "progress (19,)"


def test_the_specs_hold_the_worlds_budget_and_time_limit_truncates_with_the_env(registry: Registry) -> None:
    from opnav.gym import BUDGET, scenario_id
    from opnav.maps.scenario import shipped_scenarios

    assert {gymnasium.spec(scenario_id(name)).max_episode_steps for name in [*shipped_scenarios()]} == {BUDGET}
    env = gymnasium.make("opnav.gym:opnav/Open-v0", config="oc-nav", registry=registry)
    assert isinstance(env, gymnasium.wrappers.TimeLimit)
    assert env._max_episode_steps == env.unwrapped.components.world.max_steps == BUDGET == 1000
    env.reset(seed=0)
    ends = [env.step(0)[2:4] for _ in range(BUDGET)]  # the hardest turn: circling near the start
    assert ends == [(False, False)] * (BUDGET - 1) + [(False, True)]
    assert env.unwrapped._steps == BUDGET  # the env's own truncation, in the step TimeLimit's came
