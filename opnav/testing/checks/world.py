"""The world checks (`opnav.core.interfaces.World`): attributes, reset, steps, the optimal length, ray casts,
continuous commands."""

from __future__ import annotations

import math
import numbers

import numpy as np

from opnav.core.interfaces import Commanded, RayCasting, World
from opnav.core.types import Pose, StepResult
from opnav.testing.checks.framework import (
    NotApplicable,
    check,
    exercise,
    expect_raise,
    fail,
    finite,
    first_difference,
    pose_row,
    result_row,
)
from opnav.testing.rig import Rig, Subject, walk


@exercise("world")
def exercise_world(rig: Rig) -> list[np.ndarray]:
    return [np.asarray(result_row(s.result)) for s in walk(rig.subject, None, 150)]


def _world(subject: Subject) -> World:
    return subject.build().subject


@check("attributes", "world")
def check_world_attributes(subject: Subject) -> None:
    """Actions, step length, radii, budget, bounds, start and goal are declared and sane."""
    w = _world(subject)
    if len(w.actions) < 1 or not all(finite(a) for a in w.actions):
        fail(f"actions must be a non-empty tuple of finite turns in radians (got {w.actions!r})")
    for name in ("step_length", "robot_radius", "goal_radius"):
        value = getattr(w, name)
        if not (finite(value) and value > 0):
            fail(f"{name} must be a finite number > 0 (got {value!r})")
    if not (isinstance(w.max_steps, numbers.Integral) and w.max_steps >= 1):
        fail(f"max_steps must be an integer >= 1 (got {w.max_steps!r})")
    x0, y0, x1, y1 = w.bounds
    if not (x0 < x1 and y0 < y1):
        fail(f"bounds must be (x0, y0, x1, y1) with x0 < x1 and y0 < y1 (got {w.bounds!r})")
    for what, (x, y) in (("start", (w.start.x, w.start.y)), ("goal", w.goal)):
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            fail(f"{what} ({x}, {y}) lies outside the bounds {w.bounds}")
    for i, poly in enumerate(w.obstacles):
        if len(poly) < 3:
            fail(f"obstacles[{i}] has {len(poly)} vertices; a polygon needs at least 3")


@check("reset", "world")
def check_world_reset(subject: Subject) -> None:
    """reset() returns the start pose, and after a reset the same actions give the same poses."""
    w = _world(subject)
    pose = w.reset()
    if not isinstance(pose, Pose):
        fail(f"reset() returned {type(pose).__name__}, not a Pose")
    start = w.start
    if (pose.x, pose.y) != (start.x, start.y) or math.remainder(pose.heading - start.heading, math.tau) != 0:
        fail(f"reset() returned {pose}, not the start {start}")
    if w.pose != pose:
        fail(f"pose after reset() is {w.pose}, but reset() returned {pose}")
    first = [result_row(s.result) for s in walk(w, None, 150)]
    second = [result_row(s.result) for s in walk(w, None, 150)]
    difference = first_difference([np.asarray(r) for r in first], [np.asarray(r) for r in second])
    if difference is not None:
        fail(f"the same actions after a second reset() gave other steps, at {difference}")


@check("step_results", "world")
def check_world_step_results(subject: Subject) -> None:
    """Steps report finite poses, a blocked move stays in place (a `dynamic` world's moves where
    the contact left it), moved matches the displacement."""
    w = _world(subject)
    for i, s in enumerate(walk(w, None, 300)):
        r = s.result
        if not isinstance(r, StepResult):
            fail(f"step {i}: step() returned {type(r).__name__}, not a StepResult")
        if not all(finite(v) for v in (*pose_row(r.pose), r.moved)) or r.moved < 0:
            fail(f"step {i}: non-finite pose or negative move: {r}")
        if s.reported != r.pose:
            fail(f"step {i}: pose is {s.reported} but step() reported {r.pose}")
        displacement = math.hypot(r.pose.x - s.pose.x, r.pose.y - s.pose.y)
        if r.collided and (r.reached or (not w.dynamic and (displacement > 0 or r.moved != 0))):
            fail(
                f"step {i}: a blocked move must leave the robot in place, moved=0, not reached (got {r} from {s.pose})"
            )
        if not math.isclose(displacement, r.moved, rel_tol=1e-6, abs_tol=1e-9):
            fail(f"step {i}: moved={r.moved} but the robot moved {displacement} m")
        if r.reached and math.hypot(w.goal[0] - r.pose.x, w.goal[1] - r.pose.y) > w.goal_radius + 1e-9:
            fail(f"step {i}: reached=True farther than goal_radius={w.goal_radius} from the goal {w.goal}")


@check("invalid_action", "world")
def check_world_invalid_action(subject: Subject) -> None:
    """An action index out of range raises ValueError and leaves the pose unchanged."""
    w = _world(subject)
    pose = w.reset()
    for action in (-1, w.n_actions, w.n_actions + 7):
        expect_raise(ValueError, f"step({action}) with {w.n_actions} actions", w.step, action)
        if w.pose != pose:
            fail(f"the rejected step({action}) moved the robot from {pose} to {w.pose}")


