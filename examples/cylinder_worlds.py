"""Cylinder fields like the BARN benchmark's, written as polygon world files for `opnav eval`.

    python examples/cylinder_worlds.py OUT_DIR --count 20 --density 0.03 --seed 0

Each file is one layout of the `generated` world's `random` generator drawn with
`shapes = ["cylinder"]`: discs 0.15 to 0.3 m across (one or two of BARN's 0.15 m cells) on an
8 x 8 m field covering `density` of it, start and goal at least 5 m apart and joined by a route
the oracle finds for the 0.25 m robot. The files are written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from opnav.core import records
from opnav.maps.generate import LayoutOptions, random_world

RADIUS = 0.25


def world_text(name: str, scenario) -> str:
    """The polygon world file of a drawn `Scenario` (metres)."""
    w, h = scenario.size
    lines = [
        f'name = "{name}"',
        'description = "a cylinder field (examples/cylinder_worlds.py)"',
        f"size = [{w!r}, {h!r}]",
        f"start = [{scenario.start[0]!r}, {scenario.start[1]!r}]",
        f"start_heading_deg = {float(np.degrees(scenario.start_heading))!r}",
        f"goal = [{scenario.goal[0]!r}, {scenario.goal[1]!r}]",
    ]
    for poly in scenario.obstacles:
        points = ", ".join(f"[{x!r}, {y!r}]" for x, y in poly)
        lines += ["", "[[obstacles]]", f"points = [{points}]"]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--density", type=float, default=0.03)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    options = LayoutOptions(
        size=(8.0, 8.0), min_start_goal=5.0, density=args.density, sizes=(0.15, 0.3), shapes=("cylinder",)
    )
    rng = np.random.default_rng(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    for i in range(args.count):
        name = f"cylinders-{args.density:g}-{i:02d}"
        records.write_atomic(args.out / f"{name}.toml", world_text(name, random_world(options, rng, RADIUS)))


if __name__ == "__main__":
    main()
