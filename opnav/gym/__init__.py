"""A Gymnasium environment over an opnav world: `opnav/Arena-v0`, and one id per shipped scenario.

The environment composes a run exactly as `opnav run` does (defaults <- a config dict or
TOML file <- `-o` style overrides, validated by `opnav.core.config.resolve`) and builds it
with the runner's per-slot seed streams. A step is one step of the runner's episode
stepper (`opnav.core.episode.Stepper`) with the action from outside: of the paper's Fig. 2
it uses the world, the sensing model, the state editor (and its memory of the last step,
as in a run) and the evaluator; the learning core and the selectors are the agent's business.

- actions: `Discrete(world.n_actions)`, the world's turns (the arena's a1..a5) or a
  differential drive's commands; with `world.continuous = true` (a differential drive,
  `world.drive = "diff"`) a float32 `Box` of (v m/s, omega rad/s) within the drive's limits
  instead, each step the world's `command(v, omega)` (examples/continuous.toml);
- observations, `observation="percept"` (default): a float32 `Box` of the sensor's raw
  ranges (16 for `sonar-16`, within [min_range, max_range] m), the target distance (within
  [0, the arena's diagonal] m) and the sine and cosine of the target bearing;
  `observation="state"`: `Discrete(n_states)`, the state editor's index (Table I);
- reward: the evaluator's V for each transition (eq. 2-6 for `paper`);
- `terminated` when the goal is reached, `truncated` after `world.max_steps` steps (the
  registered specs' `max_episode_steps` is its default, `BUDGET`, so `gymnasium.make`'s
  `TimeLimit` truncates in the same step);
- `render_mode="rgb_array"`: `render()` is a frame of the arena, robot, beams, goal and
  trail (`opnav.gym.render`); `"human"` shows the frames in a pygame window;
- `reset(seed=s)` rebuilds the components from root seed s (the run's `seed` until then),
  so every slot's random stream restarts as in a run with that seed;
- each `reset()` begins a training round of the world, as in a run (`World.begin_round`:
  a `generated` world with `redraw = "round"` draws a fresh layout, start and goal);
  `reset(options={"deployment": True})` puts back the world's held-out layout instead
  (`World.begin_deployment`), the one a run deploys on.

Importing this module registers `opnav/Arena-v0` (any configuration) and one id per shipped
scenario, `opnav/Paper-v0`, `opnav/Dense-v0`, `opnav/Open-v0`, `opnav/TransferA-v0`,
`opnav/TransferB-v0`, `opnav/UTrap-v0`, as Gymnasium environment packages do, so one line
makes an env::

    env = gymnasium.make("opnav.gym:opnav/Paper-v0", config="oc-nav")

Gymnasium is an optional extra, imported by this module only (never by `import opnav`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # the optional extra: say which one
    raise ImportError("opnav.gym needs gymnasium: pip install gymnasium (or the opnav[gym] extra)") from exc

from opnav.core import config as cfg
from opnav.core.config import Resolved
from opnav.core.entries import Registry
from opnav.core.episode import Stepper
from opnav.core.interfaces import ROUND_BUDGET, Commanded, World
from opnav.core.lifecycle import Components
from opnav.core.registry import get_registry
from opnav.core.runner import build
from opnav.core.types import Pose, StepResult
from opnav.gym import render
from opnav.maps.scenario import shipped_scenarios

__all__ = ["BUDGET", "ENV_ID", "OpnavEnv", "register", "resolve_config", "scenario_id"]

ENV_ID = "opnav/Arena-v0"

#: the registered specs' `max_episode_steps`: `world.max_steps`'s default, the shipped worlds'
#: round budget (none of their files sets another), so `TimeLimit` and the env truncate together.
BUDGET = ROUND_BUDGET

Observation = Literal["percept", "state"]


def scenario_id(scenario: str) -> str:
    """The id of a shipped scenario's env: `transfer-a` -> `opnav/TransferA-v0`."""
    return f"opnav/{''.join(part.capitalize() for part in scenario.split('-'))}-v0"


def register() -> str:
    """Register `ENV_ID` and every shipped scenario's id with gymnasium, once (done on import);
    returns `ENV_ID`."""
    if ENV_ID not in gymnasium.registry:
        entry = {
            "entry_point": "opnav.gym:OpnavEnv",
            "vector_entry_point": "opnav.gym.vector:OpnavVectorEnv",
            "max_episode_steps": BUDGET,
        }
        gymnasium.register(id=ENV_ID, **entry)
        for name in shipped_scenarios():
            gymnasium.register(id=scenario_id(name), **entry, kwargs={"scenario": name})
    return ENV_ID


def check_observation(observation: str) -> None:
    if observation not in ("percept", "state"):
        raise ValueError(f"observation must be 'percept' or 'state' (got {observation!r})")


