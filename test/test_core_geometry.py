"""Tests for swarm_core.geometry: segments, exact point-segment distance, point in polygon."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from swarm_core import geometry
from swarm_core.errors import ConfigError

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])


def test_polygon_segments_closes_each_polygon():
    segs = geometry.polygon_segments([SQUARE, SQUARE + 10])
    assert segs.shape == (8, 4)
    assert np.allclose(segs[3], [0, 2, 0, 0])  # last edge back to the first vertex
    assert np.allclose(segs[4, :2], [10, 10])


def test_polygon_segments_drops_repeated_closing_vertex():
    closed = np.vstack([SQUARE, SQUARE[:1]])
    assert np.array_equal(geometry.polygon_segments([closed]), geometry.polygon_segments([SQUARE]))


def test_bad_polygon_is_config_error():
    with pytest.raises(ConfigError) as err:
        geometry.polygon_segments([np.array([[0.0, 0.0], [1.0, 1.0]])])
    assert "polygons[0]" in str(err.value) and "Fix:" in str(err.value)


def test_point_segment_distance_hand_cases():
    segs = geometry.polygon_segments([SQUARE])
    pts = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [-1.0, -1.0], [1.0, 0.0]])
    d = geometry.point_segment_distance(pts, segs)
    assert np.allclose(d, [1.0, 1.0, np.sqrt(2), np.sqrt(2), 0.0])


def test_point_segment_distance_degenerate_segment_and_empty():
    d = geometry.point_segment_distance(np.array([[3.0, 4.0]]), np.array([[0.0, 0.0, 0.0, 0.0]]))
    assert d[0] == pytest.approx(5.0)
    assert np.isinf(geometry.point_segment_distance(np.array([[0.0, 0.0]]), np.zeros((0, 4)))).all()


def _brute(points, segs):
    out = []
    for p in points:
        best = np.inf
        for x0, y0, x1, y1 in segs:
            a, b = np.array([x0, y0]), np.array([x1, y1])
            e = b - a
            t = 0.0 if e @ e == 0 else np.clip((p - a) @ e / (e @ e), 0, 1)
            best = min(best, np.linalg.norm(p - (a + t * e)))
        out.append(best)
    return np.array(out)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_dense_distance_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    segs = rng.uniform(-5, 5, (rng.integers(1, 12), 4))
    pts = rng.uniform(-8, 8, (20, 2))
    assert np.allclose(geometry.point_segment_distance(pts, segs), _brute(pts, segs), atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kd_path_is_exact(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    # many short and a few long segments, many points: forces the k-d tree path
    starts = rng.uniform(0, 100, (300, 2))
    ends = starts + rng.normal(0, 2, (300, 2))
    long = np.array([[0, 0, 100, 0], [0, 0, 0, 100], [100, 100, 0, 100]], float)
    segs = np.vstack([np.hstack([starts, ends]), long])
    pts = rng.uniform(-20, 120, (8000, 2))
    assert pts.shape[0] * segs.shape[0] > geometry._DENSE_LIMIT
    fast = geometry.point_segment_distance(pts, segs)
    dense = geometry._dense_distance(pts, segs)
    assert np.allclose(fast, dense, rtol=0, atol=1e-12)
    monkeypatch.setattr(geometry, "_CHUNK_PAIRS", 4096)  # many chunks
    assert np.allclose(geometry.point_segment_distance(pts, segs), dense, rtol=0, atol=1e-12)


def test_points_in_polygons_boundary_and_holes():
    tri = np.array([[5.0, 5.0], [6.0, 5.0], [5.0, 6.0]])
    pts = np.array([[1.0, 1.0], [2.0, 1.0], [3.0, 3.0], [5.2, 5.2], [5.9, 5.9]])
    inside = geometry.points_in_polygons(pts, [SQUARE, tri])
    assert inside.tolist() == [True, True, False, True, False]
    strict = geometry.points_in_polygons(pts, [SQUARE, tri], include_boundary=False)
    assert strict.tolist() == [True, False, False, True, False]


def test_points_in_polygons_nonconvex():
    u_shape = np.array([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]], float)
    pts = np.array([[1.5, 2.0], [0.5, 2.0], [1.5, 0.5]])
    assert geometry.points_in_polygons(pts, [u_shape]).tolist() == [False, True, True]


@pytest.mark.parametrize("n", [0, 1, 2, 10, 64, 65, 300])
def test_pair_distances_match_pdist(n):
    from scipy.spatial.distance import pdist

    pts = np.random.default_rng(n).uniform(-10, 10, (n, 2))
    assert np.allclose(geometry.pair_distances(pts), pdist(pts), rtol=0, atol=1e-12)


def test_segment_set_matches_function():
    rng = np.random.default_rng(9)
    segs = rng.uniform(-5, 5, (40, 4))
    pts = rng.uniform(-8, 8, (100, 2))
    ss = geometry.SegmentSet(segs)
    assert len(ss) == 40
    assert np.array_equal(ss.distance(pts), geometry.point_segment_distance(pts, segs))
    assert np.isinf(geometry.SegmentSet(np.zeros((0, 4))).distance(pts)).all()


def test_kd_path_falls_back_when_samples_cannot_prove_the_minimum(monkeypatch):
    """A short segment at distance D whose two samples are farther than a cluster of tiny segments
    at D + delta: the K nearest samples miss it, so the exact fallback must find D."""
    dist_d = 5.0
    far = np.array([[100.0, 100.0, 100.0001, 100.0], [-100.0, -100.0, -100.0001, -100.0]])
    h = (200.0001 + 200.0) / 256  # sample spacing chosen by _kd_distance for this span
    short = np.array([[-0.4995 * h, dist_d, 0.4995 * h, dist_d]])
    delta = (np.hypot(dist_d, h / 2) - dist_d) / 3
    ang = np.linspace(0, np.pi, 20)
    ring = np.column_stack([(dist_d + delta) * np.cos(ang), -(dist_d + delta) * np.sin(ang)])
    segs = np.vstack([far, short, np.hstack([ring, ring + 1e-7])])
    calls = []
    dense = geometry._dense_distance
    monkeypatch.setattr(geometry, "_dense_distance", lambda p, s: calls.append(len(p)) or dense(p, s))
    d = geometry._kd_distance(np.zeros((1, 2)), segs)
    assert calls == [1]
    assert d[0] == pytest.approx(dist_d, abs=1e-12)
