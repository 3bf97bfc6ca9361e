"""Tests for swarm_core.dynamics (paper Eq. 1 with a top speed)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from swarm_core import dynamics
from swarm_core.errors import ConfigError
from swarm_core.params import Params

P = Params()


def test_attraction_only_term_by_hand():
    pos = np.array([[0.0, 0.0], [10.0, 0.0]])
    goals = np.array([[0.1, 0.0], [10.0, -0.2]])
    v = dynamics.eq1_velocity(pos, goals, P)
    assert np.allclose(v, [[0.5, 0.0], [0.0, -1.0]])  # -k_c (p - Omega), agents far apart


def test_repulsion_term_by_hand_squared_and_literal():
    d = 0.05
    pos = np.array([[0.0, 0.0], [d, 0.0]])
    goals = pos.copy()
    v = dynamics.eq1_velocity(pos, goals, P.replace(v_max=100.0))
    expect = P.k_r * np.exp(-d * d / P.r_s ** 2) * d
    assert v[0, 0] == pytest.approx(-expect) and v[1, 0] == pytest.approx(expect)
    lit = dynamics.eq1_velocity(pos, goals, P.replace(v_max=100.0, repulsion="literal"))
    assert lit[1, 0] == pytest.approx(P.k_r * np.exp(-d / P.r_s ** 2) * d)
    assert lit[1, 0] < v[1, 0]


def test_saturation_keeps_direction():
    v = dynamics.eq1_velocity(np.zeros((1, 2)), np.array([[30.0, 40.0]]), P)
    assert np.linalg.norm(v[0]) == pytest.approx(P.v_max)
    assert np.allclose(v[0] / np.linalg.norm(v[0]), [0.6, 0.8])


def test_cutoff_is_beyond_negligible_terms():
    for form in ("squared", "literal"):
        r = dynamics.repulsion_cutoff(P.r_s, form)
        peak_d = P.r_s / np.sqrt(2) if form == "squared" else P.r_s ** 2
        f = lambda x: x * dynamics.repulsion_weight(np.array(x), P.r_s, form)  # noqa: E731
        assert f(r) <= 1.0001e-12 * f(peak_d)
        assert f(0.9 * r) > 1e-12 * f(peak_d)


@pytest.mark.parametrize("n", [5, 150, 400])
@pytest.mark.parametrize("form", ["squared", "literal"])
def test_cutoff_sum_equals_dense_sum(n, form):
    rng = np.random.default_rng(n)
    params = P.replace(repulsion=form, v_max=1e6)
    side = 0.1 * np.sqrt(n)  # dense enough that many pairs interact
    pos = rng.uniform(0, side, (n, 2))
    goals = rng.uniform(0, side, (n, 2))
    fast = dynamics.eq1_velocity(pos, goals, params)
    dense = dynamics.eq1_velocity_dense(pos, goals, params)
    peak = P.k_r * P.r_s  # bound on one term's size
    assert np.max(np.abs(fast - dense)) <= n * 1e-12 * peak + 1e-12


@pytest.mark.parametrize("n", [10, 1000])
def test_rows_match_full_computation(n):
    rng = np.random.default_rng(1)
    pos = rng.uniform(0, np.sqrt(n) * 0.1, (n, 2))
    goals = rng.uniform(0, 1, (n, 2))
    full = dynamics.eq1_velocity(pos, goals, P)
    one = dynamics.eq1_velocity(pos, goals, P, rows=np.array([3]))
    assert np.allclose(one, full[[3]], atol=1e-13)
    rows = np.array([7, 2, 5])
    assert np.allclose(dynamics.eq1_velocity(pos, goals[rows], P, rows=rows), full[rows], atol=1e-13)
    many = np.arange(0, n, 2)
    assert np.allclose(dynamics.eq1_velocity(pos, goals, P, rows=many), full[many], atol=1e-13)


def test_bad_shapes():
    with pytest.raises(ConfigError):
        dynamics.eq1_velocity(np.zeros((3, 2)), np.zeros((2, 2)), P)
    with pytest.raises(ConfigError):
        dynamics.eq1_velocity(np.zeros((3, 2)), np.zeros((3, 2)), P, rows=np.array([5]))


def test_integrate_is_explicit_euler():
    p = dynamics.integrate(np.array([[1.0, 2.0]]), np.array([[0.5, -1.0]]), 0.1)
    assert np.allclose(p, [[1.05, 1.9]])


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 1_000_000), st.integers(1, 12))
def test_controller_converges_from_random_starts_and_respects_v_max(seed, n):
    rng = np.random.default_rng(seed)
    # goals at least 2 r_s apart (Theorem 1 spacing); starts scattered over 20 m
    goals = np.column_stack([np.arange(n) * 0.12, np.zeros(n)]) + rng.uniform(-50, 50, 2)
    pos = goals.mean(axis=0) + rng.uniform(-10, 10, (n, 2))
    max_speed = 0.0
    for _ in range(int(40.0 / P.dt)):
        v = dynamics.eq1_velocity(pos, goals, P)
        max_speed = max(max_speed, float(np.max(np.linalg.norm(v, axis=1))))
        pos = dynamics.integrate(pos, v, P.dt)
    assert max_speed <= P.v_max
    # the repulsion equilibrium sits within a few mm of the goals
    assert np.max(np.linalg.norm(pos - goals, axis=1)) < P.convergence_tol


def test_rows_with_full_goal_table():
    rng = np.random.default_rng(2)
    pos = rng.uniform(0, 0.5, (12, 2))
    goals = rng.uniform(0, 0.5, (12, 2))
    full = dynamics.eq1_velocity(pos, goals, P)
    assert np.allclose(dynamics.eq1_velocity(pos, goals, P, rows=np.array([4, 9])), full[[4, 9]], atol=1e-13)


def test_dense_and_tree_agree_across_the_switch():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 0.8, (dynamics._DENSE_MAX + 1, 2))
    goals = pos + 0.01
    tree = dynamics.eq1_velocity(pos, goals, P)
    dense = dynamics.eq1_velocity_dense(pos, goals, P)
    assert np.allclose(tree, dense, atol=1e-11)