def check_action(space: spaces.Space, action: Any, where: str) -> None:
    """Refuse an action `space` does not contain, as Gymnasium's spaces judge it (`contains`:
    `2.9`, `-0.5`, `'2'`, a (2, 2) array for 4 robots), and booleans, which it lets pass as
    integers (found: each was taken, `int(2.9)` as 2, `True` as 1)."""
    try:
        items = np.asarray(action, dtype=object).ravel().tolist()
    except ValueError:  # ragged: no member of any space here
        items = []
    if any(isinstance(a, (bool, np.bool_)) for a in items) or not space.contains(action):
        shown = (
            f"an array of shape {action.shape}: {action.tolist()}" if isinstance(action, np.ndarray) else repr(action)
        )
        n, many = (space.n, None) if isinstance(space, spaces.Discrete) else (int(space.nvec.flat[0]), space.shape[0])
        what = "an integer" if many is None else f"{many} integers, one per robot"
        raise ValueError(f"{where}: actions must lie in [0, {n}), {what} (got {shown})")


def deployment_of(options: Mapping[str, Any] | None) -> bool:
    """`reset(options={"deployment": True})`'s flag: True or False only (found: `"no"` meant True)."""
    value = (options or {}).get("deployment", False)
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"reset(options={{'deployment': ...}}) takes True or False (got {value!r})")
    return bool(value)


def scenario_overrides(scenario: str | None, overrides: Sequence[str]) -> list[str]:
    """`overrides` after `world.scenario=scenario` (the per-scenario ids set it)."""
    return ([f"world.scenario={scenario}"] if scenario else []) + list(overrides)


def resolve_config(
    config: Mapping[str, Any] | str | Path | None = None,
    overrides: Sequence[str] = (),
    registry: Registry | None = None,
) -> Resolved:
    """A run config as `opnav run` composes it: a dict or TOML path, then `KEY=VALUE` overrides."""
    data = cfg.load_config(config) if isinstance(config, (str, Path)) else dict(config or {})
    return cfg.resolve(cfg.compose(data, None, tuple(overrides)), registry or get_registry())


def continuous(world: World) -> bool:
    """Whether the world takes (v, omega) commands in the env (`Commanded.continuous`)."""
    return isinstance(world, Commanded) and world.continuous


def action_space(world: World, commands: bool = True) -> spaces.Space:
    """`Discrete(n_actions)`, or the `Box` of (v, omega) of a continuous world (unless not `commands`)."""
    if not (commands and continuous(world)):
        return spaces.Discrete(world.n_actions)
    assert isinstance(world, Commanded), "continuous() is a Commanded world's"
    speed, turn = world.command_limits()
    return spaces.Box(np.array([0.0, -turn], np.float32), np.array([speed, turn], np.float32), dtype=np.float32)


def check_command(space: spaces.Box, action: Any, where: str) -> tuple[float, float]:
    """A (v, omega) command the `Box` contains, as two floats; else a one-line ValueError."""
    command = np.asarray(action, dtype=object).ravel()
    numbers = [a for a in command.tolist() if isinstance(a, (int, float, np.number)) and not isinstance(a, bool)]
    if len(numbers) != 2 or len(command) != 2 or not space.contains(np.asarray(numbers, np.float32)):
        low, high = space.low.tolist(), space.high.tolist()
        raise ValueError(
            f"{where}: actions are (v, omega) with v in [{low[0]:g}, {high[0]:g}] m/s and omega in "
            f"[{low[1]:g}, {high[1]:g}] rad/s (got {action!r})"
        )
    return float(numbers[0]), float(numbers[1])


def env_spaces(
    components: Components, observation: Observation, commands: bool = True
) -> tuple[spaces.Space, spaces.Space]:
    """The action space and the observation space of one robot of `components`; `commands`
    False keeps a continuous world's discrete actions (the vector env's)."""
    world, sensor = components.world, components.sensor
    actions = action_space(world, commands)
    if observation == "state":
        return actions, spaces.Discrete(components.state_editor.n_states)
    world.reset()
    beams = len(sensor.sense(world).ranges)
    x0, y0, x1, y1 = world.bounds
    low = [sensor.min_range] * beams + [0.0, -1.0, -1.0]
    high = [sensor.max_range] * beams + [math.hypot(x1 - x0, y1 - y0), 1.0, 1.0]
    box = spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)
    return actions, box


def build_seed(resolved: Resolved, registry: Registry, seed: int) -> Components:
    """The components of `resolved` built from root seed `seed`."""
    return build(Resolved(resolved.run.model_copy(update={"seed": seed}), resolved.components), registry)


