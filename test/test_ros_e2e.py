"""End to end: scripts/launch_swarm.py runs the full multi-process system (world_sim, central_node,
N = 10 agent_node processes, lockstep) on the default scenario.

* it reaches the target with the object intact;
* its mission figures equal the headless runner's (HeadlessMission, same scenario and seed).
  Tolerance: lockstep ROS and headless follow the same timing model (docs/ARCHITECTURE.md), so the
  step counts must be identical (times equal to 1e-9 s) and every float figure equal to a relative
  1e-9 (absolute 1e-9 for the formation error: the bag-side mean adds goals and shifts in another
  order, a 1e-15 difference); only round-off of the message encoding may differ;
* the bag is read by the independent ``rosbags`` reader with an empty typestore (only the schemas
  embedded in the bag): every message decodes, and scans, poses, commands, regions, goals, the
  master designation and the status are all present;
* SIGINT mid-run (once the bag holds more than 10 statuses and commands) leaves a readable bag, a
  summary and no process behind (every child PID is gone);
* bad parameters and a bad scenario fail fast with one clear line and start no process.

Every run gets its own ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; every process is
ended by PID (the launcher's own process group) in a finally block.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "swarm_core"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from launcher_harness import child_pids, finish_launcher, kill_group, pid_alive, start_launcher  # noqa: E402

from swarm_core.results.bagcheck import bag_problems, startup_problems  # noqa: E402
from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402

LAUNCHER = ROOT / "scripts" / "launch_swarm.py"
FLOAT_KEYS = ("max_strain", "min_clearance", "max_support_offset", "max_accel")  # the break figures of both criteria
TIME_KEYS = ("phase1_time_s", "phase2_time_s", "total_time_s")

#: Every test here runs the installed nodes: fail (never skip) with the fix named when they are not built.
pytestmark = pytest.mark.usefixtures("ros_workspace")


def _domain(offset: int) -> int:
    from ros_harness import domain_id
    return domain_id(offset)


def _recorded_counts(bag: Path) -> dict[str, int]:
    """Messages per topic the recorder has flushed so far (its metadata.yaml, rewritten at every
    periodic flush); empty before the first."""
    try:
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return {}
    return {t["topic_metadata"]["name"]: int(t["message_count"]) for t in meta.get("topics_with_message_count") or []}


def _rosbags_decode_all(bag: Path) -> dict[str, int]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    counts: dict[str, int] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def test_lockstep_run_of_10_agent_processes_matches_headless_and_records_a_readable_bag(tmp_path):
    out = tmp_path / "run"
    proc, err = start_launcher(["--agents", "10", "--seed", "1", "--rate", "0", "--out", str(out),
                        "--domain-id", str(_domain(71))], tmp_path / "stderr.txt")
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt", timeout=600)  # fails on a child left behind
    assert code == 0, f"launcher exited {code}:\n{text[-3000:]}"
    assert len(child_pids(text)) == 12, text[-2000:]

    ros = json.loads((out / "summary.json").read_text())
    assert ros["reached_target"] is True and ros["object_broken"] is False and ros["collisions"] == 0
    for key in ("wall_time_s", "real_time_factor"):
        assert ros[key] is not None and ros[key] > 0

    s = load_scenario("narrow_corners", n_agents=10, seed=1)
    head = HeadlessMission(s, seed=1).run().summary
    for key in ("scenario", "agents", "seed", "reached_target", "object_broken", "failure_reason", "collisions",
                "steps", "master_id", "regions"):
        assert ros[key] == head[key], (key, ros[key], head[key])
    for key in TIME_KEYS:
        assert abs(ros[key] - head[key]) <= 1e-9, (key, ros[key], head[key])
    for key in FLOAT_KEYS:
        assert math.isclose(ros[key], head[key], rel_tol=1e-9, abs_tol=1e-12), (key, ros[key], head[key])
    assert abs(ros["mean_formation_error_phase2"] - head["mean_formation_error_phase2"]) <= 1e-9

    counts = _rosbags_decode_all(out / "bag")
    for topic in ("/swarm/poses", "/swarm/status", "/swarm/goals", "/swarm/region", "/swarm/master",
                  "/swarm/load", "/swarm/object", "/swarm/step_ack", "/clock", "/world/obstacles", "/swarm/markers"):
        assert counts.get(topic, 0) > 0, f"{topic} missing from the bag"
    steps = ros["steps"]
    for i in range(10):
        # one command per step; agents may also answer the final status before the bag closes
        assert counts.get(f"/robot_{i}/cmd_vel") in (steps, steps + 1), f"robot_{i}: one command per step"
        assert counts.get(f"/robot_{i}/scan", 0) >= steps, f"robot_{i}: one scan per step"
        assert counts.get(f"/robot_{i}/odom") == steps + 1
    assert counts["/swarm/region"] == ros["regions"] and counts["/swarm/master"] == 1
    assert counts["/swarm/status"] == steps + 1
    assert startup_problems(out / "bag") == []  # every agent and the central node reached step 0


def test_lockstep_run_of_agent_groups_matches_headless(tmp_path):
    """``--agents-per-process 2``: each group process reads ``/swarm/poses`` and ``/swarm/status`` once for its
    members (issue 10.3) and writes their step outputs as one batch per kind (swarm_ros.batch); the sim sees whose
    readers and writers those are and starts, the figures are the headless ones, and the bag holds every agent's
    cmd_vel and scan under its own topic, readable by rosbags, as a run without batches records them."""
    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "4", "--seed", "1", "--rate", "0",
                                "--agents-per-process", "2", "--out", str(out), "--domain-id", str(_domain(72))],
                               tmp_path / "stderr.txt")
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt", timeout=600)  # fails on a child left behind
    assert code == 0, f"launcher exited {code}:\n{text[-3000:]}"
    assert len(child_pids(text)) == 4, text[-2000:]  # world_sim, central, 2 groups
    ros = json.loads((out / "summary.json").read_text())
    head = HeadlessMission(load_scenario("open_field", n_agents=4, seed=1), seed=1).run().summary
    assert ros["reached_target"] is True and head["reached_target"] is True
    for key in ("agents", "reached_target", "object_broken", "failure_reason", "collisions", "steps", "master_id",
                "regions"):
        assert ros[key] == head[key], (key, ros[key], head[key])
    for key in TIME_KEYS:
        assert abs(ros[key] - head[key]) <= 1e-9, (key, ros[key], head[key])
    for key in FLOAT_KEYS:
        assert math.isclose(ros[key], head[key], rel_tol=1e-9, abs_tol=1e-12), (key, ros[key], head[key])
    assert ros["agent_batch"] == 2
    counts = _rosbags_decode_all(out / "bag")  # every entry decodes as the agent's own message type
    steps = ros["steps"]
    for i in range(4):
        assert counts.get(f"/robot_{i}/cmd_vel") in (steps, steps + 1), f"robot_{i}: one command per step"
        assert counts.get(f"/robot_{i}/scan", 0) >= steps, f"robot_{i}: one scan per step"
    assert not [t for t in counts if t.startswith("/agent_group")], sorted(counts)  # the entries are recorded
    assert startup_problems(out / "bag") == []


def test_sigint_mid_run_leaves_a_readable_bag_and_no_process(tmp_path):
    from ros_harness import wait_until

    out = tmp_path / "run"
    sim_log = out / "logs" / "world_sim.log"

    def clock_started() -> bool:
        return sim_log.is_file() and "starting the clock" in sim_log.read_text(errors="replace")

    def running_a_while() -> bool:  # what the checks below need to have been recorded before SIGINT
        counts = _recorded_counts(out / "bag")
        return counts.get("/swarm/status", 0) > 10 and counts.get("/robot_0/cmd_vel", 0) > 10

    proc, err = start_launcher(["--agents", "6", "--out", str(out), "--domain-id", str(_domain(72))],
                       tmp_path / "stderr.txt")
    try:
        wait_until(lambda: clock_started() or proc.poll() is not None, 120, period=0.1)
        assert proc.poll() is None, "the launcher ended before the run started"
        wait_until(lambda: running_a_while() or proc.poll() is not None, 120, period=0.1)
        assert proc.poll() is None, "the launcher ended before SIGINT"  # the run takes far longer than this
        assert running_a_while(), f"the run recorded too little within 120 s: {_recorded_counts(out / 'bag')}"
        os.kill(proc.pid, signal.SIGINT)
        code = proc.wait(timeout=60)
    finally:
        kill_group(proc)
        err.close()
    text = (tmp_path / "stderr.txt").read_text()
    assert code == 130, text[-2000:]
    pids = child_pids(text)
    assert len(pids) == 8
    assert not [p for p in pids if pid_alive(p)], "child processes left behind after SIGINT"
    counts = _rosbags_decode_all(out / "bag")
    assert counts.get("/swarm/status", 0) > 10 and counts.get("/robot_0/cmd_vel", 0) > 10
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached_target"] is False and "interrupted" in summary["failure_reason"]
    assert bag_problems(out / "bag") == []
    for log in sorted((out / "logs").glob("*.log")):  # Ctrl-C ends every node quietly
        text = log.read_text(errors="replace")
        assert "Traceback" not in text and "[FATAL]" not in text, f"{log.name}:\n{text[-1500:]}"


@pytest.mark.parametrize("args, words", [
    (["--scenario", "no_such_world"], ["no_such_world", "Fix:"]),
    (["--agents", "-3"], ["agents", "Fix:"]),
    (["--rate", "-1"], ["rate", "Fix:"]),
    (["--set", "v_max=fast"], ["v_max", "Fix:"]),
    (["--set", "no_such_param=1"], ["no_such_param", "Fix:"]),
])
def test_bad_input_fails_fast_with_one_clear_line_and_starts_nothing(tmp_path, args, words):
    out = tmp_path / "run"
    t0 = time.monotonic()
    proc, err = start_launcher([*args, "--out", str(out)], tmp_path / "stderr.txt")
    try:
        code = proc.wait(timeout=60)
    finally:
        kill_group(proc)
        err.close()
    text = (tmp_path / "stderr.txt").read_text().strip()
    assert code == 2, text
    assert time.monotonic() - t0 < 30
    assert "Traceback" not in text and len(text.splitlines()) == 1, text
    for w in words:
        assert w in text, text
    assert not (out / "logs").exists() and not (out / "bag").exists(), "a process was started"


def test_bad_scenario_file_fails_fast(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nbounds: {min: [0, 0], max: [10, 10]\n")
    proc, err = start_launcher(["--scenario", str(bad), "--out", str(tmp_path / "run")], tmp_path / "stderr.txt")
    try:
        code = proc.wait(timeout=60)
    finally:
        kill_group(proc)
        err.close()
    text = (tmp_path / "stderr.txt").read_text().strip()
    assert code == 2 and "YAML" in text and "Fix:" in text and "Traceback" not in text, text


def test_late_subscriber_gets_the_region_in_force_not_the_stale_phase1_circle(tmp_path):
    """A transient-local subscriber that joins in Phase 2 gets the master's region, never the central
    node's seq 1 (the central node withdraws its latched writer once the master is in charge)."""
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from ros_harness import Harness
    from swarm_msgs.msg import MissionStatus, VirtualRegion

    domain = _domain(74)
    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "4", "--out", str(out), "--domain-id", str(domain)],
                       tmp_path / "stderr.txt")
    h = Harness(domain=domain)
    try:
        statuses: list = []
        h.fake.create_subscription(MissionStatus, "/swarm/status", statuses.append, 50)
        h.spin_until(lambda: bool(statuses) and statuses[-1].region_seq >= 3, timeout=180,
                     what="the master's second region in force")
        got: list = []
        late = h.add(Node("late_joiner", context=h.ctx))
        late.create_subscription(VirtualRegion, "/swarm/region", got.append,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        h.spin_until(lambda: bool(got), timeout=30, what="a latched /swarm/region sample")
        h.spin_for(1.0)  # every writer's latched sample has arrived by now
        assert [m.seq for m in got if m.seq < 2] == [], f"stale Phase 1 region delivered: {[m.seq for m in got]}"
        assert max(m.seq for m in got) >= 3
    finally:
        h.close()
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                pass
        kill_group(proc)
        err.close()
