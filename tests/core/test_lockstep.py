"""Lockstep seeds: the same episodes as one-by-one runs, and each component's batched form the
same numbers as the scalar method it stands for (the conformance kit checks them on its
fakes; these check them on the paper's arenas and on edge values)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from opnav.core import config as cfg
from opnav.core.batched import Percepts, Poses, Uniforms
from opnav.core.errors import ConfigError, OpnavError
from opnav.core.lockstep import lockstep_problem, train_lockstep
from opnav.core.runner import build, episodes_jsonl, train
from opnav.geometry import clearance
from opnav.geometry.polygons import distance_to_polygon
from opnav.plugins.arena import _OBSTACLE, CLEARANCE, Arena
from opnav.testing.rig import walk

TINY = ["world.max_steps=80"]
SEEDS = [0, 1, 5]
VARIANT = {
    "state_editor": "table1-signed",
    "evaluator": "progress",
    "learner": "q-learning",
    "selector": "epsilon-greedy",
}


def resolved(registry, components=None, overrides=(), episodes=3, seed=0):
    data = cfg.compose(None, components, [*TINY, *overrides], episodes=episodes, seed=seed)
    return cfg.resolve(data, registry)


def assert_same_as_one_by_one(registry, components=None, overrides=(), seeds=SEEDS, episodes=3):
    batched = train_lockstep(resolved(registry, components, overrides, episodes), registry, seeds)
    assert [o.resolved.run.seed for o in batched] == seeds
    for seed, got in zip(seeds, batched, strict=True):
        want = train(resolved(registry, components, overrides, episodes, seed), registry)
        assert episodes_jsonl(got.episodes) == episodes_jsonl(want.episodes), f"seed {seed}"
        assert got.trajectories == want.trajectories, f"seed {seed}"
        np.testing.assert_array_equal(got.checkpoint["q"], want.checkpoint["q"])
        assert got.summary["training"] == want.summary["training"]
        assert got.summary["evaluation"] == want.summary["evaluation"]


@pytest.fixture(scope="module")
def compiled():
    if clearance._kernels() is None:
        pytest.skip("the clearance kernel needs numba (and OPNAV_NO_NUMBA unset)")


# ---------------------------------------------------------------- whole runs


def test_paper_defaults_give_the_one_by_one_episodes(registry):
    assert_same_as_one_by_one(registry)


def test_signed_progress_q_learning_epsilon_greedy_give_the_one_by_one_episodes(registry):
    assert_same_as_one_by_one(registry, VARIANT)
    assert_same_as_one_by_one(registry, VARIANT, ["evaluator.turn_cost=0.05"], seeds=[2], episodes=2)


def test_random_selector_no_pruning_and_solved_rate_give_the_one_by_one_episodes(registry):
    assert_same_as_one_by_one(
        registry, {"selector": "random", "tendency": "none"}, ["learner.p_next='solve'"], seeds=[2, 3], episodes=2
    )
    assert_same_as_one_by_one(
        registry,
        {"selector": "greedy"},
        ["evaluator.case_by='before'", "evaluator.theta_unit='deg'"],
        seeds=[4],
        episodes=2,
    )


def test_robots_whose_rounds_end_at_different_steps_keep_their_own_rounds(registry):
    # A near goal in an open world: some rounds reach it, others run out of budget, and the
    # greedy evaluation of some seeds ends as stuck (confined within 1.2 m for 20 steps).
    over = ["world.scenario='open'", "world.goal=[3.2, 2.6]", "procedure.stuck_window=20", "procedure.stuck_radius=1.2"]
    seeds = [0, 1, 2, 3]
    batched = train_lockstep(resolved(registry, overrides=over), registry, seeds)
    episodes = [e for o in batched for e in o.episodes]
    assert {e.steps for e in episodes} >= {80, 20} and len({e.steps for e in episodes}) > 3
    assert any(e.reached for e in episodes) and any(e.extras["stuck"] for e in episodes)
    assert_same_as_one_by_one(registry, overrides=over, seeds=seeds)


def test_a_deployed_selector_without_a_batched_form_deploys_each_seed_alone(registry):
    """oc-nav's deployment (`greedy-unblocked`, per-episode memory, no batched form): the
    rounds run in lockstep, each seed's deployed episode alone, the same files either way."""
    over = ["procedure.deploy='greedy-unblocked'"]
    assert lockstep_problem(resolved(registry, overrides=over), registry) is None
    deployed = [o.episodes[-1] for o in train_lockstep(resolved(registry, VARIANT, over), registry, [0, 1])]
    assert [e.phase for e in deployed] == ["eval", "eval"]
    assert_same_as_one_by_one(registry, VARIANT, over, seeds=[0, 1, 2])


