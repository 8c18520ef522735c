"""Many robots, one learner (`procedure.robots`): one robot is today's run bit for bit, the
lockstep and the one-at-a-time paths give the same records, and every robot feeds the one
learning core and the one tendency cell."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from opnav.cli import cli
from opnav.core import config as cfg
from opnav.core.errors import ConfigError
from opnav.core.fleet import _OneByOne, build_fleet, observed, train_fleet
from opnav.core.runner import episodes_jsonl, robot_streams, slot_streams, train
from opnav.plugins.q_learning import waves

TINY = ["world.max_steps=80"]


def resolved(registry, robots, components=None, overrides=(), episodes=3, seed=0, file_data=None):
    data = cfg.compose(file_data, components, [*TINY, f"procedure.robots={robots}", *overrides], episodes=episodes)
    return cfg.resolve({**data, "seed": seed}, registry)


def quiet(line: str) -> None:
    """The fleet's line saying how its robots run: not asserted here."""


def fleet(registry, robots, mode, **kw):
    return train_fleet(resolved(registry, robots, **kw), registry, mode=mode, say=quiet)


def assert_same(got, want):
    assert episodes_jsonl(got.episodes) == episodes_jsonl(want.episodes)
    assert got.trajectories == want.trajectories
    np.testing.assert_array_equal(got.checkpoint["q"], want.checkpoint["q"])
    assert got.summary["training"] == want.summary["training"]
    assert got.summary["evaluation"] == want.summary["evaluation"]


@pytest.mark.parametrize("mode", ["one-by-one", "lockstep"])
def test_one_robot_is_todays_run_bit_for_bit(registry, mode):
    want = train(resolved(registry, 1, seed=3), registry)
    assert_same(fleet(registry, 1, mode, seed=3), want)


def test_robot_zero_has_the_runs_streams_and_every_other_robot_its_own():
    draws = [{k: g.random() for k, g in robot_streams(5, k).items()} for k in range(3)]
    assert draws[0] == {k: g.random() for k, g in slot_streams(5).items()}
    values = [v for d in draws for v in d.values()]
    assert len(set(values)) == len(values)


@pytest.mark.parametrize("components", [None, {"learner": "q-learning", "evaluator": "progress"}])
def test_four_robots_in_lockstep_give_the_one_at_a_time_records(registry, components):
    one_by_one = fleet(registry, 4, "one-by-one", components=components)
    lockstep = fleet(registry, 4, "lockstep", components=components)
    assert_same(lockstep, one_by_one)
    first = json.loads(episodes_jsonl(lockstep.episodes).splitlines()[0])
    assert first["robots"] == 4 and len(first["robot_steps"]) == 4
    assert first["steps"] == sum(first["robot_steps"]) and first["robots_reached"] == sum(first["robot_reached"])


def test_a_fleet_run_is_deterministic_for_its_seed_and_its_robots_differ(registry):
    a, b = (fleet(registry, 3, "lockstep", seed=2, episodes=2) for _ in range(2))
    assert episodes_jsonl(a.episodes) == episodes_jsonl(b.episodes)
    other = fleet(registry, 3, "lockstep", seed=4, episodes=2)
    assert episodes_jsonl(a.episodes) != episodes_jsonl(other.episodes)
    # every robot moves in its own stream: their rounds are not copies of robot 0's
    comps = build_fleet(resolved(registry, 3, overrides=["world.max_steps=30"]), registry)
    figures, _, _ = _OneByOne(comps).round(1)
    assert len({(f["path"], f["ret"]) for f in figures}) == 3


def test_the_one_learner_and_tendency_cell_see_every_robots_states(registry):
    comps = build_fleet(resolved(registry, 4, overrides=["world.max_steps=40"]), registry)
    assert all(c.learner is comps[0].learner and c.tendency is comps[0].tendency for c in comps)
    assert len({id(c.world) for c in comps}) == len({id(c.selector) for c in comps}) == 4
    seen: list[list[int]] = [[] for _ in comps]
    for k, comp in enumerate(comps):  # each robot's own record of the states it met
        encode = comp.state_editor.encode

        def noting(percept, encode=encode, k=k):
            state = encode(percept)
            seen[k].append(state)
            return state

        comp.state_editor.encode = noting
    rounds = _OneByOne(comps)
    _, stats, _ = rounds.round(1)
    everyone = {s for states in seen for s in states}
    assert stats["states_visited"] == len(everyone) > len(set(seen[0]))
    assert set(comps[0].tendency.visited) == everyone
    assert comps[0].tendency.round == 1  # one round of the cell for the four robots' episodes


def test_the_cell_notes_states_step_by_step_robot_by_robot():
    # met[j, k]: robot k's state after j steps; robot 1 ends after 1 step, robot 0 after 2
    met = np.array([[10, 20], [11, 21], [12, -1]])
    assert observed(met, np.array([2, 1])).tolist() == [10, 20, 21, 11, 12]


