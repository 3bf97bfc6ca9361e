"""Issue 11 parts 2-4, ROS-free: succession, terms and split brain, lockstep liveness, the agent-loss
policy and its support rule (hypothesis where it fits), fault specs, and headless fault runs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_core import admission
from swarm_core.errors import ConfigError
from swarm_core.faults import fault_step, parse_fault, parse_faults
from swarm_core.mission import HeadlessMission
from swarm_core.protocol import (MIN_AGENTS, LossAction, Term, agent_loss_decision, claim_valid, expected_master,
                                 first_term, lost_agents, missed_steps, plan_term_verdict, silent, steps_down,
                                 successor, support_margin_of)
from swarm_core.scenario import load_scenario


# ------------------------------------------------------------------------------ succession
@settings(max_examples=300, deadline=None)
@given(n=st.integers(2, 12), data=st.data())
def test_expected_master_is_successor_applied_once_per_term_and_never_a_lost_agent(n, data):
    master = data.draw(st.integers(0, n - 1))
    lost = data.draw(st.sets(st.integers(0, n - 1)))
    ahead = data.draw(st.integers(1, 4))
    held = first_term(master, 100)
    live = [a for a in range(n) if a not in lost]
    term: Term | None = held
    for _ in range(ahead):
        assert term is not None
        term = successor(term, n, live, 100)
        if term is None:
            break
    got = expected_master(held, held.number + ahead, n, lost)
    assert got == (None if term is None else term.master_id)
    assert got is None or got not in lost
    assert admission.succession_chain(held, held.number + ahead, n, lost) == got  # one rule, not a copy
    for claimed in range(n):
        assert claim_valid(held, held.number + ahead, claimed, n, lost) == (claimed == got)
    assert expected_master(held, held.number, n, lost) is None  # not above the held term


def test_claims_below_or_at_the_held_term_and_bad_ids_are_never_valid():
    held = Term(number=2, master_id=3, decided_step=10)
    assert not claim_valid(held, 2, 4, 10) and not claim_valid(held, 1, 4, 10)
    assert claim_valid(held, 3, 4, 10) and not claim_valid(held, 3, 5, 10)
    assert claim_valid(held, 3, 5, 10, lost=[4])
    assert not claim_valid(held, 3, 10, 10) and not claim_valid(None, 2, 1, 10) and claim_valid(None, 1, 7, 10)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(3, 10), data=st.data())
def test_split_brain_agents_follow_only_the_highest_valid_term_whatever_the_order(n, data):
    """Claims (valid successors and rogue ones) arrive in any order at each agent; every agent ends on the
    same, highest valid term, and a plan is taken only under it (an old master's plan is stale)."""
    master = data.draw(st.integers(0, n - 1))
    held0 = first_term(master, 50)
    valid = [held0]
    for _ in range(data.draw(st.integers(1, 3))):
        valid.append(successor(valid[-1], n, range(n), 60))
    rogue = [Term(number=t.number, master_id=(t.master_id + 1) % n, decided_step=60) for t in valid[1:]]
    claims = valid[1:] + rogue
    finals = []
    for _agent in range(3):
        order = data.draw(st.permutations(claims))
        held = held0
        for c in order:
            if claim_valid(held, c.number, c.master_id, n):
                held = c
        # an agent that took an early valid claim and then sees the chain continue reaches the top
        for c in sorted(claims, key=lambda t: t.number):
            if claim_valid(held, c.number, c.master_id, n):
                held = c
        finals.append((held.number, held.master_id))
    assert len(set(finals)) == 1 and finals[0] == (valid[-1].number, valid[-1].master_id)
    top = valid[-1].number
    assert plan_term_verdict(top, top) == "accept" and plan_term_verdict(1, top) == ("stale" if top > 1 else "accept")
    assert plan_term_verdict(top + 1, top) == "ahead"


def test_a_frozen_master_that_returns_steps_down_on_a_higher_term():
    assert steps_down(own_term=1, highest_seen=2) and not steps_down(2, 2) and not steps_down(3, 2)


# ------------------------------------------------------------------------------ liveness
def test_lockstep_silence_counts_missed_acks():
    assert missed_steps(99, 100) == 0 and missed_steps(94, 100) == 5 and missed_steps(200, 100) == 0
    assert not silent(94, 100, 0.05, 0.3) and silent(93, 100, 0.05, 0.3)  # 6 missed steps = 0.3 s
    assert lost_agents({0: 99, 1: 79, 2: 80, 3: 81}, 100, 0.05, 1.0) == [1]
    with pytest.raises(ConfigError, match="agent_timeout"):
        lost_agents({0: 1}, 5, 0.05, 0.0)


@settings(max_examples=300, deadline=None)
@given(dt=st.sampled_from([0.01, 0.02, 0.05, 0.1]), timeout_steps=st.integers(1, 40), missed=st.integers(0, 60),
       last=st.integers(-1, 5000))
def test_silent_exactly_after_timeout_steps_missed(dt, timeout_steps, missed, last):
    timeout = timeout_steps * dt
    assert silent(last, last + 1 + missed, dt, timeout) == (missed >= timeout_steps)


# ------------------------------------------------------------------------------ agent-loss policy
def test_support_margin_of_a_square_and_degenerate_supports():
    sq = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    assert support_margin_of(np.zeros(2), sq) == pytest.approx(1.0)
    assert support_margin_of(np.array([0.5, 0.0]), sq) == pytest.approx(0.5)
    assert support_margin_of(np.array([2.0, 0.0]), sq) == pytest.approx(-1.0)
    assert support_margin_of(np.zeros(2), sq[:2]) == -np.inf
    assert support_margin_of(np.zeros(2), np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])) == -np.inf