def test_without_numba_the_exact_fallbacks_give_the_same_episodes(registry, numba_switch):
    numba_switch(False)
    assert clearance._kernels() is None
    assert_same_as_one_by_one(registry, seeds=[0, 1], episodes=2)


# ---------------------------------------------------------------- the fused step


@pytest.fixture
def fused_steps(monkeypatch):
    """The number of fused steps taken (`PaperStep.step`), counted from now on."""
    from opnav.plugins.paper_step import PaperStep

    taken = [0]
    step = PaperStep.step

    def counted(self, *args):
        taken[0] += 1
        return step(self, *args)

    monkeypatch.setattr(PaperStep, "step", counted)
    return taken


def assert_fused_same_as_per_component(
    registry, monkeypatch, fused_steps, overrides=(), seeds=SEEDS, episodes=3, components=None
):
    """The fused step's lockstep run against the per-component step's: the same records,
    trajectories and Q tables, and every training step of the first was fused."""
    from opnav.plugins.paper_step import PaperStep

    config = resolved(registry, components, overrides, episodes)
    fused = train_lockstep(config, registry, seeds)
    assert fused_steps[0] >= max(o.episodes[0].steps for o in fused) > 0  # one call a step of every round
    monkeypatch.setattr(PaperStep, "of", classmethod(lambda cls, stepper: None))
    taken = fused_steps[0]
    per_component = train_lockstep(config, registry, seeds)
    assert fused_steps[0] == taken
    for seed, got, want in zip(seeds, fused, per_component, strict=True):
        assert episodes_jsonl(got.episodes) == episodes_jsonl(want.episodes), f"seed {seed}"
        assert got.trajectories == want.trajectories, f"seed {seed}"
        np.testing.assert_array_equal(got.checkpoint["q"], want.checkpoint["q"])


def test_the_fused_step_gives_the_per_component_records(registry, compiled, monkeypatch, fused_steps):
    assert_fused_same_as_per_component(registry, monkeypatch, fused_steps)


def test_the_fused_step_of_rounds_ending_at_different_steps(registry, compiled, monkeypatch, fused_steps):
    over = ["world.scenario='open'", "world.goal=[3.2, 2.6]", "procedure.stuck_window=20", "procedure.stuck_radius=1.2"]
    assert_fused_same_as_per_component(registry, monkeypatch, fused_steps, over, seeds=[0, 1, 2, 3])
    assert_same_as_one_by_one(registry, overrides=over, seeds=[0, 1, 2, 3])


@pytest.mark.parametrize(
    ("layout", "grid"), [(["world.scenario='random'", "world.density=0.03"], False), (["world.scenario='maze'"], True)]
)
def test_the_fused_step_of_robots_each_on_its_own_layouts(registry, compiled, monkeypatch, fused_steps, layout, grid):
    """A generated world, a fresh layout per robot and round: a few obstacles' segments,
    each robot cast in its own layout (`_ring_many`'s blocks), or a maze's, over a hundred,
    through the grid walk."""
    from opnav.plugins.generated import GeneratedWorld

    over = ["world.size=[12.0, 9.0]", "world.min_start_goal=4.0", "world.redraw='round'", *layout]
    world = build(resolved(registry, {"world": "generated"}, over), registry).world
    assert isinstance(world, GeneratedWorld)
    world.begin_round(1, 3)  # the first round's layout
    assert (world.caster.grid is not None) == grid
    assert_fused_same_as_per_component(
        registry, monkeypatch, fused_steps, over, seeds=[0, 1, 2, 3], components={"world": "generated"}
    )


