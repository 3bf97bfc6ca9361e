"""Tests for swarm_core.roles: CentralPlanner, AgentBrain, MasterPlanner, WorldModel."""

import itertools

import numpy as np
import pytest
import shapely

from swarm_core.errors import ConfigError
from swarm_core.roles import AgentBrain, CentralPlanner, MasterPlanner, WorldModel, batch_commands
from swarm_core.scenario import load_scenario
from swarm_core.vocabulary import MissionPhase, RegionResult


@pytest.fixture(scope="module")
def scen():
    return load_scenario("open_field", n_agents=10)


def test_phase_values_match_mission_status_msg():
    assert [p.value for p in MissionPhase] == [0, 1, 2, 3, 4, 5]


def test_central_plan_goals_inside_footprint_and_circle(scen):
    cp = CentralPlanner(scen, scen.seed)
    world = WorldModel(scen, scen.seed)
    _, pts = world.sense()
    plan = cp.plan(world.positions, pts)
    assert plan.goals.shape == (10, 2) and plan.radius == 8.5 and plan.n == 49
    assert len({tuple(g) for g in plan.goals.round(9)}) == 10
    fp = shapely.Polygon(scen.footprint_local + plan.center)
    assert np.all(shapely.contains_xy(fp, plan.goals[:, 0], plan.goals[:, 1]))
    assert np.all(np.hypot(*(plan.goals - plan.center).T) <= plan.radius)
    assert sorted(np.unique(plan.goal_segments).tolist()) == sorted(plan.chosen_segments)
    assert np.isclose(plan.centroid_spacing, 2 * 8.5 / (3 * 49))
    assert plan.matching == "squared"
    region = cp.first_region()
    assert region.seq == 1 and region.mode == "initial" and np.array_equal(region.center, plan.center)


def test_central_plan_is_deterministic(scen):
    world = WorldModel(scen, scen.seed)
    _, pts = world.sense()
    a = CentralPlanner(scen, 1).plan(world.positions, pts)
    b = CentralPlanner(scen, 1).plan(world.positions, pts)
    assert np.array_equal(a.goals, b.goals) and np.array_equal(a.center, b.center)


def test_squared_matching_is_optimal():
    s = load_scenario("open_field", n_agents=6, seed=3)
    world = WorldModel(s, 3)
    _, pts = world.sense()
    plan = CentralPlanner(s, 3).plan(world.positions, pts)
    cost = lambda g: float(np.sum((world.positions - g) ** 2))  # noqa: E731
    best = min(cost(plan.goals[list(perm)]) for perm in itertools.permutations(range(6)))
    assert cost(plan.goals) <= best + 1e-9


def test_index_matching_option_still_available():
    s = load_scenario("open_field", n_agents=6, overrides={"matching": "index"})
    world = WorldModel(s, 0)
    _, pts = world.sense()
    assert CentralPlanner(s, 0).plan(world.positions, pts).matching == "index"


def test_formation_converged(scen):
    cp = CentralPlanner(scen, 0)
    world = WorldModel(scen, 0)
    assert not cp.formation_converged(world.positions)
    _, pts = world.sense()
    plan = cp.plan(world.positions, pts)
    assert not cp.formation_converged(world.positions)
    assert cp.formation_converged(plan.goals + 0.5 * scen.params.convergence_tol)
    assert not cp.formation_converged(plan.goals + np.array([2 * scen.params.convergence_tol, 0]))


def test_choose_master_seeded(scen):
    ids = {CentralPlanner(scen, seed).choose_master() for seed in range(30)}
    assert ids <= set(range(10)) and len(ids) > 3
    cp = CentralPlanner(scen, 7)
    assert cp.choose_master() == cp.choose_master() == CentralPlanner(scen, 7).choose_master()


def test_agent_brain_region_translation(scen):
    b = AgentBrain(2, scen.params)
    pos = np.zeros((10, 2))
    assert np.array_equal(b.command(pos), [0.0, 0.0])
    b.set_goal(np.array([3.0, 4.0]))
    b.on_region(RegionResult(np.array([1.0, 1.0]), 8.5, 1, "initial"))  # sets the reference only
    assert np.allclose(b.goal, [3.0, 4.0])
    b.on_region(RegionResult(np.array([1.5, 0.5]), 8.5, 2, "direct"))
    assert np.allclose(b.goal, [3.5, 3.5])
    b.on_region(RegionResult(np.array([9.0, 9.0]), 8.5, 2, "direct"))  # duplicate seq: ignored
    b.on_region(RegionResult(np.array([9.0, 9.0]), 8.5, 1, "initial"))  # stale: ignored
    assert np.allclose(b.goal, [3.5, 3.5])
    b.on_region(RegionResult(np.array([2.0, 0.0]), 8.5, 5, "boundary"))
    assert np.allclose(b.goal, [4.0, 3.0])


