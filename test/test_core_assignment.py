"""Tests for swarm_core.assignment (paper Eqs. 10-12) and optimal matching."""

import itertools

import numpy as np
import pytest
import shapely
from hypothesis import given, settings, strategies as st

from swarm_core import assignment
from swarm_core.errors import ConfigError
from swarm_core.packing import triangle_centroids
from swarm_core.params import MATCHING_RULES, Params

R_C, N_SUB = 8.5, 49


def rect(w, h, c=(0.0, 0.0)):
    return np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]]) + c


def hexagon(r, c=(0.0, 0.0), rot=0.0):
    a = rot + np.arange(6) * np.pi / 3
    return np.column_stack([np.cos(a), np.sin(a)]) * r + c


def test_segment_index_quadrants_ccw_from_plus_x():
    c = np.array([1.0, 1.0])
    pts = c + np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [0, 0]], float)
    assert assignment.segment_index(pts, c).tolist() == [1, 1, 2, 2, 3, 3, 4, 4, 1]


def test_table1_rectangle_gives_opposite_segments_farthest_first():
    c = np.array([20.0, 30.0])
    a = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), 10)
    assert a.goals.shape == (10, 2)
    assert a.chosen_segments == (1, 3)
    assert a.goal_segments.tolist() == [1] * 5 + [3] * 5
    assert sum(a.segment_counts) == int(a.in_footprint.sum())
    # goals are the farthest centroids of their segments, in non-increasing distance
    for s in (1, 3):
        rows = np.flatnonzero(a.goal_segments == s)
        d = np.linalg.norm(a.goals[rows] - c, axis=1)
        assert np.all(np.diff(d) <= 1e-12)
        pool = a.centroids[a.in_footprint & (assignment.segment_index(a.centroids, c) == s)]
        rest = np.linalg.norm(pool - c, axis=1)
        assert np.sum(rest > d.min() + 1e-9) <= len(rows)


def test_two_largest_may_pick_neighbours():
    # an object mostly in the upper half: S1 and S2 have the most centroids
    c = np.zeros(2)
    fp = np.array([[-5.0, -1.0], [5.0, -1.0], [5.0, 5.0], [-5.0, 5.0]])
    lit = assignment.assign_goals(c, R_C, N_SUB, fp, 10, segment_pair="two_largest")
    opp = assignment.assign_goals(c, R_C, N_SUB, fp, 10, segment_pair="opposite_max_min")
    assert set(lit.chosen_segments) == {1, 2}
    assert set(opp.chosen_segments) in ({1, 3}, {2, 4})


def test_choose_segment_pair_rules_and_ties():
    f = assignment.choose_segment_pair
    assert f((5, 5, 5, 5)) == (1, 3)
    assert f((1, 9, 2, 8)) == (2, 4)
    assert f((9, 0, 3, 0)) == (1, 3)
    assert f((3, 9, 9, 1), "opposite_max_min") == (3, 1)  # larger Delta first
    assert f((3, 9, 9, 1), "two_largest") == (2, 3)
    assert f((4, 4, 4, 4), "two_largest") == (1, 2)
    with pytest.raises(ConfigError):
        f((1, 1, 1, 1), "nearest")


def test_odd_n_extra_agent_in_first_segment():
    a = assignment.assign_goals([0, 0], R_C, N_SUB, rect(10, 6), 7)
    first, second = a.chosen_segments
    assert np.count_nonzero(a.goal_segments == first) == 4
    assert np.count_nonzero(a.goal_segments == second) == 3
    one = assignment.assign_goals([0, 0], R_C, N_SUB, rect(10, 6), 1)
    assert one.goals.shape == (1, 2)


def test_too_many_agents_is_config_error():
    small = rect(1.0, 1.0)
    with pytest.raises(ConfigError) as err:
        assignment.assign_goals([0, 0], R_C, 10, small, 10)
    assert err.value.field == "n_agents"
    assert "only" in err.value.reason and "fewer agents" in err.value.fix