def test_the_fused_step_leaves_unsure_moves_to_pymunk(registry, compiled, monkeypatch, fused_steps):
    """A clearance band of 1 m: most moves are unsure, so the fused step stops after the
    move, the member's pymunk query decides, and the step goes on from the sensing."""
    from opnav.plugins import arena

    decided = []
    decide = arena.BatchedArena._decide
    monkeypatch.setattr(arena, "CLEARANCE", 1.0)
    monkeypatch.setattr(
        arena.BatchedArena, "_decide", lambda self, ids, *a: decided.append(len(ids)) or decide(self, ids, *a)
    )
    assert_fused_same_as_per_component(registry, monkeypatch, fused_steps, ["world.scenario='dense'"], seeds=[0, 1])
    assert decided
    assert_same_as_one_by_one(registry, overrides=["world.scenario='dense'"], seeds=[0, 1], episodes=2)


def test_the_fused_step_draws_each_robots_next_block_of_uniforms(registry, compiled, monkeypatch, fused_steps):
    """Rounds of 400 steps: every robot uses up its first block of 1024 uniform numbers in
    the third round, inside a fused step, and draws the next as the per-component step does."""
    assert_fused_same_as_per_component(registry, monkeypatch, fused_steps, ["world.max_steps=400"], seeds=[0, 1])
    assert_same_as_one_by_one(registry, overrides=["world.max_steps=400"], seeds=[0, 1], episodes=3)


def test_the_fused_step_stops_on_a_non_finite_update_as_the_per_component_step(
    registry, compiled, monkeypatch, fused_steps
):
    from opnav.plugins.paper_step import PaperStep
    from opnav.plugins.sigmoid_q import BatchedSigmoidQ

    made = BatchedSigmoidQ.__init__

    def poisoned(self, members):
        made(self, members)
        self.q[1] = np.nan  # robot 1's table

    monkeypatch.setattr(BatchedSigmoidQ, "__init__", poisoned)
    with pytest.raises(OpnavError) as fused:
        train_lockstep(resolved(registry), registry, [0, 1, 2])
    assert fused_steps[0] == 1
    monkeypatch.setattr(PaperStep, "of", classmethod(lambda cls, stepper: None))
    with pytest.raises(OpnavError) as per_component:
        train_lockstep(resolved(registry), registry, [0, 1, 2])
    assert (
        str(fused.value)
        == str(per_component.value)
        == ("learned values became non-finite in round 1, step 1 (seed 1): stopped")
    )


def test_only_the_paper_kinds_with_numba_are_fused(registry, numba_switch):
    from opnav.core.episode import BatchedStepper
    from opnav.core.lockstep import forms_of

    def fused(components=None, overrides=()):
        config = resolved(registry, components, overrides)
        comps = [build(config, registry)]
        f = forms_of(comps, config)
        stepper = BatchedStepper(
            f.world, f.sensor, f.evaluator, f.state_editor, f.learner, f.selector, f.tendency, True
        )
        return stepper.fused()

    numba_switch(True)
    assert fused() is not None
    assert fused({"state_editor": "table1-signed"}) is not None
    for components, overrides in [
        (VARIANT, ()),
        ({"learner": "q-learning"}, ()),
        ({"selector": "epsilon-greedy"}, ()),
        ({"evaluator": "progress"}, ()),
        (None, ["learner.p_next='solve'"]),
        (None, ["sensor.range_noise=0.01"]),
    ]:
        assert fused(components, overrides) is None, (components, overrides)
    numba_switch(False)
    assert fused() is None


def test_unsupported_components_are_a_config_error_naming_them(registry):
    with pytest.raises(ConfigError, match="learner 'apf' has no batched form"):
        train_lockstep(resolved(registry, {"learner": "apf", "selector": "greedy"}), registry, [0])
    assert lockstep_problem(resolved(registry, {"state_editor": "table1-blocked"}), registry) == (
        "state editor 'table1-blocked' has no batched form"
    )
    assert lockstep_problem(resolved(registry), registry) is None
    with pytest.raises(ConfigError, match="seed -1"):
        train_lockstep(resolved(registry), registry, [-1])
    assert train_lockstep(resolved(registry), registry, []) == []


# ---------------------------------------------------------------- random streams


