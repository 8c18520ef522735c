"""A Gymnasium-trained policy on `opnav eval`'s tasks: `policy_suite`, the report `opnav eval`
writes for an opnav run, for anything with Stable-Baselines3's `predict(obs, deterministic)`
(needs the gym extra).

Each task is one episode of `opnav.gym.OpnavEnv` on the task's world (its start and goal),
reset into the deployment (`options={"deployment": True}`), the policy's deterministic
action each step, ended as an opnav policy's deployed episode is: the goal, the stuck watch
(`procedure.stuck_window`, `stuck_radius`), the step budget. A task the robot does not fit
is `Unsolvable`, as in `opnav eval`. The metrics are `opnav eval`'s (`episode_metrics` with
the world's clock: time and BARN score beside SPL; the optimum of the static map where
obstacles move).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any, Protocol

from opnav.core.errors import WorldError
from opnav.core.metrics import episode_metrics
from opnav.core.runner import clock_of, confined, optimal_length, optimum_note
from opnav.core.types import EpisodeStats
from opnav.experiments import evaluate as ev


class Policy(Protocol):
    def predict(self, observation: Any, deterministic: bool = ...) -> tuple[Any, Any]: ...


def policy_suite(policy: Policy, plans: Sequence[ev.MapPlan], learner: str) -> dict[str, Any]:
    """`policy` on every task of `plans` (`opnav.experiments.evaluate.plan_suite`), in the
    report form of `evaluate_suite` (`maps`: world_file, episodes, unsolvable, aggregate;
    `overall`), `learner` naming it."""
    maps = []
    for plan in plans:
        episodes, unsolvable = [], []
        for task in plan.tasks:
            try:
                episodes.append(policy_episode(policy, plan, task))
            except ev.Unsolvable as exc:
                unsolvable.append({"task": task.index, "bucket": task.bucket, "reason": str(exc)})
        maps.append(
            {
                "world_file": plan.world_file,
                "episodes": episodes,
                "unsolvable": unsolvable,
                "aggregate": ev.aggregate(episodes, unsolvable),
            }
        )
    every = [e for m in maps for e in m["episodes"]]
    return {
        "learner": learner,
        "maps": maps,
        "overall": ev.aggregate(every, [u for m in maps for u in m["unsolvable"]]),
        "complete": True,
    }


def policy_episode(policy: Policy, plan: ev.MapPlan, task: ev.Task) -> dict[str, Any]:
    """One deployed episode of `policy` on one task (the module doc)."""
    from opnav.gym import OpnavEnv

    world = dict(plan.data["world"])
    if task.start is not None:
        world.update(start=list(task.start), goal=list(task.goal))
    try:
        env = OpnavEnv(config={**plan.data, "world": world})
    except WorldError as exc:
        if task.bucket is None:
            raise
        raise ev.Unsolvable(str(exc)) from None
    w, procedure = env.components.world, env.resolved.run.procedure
    try:
        optimal = optimal_length(w)
    except WorldError as exc:
        env.close()
        raise ev.Unsolvable(str(exc)) from None
    t0 = time.perf_counter()
    obs, info = env.reset(options={"deployment": True})
    trajectory = [info["pose"]]
    steps = collisions = 0
    path = ret = 0.0
    reached = stuck = False
    window = procedure.stuck_window
    for steps in range(1, w.max_steps + 1):
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, _, info = env.step(action)
        (x0, y0, _), (x1, y1, _) = trajectory[-1], info["pose"]
        path += math.hypot(x1 - x0, y1 - y0)
        collisions += info["collided"]
        ret += reward
        trajectory.append(info["pose"])
        if terminated:
            reached = True
            break
        if window and steps >= window and steps % 10 == 0 and confined(trajectory, window, procedure.stuck_radius):
            stuck = True
            break
    note = optimum_note(w)
    env.close()
    stats = EpisodeStats(task.index, "eval", steps, collisions, reached, path, ret, time.perf_counter() - t0)
    stats.extras["stuck"] = stuck
    ratio = path / task.scen_optimal if reached and task.scen_optimal else None
    return {
        "task": task.index,
        "bucket": task.bucket,
        **episode_metrics(stats, w.max_steps, optimal, clock_of(w)),
        **note,
        "scen_length_ratio": ratio,
    }
