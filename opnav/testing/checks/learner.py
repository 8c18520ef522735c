"""The learning-core checks (`LearningCore`): values, finite updates, checkpoints, better than random."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from opnav.core import records
from opnav.core.interfaces import SelectorContext
from opnav.core.runner import run_episode
from opnav.core.specs import NoOptions
from opnav.testing.checks.framework import (
    check,
    exercise,
    expect_raise,
    fail,
)
from opnav.testing.rig import KIT_SEED, Rig, Subject, transitions, walk


def _train(rig: Rig, steps: int) -> list[np.ndarray]:
    """Feed `steps` random transitions (updates only when trainable); each step's values and |dQ|."""
    learner, selector = rig.subject, rig.parts["selector"]
    out = []
    for t in transitions(rig, steps):
        row = list(np.asarray(learner.values(t.state, t.percept), dtype=float))
        if learner.trainable:
            row.append(learner.update(t, selector))
        out.append(np.asarray(row, dtype=float))
    return out


@exercise("learner")
def exercise_learner(rig: Rig) -> list[np.ndarray]:
    return _train(rig, 200)


@check("values", "learner")
def check_learner_values(subject: Subject) -> None:
    """values(state, percept) is a finite vector of one value per action, for every state."""
    rig = subject.build()
    learner, n_actions = rig.subject, rig.world.n_actions
    n_states = rig.parts["state_editor"].n_states
    percepts = [s.after for s in walk(rig.world, rig.sensor, 50)]
    for state in range(n_states):
        v = np.asarray(learner.values(state, percepts[state % len(percepts)]))
        if v.shape != (n_actions,):
            fail(f"values({state}, ...) has shape {v.shape}, expected ({n_actions},)")
        if not np.isfinite(v).all():
            fail(f"values({state}, ...) is not finite: {v.tolist()}")


@check("finite_after_updates", "learner")
def check_learner_finite_after_updates(subject: Subject) -> None:
    """After 2000 random transitions every update's |dQ| and every value is finite."""
    rig = subject.build()
    for i, row in enumerate(_train(rig, 2000)):
        if not np.isfinite(row).all():
            fail(f"transition {i}: values (and |dQ|) became non-finite: {row.tolist()}")
        if rig.subject.trainable and row[-1] < 0:
            fail(f"transition {i}: update() returned {row[-1]}, but |dQ| cannot be negative")


@check("checkpoint", "learner")
def check_learner_checkpoint(subject: Subject) -> None:
    """state_dict -> save_checkpoint -> load_checkpoint -> load_state_dict into a fresh build
    gives identical arrays and values; arrays of the wrong shape raise ValueError.

    A trainable core must answer as the trained one did. A non-trainable core learned
    nothing, so its checkpoint carries no behaviour: restored, it must answer as a fresh
    build does (its per-episode memory, if any, is not a learned parameter).
    """
    trained = subject.build(3)
    _train(trained, 300)
    saved = trained.subject.state_dict()
    for key, value in saved.items():
        if not isinstance(value, np.ndarray) or value.dtype == object:
            fail(f"state_dict()[{key!r}] is {type(value).__name__}, not a numeric numpy array")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint.npz"
        records.save_checkpoint(path, saved)
        loaded = records.load_checkpoint(path)
    restored = subject.build(4).subject
    restored.load_state_dict(loaded)
    again = restored.state_dict()
    if sorted(again) != sorted(saved):
        fail(f"state_dict keys after the round trip are {sorted(again)}, saved {sorted(saved)}")
    for key in saved:
        if again[key].shape != saved[key].shape or not np.array_equal(again[key], saved[key], equal_nan=True):
            fail(f"state_dict()[{key!r}] differs after the round trip")
    reference, what = (
        (trained.subject, "the trained core's") if restored.trainable else (subject.build(4).subject, "a fresh build's")
    )
    for t in transitions(trained, 100, seed=KIT_SEED + 2):
        a = np.asarray(reference.values(t.state, t.percept), dtype=float)
        b = np.asarray(restored.values(t.state, t.percept), dtype=float)
        if not np.array_equal(a, b, equal_nan=True):
            fail(
                f"values({t.state}, ...) after the round trip are {b.tolist()}, {what} {a.tolist()}: the checkpoint "
                "loses values"
            )
    for key, value in saved.items():
        bad = {**saved, key: np.zeros((*value.shape, 2))}
        what = f"load_state_dict with {key!r} of shape {bad[key].shape} (expected {value.shape})"
        expect_raise(ValueError, what, subject.build(5).subject.load_state_dict, bad)


@check("better_than_random", "learner", slow=True)
def check_learner_better_than_random(subject: Subject) -> None:
    """On the bench's tiny world, the learner (trained for train_episodes rounds when trainable)
    reaches the goal greedily in at least half the episodes more than the random selector does."""
    rig = subject.build()
    comp = rig.components()
    trained = 0
    if comp.learner.trainable:
        for trained in range(1, subject.train_episodes + 1):
            run_episode(comp, trained, learn=True)
    episodes = 8
    rngs = np.random.default_rng(KIT_SEED).spawn(2 * episodes)
    n = comp.world.n_actions

    def successes(selector_name: str, offset: int) -> int:
        spec = subject.selector_spec(selector_name)
        count = 0
        for i in range(episodes):
            context = SelectorContext(
                rng=rngs[offset + i], n_actions=n, turns=comp.world.actions, world=comp.world, sensor=comp.sensor
            )
            selector = spec.build(NoOptions(), context)
            count += run_episode(comp, trained + 1 + i, learn=False, selector=selector).stats.reached
        return count

    learned, baseline = successes("greedy", 0), successes("random", episodes)
    if learned < baseline + episodes / 2:
        budget = f" after {trained} training rounds" if comp.learner.trainable else ""
        fail(
            f"reached the goal in {learned}/{episodes} greedy episodes{budget}; the random selector in "
            f"{baseline}/{episodes}: needs at least {math.ceil(baseline + episodes / 2)}"
        )
