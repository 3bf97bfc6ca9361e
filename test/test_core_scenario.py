"""Tests for swarm_core.scenario and swarm_core.worldgen: loading, validation, bad input."""

import copy

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import given, settings, strategies as st

from swarm_core.errors import ConfigError
from swarm_core.scenario import (builtin_scenarios, load_scenario, random_scenario, sample_region, scenario_from_dict,
                                 scenario_from_plain, scenario_to_dict)
from swarm_core.worldgen import random_world

BASE = {
    "name": "t",
    "bounds": {"min": [-15.0, -15.0], "max": [60.0, 60.0]},
    "obstacles": [],
    "starts": {"region": {"min": [-4.0, -4.0], "max": [4.0, 4.0]}, "min_spacing": 0.5},
    "target": [40.0, 40.0],
    "footprint": {"rectangle": {"width": 10.0, "height": 6.0}},
    "params": {"n_agents": 6},
}


def make(**changes):
    d = copy.deepcopy(BASE)
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d


def err(data, **kw) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(data, where="t.yaml", **kw)
    return info.value


def test_builtins_listed_and_load():
    names = builtin_scenarios()
    assert {"narrow_corners", "nonconvex_hexagon", "open_field"} <= set(names)
    for name in names:
        s = load_scenario(name)
        assert s.name == name
        assert s.starts.shape == (s.params.n_agents, 2)
        assert np.allclose(s.target, s.params.target)
        assert s.params.k_c == 5.0 and s.params.r_c == 8.5 and s.params.n == 49 and s.params.m == 8


def test_builtin_target_is_table1_and_agent_count_override():
    s = load_scenario("narrow_corners", n_agents=3, seed=4)
    assert s.n_agents == 3 and s.seed == 4 and s.target.tolist() == [100.0, 100.0]


def test_open_field_supports_1000_agents():
    s = load_scenario("open_field", n_agents=1000)
    assert s.starts.shape == (1000, 2)


def test_same_seed_same_starts_other_seed_other_starts():
    a = load_scenario("open_field", seed=5).starts
    b = load_scenario("open_field", seed=5).starts
    c = load_scenario("open_field", seed=6).starts
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_overrides_apply_and_are_validated():
    s = load_scenario("narrow_corners", overrides={"v_max": 1.0})
    assert s.params.v_max == 1.0
    with pytest.raises(ConfigError) as info:
        load_scenario("narrow_corners", overrides={"v_maxx": 1.0})
    assert info.value.field.endswith("v_maxx") and "v_max" in info.value.fix


def test_unknown_scenario_lists_builtins():
    with pytest.raises(ConfigError) as info:
        load_scenario("no_such_world")
    assert info.value.field == "scenario"
    assert "narrow_corners" in info.value.fix and "open_field" in info.value.fix


def test_missing_file():
    with pytest.raises(ConfigError) as info:
        load_scenario("/nonexistent/world.yaml")
    assert info.value.field == "scenario" and "does not exist" in info.value.reason


