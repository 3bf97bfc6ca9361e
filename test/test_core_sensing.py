"""Tests for swarm_core.sensing (paper Eqs. 2-5)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from swarm_core import sensing
from swarm_core.errors import ConfigError
from swarm_core.geometry import polygon_segments

WALL = np.array([[10.0, -50.0], [11.0, -50.0], [11.0, 50.0], [10.0, 50.0]])  # face at x = 10


def test_beam_angles_eq3():
    a = sensing.beam_angles(8, 0.1)
    assert a.shape == (8,)
    assert np.allclose(a, np.arange(8) * np.pi / 4 + 0.1)
    b = sensing.beam_angles(4, np.array([0.0, 1.0]))
    assert b.shape == (2, 4)
    assert np.allclose(b[1], 1.0 + np.arange(4) * np.pi / 2)


def test_beam_against_known_wall_gives_analytic_range():
    sensor = sensing.RangeSensor([WALL], None, max_range=25.0, m=8)
    pos = np.array([[0.0, 0.0], [4.0, 3.0]])
    r = sensor.scan(pos)
    assert r.shape == (2, 8)
    # beam 1 (angle 0) hits x = 10; beam 2 (45 deg) hits at 10 / cos 45
    assert r[0, 0] == pytest.approx(10.0)
    assert r[0, 1] == pytest.approx(10.0 * np.sqrt(2))
    assert r[0, 7] == pytest.approx(10.0 * np.sqrt(2))
    assert r[1, 0] == pytest.approx(6.0)
    # beams pointing away from the wall have no return
    assert np.all(r[0, 2:7] == 25.0)


def test_rotated_beams_follow_beta():
    sensor = sensing.RangeSensor([WALL], None, max_range=25.0, m=4)
    beta = np.pi / 3
    r = sensor.scan(np.array([[0.0, 0.0]]), beta=beta)
    assert r[0, 0] == pytest.approx(10.0 / np.cos(beta))
    per_agent = sensor.scan(np.array([[0.0, 0.0], [0.0, 0.0]]), beta=np.array([0.0, beta]))
    assert per_agent[0, 0] == pytest.approx(10.0)
    assert per_agent[1, 0] == pytest.approx(10.0 / np.cos(beta))


def test_no_return_gives_max_range_and_no_point():
    sensor = sensing.RangeSensor([WALL], None, max_range=5.0, m=8)
    pos = np.array([[0.0, 0.0]])
    r = sensor.scan(pos)
    assert np.all(r == 5.0)  # the wall is 10 m away, beyond range
    assert sensing.scan_points(pos, r, 0.0, 5.0).shape == (0, 2)


def test_scan_points_are_on_the_wall_eq3():
    sensor = sensing.RangeSensor([WALL], None, max_range=25.0, m=8)
    pos = np.array([[0.0, 0.0], [2.0, -1.0]])
    r = sensor.scan(pos)
    pts = sensing.scan_points(pos, r, 0.0, 25.0)
    assert pts.shape == (6, 2)  # 3 returns per agent
    assert np.allclose(pts[:, 0], 10.0)


def test_bounds_edges_return_ranges():
    bounds = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    sensor = sensing.RangeSensor([], bounds, max_range=25.0, m=4)
    r = sensor.scan(np.array([[1.0, 2.0]]))
    assert np.allclose(r[0], [4.0, 3.0, 6.0, 7.0])


def test_nearest_of_several_obstacles_wins():
    near = WALL - [5.0, 0.0]
    sensor = sensing.RangeSensor([WALL, near], None, max_range=25.0, m=8)
    assert sensor.scan(np.array([[0.0, 0.0]]))[0, 0] == pytest.approx(5.0)


def test_noise_only_on_returns_seeded_and_clipped():
    s1 = sensing.RangeSensor([WALL], None, max_range=25.0, m=8, noise_std=0.5, seed=3)
    s2 = sensing.RangeSensor([WALL], None, max_range=25.0, m=8, noise_std=0.5, seed=3)
    pos = np.zeros((50, 2))
    r1, r2 = s1.scan(pos), s2.scan(pos)
    assert np.array_equal(r1, r2)
    assert np.all(r1[:, 2:7] == 25.0)
    assert np.std(r1[:, 0]) > 0.1
    assert np.all((r1 >= 0) & (r1 <= 25.0))


def test_bad_inputs():
    with pytest.raises(ConfigError):
        sensing.RangeSensor([WALL], None, max_range=-1.0, m=8)
    sensor = sensing.RangeSensor([WALL], None, max_range=25.0, m=8)
    with pytest.raises(ConfigError):
        sensor.scan(np.zeros((3, 3)))
    with pytest.raises(ConfigError):
        sensor.scan(np.zeros((3, 2)), beta=np.zeros(2))


def _reference_scan(pos, segs, angles, max_range):
    out = np.full(angles.shape, max_range)
    for i, p in enumerate(pos):
        for j, a in enumerate(angles[i]):
            d = np.array([np.cos(a), np.sin(a)])
            for x0, y0, x1, y1 in segs:
                e = np.array([x1 - x0, y1 - y0])
                den = d[0] * e[1] - d[1] * e[0]
                if abs(den) < 1e-14:
                    continue
                w = np.array([x0, y0]) - p
                t = (w[0] * e[1] - w[1] * e[0]) / den
                u = (w[0] * d[1] - w[1] * d[0]) / den
                if t >= 0 and 0 <= u <= 1 and t <= max_range:
                    out[i, j] = min(out[i, j], t)
    return out


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 100_000), st.integers(1, 12), st.integers(3, 16))
def test_vectorised_scan_matches_reference(seed, n_agents, m):
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(rng.integers(1, 6)):
        c = rng.uniform(-20, 20, 2)
        k = rng.integers(3, 7)
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        obstacles.append(c + rng.uniform(0.5, 4, (k, 1)) * np.column_stack([np.cos(ang), np.sin(ang)]))
    pos = rng.uniform(-25, 25, (n_agents, 2))
    beta = rng.uniform(-np.pi, np.pi, n_agents)
    sensor = sensing.RangeSensor(obstacles, None, max_range=12.0, m=m)
    got = sensor.scan(pos, beta)
    ref = _reference_scan(pos, polygon_segments(obstacles), sensing.beam_angles(m, beta), 12.0)
    assert np.allclose(got, ref, atol=1e-9)


def test_chunking_gives_same_result(monkeypatch):
    rng = np.random.default_rng(5)
    obstacles = [rng.uniform(-30, 30, 2) + rng.uniform(-2, 2, (5, 2)) for _ in range(30)]
    pos = rng.uniform(-30, 30, (200, 2))
    sensor = sensing.RangeSensor(obstacles, None, max_range=15.0, m=8)
    whole = sensor.scan(pos)
    monkeypatch.setattr(sensing, "_CHUNK", 64)
    assert np.array_equal(sensor.scan(pos), whole)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 100_000), st.integers(1, 120), st.integers(3, 12), st.floats(-np.pi, np.pi),
       st.integers(1, 40))
def test_shared_heading_paths_match_reference(seed, n_agents, m, beta, n_obstacles):
    """Scalar beta uses the shared-beam kernels (dense or culled); both must match the reference."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(n_obstacles):
        c = rng.uniform(-40, 40, 2)
        k = rng.integers(3, 7)
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        obstacles.append(c + rng.uniform(0.5, 4, (k, 1)) * np.column_stack([np.cos(ang), np.sin(ang)]))
    bounds = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
    pos = rng.uniform(-45, 45, (n_agents, 2))
    sensor = sensing.RangeSensor(obstacles, bounds, max_range=15.0, m=m)
    got = sensor.scan(pos, beta)
    assert np.array_equal(sensor.scan(pos, np.full(n_agents, beta)), got)
    ref = _reference_scan(pos, polygon_segments(obstacles + [bounds]), np.tile(sensing.beam_angles(m, beta),
                                                                           (n_agents, 1)), 15.0)
    assert np.allclose(got, ref, atol=1e-9)


def test_per_agent_headings_on_the_culled_path_match_single_agent_scans():
    rng = np.random.default_rng(11)
    obstacles = [rng.uniform(-30, 30, 2) + rng.uniform(-2, 2, (5, 2)) for _ in range(30)]
    pos = rng.uniform(-30, 30, (60, 2))
    beta = rng.uniform(-np.pi, np.pi, 60)
    sensor = sensing.RangeSensor(obstacles, None, max_range=15.0, m=8)
    assert pos.shape[0] * sensor.segments.shape[0] > sensing._DENSE_PAIRS
    together = sensor.scan(pos, beta)
    for k in range(0, 60, 7):
        assert np.allclose(together[k], sensor.scan(pos[k:k + 1], float(beta[k]))[0], atol=1e-9)
