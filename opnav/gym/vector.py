"""A Gymnasium vector env over many robots of one configuration: `opnav.gym.vector.OpnavVectorEnv`.

Robot i is the world of `opnav.gym.OpnavEnv` built from root seed `seed + i`, exactly as
`gymnasium.vector.SyncVectorEnv` over `OpnavEnv`s seeded that way would run it (the tests
hold it to that, observation for observation). What differs is the cost: when the world,
the sensor and the evaluator have batched forms (`opnav.core.batched`; the arena, sonar-16
and the paper's and progress evaluators do), one call steps every robot, through the lockstep
runner's `opnav.core.episode.BatchedStepper`; otherwise (a `generated` world, whose layouts
differ per robot and per episode, or a state editor with memory) the robots step one by one,
each through its own `Stepper` as `OpnavEnv` steps it, each reset beginning a round of its
world as `OpnavEnv.reset` does.

    envs = gymnasium.make_vec("opnav.gym:opnav/Paper-v0", num_envs=16, config="oc-nav")

`gymnasium.make_vec` builds this class (`vectorization_mode="vector_entry_point"`, the
default for opnav's ids). Autoreset follows Gymnasium's modes: `next-step` (the default: the
step after an episode ends resets that robot, with reward 0) or `same-step` (the robot is
reset in the step that ends it; its last observation is `infos["final_obs"]`), which the
Stable-Baselines3 adapter `opnav.gym.sb3` uses. `infos` are the very dicts `SyncVectorEnv`
gathers from the robots' `OpnavEnv` infos (`robot_infos`): `pose` of every robot, at `reset`
too, and `collided` and `is_success` of the robots that stepped, each with its `_key` mask;
in `same-step` mode an ended robot's step info is under `final_info`.

A continuous world (`world.continuous = true`, examples/continuous.toml) takes the single
env's `Box` of (v, omega) for each robot, `actions` of shape (num_envs, 2), its robots one by
one (a batched step takes action indices, not commands); `world.continuous = false` keeps
its discrete commands.

`max_episode_steps` (what `gymnasium.make_vec` passes from the spec) is the budget
`TimeLimit` gives the single env: a robot is truncated after `min(world.max_steps,
max_episode_steps)` steps. `render_mode="rgb_array"`: `render()` is every robot's frame
(`opnav.gym.render.frame`), a tuple as `SyncVectorEnv`'s; `"human"`: one window of the
frames tiled, drawn each step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from opnav.core.batchable import batched_form
from opnav.core.batched import (
    Moves,
    Percepts,
    Poses,
)
from opnav.core.entries import Registry
from opnav.core.episode import BatchedStepper, Lane, Stepper
from opnav.core.kinds import KINDS
from opnav.core.lifecycle import Components
from opnav.core.registry import get_registry
from opnav.core.types import Pose, StepResult
from opnav.gym import (
    Observation,
    begin_episode,
    build_seed,
    check_action,
    check_command,
    check_observation,
    continuous,
    deployment_of,
    env_spaces,
    render,
    resolve_config,
    scenario_overrides,
)

MODES = {"next-step": AutoresetMode.NEXT_STEP, "same-step": AutoresetMode.SAME_STEP}


def batched_stepper(comps: Sequence[Components], observation: Observation) -> BatchedStepper | None:
    """The robots' stepper through the batched forms of their world, sensor and evaluator
    (and state editor, for states), or None when one has none."""
    slots = ("world", "sensor", "evaluator") + (("state_editor",) if observation == "state" else ())
    forms = [batched_form([getattr(c, slot) for c in comps]) for slot in slots]
    if not all(isinstance(f, KINDS[slot].batched_class()) for f, slot in zip(forms, slots, strict=True)):
        return None
    return BatchedStepper(*forms)


class _OneByOne:
    """`BatchedStepper`'s calls made robot by robot, each through its own `Stepper` (the
    calls of `OpnavEnv`); for continuous worlds (`commanded`) each step's actions are the
    robots' (v, omega) commands, rows of an (n, 2) array, each the world's `command` as
    `OpnavEnv`'s Box form gives it."""

    def __init__(self, comps: Sequence[Components], commanded: bool = False) -> None:
        self.commands = [(0.0, 0.0)] * len(comps)
        self.steppers = [Stepper(c, move=self._mover(i, c.world) if commanded else None) for i, c in enumerate(comps)]

    def _mover(self, i: int, world: Any) -> Callable[[int], StepResult]:
        return lambda action: world.command(*self.commands[i])

    def begin(self, ids: np.ndarray) -> Lane:
        return self._lane(ids, [self.steppers[i].begin() for i in ids.tolist()])

    def step(self, lane: Lane, actions: np.ndarray) -> tuple[np.ndarray, Moves, np.ndarray, None]:
        results, values = [], []
        for i, a in zip(lane.ids.tolist(), actions.tolist(), strict=True):
            if isinstance(a, list):  # a command: what editors with memory hear is its nearest action
                self.commands[i] = (a[0], a[1])
                a = self.steppers[i].world.nearest_action(a[0], a[1])
            _, result, value, _ = self.steppers[i].step(a)
            results.append(result)
            values.append(float(value))
        moved = self._lane(lane.ids, [r.pose for r in results])
        lane.poses, lane.percept, lane.state = moved.poses, moved.percept, moved.state
        flags = np.array([(r.collided, r.reached) for r in results], dtype=bool).reshape(-1, 2)
        p = lane.poses
        moves = Moves(p.x, p.y, p.heading, flags[:, 0], flags[:, 1], np.array([r.moved for r in results], dtype=float))
        return actions, moves, np.array(values, dtype=float), None

    def _lane(self, ids: np.ndarray, poses: list[Pose]) -> Lane:
        steppers = [self.steppers[i] for i in ids.tolist()]
        xyh = np.array(poses, dtype=float).reshape(-1, 3)
        percepts = Percepts.of([s.percept for s in steppers])
        return Lane(ids, Poses(xyh[:, 0], xyh[:, 1], xyh[:, 2]), percepts, np.array([s.state for s in steppers]))


