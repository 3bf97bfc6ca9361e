"""Issue 11 parts 2-4 through ROS lockstep: ``scripts/launch_swarm.py --fault`` really SIGKILLs the master's
process (``--agents-per-process 1``: exactly that robot), the successor claims term 2 by the succession
rule, the barrier stops waiting for the dead robot, and the run agrees with the headless runner with the
same faults (same events, failover, agent loss, times to 1e-9 and figures to a relative 1e-9).

Missions on ``open_field`` (short): N = 6 with a near target, master killed at 20 s: arrives under
term 2 (the loss of its support leaves the object held); N = 5, master killed at 40 s: term 2 takes
over at 40.3 s, then the dead robot is lost at 41 s and the remaining supports cannot hold the object:
safe stop, FAILED with the reason, the object whole; N = 5, near target, master frozen (SIGSTOP) for
0.5 s at 20 s: term 2 takes over, the old master resumes (SIGCONT), sees term 2 and steps down; N = 6,
near target, agent 3 killed at 5 s (Phase 1, before loading): lost at 6 s, the central node re-plans
Phase 1 for the 5 remaining agents (goals seq 2), they form, load, designate a live master and arrive,
at the headless runner's steps.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from launcher_harness import ROOT, finish_launcher, start_launcher

sys.path.insert(0, str(ROOT / "src" / "swarm_core"))

from swarm_core.faults import parse_faults  # noqa: E402
from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402

SAME = ("reached_target", "object_broken", "failure_reason", "collisions", "steps", "master_id", "master_term",
        "regions", "faults", "failovers", "agents_lost")
TIMES = ("phase1_time_s", "sim_time_s")
FLOATS = ("max_strain", "min_clearance")


def _domain(offset: int) -> int:
    from ros_harness import domain_id
    return domain_id(offset)


def _fly(tmp_path: Path, n: int, faults: list[str], sets: list[str], offset: int) -> tuple[int, dict, str]:
    out = tmp_path / "run"
    args = ["--scenario", "open_field", "--agents", str(n), "--seed", "1", "--rate", "0",
            "--out", str(out), "--domain-id", str(_domain(offset))]
    for f in faults:
        args += ["--fault", f]
    for s in sets:
        args += ["--set", s]
    proc, err = start_launcher(args, tmp_path / "stderr.txt")
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt")
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
    return code, summary, text


def _headless(n: int, faults: list[str], overrides: dict) -> dict:
    scen = load_scenario("open_field", n_agents=n, seed=1, overrides=overrides or None)
    return HeadlessMission(scen, seed=1, faults=parse_faults(faults, n)).run().summary


def _agree(ros: dict, head: dict) -> None:
    for key in SAME:
        assert ros[key] == head[key], (key, ros[key], head[key])
    for key in TIMES + (("total_time_s",) if head["reached_target"] else ()):
        assert abs(ros[key] - head[key]) <= 1e-9, (key, ros[key], head[key])
    for key in FLOATS:
        assert math.isclose(ros[key], head[key], rel_tol=1e-9, abs_tol=1e-12), (key, ros[key], head[key])
    strip = [{k: v for k, v in e.items() if k != "resume_step"} for e in ros["events"]]
    assert strip == [{k: v for k, v in e.items() if k != "resume_step"} for e in head["events"]]


def test_master_sigkilled_mid_phase_2_fails_over_to_term_2_and_arrives_as_headless(tmp_path):
    faults, sets = ["kill:master@20"], ["target=[40, 40]"]
    code, ros, text = _fly(tmp_path, 6, faults, sets, 37)
    assert code == 0, text[-3000:]
    assert "SIGKILL to robot_5" in text, text[-2000:]  # exactly that robot's process
    head = _headless(6, faults, {"target": [40, 40]})
    assert head["reached_target"] and head["master_term"] == 2
    _agree(ros, head)
    (fo,) = ros["failovers"]
    assert fo["detection_delay_s"] == pytest.approx(0.3) and fo["to"] == 0  # within master_timeout of the kill
    assert ros["object_intact"] and ros["rejected"] == {}


def test_master_sigkilled_then_lost_support_is_a_safe_stop_as_headless(tmp_path):
    faults = ["kill:master@40"]
    code, ros, text = _fly(tmp_path, 5, faults, [], 43)
    assert code == 1, text[-3000:]
    head = _headless(5, faults, {})
    assert not head["reached_target"] and head["failure_reason"].startswith(
        "agent 4 lost at t = 41.00 s; the remaining supports cannot hold the object")
    _agree(ros, head)
    assert ros["object_intact"] and [e["kind"] for e in ros["events"]] == \
        ["fault", "master_silent", "new_master", "agent_lost", "safe_stop"]


def test_master_frozen_then_resumed_steps_down_one_master_per_term_as_headless(tmp_path):
    faults, sets = ["freeze:master@20+0.5"], ["target=[40, 40]"]
    code, ros, text = _fly(tmp_path, 5, faults, sets, 47)
    assert code == 0, text[-3000:]
    assert "SIGSTOP to robot_4" in text and "SIGCONT to robot_4" in text, text[-2000:]
    head = _headless(5, faults, {"target": [40, 40]})
    assert head["reached_target"] and head["master_term"] == 2 and head["agents_lost"] == []
    _agree(ros, head)
    kinds = [e["kind"] for e in ros["events"]]
    assert kinds == ["fault", "master_silent", "new_master", "resumed", "stepped_down"]
    terms = [e["term"] for e in ros["events"] if e["kind"] == "new_master"]
    assert terms == [2]  # exactly one master per term


def test_agent_sigkilled_in_phase_1_replans_for_the_rest_and_arrives_as_headless(tmp_path):
    faults, sets = ["kill:agent=3@5"], ["target=[40, 40]"]
    code, ros, text = _fly(tmp_path, 6, faults, sets, 53)
    assert code == 0, text[-3000:]
    assert "SIGKILL to robot_3" in text, text[-2000:]
    head = _headless(6, faults, {"target": [40, 40]})
    assert head["reached_target"] and [e["kind"] for e in head["events"]] == ["fault", "agent_lost", "replan"]
    _agree(ros, head)
    assert ros["total_time_s"] == pytest.approx(head["total_time_s"], abs=1e-9)
    assert math.isclose(ros["mean_formation_error_phase2"], head["mean_formation_error_phase2"], rel_tol=1e-9)
    (lost,) = ros["agents_lost"]
    assert lost["agent"] == 3 and lost["action"] == "replan" and lost["detection_delay_s"] == pytest.approx(1.0)
    assert ros["master_id"] != 3 and ros["master_term"] == 1
    # the re-plan is a second Phase 1 plan: the goals seq 2 came from the central node and was taken
    from swarm_core.results.report_data import load_run

    run = load_run(tmp_path / "run" / "bag")
    assert sorted({g.seq for g in run.goal_plans}) == [1, 2]
    assert run.goals_seq.max() == 2 and ros["object_intact"] and ros["rejected"] == {}