def test_matching_requires_starts_and_known_rule():
    with pytest.raises(ConfigError):
        assignment.assign_goals([0, 0], R_C, N_SUB, rect(10, 6), 10, matching="total")
    with pytest.raises(ConfigError):
        assignment.assign_goals([0, 0], R_C, N_SUB, rect(10, 6), 10, matching="greedy")
    with pytest.raises(ConfigError):
        assignment.assign_goals([0, 0], R_C, N_SUB, rect(10, 6), 4, matching="total", start_positions=np.zeros((3, 2)))
    for rule in assignment.OPTIMAL_CRITERIA:
        with pytest.raises(ConfigError) as err:
            assignment.assign_goals([0, 0], R_C, N_SUB, rect(10, 6), 4, matching=rule)
        assert err.value.field == "matching" and "start positions" in err.value.reason
    with pytest.raises(ConfigError) as err:
        assignment.optimal_matching(np.zeros((2, 2)), np.ones((2, 2)), "index")
    assert err.value.field == "matching"


def test_self_crossing_footprint_rejected():
    bow = np.array([[0, 0], [2, 2], [2, 0], [0, 2]], float)
    with pytest.raises(ConfigError):
        assignment.assign_goals([0, 0], R_C, N_SUB, bow, 4)


footprints = st.one_of(
    st.tuples(st.just("rect"), st.floats(3.0, 11.0), st.floats(3.0, 11.0), st.just(0.0)),
    st.tuples(st.just("hex"), st.floats(2.5, 6.0), st.just(0.0), st.floats(0.0, np.pi)),
)


@settings(max_examples=40, deadline=None)
@given(st.floats(-500, 500), st.floats(-500, 500), footprints, st.integers(1, 40),
       st.sampled_from(["opposite_max_min", "two_largest"]))
def test_assignment_properties(x, y, shape, n_agents, rule):
    c = np.array([x, y])
    kind, a1, a2, rot = shape
    fp = rect(a1, a2, c) if kind == "rect" else hexagon(a1, c, rot)
    try:
        a = assignment.assign_goals(c, R_C, 20, fp, n_agents, segment_pair=rule)
    except ConfigError as err:
        assert err.field == "n_agents"
        counts = [int(np.count_nonzero(shapely.contains_xy(shapely.Polygon(fp), *triangle_centroids(c, R_C, 20).T)
                                       & (assignment.segment_index(triangle_centroids(c, R_C, 20), c) == s)))
                  for s in range(1, 5)]
        first, second = assignment.choose_segment_pair(tuple(counts), rule)
        assert counts[first - 1] < (n_agents + 1) // 2 or counts[second - 1] < n_agents // 2
        return
    assert a.goals.shape == (n_agents, 2)
    assert len({tuple(g) for g in a.goals}) == n_agents  # distinct
    assert shapely.contains_xy(shapely.Polygon(fp), a.goals[:, 0], a.goals[:, 1]).all()  # under the object
    assert set(a.goal_segments.tolist()) <= set(a.chosen_segments)
    assert np.array_equal(assignment.segment_index(a.goals, c), a.goal_segments)
    first, second = a.chosen_segments
    assert np.count_nonzero(a.goal_segments == first) == (n_agents + 1) // 2
    assert np.count_nonzero(a.goal_segments == second) == n_agents // 2
    again = assignment.assign_goals(c, R_C, 20, fp, n_agents, segment_pair=rule)
    assert np.array_equal(again.goals, a.goals) and again.chosen_segments == a.chosen_segments


def test_order_is_translation_invariant():
    a = assignment.assign_goals([0, 0], R_C, N_SUB, hexagon(5.0), 10)
    b = assignment.assign_goals([123.4, -56.7], R_C, N_SUB, hexagon(5.0, (123.4, -56.7)), 10)
    assert np.allclose(b.goals - [123.4, -56.7], a.goals, atol=1e-9)


def _brute_bottleneck(start, goals):
    best = None
    for perm in itertools.permutations(range(len(goals))):
        d = np.linalg.norm(start - goals[list(perm)], axis=1)
        key = (d.max(), d.sum())
        best = key if best is None or key < best else best
    return best


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 1_000_000), st.integers(2, 12))
def test_optimal_matching_never_worse_than_index(seed, n_agents):
    rng = np.random.default_rng(seed)
    c = rng.uniform(-50, 50, 2)
    start = c + rng.uniform(-15, 15, (n_agents, 2))
    idx = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), n_agents)
    tot = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), n_agents, matching="total", start_positions=start)
    bot = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), n_agents, matching="bottleneck",
                                  start_positions=start)
    # same goal set, reordered
    for other in (tot, bot):
        assert sorted(map(tuple, other.goals)) == sorted(map(tuple, idx.goals))
        assert np.array_equal(assignment.segment_index(other.goals, c), other.goal_segments)
    ci, ct, cb = (assignment.matching_cost(start, a.goals) for a in (idx, tot, bot))
    assert ct[0] <= ci[0] + 1e-9 and ct[0] <= cb[0] + 1e-9
    assert cb[1] <= ci[1] + 1e-9 and cb[1] <= ct[1] + 1e-9
    if n_agents <= 7:
        ref_max, ref_sum = _brute_bottleneck(start, idx.goals)
        assert cb[1] == pytest.approx(ref_max) and cb[0] == pytest.approx(ref_sum)