def test_region_translation_keeps_pairwise_distances(scen):
    brains = [AgentBrain(i, scen.params) for i in range(4)]
    goals = np.array([[0.0, 0.0], [1.0, 0.3], [-2.0, 5.0], [0.1, 0.1]])
    for b in brains:
        b.set_goal(goals[b.agent_id], center=np.array([0.0, 0.0]))
    for seq, c in enumerate([[0.6, 0.0], [1.2, 0.4], [1.0, 1.0]], start=2):
        for b in brains:
            b.on_region(RegionResult(np.array(c), 8.5, seq, "direct"))
    new = np.array([b.goal for b in brains])
    assert np.allclose(new - goals, [1.0, 1.0])
    d0 = np.hypot(*(goals[:, None] - goals[None]).transpose(2, 0, 1))
    d1 = np.hypot(*(new[:, None] - new[None]).transpose(2, 0, 1))
    assert np.allclose(d0, d1, atol=1e-12)


def test_command_speed_and_batch_equivalence(scen):
    rng = np.random.default_rng(0)
    pos = rng.uniform(-5, 5, size=(10, 2))
    goals = rng.uniform(-20, 20, size=(10, 2))
    single = [AgentBrain(i, scen.params) for i in range(10)]
    batch = [AgentBrain(i, scen.params) for i in range(10)]
    for b1, b2 in zip(single, batch):
        b1.set_goal(goals[b1.agent_id], center=np.zeros(2))
        b2.set_goal(goals[b2.agent_id], center=np.zeros(2))
    v1 = np.array([b.command(pos) for b in single])
    v2 = batch_commands(batch, pos)
    assert np.allclose(v1, v2, rtol=1e-12, atol=1e-12)
    assert np.all(np.hypot(*v1.T) <= scen.params.v_max + 1e-12)


def test_phase1_sync_makes_arrival_synchronous(scen):
    """With phase1_sync every agent covers the same fraction of its path at every step."""
    rng = np.random.default_rng(1)
    p = scen.params.replace(k_r=0.0)
    pos = rng.uniform(-6, 6, size=(8, 2)) * np.array([1.0, 0.5])
    goals = rng.uniform(-3, 3, size=(8, 2)) + np.array([4.0, 0.0])
    brains = [AgentBrain(i, p) for i in range(8)]
    for b in brains:
        b.set_goal(goals[b.agent_id], center=np.array([4.0, 0.0]))
    d0 = np.hypot(*(pos - goals).T)
    x = pos.copy()
    for _ in range(60):
        v = batch_commands(brains, x)
        assert np.all(np.hypot(*v.T) <= p.v_max + 1e-12)
        x = x + p.dt * v
        frac = np.hypot(*(x - goals).T) / d0
        assert np.ptp(frac) < 1e-9
        # still on the straight line start -> goal
        cross = (x - pos)[:, 0] * (goals - pos)[:, 1] - (x - pos)[:, 1] * (goals - pos)[:, 0]
        assert np.allclose(cross, 0.0, atol=1e-9)
    # Phase 2 (region seq >= 2): back to the full top speed
    for b in brains:
        b.on_region(RegionResult(np.array([4.0, 0.0]), 8.5, 1, "initial"))
        b.on_region(RegionResult(np.array([104.0, 0.0]), 8.5, 2, "direct"))
    assert np.allclose(np.hypot(*batch_commands(brains, x).T), p.v_max)


def test_set_goal_rejects_nan(scen):
    with pytest.raises(ConfigError):
        AgentBrain(0, scen.params).set_goal(np.array([np.nan, 0.0]))


def test_master_planner_sequence_and_blocked(scen):
    first = RegionResult(np.array([0.0, 0.0]), 8.5, 1, "initial")
    m = MasterPlanner(scen.params, first)
    r = m.plan(np.zeros((0, 2)))
    assert r.seq == 2 and r.mode == "direct" and np.isclose(np.hypot(*r.center), scen.params.phase2_step)
    ang = np.linspace(0, 2 * np.pi, 800)
    ring = r.center + 9.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    r2 = m.plan(ring)
    assert r2.mode == "blocked" and r2.seq == 3 and np.array_equal(r2.center, r.center) and m.blocked_reason