@settings(max_examples=200, deadline=None)
@given(pts=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=3, max_size=12),
       c=st.tuples(st.floats(-6, 6), st.floats(-6, 6)), margin=st.floats(0.0, 1.0))
def test_loaded_loss_continues_iff_the_centre_is_margin_inside_the_remaining_hull(pts, c, margin):
    sup = np.array(pts)
    d = agent_loss_decision([3], 61.2, range(len(pts)), True, np.array(c), sup, margin)
    inside = support_margin_of(np.array(c), sup)
    assert (d.action is LossAction.CONTINUE) == (inside >= margin)
    if d.action is LossAction.SAFE_STOP:
        assert d.reason.startswith("agent 3 lost at t = 61.20 s; the remaining supports cannot hold the object")


def test_before_loading_phase_1_replans_while_three_agents_remain():
    assert agent_loss_decision([1], 5.3, [0, 2, 3], False).action is LossAction.REPLAN
    stop = agent_loss_decision([1, 2], 5.3, [0, 3], False)
    assert stop.action is LossAction.SAFE_STOP and f"at least {MIN_AGENTS}" in stop.reason
    assert stop.reason.startswith("agents 1, 2 lost at t = 5.30 s")


# ------------------------------------------------------------------------------ fault specs
def test_fault_specs_parse_and_bad_ones_are_one_clear_error():
    f = parse_fault("freeze:master@40+2")
    assert (f.kind, f.target, f.t_s, f.duration_s) == ("freeze", "master", 40.0, 2.0)
    assert f.step(0.05) == 800 and f.resume_step(0.05) == 840 and f.spec == "freeze:master@40+2"
    k = parse_fault("kill:agent=3@60", n_agents=10)
    assert k.agent_id == 3 and k.step(0.05) == 1200 and k.resume_step(0.05) is None and k.node_name() == "robot_3"
    assert parse_fault("kill:master@80").node_name(master_id=8) == "robot_8"
    assert parse_fault("kill:central@5").node_name() == "central"
    assert [x.t_s for x in parse_faults(["kill:master@80", "kill:agent=3@60"])] == [60.0, 80.0]
    assert fault_step(60.0, 0.05) == 1200 and fault_step(0.01, 0.05) == 1
    for bad, word in (("kill:agent=3", "not a fault spec"), ("boom:master@3", "unknown fault kind"),
                      ("freeze:master@40", "needs a duration"), ("kill:master@40+2", "no duration"),
                      ("kill:agent=12@4", "not one of"), ("freeze:central@4+1", "not supported")):
        with pytest.raises(ConfigError, match=word):
            parse_fault(bad, n_agents=10)