#: What each matching minimises over the permutations of the Eq. 11-12 goal set, as a sort key of
#: the start-to-goal distances d (m); "index" minimises nothing (it keeps the Eq. 11-12 order).
_CRITERION = {
    "total": lambda d: (d.sum(),),
    "bottleneck": lambda d: (d.max(), d.sum()),
    "squared": lambda d: (float(np.sum(d * d)),),
}


def test_every_matching_rule_has_a_criterion_and_squared_is_the_default():
    assert set(MATCHING_RULES) == {"index"} | set(_CRITERION)
    assert set(assignment.OPTIMAL_CRITERIA) == set(_CRITERION)
    assert Params().matching == "squared"


@pytest.mark.parametrize("matching", MATCHING_RULES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_matching_through_assign_goals(matching, seed):
    """Each rule of MATCHING_RULES runs through assign_goals, keeps the Eq. 11-12 goal set and is
    optimal for its criterion among all permutations (brute force, N = 6)."""
    n_agents = 6
    rng = np.random.default_rng(seed)
    c = rng.uniform(-50, 50, 2)
    start = c + rng.uniform(-15, 15, (n_agents, 2))
    index = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), n_agents)
    a = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), n_agents, matching=matching, start_positions=start)
    assert a.matching == matching
    assert sorted(map(tuple, a.goals)) == sorted(map(tuple, index.goals))
    assert np.array_equal(assignment.segment_index(a.goals, c), a.goal_segments)
    assert a.chosen_segments == index.chosen_segments and a.segment_counts == index.segment_counts
    if matching == "index":
        assert np.array_equal(a.goals, index.goals)  # the paper's order, starts ignored
        return
    key = _CRITERION[matching]
    best = min(key(np.linalg.norm(start - index.goals[list(perm)], axis=1))
               for perm in itertools.permutations(range(n_agents)))
    got = key(np.linalg.norm(start - a.goals, axis=1))
    assert got == pytest.approx(best, rel=1e-12, abs=1e-9)


def _same_assignment(a, b):
    return (np.array_equal(a.goals, b.goals) and np.array_equal(a.goal_segments, b.goal_segments)
            and a.chosen_segments == b.chosen_segments and a.segment_counts == b.segment_counts
            and np.array_equal(a.centroids, b.centroids) and np.array_equal(a.in_footprint, b.in_footprint)
            and a.matching == b.matching)


def _counting_matchings(monkeypatch):
    calls = []
    real = assignment.optimal_matching

    def counted(*args, **kwargs):
        calls.append(args[2] if len(args) > 2 else kwargs["criterion"])
        return real(*args, **kwargs)

    monkeypatch.setattr(assignment, "optimal_matching", counted)
    return calls


