"""The vector env: the same numbers and infos as Gymnasium's SyncVectorEnv over OpnavEnv (in
lockstep and one by one, in both autoreset modes), Gymnasium's space and observation checks,
`gymnasium.make_vec` and its step budget, the SB3 adapter against SB3's DummyVecEnv, and
Stable-Baselines3 PPO trained through it."""

from __future__ import annotations

import warnings
from itertools import pairwise

import numpy as np
import pytest

from opnav.core.entries import Registry

gymnasium = pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install gymnasium)")

from gymnasium.utils.env_checker import data_equivalence  # noqa: E402 - after the importorskip
from gymnasium.utils.passive_env_checker import check_obs, check_space  # noqa: E402

from opnav.gym import OpnavEnv  # noqa: E402
from opnav.gym.vector import OpnavVectorEnv  # noqa: E402
from opnav.testing import fakes  # noqa: E402
from opnav.testing.rig import registry_with  # noqa: E402

OPEN = ("world.scenario=open", "world.max_steps=40")  # short rounds: every robot ends several


def pair(
    registry: Registry,
    n: int,
    *overrides: str,
    observation: str = "percept",
    config="oc-nav",
    autoreset: str = "next-step",
):
    """The vector env and Gymnasium's SyncVectorEnv over the same robots."""
    ov = (*OPEN, *overrides)
    vector = OpnavVectorEnv(n, config, ov, observation=observation, registry=registry, autoreset=autoreset)
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: OpnavEnv(config, ov, observation=observation, registry=registry) for _ in range(n)],
        autoreset_mode=vector.metadata["autoreset_mode"],
    )
    return vector, sync


def assert_same_run(vector, sync, seed: int, steps: int) -> int:
    """Step both with the same random actions, the infos included (keys, masks, dtypes);
    returns how many episodes ended."""
    got, want = vector.reset(seed=seed), sync.reset(seed=seed)
    assert data_equivalence(got, want, exact=True) and got[1]["pose"].dtype == object
    rng = np.random.default_rng(seed)
    ended = 0
    for _ in range(steps):
        actions = rng.integers(0, 5, vector.num_envs)
        got, want = vector.step(actions), sync.step(actions)
        for a, b in zip(got, want, strict=True):
            assert data_equivalence(a, b, exact=True)
        assert {k: v.dtype for k, v in got[4].items() if k.startswith("_") or k in ("collided", "is_success")} == {
            k: v.dtype for k, v in want[4].items() if k.startswith("_") or k in ("collided", "is_success")
        }
        check_obs(got[0], vector.observation_space, "step")
        ended += int((got[2] | got[3]).sum())
    return ended


@pytest.mark.parametrize("observation", ["percept", "state"])
@pytest.mark.parametrize("autoreset", ["next-step", "same-step"])
def test_lockstep_equals_sync_vector_env(registry: Registry, observation: str, autoreset: str) -> None:
    vector, sync = pair(registry, 4, observation=observation, autoreset=autoreset)
    assert vector.lockstep
    assert assert_same_run(vector, sync, seed=3, steps=150) >= 8  # autoreset crossed many times


def test_one_by_one_when_a_component_has_no_batched_form() -> None:
    registry = registry_with(fakes)
    vector, sync = pair(registry, 3, "evaluator=fake-progress")
    assert not vector.lockstep
    assert assert_same_run(vector, sync, seed=1, steps=100) >= 3


@pytest.mark.parametrize("editor", ["table1-blocked", "table1-prev-action"])
def test_an_editor_with_memory_runs_one_by_one_with_the_envs_states(registry: Registry, editor: str) -> None:
    vector, sync = pair(registry, 3, f"state_editor.name={editor}", observation="state")
    assert not vector.lockstep
    assert assert_same_run(vector, sync, seed=1, steps=100) >= 3


