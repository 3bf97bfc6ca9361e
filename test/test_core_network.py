"""Tests for swarm_core.network (the seeded link model) and swarm_core.timed_plan (plans that survive it)."""

import math

import numpy as np
import pytest

from swarm_core.mission import HeadlessMission
from swarm_core.network import DelayedInbox, NetworkConfigError, NetworkModel, NetworkSpec, parse_net
from swarm_core.network.draws import unit_draws
from swarm_core.params import Params
from swarm_core.pose_view import PoseView
from swarm_core.scenario import load_scenario
from swarm_core.timed_plan import CirclePath, MasterPath, plan_timing


def test_parse_net_sets_every_class_and_per_class_overrides():
    spec = parse_net("loss=0.1,delay=0.05,jitter=0.02,scan.loss=0.3,outage=20-25,seed=7")
    assert spec.enabled and spec.seed == 7 and spec.outages == ((20.0, 25.0),)
    assert spec.link("region").loss == 0.1 and spec.link("region").delay == 0.05
    assert spec.link("scan").loss == 0.3 and spec.link("scan").jitter == 0.02
    assert NetworkSpec.from_dict(spec.to_dict()) == spec
    assert not parse_net("").enabled and not parse_net("off").enabled


@pytest.mark.parametrize("text, field", [("loss=1.5", "loss"), ("delay=-1", "delay"), ("lossy=1", "lossy"),
                                         ("foo.loss=0.1", "foo"), ("loss=abc", "loss"), ("outage=5", "outage")])
def test_parse_net_rejects_bad_input_naming_the_field(text, field):
    with pytest.raises(NetworkConfigError, match=field) as err:
        parse_net(text)
    assert "Fix:" in str(err.value)


def test_draws_depend_only_on_the_message_not_on_call_order():
    a = unit_draws(1, "region", "robot_0", "robot_3", 12)
    unit_draws(1, "region", "robot_0", "robot_4", 12)
    assert unit_draws(1, "region", "robot_0", "robot_3", 12) == a
    assert unit_draws(2, "region", "robot_0", "robot_3", 12) != a
    assert all(0.0 <= u < 1.0 for u in a)


def test_fates_follow_the_spec_and_are_counted():
    model = NetworkModel(parse_net("loss=0.2,delay=0.05,jitter=0.02,seed=3"))
    fates = [model.fate("scan", "robot_1", "robot_0", k, 0.0) for k in range(20000)]
    lost = sum(f.lost for f in fates)
    assert abs(lost / 20000 - 0.2) < 0.015
    delays = [f.delay for f in fates if not f.lost]
    assert 0.03 - 1e-12 <= min(delays) and max(delays) <= 0.07 + 1e-12
    assert abs(np.mean(delays) - 0.05) < 0.002
    counts = model.counters.to_dict()["scan"]
    assert counts["sent"] == 20000 and counts["lost"] == lost and counts["delayed"] == 20000 - lost


def test_reliable_plans_are_resent_not_lost_and_local_links_are_exempt():
    model = NetworkModel(parse_net("loss=0.5,delay=0.01,retransmit=0.1"))
    fates = [model.fate("plan", "central", f"robot_{k % 7}", k, 0.0) for k in range(2000)]
    assert not any(f.lost for f in fates)
    assert any(f.attempts > 1 and f.delay >= 0.1 for f in fates)
    assert model.counters.to_dict()["plan"]["retransmitted"] > 0
    assert model.fate("region", "robot_2", "robot_2", 1, 0.0).delay == 0.0  # its own plan: robot-local


def test_outage_loses_every_copy_sent_in_it():
    model = NetworkModel(parse_net("outage=10-12"))
    assert model.fate("scan", "robot_1", "robot_0", 1, 10.5).lost
    assert not model.fate("scan", "robot_1", "robot_0", 1, 12.0).lost
    assert model.fate("plan", "central", "robot_0", 1, 11.0).delay >= 1.0  # re-sent after the outage


