"""Tests for swarm_core.strategies: the baselines of Table II, their costs, graph and consensus."""

import math

import numpy as np
import pytest

from swarm_core.errors import ConfigError
from swarm_core.mission import HeadlessMission
from swarm_core.params import Params
from swarm_core.scenario import load_scenario
from swarm_core.strategies import make_coordinator
from swarm_core.strategies.costs import CommLedger, REGION_BYTES, scan_bytes
from swarm_core.strategies.graph import average_consensus, comm_graph, components, flood


def _path(n):
    adj = np.zeros((n, n), dtype=bool)
    for i in range(n - 1):
        adj[i, i + 1] = adj[i + 1, i] = True
    return adj


@pytest.mark.parametrize("field, value", [("strategy", "central"), ("comm_range", 0.0), ("consensus_tol", -1.0),
                                          ("consensus_max_rounds", 0), ("msg_latency", -0.1)])
def test_bad_strategy_parameters_are_config_errors(field, value):
    with pytest.raises(ConfigError) as exc:
        Params.from_dict({field: value})
    assert field in str(exc.value) and "Fix:" in str(exc.value)


def test_flood_takes_diameter_plus_one_rounds_and_reports_a_split():
    r = flood(_path(5))
    assert r.complete and r.rounds == 5  # diameter 4, one more round in which nobody learns anything
    split = _path(4)
    split[1, 2] = split[2, 1] = False
    r = flood(split)
    assert not r.complete and components(split) == [[0, 1], [2, 3]]


def test_average_consensus_reaches_the_mean_within_tolerance():
    x = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [9.0, 3.0]])
    r = average_consensus(x, _path(4), tol=1e-3, max_rounds=500)
    assert r.agreed and r.rounds > 3 and r.disagreement <= 1e-3
    assert np.allclose(r.values.mean(axis=0), x.mean(axis=0))  # Metropolis weights keep the mean
    assert np.allclose(r.values, x.mean(axis=0), atol=3e-3)  # within (diameter x tol) of it
    same = average_consensus(np.ones((4, 2)), ~np.eye(4, dtype=bool), tol=1e-3, max_rounds=5)
    assert same.agreed and same.rounds == 1
    capped = average_consensus(x, _path(4), tol=1e-9, max_rounds=3)
    assert not capped.agreed and capped.rounds == 3


def test_comm_graph_is_a_unit_disc_graph():
    adj = comm_graph(np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]]), 2.0)
    assert adj.tolist() == [[False, True, False], [True, False, False], [False, False, False]]


def test_ledger_stage_time_is_latency_times_the_busiest_node():
    led = CommLedger(4, latency=0.01)
    t = led.gather(4, np.arange(4), 100)  # 4 agents -> centre
    assert math.isclose(t, 0.04) and led.sent.sum() == 4 and led.sent_bytes.sum() == 400
    d = led.close("plan", 0, rounds=1)
    assert math.isclose(d.coordination_s, 0.04) and led.delay_steps(d, 0.05) == 1


def test_every_strategy_is_selectable_and_bad_names_rejected():
    for name in ("proposed", "centralized", "decentralized"):
        s = load_scenario("open_field", n_agents=3, overrides={"strategy": name})
        assert make_coordinator(s, 1).name == name
    with pytest.raises(ConfigError, match="strategy"):
        load_scenario("open_field", n_agents=3, overrides={"strategy": "star"})


@pytest.mark.parametrize("n_agents", [3, 7, 10])
@pytest.mark.parametrize("name", ["narrow_corners", "nonconvex_hexagon", "open_field"])
@pytest.mark.parametrize("strategy", ["centralized", "decentralized"])
def test_baseline_completes_builtin_scenario(strategy, name, n_agents):
    s = load_scenario(name, n_agents=n_agents, overrides={"strategy": strategy})
    m = HeadlessMission(s, record_every=50).run().summary
    assert m["strategy"] == strategy
    assert m["reached_target"], m["failure_reason"]
    assert m["collisions"] == 0 and not m["object_broken"]
    c = m["coordination"]
    assert c["messages"] > 0 and c["bytes"] > c["messages"] and c["decisions"]["step"]["count"] == m["regions"] - 1
    if strategy == "centralized":  # all traffic through the centre, every period
        assert c["decisions"]["period"]["count"] == m["steps"]
        assert c["central_messages"] == m["steps"] * n_agents  # one goal to every agent per period
    else:
        assert c["central_messages"] == 0 and c["decisions"]["step"]["rounds_max"] >= 2