def test_waves_end_where_a_transition_reads_a_row_an_earlier_one_writes():
    state, next_state = np.array([1, 2, 1, 3, 4, 5]), np.array([2, 3, 4, 2, 9, 4])
    # transition 2 reads row 1, which 0 writes: a new wave; 3 reads row 2, written in the first wave
    # only; 5 reads row 4 (its s'), which 4 writes: a third wave
    assert waves(state, next_state, 10).tolist() == [2, 5, 6]
    assert waves(np.array([1]), np.array([1]), 3).tolist() == [1]


def test_neural_q_fed_by_four_robots_trains_and_replays_every_robots_transitions(registry):
    pytest.importorskip("torch")
    over = ["world.max_steps=30", "learner.warmup=40", "learner.batch_size=8"]
    data = cfg.load_config("neural-q")
    comps = build_fleet(resolved(registry, 4, overrides=over, file_data=data), registry)
    learner = comps[0].learner
    before = learner.state_dict()
    figures, _, _ = _OneByOne(comps).round(1)
    assert learner.buffer.size == sum(f["steps"] for f in figures) == 4 * 30
    assert learner.updates > 0 and any((before[k] != v).any() for k, v in learner.state_dict().items())


def test_actor_critic_fed_by_robots_runs_in_lockstep_each_robot_its_own_memory(registry):
    pytest.importorskip("torch")
    over = ["world.max_steps=30", "learner.rollout_steps=16", "learner.frames=3"]
    kw = {"overrides": over, "file_data": cfg.load_config("actor-critic"), "episodes": 2}
    lines = []
    got = train_fleet(resolved(registry, 2, **kw), registry, say=lines.append)
    assert lines == ["2 robots in lockstep: every component has a batched form"]  # even below MIN_ROBOTS
    again = fleet(registry, 2, "auto", **kw)
    assert episodes_jsonl(got.episodes) == episodes_jsonl(again.episodes)
    assert all((got.checkpoint[k] == v).all() for k, v in again.checkpoint.items())
    with pytest.raises(ConfigError, match=r"^procedure\.robots = 2: learner 'actor-critic' keeps each robot's memory"):
        fleet(registry, 2, "one-by-one", **kw)


def test_a_learner_that_cannot_be_fed_says_so(registry):
    with pytest.raises(ConfigError, match=r"^procedure\.robots = 2: learner 'apf' does not learn"):
        build_fleet(resolved(registry, 2, {"learner": "apf", "selector": "greedy"}), registry)
    with pytest.raises(ConfigError, match=r"^procedure\.robots = 2: many robots are trained by"):
        train(resolved(registry, 2), registry)
    with pytest.raises(ConfigError, match="--batch lockstep: state editor 'table1-blocked' has no batched form"):
        fleet(registry, 2, "lockstep", components={"state_editor": "table1-blocked"})


def test_the_run_command_takes_robots_and_refuses_bad_counts(tmp_path):
    args = ["run", "--episodes", "1", "-o", "world.max_steps=20", "--out", str(tmp_path)]
    r = CliRunner().invoke(cli, [*args, "--robots", "4", "--name", "f"])
    assert r.exit_code == 0, r.output
    assert "4 robots in lockstep" in r.output and "steps/s" in r.output
    lines = [json.loads(x) for x in (tmp_path / "f" / "episodes.jsonl").read_text().splitlines()]
    assert lines[0]["robots"] == 4 and lines[0]["steps"] == 80 and lines[1]["phase"] == "eval"
    r = CliRunner().invoke(cli, [*args, "--robots", "2", "--seeds", "0-1", "--name", "g"])
    assert r.exit_code == 0, r.output
    assert "2 robots one at a time: 2 robot(s), fewer than the 4 from which lockstep pays" in r.output
    assert {p.name for p in tmp_path.iterdir()} >= {"g-s0", "g-s1"}
    for bad, what in (("0", "greater than or equal to 1"), ("5000", "less than or equal to 4096")):
        r = CliRunner().invoke(cli, [*args, "--robots", bad])
        assert r.exit_code == 2 and r.output.strip() == f"error: procedure.robots: input should be {what} (got {bad})"


def test_on_a_generated_world_every_robot_draws_its_own_layouts_starts_and_goals(registry):
    data = cfg.load_config("examples/generalize.toml")
    over = ["world.max_steps=20", "world.curriculum_from=0.15"]
    comps = build_fleet(resolved(registry, 3, overrides=over, file_data=data, episodes=2), registry)
    rounds = _OneByOne(comps)
    drawn = []
    for i in (1, 2):
        for comp in comps:
            comp.world.begin_round(i, 2)
        drawn.append([(comp.world.start, comp.world.goal) for comp in comps])
        rounds.round(i)
    assert all(len(set(layouts)) == 3 for layouts in drawn)  # each robot its own start and goal
    assert drawn[0] != drawn[1]  # and a fresh one each round


def test_on_a_generated_world_four_robots_in_lockstep_give_the_one_at_a_time_records(registry):
    data = cfg.load_config("examples/generalize.toml")
    kw = {"overrides": ["world.max_steps=40"], "file_data": data, "episodes": 3}
    assert_same(fleet(registry, 4, "lockstep", **kw), fleet(registry, 4, "one-by-one", **kw))
