"""Stable-Baselines3 PPO's timesteps per second through opnav's vector env against the single env.

Both train the same PPO (`MlpPolicy`, one torch thread) on oc-nav's world and reward for the
same number of timesteps with the same rollout size (2048 transitions per update): the
single env as SB3's usual `DummyVecEnv` of one `OpnavEnv`, the vector env as
`opnav.gym.sb3.OpnavVecEnv` of N robots stepped together through their batched forms. The
raw env rates (random actions, no learning) are printed beside them. Run apart from the
tests (`python examples/ppo_vector_speed.py [--robots 16] [--timesteps 16384]`); the ratios
are what to compare, the machine's load moves the absolute figures.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from opnav.gym import OpnavEnv
from opnav.gym.sb3 import OpnavVecEnv

ROLLOUT = 2048


def ppo_rate(env, n_steps: int, timesteps: int) -> float:
    model = PPO("MlpPolicy", env, n_steps=n_steps, seed=0, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(timesteps)
    return timesteps / (time.perf_counter() - t0)


def env_rate(env, robots: int, steps: int) -> float:
    rng = np.random.default_rng(0)
    env.reset()
    t0 = time.perf_counter()
    for _ in range(steps // robots):
        env.step(rng.integers(0, 5, robots))
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=16)
    parser.add_argument("--timesteps", type=int, default=16_384)
    args = parser.parse_args()
    torch.set_num_threads(1)
    single = make_vec_env(lambda: OpnavEnv("oc-nav"), n_envs=1)
    vector = OpnavVecEnv(args.robots, config="oc-nav")
    raw_single, raw_vector = env_rate(single, 1, 20_000), env_rate(vector, args.robots, 20_000 * 4)
    rate_single = ppo_rate(single, ROLLOUT, args.timesteps)
    rate_vector = ppo_rate(vector, ROLLOUT // args.robots, args.timesteps)
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    print(f"env steps/s (random actions): single {raw_single:,.0f}   vector x{args.robots} {raw_vector:,.0f}")
    print(f"PPO timesteps/s:              single {rate_single:,.0f}   vector x{args.robots} {rate_vector:,.0f}")
    print(f"vector / single: env {raw_vector / raw_single:.1f}x, PPO {rate_vector / rate_single:.1f}x")


if __name__ == "__main__":
    main()