# ------------------------------------------------------------------------------ headless fault runs
def _run(name, n, faults, **over):
    scen = load_scenario(name, n_agents=n, overrides=over or None)
    return HeadlessMission(scen, faults=parse_faults(faults, n)).run().summary


def test_master_killed_in_phase_2_fails_over_and_arrives_deterministically():
    a = _run("open_field", 6, ["kill:master@40"])
    assert a["reached_target"] and not a["object_broken"] and a["master_term"] == 2
    (fo,) = a["failovers"]
    assert fo["from"] == 3 and fo["to"] == expected_master(first_term(3, 0), 2, 6) == 4
    assert fo["detection_delay_s"] == pytest.approx(0.3) and fo["silent_since_s"] == pytest.approx(40.0)
    assert [x["agent"] for x in a["agents_lost"]] == [3] and a["agents_lost"][0]["action"] == "continue"
    assert a["faults"] == [{"spec": "kill:master@40", "kind": "kill", "target": "robot_3", "t_s": 40.0, "step": 800}]
    b = _run("open_field", 6, ["kill:master@40"])
    assert {k: b[k] for k in ("total_time_s", "max_strain", "events")} == \
        {k: a[k] for k in ("total_time_s", "max_strain", "events")}
    clean = _run("open_field", 6, [])
    assert clean["failovers"] == [] and clean["events"] == [] and clean["master_term"] == 1


def test_master_frozen_then_resumed_steps_down_one_master_per_term():
    s = _run("open_field", 5, ["freeze:master@40+0.5"])
    assert s["reached_target"] and not s["object_broken"] and s["master_term"] == 2 and s["agents_lost"] == []
    kinds = [e["kind"] for e in s["events"]]
    assert kinds == ["fault", "master_silent", "new_master", "resumed", "stepped_down"]
    masters = [e for e in s["events"] if e["kind"] == "new_master"]
    assert len({e["term"] for e in masters}) == len(masters)


def test_agent_lost_in_phase_2_safe_stop_keeps_the_object_whole_and_says_why():
    s = _run("open_field", 4, ["kill:agent=1@40"])
    assert not s["reached_target"] and not s["object_broken"]
    assert s["failure_reason"].startswith("agent 1 lost at t = 41.00 s; the remaining supports cannot hold the object")
    assert s["sim_time_s"] == pytest.approx(41.0)  # stopped in the step of the decision: nothing moves after
    assert s["agents_lost"][0]["detection_delay_s"] == pytest.approx(1.0)


def test_agent_lost_in_phase_1_replans_for_the_rest_and_arrives():
    s = _run("open_field", 4, ["kill:agent=1@5"])
    assert s["reached_target"] and not s["object_broken"] and s["master_id"] != 1
    assert [e["kind"] for e in s["events"]] == ["fault", "agent_lost", "replan"]


def test_a_replan_gives_every_agent_a_goal_and_a_lost_one_stands():
    from swarm_core.mission_faults import replan_goals
    from swarm_core.roles import CentralPlanner

    scen = load_scenario("open_field", n_agents=5)
    pos = scen.starts.copy()
    live = [0, 1, 3, 4]
    plan = CentralPlanner(scen, 1).plan(pos[live], np.zeros((0, 2)))
    full = replan_goals(plan, live, pos)
    assert full.goals.shape == (5, 2) and np.array_equal(full.goals[live], plan.goals)
    assert np.array_equal(full.goals[2], pos[2]) and full.goal_segments[2] == 0
    assert np.array_equal(full.goal_segments[live], plan.goal_segments)
    assert np.array_equal(full.center, plan.center) and full.radius == plan.radius  # the circle is the plan's
    region = full.region()
    assert region.seq == 1 and region.mode == "initial" and np.array_equal(region.center, plan.center)