def test_uniforms_drawn_ahead_are_the_numbers_drawn_one_at_a_time():
    u = Uniforms([np.random.default_rng(s) for s in (7, 8)])
    ref = [np.random.default_rng(s) for s in (7, 8)]
    for step in range(3000):
        ids = np.array([0, 1]) if step % 3 else np.array([1])
        assert u.take(ids).tolist() == [ref[k].random() for k in ids.tolist()]


# ---------------------------------------------------------------- geometry


def free_moves(world, n, seed):
    """Random moves of step_length from free positions, many near obstacles and walls."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = [], [], [], []
    x_max, y_max = world.bounds[2:]
    while len(x0) < n:
        x, y = rng.uniform(0.2, x_max - 0.2), rng.uniform(0.2, y_max - 0.2)
        clearance = min([distance_to_polygon((x, y), p) for p in world.obstacles] + [x, y, x_max - x, y_max - y])
        if not world.robot_radius <= clearance < world.robot_radius + 0.3:
            continue
        a = rng.uniform(-math.pi, math.pi)
        (
            x0.append(x),
            y0.append(y),
            x1.append(x + world.step_length * math.cos(a)),
            y1.append(y + world.step_length * math.sin(a)),
        )
    return (np.array(v) for v in (x0, y0, x1, y1))


@pytest.mark.parametrize("scenario", ["paper", "dense"])
def test_clear_moves_are_pymunks_decision(registry, compiled, scenario):
    world = build(resolved(registry, overrides=[f"world.scenario='{scenario}'"]), registry).world
    x0, y0, x1, y1 = free_moves(world, 4000, seed=6)
    moves = zip(x0.tolist(), y0.tolist(), x1.tolist(), y1.tolist(), strict=True)
    clear = np.array([clearance.clearance(world.caster.s, *move, world.robot_radius, CLEARANCE) for move in moves])
    query = world.space.segment_query_first
    hit = np.array(
        [
            query((a, b), (c, d), world.robot_radius, _OBSTACLE) is not None
            for a, b, c, d in zip(x0, y0, x1, y1, strict=True)
        ]
    )
    assert (clear != 0).mean() > 0.99 and hit.any() and not hit.all()
    assert (hit[clear < 0]).all() and not (hit[clear > 0]).any()


def test_cast_many_is_the_casters_cast_bit_for_bit(registry):
    comp = build(resolved(registry), registry)
    world, angles = comp.world, comp.sensor.angles
    x0, y0, _, _ = free_moves(world, 300, seed=7)
    heading = np.random.default_rng(8).uniform(-math.pi, math.pi, 300)
    rays = heading[:, None] + angles
    got = world.caster.cast_many(x0, y0, rays, 5.25)
    for k in range(300):
        assert got[k].tolist() == world.caster.cast(x0[k], y0[k], rays[k], 5.25).tolist()
        assert got[k] == pytest.approx(world.cast_rays_pymunk(x0[k], y0[k], rays[k], 5.25), abs=1e-9)


def test_the_batched_arena_and_sonar_move_and_sense_as_the_arena_and_sonar(registry):
    comp = build(resolved(registry, overrides=["world.goal=[2.6, 2.4]"]), registry)
    world, sensor = Arena.batched([comp.world]), type(comp.sensor).batched([comp.sensor])
    steps = walk(comp.world, comp.sensor, 3000, seed=9)
    ids = np.zeros(len(steps), dtype=np.int64)
    x, y, h = (np.array([getattr(s.pose, f) for s in steps]) for f in ("x", "y", "heading"))
    moves = world.step(ids, Poses(x, y, h), np.array([s.action for s in steps]))
    nx, ny, nh, collided, reached = moves.x, moves.y, moves.heading, moves.collided, moves.reached
    assert collided.any() and not collided.all() and reached.any()
    assert nx.tolist() == [s.result.pose.x for s in steps] and ny.tolist() == [s.result.pose.y for s in steps]
    assert nh.tolist() == [s.result.pose.heading for s in steps]
    assert collided.tolist() == [s.result.collided for s in steps] and reached.tolist() == [
        s.result.reached for s in steps
    ]
    got = sensor.sense(ids, world, Poses(x, y, h))
    want = Percepts.of([s.before for s in steps])
    for field in ("left", "front", "right", "target_distance", "target_bearing", "ranges"):
        assert getattr(got, field).tolist() == getattr(want, field).tolist(), field
