"""Tests for swarm_core.packing (paper Eqs. 7-9 corrected, Theorem 1)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial import cKDTree

from swarm_core import packing
from swarm_core.errors import ConfigError
from swarm_core.params import Params


def test_square_corners_eq7():
    c = np.array([3.0, -2.0])
    sq = packing.square_corners(c, 8.5)
    assert sq.shape == (4, 2)
    assert np.allclose(np.linalg.norm(sq - c, axis=1), 8.5)  # on the circle
    side = np.linalg.norm(np.roll(sq, -1, axis=0) - sq, axis=1)
    assert np.allclose(side, np.sqrt(2) * 8.5)
    assert np.allclose(sq[0] - c, [8.5 / np.sqrt(2), 8.5 / np.sqrt(2)])  # k = 1 at +pi/4


def test_subsquare_indexing_q1_row_q2_column():
    c = np.array([1.0, 2.0])
    ll = packing.subsquare_lower_left(c, 8.5, 4)
    l_ss = np.sqrt(2) * 8.5 / 4
    assert ll.shape == (4, 4, 2)
    assert np.allclose(ll[0, 0], c - 8.5 / np.sqrt(2))
    assert np.allclose(ll[0, 1] - ll[0, 0], [l_ss, 0.0])  # q2 = column = x
    assert np.allclose(ll[1, 0] - ll[0, 0], [0.0, l_ss])  # q1 = row = y


def test_triangle_centroid_order_and_vertices():
    c = np.zeros(2)
    n = 3
    cen = packing.triangle_centroids(c, 8.5, n)
    ver = packing.triangle_vertices(c, 8.5, n)
    ll = packing.subsquare_lower_left(c, 8.5, n)
    l_ss = np.sqrt(2) * 8.5 / n
    assert np.allclose(ver.mean(axis=1), cen)
    # row 2((q1-1) n + (q2-1)) + s
    q1, q2 = 2, 3
    k = 2 * ((q1 - 1) * n + (q2 - 1))
    assert np.allclose(cen[k], ll[q1 - 1, q2 - 1] + l_ss / 3)
    assert np.allclose(cen[k + 1], ll[q1 - 1, q2 - 1] + 2 * l_ss / 3)
    # triangle areas add up to the square
    e1, e2 = ver[:, 1] - ver[:, 0], ver[:, 2] - ver[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert area.sum() == pytest.approx(2 * 8.5 ** 2)


@settings(max_examples=40, deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(0.5, 20.0), st.integers(1, 60))
def test_packing_properties(x, y, r_c, n):
    c = np.array([x, y])
    cen = packing.triangle_centroids(c, r_c, n)
    assert cen.shape == (2 * n * n, 2)
    half = r_c / np.sqrt(2)
    tol = 1e-9 * max(1.0, abs(x), abs(y))
    # all inside the square (strictly: centroids are l/3 from its edges)...
    assert np.all(np.abs(cen - c) < half - np.sqrt(2) * r_c / n / 3 + tol)
    # ...and the square inside the circle
    assert np.all(np.linalg.norm(packing.square_corners(c, r_c) - c, axis=1) <= r_c * (1 + 1e-12))
    d, _ = cKDTree(cen).query(cen, k=2)
    assert np.min(d[:, 1]) == pytest.approx(2 * r_c / (3 * n), rel=1e-9, abs=tol)
    assert packing.centroid_spacing(r_c, n) == pytest.approx(2 * r_c / (3 * n))


def test_table1_spacing_respects_theorem1():
    p = Params()
    packing.check_theorem1(p.r_c, p.r_s, p.n)  # n = 49 <= 49.28
    assert packing.centroid_spacing(p.r_c, p.n) >= 2 * p.r_s


@pytest.mark.parametrize("r_c,r_s,n", [(8.5, 0.0575, 50), (8.5, 0.0575, 100), (1.0, 0.5, 1)])
def test_theorem1_violation_is_config_error(r_c, r_s, n):
    with pytest.raises(ConfigError) as err:
        packing.check_theorem1(r_c, r_s, n)
    assert err.value.field == "n"
    assert "Theorem 1" in err.value.reason
    assert err.value.fix


def test_theorem1_bound_that_is_whole_up_to_round_off_is_allowed():
    assert 3.0 / (3.0 * 0.2) < 5  # 4.999999999999999 in floating point
    assert packing.theorem1_n_max(3.0, 0.2) == 5
    packing.check_theorem1(3.0, 0.2, 5)
    with pytest.raises(ConfigError):
        packing.check_theorem1(3.0, 0.2, 6)


def test_params_use_the_packing_theorem1_check():
    """Params.validate, Params.n_max and Params.centroid_spacing are packing's, one home."""
    p = Params()
    assert p.n_max == packing.theorem1_n_max(p.r_c, p.r_s) == 49
    assert p.centroid_spacing == packing.centroid_spacing(p.r_c, p.n)
    with pytest.raises(ConfigError) as direct:
        packing.check_theorem1(p.r_c, p.r_s, 50)
    with pytest.raises(ConfigError) as via_params:
        Params.from_dict({"n": 50}, where="s.yaml: params")
    assert via_params.value.field == "s.yaml: params.n"
    assert (via_params.value.reason, via_params.value.fix) == (direct.value.reason, direct.value.fix)


def test_bad_inputs():
    with pytest.raises(ConfigError):
        packing.triangle_centroids([0.0, 0.0], -1.0, 3)
    with pytest.raises(ConfigError):
        packing.triangle_centroids([0.0, 0.0], 8.5, 0)
    with pytest.raises(ConfigError):
        packing.triangle_centroids([0.0, np.nan], 8.5, 3)
    with pytest.raises(ConfigError):
        packing.check_theorem1(8.5, 0.0, 3)