@pytest.mark.parametrize("matching", MATCHING_RULES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_goal_assigner_is_assign_goals_at_every_centre_with_one_squared_matching(monkeypatch, matching, seed):
    """:class:`assignment.GoalAssigner` at several circle centres (m, world frame) gives exactly
    ``assign_goals(c, ..., footprint + c, ...)`` (goals, segments, counts, matching), for every rule; for
    "squared" it matches once (Eq. T1: the optimum does not move with a translation of the goals), the
    other rules match at every centre."""
    n_agents = 60
    rng = np.random.default_rng(seed)
    c0 = rng.uniform(-50, 50, 2)
    start = c0 + rng.uniform(-15, 15, (n_agents, 2))
    centres = [c0] + [c0 + off for off in rng.uniform(-40, 40, (6, 2))] + [c0 + [1e-3, -2e-3], c0 + [-350.0, 275.5]]
    fp = hexagon(5.5, rot=0.3)
    calls = _counting_matchings(monkeypatch)
    assigner = assignment.GoalAssigner(R_C, N_SUB, fp, n_agents, matching=matching, start_positions=start)
    got = [assigner(c) for c in centres]
    assert len(calls) == {"index": 0, "squared": 1}.get(matching, len(centres))
    for c, a in zip(centres, got):
        fresh = assignment.assign_goals(c, R_C, N_SUB, fp + c, n_agents, matching=matching, start_positions=start)
        assert _same_assignment(a, fresh), c


def test_goal_assigner_matches_anew_where_the_goal_set_is_not_the_translate(monkeypatch):
    """A footprint edge through centroids (a triangle on three of them): the strict inside test flips
    along it from one centre to another with round-off, so the goal rows differ and that centre gets
    its own matching; the result is still exactly ``assign_goals``'s."""
    from swarm_core.packing import local_triangle_centroids

    n, n_agents = 20, 30
    local = local_triangle_centroids(R_C, n)

    def row(q1, q2):  # triangle a of sub-square (q1, q2)
        return 2 * ((q1 - 1) * n + (q2 - 1))

    fp = local[[row(3, 3), row(18, 18), row(3, 18)]]  # its hypotenuse runs along centroids
    rng = np.random.default_rng(0)
    start = rng.uniform(-15, 15, (n_agents, 2))
    centres = [np.zeros(2)] + list(rng.uniform(-300, 300, (20, 2)))
    calls = _counting_matchings(monkeypatch)
    assigner = assignment.GoalAssigner(R_C, n, fp, n_agents, matching="squared", start_positions=start)
    got = [assigner(c) for c in centres]
    assert 1 < len(calls) < len(centres)  # some centres reused the first matching, some did not
    for c, a in zip(centres, got):
        fresh = assignment.assign_goals(c, R_C, n, fp + c, n_agents, matching="squared", start_positions=start)
        assert _same_assignment(a, fresh), c


def test_only_the_squared_optimum_survives_a_translation_of_the_goals():
    """Why :class:`assignment.GoalAssigner` reuses only "squared": moving every goal by one offset keeps the
    min-sum-of-squares permutation optimal (Eq. T1), not the min-sum or min-max of distances."""
    n_agents = 60
    rng = np.random.default_rng(3)
    start = rng.uniform(-15, 15, (n_agents, 2))
    c0 = np.zeros(2)
    goals0 = assignment.assign_goals(c0, R_C, N_SUB, hexagon(5.5), n_agents).goals  # Eq. 11-12 order
    worse = {"total": 0, "bottleneck": 0}
    for off in rng.uniform(-40, 40, (6, 2)):
        goals = goals0 + off
        perm = assignment.optimal_matching(start, goals, "squared")
        assert np.array_equal(perm, assignment.optimal_matching(start, goals0, "squared"))
        for rule, k in (("total", 0), ("bottleneck", 1)):
            kept = assignment.matching_cost(start, goals[assignment.optimal_matching(start, goals0, rule)])[k]
            best = assignment.matching_cost(start, goals[assignment.optimal_matching(start, goals, rule)])[k]
            assert best <= kept + 1e-9
            worse[rule] += kept > best + 1e-9
    assert worse["total"] > 0 and worse["bottleneck"] > 0


def test_squared_matching_keeps_forming_paths_apart():
    """CAPT: straight, synchronised paths of the squared matching never come closer than the
    smaller of the start and goal spacings / sqrt(2) (Turpin et al. 2014); index order may collide."""
    c = np.zeros(2)
    goals = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6), 10).goals
    rng = np.random.default_rng(4)
    start = rng.permutation(goals[:, ::-1] * np.array([1.5, -1.5]) + [0.0, 0.5])  # spread, reflected starts
    bound = min(np.min(pdist_(start)), np.min(pdist_(goals))) / np.sqrt(2)
    s = np.linspace(0.0, 1.0, 201)[:, None, None]

    def closest(matching):  # nearest approach of synchronised straight-line paths, m
        a = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6), 10, matching=matching, start_positions=start)
        paths = (1 - s) * start[None] + s * a.goals[None]  # (T, N, 2)
        return min(np.min(pdist_(p)) for p in paths)

    assert closest("squared") >= bound - 1e-9
    assert closest("index") < bound  # the case is one where the paper's order does meet