def plain(value: Any) -> Any:
    """A numpy scalar as the Python value the single env gives (`np.int64` -> `int`, `np.bool_` -> `bool`)."""
    return value.item() if isinstance(value, np.generic) else value


def robot_infos(
    poses: Poses,
    posed: np.ndarray | None = None,
    stepped: np.ndarray | None = None,
    collided: np.ndarray | None = None,
    success: np.ndarray | None = None,
) -> dict[str, Any]:
    """The infos `SyncVectorEnv` gathers (`VectorEnv._add_info`) from the robots' `OpnavEnv`
    infos: `pose` (an object array of `(x, y, heading)` tuples) of the robots `posed` (all of
    them without a mask), and the bools `collided` and `is_success` of the robots that
    `stepped`; every key with its `_key` mask, and present only when some robot has it."""
    n = len(poses.x)
    posed = np.ones(n, dtype=bool) if posed is None else posed
    infos: dict[str, Any] = {}
    if posed.any():
        pose = np.full(n, None, dtype=object)
        for i in np.flatnonzero(posed).tolist():
            pose[i] = (float(poses.x[i]), float(poses.y[i]), float(poses.heading[i]))
        infos |= {"pose": pose, "_pose": posed.copy()}
    if stepped is not None and collided is not None and success is not None and stepped.any():
        for key, flags in (("collided", collided), ("is_success", success)):
            infos |= {key: np.where(stepped, flags, False), f"_{key}": stepped.copy()}
    return infos