def test_with_free_coordination_centralized_takes_the_proposed_trajectory():
    s = load_scenario("narrow_corners", n_agents=7)
    a = HeadlessMission(s).run()
    b = HeadlessMission(load_scenario("narrow_corners", n_agents=7, overrides={"strategy": "centralized"})).run()
    assert np.array_equal(a.trajectories["positions"], b.trajectories["positions"])
    assert a.summary["master_id"] >= 0 and b.summary["master_id"] == -1


def test_message_latency_delays_decisions_and_stretches_the_phase2_cadence():
    base = HeadlessMission(load_scenario("open_field", n_agents=3)).run().summary
    slow = HeadlessMission(load_scenario("open_field", n_agents=3, overrides={"msg_latency": 0.2})).run().summary
    step = slow["coordination"]["decisions"]["step"]
    assert math.isclose(step["coordination_s_mean"], 2 * 2 * 0.2)  # master: 2 scans in, 2 regions out
    assert slow["coordination"]["coordination_time_s"] > 0 and base["coordination"]["coordination_time_s"] == 0
    # 0.8 s per step > replan_period 0.5 s: the circle moves every 17 steps instead of 10
    assert slow["reached_target"] and slow["phase2_time_s"] > 1.5 * base["phase2_time_s"]
    assert slow["coordination"]["bytes"] == base["coordination"]["bytes"] - (base["regions"] - slow["regions"]) * (
        2 * scan_bytes(8) + 2 * REGION_BYTES)


def test_decentralized_fails_naming_the_split_when_the_range_is_too_short():
    s = load_scenario("nonconvex_hexagon", n_agents=10, overrides={"strategy": "decentralized", "comm_range": 8.0})
    m = HeadlessMission(s, record_every=50).run().summary
    assert not m["reached_target"] and "communication graph split" in m["failure_reason"]
    assert "comm_range 8.0 m" in m["failure_reason"]


@pytest.mark.parametrize("setting, extra, word", [
    ("msg_latency=0.01", [], "msg_latency"),
    ("strategy=decentralized", ["--rate", "1"], "lockstep only"),  # decentralized through ROS: lockstep only
    ("strategy=decentralized", ["--fault", "kill:agent=1@20"], "--fault"),
    ("strategy=decentralized", ["--net", "loss=0.1"], "plan_timing"),
    ("strategy=decentralized", ["--set", "msg_latency=0.01"], "msg_latency"),
    ("strategy=centralized", ["--rate", "1"], "lockstep only"),  # centralized through ROS: lockstep only
    ("strategy=centralized", ["--robots", "standalone"], "lockstep only"),
    ("strategy=centralized", ["--fault", "kill:master@20"], "--fault"),
    ("strategy=centralized", ["--net", "loss=0.1"], "plan_timing")])