def pdist_(p):
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    return d[np.triu_indices(p.shape[0], 1)]


def test_matching_cost():
    total, worst = assignment.matching_cost(np.array([[0, 0], [0, 0]], float), np.array([[3, 4], [1, 0]], float))
    assert total == pytest.approx(6.0) and worst == pytest.approx(5.0)


def test_blocked_paths_keep_the_clearance_or_move_away():
    """:func:`assignment.blocked_paths` (m, world frame): a path is blocked when it comes nearer to a
    standing robot than ``min(clearance, its distance now)``; one already closer may only move away."""
    stand = np.array([[1.0, 0.0]])
    start = np.array([[0.0, 0.0], [1.05, 0.0]])
    goals = np.array([[2.0, 0.0], [2.0, 1.0], [-1.0, 0.0], [2.0, 0.1]])
    b = assignment.blocked_paths(start, goals, stand, 0.125)
    # (0, 0): straight through it; 0.447 m off; away; 0.05 m off. (1.05, 0), 5 cm from it: away, away, back, away
    assert b.tolist() == [[True, False, False, True], [False, False, True, False]]
    assert assignment.blocked_paths(start, goals, np.zeros((0, 2)), 0.125).sum() == 0
    assert assignment.paths_blocked(start, goals[[0, 2]], stand, 0.125).tolist() == [True, True]
    assert assignment.paths_blocked(start, goals[[1, 0]], stand, 0.125).tolist() == [False, False]


def test_matching_around_blocked_pairs_or_no_clear_paths():
    """:func:`assignment.optimal_matching` with ``blocked``: the optimum over the clear pairs; none: NoClearPaths."""
    from swarm_core.errors import NoClearPaths

    start = np.array([[0.0, 0.0], [0.0, 1.0]])
    goals = np.array([[5.0, 0.0], [5.0, 1.0]])
    assert assignment.optimal_matching(start, goals, "squared").tolist() == [0, 1]
    for rule in ("squared", "total", "bottleneck"):
        blocked = np.array([[True, False], [False, False]])
        assert assignment.optimal_matching(start, goals, rule, blocked=blocked).tolist() == [1, 0]
        with pytest.raises(NoClearPaths, match=r"agent rows \[0\] have no goal"):
            assignment.optimal_matching(start, goals, rule, blocked=np.array([[True, True], [False, False]]))
        with pytest.raises(NoClearPaths, match="no assignment gives every agent a goal"):
            assignment.optimal_matching(start, goals, rule, blocked=np.array([[True, False], [True, False]]))
    c = np.array([20.0, 30.0])
    plain = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), 2, matching="squared", start_positions=start)
    none = assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), 2, matching="squared", start_positions=start,
                                   standing=np.zeros((0, 2)))
    assert np.array_equal(plain.goals, none.goals)
    with pytest.raises(ConfigError, match="clearance"):
        assignment.assign_goals(c, R_C, N_SUB, rect(10, 6, c), 2, matching="squared", start_positions=start,
                                standing=np.array([[1.0, 1.0]]), clearance=-1.0)


def test_synchronised_separation_and_the_capt_bound():
    """Least distance (m) on synchronised straight paths: head-on swap meets, parallel keeps apart; and
    the min-sum-of-squares matching keeps every agent at least CAPT's bound from the others."""
    sep = assignment.synchronised_separation(np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([[2.0, 0.0], [0.0, 0.0]]))
    assert sep == pytest.approx([0.0, 0.0])
    sep = assignment.synchronised_separation(np.array([[0.0, 0.0], [0.0, 1.0]]), np.array([[3.0, 0.0], [3.0, 1.0]]))
    assert sep == pytest.approx([1.0, 1.0])
    assert assignment.capt_bound(np.array([[0.0, 0.0], [0.0, 1.0]]), np.array([[3.0, 0.0], [3.0, 2.0]])) == \
        pytest.approx([1 / np.sqrt(2)] * 2)
    rng = np.random.default_rng(4)
    start, goals = rng.uniform(-5, 5, (30, 2)), triangle_centroids(np.zeros(2), R_C, N_SUB)[::40][:30]
    perm = assignment.optimal_matching(start, goals, "squared")
    assert np.all(assignment.synchronised_separation(start, goals[perm]) >=
                  assignment.capt_bound(start, goals[perm]) - 1e-12)