class OpnavVectorEnv(VectorEnv):
    """`num_envs` robots of one composed configuration (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": list(render.RENDER_MODES),
        "render_fps": render.RENDER_FPS,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        config: Mapping[str, Any] | str | Path | None = None,
        overrides: Sequence[str] = (),
        observation: Observation = "percept",
        registry: Registry | None = None,
        scenario: str | None = None,
        autoreset: str = "next-step",
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
    ) -> None:
        """`num_envs` robots of `config` (as `OpnavEnv`'s); `autoreset` 'next-step' or 'same-step';
        `max_episode_steps` a `TimeLimit`'s budget (the module docstring)."""
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1 (got {num_envs!r})")
        if autoreset not in MODES:
            raise ValueError(f"autoreset must be one of {', '.join(MODES)} (got {autoreset!r})")
        if max_episode_steps is not None and (not isinstance(max_episode_steps, int) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None (got {max_episode_steps!r})")
        check_observation(observation)
        render.check_render_mode(render_mode)
        self.registry = registry or get_registry()
        self.resolved = resolve_config(config, scenario_overrides(scenario, overrides), self.registry)
        self.num_envs, self.observation = num_envs, observation
        self.metadata = {**self.metadata, "autoreset_mode": MODES[autoreset]}
        self.render_mode = render_mode
        self.window = render.Window() if render_mode == "human" else None
        self._build(self.resolved.run.seed)
        budget = self.comps[0].world.max_steps
        self.budget = budget if max_episode_steps is None else min(budget, max_episode_steps)
        self.single_action_space, self.single_observation_space = env_spaces(self.comps[0], observation)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._lane: Lane | None = None  # every robot's pose, percept and state

    def _build(self, seed: int) -> None:
        self.comps = [build_seed(self.resolved, self.registry, seed + i) for i in range(self.num_envs)]
        commanded = continuous(self.comps[0].world)
        self.lanes = (None if commanded else batched_stepper(self.comps, self.observation)) or _OneByOne(
            self.comps, commanded
        )
        self.episodes = [0] * self.num_envs  # each robot's episodes begun: its world's rounds
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        self.ended = np.zeros(self.num_envs, dtype=bool)  # next-step autoreset: reset at the next step
        self.trails: list[list[tuple[float, float]]] = [[] for _ in range(self.num_envs)]  # when rendering

    @property
    def lockstep(self) -> bool:
        """Whether the robots step together through batched forms (else one by one)."""
        return isinstance(self.lanes, BatchedStepper)

    def _observe(self) -> np.ndarray:
        if self.observation == "state":
            return self._lane.state.copy()
        p = self._lane.percept
        b = p.target_bearing.tolist()  # the single env's math.sin and math.cos, robot by robot
        sin, cos = [math.sin(v) for v in b], [math.cos(v) for v in b]
        columns = [p.ranges, p.target_distance[:, None], np.array(sin)[:, None], np.array(cos)[:, None]]
        return np.concatenate(columns, axis=1).astype(np.float32)

    def _begin(self, ids: np.ndarray, deployment: bool = False) -> Lane:
        """New episodes of robots `ids`, each beginning a round of its world, or its deployment
        (as `OpnavEnv.reset`)."""
        for i in ids.tolist():
            self.episodes[i] += 1
            begin_episode(self.comps[i].world, self.episodes[i], self.resolved, deployment=deployment)
        return self.lanes.begin(ids)

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Every robot at its start; `seed` s rebuilds robot i from root seed s + i;
        `options={"deployment": True}` puts back each world's held-out layout, as `OpnavEnv.reset`."""
        self._check_open("reset")
        deployment = deployment_of(options)
        if seed is not None:
            if not isinstance(seed, int):
                raise ValueError("reset(seed=...) takes one root seed; robot i gets seed + i")
            self._close_worlds()
            self._build(seed)
        ids = np.arange(self.num_envs)
        self._lane = self._begin(ids, deployment).take(ids)  # a copy: written in place as the robots move
        self.steps[:] = 0
        self.ended[:] = False
        self._trace(ids[:0], ids)
        self._show()
        return self._observe(), robot_infos(self._lane.poses)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        self._check_open("step")
        if self._lane is None:
            raise RuntimeError("opnav vector env: step() before reset()")
        if isinstance(self.single_action_space, spaces.Box):
            rows = np.asarray(actions, dtype=object)
            if rows.size != 2 * self.num_envs:
                raise ValueError(
                    f"opnav vector env: actions are {self.num_envs} rows of (v, omega), shape ({self.num_envs}, 2) "
                    f"(got shape {rows.shape})"
                )
            box = self.single_action_space
            actions = np.array([check_command(box, r, "opnav vector env") for r in rows.reshape(-1, 2)], dtype=float)
        else:
            check_action(self.action_space, actions, "opnav vector env")
            actions = np.asarray(actions, dtype=np.int64)
        n = self.num_envs
        rewards = np.zeros(n)
        terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        collided, success = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        restart = np.flatnonzero(self.ended)
        live = np.flatnonzero(~self.ended)
        if len(restart):
            self._put(self._begin(restart))
            self.steps[restart] = 0
        if len(live):
            lane = self._lane.take(live)
            _, moves, values, _ = self.lanes.step(lane, actions[live])
            self._put(lane)
            self.steps[live] += 1
            rewards[live] = values
            terminated[live] = moves.reached
            truncated[live] = ~moves.reached & (self.steps[live] >= self.budget)
            collided[live], success[live] = moves.collided, moves.reached
        stepped = ~self.ended
        self._trace(live, restart)
        done = terminated | truncated
        if self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP and done.any():
            infos = self._reset_ended(done, stepped, collided, success)
        else:
            infos = robot_infos(self._lane.poses, None, stepped, collided, success)
            self.ended = done
        self._show()
        obs = self._observe()
        return obs, rewards, terminated, truncated, infos

    def _reset_ended(
        self, done: np.ndarray, stepped: np.ndarray, collided: np.ndarray, success: np.ndarray
    ) -> dict[str, Any]:
        """Same-step autoreset: the robots `done` begin again now; the infos `SyncVectorEnv`
        gives then, their last observations and step infos under `final_obs` and `final_info`."""
        ended = np.flatnonzero(done)
        final = np.full(self.num_envs, None, dtype=object)
        for i, row in zip(ended.tolist(), self._observe()[ended], strict=True):
            final[i] = plain(row)  # a state as the single env gives it, an int
        final_info = robot_infos(self._lane.poses, done, done, collided, success)
        self._put(self._begin(ended))
        self.steps[ended] = 0
        self._trace(ended[:0], ended)
        infos = robot_infos(self._lane.poses, None, stepped & ~done, collided, success)
        return infos | {
            "final_obs": final,
            "_final_obs": done.copy(),
            "final_info": final_info,
            "_final_info": done.copy(),
        }

    def _trace(self, moved: np.ndarray, begun: np.ndarray) -> None:
        """When rendering: the robots `begun` start a new trail, those `moved` extend theirs."""
        if self.render_mode is None:
            return
        p = self._lane.poses
        for i in begun.tolist():
            self.trails[i] = []
        for i in (*moved.tolist(), *begun.tolist()):
            self.trails[i].append((float(p.x[i]), float(p.y[i])))

    def frame(self, i: int) -> np.ndarray:
        """Robot i's frame now (`opnav.gym.render.frame`), whatever the render mode."""
        if self._lane is None:
            raise RuntimeError("opnav vector env: render() before reset()")
        p, c = self._lane.poses, self.comps[i]
        pose = Pose(float(p.x[i]), float(p.y[i]), float(p.heading[i]))
        angles = getattr(c.sensor, "angles", ())
        return render.frame(c.world, pose, self.trails[i], self._lane.percept.ranges[i].tolist(), angles)

    def _frames(self) -> tuple[np.ndarray, ...]:
        return tuple(self.frame(i) for i in range(self.num_envs))

    def _show(self) -> None:
        if self.window is not None:
            self.window.show(render.tile(self._frames()))

    def render(self) -> tuple[np.ndarray, ...] | None:
        """`"rgb_array"`: every robot's frame, as `SyncVectorEnv.render` gives its envs';
        `"human"` draws in `step` and `reset` and returns None; None without a mode."""
        if self.render_mode != "rgb_array":
            return None
        return self._frames()

    def _put(self, lane: Lane) -> None:
        """The robots of `lane` as it says, into every robot's lane."""
        whole, ids = self._lane, lane.ids
        for name in ("x", "y", "heading"):
            getattr(whole.poses, name)[ids] = getattr(lane.poses, name)
        for name in ("left", "front", "right", "target_distance", "target_bearing", "ranges"):
            getattr(whole.percept, name)[ids] = getattr(lane.percept, name)
        whole.state[ids] = lane.state

    def poses(self) -> list[Pose]:
        """Each robot's current pose."""
        if self._lane is None:
            raise RuntimeError("opnav vector env: poses() before reset()")
        p = self._lane.poses
        return [Pose(*v) for v in zip(p.x.tolist(), p.y.tolist(), p.heading.tolist(), strict=True)]

    def _check_open(self, call: str) -> None:
        if self.closed:
            raise RuntimeError(f"opnav vector env: {call}() after close()")

    def _close_worlds(self) -> None:
        for c in getattr(self, "comps", ()):
            c.world.close()

    def close_extras(self, **kwargs: Any) -> None:
        if getattr(self, "window", None) is not None:
            self.window.close()
        self._close_worlds()
