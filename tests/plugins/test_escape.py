"""`sample-escape`: eq. 9's draw between escapes, and a straight run out of a loop that
confines the robot (opnav/plugins/selectors.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from opnav.core import config as cfg
from opnav.core.config import ConfigError
from opnav.core.types import Percept, Pose, StepResult
from opnav.plugins.drive import moves_of, paper_moves, unicycle
from opnav.plugins.selectors import (
    EscapeConfig,
    LookaheadEscape,
    LookaheadEscapeConfig,
    Sample,
    SampleEscape,
    Shield,
    ShieldedEscape,
    ShieldedEscapeConfig,
)

TURNS = tuple(math.radians(t) for t in (30, 10, 0, -10, -30))
VALUES = np.array([0.3, -0.2, 0.1, 0.4, -1.0])


def _escape(**options) -> SampleEscape:
    return SampleEscape(EscapeConfig(**options), paper_moves(TURNS, 0.1), np.random.default_rng(3))


def _step(sel: SampleEscape, x: float, collided: bool = False) -> int:
    action = sel.select(VALUES)
    sel.after_step(action, StepResult(Pose(x, 0.0, 0.0), collided, False, 0.0 if collided else 0.1))
    return action


def test_a_robot_that_moves_on_draws_as_sample_does() -> None:
    """Never confined, it is eq. 9 at its temperature: at T = 1 `sample`'s very draws."""
    sel, ref = _escape(temperature=1.0), Sample(np.random.default_rng(3))
    drawn = [_step(sel, 0.1 * i) for i in range(200)]
    assert drawn == [ref.select(VALUES) for _ in range(200)]
    assert sel.escapes == 0


def test_a_confined_robot_runs_straight_and_turns_one_way_at_each_blocked_move() -> None:
    sel = _escape(window=20, radius=0.5, escape_steps=6)
    taken = [_step(sel, 0.0) for _ in range(20)]  # 20 positions at one spot: confined at step 20
    assert sel.escapes == 0
    escape = [_step(sel, 0.0, collided=i in (1, 2)) for i in range(6)]
    assert sel.escapes == 1
    side = escape[2]
    assert side in (0, 4), "the widest turn"
    assert escape == [2, 2, side, side, 2, 2], "straight; after a blocked move the drawn side, then straight again"
    assert len(taken) == 20 and len(sel.positions) == 1, "the escape's end forgets the positions before its last move"
    _step(sel, 0.0)
    assert sel.left == 0 and sel.escapes == 1, "a new escape waits for a full window again"


def test_the_watch_looks_every_ten_steps_and_a_new_episode_forgets() -> None:
    sel = _escape(window=15, escape_steps=3)
    for _ in range(15):
        _step(sel, 0.0)
    sel.select(VALUES)  # step 15: no look
    assert sel.escapes == 0
    sel.begin_episode()
    assert len(sel.positions) == 0 and sel.left == 0 and sel.steps == 0


def test_a_robot_that_leaves_the_radius_is_not_confined() -> None:
    sel = _escape(window=20, radius=0.5)
    for i in range(60):
        _step(sel, 0.1 * i)  # each window of 20 positions spans 1.9 m: 0.95 m from its centroid
    assert sel.escapes == 0
    assert sel.report()["escapes"] == 0 and sel.report()["temperature"] == 0.5


@pytest.mark.parametrize("bad", ["selector.window=1", "selector.escape_steps=0", "selector.temperature=0"])
def test_options_are_checked(bad: str, registry) -> None:
    with pytest.raises(ConfigError, match=bad.split("=")[0]):
        cfg.resolve(cfg.compose(None, {"selector": "sample-escape"}, [bad], seed=0), registry)


# ------------------------------------------------------------ sample-escape-shielded


class _Sonar:
    """A ring of 16 beams (the sonar's directions) reading given ranges."""

    angles = np.radians(np.arange(16) * 22.5)
    max_range = 5.0


class _World:
    actions = TURNS
    step_length = 0.1
    robot_radius = 0.25


