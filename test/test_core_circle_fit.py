"""Tests for swarm_core.circle_fit: free circles, safe moves, Bug-style boundary following."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from swarm_core.circle_fit import CircleFitter, swept_distance
from swarm_core.errors import NoFreeCircle
from swarm_core.geometry import point_segment_distance
from swarm_core.params import Params

P = Params()
R = P.r_c + P.circle_margin


def test_recovery_backs_away_from_a_point_seen_inside_the_margin():
    f = CircleFitter(P)
    q = np.array([[R - 0.1, 0.0]])  # seen only now, inside the margin band
    r = f.next(np.zeros(2), np.array([50.0, 0.0]), q)
    assert np.hypot(*(q[0] - r.center)) > R - 0.1 and np.hypot(*(q[0] - r.center)) >= P.r_c
    g = CircleFitter(P)
    with pytest.raises(NoFreeCircle):  # a point inside r_c itself: no circle may be returned near it
        g.next(np.zeros(2), np.array([50.0, 0.0]), np.array([[P.r_c - 1.0, 0.0]]))


def wall(x0, y0, x1, y1, step=0.1):
    """Dense obstacle points along a segment."""
    n = max(2, int(math.hypot(x1 - x0, y1 - y0) / step) + 1)
    t = np.linspace(0, 1, n)[:, None]
    return np.array([x0, y0]) + t * np.array([x1 - x0, y1 - y0])


def min_dist(c, pts):
    return float(np.min(np.hypot(*(pts - c).T))) if len(pts) else math.inf


def seg_dist(pts, a, b):
    e = b - a
    t = np.clip(((pts - a) @ e) / max(e @ e, 1e-300), 0, 1)
    return np.hypot(*(pts - a - t[:, None] * e).T)


def test_initial_is_centroid_when_free():
    f = CircleFitter(P)
    pos = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0]])
    c = f.initial(pos, wall(-20, 20, 20, 20))
    assert np.allclose(c, [1.0, 1.0])


def test_initial_moves_off_a_wall_minimally():
    f = CircleFitter(P)
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    pts = wall(-30, 5, 30, 5)
    c = f.initial(pos, pts)
    assert min_dist(c, pts) >= R - 1e-9
    assert abs(c[1] - (5 - R)) < 0.05 and abs(c[0] - 0.5) < 0.05


def test_initial_raises_when_cluttered():
    f = CircleFitter(P)
    g = np.arange(-60.0, 60.0, 4.0)
    clutter = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)  # no gap fits a 17.6 m disc
    with pytest.raises(NoFreeCircle):
        f.initial(np.zeros((1, 2)), clutter)


def test_direct_step_towards_target_and_arrival_snaps():
    f = CircleFitter(P)
    r = f.next(np.array([0.0, 0.0]), np.array([100.0, 0.0]), np.zeros((0, 2)))
    assert r.mode == "direct" and np.allclose(r.center, [P.phase2_step, 0.0])
    r = f.next(np.array([99.7, 0.0]), np.array([100.0, 0.0]), np.zeros((0, 2)))
    assert r.mode == "arrived" and np.allclose(r.center, [100.0, 0.0])


def test_bounds_keep_the_disc_inside():
    bounds = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
    f = CircleFitter(P, bounds=bounds)
    r = f.next(np.array([0.0, 0.0]), np.array([100.0, 0.0]), np.zeros((0, 2)))
    assert r.center[0] + R <= 10.0 + 1e-9 or r.mode == "boundary"
    assert np.all(np.abs(r.center) + R <= 10.0 + 1e-9)


#: Non-convex (L-shaped) world: the notch x > 20, y > 20 is outside; vertices at y = 20 lie on
#: the horizontal through some test centres (the crossing-number corner case).
L_BOUNDS = np.array([[0.0, 0.0], [60.0, 0.0], [60.0, 20.0], [20.0, 20.0], [20.0, 60.0], [0.0, 60.0]])


@pytest.mark.parametrize("center, free", [
    ((R, 40.0), True),  # exactly r_c + margin from the left edge: the disc touches it, still inside
    ((R - 1e-9, 40.0), False),  # a hair nearer: pokes out
    ((0.0, 40.0), False),  # centre on an edge
    ((0.0, 0.0), False),  # centre on a vertex
    ((10.0, 20.0), True),  # inside, on the horizontal through the vertices (20, 20) and (60, 20)
    ((45.0, 45.0), False),  # in the notch: farther than R from every edge, but outside
    ((-10.0, 40.0), False),  # outside, R + 1.2 m from the nearest edge
    ((40.0, 10.0), True),  # the middle of the 20 m wide arm
    ((40.0, 20.0 - R + 1e-9), False),  # a hair within R of the notch's lower edge (a reflex corner's edge)
])
def test_bounds_boundary_cases(center, free):
    f = CircleFitter(P, bounds=L_BOUNDS)
    c = np.array([center])
    assert f.disc_free(c, np.zeros((0, 2)))[0] == free
    assert f.move_safe(np.array([10.0, 10.0]), c, np.zeros((0, 2)))[0] == free


def test_swept_distance_is_the_point_segment_distance_of_each_move():
    rng = np.random.default_rng(7)
    origin = rng.uniform(-5, 5, 2)
    ends = np.vstack([origin + rng.uniform(-3, 3, (6, 2)), origin])  # the last move has length 0
    pts = rng.uniform(-10, 10, (40, 2))
    d = swept_distance(origin, ends, pts)
    assert d.shape == (40, 7)
    for c, end in enumerate(ends):
        assert np.array_equal(d[:, c], point_segment_distance(pts, np.hstack([origin, end])[None]))
    assert np.allclose(d[:, -1], np.hypot(*(pts - origin).T), rtol=1e-15, atol=0)  # no move: distance to origin


def test_move_and_line_of_sight_see_a_point_beside_the_middle_of_the_path():
    f = CircleFitter(P)
    c0, c1 = np.zeros(2), np.array([[0.6, 0.0]])
    beside = np.array([[0.3, R + 0.01]])  # beyond R from both ends and from the path: safe
    assert f.move_safe(c0, c1, beside)[0]
    nearer = np.array([[0.3, R - 0.01]])  # within R of the middle of the path (and of both ends)
    assert not f.move_safe(c0, c1, nearer)[0]
    far = np.array([[20.0, 0.0]])
    line = np.array([[10.0, 0.0]])
    assert f._visible(c0, far, np.array([[5.0, 0.5]]))[0]  # exactly VISIBILITY_CLEARANCE off the line
    assert not f._visible(c0, far, np.array([[5.0, 0.49]]))[0]
    assert not f._visible(c0, far, line)[0]


def test_slides_along_an_oblique_wall_in_direct_mode():
    f = CircleFitter(P)
    pts = wall(-50, 12, 50, 12)  # wall above; target up-right behind it
    r = f.next(np.array([0.0, 12 - R - 0.01]), np.array([100.0, 100.0]), pts)
    assert r.mode == "direct" and r.center[0] > 0.3 and min_dist(r.center, pts) >= R


def test_boundary_following_round_a_wall_and_leaving_it():
    """A wall across the way: the fitter follows it Bug-style, goes round its end and reaches T."""
    f = CircleFitter(P)
    pts = wall(-25, 20, 25, 20)  # horizontal wall between the start and T
    c = np.array([0.0, 0.0])
    target = np.array([0.0, 45.0])
    modes = []
    for _ in range(400):
        r = f.next(c, target, pts)
        assert min_dist(r.center, pts) >= R - 1e-9
        assert np.all(seg_dist(pts, c, r.center) >= np.minimum(R, np.hypot(*(pts - c).T)) - 1e-6)
        assert np.hypot(*(r.center - c)) <= P.phase2_step + 1e-9
        modes.append(r.mode)
        c = r.center
        if r.mode == "arrived":
            break
    assert modes[-1] == "arrived"
    assert "boundary" in modes
    i = modes.index("boundary")
    assert "direct" in modes[i:]  # it left the boundary again


def test_u_shaped_trap_is_escaped():
    f = CircleFitter(P)
    pts = np.vstack([wall(-15, 25, 15, 25), wall(-15, -5, -15, 25), wall(15, -5, 15, 25)])
    c = np.array([0.0, 10.0])
    target = np.array([0.0, 70.0])
    for _ in range(1500):
        r = f.next(c, target, pts)
        assert min_dist(r.center, pts) >= R - 1e-9
        c = r.center
        if r.mode == "arrived":
            break
    assert r.mode == "arrived"


def test_no_free_circle_when_boxed_in():
    f = CircleFitter(P)
    ang = np.linspace(0, 2 * np.pi, 800)
    ring = (R + 0.2) * np.column_stack([np.cos(ang), np.sin(ang)])
    with pytest.raises(NoFreeCircle):
        f.next(np.zeros(2), np.array([50.0, 0.0]), ring)


def test_accumulation_keeps_every_distinct_point_exactly():
    f = CircleFitter(P)
    f.add_points(np.array([[1.0, 1.0], [1.001, 1.001], [5.0, 5.0], [5.0, 5.0]]))
    f.add_points(np.array([[5.0, 5.0], [7.0, 7.0], [0.0, 0.015625]]))
    assert f.points.tolist() == [[1.0, 1.0], [1.001, 1.001], [5.0, 5.0], [7.0, 7.0], [0.0, 0.015625]]
    g = CircleFitter(P.replace(accumulate_points=False))
    g.add_points(np.array([[1.0, 1.0]]))
    g.add_points(np.array([[7.0, 7.0]]))
    assert g.points.tolist() == [[7.0, 7.0]]


def test_accumulated_points_still_block():
    f = CircleFitter(P)
    pts = wall(-30, 10, 30, 10)
    f.next(np.array([0.0, 0.0]), np.array([0.0, 50.0]), pts)
    r = f.next(np.array([0.0, 0.0]), np.array([0.0, 50.0]), np.zeros((0, 2)))  # nothing seen now
    assert min_dist(r.center, pts) >= R - 1e-9


points_strategy = st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=0, max_size=60)


@settings(max_examples=300, deadline=None)
@given(pts=points_strategy, tx=st.floats(-80, 80), ty=st.floats(-80, 80), steps=st.integers(1, 6),
       accumulate=st.booleans())
def test_fitter_never_returns_a_circle_holding_an_obstacle_point(pts, tx, ty, steps, accumulate):
    params = P.replace(accumulate_points=accumulate)
    f = CircleFitter(params)
    cloud = np.array(pts, dtype=np.float64).reshape(-1, 2)
    seen = np.zeros((0, 2))
    try:
        c = f.initial(np.array([[0.0, 0.0], [1.0, 1.0]]), cloud)
    except NoFreeCircle:
        return
    seen = np.vstack([seen, cloud])
    assert min_dist(c, cloud) >= R - 1e-9
    rng = np.random.default_rng(len(pts))
    for _ in range(steps):
        new = c + rng.uniform(-20, 20, size=(5, 2))  # fresh returns each plan
        new = new[np.hypot(*(new - c).T) >= R * 0.5]
        try:
            r = f.next(c, np.array([tx, ty]), new)
        except NoFreeCircle:
            return
        known = np.vstack([seen, new]) if accumulate else new
        seen = np.vstack([seen, new])
        # never a point inside the circle of radius r_c; the margin band only holds points that
        # were already inside it at the previous centre, and those got farther away
        assert min_dist(r.center, known) >= P.r_c - 1e-9
        d0 = np.hypot(*(known - c).T)
        d1 = np.hypot(*(known - r.center).T)
        assert np.all((d1 >= R - 1e-9) | ((d0 < R) & (d1 > d0)))
        assert np.hypot(*(r.center - c)) <= params.phase2_step + 1e-9
        c = r.center


def test_free_ring_centres_in_ring_chunks_equal_all_rings_at_once():
    """free_ring_centres tests eight rings at a time (all ~3,600 candidates at once took about 1 GB at N = 1000):
    the same free centres in the same order (nearest the centroid first, ties in ring order) as testing every
    ring at once, here with two walls that block the centres on part of most rings."""
    from swarm_core import circle_fit

    f = CircleFitter(P)
    pos = np.random.default_rng(5).uniform(-2.0, 2.0, size=(30, 2))
    pts = np.vstack([wall(-30, 10, 30, 10), wall(-9, -30, -9, 30)])  # free: about y <= 1.2 and x >= -0.2
    got = f.free_ring_centres(pos, pts)
    centroid = pos.mean(axis=0)
    radii = circle_fit._ring_radii(P.r_c)
    assert radii.size > 16  # several chunks of eight rings
    cand = np.vstack([centroid[None]] + [circle_fit._ring(centroid, float(r), circle_fit.RING_STEP_M) for r in radii])
    local = f._local(centroid, P.r_c + f.radius, pts)
    good = cand[f.disc_free(cand, local) & f._visible(centroid, cand, local)]
    d = np.einsum("ij,ij->i", good - centroid, good - centroid)
    want = good[np.argsort(d, kind="stable")]
    assert 0 < got.shape[0] < cand.shape[0] and np.array_equal(got, want)
    near = f.free_ring_centres(pos, pts, max_search=0.1)  # no ring inside 0.1 m: the centroid alone
    assert np.array_equal(near, want[:1]) and np.array_equal(want[0], centroid)