def begin_episode(world: World, index: int, resolved: Resolved, *, deployment: bool = False) -> None:
    """Tell the world an episode begins, as the runner does: episode `index` is training round
    `index` of `procedure.episodes` (a generated world draws its layout; a curriculum counts
    the rounds), or the deployment (the world's held-out layout)."""
    if deployment:
        world.begin_deployment()
    else:
        world.begin_round(index, resolved.run.procedure.episodes)


class OpnavEnv(gymnasium.Env):
    """One composed opnav world as a Gymnasium environment (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": list(render.RENDER_MODES), "render_fps": render.RENDER_FPS}

    def __init__(
        self,
        config: Mapping[str, Any] | str | Path | None = None,
        overrides: Sequence[str] = (),
        observation: Observation = "percept",
        registry: Registry | None = None,
        scenario: str | None = None,
        render_mode: str | None = None,
    ) -> None:
        """`scenario` (the per-scenario ids set it) sets `world.scenario` before `overrides`;
        `render_mode` `"rgb_array"` or `"human"` (`opnav.gym.render`)."""
        check_observation(observation)
        render.check_render_mode(render_mode)
        self.registry = registry or get_registry()
        self.resolved = resolve_config(config, scenario_overrides(scenario, overrides), self.registry)
        self.observation = observation
        self.render_mode = render_mode
        self.window = render.Window() if render_mode == "human" else None
        self.trail: list[tuple[float, float]] = []  # the robot's positions this episode, when rendering
        self._build(self.resolved.run.seed)
        self.action_space, self.observation_space = env_spaces(self.components, observation)

    def _build(self, seed: int) -> None:
        self.components = build_seed(self.resolved, self.registry, seed)
        self._command = (0.0, 0.0)  # the continuous form's (v, omega), which `_move` applies
        self.stepper = Stepper(self.components, move=self._move if continuous(self.components.world) else None)
        self._steps = 0
        self._round = 0  # episodes begun since the components were built

    def _observe(self) -> np.ndarray | int:
        if self.observation == "state":
            return int(self.stepper.state)
        percept = self.stepper.percept
        bearing = percept.target_bearing
        return np.array(
            [*percept.ranges, percept.target_distance, math.sin(bearing), math.cos(bearing)], dtype=np.float32
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self._check_open("reset")
        deployment = deployment_of(options)
        super().reset(seed=seed)
        if seed is not None:
            self.components.world.close()
            self._build(seed)
        self._round += 1
        begin_episode(self.components.world, self._round, self.resolved, deployment=deployment)
        pose = self.stepper.begin()
        self._steps = 0
        self.trail = []
        self._moved(pose)
        return self._observe(), {"pose": (pose.x, pose.y, pose.heading)}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self._check_open("step")
        if self.stepper.percept is None:
            raise RuntimeError("opnav env: step() before reset()")
        if isinstance(self.action_space, spaces.Box):
            self._command = check_command(self.action_space, action, "opnav env")
            action = self._commanded().nearest_action(*self._command)  # what editors with memory hear
        else:
            check_action(self.action_space, action, "opnav env")
        _, result, value, _ = self.stepper.step(int(action))
        self._steps += 1
        terminated = result.reached
        truncated = not terminated and self._steps >= self.components.world.max_steps
        pose = result.pose
        self._moved(pose)
        info = {"pose": (pose.x, pose.y, pose.heading), "collided": result.collided, "is_success": result.reached}
        return self._observe(), float(value), terminated, truncated, info

    def _move(self, action: int) -> StepResult:
        """The continuous form's move: the world's `command` of the agent's (v, omega)."""
        return self._commanded().command(*self._command)

    def _commanded(self) -> Commanded:
        world = self.components.world
        assert isinstance(world, Commanded), "the Box form is made for a Commanded world only"
        return world

    def _moved(self, pose: Pose) -> None:
        """Extend the trail when rendering; show the frame in `"human"` mode (drawn each step)."""
        if self.render_mode is not None:
            self.trail.append((pose.x, pose.y))
        if self.window is not None:
            self.window.show(self._frame())

    def _frame(self) -> np.ndarray:
        world, percept = self.components.world, self.stepper.percept
        angles = getattr(self.components.sensor, "angles", ())
        return render.frame(world, world.pose, self.trail, percept.ranges, angles)

    def render(self) -> np.ndarray | None:
        """`"rgb_array"`: the frame now (`opnav.gym.render.frame`); `"human"` draws in
        `step` and `reset` and returns None, as Gymnasium's envs do; None without a mode."""
        if self.render_mode != "rgb_array":
            return None
        if self.stepper.percept is None:
            raise RuntimeError("opnav env: render() before reset()")
        return self._frame()

    def _check_open(self, call: str) -> None:
        if getattr(self, "closed", False):
            raise RuntimeError(f"opnav env: {call}() after close()")

    def close(self) -> None:
        if self.window is not None:
            self.window.close()
        self.components.world.close()
        self.closed = True


register()