def _percept(ranges: dict[int, float]) -> Percept:
    rho = [_Sonar.max_range] * 16
    for beam, r in ranges.items():
        rho[beam] = r
    return Percept(min(rho), min(rho), min(rho), 10.0, 0.0, tuple(rho))


def _shielded(**options) -> ShieldedEscape:
    return ShieldedEscape(ShieldedEscapeConfig(**options), _World(), _Sonar(), np.random.default_rng(3))


def test_the_shield_measures_each_moves_swept_disc_against_the_sensed_points() -> None:
    shield = Shield(_World(), _Sonar(), 0.05)
    assert np.isinf(shield.clearances(_percept({}))).all(), "nothing sensed: every move is clear"
    ahead = shield.clearances(_percept({0: 0.3}))  # a point 0.55 m ahead of the centre
    assert ahead[2] == pytest.approx(0.55 - 0.1 - 0.25), "straight: the point is 0.45 m from the swept segment's end"
    assert ahead[0] > ahead[1] > ahead[2] and ahead[4] == pytest.approx(ahead[0]), "turns sweep away from it"
    side = shield.clearances(_percept({4: 0.02}))  # a wall beside the robot, to the left
    assert side[2] == pytest.approx(0.02), "a straight move keeps a side wall's distance"


def test_with_every_move_safe_it_draws_as_sample_escape_does() -> None:
    sel, ref = _shielded(), _escape()
    clear = _percept({8: 1.0})  # something behind the robot only
    drawn = []
    for i in range(100):
        sel.perceive(clear)
        drawn.append(_step(sel, 0.1 * i))
    assert drawn == [_step(ref, 0.1 * i) for i in range(100)]
    assert sel.shielded == 0


def test_an_unsafe_move_is_never_drawn_while_another_is_safe() -> None:
    sel = _shielded(temperature=1.0)
    wall = _percept({0: 0.14})  # 0.39 m ahead: straight and the 10-degree turns come within 0.05 m
    unsafe = {a for a, c in enumerate(sel.shield.clearances(wall)) if c <= 0.05}
    assert unsafe == {1, 2, 3}
    for i in range(200):
        sel.perceive(wall)
        assert _step(sel, 0.1 * i) not in unsafe
    assert sel.shielded == 200 and sel.report()["shielded"] == 200


def test_with_no_safe_move_it_draws_among_all() -> None:
    sel = _shielded(temperature=1.0)
    boxed = _percept(dict.fromkeys(range(16), 0.1))
    seen = set()
    for i in range(200):
        sel.perceive(boxed)
        seen.add(_step(sel, 0.1 * i))
    assert seen == set(range(5)) and sel.shielded == 0


def test_the_shielded_escape_turns_before_it_bumps() -> None:
    sel = _shielded(window=20, radius=0.5, escape_steps=6)
    open_ahead, wall = _percept({8: 1.0}), _percept({0: 0.1})
    for _ in range(20):
        sel.perceive(open_ahead)
        _step(sel, 0.0)
    moves = []
    for i, percept in enumerate([open_ahead, wall, wall, open_ahead, open_ahead, open_ahead]):
        sel.perceive(percept)
        moves.append(_step(sel, 0.0, collided=i == 4))
    side = moves[1]
    assert sel.escapes == 1 and side in (0, 4)
    assert moves == [2, side, side, 2, 2, side], "a wall sensed ahead, or a blocked move: the drawn side"


def test_the_deployment_runs_through_the_stepper(registry) -> None:
    """The stepper tells the selector each percept before it selects (`perceive`)."""
    from opnav.core.runner import build, deployed_episode

    resolved = cfg.resolve(
        cfg.compose(None, {}, ["procedure.deploy=sample-escape-shielded", "world.max_steps=200"], seed=0), registry
    )
    comp = build(resolved, registry)
    seen = []
    perceive = comp.evaluation_selector.perceive
    comp.evaluation_selector.perceive = lambda p: (seen.append(p), perceive(p))[1]  # type: ignore[method-assign]
    episode = deployed_episode(comp, resolved.run.procedure)
    assert len(seen) == episode.stats.steps > 0


# ------------------------------------------------------------ sample-escape-lookahead


