"""Tests for swarm_core.metrics on hand-made cases."""

import json

import numpy as np
import pytest

from swarm_core import metrics
from swarm_core.geometry import polygon_segments

BOX = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
SEGS = polygon_segments([BOX])


def test_goal_and_shape_error():
    goals = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    assert metrics.goal_error(goals, goals) == 0.0
    shifted = goals + [3.0, 4.0]
    assert metrics.goal_error(shifted, goals) == pytest.approx(5.0)
    assert metrics.shape_error(shifted, goals) == pytest.approx(0.0, abs=1e-12)  # translation-invariant
    stretched = goals * 2.0
    # pair distances 1, 1, sqrt2 become 2, 2, 2 sqrt2
    assert metrics.shape_error(stretched, goals) == pytest.approx((1 + 1 + np.sqrt(2)) / 3)
    assert metrics.shape_error(goals[:1], goals[:1]) == 0.0


def test_convergence_time():
    t = np.arange(6, dtype=float)
    e = np.array([5.0, 0.5, 2.0, 0.4, 0.3, 0.2])
    assert metrics.convergence_time(t, e, 1.0) == 3.0  # dips at t = 1 but rises again
    assert metrics.convergence_time(t, e, 0.1) is None
    assert metrics.convergence_time(t, e, 10.0) == 0.0
    assert metrics.convergence_time(np.zeros(0), np.zeros(0), 1.0) is None
    assert metrics.convergence_time(t, np.array([1, 1, 1, 1, 1, np.nan]), 2.0) is None


def test_path_length():
    traj = np.zeros((3, 2, 2))
    traj[1, 0] = [3.0, 4.0]
    traj[2, 0] = [3.0, 5.0]
    traj[2, 1] = [1.0, 0.0]
    pl = metrics.path_length(traj)
    assert pl.shape == (3, 2)
    assert np.allclose(pl[:, 0], [0.0, 5.0, 6.0])
    assert np.allclose(pl[:, 1], [0.0, 0.0, 1.0])


def test_agent_obstacle_collisions_and_clearance():
    pos = np.array([[1.0, 1.0], [2.02, 1.0], [2.1, 1.0], [5.0, 5.0]])
    hit = metrics.agent_obstacle_collisions(pos, 0.05, SEGS, [BOX])
    assert hit.tolist() == [True, True, False, False]  # inside, within radius, clear, clear
    clear = metrics.clearance(pos, SEGS)
    assert np.allclose(clear, [1.0, 0.02, 0.1, np.hypot(3, 3)])


def test_agent_agent_collisions_dense_and_tree():
    pos = np.array([[0.0, 0.0], [0.04, 0.0], [1.0, 1.0], [1.0, 1.049], [1.0, 1.2]])
    pairs = metrics.agent_agent_collisions(pos, 0.025)
    assert pairs.tolist() == [[0, 1], [2, 3]]
    # strictly closer than 2 r: touching at exactly 2 r is not a collision
    assert metrics.agent_agent_collisions(np.array([[0.0, 0.0], [0.5, 0.0]]), 0.25).shape == (0, 2)
    rng = np.random.default_rng(0)
    many = rng.uniform(0, 20, (1000, 2))
    tree = metrics.agent_agent_collisions(many, 0.1)
    d = np.linalg.norm(many[:, None] - many[None], axis=2)
    i, j = np.nonzero(np.triu(d < 0.2, 1))
    assert tree.tolist() == np.column_stack([i, j]).tolist()
    assert len(tree) > 0


def test_accumulator_records_and_serialises():
    acc = metrics.MetricsAccumulator(0.05, SEGS, [BOX])
    goals = np.array([[3.0, 3.0], [4.0, 3.0]])
    acc.record(0.0, goals + [1.0, 0.0], goals, np.array([[1.0, 0.0], [0.5, 0.0]]), phase=1)
    acc.record(0.05, np.array([[1.0, 1.0], [1.01, 1.0]]), goals, None, phase=1)
    acc.record(0.1, goals, None, np.zeros((2, 2)), phase=3)
    assert len(acc) == 3
    arr = acc.arrays()
    assert np.allclose(arr["t"], [0.0, 0.05, 0.1])
    assert arr["goal_error"][0] == pytest.approx(1.0) and np.isnan(arr["goal_error"][2])
    assert arr["speed_spread"][0] == pytest.approx(0.5)
    assert arr["obstacle_collisions"].tolist() == [0.0, 2.0, 0.0]
    assert arr["agent_collisions"].tolist() == [0.0, 1.0, 0.0]
    assert arr["min_clearance"][1] == pytest.approx(0.99)
    d = acc.as_dict()
    json.dumps(d, allow_nan=False)
    assert d["totals"]["agents_hit_obstacle"] == [0, 1]
    assert d["totals"]["agent_pairs_in_contact"] == [[0, 1]]
    assert d["goal_error"][2] is None


def test_accumulator_shape_error_exact_then_sampled():
    rng = np.random.default_rng(4)
    small = rng.uniform(0, 10, (20, 2))
    acc = metrics.MetricsAccumulator(0.01, SEGS, [])
    goals = small + rng.normal(0, 0.3, small.shape)
    acc.record(0.0, small, goals, None)
    assert acc.arrays()["shape_error"][0] == pytest.approx(metrics.shape_error(small, goals), rel=1e-12)
    big = rng.uniform(0, 30, (400, 2))  # 79800 pairs > shape_pairs_max: sampled estimate
    goals = big + rng.normal(0, 0.3, big.shape)
    acc.record(0.05, big, goals, None)
    exact = metrics.shape_error(big, goals)
    assert acc.arrays()["shape_error"][1] == pytest.approx(exact, rel=0.05)
    assert acc.arrays()["shape_error"][1] != exact
    # the sample is fixed: same inputs, same estimate
    acc.record(0.1, big, goals, None)
    assert acc.arrays()["shape_error"][2] == acc.arrays()["shape_error"][1]


def test_accumulator_grows_past_its_buffer_and_tracks_min_clearance():
    acc = metrics.MetricsAccumulator(0.01, SEGS, [BOX])
    for k in range(2500):
        acc.record(k * 0.01, np.array([[5.0 + k * 0.001, 1.0]]), None, None)
    arr = acc.arrays()
    assert len(acc) == 2500 and arr["t"].shape == (2500,)
    assert arr["t"][-1] == pytest.approx(24.99)
    assert acc.min_clearance == pytest.approx(3.0)
    assert arr["min_clearance"][-1] == pytest.approx(3.0 + 2.499)


def test_accumulator_collisions_for_large_swarms_use_the_tree():
    pos = np.column_stack([np.arange(300) * 1.0, np.zeros(300)])
    pos[7] = pos[6] + [0.01, 0.0]
    acc = metrics.MetricsAccumulator(0.025, np.zeros((0, 4)), [])
    acc.record(0.0, pos, None, None)
    assert acc.agent_collision_pairs == {(6, 7)}