def test_gymnasium_space_checks_and_seeding(registry: Registry) -> None:
    vector, _ = pair(registry, 5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_space(vector.single_observation_space, "observation", lambda s: None)
        check_space(vector.observation_space, "observation", lambda s: None)
    assert vector.observation_space.shape == (5, 19) and vector.action_space.shape == (5,)
    first, _ = vector.reset(seed=7)
    check_obs(first, vector.observation_space, "reset")
    steps = [vector.step(vector.action_space.sample())[0] for _ in range(3)]
    again, _ = vector.reset(seed=7)
    assert data_equivalence(first, again)
    assert all(a is not b for a, b in pairwise(steps))  # returned arrays are not reused
    vector.action_space.seed(0)
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 5\)"):
        vector.step(np.full(5, 5))


def test_same_step_autoreset_gives_the_final_observation(registry: Registry) -> None:
    vector = OpnavVectorEnv(
        2, "oc-nav", ("world.scenario=open", "world.max_steps=3"), registry=registry, autoreset="same-step"
    )
    start, _ = vector.reset(seed=0)
    for _ in range(2):
        obs, _, term, trunc, infos = vector.step([2, 2])
        assert not (term | trunc).any() and "final_obs" not in infos
    obs, _, term, trunc, infos = vector.step([2, 2])
    assert trunc.all() and infos["_final_obs"].all()
    assert data_equivalence(obs, start)  # already reset, in the same step
    assert not np.array_equal(infos["final_obs"][0], start[0])


def test_make_vec_builds_it_from_the_registered_ids() -> None:
    envs = gymnasium.make_vec("opnav.gym:opnav/Open-v0", num_envs=3, config="oc-nav")
    assert isinstance(envs, OpnavVectorEnv) and envs.lockstep and envs.num_envs == 3
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 19)
    assert envs.budget == envs.comps[0].world.max_steps == gymnasium.spec("opnav/Open-v0").max_episode_steps
    envs.close()


def test_a_time_limits_budget_truncates_the_robots_as_time_limit_does(registry: Registry) -> None:
    """`max_episode_steps` (make_vec passes the spec's) is TimeLimit's budget over the world's."""
    vector = OpnavVectorEnv(2, "oc-nav", OPEN, registry=registry, max_episode_steps=7)
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.wrappers.TimeLimit(OpnavEnv("oc-nav", OPEN, registry=registry), 7) for _ in range(2)]
    )
    assert vector.budget == 7
    assert assert_same_run(vector, sync, seed=0, steps=30) >= 6
    with pytest.raises(ValueError, match="max_episode_steps must be an integer >= 1 or None"):
        OpnavVectorEnv(2, registry=registry, max_episode_steps=0)


def test_the_sb3_adapter_answers_as_dummy_vec_env(registry: Registry) -> None:
    """Steps, dones, infos (`pose`, `collided`, `is_success`, `TimeLimit.truncated`,
    `terminal_observation`), `reset_infos`, `get_attr`, `set_attr`, `env_method` and
    `get_images`, as SB3's DummyVecEnv over OpnavEnvs seeded the same way gives them."""
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from opnav.gym.sb3 import OpnavVecEnv

    ov, n = (*OPEN[:1], "world.max_steps=25"), 3
    ours = OpnavVecEnv(n, config="oc-nav", overrides=ov, registry=registry, render_mode="rgb_array")
    dummy = DummyVecEnv([lambda: OpnavEnv("oc-nav", ov, registry=registry, render_mode="rgb_array") for _ in range(n)])
    ours.seed(5)
    dummy.seed(5)
    assert data_equivalence(ours.reset(), dummy.reset())
    assert data_equivalence(ours.reset_infos, dummy.reset_infos, exact=True)
    rng, ended = np.random.default_rng(5), 0
    for _ in range(80):
        actions = rng.integers(0, 5, n)
        got, want = ours.step(actions), dummy.step(actions)
        assert all(data_equivalence(a, b, exact=True) for a, b in zip(got, want, strict=True))
        assert data_equivalence(ours.reset_infos, dummy.reset_infos, exact=True)
        ended += int(got[2].sum())
    assert ended >= 6
    for name in ("observation_space", "action_space", "render_mode", "metadata"):
        assert ours.get_attr(name) == dummy.get_attr(name)
    assert ours.get_attr("observation_space", [1]) == [dummy.observation_space]  # one robot's space, not (N, 19)
    assert [r.run for r in ours.get_attr("resolved")] == [r.run for r in dummy.get_attr("resolved")]
    ours.set_attr("note", 1, [0])
    assert ours.get_attr("note", 0) == [1]
    with pytest.raises(AttributeError):
        ours.get_attr("note", 1)
    for frames in ((ours.get_images(), dummy.get_images()), (ours.env_method("render"), dummy.env_method("render"))):
        assert all(np.array_equal(a, b) for a, b in zip(*frames, strict=True))
    assert np.array_equal(ours.render(), dummy.render())  # SB3's tiling of get_images