class _Moving(_World):
    """A world whose robot stands where the test puts it (`pose`)."""

    def __init__(self) -> None:
        self.pose = Pose(0.0, 0.0, 0.0)


def _wall_ahead(x: float) -> Percept:
    """The 16 beams' readings of a wall across the robot's front, `x` m from its centre."""
    rho = {}
    for beam, angle in enumerate(_Sonar.angles):
        if math.cos(angle) > 1e-9:
            rho[beam] = x / math.cos(angle) - _World.robot_radius
    return _percept({b: r for b, r in rho.items() if r < _Sonar.max_range})


def test_the_shield_remembers_a_point_no_beam_sees_any_more() -> None:
    world = _Moving()
    remembering, plain = Shield(world, _Sonar(), 0.05, memory=3), Shield(world, _Sonar(), 0.05)
    remembering.clearances(_percept({0: 0.14}), world.pose)  # 0.39 m ahead of the robot at the origin
    turned = Pose(0.0, 0.0, math.pi / 2)  # it turned left: the point is now 0.39 m to its right
    recalled = remembering.clearances(_percept({}), turned)
    assert recalled == pytest.approx(plain.clearances(_percept({12: 0.14}))), "as if a beam read it to the right"
    for _ in range(2):
        remembering.clearances(_percept({}), turned)
    assert np.isinf(remembering.clearances(_percept({}), turned)).all(), "forgotten after `memory` percepts"
    remembering.clearances(_percept({0: 0.14}), world.pose)
    remembering.forget()
    assert np.isinf(remembering.clearances(_percept({}), world.pose)).all(), "a new episode remembers nothing"


def test_looking_ahead_a_move_into_a_pocket_is_unsafe() -> None:
    """A wall 0.45 m ahead: every move clears it for one step, but only the widest turns leave
    room to turn away from it without a bump (straight then 30 and 60 degrees still reaches
    0.24 m ahead, the 30-degree turn then 60 and 90 degrees 0.14 m)."""
    wall = _wall_ahead(0.45)
    one = Shield(_World(), _Sonar(), 0.05).clearances(wall)
    assert (one > 0.05).all()
    three = Shield(_World(), _Sonar(), 0.05, depth=3).clearances(wall)
    assert {a for a, c in enumerate(three) if c > 0.05} == {0, 4}
    assert three[2] < 0 and three[0] == pytest.approx(three[4])


def test_where_no_move_can_continue_the_shield_gives_each_moves_own() -> None:
    boxed = _percept(dict.fromkeys(range(16), 0.2))  # 0.45 m all round: no way to continue three moves
    one, three = Shield(_World(), _Sonar(), 0.05), Shield(_World(), _Sonar(), 0.05, depth=3)
    assert three.clearances(boxed) == pytest.approx(one.clearances(boxed))


def _lookahead(**options) -> LookaheadEscape:
    return LookaheadEscape(LookaheadEscapeConfig(**options), _Moving(), _Sonar(), np.random.default_rng(3))


def test_the_lookahead_escape_turns_before_the_wall() -> None:
    sel = _lookahead(window=20, radius=0.5, escape_steps=6, memory=0, depth=1)
    open_ahead = _percept({8: 1.0})
    for _ in range(20):
        sel.perceive(open_ahead)
        _step(sel, 0.0)
    moves = [_step(sel, 0.0)]  # the escape starts, open ahead: straight
    side = sel.side
    assert sel.escapes == 1 and side in (0, 4)
    # only the moves turning away from the side are safe: of them, the one turned least away
    # (farthest to the side); boxed in: the side move (a bump turns the robot in place)
    away = np.array([0.3, 0.3, 0.0, 0.0, 0.0]) if side == 4 else np.array([0.0, 0.0, 0.0, 0.3, 0.3])
    corridor = _percept({4: 0.1, 12: 0.1})  # walls 0.35 m to each side: a wall beside does not turn it
    for percept in [corridor, _wall_ahead(0.8), _wall_ahead(0.7), away, _percept(dict.fromkeys(range(16), 0.05))]:
        if isinstance(percept, np.ndarray):
            sel.clear = percept
        else:
            sel.perceive(percept)
        moves.append(_step(sel, 0.0))
    assert moves == [2, 2, 2, side, 1 if side == 4 else 3, side], "a run 0.35 m longer safe: on; else the side"


