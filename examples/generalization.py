"""The generalization study: policies trained on generated worlds only, deployed on worlds none
of them saw (docs/generalization.md).

    python examples/generalization.py --seeds 200-204 --jobs 2

Every learned method trains over a generated distribution and nothing else, oc-nav,
neural-q and PPO over examples/generalize.toml's (a fresh random layout every round, density
rising from 0 to 0.15), actor-critic over the grid worlds of examples/generalize-ac-grids.toml:

- `oc-nav`: examples/generalize.toml; `oc-nav-goal-blind`: the same with `control =
  "goal-blind"` (the evaluator's goal terms zeroed), the control that shows whether what is
  learned is goal-directed;
- `neural-q`: examples/generalize-neural.toml (neural-q's named configuration on that world);
- `actor-critic`: examples/generalize-ac-grids.toml (one network fed by 64 robots, each round
  on fresh 32 x 32 m cells, maze and rooms layouts, rewarded for progress towards the goal),
  deployed by `greedy-unblocked`; `actor-critic-sampled`: the same runs deployed by `sample`;
  `actor-critic-escape`: the same runs deployed by the config's `sample-escape` (the policy at
  T = 0.5, and a straight run out of any loop that confines the robot);
  `actor-critic-shielded`: the same runs deployed by `sample-escape-shielded` (sample-escape
  that takes no move its sonar says is blocked while another is safe);
  `actor-critic-lookahead`: the same runs deployed by `sample-escape-lookahead` (the shield
  remembering the points it sensed over the last 20 percepts and looking three moves ahead,
  the escape turning before a wall); `actor-critic-waypoints`: the same, its target input a
  waypoint 1 m along the shortest path over what its beams have hit (`sensor.waypoints =
  "sensed"`: the policy as the local planner under dwa-routed's global one);
  `actor-critic-mirrored`: the same runs with waypoints, the plan's map made from a 360-beam
  scanner as dwa's (`sensor.plan_beams = 360`), their networks made left-right symmetric at
  deployment (`learner.mirror = true`: each output the mean over the percept and its mirror
  image); `actor-critic-symmetric`: the config trained with `learner.mirror = true`, deployed
  as actor-critic-mirrored; `actor-critic-straight`: the config trained with
  `learner.mirror = true` and `evaluator.turn_cost = 0.02` (a turn costs 0.02 a radian, so a
  straight course earns more than a zigzag along it), deployed as actor-critic-symmetric with
  the waypoint 2 m along the plan (`sensor.carrot = 2`) and the draws between escapes at T =
  0.05 (`procedure.deploy_options.temperature`); `actor-critic-route`:
  the config trained with the `route` signal (progress along the oracle's route of each
  training layout) in place of `progress`, deployed by `sample-escape`;
- `dwa`: the dynamic window approach on its own robot (examples/dwa.toml: the disc as a
  differential drive with a lidar), a hand-written controller like apf; `dwa-routed`: the
  same with `learner.route = "sensed"` (a plan over the costmap of its own sensing, which
  the local window follows: the navigation stack a user of that robot would deploy);
- `planner`: the map-aware reference (the oracle's route followed by pure pursuit), given
  the map and the pose as no other method is: in the tables, and left out of the target;
- `ppo`: Stable-Baselines3 PPO (default settings, `n_steps` = 512 on 4 robots: SB3's 2048
  steps per update) through `opnav.gym.sb3.OpnavVecEnv` on the same world and evaluator, for
  as many environment steps as oc-nav's runs trained on average (their episodes.jsonl).

Then every method runs on the suite (`SHIPPED` and the MovingAI maps, `LIMIT` tasks each,
`MAX_STEPS` steps an episode), the tasks chosen once by `opnav.experiments.evaluate.plan_suite`:
each learned method once per training seed, a hand-written controller (`apf`, `apf-escape`,
`wall-follow`, `dwa`, `dwa-routed`, `planner`) once per seed when it draws from its random
stream (apf-escape's side), else once. The opnav policies run as `opnav eval` runs them
(their deployed selector, the stuck watch); PPO's deterministic policy runs through
`opnav.gym.OpnavEnv` on each task's world, start and goal with the same stuck watch, scored
by the same `episode_metrics`.

Work is kept under `--work` (run directories, PPO models, one suite report per method and
seed), so an interrupted study resumes where it stopped; `--add` keeps the other methods of
an earlier results.json (the same seeds and suite), so a method added to the study runs alone:

    python examples/generalization.py --seeds 200-203 --methods actor-critic-symmetric --add

The results are written to `--out`/results.json and the tables to `--doc`, both atomically. Needs the gym extra
(gymnasium, stable-baselines3) and torch.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shutil
import time
import zlib
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import opnav
from opnav.core import records
from opnav.core.lockstep import parse_seeds
from opnav.core.registry import get_registry
from opnav.experiments import evaluate as ev
from opnav.experiments.sweep.aggregate import wilson

ROOT = Path(__file__).resolve().parent.parent
GENERALIZE = "examples/generalize.toml"

#: the shipped worlds of the suite (opnav/maps/scenarios), each with its own start and goal.
SHIPPED = ("transfer-a", "transfer-b", "dense", "u-trap")
#: tasks per MovingAI map, spread over its .scen buckets (`spread_tasks`).
LIMIT = 10
#: the step budget of every episode of the suite, for every method.
MAX_STEPS = 3000
#: PPO's robots, and the steps each collects per update (4 x 512: SB3's default 2048).
PPO_ENVS, PPO_N_STEPS = 4, 512
#: resamples of the bootstrap intervals of mean SPL.
DRAWS = 4000


@dataclass(frozen=True)
class Method:
    """One method of the study: `kind` 'learned' (an opnav config trained per seed), 'ppo' or
    'hand' (a controller, `learner`; `seeded`: its policy draws from the seed's streams;
    `reference`: it is given the map and the pose, so it is the bound a user with a map
    would get, shown in the tables and left out of the target; `robot`: the config file of
    the robot it runs on, where not the paper's). A learned method may deploy another's runs
    (`trained_as`) with another selector (`deploy`) and other options of the deployed episode
    alone (`deployed_with`), and change its config's `options` (dotted keys, as `opnav run
    -o`)."""

    name: str
    kind: str
    config: str = GENERALIZE
    control: str = "none"
    learner: str | None = None
    seeded: bool = True
    reference: bool = False
    trained_as: str | None = None
    deploy: str | None = None
    robot: str | None = None
    options: tuple[tuple[str, Any], ...] = ()
    deployed_with: tuple[tuple[str, Any], ...] = ()


GRIDS = "examples/generalize-ac-grids.toml"

METHODS = (
    Method("oc-nav", "learned"),
    Method("neural-q", "learned", config="examples/generalize-neural.toml"),
    Method("actor-critic", "learned", config=GRIDS, deploy="greedy-unblocked"),
    Method("actor-critic-sampled", "learned", config=GRIDS, trained_as="actor-critic", deploy="sample"),
    Method("actor-critic-escape", "learned", config=GRIDS, trained_as="actor-critic", deploy="sample-escape"),
    Method(
        "actor-critic-shielded",
        "learned",
        config=GRIDS,
        trained_as="actor-critic",
        deploy="sample-escape-shielded",
    ),
    Method(
        "actor-critic-lookahead",
        "learned",
        config=GRIDS,
        trained_as="actor-critic",
        deploy="sample-escape-lookahead",
    ),
    Method(
        "actor-critic-waypoints",
        "learned",
        config=GRIDS,
        trained_as="actor-critic",
        deploy="sample-escape-lookahead",
        deployed_with=(("sensor.waypoints", "sensed"),),
    ),
    Method(
        "actor-critic-mirrored",
        "learned",
        config=GRIDS,
        trained_as="actor-critic",
        deploy="sample-escape-lookahead",
        deployed_with=(("sensor.waypoints", "sensed"), ("sensor.plan_beams", 360), ("learner.mirror", "true")),
    ),
    Method(
        "actor-critic-symmetric",
        "learned",
        config=GRIDS,
        options=(("learner.mirror", True),),
        deploy="sample-escape-lookahead",
        deployed_with=(("sensor.waypoints", "sensed"), ("sensor.plan_beams", 360)),
    ),
    Method(
        "actor-critic-straight",
        "learned",
        config=GRIDS,
        options=(("learner.mirror", True), ("evaluator.turn_cost", 0.02)),
        deploy="sample-escape-lookahead",
        deployed_with=(
            ("sensor.waypoints", "sensed"),
            ("sensor.plan_beams", 360),
            ("sensor.carrot", 2.0),
            ("procedure.deploy_options.temperature", 0.05),
        ),
    ),
    Method(
        "actor-critic-route", "learned", config=GRIDS, options=(("evaluator.name", "route"),), deploy="sample-escape"
    ),
    Method("ppo", "ppo"),
    Method("apf", "hand", learner="apf", seeded=False),
    Method("apf-escape", "hand", learner="apf-escape"),
    Method("wall-follow", "hand", learner="wall-follow", seeded=False),
    Method("dwa", "hand", learner="dwa", seeded=False, robot="examples/dwa.toml"),
    Method(
        "dwa-routed",
        "hand",
        learner="dwa",
        seeded=False,
        robot="examples/dwa.toml",
        options=(("learner.route", "sensed"),),
    ),
    Method("planner", "hand", learner="planner", seeded=False, reference=True),
    Method("oc-nav-goal-blind", "learned", control="goal-blind"),
)
BY_NAME = {m.name: m for m in METHODS}
#: the learned methods of opnav the target is about (PPO is the outside reference).
OPNAV_LEARNED = (
    "oc-nav",
    "neural-q",
    "actor-critic",
    "actor-critic-sampled",
    "actor-critic-escape",
    "actor-critic-shielded",
    "actor-critic-lookahead",
    "actor-critic-waypoints",
    "actor-critic-mirrored",
    "actor-critic-symmetric",
    "actor-critic-straight",
    "actor-critic-route",
)


# ---------------------------------------------------------------- training


def run_dir_of(work: Path, method: Method, seed: int) -> Path:
    name = method.trained_as or method.name
    return work / name / f"{name}-s{seed}"


def train_run(method: Method, seed: int, work: Path) -> Path:
    """Train `method` (an opnav config) from root seed `seed`; a finished run is kept."""
    run_dir = run_dir_of(work, method, seed)
    if run_dir.is_dir():
        summary = records.read_summary(run_dir)
        if summary is not None and summary["complete"]:
            return run_dir
        shutil.rmtree(run_dir)  # an interrupted run: trained again
    options = dict(method.options)
    opnav.run(ROOT / method.config, seed=seed, out=run_dir.parent, name=run_dir.name, control=method.control, **options)
    return run_dir


def training_steps(run_dir: Path) -> int:
    """The environment steps of a run's training rounds (its episodes.jsonl)."""
    return sum(r["steps"] for r in records.read_episodes(run_dir / "episodes.jsonl") if r["phase"] == "train")


def train_ppo(seed: int, steps: int, work: Path) -> Path:
    """PPO on generalize.toml's world and evaluator for `steps` environment steps; the model
    and its training facts (`.json`) are kept. Robot i of seed s trains from root seed
    100 s + i, so no two training seeds share a robot's layouts."""
    import torch
    from stable_baselines3 import PPO

    from opnav.gym.sb3 import OpnavVecEnv

    path = work / "ppo" / f"ppo-s{seed}.zip"
    if path.is_file() and path.with_suffix(".json").is_file():
        return path
    torch.set_num_threads(1)
    env = OpnavVecEnv(PPO_ENVS, config=opnav.load_config(ROOT / GENERALIZE), overrides=[f"seed={seed}"])
    model = PPO("MlpPolicy", env, n_steps=PPO_N_STEPS, seed=seed, device="cpu", verbose=0)
    env.seed(100 * seed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    model.save(partial)
    os.replace(partial, path)
    facts = {"seed": seed, "budget": steps, "steps": int(model.num_timesteps), "train_wall_s": round(wall, 3)}
    records.write_json(path.with_suffix(".json"), facts)
    env.close()
    return path


# ---------------------------------------------------------------- the suite


def suite_values(maps: str) -> list[str]:
    return [maps, *SHIPPED]


def plans_of(data: dict[str, Any], maps: str) -> list[ev.MapPlan]:
    return ev.plan_suite(suite_values(maps), data, get_registry(), limit=LIMIT)


def eval_path(work: Path, method: Method, seed: int | None) -> Path:
    return work / "eval" / f"{method.name}-{'once' if seed is None else f's{seed}'}.json"


def evaluate(method: Method, seed: int | None, work: Path, maps: str) -> dict[str, Any]:
    """The suite report of `method` trained (or seeded) with `seed`; kept under `work`."""
    path = eval_path(work, method, seed)
    if path.is_file():
        return records.read_json(path)
    registry = get_registry()
    overrides = (f"world.max_steps={MAX_STEPS}",)
    if method.kind == "hand":
        data = hand_config(method, seed)
        report = ev.evaluate_suite(plans_of(data, maps), registry)
    elif method.kind == "learned":
        run_dir = str(run_dir_of(work, method, seed))
        deploy = (f"procedure.deploy='{method.deploy}'",) if method.deploy else ()
        deploy += tuple(f"{key}={value}" for key, value in method.deployed_with)
        data = ev.evaluation_config(run_dir=run_dir, overrides=(*overrides, *deploy))
        report = ev.evaluate_suite(plans_of(data, maps), registry, run_dir=run_dir)
    else:
        data = ev.evaluation_config(config_file=str(ROOT / GENERALIZE), overrides=overrides, seed=seed)
        report = ppo_suite(work / "ppo" / f"ppo-s{seed}.zip", plans_of(data, maps))
    path.parent.mkdir(parents=True, exist_ok=True)
    records.write_json(path, report)
    return report


def hand_config(method: Method, seed: int | None) -> dict[str, Any]:
    """The evaluation config of a hand-written controller: on its own robot, if it has one."""
    robot = str(ROOT / method.robot) if method.robot else None
    options = tuple(f"{key}={value}" for key, value in method.options)
    return ev.evaluation_config(
        learner=method.learner, config_file=robot, overrides=(f"world.max_steps={MAX_STEPS}", *options), seed=seed
    )


def ppo_suite(model_path: Path, plans: Sequence[ev.MapPlan]) -> dict[str, Any]:
    """PPO's deterministic policy on every task of `plans` (`opnav.experiments.policies.policy_suite`)."""
    import torch
    from stable_baselines3 import PPO

    from opnav.experiments.policies import policy_suite

    torch.set_num_threads(1)
    return policy_suite(PPO.load(model_path, device="cpu"), plans, "ppo")


# ---------------------------------------------------------------- tables


def group_of(world_file: str) -> str:
    """A world's row: a MovingAI map by its kind (`maze-32-32-2.map` -> 'MovingAI maze'), a
    shipped world by its name."""
    path = Path(world_file)
    return f"MovingAI {path.stem.split('-')[0]}" if path.suffix == ".map" else world_file


def outcomes(reports: Sequence[dict[str, Any]]) -> dict[tuple[str, int], list[dict[str, Any]]]:
    """Each evaluated task, (group, task index), with its episodes: one per report (seed)."""
    out: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for report in reports:
        for m in report["maps"]:
            for e in m["episodes"]:
                out.setdefault((group_of(m["world_file"]), e["task"]), []).append(e)
    return out


def spl_matrix(tasks: dict[tuple[str, int], list[dict[str, Any]]], keys: Sequence[tuple[str, int]]) -> np.ndarray:
    """SPL of each task (row) on each seed (column)."""
    return np.array([[e["spl"] for e in tasks[k]] for k in keys], dtype=float)


def bootstrap_means(values: np.ndarray, rng: np.random.Generator, draws: int = DRAWS) -> np.ndarray:
    """`draws` bootstrap means of a tasks x seeds array, resampled in two stages: the tasks
    with replacement, then the seeds within each drawn task (one seed: the tasks only)."""
    n_tasks, n_seeds = values.shape
    rows = rng.integers(n_tasks, size=(draws, n_tasks))
    cols = rng.integers(n_seeds, size=(draws, n_tasks, n_seeds))
    return values[rows[:, :, None], cols].mean(axis=(1, 2))


def interval(draws: np.ndarray) -> list[float]:
    """The 95% percentile interval of bootstrap draws."""
    low, high = np.quantile(draws, [0.025, 0.975])
    return [round(float(low), 4), round(float(high), 4)]


def summarize(episodes: Sequence[dict[str, Any]], spl: np.ndarray, rng: np.random.Generator) -> dict[str, Any]:
    """Success k/n and success without a collision, each with its Wilson interval; mean SPL
    with its bootstrap interval (`spl`: tasks x seeds); collisions per episode; stuck and
    timed-out episodes."""
    n = len(episodes)
    k = sum(bool(e["success"]) for e in episodes)
    clean = sum(bool(e["success"]) and e["collisions"] == 0 for e in episodes)
    return {
        "episodes": n,
        "tasks": int(spl.shape[0]),
        "successes": k,
        "success_ci95": [round(v, 4) for v in wilson(k, n)],
        "collision_free": clean,
        "collision_free_ci95": [round(v, 4) for v in wilson(clean, n)],
        "spl": round(float(spl.mean()), 4),
        "spl_ci95": interval(bootstrap_means(spl, rng)),
        "collisions": round(sum(e["collisions"] for e in episodes) / n, 2),
        "stuck": sum(bool(e["stuck"]) for e in episodes),
        "timeout": sum(bool(e["timeout"]) for e in episodes),
    }


def tables(reports: dict[str, list[dict[str, Any]]], seed: int = 0) -> dict[str, Any]:
    """Per method (its reports: one per seed), per group and overall: `summarize`. Also, for
    each learned opnav method against each hand-written controller, the paired bootstrap
    interval of the difference in mean SPL (the same task draws for both), and each method's
    mean of its groups' mean SPLs (`world_means`: every world weighs the same). Each row and
    each difference draws from its own stream (`stream`), so adding a method changes no other
    method's intervals."""
    per_method = {name: outcomes(rs) for name, rs in reports.items()}
    groups = sorted({g for tasks in per_method.values() for g, _ in tasks}, key=_group_order)
    rows: dict[str, dict[str, Any]] = {}
    for name, tasks in per_method.items():
        rows[name] = {}
        for group in [*groups, "overall"]:
            keys = sorted(k for k in tasks if group in ("overall", k[0]))
            if keys:
                eps = [e for k in keys for e in tasks[k]]
                rows[name][group] = summarize(eps, spl_matrix(tasks, keys), stream(seed, name, group))
    differences = {}
    for learned in (n for n in OPNAV_LEARNED if n in per_method):
        for hand in (m.name for m in METHODS if competing(m) and m.name in per_method):
            keys = sorted(set(per_method[learned]) & set(per_method[hand]))
            a, b = spl_matrix(per_method[learned], keys), spl_matrix(per_method[hand], keys)
            da = bootstrap_means(a, stream(seed, learned, hand))
            db = bootstrap_means(b, stream(seed, learned, hand))  # the same task draws for both
            differences[f"{learned} - {hand}"] = {
                "tasks": len(keys),
                "spl_difference": round(float(a.mean() - b.mean()), 4),
                "ci95": interval(da - db),
            }
    world_means = {name: round(float(np.mean([r[g]["spl"] for g in groups if g in r])), 4) for name, r in rows.items()}
    return {"groups": [*groups, "overall"], "rows": rows, "differences": differences, "world_means": world_means}


def stream(seed: int, *names: str) -> np.random.Generator:
    """The bootstrap's random stream for `names` (a method and a group, or two methods)."""
    return np.random.default_rng([seed, *(zlib.crc32(n.encode()) for n in names)])


def competing(method: Method) -> bool:
    """A hand-written controller the target is about (the map-aware reference is not)."""
    return method.kind == "hand" and not method.reference


def _group_order(group: str) -> tuple[int, str]:
    return (0 if group.startswith("MovingAI") else 1 + list(SHIPPED).index(group), group)


def verdict(t: dict[str, Any]) -> str:
    """The target in words: a learned opnav policy's mean SPL on the suite above every
    hand-written controller's."""
    rows = t["rows"]
    hand = [m.name for m in METHODS if competing(m) and m.name in rows]
    learned = [n for n in OPNAV_LEARNED if n in rows]
    if not hand or not learned:
        return "The target cannot be judged: the study lacks a learned opnav method or a hand-written controller."
    best_hand = max(hand, key=lambda n: rows[n]["overall"]["spl"])
    best = max(learned, key=lambda n: rows[n]["overall"]["spl"])
    b, h = rows[best]["overall"], rows[best_hand]["overall"]
    d = t["differences"][f"{best} - {best_hand}"]
    met = all(b["spl"] > rows[n]["overall"]["spl"] for n in hand)
    sure = d["ci95"][0] > 0
    head = "**Target met**" if met and sure else ("**Target not met**" if not met else "**Target not established**")
    return (
        f"{head}: the best learned opnav policy, {best}, has mean SPL {b['spl']:.3f} "
        f"[{b['spl_ci95'][0]:.3f}, {b['spl_ci95'][1]:.3f}] over the suite; the best hand-written "
        f"controller, {best_hand}, {h['spl']:.3f} [{h['spl_ci95'][0]:.3f}, {h['spl_ci95'][1]:.3f}]. "
        f"The paired difference {best} - {best_hand} is {d['spl_difference']:+.3f} "
        f"(95% interval [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] over {d['tasks']} tasks)"
        + (
            "; it excludes 0."
            if d["ci95"][0] > 0 or d["ci95"][1] < 0
            else ": the interval holds 0, so the order of the two is not established by this suite."
        )
    )


# ---------------------------------------------------------------- the document


def _cell(row: dict[str, Any] | None, metric: str) -> str:
    if row is None:
        return "-"
    if metric in ("success", "collision_free"):
        k = row["successes" if metric == "success" else metric]
        low, high = row[f"{metric}_ci95"]
        return f"{k}/{row['episodes']} [{low:.2f}, {high:.2f}]"
    if metric == "spl":
        low, high = row["spl_ci95"]
        return f"{row['spl']:.3f} [{low:.3f}, {high:.3f}]"
    return f"{row['collisions']:.1f}"


def markdown(results: dict[str, Any]) -> str:
    t, meta = results["tables"], results["methods"]
    names = list(t["rows"])
    seeds = ", ".join(str(s) for s in results["seeds"])
    lines = [
        "# Generalization: worlds the robot has never seen",
        "",
        "Generated by `python examples/generalization.py"
        + f" --seeds {results['seeds_arg']}` (results: docs/generalization/results.json); do not edit by hand.",
        "",
        "Every learned policy trained on generated worlds only (docs/worlds.md), then ran, without",
        "learning, on a suite none of them saw. oc-nav, neural-q and PPO trained on examples/generalize.toml's",
        "world: a fresh random layout of boxes, triangles and polygons every round, density rising from 0",
        "to 0.15 over 100 rounds, one robot. actor-critic trained one network fed by 64",
        "robots at once on grid worlds of the MovingAI maps' kind (examples/generalize-ac-grids.toml: each",
        "round every robot on a fresh 32 x 32 m world of random 1 m cells, a maze of 2 m corridors or",
        "rooms with 1 m doors), rewarded for progress towards the goal (evaluator `progress`;",
        "actor-critic-route: for progress along the layout's oracle route). The suite: the three MovingAI maps",
        f"({LIMIT} tasks each, spread over their `.scen` buckets),",
        "and the shipped worlds transfer-a, transfer-b, dense and u-trap, every episode with a budget",
        f"of {MAX_STEPS} steps. The tasks are those of `opnav eval --limit {LIMIT}` (`plan_suite`), the same for",
        f"every method: {tasks_line(results)}.",
        "",
        "| method | what | deployed | runs | training steps (mean) | training wall s (mean) | steps per s |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in names:
        m = meta[name]
        facts = f"{m['train_steps']} | {m['wall']} | {m['rate']}"
        lines.append(f"| {name} | {m['what']} | {m['deploy']} | {m['runs']} | {facts} |")
    lines += [
        "",
        f"Training seeds {seeds}, the same for every learned method, none of them used while",
        "tuning anything (the grid configurations were chosen on seed 0). PPO trains as many environment",
        "steps as oc-nav's runs did on average (the nearest multiple of its 2048-step update above), not",
        "the scaled learners' budget; its robot i of seed s draws the layouts of",
        "root seed 100 s + i. neural-q and actor-critic divide the target distance by the 14 x 10 m arena's diagonal",
        "on every world (`learner.distance_scale`). A seeded controller (apf-escape draws the side it",
        "follows a boundary on) runs once per seed, a deterministic one (apf, wall-follow, dwa, dwa-routed,",
        "planner) once. Each",
        "cell pools every episode of a method over its seeds. Training wall times are of one process",
        "on 2 shared cores with the study's other runs and other work beside it: they say more of the",
        "load than of the method (docs/generalization-research.md: actor-critic with one run beside it).",
        "",
        "Success is reaching the goal disc (docs/metrics.md): a collision (a blocked move) neither",
        "ends an episode nor cancels its success, so collisions are counted apart, and so is success",
        "without any; k/n with its 95% Wilson interval. SPL = S l / max(p, l), l the oracle's",
        f"shortest path, p the path moved; its 95% interval is a percentile bootstrap of the mean, {DRAWS}",
        "resamples in two stages: the tasks with replacement, then the seeds within each drawn task",
        "(a world of one task varies by its seeds alone; a deterministic controller's there is a point).",
        "",
    ]
    for title, metric in (
        ("Success, k/n [95% Wilson interval]", "success"),
        ("Mean SPL [95% bootstrap interval]", "spl"),
        ("Collisions per episode", "collisions"),
        ("Reached without a collision, k/n [95% Wilson interval]", "collision_free"),
    ):
        lines += [f"## {title}", "", "| world | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
        for group in t["groups"]:
            cells = [_cell(t["rows"][n].get(group), metric) for n in names]
            label = f"**{group}**" if group == "overall" else group
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "## The target",
        "",
        "Target: a learned opnav policy beats every hand-written controller's mean SPL on the suite.",
        "",
        verdict(t),
        "",
        "| paired difference in mean SPL | tasks | difference | 95% interval |",
        "| --- | --- | --- | --- |",
    ]
    for pair, d in t["differences"].items():
        lines.append(
            f"| {pair} | {d['tasks']} | {d['spl_difference']:+.3f} | [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] |"
        )
    n_groups = len(t["groups"]) - 1
    lines += [
        "",
        "The overall row weighs every task the same, so the MovingAI maps' tasks carry most of it.",
        f"Weighing each of the {n_groups} worlds the same instead (the mean of a method's {n_groups} world rows), "
        "mean SPL is: " + ", ".join(f"{n} {v:.3f}" for n, v in t["world_means"].items()) + ".",
    ]
    lines += ["", *control_lines(t), "", *reference_lines(t)]
    return "\n".join(lines)


def tasks_line(results: dict[str, Any]) -> str:
    """How many tasks the suite has and how many of them no robot of this radius can do."""
    maps = next(iter(results["reports"].values()))[0]["maps"]
    evaluated = sum(len(m["episodes"]) for m in maps)
    unsolvable = sum(len(m["unsolvable"]) for m in maps)
    return f"{evaluated + unsolvable} tasks, {unsolvable} of them unsolvable for the robot (left out for all)"


def control_lines(t: dict[str, Any]) -> list[str]:
    """oc-nav against its goal-blind control, in words."""
    rows = t["rows"]
    if "oc-nav" not in rows or "oc-nav-goal-blind" not in rows:
        return []
    a, b = rows["oc-nav"]["overall"], rows["oc-nav-goal-blind"]["overall"]
    return [
        "## Goal-directed?",
        "",
        f"oc-nav reached the goal in {a['successes']}/{a['episodes']} episodes (mean SPL {a['spl']:.3f}), "
        f"its goal-blind control, trained without the evaluator's goal terms, in "
        f"{b['successes']}/{b['episodes']} (mean SPL {b['spl']:.3f}); without a collision "
        f"{a['collision_free']}/{a['episodes']} against {b['collision_free']}/{b['episodes']}.",
    ]


def reference_lines(t: dict[str, Any]) -> list[str]:
    """The map-aware reference against its own target, in words and world by world."""
    lines = []
    for m in (m for m in METHODS if m.reference and m.name in t["rows"]):
        rows = t["rows"][m.name]
        o = rows["overall"]
        met = o["successes"] >= 0.95 * o["episodes"] and o["spl"] >= 0.85
        lines += [
            f"## Map-aware reference: {m.name}",
            "",
            f"`{m.learner}` is given what no other method is: the layout's oracle route and the robot's pose",
            "(opnav/plugins/planner.py: the route followed by pure pursuit with the robot's own turns). It is",
            "the bound a user with a map would get, so it is left out of the target and of its paired",
            "differences. Its own target, at least 95% success and mean SPL at least 0.85 over the suite:",
            f"**{'met' if met else 'not met'}**, {o['successes']}/{o['episodes']} reached, mean SPL {o['spl']:.3f}. "
            "SPL is capped at 1: the goal disc is reached before",
            "the goal point that the oracle's length l is measured to, so a path can be shorter than l.",
            "",
            "| world | success | mean SPL | collisions per episode |",
            "| --- | --- | --- | --- |",
        ]
        for group in t["groups"]:
            label = f"**{group}**" if group == "overall" else group
            cells = " | ".join(_cell(rows.get(group), metric) for metric in ("success", "spl", "collisions"))
            lines.append(f"| {label} | {cells} |")
        lines.append("")
    return lines


# ---------------------------------------------------------------- the study


def method_facts(method: Method, seeds: Sequence[int], work: Path) -> dict[str, Any]:
    """What a method is, the policy it deploys and how much it trained: environment steps and
    wall seconds per run, their mean, and steps per second over all its runs."""
    if method.kind == "hand":
        data = ev.evaluation_config(learner=method.learner)
        deploy = opnav.resolve(data).run.procedure.deploy
        kind = "map-aware reference" if method.reference else "hand-written controller"
        changed = "".join(f", {key} = {value}" for key, value in method.options)
        what = f"{kind} `{method.learner}`{changed}"
        runs = len(seeds) if method.seeded else 1
        return {"what": what, "deploy": deploy, "runs": runs, "train_steps": "-", "wall": "-", "rate": "-"}
    if method.kind == "ppo":
        facts = [records.read_json(work / "ppo" / f"ppo-s{s}.json") for s in seeds]
        steps, walls = [f["steps"] for f in facts], [f["train_wall_s"] for f in facts]
        what = f"SB3 PPO, {PPO_ENVS} robots x n_steps {PPO_N_STEPS}, other settings default"
        deploy = "deterministic (argmax)"
    else:
        runs = [run_dir_of(work, method, s) for s in seeds]
        steps = [training_steps(r) for r in runs]
        walls = [records.read_summary(r)["wall_s"] for r in runs]
        control = ", goal-blind control" if method.control != "none" else ""
        changed = "".join(f", {key} = {value}" for key, value in method.options)
        what = f"`{method.config}`{changed}{control}"
        deploy = method.deploy or opnav.load_config(ROOT / method.config)["procedure"]["deploy"]
        deploy += "".join(f", {key} = {value}" for key, value in method.deployed_with)
    return {
        "what": what,
        "deploy": deploy,
        "runs": len(seeds),
        "train_steps": f"{sum(steps) / len(steps):,.0f}",
        "wall": f"{sum(walls) / len(walls):,.0f}",
        "rate": f"{sum(steps) / sum(walls):,.0f}",
        "steps": steps,
        "train_wall_s": walls,
    }


def run_all(jobs: list[tuple], pool: ProcessPoolExecutor) -> list[Any]:
    futures = [pool.submit(*job) for job in jobs]
    return [f.result() for f in futures]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="200-204", help="training seeds, e.g. 200-204")
    parser.add_argument("--methods", default=",".join(m.name for m in METHODS), help="comma-separated")
    parser.add_argument("--maps", default=str(ROOT.parent / "shared" / "maps" / "movingai" / "*.map"))
    parser.add_argument("--jobs", type=int, default=2, help="processes at once")
    parser.add_argument("--work", type=Path, default=ROOT / "runs" / "generalization")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "generalization")
    parser.add_argument("--doc", type=Path, default=ROOT / "docs" / "generalization.md")
    parser.add_argument(
        "--add",
        action="store_true",
        help="keep the other methods of --out's results.json (the same seeds and suite) beside --methods",
    )
    args = parser.parse_args()
    seeds = parse_seeds(args.seeds)
    methods = [BY_NAME[n] for n in args.methods.split(",")]
    suite = {"worlds": suite_values(Path(args.maps).name), "limit": LIMIT, "max_steps": MAX_STEPS}
    kept = kept_results(args.out / "results.json", seeds, suite, methods) if args.add else ({}, {})
    ev.world_files([args.maps])  # no map matches: said now
    t0 = time.perf_counter()
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=context) as pool:
        ppo = any(m.kind == "ppo" for m in methods)
        learned = {m.trained_as or m.name for m in methods if m.kind == "learned"} | ({"oc-nav"} if ppo else set())
        trained = {name: BY_NAME[name] for name in learned}
        run_all([(train_run, m, s, args.work) for m in trained.values() for s in seeds], pool)
        if ppo:  # as many steps as oc-nav's runs trained on average
            budget = round(sum(training_steps(run_dir_of(args.work, BY_NAME["oc-nav"], s)) for s in seeds) / len(seeds))
            run_all([(train_ppo, s, budget, args.work) for s in seeds], pool)
        evals = [(m, s) for m in methods for s in (seeds if m.kind != "hand" or m.seeded else [None])]
        found = run_all([(evaluate, m, s, args.work, args.maps) for m, s in evals], pool)
    reports: dict[str, list[dict[str, Any]]] = dict(kept[1])
    for (m, _), report in zip(evals, found, strict=True):
        reports.setdefault(m.name, []).append(report)
    facts = {**kept[0], **{m.name: method_facts(m, seeds, args.work) for m in methods}}
    order = [m.name for m in METHODS if m.name in facts]
    reports = {name: reports[name] for name in order}
    results = {
        "seeds": seeds,
        "seeds_arg": args.seeds,
        "suite": suite,
        "methods": {name: facts[name] for name in order},
        "tables": tables(reports),
        "reports": {name: [slim(r) for r in rs] for name, rs in reports.items()},
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    records.write_json(args.out / "results.json", results)
    records.write_atomic(args.doc, markdown(results))
    print(verdict(results["tables"]))


def kept_results(
    path: Path, seeds: Sequence[int], suite: dict[str, Any], methods: Sequence[Method]
) -> tuple[dict[str, Any], dict[str, list[dict[str, Any]]]]:
    """`--add`: the facts and reports of the methods of an earlier results.json that this run
    does not run again, its reports' worlds by the name `outcomes` reads; a results.json of
    other seeds or another suite is refused in one line, since its tasks would not pair."""
    if not path.is_file():
        return {}, {}
    earlier = records.read_json(path)
    if earlier["seeds"] != list(seeds) or earlier["suite"] != suite:
        raise SystemExit(
            f"--add: {path} was made with --seeds {earlier['seeds_arg']} on its own suite, whose tasks would not "
            f"pair with these; run with its seeds and maps, or without --add"
        )
    again = {m.name for m in methods}
    names = [name for name in earlier["methods"] if name not in again and name in BY_NAME]
    reports = {name: [unslim(r) for r in earlier["reports"][name]] for name in names}
    return {name: earlier["methods"][name] for name in names}, reports


#: the fields of an episode kept in results.json.
EPISODE_KEYS = ("task", "bucket", "success", "collisions", "stuck", "timeout", "steps", "path_length", "spl")


def slim(report: dict[str, Any]) -> dict[str, Any]:
    """A suite report with its episodes' main fields, its worlds by file name."""
    return {
        "maps": [
            {
                "world": Path(m["world_file"]).name,
                "episodes": [{k: e[k] for k in EPISODE_KEYS} for e in m["episodes"]],
                "unsolvable": [u["task"] for u in m["unsolvable"]],
            }
            for m in report["maps"]
        ],
    }


def unslim(report: dict[str, Any]) -> dict[str, Any]:
    """A `slim` report read back in the form `outcomes` and `slim` take."""

    def world(m: dict[str, Any]) -> dict[str, Any]:
        return {**m, "world_file": m["world"], "unsolvable": [{"task": t} for t in m["unsolvable"]]}

    return {"maps": [world(m) for m in report["maps"]]}


if __name__ == "__main__":
    main()