def test_a_replan_forms_anew_and_an_earlier_load_no_longer_counts():
    from swarm_core.protocol import load_counts, phase_after_replan
    from swarm_core.vocabulary import MissionPhase

    assert phase_after_replan(MissionPhase.LOADING) == MissionPhase.FORMING
    assert phase_after_replan(MissionPhase.FORMING) == MissionPhase.FORMING
    assert phase_after_replan(MissionPhase.PLANNING) == MissionPhase.PLANNING
    assert load_counts(1, 1) == 0 and load_counts(2, 1) == 2 and load_counts(1, 0) == 1 and load_counts(0, 0) == 0


def test_a_replan_without_the_central_node_is_a_safe_stop():
    # agent 1 lost at 6.00 s; the central node, killed at 5.9 s, is not yet silent for master_timeout then
    s = _run("open_field", 4, ["kill:agent=1@5", "kill:central@5.9"])
    assert not s["reached_target"] and s["failure_reason"] == (
        "agent 1 lost at t = 6.00 s; Phase 1 re-plans for the 3 remaining agents; the central node is gone")
    assert [e["kind"] for e in s["events"]] == ["fault", "fault", "agent_lost", "replan", "safe_stop"]
    assert s["sim_time_s"] == pytest.approx(6.0)


def test_central_killed_in_phase_1_fails_with_the_reason():
    s = _run("open_field", 4, ["kill:central@5"])
    assert not s["reached_target"] and s["failure_reason"].startswith("central node lost at t = 5.00 s")


def test_a_region_is_taken_only_under_the_term_in_force():
    from swarm_core.admission import accept_plan

    held = Term(number=2, master_id=4, decided_step=10)
    assert accept_plan("region", 9, 4, "robot_4", held, 8, term=2).accepted
    assert accept_plan("region", 9, 4, "robot_4", held, 8).accepted  # no term given: the publisher rule alone
    stale = accept_plan("region", 9, 4, "robot_4", held, 8, term=1)
    assert stale.rejected and stale.reason == "stale_term"
    ahead = accept_plan("region", 9, 4, "robot_4", held, 8, term=3)
    assert ahead.deferred and ahead.reason == "term_gap"  # its designation may come second: judged again then
    early = accept_plan("region", 9, 0, "robot_0", held, 8, term=3)  # not yet the master in force: deferred too
    assert early.deferred and not early.rejected
    assert accept_plan("region", 2, 4, "robot_4", None, 1, term=1).deferred  # before term 1 itself is held
    old = accept_plan("region", 9, 3, "robot_3", held, 8, term=1)  # the frozen old master, back
    assert old.rejected and old.reason == "wrong_publisher"


def test_a_node_that_left_the_graph_is_taken_as_killed_at_the_step_under_way_or_the_next():
    from swarm_core.swarm_health import SwarmHealth

    h = SwarmHealth(5, 0.05, [], master_timeout=0.3, agent_timeout=1.0)
    assert not h.any_fault
    assert h.died(2, 400, under_way=400) and not h.acts(2) and h.any_fault  # it had not commanded 400: dead at once
    ev = h.events[-1]
    assert ev["kind"] == "fault" and ev["step"] == 400 and ev["node"] == "" and "left the graph" in ev["detail"]
    assert ev["fault"] == {"spec": "kill:agent=2@20", "kind": "kill", "target": "robot_2", "t_s": 20.0, "step": 400,
                           "observed": True}
    assert h.died(4, 401) and h.acts(4)  # it had commanded step 400: dead from 401
    assert not h.died(4, 401) and not h.died(2, 402)  # once each
    h.begin_step(401, 4)
    assert not h.acts(4) and [e["step"] for e in h.events] == [400, 401]
    assert h.summary()["faults"][1]["spec"] == "kill:agent=4@20.05"