def test_malformed_yaml_names_line(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: bad\nbounds: {min: [0, 0], max: [10, 10]\nstarts: [[1, 1]]\n")
    with pytest.raises(ConfigError) as info:
        load_scenario(str(f))
    assert info.value.field == "bad.yaml"
    assert "malformed YAML at line" in info.value.reason


def test_yaml_file_round_trip(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text(yaml.safe_dump(BASE))
    s = load_scenario(str(f))
    assert s.n_agents == 6 and s.name == "t"


@pytest.mark.parametrize("value, fragment", [("fast", "expected a number"), ("1.5 m/s", "no suffix"),
                                             ([1, 2], "expected a number")])
def test_wrong_type_or_unit(value, fragment):
    e = err(make(params={"v_max": value}))
    assert e.field.endswith("params.v_max") and fragment in e.reason


def test_wrong_type_in_geometry():
    e = err(make(target=["a", 3]))
    assert e.field == "t.yaml.target[0]"


def test_unknown_and_missing_top_keys():
    assert err(make(obstacels=[])).field == "t.yaml.obstacels"
    assert err(make(target=None)).field == "t.yaml.target"


def test_non_simple_polygon_rejected():
    bowtie = [[10, 10], [20, 20], [20, 10], [10, 20]]
    e = err(make(obstacles=[bowtie]))
    assert e.field == "t.yaml.obstacles[0]" and "simple polygon" in e.reason
    e = err(make(footprint={"polygon": bowtie}))
    assert e.field.startswith("t.yaml.footprint")


def test_start_inside_obstacle():
    e = err(make(starts=[[1, 1], [2, 2], [30, 30]], params={"n_agents": 3},
                 obstacles=[{"rectangle": {"center": [30, 30], "width": 2, "height": 2}}]))
    assert e.field == "t.yaml.starts[2]" and "obstacle" in e.reason


def test_start_outside_bounds_and_too_close():
    assert err(make(starts=[[1, 1], [-20, 0], [2, 2]], params={"n_agents": 3})).field == "t.yaml.starts[1]"
    e = err(make(starts=[[1, 1], [1.01, 1.0], [3, 3]], params={"n_agents": 3}))
    assert e.field.startswith("t.yaml.starts[") and "apart" in e.reason


def test_too_few_explicit_starts():
    e = err(make(starts=[[1, 1], [2, 2]], params={"n_agents": 5}))
    assert e.field == "t.yaml.starts" and "5" in e.reason


def test_start_region_too_small():
    e = err(make(starts={"region": {"min": [0, 0], "max": [1, 1]}, "min_spacing": 0.5}, params={"n_agents": 50}))
    assert e.field == "t.yaml.starts.region"


def test_target_inside_obstacle_or_outside_bounds():
    e = err(make(obstacles=[{"rectangle": {"center": [40, 40], "width": 4, "height": 4}}]))
    assert e.field == "t.yaml.target" and "inside an obstacle" in e.reason
    e = err(make(target=[100.0, 100.0]))
    assert e.field == "t.yaml.target" and "outside the bounds" in e.reason


def test_target_without_room_for_the_circle():
    e = err(make(target=[55.0, 55.0]))
    assert e.field == "t.yaml.target" and "Assumption 2" in e.reason


def test_object_larger_than_circle_assumption1():
    e = err(make(footprint={"rectangle": {"width": 16.0, "height": 8.0}}))  # half-diagonal 8.94 > 8.5
    assert e.field == "t.yaml.footprint" and "Assumption 1" in e.reason


def test_theorem1_violation():
    e = err(make(params={"n": 60}))
    assert e.field.endswith("params.n") and "Theorem 1" in e.reason


def test_more_agents_than_goals():
    e = err(make(footprint={"rectangle": {"width": 1.0, "height": 1.0}}, params={"n_agents": 40}))
    assert e.field == "n_agents" and "goals" in e.reason


def test_too_few_agents_to_hold_the_object():
    e = err(make(params={"n_agents": 2}))
    assert e.field == "n_agents" and "at least 3" in e.reason


def test_odd_agent_count_is_handled():
    s = scenario_from_dict(make(params={"n_agents": 7}))
    assert s.n_agents == 7


def test_no_path_assumption2():
    wall = [[-15, 20], [60, 20], [60, 22], [-15, 22]]  # wall across the whole world
    e = err(make(obstacles=[wall]))
    assert e.field == "t.yaml: path" and "Assumption 2" in e.reason
    gap = [[-15, 20], [20, 20], [20, 22], [-15, 22]], [[35, 20], [60, 20], [60, 22], [35, 22]]  # 15 m gap < 17.6 m
    e = err(make(obstacles=list(gap)))
    assert e.field == "t.yaml: path"
    wide = [[-15, 20], [10, 20], [10, 22], [-15, 22]], [[35, 20], [60, 20], [60, 22], [35, 22]]  # 25 m gap
    scenario_from_dict(make(obstacles=list(wide)))


def test_corridor_walls_and_loop_rejected():
    d = make(bounds={"min": [-15, -15], "max": [60, 60]},
             corridors={"width": 19.0, "paths": [[[-20, 0], [40, 0], [40, 40]]]}, target=[40.0, 40.0])
    s = scenario_from_dict(d)
    assert len(s.obstacles) >= 1
    walls = shapely.union_all([shapely.Polygon(o) for o in s.obstacles])
    assert not walls.intersects(shapely.Point(20, 0)) and walls.intersects(shapely.Point(20, 30))
    loop = make(corridors={"width": 19.0, "paths": [[[0, 0], [40, 0], [40, 40], [0, 40], [0, 0]]]})
    assert err(loop).field == "t.yaml.corridors"


def test_hexagon_and_polygon_footprints():
    s = scenario_from_dict(make(footprint={"hexagon": {"radius": 6.0}}))
    assert s.footprint_local.shape == (6, 2)
    assert np.allclose(np.hypot(*s.footprint_local.T), 6.0)
    s = scenario_from_dict(make(footprint={"polygon": [[-5, -3], [5, -3], [0, 4]]}))
    assert s.footprint_local.shape == (3, 2)
    assert err(make(footprint={"circle": {"radius": 3}})).field == "t.yaml.footprint.circle"


def test_to_dict_round_trip():
    s = load_scenario("nonconvex_hexagon", n_agents=4)
    d = scenario_to_dict(s)
    yaml.safe_dump(d)  # plain types only
    s2 = scenario_from_plain(d)
    assert np.array_equal(s2.starts, s.starts) and s2.params == s.params
    assert all(np.array_equal(a, b) for a, b in zip(s2.obstacles, s.obstacles))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 60), spacing=st.floats(0.1, 1.0), seed=st.integers(0, 10_000))
def test_start_region_spacing_property(n, spacing, seed):
    lo, hi = np.array([0.0, 0.0]), np.array([20.0, 20.0])
    try:
        pts = sample_region(lo, hi, n, spacing, np.random.default_rng(seed))
    except ConfigError:
        assert (20.0 // (2 * spacing)) ** 2 < n
        return
    assert pts.shape == (n, 2)
    assert np.all(pts >= lo) and np.all(pts <= hi)
    if n > 1:
        d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() >= spacing - 1e-12


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_worlds_have_a_path_and_are_seeded(seed):
    s = random_scenario(seed)  # validated, including the Assumption 2 path check
    assert len(s.obstacles) > 5
    assert random_world(seed) == random_world(seed)
    assert random_world(seed) != random_world(seed + 1)
    assert load_scenario(f"random:{seed}").starts.tolist() == s.starts.tolist()


def test_random_world_name_fixes_the_world_and_seed_only_the_mission():
    """``random:<w>`` with a seed is world w with that mission seed (starts), never world <seed>."""
    w19 = load_scenario("random:19")
    w19s1 = load_scenario("random:19", seed=1)
    assert w19s1.name == "random_19" and w19s1.seed == 1 and w19.seed == 19
    assert [o.tolist() for o in w19s1.obstacles] == [o.tolist() for o in w19.obstacles]
    assert [o.tolist() for o in w19s1.obstacles] != [o.tolist() for o in load_scenario("random:1").obstacles]
    assert w19s1.starts.tolist() != w19.starts.tolist()
    assert load_scenario("random", seed=4).name == "random_4"  # bare "random": the world of the seed


def test_random_name_malformed():
    with pytest.raises(ConfigError):
        load_scenario("random:x")
