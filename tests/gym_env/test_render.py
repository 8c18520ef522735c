"""Rendering: both env checkers with `render_mode="rgb_array"`, a frame's pixels against the
pose, `RecordVideo`, the vector env's frames against `SyncVectorEnv`'s, and `"human"`'s
one-line refusals."""

from __future__ import annotations

import math
import sys
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

from opnav.core.entries import Registry

gymnasium = pytest.importorskip("gymnasium", reason="the gym extra is not installed (pip install gymnasium)")
pytest.importorskip("PIL", reason="Pillow is not installed (the gym extra)")

from gymnasium.utils.env_checker import check_env  # noqa: E402 - after the importorskip

from opnav.gym import OpnavEnv, render  # noqa: E402
from opnav.gym.vector import OpnavVectorEnv  # noqa: E402

OPEN = ("world.scenario=open", "world.max_steps=30")


def colour_at(frame: np.ndarray, world, x: float, y: float) -> tuple[int, ...]:
    """The pixel at world point (x, y) m (y up)."""
    x0, _, _, y1 = world.bounds
    s = render.scale_of(world)
    return tuple(frame[int((y1 - y) * s), int((x - x0) * s)].tolist())


@pytest.mark.parametrize("observation", ["percept", "state"])
def test_both_checkers_pass_with_rgb_array(registry: Registry, observation: str) -> None:
    def make() -> OpnavEnv:
        return OpnavEnv(None, OPEN, observation=observation, registry=registry, render_mode="rgb_array")

    env = make()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings are failures here, but one:
        # built directly (no spec), the checker cannot remake the env in its other mode, "human",
        # which needs a display (its refusal is tested below).
        warnings.filterwarnings("ignore", message=".*alternative render modes")
        check_env(env)
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker", reason="stable-baselines3 is missing")
    # Its defaults; its optional render check (`skip_render_check=False`) resets the env after
    # closing it, which the env refuses (docs/reliability.md, row 96).
    sb3_checker.check_env(make(), warn=True)
    assert env.metadata["render_modes"] == ["rgb_array", "human"] and env.metadata["render_fps"] == 10


def test_the_frame_shows_the_robot_where_its_pose_says(registry: Registry) -> None:
    env = gymnasium.make("opnav.gym:opnav/Paper-v0", render_mode="rgb_array", registry=registry)
    env.reset(seed=0)
    for a in (2, 2, 1, 2, 2):
        _, _, _, _, info = env.step(a)
    frame = env.render()
    world = env.unwrapped.components.world
    x0, y0, x1, y1 = world.bounds
    s = render.scale_of(world)
    assert frame.dtype == np.uint8 and frame.shape == (round((y1 - y0) * s), round((x1 - x0) * s), 3)
    x, y, heading = info["pose"]
    behind = 0.5 * world.robot_radius  # the heading line runs from the centre forward
    assert colour_at(frame, world, x - behind * math.cos(heading), y - behind * math.sin(heading)) == render.ROBOT
    assert colour_at(frame, world, x + 2 * world.robot_radius, y + 2 * world.robot_radius) != render.ROBOT
    assert colour_at(frame, world, *world.goal) == render.GOAL
    assert colour_at(frame, world, *np.mean(world.obstacles[0], axis=0)) in (render.OBSTACLE, render.BEAM)
    assert colour_at(frame, world, world.start.x, world.start.y) in (render.START, render.TRAIL)


def test_record_video_records_every_frame(registry: Registry, tmp_path: Path, monkeypatch) -> None:
    """With moviepy, RecordVideo writes an mp4; without it (no encoder here), the clip it
    would encode is caught by a stand-in for moviepy's ImageSequenceClip: the frames."""
    from gymnasium.wrappers import RecordVideo

    clips: list[list[np.ndarray]] = []
    try:
        import moviepy  # noqa: F401

        encoder = True
    except ImportError:
        encoder = False

        class Clip:
            def __init__(self, frames, fps):
                clips.append(list(frames))
                self.fps = fps

            def write_videofile(self, path, logger=None):
                Path(path).write_bytes(b"frames")

        io = types.ModuleType("moviepy.video.io.ImageSequenceClip")
        io.ImageSequenceClip = Clip
        for name in ("moviepy", "moviepy.video", "moviepy.video.io"):
            monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
        monkeypatch.setitem(sys.modules, "moviepy.video.io.ImageSequenceClip", io)
    env = gymnasium.make("opnav.gym:opnav/Open-v0", render_mode="rgb_array", overrides=["world.max_steps=12"])
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=1)
    truncated = terminated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(1)
    env.close()
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4"] and videos[0].stat().st_size > 0
    if not encoder:
        (frames,) = clips
        assert len(frames) == 13  # the reset's frame and one a step
        assert all(f.shape == (400, 400, 3) and f.dtype == np.uint8 for f in frames)
        assert not np.array_equal(frames[0], frames[-1])  # the robot moved