# ------------------------------------------------------------------- re-plan around robots that stand
@pytest.mark.parametrize("n, seed, faults, lost", [
    (10, 0, ["kill:agent=9@3"], [9]),  # Phase 1: agent 6 followed 9's line and drove into it (t = 7.45 s)
    (20, 2, ["kill:agent=17@6"], [17]),  # Phase 2: the formation, placed next to 17, swept over it (t = 21.85 s)
])
def test_a_replan_keeps_every_live_agent_clear_of_the_lost_robots_that_stand(n, seed, faults, lost):
    """A lost agent stands where it stopped (goal = its pose, :func:`swarm_core.mission_faults.replan_goals`);
    the re-plan (:func:`swarm_core.mission_faults.plan_replan`) takes it as an obstacle: the circle keeps
    ``r_c + circle_margin`` (m, world frame) from it, so do the Phase 2 circles (the map goes to the master),
    and no live agent's straight Phase 1 path runs through it. Before, both runs ended in a collision
    with the standing robot (times above); Eq. 1's repulsion cannot steer round it."""
    scen = load_scenario("open_field", n_agents=n, seed=seed)
    run = HeadlessMission(scen, seed=seed, faults=parse_faults(faults, n)).run()
    s, pos = run.summary, run.trajectories["positions"]
    assert s["reached_target"] and s["collisions"] == 0 and s["agent_pairs_in_contact"] == [], s["failure_reason"]
    assert [e["kind"] for e in s["events"]] == ["fault", "agent_lost", "replan"]
    p = scen.params
    live = [i for i in range(n) if i not in lost]
    stand = pos[-1, lost]
    assert np.array_equal(stand, pos[s["events"][-1]["step"], lost])  # it never moved after the loss
    gap = np.hypot(*(pos[:, live, None, :] - stand[None, None, :, :]).transpose(3, 0, 1, 2))
    assert gap.min() > 2 * p.agent_radius  # never touched (the metrics' contact rule)
    centre = np.asarray(s["phase1_center"])
    assert np.hypot(*(stand - centre).T).min() >= p.r_c + p.circle_margin - 1e-9


def test_a_replan_plans_around_the_standing_robots_and_without_them_is_the_plain_plan():
    """:meth:`CentralPlanner.plan` with ``standing`` (m, world frame): the standing robots join the circle
    fit's obstacle points (they stay in the map the master gets), every live path keeps
    :meth:`CentralPlanner.standing_clearance` from them; no standing robots: the plain plan, bit for bit."""
    from swarm_core.assignment import paths_blocked
    from swarm_core.mission_faults import plan_replan
    from swarm_core.roles import CentralPlanner

    scen = load_scenario("open_field", n_agents=10, seed=0)
    pos, p = scen.starts.copy(), scen.params
    plain = CentralPlanner(scen, 0).plan(pos, np.zeros((0, 2)))
    again = plan_replan(CentralPlanner(scen, 0), pos, np.zeros((0, 2)), list(range(10)))  # nobody lost
    assert np.array_equal(again.goals, plain.goals) and np.array_equal(again.center, plain.center)
    central = CentralPlanner(scen, 0)
    live = [0, 1, 2, 3, 4, 5, 7, 8, 9]
    plan = plan_replan(central, pos, np.zeros((0, 2)), live)
    assert plan.goals.shape == (9, 2)
    assert np.hypot(*(pos[6] - plan.center)) >= p.r_c + p.circle_margin - 1e-9
    assert not paths_blocked(pos[live], plan.goals, pos[[6]], central.standing_clearance()).any()
    assert any(np.array_equal(q, pos[6]) for q in central.fitter.points)  # in the map for Phase 2
    assert central.standing_clearance() == pytest.approx(2 * p.agent_radius + p.v_max * p.dt)


def test_a_replan_with_no_clear_paths_stops_the_mission_with_the_reason(monkeypatch):
    """When no circle and matching keep the paths clear of the standing robots
    (:class:`~swarm_core.errors.NoClearPaths`), the swarm stops at the re-plan step with a "no clear
    re-plan:" reason instead of driving into them."""
    from swarm_core import mission
    from swarm_core.errors import NoClearPaths

    def refuse(*_args, **_kwargs):
        raise NoClearPaths("agent rows [3] have no goal whose straight path keeps clear of the standing robots")

    monkeypatch.setattr(mission, "plan_replan", refuse)
    s = _run("open_field", 4, ["kill:agent=1@5"])
    assert not s["reached_target"] and s["collisions"] == 0
    assert s["failure_reason"] == ("no clear re-plan: agent rows [3] have no goal whose straight path keeps clear "
                                   "of the standing robots")
    assert s["sim_time_s"] == pytest.approx(6.0)  # lost at 6.00 s: nothing moves after the decision
