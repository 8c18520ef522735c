"""The paper's equations against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from opnav.core.types import Percept, Pose, StepResult, Transition
from opnav.plugins.boltzmann import Boltzmann, BoltzmannConfig, softmax
from opnav.plugins.entropy import EntropyCell, entropy
from opnav.plugins.evaluation import PaperEvaluator, PaperEvaluatorConfig
from opnav.plugins.q_learning import QLearning, QLearningConfig
from opnav.plugins.selectors import EpsilonGreedy, EpsilonGreedyConfig, Greedy
from opnav.plugins.sigmoid_q import SigmoidQ, SigmoidQConfig, gamma
from opnav.plugins.table1 import Table1, Table1Config, Table1Signed

RNG = np.random.default_rng


def percept(left=2.0, front=2.0, right=2.0, dist=3.0, bearing=0.0) -> Percept:
    return Percept(left, front, right, dist, bearing)


MOVED = StepResult(Pose(0, 0, 0), collided=False, reached=False, moved=0.1)
BLOCKED = StepResult(Pose(0, 0, 0), collided=True, reached=False, moved=0.0)

# ------------------------------------------------------------------ Table I


def test_table1_has_3125_states_and_signed_5625():
    assert Table1(Table1Config()).n_states == 3125
    assert Table1Signed(Table1Config()).n_states == 5625


@pytest.mark.parametrize(
    "d, level",
    [(0.0, 0), (0.1, 0), (0.49, 0), (0.5, 1), (1.5, 2), (2.5, 3), (3.99, 3), (4.0, 4), (5.0, 4), (9.0, 4)],
)
def test_obstacle_levels_on_each_edge(d, level):
    assert Table1(Table1Config()).levels(percept(left=d, front=d, right=d))[:3] == (level,) * 3


@pytest.mark.parametrize("d, level", [(0.0, 0), (0.5, 1), (1.99, 1), (2.0, 2), (4.0, 3), (6.0, 4), (1e9, 4)])
def test_target_levels_on_each_edge(d, level):
    assert Table1(Table1Config()).levels(percept(dist=d))[3] == level


@pytest.mark.parametrize("deg, level", [(0, 0), (29.9, 0), (30, 1), (70, 2), (100, 3), (140, 4), (180, 4)])
def test_theta_levels_lose_the_side(deg, level):
    t = Table1(Table1Config())
    assert t.levels(percept(bearing=math.radians(deg)))[4] == level
    assert t.levels(percept(bearing=-math.radians(deg)))[4] == level


@pytest.mark.parametrize("deg, level", [(0, 4), (29.9, 4), (-29.9, 4), (30, 5), (-30, 3), (140, 8), (-180, 0)])
def test_signed_theta_keeps_the_side(deg, level):
    assert Table1Signed(Table1Config()).levels(percept(bearing=math.radians(deg)))[4] == level


def test_encode_is_a_mixed_radix_number():
    t = Table1(Table1Config())
    p = percept(left=0.3, front=4.5, right=1.0, dist=7.0, bearing=math.radians(-80))
    assert t.levels(p) == (0, 4, 1, 4, 2)
    assert t.encode(p) == (((0 * 5 + 4) * 5 + 1) * 5 + 4) * 5 + 2
    assert t.describe(t.encode(p)) == {"d_left": 0, "d_front": 4, "d_right": 1, "d_target": 4, "theta": 2}


finite = st.floats(min_value=0, max_value=1e6, allow_nan=False)


@given(finite, finite, finite, finite, st.floats(min_value=-math.pi, max_value=math.pi))
def test_every_percept_maps_into_the_state_space(left, front, right, dist, bearing):
    for editor in (Table1(Table1Config()), Table1Signed(Table1Config())):
        assert 0 <= editor.encode(Percept(left, front, right, dist, bearing)) < editor.n_states


# ------------------------------------------------------------------ eq. 1


@pytest.mark.parametrize("r", [2, 5, 7])
def test_entropy_of_a_uniform_distribution_is_log2_r(r):
    assert entropy(np.full(r, 1 / r)) == pytest.approx(math.log2(r))


def test_entropy_of_a_certain_choice_is_zero_and_hand_computed_case():
    assert entropy(np.array([1.0, 0, 0, 0, 0])) == 0.0
    assert entropy(np.array([0.5, 0.25, 0.25])) == pytest.approx(1.5)


def uniform_policy(states, percepts):
    return np.full((len(states), 5), 0.2)


def test_entropy_cell_deletes_max_entropy_states_from_round_n():
    cell = EntropyCell(n_states=10, n_actions=5, prune_after=2, tolerance=1e-9)
    learned = {3: np.array([0.6, 0.1, 0.1, 0.1, 0.1])}

    def policy(states, percepts):
        return np.array([learned.get(s, np.full(5, 0.2)) for s in states])

    cell.begin_round()
    for s in (3, 4):
        cell.observe(s, percept())
    r1 = cell.end_round(policy)
    assert r1.deleted == () and r1.stats["active_states"] == 10 and r1.stats["states_at_max"] == 9
    assert r1.stats["entropy"] == pytest.approx((entropy(learned[3]) + math.log2(5)) / 2)
    cell.begin_round()
    cell.observe(3, percept())
    r2 = cell.end_round(policy)
    assert r2.deleted == (4,)  # visited but still uniform: forgotten by the learner
    assert r2.stats["active_states"] == 1  # only state 3 survives; unvisited ones are deleted too
    cell.begin_round()
    cell.observe(7, percept())  # a deleted state met again is re-admitted...
    cell.observe(8, percept())
    learned[7] = np.array([0.1, 0.6, 0.1, 0.1, 0.1])
    r3 = cell.end_round(policy)
    assert r3.deleted == (8,)  # ...and deleted again if its entropy is still maximal
    assert r3.stats["active_states"] == 2 and r3.stats["states_visited"] == 3  # counted before deletion


def test_none_tendency_never_deletes():
    cell = EntropyCell(n_states=4, n_actions=5, prune_after=None, tolerance=1e-9)
    for _ in range(10):
        cell.begin_round()
        cell.observe(0, percept())
        assert cell.end_round(uniform_policy).deleted == ()


# ------------------------------------------------------------------ eq. 2-6


def ev(**kw) -> PaperEvaluator:
    return PaperEvaluator(PaperEvaluatorConfig(**kw))


def test_case_1_far_from_obstacles_is_eq_4():
    before = percept(5, 5, 5, dist=3.0, bearing=0.5)
    after = percept(5, 5, 5, dist=2.9, bearing=-0.3)
    expected = -0.65 * (-(0.1**2)) - 0.36 * (-(0.2**2))  # closer, and turned towards the target
    assert ev().evaluate(before, after, MOVED) == pytest.approx(expected)


def test_case_2_between_d_min_and_d_max_is_eq_6():
    before = percept(1.0, 2.0, 3.0, dist=3.0)
    after = percept(1.2, 2.0, 3.0, dist=3.1)
    expected = 0.72 * 0.2**2 - 0.44 * 0.1**2  # away from the obstacle, but also from the target
    assert ev().evaluate(before, after, MOVED) == pytest.approx(expected)


def test_case_3_below_d_min_or_blocked_is_the_punishment():
    assert ev().evaluate(percept(), percept(0.1, 2, 2), MOVED) == -1.0
    assert ev().evaluate(percept(), percept(), BLOCKED) == -1.0


def test_approaching_is_rewarded_receding_punished():
    e = ev()
    closer = e.evaluate(percept(5, 5, 5, dist=3), percept(5, 5, 5, dist=2.9), MOVED)
    farther = e.evaluate(percept(5, 5, 5, dist=3), percept(5, 5, 5, dist=3.1), MOVED)
    assert closer > 0 > farther


# ------------------------------------------------------------------ eq. 7-8


def test_gamma_is_one_half_when_the_probability_does_not_change():
    assert gamma(0.2, 0.2) == 0.5


@given(st.floats(0.01, 0.99), st.floats(0.001, 0.999))
def test_gamma_exceeds_one_half_exactly_when_the_probability_rises(p_now, p_next):
    g = gamma(p_now, p_next)
    assert 1 / (1 + math.e) < g <= 1
    assert (g > 0.5) == (p_next > p_now) or p_next == p_now


def test_gamma_hand_computed():
    assert gamma(0.2, 0.3) == pytest.approx(1 / (1 + math.exp(-0.5)))


class FixedT(Boltzmann):
    """Boltzmann at a fixed temperature, to hand-compute eq. 8."""

    def __init__(self, temperature: float) -> None:
        super().__init__(BoltzmannConfig(t0=temperature, phi=1e9), RNG(0))


def test_sigmoid_q_update_by_hand():
    core = SigmoidQ(2, 5, SigmoidQConfig(eta=0.14))
    core.q[1] = [0.0, 0.5, 0.0, 0.0, 0.0]
    sel = FixedT(1.0)
    t = Transition(0, percept(), 2, 0.3, 1, percept(), False)
    target = 0.3 + 0.14 * 0.5
    p_now = 0.2
    row = np.zeros(5)
    row[2] = 0.5 * target
    p_next = softmax(row, 1.0)[2]
    g = 1 / (1 + math.exp((p_now - p_next) / p_now))
    dq = core.update(t, sel)
    assert core.q[0, 2] == pytest.approx(g * target) and dq == pytest.approx(g * target)
    assert g > 0.5  # the update raised the pair's probability


def test_sigmoid_q_solve_finds_the_fixed_point():
    core = SigmoidQ(2, 5, SigmoidQConfig(p_next="solve"))
    sel = FixedT(0.5)
    target = 0.8
    g = core.rate(0, 1, target, sel)
    row = np.zeros(5)
    row[1] = g * target
    assert g == pytest.approx(gamma(0.2, softmax(row, 0.5)[1]), abs=1e-7)


def test_terminal_transitions_do_not_bootstrap():
    core = QLearning(2, 5, QLearningConfig(alpha=1.0))
    core.q[1] = 10.0
    core.update(Transition(0, percept(), 0, 0.5, 1, percept(), True), FixedT(1.0))
    assert core.q[0, 0] == 0.5


def test_q_learning_constant_rate():
    core = QLearning(2, 5, QLearningConfig(alpha=0.5, eta=0.14))
    core.q[1, 3] = 1.0
    assert core.update(Transition(0, percept(), 4, -1.0, 1, percept(), False), FixedT(1.0)) == pytest.approx(0.5 * 0.86)


def test_forget_and_checkpoint_shape_check():
    core = SigmoidQ(3, 5, SigmoidQConfig(q_init=0.25))
    core.q[1] = 7
    core.forget(1)
    assert (core.q[1] == 0.25).all()
    with pytest.raises(ValueError, match="shape"):
        core.load_state_dict({"q": np.zeros((2, 5))})


# ------------------------------------------------------------------ eq. 9


def test_boltzmann_tends_to_argmax_as_t_goes_to_zero_and_to_uniform_as_t_grows():
    q = np.array([0.1, 0.3, 0.2, 0.0, -1.0])
    assert softmax(q, 1e-6) == pytest.approx([0, 1, 0, 0, 0])
    assert softmax(q, 1e6) == pytest.approx(np.full(5, 0.2), abs=1e-6)


def test_boltzmann_does_not_overflow():
    p = softmax(np.array([1e6, 0.0, -1e6, 1e6, 5.0]), 1e-3)
    assert np.isfinite(p).all() and p == pytest.approx([0.5, 0, 0, 0.5, 0])
    assert softmax(np.full((3, 5), 1e-300), 1.0) == pytest.approx(np.full((3, 5), 0.2))


def test_annealing_schedule_counts_selections():
    sel = Boltzmann(BoltzmannConfig(t0=2.0, phi=2.0, t_min=0.1), RNG(0))
    temps = []
    for _ in range(500):
        sel.select(np.zeros(5))
        temps.append(sel.temperature)
    assert temps[0] == 2.0 and temps[3] == pytest.approx(2.0 * 4**-0.5)
    assert temps[-1] == 0.1  # the floor: 2 * 500^-0.5 = 0.089


def test_boltzmann_draws_follow_the_probabilities():
    sel = Boltzmann(BoltzmannConfig(t0=0.5, phi=1e9), RNG(1))
    q = np.array([0.0, 0.5, 0.0, 0.0, 0.2])
    counts = np.bincount([sel.select(q) for _ in range(20000)], minlength=5) / 20000
    assert counts == pytest.approx(softmax(q, 0.5), abs=0.015)


def test_greedy_breaks_ties_at_random_and_epsilon_greedy_explores():
    g = Greedy(RNG(0))
    picks = {g.select(np.array([1.0, 0, 1.0, 0, 0])) for _ in range(50)}
    assert picks == {0, 2}
    e = EpsilonGreedy(EpsilonGreedyConfig(epsilon=0.5, decay=0.5, epsilon_min=0.1), RNG(0))
    assert e.probabilities(np.array([0, 1.0, 0, 0, 0])) == pytest.approx([0.1, 0.6, 0.1, 0.1, 0.1])
    for _ in range(10):
        e.select(np.zeros(5))
    assert e.epsilon == 0.1


def test_progress_evaluator():
    from opnav.plugins.evaluation import ProgressConfig, ProgressEvaluator

    e = ProgressEvaluator(ProgressConfig(k=2.0, goal_reward=1.0))
    assert e.evaluate(percept(dist=3.0), percept(dist=2.9), MOVED) == pytest.approx(0.2)
    reached = StepResult(Pose(0, 0, 0), collided=False, reached=True, moved=0.1)
    assert e.evaluate(percept(dist=0.4), percept(dist=0.3), reached) == pytest.approx(1.2)
    assert e.evaluate(percept(), percept(), BLOCKED) == -1.0


def test_the_turn_the_percepts_imply_is_the_arenas_turn():
    from opnav.plugins.arena import Arena, ArenaConfig
    from opnav.plugins.evaluation import implied_turn

    w = Arena.from_config(ArenaConfig())

    def seen(pose):  # the target's distance and bearing, as the sonar reports them
        gx, gy = w.goal
        bearing = math.remainder(math.atan2(gy - pose.y, gx - pose.x) - pose.heading, 2 * math.pi)
        return percept(dist=math.hypot(gx - pose.x, gy - pose.y), bearing=bearing)

    pose = w.reset()
    for action in [0, 1, 2, 3, 4, 4, 0, 1]:
        result = w.step(action)
        assert not result.collided
        got = implied_turn(seen(pose), seen(result.pose), result.moved)
        assert got == pytest.approx(w.actions[action], abs=1e-12)
        pose = result.pose


def test_progress_turn_cost_takes_its_share_per_radian_turned():
    from opnav.plugins.evaluation import ProgressConfig, ProgressEvaluator

    plain = ProgressEvaluator(ProgressConfig(k=1.0))
    costly = ProgressEvaluator(ProgressConfig(k=1.0, turn_cost=0.05))
    turn = math.radians(30)  # the robot turned 30 degrees left, then stepped 0.1 m towards the target
    before, after = percept(dist=3.0, bearing=turn), percept(dist=2.9, bearing=0.0)
    assert costly.evaluate(before, after, MOVED) == pytest.approx(plain.evaluate(before, after, MOVED) - 0.05 * turn)
    straight = percept(dist=3.0), percept(dist=2.9)
    assert costly.evaluate(*straight, MOVED) == pytest.approx(plain.evaluate(*straight, MOVED))
    assert costly.evaluate(percept(), percept(), BLOCKED) == -1.0


def test_route_evaluator_pays_progress_along_the_oracles_route_not_towards_the_goal():
    from opnav.plugins.evaluation import ProgressConfig, RouteEvaluator
    from opnav.plugins.generated import GeneratedConfig, GeneratedWorld

    w = GeneratedWorld(GeneratedConfig(scenario="maze", size=(9.0, 7.0), min_start_goal=4.0), RNG(2))
    e = RouteEvaluator(ProgressConfig(k=2.0, goal_reward=1.0), w)
    e.begin_episode()
    route, length = np.array(w.oracle_route().path), w.oracle_route().length
    assert e.remaining(*route[0]) == pytest.approx(length)

    def moved_to(point, heading, reached=False):
        return StepResult(Pose(*point, heading), collided=False, reached=reached, moved=0.1)

    # 0.1 m along the route's first leg: 0.2 earned, whatever the straight line to the goal says
    leg = route[1] - route[0]
    heading = math.atan2(leg[1], leg[0])
    there = route[0] + 0.1 * leg / np.linalg.norm(leg)
    assert e.evaluate(percept(), percept(), moved_to(there, heading)) == pytest.approx(0.2)
    assert e.evaluate(percept(), percept(), moved_to(route[0], heading + math.pi)) == pytest.approx(-0.2)
    assert e.evaluate(percept(), percept(), BLOCKED._replace(pose=Pose(*there, 0.0))) == -1.0
    assert e.evaluate(percept(0.05, 2, 2), percept(0.05, 2, 2), moved_to(there, heading)) == -1.0
    last = route[-1] - route[-2]
    heading = math.atan2(last[1], last[0])
    arrive = moved_to(route[-1], heading, reached=True)
    assert e.evaluate(percept(), percept(), arrive) == pytest.approx(2.0 * 0.1 + 1.0)


def test_case_by_before_and_theta_in_degrees():
    before = percept(5, 5, 5, dist=3.0, bearing=0.5)
    after = percept(4.0, 5, 5, dist=2.9, bearing=0.4)
    # after the move an obstacle is within range (case 2); before it, none was (case 1)
    assert ev().evaluate(before, after, MOVED) == pytest.approx(0.72 * -1.0 - 0.44 * -(0.1**2))
    deg = math.degrees(-0.1)
    assert ev(case_by="before", theta_unit="deg").evaluate(before, after, MOVED) == pytest.approx(
        -0.65 * -(0.1**2) - 0.36 * -(deg**2)
    )


@given(
    st.lists(st.floats(-50, 50), min_size=2, max_size=7),
    st.integers(0, 6),
    st.floats(-60, 60),
    st.floats(0.01, 5.0),
)
def test_boltzmann_probability_after_one_change_is_the_uncached_one_bit_for_bit(row, action, new, t0):
    """Eq. 8 asks for p(t) of the row just selected from and p(t+1) of it with one value
    changed: the cached weights must give exactly the floats a fresh selector computes."""
    action %= len(row)
    cached, fresh = (Boltzmann(BoltzmannConfig(t0=t0, phi=1e9), RNG(0)) for _ in range(2))
    cached.select(np.array(row))
    fresh.temperature = cached.temperature
    changed = [*row]
    changed[action] = new
    for values in (row, changed, [*row[:-1], row[-1] + 1.0]):
        assert cached.probability(values, action) == fresh.probability(values, action)


def test_observe_all_is_observe_of_each_state_in_order():
    from opnav.plugins.entropy import EntropyCell

    one, bulk = EntropyCell(10, 5, 1, 1e-9), EntropyCell(10, 5, 1, 1e-9)
    for cell in (one, bulk):
        cell.deleted = {3, 4}
        cell.begin_round()
    for s in (5, 3, 7, 5):
        one.observe(s, None)
    bulk.observe_all([5, 3, 7, 5])
    assert list(one.visited.items()) == list(bulk.visited.items())
    assert (one.this_round, one.deleted) == (bulk.this_round, bulk.deleted)


def test_tabular_values_of_many_states_are_their_rows():
    from opnav.plugins.q_learning import QLearning, QLearningConfig

    core = QLearning(6, 5, QLearningConfig())
    core.q[:] = np.arange(30.0).reshape(6, 5)
    np.testing.assert_array_equal(core.values_of([4, 1, 4], [None] * 3), core.q[[4, 1, 4]])
    assert core.values_of([], []).shape == (0, 5)