@check("step_before_reset", "world")
def check_world_step_before_reset(subject: Subject) -> None:
    """step() and pose before the first reset() raise RuntimeError."""
    for what, call in (("step(0)", lambda w: w.step(0)), ("pose", lambda w: w.pose)):
        expect_raise(RuntimeError, f"{what} before reset()", call, _world(subject))


@check("close_twice", "world")
def check_world_close_twice(subject: Subject) -> None:
    """close() is safe to call twice."""
    w = _world(subject)
    w.reset()
    w.close()
    w.close()


@check("optimal_length", "world")
def check_world_optimal_length(subject: Subject) -> None:
    """optimal_length() is a float no shorter than the straight line from start to goal (or inf)."""
    w = _world(subject)
    length = w.optimal_length()
    straight = math.hypot(w.goal[0] - w.start.x, w.goal[1] - w.start.y)
    if not isinstance(length, numbers.Real) or math.isnan(length) or length < straight - 1e-9:
        fail(f"optimal_length() returned {length!r}; it must be >= the straight line {straight:.6g} m, or inf")


@check("rounds", "world")
def check_world_rounds(subject: Subject) -> None:
    """After begin_round() the world resets to its start and steps; begin_deployment() gives back
    the start, goal and optimal length the world was built with."""
    w = _world(subject)
    built = (w.start, w.goal, w.optimal_length())
    for index in (1, 2, 3):
        w.begin_round(index, 3)
        pose = w.reset()
        if (pose.x, pose.y) != (w.start.x, w.start.y):
            fail(f"after begin_round({index}, 3), reset() returned {pose}, not the start {w.start}")
        steps = walk(w, None, 20)
        if not all(isinstance(s.result, StepResult) for s in steps):
            fail(f"after begin_round({index}, 3), step() returned something other than a StepResult")
    w.begin_deployment()
    deployed = (w.start, w.goal, w.optimal_length())
    if deployed != built:
        fail(f"begin_deployment() did not give back the world as built: (start, goal, optimum) {deployed} != {built}")


@check("cast_rays", "world")
def check_world_cast_rays(subject: Subject) -> None:
    """cast_rays gives one finite distance in [0, max_range] per angle (worlds that are RayCasting)."""
    w = _world(subject)
    if not isinstance(w, RayCasting):
        raise NotApplicable("the world does not cast rays (it is not RayCasting)")
    angles = np.linspace(-math.pi, math.pi, 17)
    for s in walk(w, None, 50):
        p = s.result.pose
        for max_range in (3.0, 0.01):
            d = np.asarray(w.cast_rays(p.x, p.y, p.heading + angles, max_range), dtype=float)
            if d.shape != angles.shape:
                fail(f"cast_rays with {len(angles)} angles returned shape {d.shape}")
            if not (np.isfinite(d).all() and (d >= 0).all() and (d <= max_range).all()):
                fail(f"cast_rays from {p} with max_range={max_range} returned {d.tolist()}")


@check("commands", "world")
def check_world_commands(subject: Subject) -> None:
    """A continuous world (`Commanded.continuous`) moves under (v, omega) commands within its
    limits: finite results, a blocked move in place (unless the world is `dynamic`), no more than the top speed for one
    period, commands beyond the limits taken as at them, the same commands after a reset
    the same moves, and `nearest_action` one of the world's actions."""
    w = _world(subject)
    if not (isinstance(w, Commanded) and w.continuous):
        raise NotApplicable("the world takes no continuous commands (it is not Commanded, or not continuous)")
    speed, turn = w.command_limits()
    if not (finite(speed) and finite(turn) and speed > 0 and turn > 0):
        fail(f"command_limits() must be two finite numbers > 0 (got {(speed, turn)!r})")
    rng = np.random.default_rng(0)
    commands = [
        (float(v), float(o)) for v, o in zip(rng.uniform(0, speed, 120), rng.uniform(-turn, turn, 120), strict=True)
    ]
    commands += [(2 * speed, 2 * turn), (-speed, -2 * turn)]  # beyond the limits: taken as at them
    runs = []
    for _ in range(2):
        pose, rows = w.reset(), []
        for i, (v, omega) in enumerate(commands):
            r = w.command(v, omega)
            if not isinstance(r, StepResult) or not all(finite(x) for x in (*pose_row(r.pose), r.moved)):
                fail(f"command {i} ({v:g}, {omega:g}): not a finite StepResult: {r!r}")
            shift = math.hypot(r.pose.x - pose.x, r.pose.y - pose.y)
            if r.collided and shift > 0 and not w.dynamic:
                fail(f"command {i}: a blocked move must leave the robot in place (it moved {shift} m)")
            if r.moved > speed * w.period * (1 + 1e-9) or r.moved < 0:
                fail(
                    f"command {i}: moved {r.moved} m, beyond the top speed {speed:g} m/s for one period of {w.period} s"
                )
            pose = w.reset() if r.reached else r.pose
            rows.append(result_row(r))
        runs.append([np.asarray(row) for row in rows])
    difference = first_difference(runs[0], runs[1])
    if difference is not None:
        fail(f"the same commands after a second reset() gave other moves, at {difference}")
    action = w.nearest_action(speed, 0.0)
    if not (isinstance(action, numbers.Integral) and 0 <= action < w.n_actions):
        fail(f"nearest_action({speed:g}, 0) = {action!r}, not an action index in [0, {w.n_actions})")
