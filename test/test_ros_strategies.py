"""The baseline strategies through ROS (issue 9): ``centralized`` and ``decentralized`` in lockstep agree with
their headless runs.

* the pure parts: which strategy / mode the ROS nodes run (``check_ros_supported``), the centralized
  acceptance rules (no master, every plan from the central node), and that the goals the central node
  computes (``GoalTable``) and the agents execute (``AgentBrain.take_goal``) are the headless agents'
  own, bit for bit, with the same speed limits;
* end to end: ``scripts/experiment.py --ros --strategies centralized`` flies open_field N = 3 (target
  (30, 30), seed 1: 41 s of sim time, 823 steps, 64 circles) through the
  real launcher (world_sim, central_node, 3 agent_node processes) in its own session and ROS domain
  (``ros_harness.domain_id``), ended by its PID in a finally block; the run must agree with the headless
  one (times to 1e-9 s, steps, regions, outcome, and the goals the centre sent: N per period), the bag
  must hold every ``/robot_<i>/goal``, and no node may be left behind;
* ``decentralized``: the message conversions of its neighbour topics, and the same open_field run through
  the launcher with no central node (world_sim and 3 agent_node processes): it must agree with the
  headless run, with the same neighbour messages as the headless ledger, every round and decision in
  the bag (the per-agent rules themselves are tested ROS-free in test_core_strategies.py); and open_field
  N = 4 in two agent_group processes of 2 (target (20, 20)), equal to headless.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "src" / "swarm_core"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from launcher_harness import child_pids, pid_alive  # noqa: E402
from launcher_harness import experiment_ros as experiment_ros_row  # noqa: E402

import experiment_ros  # noqa: E402
from swarm_core import admission as rules  # noqa: E402
from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.roles import AgentBrain, CentralPlanner, batch_on_region  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402
from swarm_core.strategies import check_ros_supported  # noqa: E402
from swarm_core.strategies.centralized import GoalTable  # noqa: E402
from swarm_core.vocabulary import RegionResult  # noqa: E402


def _params(**overrides):
    return load_scenario("open_field", n_agents=3, overrides=overrides).params


def test_ros_runs_the_baselines_in_lockstep_only():
    check_ros_supported(_params(strategy="centralized"), lockstep=True)
    check_ros_supported(_params(strategy="centralized"))  # mode not known yet (the node checks it later)
    check_ros_supported(_params(strategy="decentralized"), lockstep=True)
    check_ros_supported(_params(strategy="proposed"), lockstep=False, faults=True)
    for strategy in ("centralized", "decentralized"):
        for kwargs, field, words in (({"lockstep": False}, "strategy", "lockstep only"),
                                     ({"lockstep": True, "faults": True}, "--fault", "proposed protocol only"),
                                     ({"lockstep": True, "network": True}, "plan_timing", "step timing only")):
            with pytest.raises(ConfigError) as err:
                check_ros_supported(_params(strategy=strategy), **kwargs)
            assert err.value.field == field and words in str(err.value), str(err.value)
    with pytest.raises(ConfigError) as err:
        check_ros_supported(_params(strategy="decentralized", msg_latency=0.01), lockstep=True)
    assert err.value.field == "msg_latency"


def test_centralized_admission_has_no_master_and_only_central_plans():
    central = dict(central_plans=True)
    assert rules.accept_designation(1, rules.NO_MASTER, "central", None, 3, **central).accepted
    assert rules.accept_designation(1, 0, "central", None, 3, **central).reason == "bad_master_id"
    assert rules.accept_designation(1, rules.NO_MASTER, "robot_1", None, 3, **central).reason == "wrong_publisher"
    assert rules.accept_designation(2, rules.NO_MASTER, "central", None, 3, **central).reason == "term_gap"
    assert rules.accept_designation(1, rules.NO_MASTER, "central", None, 3).reason == "bad_master_id"  # proposed
    assert rules.accept_plan("region", 7, -1, "central", None, 6, term=1, **central).accepted
    assert rules.accept_plan("region", 7, 0, "robot_0", None, 6, term=1, **central).reason == "wrong_publisher"
    assert rules.accept_plan("region", 7, 0, "central", None, 6, term=1, **central).reason == "wrong_planner"
    assert rules.accept_plan("region", 6, -1, "central", None, 6, **central).reason == "stale_seq"
    assert not rules.accept_plan("region", 7, -1, "central", None, 6, term=1).accepted  # proposed: the master's


def test_goals_the_centre_sends_are_the_headless_agents_own():
    """GoalTable + AgentBrain.take_goal (ROS) against the headless agents' set_goal + batch_on_region."""
    s = load_scenario("open_field", n_agents=3, overrides={"strategy": "centralized"})
    p = s.params
    central = CentralPlanner(s, s.seed)
    positions = s.starts.copy()
    plan = central.plan(positions, np.zeros((0, 2)))
    first = central.first_region()
    head = [AgentBrain(i, p) for i in range(s.n_agents)]  # headless: HeadlessMission step 1
    for b in head:
        b.set_goal(plan.goals[b.agent_id], center=plan.center)
    batch_on_region(head, first)
    table = GoalTable(p, s.n_agents)
    table.plan(plan, first)
    ros = [AgentBrain(i, p) for i in range(s.n_agents)]
    rng = np.random.default_rng(3)
    regions = [RegionResult(center=first.center + rng.normal(size=2) * 0.1 * j, radius=p.r_c, seq=j + 1, mode="direct")
               for j in range(1, 6)]
    for step in range(8):
        for b in ros:  # the goal stamped t_{k-1}, executed at step k
            goal, center, seq = table.goal(b.agent_id)
            b.take_goal(goal.copy(), center.copy(), table.goals_seq, seq)
        for h, r in zip(head, ros):
            assert np.array_equal(h.goal, r.goal) and h.speed_limit == r.speed_limit and h.region_seq == r.region_seq
            assert np.array_equal(h.command(positions), r.command(positions))
        positions = positions + 0.05 * np.array([h.command(positions) for h in head])
        if step >= 2 and step - 2 < len(regions):  # a Phase 2 region decided now, in force next step
            batch_on_region(head, regions[step - 2])
            table.region(regions[step - 2])
    assert ros[0].region_seq == 6 and ros[0].speed_limit == p.v_max