def test_launcher_refuses_what_the_ros_nodes_do_not_run(tmp_path, setting, extra, word):
    """The ROS launcher says so (exit 2, one line) instead of silently running the proposed scheme."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, str(root / "scripts" / "launch_swarm.py"), "--agents", "3", "--set", setting,
                           *extra, "--out", str(tmp_path / "run"), "--no-progress"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip().splitlines()[-1]
    assert word in line and "Fix:" in line and "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()


def test_experiment_quick_writes_the_table_csv_and_figure(tmp_path):
    import csv
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "exp"
    cmd = [sys.executable, str(root / "scripts" / "experiment.py"), "--quick", "--out", str(out), "--jobs", "2"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert sorted(r["strategy"] for r in rows) == ["centralized", "decentralized", "proposed"]
    assert all(r["outcome"] == "arrived" and float(r["total_time_s"]) > 0 and int(r["messages"]) > 0 for r in rows)
    table = (out / "table2.md").read_text()
    assert "Huzaefa" in table and "26-35" in table and "1/1" in table  # paper beside ours, success rate
    assert (out / "time_vs_n.png").stat().st_size > 1000
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)  # resumable: nothing re-run
    assert again.returncode == 0 and "3 runs (3 already done)" in again.stderr


def _experiment(args, timeout=600):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    return subprocess.run([sys.executable, str(root / "scripts" / "experiment.py"), *args],
                          capture_output=True, text=True, timeout=timeout)


def test_experiment_worlds_quick_reports_the_success_rate_per_strategy(tmp_path):
    """``--worlds 2 --quick``: N = 3 over random:1 and random:2, one row a world and strategy, all arrive."""
    import csv

    out = tmp_path / "w"
    proc = _experiment(["--worlds", "2", "--quick", "--strategies", "proposed,decentralized", "--out", str(out),
                        "--jobs", "2"])
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "[experiment] |" in proc.stderr and "4/4" in proc.stderr  # the progress line
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert sorted((r["scenario"], r["strategy"]) for r in rows) == [
        ("random:1", "decentralized"), ("random:1", "proposed"), ("random:2", "decentralized"), ("random:2", "proposed")]
    assert all(r["agents"] == "3" and r["outcome"] == "arrived" and r["failure_reason"] == "" for r in rows), rows
    assert {r["seed"] for r in rows} == {"1", "2"}  # each world flown with its own seed
    table = (out / "table2.md").read_text()
    assert "failures over 2 random worlds (0)" in table and "| proposed (ours) | " in table and " 2/2" in table
    assert (out / "success_random.png").stat().st_size > 1000


def test_experiment_worlds_lists_every_failure_with_its_reason(tmp_path):
    """A sweep whose runs all fail (max_time 20 s) lists each failure with its reason and their kinds."""
    out = tmp_path / "w"
    proc = _experiment(["--worlds", "2", "--quick", "--strategies", "proposed", "--set", "max_time=20",
                        "--out", str(out), "--jobs", "2"])
    assert proc.returncode == 0, proc.stderr[-2000:]
    table = (out / "table2.md").read_text()
    assert "failures over 2 random worlds (2)" in table and "By kind: timeout (2)" in table
    for world in (1, 2):
        assert f"- proposed random:{world} N=3: timeout: not arrived after 20.0 s" in table
    assert "(0/2 ok)" in table  # no successful run: no time, success 0/2


def test_experiment_ros_refuses_a_mission_the_nodes_do_not_run(tmp_path):
    """``--ros`` with a headless-only setting (a modelled message latency): the nodes' ConfigError, exit 2,
    nothing started or written."""
    out = tmp_path / "r"
    proc = _experiment(["--ros", "--strategies", "decentralized", "--set", "msg_latency=0.01", "--out", str(out)],
                       timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip().splitlines()[-1]
    assert "msg_latency" in line and "headless model" in line and "Fix:" in line
    assert "Traceback" not in proc.stderr and not out.exists()


@pytest.mark.parametrize("strategy, owner", [("proposed", "the master's"), ("centralized", "the central node's"),
                                             ("decentralized", "the agreed")])
def test_a_blocked_region_is_named_after_whoever_planned_it(strategy, owner):
    """random:19, N = 3 (README "Random worlds"): an obstacle edge first sensed 7.8 m from the circle's centre,
    inside r_c, so the fitter stops safely at region 41 in every strategy; the reason names the planner."""
    s = load_scenario("random:19", n_agents=3, overrides={"strategy": strategy})
    m = HeadlessMission(s, record_every=50).run().summary
    assert not m["reached_target"] and not m["object_broken"] and m["collisions"] == 0
    assert m["failure_reason"] == (f"no free circle: {owner} region seq 41 is blocked "
                                   "(Assumption 2 failed: no free circle of radius r_c ahead)")


def test_a_cached_run_is_reused_only_by_the_code_that_made_it(tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    import experiment

    tree = tmp_path / "swarm_core"
    (tree / "scenarios").mkdir(parents=True)
    (tree / "mission.py").write_text("STEP = 1\n")
    (tree / "scenarios" / "a.yaml").write_text("n: 3\n")
    before = experiment.code_version(tree)
    assert experiment.code_version(tree) == before and len(before) == 10
    (tree / "scenarios" / "a.yaml").write_text("n: 4\n")
    assert experiment.code_version.__wrapped__(tree) != before  # a scenario edit is another version
    spec = {"strategy": "proposed", "scenario": "open_field", "agents": 3, "seed": 1, "overrides": {}}
    assert experiment.run_key(spec).endswith(f"__c{experiment.code_version()}")


# --- the decentralized agent's own protocol (what each ROS agent runs) -------------------------------------------

def _random_graph(rng, n, comm_range=9.0):
    while True:
        adj = comm_graph(rng.uniform(0, 20, (n, 2)), comm_range)
        if len(components(adj)) == 1:
            return adj


def test_per_agent_consensus_equals_the_headless_iteration_bit_for_bit():
    """N ConsensusAgents that only see their neighbours' messages end with average_consensus's values, bit for
    bit, at its stopping round, after diameter more rounds (the stopping bits' flood)."""
    from swarm_core.strategies.graph import ConsensusAgent, diameter

    rng = np.random.default_rng(3)
    for _ in range(150):
        n = int(rng.integers(1, 9))
        adj = _random_graph(rng, n)
        x = rng.normal(size=(n, 2)) * rng.choice([1e-4, 1e-2, 1.0])
        tol, max_rounds = 1e-3, int(rng.integers(1, 30))
        head = average_consensus(x, adj, tol, max_rounds)
        assert head.extra_rounds == diameter(adj)
        agents = [ConsensusAgent(i, adj, x[i], "direct", tol, max_rounds) for i in range(n)]
        while not all(a.done for a in agents):
            out = {a.agent_id: a.outgoing() for a in agents}
            for a in agents:
                a.receive({j: out[j] for j in a.senders()})
        for a in agents:
            assert a.result is not None and a.round == head.rounds + head.extra_rounds
            assert np.array_equal(a.result.values, head.values[a.agent_id])
            assert a.result.rounds == head.rounds and a.result.agreed == head.agreed
            assert a.modes == {j: "direct" for j in range(n)}  # every proposal mode reached every agent


def test_per_agent_flood_learns_everything_in_the_headless_rounds_and_messages():
    from swarm_core.strategies.graph import FloodAgent

    rng = np.random.default_rng(5)
    for _ in range(100):
        n = int(rng.integers(1, 9))
        adj = _random_graph(rng, n)
        head = flood(adj, max_rounds=n + 1)
        agents = [FloodAgent(i, adj, f"input {i}") for i in range(n)]
        sent = []
        while not all(a.done for a in agents):
            out = {a.agent_id: a.outgoing() for a in agents}
            sent.append(np.array([len(out[i]) if out[i] is not None else 0 for i in range(n)]))
            for a in agents:
                a.receive({j: out[j] for j in a.senders()})
        assert len(sent) == head.rounds
        for r, items in enumerate(head.sent_items):  # the ledger's counts: nothing new, nothing sent
            assert np.array_equal(np.where(adj.any(axis=1), items, 0), sent[r])
        assert all(a.known == {j: f"input {j}" for j in range(n)} for a in agents)


def _fly_agents(s):
    """Lockstep with N DecentralizedAgents that talk only through the messages handed over here (the world's
    side of world_sim's decentralized barrier); returns (final phase, failure, steps, positions, messages)."""
    from swarm_core.protocol import Schedule, distance_to_target, phase_in_force
    from swarm_core.reasons import blocked_reason
    from swarm_core.roles import AgentBrain, WorldModel
    from swarm_core.strategies.decentralized_agent import DecentralizedAgent
    from swarm_core.vocabulary import MissionPhase

    p, n = s.params, s.n_agents
    world = WorldModel(s, s.seed)
    brains = [AgentBrain(i, p) for i in range(n)]
    agents = [DecentralizedAgent(s, s.seed, i, brains[i]) for i in range(n)]
    schedule = Schedule.of(p)
    phase, failure, arrival, mode, plan_center, k, messages = MissionPhase.PLANNING, "", False, None, None, 0, 0
    while not phase.ended and k < int(math.ceil(p.max_time / p.dt)):
        ranges, _ = world.sense()
        pos, st = world.positions, world.object_status()
        dist = distance_to_target(s.target, st.center if st.loaded else None, plan_center, pos)
        if phase == MissionPhase.TRANSPORTING and schedule.arrived(mode, dist):
            arrival = True
        v = np.array([b.command(pos) for b in brains])
        for a in agents:
            a.begin(k, pos, ranges[a.agent_id], dist)
        while not all(a.done for a in agents):
            out = {a.agent_id: a.outgoing() for a in agents}
            for a in agents:
                if not a.done:
                    got = {}
                    for j in a.senders():
                        assert out[j] is not None and a.agent_id in out[j][3] and out[j][:2] == (a.stage, a.round)
                        got[j] = out[j][2]
                    a.receive(got)
        outs = [a.outcome() for a in agents]
        messages += sum(o.messages for o in outs)
        assert len({(o.goals_seq, o.load_seq, o.master_term, o.region_seq, o.region_mode, o.failure)
                    for o in outs}) == 1  # every agent decided the same
        o = outs[0]
        if o.failure or o.region_mode == "blocked":
            failure = o.failure or blocked_reason(o.region_seq, p.strategy)
            return MissionPhase.FAILED, failure, k, world.positions, messages
        world.step(v)
        k += 1
        if o.goals_seq:
            world.goals, plan_center = np.array([x.goal for x in outs]), o.plan_center
        mode = o.region_mode or None
        new = phase_in_force(phase, o.goals_seq, o.load_seq, o.master_term, arrival)
        if new == MissionPhase.TRANSPORTING and phase != MissionPhase.TRANSPORTING:
            world.load_object(o.plan_center)
        phase = world.phase = new
    return phase, failure, k, world.positions, messages


@pytest.mark.parametrize("name, n, overrides", [
    ("open_field", 3, {"target": [30, 30]}),
    ("open_field", 4, {"comm_range": 9.0}),  # split at the plan
    ("nonconvex_hexagon", 10, {"comm_range": 8.0})])  # split at the load
def test_agents_deciding_from_messages_take_the_headless_trajectory(name, n, overrides):
    """DecentralizedAgent (ROS's rules) vs DecentralizedCoordinator (headless): same steps, outcome, reason,
    final positions bit for bit, and the messages they send are the ledger's."""
    s = load_scenario(name, n_agents=n, overrides={"strategy": "decentralized", **overrides})
    head = HeadlessMission(s).run()
    phase, failure, steps, positions, messages = _fly_agents(s)
    m = head.summary
    assert (phase.label, failure, steps) == (m["final_phase"], m["failure_reason"], m["steps"])
    assert np.array_equal(positions, head.trajectories["positions"][-1])
    assert messages == m["coordination"]["messages"]


def test_decentralized_ledger_counts_the_stopping_bits_rounds():
    """Complete graph (diameter 1): a Phase 2 step is the scan round, the consensus round that finds agreement
    and one more in which the agents learn that everyone agreed."""
    s = load_scenario("open_field", n_agents=3, overrides={"strategy": "decentralized", "target": [30, 30]})
    c = HeadlessMission(s, record_every=50).run().summary["coordination"]
    assert c["decisions"]["step"]["rounds_max"] == 3 and c["decisions"]["step"]["rounds_mean"] == 3.0