@pytest.mark.parametrize(
    "bad", ["selector.depth=0", "selector.depth=5", "selector.memory=-1", "selector.run_ahead=-0.1"]
)
def test_lookahead_options_are_checked(bad: str, registry) -> None:
    with pytest.raises(ConfigError, match=bad.split("=")[0]):
        cfg.resolve(cfg.compose(None, {"selector": "sample-escape-lookahead"}, [bad], seed=0), registry)


def test_the_lookahead_deployment_reads_the_pose_through_the_stepper(registry) -> None:
    from opnav.core.runner import build, deployed_episode

    resolved = cfg.resolve(
        cfg.compose(None, {}, ["procedure.deploy=sample-escape-lookahead", "world.max_steps=200"], seed=0), registry
    )
    comp = build(resolved, registry)
    selector = comp.evaluation_selector
    episode = deployed_episode(comp, resolved.run.procedure)
    assert episode.stats.steps > 0 and len(selector.shield.remembered) == min(episode.stats.steps, 20)


# ------------------------------------------------------------ on a differential drive

#: dwa's kind of command set: (0, 0) among them, as examples/dwa.toml's.
COMMANDS = [[v, w] for v in (0.0, 0.25, 0.5) for w in (-90.0, 0.0, 90.0)]


DIFF = ["world.drive=diff", "world.period=0.1", "world.max_speed=0.5", "world.max_turn_rate_deg=90"]


def _diff_world(registry, *options: str):
    from opnav.core.runner import build

    resolved = cfg.resolve(cfg.compose(None, {}, [*DIFF, f"world.commands={COMMANDS}", *options], seed=0), registry)
    return resolved, build(resolved, registry)


def test_a_differential_drives_moves_are_its_commands_arcs(registry) -> None:
    _, comp = _diff_world(registry)
    moves = moves_of(comp.world)
    for move, (v, w) in zip(moves, COMMANDS, strict=True):
        x, y, turn = unicycle(0.0, 0.0, 0.0, v, math.radians(w), 0.1)
        assert move.turn == pytest.approx(turn)
        assert (move.advance * math.cos(move.direction), move.advance * math.sin(move.direction)) == pytest.approx(
            (x, y)
        )
    assert moves[1].advance == 0.0, "(0, 0) stands"
    comp.world.close()


def test_on_a_differential_drive_the_escape_drives_and_turns_in_place(registry) -> None:
    """The straightest command that advances most, not (0, 0), which would stand for the
    whole escape; the widest turns that advance least, (0, +-90 deg/s): a turn in place."""
    _, comp = _diff_world(registry)
    sel = SampleEscape(EscapeConfig(), moves_of(comp.world), np.random.default_rng(0))
    assert COMMANDS[sel.straight] == [0.5, 0.0]
    assert [COMMANDS[a] for a in sel.sides] == [[0.0, -90.0], [0.0, 90.0]]
    comp.world.close()


def test_the_shield_sweeps_a_differential_drives_chord(registry) -> None:
    """A point 0.3 m beyond the rim, ahead: the fastest straight command's 0.05 m chord comes
    0.05 m nearer it; standing and turning in place sweep nothing."""
    _, comp = _diff_world(registry)
    clear = Shield(comp.world, _Sonar(), 0.05).clearances(_percept({0: 0.3}))
    assert clear[7] == pytest.approx(0.25), "(0.5 m/s, 0) for 0.1 s"
    assert clear[0] == clear[1] == clear[2] == pytest.approx(0.3), "v = 0: the robot stays where it is"
    comp.world.close()


def test_the_lookahead_deployment_runs_on_a_differential_drive(registry) -> None:
    from opnav.core.runner import deployed_episode

    resolved, comp = _diff_world(registry, "world.max_steps=300", "procedure.deploy=sample-escape-lookahead")
    episode = deployed_episode(comp, resolved.run.procedure)
    assert episode.stats.steps > 0 and comp.evaluation_selector.shield.moves == moves_of(comp.world)
    comp.world.close()