def test_compare_checks_the_goals_the_centre_sent():
    head = {"strategy": "centralized", "reached_target": True, "steps": 10, "coordination": {"central_messages": 30}}
    assert experiment_ros.compare(head, dict(head, agent_goal_messages=30)) == []
    assert experiment_ros.compare(head, dict(head, agent_goal_messages=27))[0].startswith("agent_goal_messages")
    assert experiment_ros.compare(head, dict(head))[0].startswith("agent_goal_messages")  # none in the bag
    assert experiment_ros.compare(dict(head, strategy="proposed"), dict(head)) == []  # not counted for proposed


def test_compare_checks_the_decentralized_neighbour_messages():
    head = {"strategy": "decentralized", "reached_target": True, "steps": 10, "coordination": {"messages": 40}}
    assert experiment_ros.compare(head, dict(head, neighbour_messages=40)) == []
    assert experiment_ros.compare(head, dict(head, neighbour_messages=38))[0].startswith("neighbour_messages")
    assert experiment_ros.compare(head, dict(head))[0].startswith("neighbour_messages")  # none in the bag


@pytest.mark.usefixtures("ros_workspace")
def test_neighbour_messages_carry_the_agents_payloads_exactly():
    """swarm_agent.decentral_role's message conversions lose nothing (float64 poses, ranges, centres), through CDR."""
    from rclpy.serialization import deserialize_message, serialize_message  # noqa: PLC0415
    from swarm_agent.decentral_role import consensus_to_msg, flood_to_msg, msg_to_consensus, msg_to_flood  # noqa: PLC0415
    from swarm_msgs.msg import ConsensusState, NeighbourFlood  # noqa: PLC0415

    def cdr(msg, typ):
        return deserialize_message(serialize_message(msg), typ)

    rng = np.random.default_rng(2)
    scan = {0: (rng.normal(size=2), rng.uniform(0, 10, 8)), 2: (rng.normal(size=2), rng.uniform(0, 10, 8))}
    msg = cdr(flood_to_msg(5, 250_000_000, 1, "scan", 1, [0, 2], scan), NeighbourFlood)
    assert (msg.step, msg.agent_id, msg.kind, msg.round, list(msg.to)) == (5, 1, "scan", 1, [0, 2])
    got = msg_to_flood(msg, 8)
    assert sorted(got) == [0, 2] and all(np.array_equal(got[j][0], scan[j][0]) and np.array_equal(got[j][1], scan[j][1])
                                         for j in scan)
    flags = cdr(flood_to_msg(5, 250_000_000, 1, "load", 2, [0], {1: True, 0: True}), NeighbourFlood)
    assert msg_to_flood(flags, 8) == {0: True, 1: True}
    cons = {"round": 4, "x": rng.normal(size=2), "modes": {0: "direct", 2: "boundary"}, "agree": {2: {0, 1}, 3: {1}}}
    back = msg_to_consensus(cdr(consensus_to_msg(5, 250_000_000, 1, 4, [0, 2], cons, 3), ConsensusState), 3)
    assert back["round"] == 4 and np.array_equal(back["x"], cons["x"]) and back["modes"] == cons["modes"]
    assert back["agree"] == cons["agree"]