def test_the_vector_envs_frames_are_sync_vector_envs(registry: Registry) -> None:
    n = 3
    vector = OpnavVectorEnv(n, "oc-nav", OPEN, registry=registry, render_mode="rgb_array")
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: OpnavEnv("oc-nav", OPEN, registry=registry, render_mode="rgb_array") for _ in range(n)]
    )
    assert vector.metadata["render_modes"] == sync.metadata["render_modes"] and vector.render_mode == "rgb_array"
    vector.reset(seed=4)
    sync.reset(seed=4)
    rng = np.random.default_rng(4)
    for t in range(70):  # across the robots' episode ends (30 steps each at most)
        actions = rng.integers(0, 5, n)
        vector.step(actions)
        sync.step(actions)
        if t % 10 == 9:
            got, want = vector.render(), sync.render()
            assert isinstance(got, tuple) and len(got) == n
            assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    tiled = render.tile(vector.render())
    assert tiled.shape == (800, 800, 3)


def test_no_mode_renders_nothing_and_a_bad_mode_is_one_line(registry: Registry) -> None:
    env = OpnavEnv(None, OPEN, registry=registry)
    env.reset(seed=0)
    assert env.render() is None and env.trail == []  # nothing is kept for frames never drawn
    with pytest.raises(ValueError, match=r"^render_mode must be 'rgb_array', 'human' or None \(got 'rgb'\)$"):
        OpnavEnv(None, OPEN, registry=registry, render_mode="rgb")
    with pytest.raises(ValueError, match="render_mode must be"):
        OpnavVectorEnv(2, None, OPEN, registry=registry, render_mode="ansi")
    with pytest.raises(RuntimeError, match=r"render\(\) before reset\(\)"):
        OpnavEnv(None, OPEN, registry=registry, render_mode="rgb_array").render()


def test_human_mode_without_pygame_or_a_display_is_one_line(registry: Registry, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(gymnasium.error.DependencyNotInstalled) as info:
        gymnasium.make("opnav.gym:opnav/Open-v0", render_mode="human", registry=registry)
    assert "\n" not in str(info.value) and "pip install 'opnav[human]'" in str(info.value)
    monkeypatch.setitem(sys.modules, "pygame", types.ModuleType("pygame"))
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    message = r"^render_mode='human' needs a display \(DISPLAY is not set\): use render_mode='rgb_array'"
    with pytest.raises(RuntimeError, match=message):
        OpnavEnv(None, OPEN, registry=registry, render_mode="human")
    with pytest.raises(RuntimeError, match=message):
        OpnavVectorEnv(2, None, OPEN, registry=registry, render_mode="human")


def test_human_mode_draws_every_step_in_one_window(registry: Registry, monkeypatch) -> None:
    """With a display (here pygame's, stood in for: it is not installed), `"human"` shows
    a frame at each reset and step, the vector env's tiled, and `render()` returns None."""
    shown: list[tuple[int, int]] = []

    class Screen:
        def blit(self, surface, at):
            shown.append(surface.shape[:2])

    fake = types.SimpleNamespace(
        init=lambda: None,
        event=types.SimpleNamespace(pump=lambda: None),
        surfarray=types.SimpleNamespace(make_surface=lambda a: a),
        time=types.SimpleNamespace(Clock=lambda: types.SimpleNamespace(tick=lambda fps: None)),
        display=types.SimpleNamespace(
            set_caption=lambda c: None, set_mode=lambda size: Screen(), flip=lambda: None, quit=lambda: None
        ),
    )
    monkeypatch.setitem(sys.modules, "pygame", fake)
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = OpnavEnv(None, OPEN, registry=registry, render_mode="human")
    env.reset(seed=0)
    env.step(2)
    assert env.render() is None and shown == [(400, 400)] * 2  # pygame's surfaces are (width, height)
    env.close()
    vector = OpnavVectorEnv(3, None, OPEN, registry=registry, render_mode="human")
    vector.reset(seed=0)
    vector.step([2, 2, 2])
    assert vector.render() is None and shown[2:] == [(800, 800)] * 2  # three frames tiled 2 x 2
    vector.close()
