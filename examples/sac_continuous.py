"""SB3's SAC on the continuous robot among moving obstacles, deployed on world files beside `dwa`.

    python examples/sac_continuous.py train --seed 0 --steps 100000 --out runs/sac
    python examples/cylinder_worlds.py /tmp/fields --count 30 --density 0.03 --seed 5
    python examples/sac_continuous.py eval runs/sac/sac-s0.zip --world-file '/tmp/fields/*.toml' --out sac-s0.json

`train`: SAC (Stable-Baselines3's defaults but for a 1 thread CPU device and a buffer of
every step) on the world of
examples/continuous-neural.toml with `world.continuous = true`: each step's action a (v,
omega) within the drive's limits, the robot's 360 lidar ranges, its target's distance and
the sine and cosine of its bearing as the observation (`opnav.gym`), the `progress` signal
as the reward, `--robots` robots through `opnav.gym.sb3.OpnavVecEnv` (robot i of seed s
draws its layouts and movers from root seed 100 s + i). The model and its training facts
(`.json`: steps, wall seconds) are written beside each other.

`eval`: the saved model's deterministic action on every task of the world files, each with
the configuration's movers drawn from `--seed`'s stream as `opnav eval --seed` draws them
(so `opnav eval --learner dwa --config examples/moving.toml --world-file ... --seed 0` meets
the same movers), every episode ended as a deployed opnav policy's (`opnav.experiments.policies`);
the report is `opnav eval`'s JSON. Needs the gym extra.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import opnav
from opnav.core import records
from opnav.core.registry import get_registry
from opnav.experiments import evaluate as ev

ROOT = Path(__file__).resolve().parent
CONFIG = ROOT / "continuous-neural.toml"
CONTINUOUS = ("world.continuous=true",)


def train(seed: int, steps: int, robots: int, out: Path) -> Path:
    import torch
    from stable_baselines3 import SAC

    from opnav.gym.sb3 import OpnavVecEnv

    torch.set_num_threads(1)
    env = OpnavVecEnv(robots, config=opnav.load_config(CONFIG), overrides=[*CONTINUOUS, f"seed={seed}"])
    env.seed(100 * seed)
    # The buffer holds every step, as SB3's default of 1e6 would at these budgets, without its 3 GB.
    model = SAC("MlpPolicy", env, buffer_size=steps, seed=seed, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    path = out / f"sac-s{seed}.zip"
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    model.save(partial)
    partial.replace(path)
    facts = {"seed": seed, "robots": robots, "steps": int(model.num_timesteps), "train_wall_s": round(wall, 3)}
    records.write_json(path.with_suffix(".json"), facts)
    env.close()
    return path


def evaluate(model_path: Path, world_files: list[str], seed: int, max_steps: int) -> dict:
    import torch
    from stable_baselines3 import SAC

    from opnav.experiments.policies import policy_suite

    torch.set_num_threads(1)
    data = ev.evaluation_config(
        config_file=str(CONFIG), overrides=(*CONTINUOUS, f"world.max_steps={max_steps}"), seed=seed
    )
    plans = ev.plan_suite(world_files, data, get_registry())
    return policy_suite(SAC.load(model_path, device="cpu"), plans, "sac")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--steps", type=int, default=100_000)
    t.add_argument("--robots", type=int, default=4)
    t.add_argument("--out", type=Path, default=Path("runs") / "sac")
    e = sub.add_parser("eval")
    e.add_argument("model", type=Path)
    e.add_argument("--world-file", action="append", required=True)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--max-steps", type=int, default=3000)
    e.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if args.command == "train":
        print(train(args.seed, args.steps, args.robots, args.out))
        return
    report = evaluate(args.model, args.world_file, args.seed, args.max_steps)
    records.write_json(args.out, report)
    o = report["overall"]
    print(json.dumps({k: o[k] for k in ("evaluated", "successes", "spl", "collisions", "stuck", "timeout")}))


if __name__ == "__main__":
    main()
