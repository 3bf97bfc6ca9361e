"""swarm_core.protocol: the pure decision steps (Phase 1 schedule, phases, planner in charge, re-plan
steps, arrival, ETA, master terms and liveness) and swarm_core.reasons; checked against a headless run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_core.errors import ConfigError
from swarm_core.mission import HeadlessMission
from swarm_core.protocol import (LOAD_SLACK_S, CentralAction, Phase1Schedule, Planner, Schedule, Term,
                                 agent_timeout, designation_due, distance_to_target, first_term, load_held,
                                 master_heard_s, master_timeout, phase_in_force, planner_in_charge,
                                 realtime_gone_before_loading, silent, successor, timed_out)
from swarm_core.params import Params
from swarm_core.reasons import broken_reason, collision_reason, timeout_reason
from swarm_core.scenario import load_scenario
from swarm_core.vocabulary import MissionPhase

P = MissionPhase


# ------------------------------------------------------------------------------ Phase 1 schedule
def test_phase1_schedule_walks_plan_formation_hold_designate_done():
    sch = Phase1Schedule(dt=0.05, load_duration=1.0)
    assert sch.action(0) is CentralAction.PLAN
    sch.planned(0)
    assert [sch.action(k) for k in (1, 2, 50)] == [CentralAction.AWAIT_FORMATION] * 3
    sch.loaded(7)  # k_c = 7
    assert sch.load_time_ns == 350_000_000
    # (k - 7) * 0.05 >= 1.0 first at k = 27, although 20 * 0.05 is 1.0000000000000002 or 0.9999999999999999
    assert [sch.action(k) for k in (7, 8, 26)] == [CentralAction.HOLD] * 3
    assert sch.action(27) is CentralAction.DESIGNATE
    assert sch.first_master_step is None
    sch.designated(27)
    assert sch.action(28) is CentralAction.DONE and sch.first_master_step == 28


def test_phase1_schedule_real_time_hold_uses_sim_time_of_the_data():
    sch = Phase1Schedule(dt=0.05, load_duration=1.0)
    sch.planned(0)
    sch.loaded(3, time_ns=10_000_000_000)
    assert sch.action(3, now_ns=10_999_999_000) is CentralAction.HOLD
    assert sch.action(3, now_ns=11_000_000_000) is CentralAction.DESIGNATE  # step count is not used


def test_load_hold_slack_is_one_nanosecond():
    assert load_held(1.0 - 0.5 * LOAD_SLACK_S, 1.0)
    assert not load_held(1.0 - 2 * LOAD_SLACK_S, 1.0)
    assert not designation_due(5, 5, 0.05, 0.0)  # never in the convergence step itself
    assert designation_due(6, 5, 0.05, 0.0)


@settings(max_examples=200, deadline=None)
@given(dt=st.sampled_from([0.01, 0.02, 0.05, 0.1, 0.125, 0.2]), hold_steps=st.integers(0, 80),
       k_c=st.integers(1, 10_000))
def test_designation_is_the_first_step_held_long_enough(dt, hold_steps, k_c):
    """With load_duration a whole number of steps, k_d = k_c + max(1, that number) (float round-off absorbed)."""
    load_duration = hold_steps * dt
    due = [k for k in range(k_c, k_c + hold_steps + 3) if designation_due(k, k_c, dt, load_duration)]
    assert due[0] == k_c + max(1, hold_steps)
    assert due == list(range(due[0], k_c + hold_steps + 3))  # stays due afterwards


# ------------------------------------------------------------------------------ phases
def test_phase_in_force_follows_the_plans_in_force():
    assert phase_in_force(P.PLANNING, 0, 0, 0) == P.PLANNING
    assert phase_in_force(P.PLANNING, 1, 0, 0) == P.FORMING
    assert phase_in_force(P.FORMING, 1, 0, 0) == P.FORMING
    assert phase_in_force(P.FORMING, 1, 1, 0) == P.LOADING
    assert phase_in_force(P.LOADING, 1, 1, 1) == P.TRANSPORTING
    assert phase_in_force(P.TRANSPORTING, 1, 1, 1, arrived=True) == P.ARRIVED
    assert phase_in_force(P.PLANNING, 1, 1, 1) == P.TRANSPORTING  # several plans at once chain
    assert phase_in_force(P.FORMING, 1, 0, 1) == P.FORMING  # no master before the load
    for final in (P.ARRIVED, P.FAILED):
        assert phase_in_force(final, 0, 0, 0) == final and phase_in_force(final, 1, 1, 1, True) == final


@given(seqs=st.lists(st.tuples(st.integers(0, 1), st.integers(0, 1), st.integers(0, 1)), min_size=1, max_size=12))
def test_phase_never_goes_back_while_plans_accumulate(seqs):
    phase, g, ld, m = P.PLANNING, 0, 0, 0
    for dg, dl, dm in seqs:
        g, ld, m = max(g, dg), max(ld, dl), max(m, dm)
        new = phase_in_force(phase, g, ld, m)
        assert new >= phase
        phase = new


# ------------------------------------------------------------------------------ planner in charge
def test_planner_in_charge_is_central_until_a_term_is_in_force():
    assert planner_in_charge(0, -1) == Planner(0, -1) and planner_in_charge(0, -1).name == "central"
    assert planner_in_charge(0, 4).is_central  # designation known, not yet in force
    assert planner_in_charge(1, -1).is_central  # term in force but the master's id not known yet
    master = planner_in_charge(2, 7)
    assert not master.is_central and master.name == "robot_7" and master.term == 2 and master.agent_id == 7
    assert first_term(7, 30).planner == planner_in_charge(1, 7)


# ------------------------------------------------------------------------------ Phase 2
def _schedule(**kw) -> Schedule:
    return Schedule.of(Params(**kw))


def test_replan_steps_arrival_and_master_plans():
    sc = _schedule(dt=0.05, replan_period=0.5, arrival_tol=0.5)
    assert sc.replan_every == 10
    assert [k for k in range(0, 45) if sc.is_replan_step(k, 13)] == [13, 23, 33, 43]
    assert sc.arrived("arrived", 0.5) and not sc.arrived("arrived", 0.5000001)
    assert not sc.arrived("direct", 0.0) and not sc.arrived(None, 0.0)
    assert sc.master_plans(23, 13, "direct", 0.1)
    assert not sc.master_plans(24, 13, "direct", 0.1)
    assert not sc.master_plans(23, 13, "arrived", 0.1)  # arrived: the master stops planning
    assert sc.master_plans(23, 13, "arrived", 0.6)  # centred on T but the object is not there yet
    assert sc.region_blocked("blocked") and not any(sc.region_blocked(m) for m in ("initial", "direct", None))


def test_real_time_replan_period():
    sc = _schedule(dt=0.05, replan_period=0.5)
    assert sc.replan_due(123, None)
    assert not sc.replan_due(1_499_999_999, 1_000_000_000) and sc.replan_due(1_500_000_000, 1_000_000_000)
    # real time: plans stamped on the term's grid, whatever the master's lateness (36.55 s -> 36.50 s)
    assert sc.replan_slot_ns(36_550_000_000, None) == 36_550_000_000  # the term's first plan: its own time
    assert sc.replan_slot_ns(36_550_000_000, 30_000_000_000) == 36_500_000_000
    assert sc.replan_slot_ns(36_499_999_999, 30_000_000_000) == 36_000_000_000
    assert sc.replan_slot_ns(37_400_000_000, 30_000_000_000) == 37_000_000_000  # a missed slot is skipped


def test_eta_and_distance_to_target():
    sc = _schedule(v_max=2.0, phase2_step=0.6, replan_period=0.5)
    assert math.isclose(sc.transport_speed, 1.2)
    assert sc.eta_s(P.TRANSPORTING, 12.0) == 12.0 / min(2.0, 0.6 / 0.5)
    assert sc.eta_s(P.ARRIVED, 3.0) == 0.0
    assert all(sc.eta_s(ph, 3.0) is None for ph in (P.PLANNING, P.FORMING, P.LOADING, P.FAILED))
    assert _schedule(v_max=0.5, phase2_step=0.6, replan_period=0.5).eta_s(P.TRANSPORTING, 1.0) == 2.0
    target = np.array([3.0, 4.0])
    pos = np.array([[0.0, 0.0], [2.0, 0.0]])
    assert distance_to_target(target, None, None, pos) == math.hypot(2.0, 4.0)
    assert distance_to_target(target, None, np.array([0.0, 0.0]), pos) == 5.0
    assert distance_to_target(target, np.array([3.0, 0.0]), np.array([0.0, 0.0]), pos) == 4.0


# ------------------------------------------------------------------------------ terms and liveness
def test_terms_and_succession():
    t1 = first_term(3, 40)
    assert (t1.number, t1.master_id, t1.first_step, t1.reason) == (1, 3, 41, "initial random choice")
    t2 = successor(t1, 5, alive=[0, 1, 2, 4], step=90)
    assert (t2.number, t2.master_id, t2.decided_step, t2.first_step) == (2, 4, 90, 91)
    assert "robot_3" in t2.reason and "term 1" in t2.reason
    assert successor(t2, 5, alive=[1, 2], step=95).master_id == 1  # wraps around, skips the silent 0
    assert successor(t1, 5, alive=[3], step=90) is None  # only the silent master itself
    assert successor(first_term(0, 1), 1, alive=[0], step=2) is None
    with pytest.raises(ConfigError, match="term"):
        Term(number=0, master_id=1, decided_step=0)
    with pytest.raises(ConfigError, match="master_id"):
        Term(number=1, master_id=-1, decided_step=0)
    with pytest.raises(ConfigError, match="n_agents"):
        successor(t1, 0, alive=[], step=0)


@given(n=st.integers(1, 40), master=st.integers(0, 39), term=st.integers(1, 9),
       alive=st.sets(st.integers(0, 39)))
def test_successor_is_the_next_live_agent_in_cyclic_order(n, master, term, alive):
    master %= n
    alive = {a for a in alive if a < n}
    nxt = successor(Term(term, master, 10), n, alive, step=11)
    others = alive - {master}
    if not others:
        assert nxt is None
        return
    assert nxt.number == term + 1 and nxt.master_id in others and nxt.decided_step == 11
    gap = (nxt.master_id - master) % n
    assert all((a - master) % n > gap for a in others if a != nxt.master_id)


def test_liveness_timeouts():
    assert not master_timeout(10.0, 11.9, 2.0) and master_timeout(10.0, 12.0, 2.0)
    assert agent_timeout({0: 5.0, 1: 9.5, 2: 7.9, 3: 8.0}, 10.0, 2.0) == [0, 2, 3]
    assert agent_timeout({}, 10.0, 2.0) == []
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="master_timeout"):
            master_timeout(0.0, 1.0, bad)
        with pytest.raises(ConfigError, match="agent_timeout"):
            agent_timeout({0: 0.0}, 1.0, bad)


def test_realtime_and_lockstep_liveness_share_one_comparison():
    # real time: heard at the designation's stamp, then at each plan's stamp; silent after the timeout on the
    # agent's own clock (the sample it acts on)
    heard = master_heard_s(20.0, [21.0, 21.5, 22.0])
    assert heard == 22.0 and master_heard_s(20.0) == 20.0 and master_heard_s(20.0, [19.5]) == 20.0
    assert not master_timeout(heard, 24.95, 3.0) and master_timeout(heard, 25.0, 3.0)
    # lockstep: 6 missed steps of 0.05 s are 0.3 s; both go through timed_out
    assert silent(10, 17, 0.05, 0.3) and not silent(10, 16, 0.05, 0.3)
    assert timed_out(6 * 0.05, 0.3) and not timed_out(0.29, 0.3)
    with pytest.raises(ConfigError, match="agent_timeout"):
        timed_out(1.0, 0.0, "agent_timeout")


# ------------------------------------------------------------------------------ reasons
def test_failure_reason_texts():
    assert collision_reason({4, 2}, set(), 3.14159) == "collision: agent(s) [2, 4] hit an obstacle at t = 3.14 s"
    assert collision_reason(set(), {(5, 6), (1, 3)}, 2.0) == "collision: agents [1, 3] touched at t = 2.00 s"
    assert collision_reason([1], [(0, 1)], 0.0).startswith("collision: agent(s) [1] hit")
    assert timeout_reason(600.0) == "timeout: not arrived after 600.0 s"
    assert broken_reason("strain 0.3 > 0.2") == "object broken: strain 0.3 > 0.2"


# ------------------------------------------------------------------------------ against a headless run
def test_headless_mission_follows_the_protocol():
    """The recorded phases, the designation step and the Phase 2 plan steps of a whole headless mission
    are the ones the protocol functions give."""
    s = load_scenario("open_field", n_agents=4)
    p = s.params
    r = HeadlessMission(s).run()
    assert r.arrived
    phase = r.trajectories["phase"].astype(int)
    k_c = int(np.flatnonzero(phase == P.FORMING)[-1])
    k_d = int(np.flatnonzero(phase == P.TRANSPORTING)[0]) - 1
    assert phase[k_c + 1] == P.LOADING and phase[k_d] == P.LOADING
    assert designation_due(k_d, k_c, p.dt, p.load_duration)
    assert not designation_due(k_d - 1, k_c, p.dt, p.load_duration)
    sc = Schedule.of(p)
    regions = r.trajectories["regions"]
    plan_steps = regions[regions[:, 0] >= 2, 4].astype(int)
    k_arrive = int(np.flatnonzero(phase == P.ARRIVED)[0]) - 1
    expected = [k for k in range(k_d + 1, k_arrive + 1) if sc.is_replan_step(k, k_d + 1)]
    # the master plans on every scheduled step until the arrival rule holds (then it stops)
    assert list(plan_steps) == expected[:len(plan_steps)] and len(expected) - len(plan_steps) <= 1
    assert regions[-1, 3] == 3  # the last region is centred on T ("arrived")
    assert r.summary["phase1_time_s"] == pytest.approx((k_d + 1) * p.dt)


def test_realtime_agent_gone_before_loading_stops_and_after_loading_goes_on():
    reason = realtime_gone_before_loading({5: "left the graph (no publisher on /robot_5/cmd_vel)"}, 44.15, False)
    assert reason == ("agent 5 gone before loading (t = 44.15 s: robot_5 left the graph (no publisher on "
                      "/robot_5/cmd_vel)); real time does not re-plan Phase 1 for the rest: stopped safely")
    assert realtime_gone_before_loading({3: "x", 1: "y"}, 2.0, False).startswith("agents 1, 3 gone before loading")
    assert realtime_gone_before_loading({5: "left the graph"}, 44.15, True) == ""
    assert realtime_gone_before_loading({}, 1.0, False) == ""
