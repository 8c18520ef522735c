"""Facts about the evaluation signal's cases (eq. 2-6) in the reconstructed worlds.

For each reading of d_rob_obs (`evaluator.d_obs`: `min` of the three sonar groups, or the
`front` group) it measures how often case 1 (d_obs >= d_max, eq. 4) occurs, at random free
poses and along the training steps of the paper's configuration, and which share of the
obstacle term of eq. 6 (beta3 sign(dd_obs) dd_obs^2) comes from steps where d_obs jumps by
more than two step lengths: the nearest reading changing sonar group, not the robot moving.

    python examples/evaluation_signal_facts.py --poses 20000 --seed-count 3
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import opnav
from opnav.core.registry import get_registry
from opnav.core.runner import build, run_episode
from opnav.core.types import Pose
from opnav.geometry.polygons import distance_to_polygon


def d_obs(p, reading: str) -> float:
    return p.front if reading == "front" else p.obstacle_distance


def random_poses(world_name: str, n: int, registry) -> dict[str, float]:
    """Share of `n` random free poses (uniform position and heading) in case 1, per reading."""
    comp = build(opnav.resolve("paper", **{"world.scenario": world_name}), registry)
    world, sensor = comp.world, comp.sensor
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = world.bounds
    r = world.robot_radius
    counts = {"min": 0, "front": 0}
    taken = 0
    while taken < n:
        x, y = rng.uniform(x0 + r, x1 - r), rng.uniform(y0 + r, y1 - r)
        if any(distance_to_polygon((x, y), poly) < r for poly in world.obstacles):
            continue
        world.reset()
        world._pose = Pose(x, y, rng.uniform(-math.pi, math.pi))  # a probe of the sensor, not a move
        p = sensor.sense(world)
        taken += 1
        for reading in counts:
            counts[reading] += d_obs(p, reading) >= 5.0
    return {k: v / n for k, v in counts.items()}


def training_steps(seeds: int, registry) -> dict[str, dict[str, float]]:
    """Over the training steps of the paper's configuration: case-1 share and the share of the
    eq. 6 obstacle term's magnitude from jumps (|dd_obs| > 0.2 m after a 0.1 m move)."""
    out = {}
    for reading in ("min", "front"):
        steps = case1 = 0
        total = jumps = 0.0
        for seed in range(seeds):
            comp = build(opnav.resolve("paper", seed=seed), registry)
            evaluate = comp.evaluator.evaluate

            def watch(before, after, result, _evaluate=evaluate, reading=reading):
                nonlocal steps, case1, total, jumps
                if not result.collided:
                    steps += 1
                    a, b = d_obs(before, reading), d_obs(after, reading)
                    case1 += b >= 5.0
                    if 0.1 < b < 5.0:
                        term = 0.72 * (b - a) ** 2
                        total += term
                        jumps += term if abs(b - a) > 0.2 else 0.0
                return _evaluate(before, after, result)

            comp.evaluator.evaluate = watch
            for i in range(1, 21):
                run_episode(comp, i, learn=True)
            comp.world.close()
        out[reading] = {"steps": steps, "case1": case1 / steps, "jump_share": jumps / total if total else math.nan}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=20_000)
    parser.add_argument("--seed-count", type=int, default=3, help="seeds 0..N-1")
    args = parser.parse_args()
    registry = get_registry()
    for world in ("paper", "open"):
        shares = random_poses(world, args.poses, registry)
        print(
            f"{world}: case 1 at {args.poses} random free poses: "
            + ", ".join(f"{k} {v:.2%}" for k, v in shares.items())
        )
    for reading, facts in training_steps(args.seed_count, registry).items():
        print(
            f"d_obs = {reading}: {facts['steps']} free training steps ({args.seed_count} seeds x 20 rounds), case 1 in "
            f"{facts['case1']:.2%}; jumps (|dd_obs| > 0.2 m) carry {facts['jump_share']:.0%} of the eq. 6 obstacle term"
        )


if __name__ == "__main__":
    main()