def test_inbox_releases_in_arrival_order():
    box = DelayedInbox()
    box.put(0.3, "late")
    box.put(0.1, "early")
    box.put(math.inf, "lost")
    assert box.take(0.05) == []
    assert box.take(1.0) == ["early", "late"] and len(box) == 0


def _plans(n=6, period=0.5, lead=1.2):
    path = MasterPath(np.zeros(2), knots=6)
    out = []
    for s in range(2, 2 + n):
        t_dec = (s - 2) * period
        out.append((s, path.add(s, np.array([0.6 * (s - 1), 0.1 * s]), t_dec, t_dec + lead, period)))
    return out


def test_out_of_order_and_duplicate_plans_never_move_the_path_backwards():
    plans = _plans()
    grid = np.linspace(0.0, 6.0, 121)
    ref = CirclePath(np.zeros(2))
    for s, knots in plans:
        ref.hold(s, knots)
    mixed = CirclePath(np.zeros(2))
    for s, knots in [plans[5], plans[3], plans[5], plans[0], plans[4], plans[1], plans[2], plans[3]]:
        before = [mixed.center_at(t) for t in grid if t >= mixed.start_time]
        newest = mixed.newest_seq
        mixed.hold(s, knots)
        assert mixed.newest_seq >= newest
        after = [mixed.center_at(t) for t in grid if t >= mixed.start_time]
        # what the newest plan held says about its own span never changes
        if newest:
            span = [t for t in grid if t >= dict(plans_by_seq(plans))[newest][0][0]]
            assert np.allclose([mixed.center_at(t) for t in span], [ref.center_at(t) for t in span])
        assert len(after) >= len(before) or newest == 0
    assert np.allclose([mixed.center_at(t) for t in grid], [ref.center_at(t) for t in grid])
    assert mixed.hold(*plans[2]) is False  # a duplicate is refused


def plans_by_seq(plans):
    return [(s, k) for s, k in plans]


def test_a_lost_region_message_costs_nothing():
    plans = _plans()
    full, missing = CirclePath(np.zeros(2)), CirclePath(np.zeros(2))
    for s, knots in plans:
        full.hold(s, knots)
        if s != 4:
            missing.hold(s, knots)
    grid = np.linspace(0.0, 6.0, 241)
    assert np.allclose([full.center_at(t) for t in grid], [missing.center_at(t) for t in grid])


def test_plan_timing_plans_further_ahead_for_more_loss():
    p = Params()
    t0, t1, t2 = plan_timing(p), plan_timing(p, 0.07, 0.1, 0.1), plan_timing(p, 0.15, 0.3, 0.1)
    assert t0.segments_ahead == 1 and t0.lead == pytest.approx(p.replan_period + p.dt)
    assert t1.segments_ahead < t2.segments_ahead and t1.lead < t2.lead
    assert 0.1 ** (t1.segments_ahead + 1) <= 1e-6 * (1 + 1e-9) and t2.knots >= t2.segments_ahead + 3


def test_the_lead_covers_a_plan_copys_transmission_under_a_bandwidth_cap():
    from swarm_core.mission_timed import confirm_bound_of, plan_delay_bound, timing_for_spec
    from swarm_core.network import sizes

    p = Params()
    free, capped = parse_net("loss=0.1,delay=0.05,jitter=0.02"), parse_net("loss=0.1,delay=0.05,jitter=0.02,bandwidth=10000")
    knots = timing_for_spec(p, free).knots
    assert knots == 8  # 10 % loss: 5 segments ahead + 3
    region_tx = 8.0 * sizes.region_bytes(knots) / 10000  # 0.22 s on the link per copy
    goals_tx = 8.0 * sizes.goals_bytes(p.n_agents) / 10000
    assert plan_delay_bound(p, free) == pytest.approx(0.07)
    assert plan_delay_bound(p, capped) == pytest.approx(0.07 + max(region_tx, goals_tx))
    # the lead has two delay bounds (the plan out, the confirming scans back): both grow by the transmission
    assert timing_for_spec(p, capped).lead - timing_for_spec(p, free).lead == pytest.approx(2 * max(region_tx, goals_tx))
    assert confirm_bound_of(capped, p) == pytest.approx(0.07 + region_tx) and confirm_bound_of(capped) == pytest.approx(0.07)