def _agreement_run(strategy: str, domain: int, tmp_path):
    """open_field N = 3, target (30, 30) (41 s of sim, 64 circles) with ``strategy`` through
    scripts/experiment_ros.py: it arrived alike headless and through ROS; (run dir, its summary, its bag)."""
    from ros_harness import domain_id
    from swarm_core.results.report_data import open_bag

    out = tmp_path / "exp"
    stdout, r = experiment_ros_row(["--strategies", strategy, "--agents", "3", "--scenarios", "open_field",
                                    "--seeds", "1", "--set", "target=[30, 30]"], out, domain_id(domain))
    assert r["steps"] > 800
    assert f"| {strategy} | open_field | 3 | 1 | arrived | arrived |" in stdout
    run = next(p for p in (out / "ros").iterdir() if p.is_dir())
    summary = json.loads((run / "summary.json").read_text())
    assert summary["strategy"] == strategy and summary["master_id"] == -1
    return run, summary, open_bag(run / "bag")


def _assert_children_ended(run, count: int) -> None:
    """The launcher of ``run`` started ``count`` node processes, and none is left running."""
    log = next(run.parent.glob("*.launcher.txt")).read_text()
    pids = child_pids(log)
    assert len(pids) == count, log[-2000:]
    assert not [p for p in pids if pid_alive(p)], "node processes left behind"


@pytest.mark.usefixtures("ros_workspace")
def test_decentralized_through_ros_lockstep_agrees_with_headless(tmp_path):
    """No central node, no master: 3 agent processes flood, plan, propose and agree among themselves."""
    run, summary, bag = _agreement_run("decentralized", 88, tmp_path)
    assert summary["regions"] == 64
    for i in range(3):  # every agent's rounds and decisions are in the bag; nothing on the central topics
        assert bag.topics[f"/robot_{i}/decision"].message_count == summary["steps"]
        assert bag.topics[f"/robot_{i}/flood"].msgtype == "swarm_msgs/msg/NeighbourFlood"
        assert bag.topics[f"/robot_{i}/consensus"].message_count > 0
    assert "/swarm/goals" not in bag.topics or bag.topics["/swarm/goals"].message_count == 0
    _assert_children_ended(run, 4)  # world_sim and 3 agents: no central node


@pytest.mark.usefixtures("ros_workspace")
def test_decentralized_agents_grouped_into_processes_agree_with_headless(tmp_path):
    """open_field N = 4, two agent_group processes of 2 (target (20, 20): 642 steps): the members' rounds with
    each other go through DDS as any other; the run equals the headless one, messages included."""
    from launcher_harness import finish_launcher, start_launcher
    from ros_harness import domain_id
    from swarm_core.mission import HeadlessMission

    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "4", "--seed", "1", "--rate", "0",
                                "--agents-per-process", "2", "--set", "strategy=decentralized",
                                "--set", "target=[20, 20]", "--out", str(out), "--domain-id", str(domain_id(89))],
                               tmp_path / "stderr.txt")
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt", timeout=600)  # fails on a child left behind
    assert code == 0, f"launcher exited {code}:\n{text[-3000:]}"
    assert len(child_pids(text)) == 3, text[-2000:]  # world_sim and 2 agent groups
    ros = json.loads((out / "summary.json").read_text())
    s = load_scenario("open_field", n_agents=4, seed=1, overrides={"strategy": "decentralized", "target": [20, 20]})
    head = HeadlessMission(s).run().summary
    assert head["steps"] == 642 and experiment_ros.compare(head, ros) == []


@pytest.mark.usefixtures("ros_workspace")
def test_centralized_through_ros_lockstep_agrees_with_headless(tmp_path):
    run, summary, bag = _agreement_run("centralized", 87, tmp_path)
    assert summary["rejected"] == {}
    assert summary["agent_goal_messages"] == 3 * summary["steps"]  # every agent's goal, every period
    counts = {t: bag.topics[t].message_count for t in (f"/robot_{i}/goal" for i in range(3))}
    assert set(counts.values()) == {summary["steps"]}, counts
    assert bag.topics["/robot_0/goal"].msgtype == "swarm_msgs/msg/AgentGoal"
    _assert_children_ended(run, 5)  # world_sim, central_node, 3 agents