def test_bad_arguments_are_named(registry: Registry) -> None:
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        OpnavVectorEnv(0, registry=registry)
    with pytest.raises(ValueError, match="autoreset must be one of next-step, same-step"):
        OpnavVectorEnv(2, registry=registry, autoreset="never")


@pytest.mark.slow
def test_sb3_ppo_through_the_vector_env_beats_a_random_policy(registry: Registry) -> None:
    """PPO trained briefly on the open arena (goal 3.5 m ahead) reaches the goal more often
    than uniformly random actions, both judged over the same 16 robots' episodes."""
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed")
    import torch
    from stable_baselines3 import PPO

    from opnav.gym.sb3 import OpnavVecEnv

    torch.set_num_threads(1)
    overrides = ("world.scenario=open", "world.max_steps=150", "world.goal=[5.0,8.5]", "world.start=[5.0,5.0]")
    train = OpnavVecEnv(16, config="oc-nav", overrides=overrides, registry=registry)
    train.seed(0)
    model = PPO("MlpPolicy", train, n_steps=128, batch_size=256, seed=0, device="cpu", verbose=0)
    model.learn(12_288)

    def successes(policy) -> int:
        env = OpnavVecEnv(16, config="oc-nav", overrides=overrides, registry=registry)
        env.seed(1000)
        obs, done, reached = env.reset(), np.zeros(16, bool), np.zeros(16, bool)
        while not done.all():
            obs, _, dones, infos = env.step(policy(obs))
            for i in np.flatnonzero(dones & ~done):
                reached[i] = infos[i]["is_success"]
            done |= dones
        return int(reached.sum())

    rng = np.random.default_rng(0)
    learned = successes(lambda obs: model.predict(obs, deterministic=True)[0])
    random = successes(lambda obs: rng.integers(0, 5, len(obs)))
    assert learned >= 12 and learned > random + 6, (learned, random)


def test_a_generated_world_steps_in_lockstep_with_a_fresh_layout_per_episode(registry: Registry) -> None:
    """Its layouts differ per robot and per episode (`redraw = "round"`): each reset begins a
    round of the robot's world, as `OpnavEnv.reset` does, and the batched form steps each
    robot on its own layout."""
    world = ("world=generated", "world.size=[9.0,7.0]", "world.min_start_goal=4.0", "world.redraw=round")
    vector, sync = pair(registry, 2, *world, "world.max_steps=30")
    assert vector.lockstep
    assert assert_same_run(vector, sync, seed=2, steps=70) >= 4
    robot = vector.comps[0].world
    layouts = [robot.obstacles]
    for _ in range(95):  # three more episodes of robot 0 at most 30 steps each
        vector.step([2, 2])
        if vector.steps[0] == 0:  # this step reset robot 0 (next-step autoreset)
            layouts.append(robot.obstacles)
    assert len(layouts) >= 3 and len(set(layouts)) == len(layouts)