def test_pose_view_ignores_old_samples_and_moves_with_the_formation():
    view = PoseView()
    view.hold(1.0, np.array([[0.0, 0.0], [1.0, 0.0]]))
    view.hold(1.1, np.array([[0.1, 0.0], [1.1, 0.0]]))
    assert not view.hold(1.05, np.zeros((2, 2)))
    assert np.allclose(view.at(1.3), [[0.3, 0.0], [1.3, 0.0]])  # velocity of the last two samples
    assert np.allclose(view.at(1.3, own=(0, np.array([0.5, 0.2]))), [[0.5, 0.2], [1.5, 0.2]])  # rigid


def _fly(net, n=4, **over):
    s = load_scenario("open_field", n_agents=n, seed=2, overrides=over or None)
    return HeadlessMission(s, network=parse_net(net)).run().summary


def test_headless_over_a_lossy_network_arrives_intact_and_is_deterministic():
    a = _fly("loss=0.2,delay=0.1,jitter=0.05")
    b = _fly("loss=0.2,delay=0.1,jitter=0.05")
    perfect = _fly("", plan_timing="timed")
    assert a["reached_target"] and not a["object_broken"], a["failure_reason"]
    assert a["total_time_s"] == b["total_time_s"] and a["network"]["counts"] == b["network"]["counts"]
    assert a["total_time_s"] <= 1.1 * perfect["total_time_s"]
    assert a["max_support_offset"] < 1e-3  # pads barely loaded: the agents agree on the plan
    counts = a["network"]["counts"]
    assert counts["region"]["lost"] > 0 and counts["scan"]["lost"] > 0 and counts["pose"]["delayed"] > 0
    assert a["network"]["spec"]["classes"]["region"]["loss"] == 0.2 and a["plan_timing"] == "timed"


def test_long_outage_makes_the_swarm_stop_together_and_resume():
    """Every link down for 10 s mid-transport: the agents stop on the last confirmed circle, together."""
    r = _fly("outage=40-50")
    base = _fly("", plan_timing="timed")
    assert r["reached_target"] and not r["object_broken"], r["failure_reason"]
    assert r["max_support_offset"] < 1e-3
    assert base["total_time_s"] < r["total_time_s"] <= base["total_time_s"] + 12.0


def test_batched_views_equal_one_agent_at_a_time():
    from swarm_core.dynamics import eq1_velocity, eq1_velocity_views

    rng = np.random.default_rng(4)
    p = Params()
    base = rng.uniform(0, 0.5, size=(6, 2))
    views = base[None] + rng.normal(0, 0.02, size=(6, 6, 2))
    goals = base + 0.3
    batched = eq1_velocity_views(views, goals, p)
    for i in range(6):
        assert np.array_equal(batched[i], eq1_velocity(views[i], goals[i][None], p, rows=[i])[0])


def test_ros_nodes_run_both_plan_timings_and_refuse_an_unknown_one():
    import types

    from swarm_core.errors import ConfigError
    from swarm_core.timed_plan import check_ros_timing

    for lockstep in (True, False):  # ROS lockstep and real time fly timed plans (--net) as well as step timing
        check_ros_timing(Params(), lockstep=lockstep)
        check_ros_timing(Params(plan_timing="timed"), lockstep=lockstep)
    with pytest.raises(ConfigError, match="plan_timing") as err:
        check_ros_timing(types.SimpleNamespace(plan_timing="someday"))  # type: ignore[arg-type]
    assert "Fix:" in str(err.value)