def test_region_mode_validated():
    with pytest.raises(ConfigError):
        RegionResult(np.zeros(2), 8.5, 1, "flying")


def test_world_model_step_sense_and_clamp(scen):
    w = WorldModel(scen, 0)
    ranges, pts = w.sense()
    assert ranges.shape == (10, scen.params.m) and pts.shape[1] == 2
    v = np.zeros((10, 2))
    v[0] = [100.0, 0.0]  # a faulty command: the world clamps to the physical top speed
    p0 = w.positions.copy()
    w.step(v)
    assert np.isclose(w.positions[0, 0] - p0[0, 0], scen.params.v_max * scen.params.dt)
    assert w.step_index == 1 and np.isclose(w.t, scen.params.dt)
    s = w.summary()
    for key in ("collisions", "min_clearance", "max_strain", "object_broken", "distance_per_agent"):
        assert key in s
    assert np.isclose(s["distance_per_agent"][0], scen.params.v_max * scen.params.dt)


def test_world_model_object_loading(scen):
    w = WorldModel(scen, 0)
    cp = CentralPlanner(scen, 0)
    _, pts = w.sense()
    plan = cp.plan(w.positions, pts)
    w.positions = plan.goals.copy()
    w.load_object(plan.center)
    st = w.object_status()
    assert st.loaded and not st.broken and len(st.supporting) == 10
    w.step(np.tile([1.0, 0.5], (10, 1)))
    st = w.object_status()
    assert st.strain < 1e-12 and st.speed_spread < 1e-12
    assert np.allclose(st.center, plan.center + np.array([1.0, 0.5]) * scen.params.dt)


def test_batch_on_region_equals_on_region(scen):
    from swarm_core.roles import batch_on_region

    goals = np.random.default_rng(3).uniform(-5, 5, size=(5, 2))
    one = [AgentBrain(i, scen.params) for i in range(5)]
    many = [AgentBrain(i, scen.params) for i in range(5)]
    for b1, b2 in zip(one, many):
        b1.set_goal(goals[b1.agent_id], center=np.zeros(2))
        b2.set_goal(goals[b2.agent_id], center=np.zeros(2))
    regions = [RegionResult(np.zeros(2), 8.5, 1, "initial"), RegionResult(np.array([0.6, 0.1]), 8.5, 2, "direct"),
               RegionResult(np.array([0.6, 0.1]), 8.5, 2, "direct"), RegionResult(np.array([1.0, 0.7]), 8.5, 3, "boundary")]
    for r in regions:
        for b in one:
            b.on_region(r)
        batch_on_region(many, r)
    for b1, b2 in zip(one, many):
        assert np.array_equal(b1.goal, b2.goal) and b1.region_seq == b2.region_seq  # one formula: exact
        assert b1.speed_limit == b2.speed_limit


@pytest.mark.parametrize("n", [10, 300, 1000])
def test_group_commands_equal_each_members_own_command_bit_for_bit(n):
    """An agent group computes its members' Eq. 1 in one call (swarm_agent.agent_group); the numbers must be the
    ones each member's own AgentBrain.command gives, bit for bit (the ROS run agrees with the headless one to 1e-9
    only if nothing moves). Rows of a large swarm would take the k-d tree without ``dense``: that must not happen."""
    import copy

    from swarm_core.roles import group_commands
    from swarm_core.sensing import RangeSensor

    s = load_scenario("open_field", n_agents=n, seed=1, check_path=False)
    p = s.params
    rng = np.random.default_rng(n)
    pos = np.asarray(s.starts, dtype=np.float64) + rng.normal(0.0, 0.02, (n, 2))
    brains = [AgentBrain(i, p) for i in range(n)]
    for b in brains[1:]:  # brain 0 has no goal: it commands zero
        b.set_goal(pos[b.agent_id] + rng.normal(0.0, 1.0, 2), center=pos.mean(axis=0))  # a pending sync limit
    members = list(range(0, n, max(1, n // 100)))[:100]
    alone = copy.deepcopy(brains)
    want = np.array([alone[i].command(pos) for i in members])
    got = group_commands([brains[i] for i in members], pos)
    assert np.array_equal(got, want)
    assert [brains[i].speed_limit for i in members] == [alone[i].speed_limit for i in members]
    # ... and the scans of all members at once equal each member's own (noise-free sensing)
    sensor = RangeSensor(list(s.obstacles), s.bounds, p.sensor_range, p.m, 0.0, 1)
    each = np.array([sensor.scan(pos[i:i + 1], p.beta)[0] for i in members])
    assert np.array_equal(sensor.scan(pos[members], p.beta), each)
