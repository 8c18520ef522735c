"""Frames of an opnav world for the Gymnasium envs' `render_mode`: `"rgb_array"` and `"human"`.

A frame is a `(height, width, 3)` uint8 array of the arena seen from above, `PX_PER_M`
pixels a metre (fewer for a world larger than `MAX_SIDE` pixels), y up: the walls, the
obstacles, the goal disc, the start, the robot's trail since its episode began, the sensor's
beams at their current readings, and the robot disc with a line along its heading.

It is drawn with Pillow's `ImageDraw` (in opnav's `gym` extra, and already in its `maps`
and `report` extras; pymunk's debug draw draws only through pygame or pyglet, each a larger
dependency that wants a window): a frame of the paper's 14 x 10 m arena (560 x 400 pixels)
takes about 5 ms. `"human"` shows each frame in a pygame window (the `human` extra) and needs a
display; without pygame or a display the env refuses `render_mode="human"` in one line.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from opnav.core.interfaces import World
from opnav.core.types import Pose

#: `metadata["render_fps"]`: one step of the paper's 0.1 s sample time per frame.
RENDER_FPS = 10
RENDER_MODES = ("rgb_array", "human")
PX_PER_M = 40
MAX_SIDE = 640

BACKGROUND = (255, 255, 255)
WALL = (40, 40, 40)
OBSTACLE = (150, 150, 150)
GOAL = (60, 170, 60)
START = (0, 0, 0)
TRAIL = (70, 110, 220)
BEAM = (245, 170, 70)
ROBOT = (30, 80, 200)
HEADING = (0, 0, 0)


def check_render_mode(render_mode: str | None) -> None:
    """Refuse a mode the envs do not draw, and `"human"` where it cannot open a window."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be 'rgb_array', 'human' or None (got {render_mode!r})")
    if render_mode == "human":
        Window.require()


def scale_of(world: World) -> float:
    """Pixels a metre: `PX_PER_M`, or fewer so the longest side fits `MAX_SIDE`."""
    x0, y0, x1, y1 = world.bounds
    return min(PX_PER_M, MAX_SIDE / max(x1 - x0, y1 - y0))


def frame(
    world: World,
    pose: Pose,
    trail: Sequence[tuple[float, float]] = (),
    ranges: Sequence[float] = (),
    angles: Sequence[float] = (),
) -> np.ndarray:
    """The world with the robot at `pose`: `trail` its past positions, `ranges` the sensor's
    readings (metres from the robot's rim) along `angles` (radians from the heading)."""
    from PIL import Image, ImageDraw

    x0, y0, x1, y1 = world.bounds
    s = scale_of(world)
    size = (max(1, round((x1 - x0) * s)), max(1, round((y1 - y0) * s)))

    def px(x: float, y: float) -> tuple[float, float]:
        return ((x - x0) * s, (y1 - y) * s)

    def disc(draw: Any, x: float, y: float, r: float, fill: tuple[int, int, int]) -> None:
        cx, cy = px(x, y)
        draw.ellipse((cx - r * s, cy - r * s, cx + r * s, cy + r * s), fill=fill)

    image = Image.new("RGB", size, BACKGROUND)
    draw = ImageDraw.Draw(image)
    for poly in world.obstacles:
        draw.polygon([px(*p) for p in poly], fill=OBSTACLE)
    disc(draw, *world.goal, world.goal_radius, GOAL)
    sx, sy = px(world.start.x, world.start.y)
    draw.rectangle((sx - 3, sy - 3, sx + 3, sy + 3), fill=START)
    if len(trail) > 1:
        draw.line([px(*p) for p in trail], fill=TRAIL, width=2)
    r = world.robot_radius
    for d, a in zip(ranges, angles, strict=False):
        h = pose.heading + a
        reach = r + d
        draw.line([px(pose.x, pose.y), px(pose.x + reach * math.cos(h), pose.y + reach * math.sin(h))], fill=BEAM)
    disc(draw, pose.x, pose.y, r, ROBOT)
    tip = px(pose.x + r * math.cos(pose.heading), pose.y + r * math.sin(pose.heading))
    draw.line([px(pose.x, pose.y), tip], fill=HEADING, width=2)
    draw.rectangle((0, 0, size[0] - 1, size[1] - 1), outline=WALL, width=2)
    return np.asarray(image, dtype=np.uint8).copy()


def tile(frames: Sequence[np.ndarray]) -> np.ndarray:
    """The frames side by side in a near-square grid (the vector env's human window), each
    padded to the largest; blank cells white."""
    n = len(frames)
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    h = max(f.shape[0] for f in frames)
    w = max(f.shape[1] for f in frames)
    out = np.full((rows * h, cols * w, 3), 255, dtype=np.uint8)
    for i, f in enumerate(frames):
        r, c = divmod(i, cols)
        out[r * h : r * h + f.shape[0], c * w : c * w + f.shape[1]] = f
    return out


class Window:
    """A pygame window showing frames at `RENDER_FPS` (`render_mode="human"`)."""

    def __init__(self) -> None:
        self.require()
        self.screen: Any = None
        self.clock: Any = None

    @staticmethod
    def require() -> None:
        """Raise one line when pygame is missing or there is no display to open a window on."""
        try:
            import pygame  # noqa: F401
        except ImportError:
            from gymnasium.error import DependencyNotInstalled

            raise DependencyNotInstalled(
                "render_mode='human' needs pygame: pip install 'opnav[human]' (or use render_mode='rgb_array')"
            ) from None
        headless = sys.platform.startswith("linux") and not any(
            os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")
        )
        if headless:
            raise RuntimeError(
                "render_mode='human' needs a display (DISPLAY is not set): use render_mode='rgb_array' "
                "(RecordVideo records it)"
            )

    def show(self, image: np.ndarray) -> None:
        import pygame

        if self.screen is None:
            pygame.init()
            pygame.display.set_caption("opnav")
            self.screen = pygame.display.set_mode((image.shape[1], image.shape[0]))
            self.clock = pygame.time.Clock()
        pygame.event.pump()
        self.screen.blit(pygame.surfarray.make_surface(image.swapaxes(0, 1)), (0, 0))
        pygame.display.flip()
        self.clock.tick(RENDER_FPS)

    def close(self) -> None:
        if self.screen is not None:
            import pygame

            pygame.display.quit()
            self.screen = None
