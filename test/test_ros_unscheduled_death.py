"""A death nobody injected (issue 11's opening example): the master's process SIGKILLed by hand.

No ``--fault`` is given. During Phase 2 the test itself SIGKILLs the process of the master in force
(``--agents-per-process 1``: exactly that robot). The world sim sees its cmd_vel writer stop asserting
its liveliness (``swarm_ros.qos.AGENT_COMMAND_QOS``; the graph would take ~20 s), takes it
as ``kill:agent=<id>`` at the step under way (``swarm_core.swarm_health.SwarmHealth.died``), and from
there the protocol decides as for an injected kill: the successor claims term 2 after
``master_timeout`` and the mission arrives. The run then agrees with the headless runner given that
same fault (``kill:agent=<id>@<t>``, t read from the run's own fault event): outcome, terms, events,
failover, times to 1e-9.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import sys
from pathlib import Path

from launcher_harness import ROOT, child_pids, finish_launcher, kill_group, launcher_text_with_pids, start_launcher, wait_for

sys.path.insert(0, str(ROOT / "src" / "swarm_core"))

from swarm_core.faults import parse_faults  # noqa: E402
from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402

N = 6
SETS = {"target": [40, 40]}


def _pids_by_arg(pids: list[int], pattern: bytes) -> dict[int, int]:
    """id -> PID of the process whose command line has an argument matching ``pattern`` (one ``(\\d+)`` group)."""
    out = {}
    for pid in pids:
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for arg in cmd:
            m = re.fullmatch(pattern, arg)
            if m:
                out[int(m.group(1))] = pid
    return out


def _agent_pids(pids: list[int]) -> dict[int, int]:
    """agent id -> PID of its process (``-p agent_id:=<i>`` on its command line)."""
    return _pids_by_arg(pids, rb"agent_id:=(\d+)")


def _master(log_dir: Path) -> int | None:
    for path in sorted(log_dir.glob("robot_*.log")):
        if "designated master, term 1" in path.read_text(errors="replace"):
            return int(path.stem.split("_")[1])
    return None


def test_master_sigkilled_by_hand_fails_over_and_arrives_as_headless_with_that_kill(tmp_path):
    from ros_harness import domain_id

    out = tmp_path / "run"
    args = ["--scenario", "open_field", "--agents", str(N), "--seed", "1", "--rate", "0", "--agents-per-process",
            "1", "--out", str(out), "--domain-id", str(domain_id(71)), "--set", "target=[40, 40]"]
    proc, err = start_launcher(args, tmp_path / "stderr.txt")
    try:
        text = launcher_text_with_pids(tmp_path / "stderr.txt")
        pids = _agent_pids(child_pids(text))
        assert sorted(pids) == list(range(N)), text[-2000:]
        master = wait_for(lambda: _master(out / "logs"), 300, "the master's designation")
        log = out / "logs" / f"robot_{master}.log"
        wait_for(lambda: "(term 1) active from step" in log.read_text(errors="replace"), 120,
                  "the master role to start (Phase 2)")
        os.kill(pids[master], signal.SIGKILL)
    except BaseException:
        kill_group(proc)  # a failed wait above: end the run at once
        err.close()
        raise
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt")
    ros = json.loads((out / "summary.json").read_text())
    assert code == 0, text[-3000:]
    (fault,) = ros["faults"]
    assert fault["observed"] and fault["kind"] == "kill" and fault["target"] == f"robot_{master}"
    assert ros["reached_target"] and ros["master_term"] == 2 and ros["object_intact"]
    kinds = [e["kind"] for e in ros["events"]]
    assert kinds[:3] == ["fault", "master_silent", "new_master"], kinds
    assert "no fault injected it" in ros["events"][0]["detail"]

    # the headless runner, given the same kill at the step the sim took it
    scen = load_scenario("open_field", n_agents=N, seed=1, overrides=SETS)
    spec = f"kill:agent={master}@{fault['t_s']:g}"
    head = HeadlessMission(scen, seed=1, faults=parse_faults([spec], N)).run().summary
    for key in ("reached_target", "object_broken", "failure_reason", "collisions", "steps", "master_id",
                "master_term", "regions", "failovers", "agents_lost"):
        assert ros[key] == head[key], (key, ros[key], head[key])
    for key in ("phase1_time_s", "sim_time_s", "total_time_s"):
        assert abs(ros[key] - head[key]) <= 1e-9, (key, ros[key], head[key])
    for key in ("max_strain", "min_clearance"):
        assert math.isclose(ros[key], head[key], rel_tol=1e-9, abs_tol=1e-12), (key, ros[key], head[key])
    (hf,) = head["faults"]
    assert {k: v for k, v in fault.items() if k != "observed"} == {**hf, "spec": spec}
    assert [(e["kind"], e["step"]) for e in ros["events"]] == [(e["kind"], e["step"]) for e in head["events"]]


def test_agent_sigkilled_by_hand_before_loading_in_real_time_is_a_safe_stop_at_once(tmp_path):
    """Real time does not re-plan Phase 1 for the rest (``protocol.realtime_gone_before_loading``): an agent whose
    node dies before the object is loaded stops the mission at once with its name, instead of the central node
    waiting for it until ``t_max`` (seen: a node made deaf at the start ran into the 900-s timeout)."""
    from ros_harness import domain_id

    out = tmp_path / "run"
    args = ["--scenario", "open_field", "--agents", "4", "--seed", "1", "--rate", "1", "--agents-per-process",
            "1", "--out", str(out), "--domain-id", str(domain_id(72))]
    proc, err = start_launcher(args, tmp_path / "stderr.txt")
    try:
        text = launcher_text_with_pids(tmp_path / "stderr.txt")
        pids = _agent_pids(child_pids(text))
        sim_log = out / "logs" / "world_sim.log"
        wait_for(lambda: sim_log.is_file() and "starting the clock" in sim_log.read_text(errors="replace"), 240,
                  "the clock to start")
        os.kill(pids[2], signal.SIGKILL)
    except BaseException:
        kill_group(proc)
        err.close()
        raise
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt", timeout=300)
    ros = json.loads((out / "summary.json").read_text())
    assert code == 1, text[-3000:]
    assert ros["failure_reason"].startswith("agent 2 gone before loading (t = "), ros["failure_reason"]
    assert "real time does not re-plan Phase 1 for the rest: stopped safely" in ros["failure_reason"]
    # seen either by its writer's lost liveliness (~3 s) or, killed before its first command was matched, by the
    # graph's lease (~20 s wall); the formation cannot converge without it, so it is never loaded before that
    assert ros["object_intact"] and ros["sim_time_s"] < 60.0, ros["sim_time_s"]  # not t_max (900 s)


def _group_pids(pids: list[int]) -> dict[int, int]:
    """first agent id -> PID of its agent_group process (``-p first_id:=<i>`` on its command line)."""
    return _pids_by_arg(pids, rb"first_id:=(\d+)")


def _group_master(log_dir: Path) -> int | None:
    for path in sorted(log_dir.glob("agents_*.log")):
        m = re.search(r"\[robot_(\d+)\.agent\]: designated master, term 1", path.read_text(errors="replace"))
        if m:
            return int(m.group(1))
    return None


def test_agent_group_sigkilled_by_hand_takes_every_member_as_killed_as_headless(tmp_path):
    """A batched agent group (``--agents-per-process 4``: one cmd_vel batch writer for 4 agents, swarm_ros.batch)
    SIGKILLed in Phase 2: world_sim takes each of its members as killed (the batch writer's liveliness), and the
    run ends as the headless runner given those kills at those steps does; the object stays intact."""
    from ros_harness import domain_id

    n, k = 8, 4
    out = tmp_path / "run"
    args = ["--scenario", "open_field", "--agents", str(n), "--seed", "1", "--rate", "0", "--agents-per-process",
            str(k), "--out", str(out), "--domain-id", str(domain_id(73)), "--set", "target=[40, 40]"]
    proc, err = start_launcher(args, tmp_path / "stderr.txt")
    try:
        text = launcher_text_with_pids(tmp_path / "stderr.txt")
        groups = _group_pids(child_pids(text))
        assert sorted(groups) == [0, 4], text[-2000:]
        master = wait_for(lambda: _group_master(out / "logs"), 300, "the master's designation")
        wait_for(lambda: "(term 1) active from step" in "".join(
            p.read_text(errors="replace") for p in (out / "logs").glob("agents_*.log")), 120, "Phase 2")
        victim = 0 if master >= k else 4  # the group without the master: four supports lost at once
        os.kill(groups[victim], signal.SIGKILL)
    except BaseException:
        kill_group(proc)  # a failed wait above: end the run at once
        err.close()
        raise
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt")
    ros = json.loads((out / "summary.json").read_text())
    assert ros["agent_batch"] == k
    dead = list(range(victim, victim + k))
    assert sorted(int(f["target"].split("_")[1]) for f in ros["faults"]) == dead, ros["faults"]
    assert all(f["observed"] and f["kind"] == "kill" for f in ros["faults"]), ros["faults"]
    assert ros["object_intact"], ros
    assert code == (0 if ros["reached_target"] else 1), text[-3000:]
    scen = load_scenario("open_field", n_agents=n, seed=1, overrides=SETS)
    specs = [f"kill:agent={int(f['target'].split('_')[1])}@{f['t_s']:g}" for f in ros["faults"]]
    head = HeadlessMission(scen, seed=1, faults=parse_faults(specs, n)).run().summary
    for key in ("reached_target", "object_broken", "failure_reason", "collisions", "steps", "master_id",
                "master_term", "agents_lost"):
        assert ros[key] == head[key], (key, ros[key], head[key])
    assert abs(ros["sim_time_s"] - head["sim_time_s"]) <= 1e-9
    for path in (out / "logs").glob("*.log"):
        assert "Traceback" not in path.read_text(errors="replace"), path.name
