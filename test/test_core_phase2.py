"""Tests for swarm_core.phase2 (paper Eqs. 15-17, corrected)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.distance import pdist

from swarm_core import phase2
from swarm_core.assignment import assign_goals
from swarm_core.errors import ConfigError

coords = st.floats(-1e3, 1e3)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 1_000_000), coords, coords, coords, coords)
def test_translation_keeps_shape_and_equals_polar_eq16(seed, ox, oy, nx, ny):
    rng = np.random.default_rng(seed)
    old, new = np.array([ox, oy]), np.array([nx, ny])
    goals = old + rng.uniform(-8.5, 8.5, (rng.integers(1, 20), 2))
    moved = phase2.translate_goals(goals, old, new)
    scale = 1e-12 * max(1.0, np.abs(goals).max(), np.abs(new).max())
    # every pairwise distance is kept
    if goals.shape[0] > 1:
        assert np.allclose(pdist(moved), pdist(goals), rtol=0, atol=10 * scale)
    # Eq. 17: each goal moves by exactly the centre's displacement
    step = np.linalg.norm(moved - goals, axis=1)
    assert np.allclose(step, np.linalg.norm(new - old), rtol=0, atol=10 * scale)
    # same as the literal polar Eq. 16 with atan2
    assert np.allclose(phase2.eq16_goal_polar(goals, old, new), moved, rtol=0, atol=100 * scale)
    for g, m in zip(goals, moved):
        assert np.allclose(phase2.eq16_goal_polar(g, old, new), m, rtol=0, atol=100 * scale)


def test_relative_layout_kept_over_many_updates():
    goals0 = assign_goals([0.0, 0.0], 8.5, 49, np.array([[-5, -3], [5, -3], [5, 3], [-5, 3]], float), 10).goals
    goals, center = goals0.copy(), np.zeros(2)
    rng = np.random.default_rng(0)
    for _ in range(1000):
        new_center = center + rng.uniform(-0.6, 0.6, 2)
        goals = phase2.translate_goals(goals, center, new_center)
        center = new_center
    assert np.allclose(goals - center, goals0, atol=1e-10)
    assert np.allclose(pdist(goals), pdist(goals0), atol=1e-10)


def test_single_goal_and_bad_input():
    assert np.allclose(phase2.translate_goals(np.array([1.0, 2.0]), [0, 0], [3, -1]), [4.0, 1.0])
    with pytest.raises(ConfigError):
        phase2.translate_goals(np.zeros((3, 3)), [0, 0], [1, 1])
    with pytest.raises(ConfigError):
        phase2.translate_goals(np.zeros((3, 2)), [0, 0, 0], [1, 1])
