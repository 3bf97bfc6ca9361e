"""The network model in the ROS nodes (issue 7): the receive-side filter and a full lockstep run.

* :class:`swarm_ros.net_filter.NetFilter` (unit, no ROS): in lockstep it hands over exactly what the
  headless runner's :class:`~swarm_core.network.links.HeadlessLinks` hands over, at the same step
  and in the same order, with the same counts; duplicates are offered once; robot-local links are
  exempt; in real time it releases by the clock; the per-node reports add up in ``merge_reports``;
  a bad ``network`` parameter is a ConfigError naming the field.
* ``scripts/launch_swarm.py --net loss=0.1,delay=0.05,jitter=0.02,bandwidth=100000`` (open_field, N = 4, lockstep,
  seed 1) arrives with the object intact and agrees with ``HeadlessMission(network=...)``: the
  same step count and total time (1e-9 s), master, regions, and the same network counts per class
  (the nodes count on receipt what the headless runner counts on sending); a bad ``--net`` exits 2
  with one line naming the field and starts nothing.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT / "src" / "swarm_core", ROOT / "src" / "swarm_ros", Path(__file__).resolve().parent, ROOT / "scripts"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.network import NetworkModel, parse_net  # noqa: E402
from swarm_core.network.links import HeadlessLinks  # noqa: E402
from swarm_ros.net_filter import NetFilter, merge_reports, spec_from_parameter  # noqa: E402

NET = "loss=0.1,delay=0.05,jitter=0.02"
#: The lockstep agreement run's network: the issue's case with a bandwidth cap on every link (each
#: message's nominal size charged in its link's queue, the same in the nodes as headless).
LOCKSTEP_NET = NET + ",bandwidth=100000"
DT = 0.05
DT_NS = 50_000_000


def _headless_deliveries(spec, receiver: str, sender: str, steps: int, topic_class: str = "pose"):
    links = HeadlessLinks(NetworkModel(spec))
    got = {}
    for k in range(steps):
        got[k] = [item for _, item in links.take(receiver, k * DT)]
        links.send(topic_class, sender, [receiver], k, k * DT, ("m", k))
    return got, links.counts()


def test_lockstep_filter_hands_over_what_the_headless_links_do_at_the_same_step():
    spec = parse_net(NET + ",seed=3")
    head, head_counts = _headless_deliveries(spec, "robot_1", "mocap", 400)
    f = NetFilter("robot_1", spec, DT, lockstep=True)
    ros = {}
    for k in range(400):
        ros[k] = f.step(k)
        assert f.receive("pose", "mocap", k, k * DT_NS, ("m", k))
        assert not f.receive("pose", "mocap", k, k * DT_NS, ("m", k))  # a re-sent copy is offered once
    assert ros == head
    f.step(400)  # the node handles one more step (the final status): the last sample is counted there
    assert f.counts() == head_counts
    c = head_counts["pose"]
    assert 0 < c["lost"] < c["sent"] and c["delayed"] == c["sent"] - c["lost"]  # the model did something
    late = [k for k in range(400) if head[k] and head[k][0][1] < k - 1]
    assert late, "some samples arrive more than one step late"


def test_reliable_plans_are_resent_and_reordered_scans_come_out_in_arrival_order():
    spec = parse_net("loss=0.5,delay=0.1,jitter=0.1,seed=5")
    for cls in ("plan", "scan"):
        head, head_counts = _headless_deliveries(spec, "central", "robot_2", 200, cls)
        f = NetFilter("central", spec, DT)
        ros = {}
        for k in range(200):
            ros[k] = f.step(k)
            f.receive(cls, "robot_2", k, k * DT_NS, ("m", k))
        f.step(200)
        assert ros == head and f.counts() == head_counts
    flat = [m[1] for k in range(200) for m in ros[k]]
    assert flat != sorted(flat), "jitter of 0.1 s reorders scans 0.05 s apart"
    assert head_counts["scan"]["lost"] > 0


def test_a_bandwidth_cap_queues_each_link_and_the_filter_charges_what_headless_charges():
    from swarm_core.network import sizes

    size = sizes.pose_bytes(10)  # 588 bytes = 4704 bit
    roomy = NetworkModel(parse_net("bandwidth=1e6,seed=2"))
    assert roomy.fate("pose", "mocap", "robot_0", 0, 0.0, size).delay == pytest.approx(4704 / 1e6)
    tight = NetworkModel(parse_net("bandwidth=47040,seed=2"))  # 0.1 s a sample, offered every 0.05 s
    delays = [tight.fate("pose", "mocap", "robot_0", k, k * DT, size).delay for k in range(20)]
    assert delays == pytest.approx([0.1 + k * 0.05 for k in range(20)])  # the queue grows: a cap, not a cost
    other = tight.fate("pose", "mocap", "robot_1", 0, 0.0, size)
    assert other.delay == pytest.approx(0.1)  # another link has its own queue
    spec = parse_net(NET + ",bandwidth=60000,seed=4")
    links = HeadlessLinks(NetworkModel(spec))
    f = NetFilter("robot_1", spec, DT)
    head, ros = {}, {}
    for k in range(300):
        head[k] = [item for _, item in links.take("robot_1", k * DT)]
        ros[k] = f.step(k)
        links.send("pose", "mocap", ["robot_1"], k, k * DT, ("m", k), size)
        f.receive("pose", "mocap", k, k * DT_NS, ("m", k), size)
    f.step(300)
    assert ros == head and f.counts() == links.counts()
    assert links.counts()["pose"]["max_delay_s"] > 0.05 + 0.02 + 4704 / 60000  # queued behind earlier samples


@pytest.mark.usefixtures("ros_workspace")
def test_nominal_sizes_are_those_of_the_messages_the_nodes_send():
    import numpy as np
    from rclpy.serialization import serialize_message
    from swarm_core.network import sizes
    from swarm_core.roles import CentralPlanner, WorldModel
    from swarm_core.scenario import load_scenario
    from swarm_core.vocabulary import RegionResult
    from swarm_ros import convert

    stamp = convert.ns_to_stamp(123_456_789_012)
    for n in (4, 10):
        s = load_scenario("narrow_corners", n_agents=n, seed=1)
        p, world, central = s.params, WorldModel(s, 1), CentralPlanner(s, 1)
        ranges, points = world.sense()
        plan = central.plan(world.positions, points)
        region = RegionResult(center=np.array([1.0, 2.0]), radius=0.5, seq=7, mode="direct",
                              path=tuple((0.5 * i, 1.0, 2.0) for i in range(6)))
        pairs = {
            "pose": (convert.array_to_pose_array(world.positions, stamp), sizes.pose_bytes(n)),
            "scan": (convert.ranges_to_scan(ranges[n - 1], stamp, n - 1, p.beta, p.sensor_range, scan_time=p.dt),
                     sizes.scan_bytes(p.m)),
            "goals": (convert.plan_to_goal_msg(plan, 1, stamp), sizes.goals_bytes(n)),
            "master": (convert.master_msg(3, 1, 1, "lowest id among the best", stamp), sizes.designation_bytes()),
            "map_points": (convert.points_to_cloud(central.fitter.points, stamp),
                           sizes.map_points_bytes(len(central.fitter.points))),
            "region": (convert.region_to_msg(region, stamp, 2, 1), sizes.region_bytes(6)),
        }
        for name, (msg, nominal) in pairs.items():
            real = len(serialize_message(msg))
            assert abs(nominal - real) <= sizes.TOLERANCE * real, (n, name, nominal, real)


def test_local_links_are_exempt_and_a_perfect_network_passes_everything_at_once():
    spec = spec_from_parameter(NET, 1)
    f = NetFilter("robot_0", spec, DT)
    f.receive("region", "robot_0", 2, 0, "own plan")
    assert f.step(1) == ["own plan"] and f.counts()["total"]["sent"] == 0  # not a link between robots
    off = NetFilter("robot_0", spec_from_parameter("", 1), DT)
    assert not off.enabled
    off.receive("pose", "mocap", 0, 0, "a")
    assert off.step(0) == ["a"] and off.counts() == {}


def test_real_time_filter_releases_by_the_clock():
    spec = parse_net("delay=0.2,seed=1")
    f = NetFilter("robot_0", spec, DT, lockstep=False)
    f.receive("pose", "mocap", 7, 1_000_000_000, "sample")
    assert f.take(1.1) == []
    assert f.take(1.2) == ["sample"]


def test_reports_add_up_and_a_bad_spec_names_its_field(tmp_path):
    spec = spec_from_parameter(NET, 1)
    assert spec is not None and spec.seed == 1
    assert spec_from_parameter(NET + ",seed=9", 1).seed == 9  # the spec's own seed wins, as headless
    total = 0
    for name in ("central", "robot_0", "robot_1"):
        f = NetFilter(name, spec, DT)
        for k in range(50):
            f.receive("scan", "robot_3", k, k * DT_NS, k)
        f.step(60)
        f.write_report(str(tmp_path))
        total += f.counts()["total"]["sent"]
    counts, names = merge_reports(tmp_path.glob("*.json"))
    assert names == ["central", "robot_0", "robot_1"] and counts["total"]["sent"] == total == 150
    with pytest.raises(ConfigError, match="network delay"):
        spec_from_parameter("loss=0.1,delay=fast", 1)


@pytest.mark.usefixtures("ros_workspace")
def test_a_region_carries_its_path_knots_exactly_and_an_empty_path_still_decodes_from_a_bag():
    import numpy as np
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.msg import get_types_from_msg
    from swarm_core.results.bagio import MessageDefinitionResolver
    from swarm_core.vocabulary import RegionResult
    from swarm_ros import convert

    knots = ((12.35, 1.0 / 3.0, -2.5), (12.85, 0.1 + 0.2, -2.25))
    region = RegionResult(center=np.array([0.3, -2.25]), radius=0.5, seq=7, mode="direct", path=knots)
    back = convert.msg_to_region(convert.region_to_msg(region, convert.ns_to_stamp(0), 2, 1))
    assert back.path == knots and back.seq == 7  # float64 on the wire: bit-exact
    text = MessageDefinitionResolver().full_text("swarm_msgs/msg/VirtualRegion")
    store, types = get_typestore(Stores.EMPTY), {}
    first, *deps = text.split("=" * 80 + "\n")
    types.update(get_types_from_msg(first, "swarm_msgs/msg/VirtualRegion"))
    for part in deps:
        head, _, body = part.partition("\n")
        types.update(get_types_from_msg(body, head.split("MSG: ")[1]))
    store.register(types)
    for path in (knots, ()):
        msg = convert.region_to_msg(dataclasses.replace(region, path=path), convert.ns_to_stamp(0), 2, 1)
        decoded = store.deserialize_cdr(serialize_message(msg), "swarm_msgs/msg/VirtualRegion")
        assert len(decoded.path) == len(path)


# --- the full system -----------------------------------------------------------------------------

@pytest.mark.usefixtures("ros_workspace")
def test_lockstep_run_with_net_arrives_and_agrees_with_headless(tmp_path):
    from launcher_harness import finish_launcher, start_launcher
    from ros_harness import domain_id
    from swarm_core.mission import HeadlessMission
    from swarm_core.scenario import load_scenario

    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "4", "--seed", "1", "--rate", "0",
                                "--net", LOCKSTEP_NET, "--out", str(out), "--domain-id", str(domain_id(83)),
                                "--no-progress"],
                               tmp_path / "stderr.txt")
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt", timeout=900)  # fails on a child left behind
    assert code == 0, f"launcher exited {code}:\n{text[-3000:]}"
    ros = json.loads((out / "summary.json").read_text())
    assert ros["reached_target"] is True and ros["object_broken"] is False and ros["collisions"] == 0

    s = load_scenario("open_field", n_agents=4, seed=1)
    head = HeadlessMission(s, seed=1, network=parse_net(LOCKSTEP_NET)).run().summary
    for key in ("reached_target", "object_broken", "steps", "master_id", "regions"):
        assert ros[key] == head[key], (key, ros[key], head[key])
    for key in ("phase1_time_s", "phase2_time_s", "total_time_s"):
        assert abs(ros[key] - head[key]) <= 1e-9, (key, ros[key], head[key])
    assert math.isclose(ros["max_strain"], head["max_strain"], rel_tol=1e-6, abs_tol=1e-9)
    net = ros["network"]
    assert net["spec"] == head["network"]["spec"]
    assert sorted(net["receivers"]) == ["central", "robot_0", "robot_1", "robot_2", "robot_3"]
    for cls, c in head["network"]["counts"].items():
        for key in ("sent", "lost", "delayed", "retransmitted"):
            assert net["counts"][cls][key] == c[key], (cls, key, net["counts"][cls][key], c[key])
        assert math.isclose(net["counts"][cls]["max_delay_s"], c["max_delay_s"], abs_tol=1e-12)


def test_a_bad_net_spec_exits_2_with_one_line_naming_the_field(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "launch_swarm.py"), "--net", "loss=2",
                        "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--net.loss" in lines[0] and "Fix:" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x").exists()


@pytest.mark.usefixtures("ros_workspace")
def test_real_time_over_the_network_with_a_core_busy_arrives_intact_and_in_time(tmp_path):
    """Issue 7's "what must hold" at the suite's scale: short_field, N = 4, ``--rate 1``, one core kept busy
    by a spinning process (a robot computer is busy too), flown once without and once with ``--net NET``
    on every inter-robot link. Both arrive with the object intact (pad offsets below ``pad_tol``);
    with the network the mission takes at most 10 % longer than without, plus the lead the master plans
    ahead by for the loss it expects (``timing_for_spec``: a fixed cost per mission, 2.2 s at 10 % loss;
    on narrow_corners N = 10 it is 1.3 % of the mission, README "Network model"). The network model
    acted (messages lost and delayed, counted per receiver) and nothing is left running."""
    from launcher_harness import finish_launcher, start_launcher
    from realtime_sweep import busy_core
    from ros_harness import domain_id
    from swarm_core.mission_timed import timing_for_spec
    from swarm_core.scenario import load_scenario

    scenario = ROOT / "config" / "scenarios" / "short_field.yaml"
    params = load_scenario(str(scenario), n_agents=4, seed=1).params
    lead_cost = timing_for_spec(params, spec_from_parameter(NET, 1)).lead - timing_for_spec(params, None).lead
    runs = {}
    busy = busy_core()
    try:
        for i, (label, extra) in enumerate((("clean", []), ("net", ["--net", NET]),
                                            ("net_every2", ["--net", NET, "--set", "control_period=0.1"]))):
            out, log = tmp_path / label, tmp_path / f"{label}.stderr.txt"
            proc, err = start_launcher(["--scenario", str(scenario), "--agents", "4", "--seed", "1", "--rate", "1",
                                        *extra, "--out", str(out), "--domain-id", str(domain_id(84 + i))], log)
            code, text = finish_launcher(proc, err, log, timeout=420)
            s = json.loads((out / "summary.json").read_text())
            print(f"{label}: {s['outcome']} at {s.get('total_time_s')} s, max support offset "
                  f"{(s.get('max_support_offset') or 0) * 1000:.3f} mm, {s.get('failure_reason')}")
            assert code == 0 and s["reached_target"], f"{label}: {s.get('failure_reason')}\n{text[-2000:]}"
            assert s["object_broken"] is False and s["max_support_offset"] < params.pad_tol, (label, s)
            runs[label] = s
    finally:
        busy.kill()
        busy.wait(timeout=10)
    clean, net = runs["clean"]["total_time_s"], runs["net"]["total_time_s"]
    assert net <= 1.10 * clean + lead_cost + 1e-9, (net, clean, lead_cost)
    # the agents acting on every 2nd pose sample only (control_period 0.1 s; the launcher's choice at rate 2-3),
    # their robots on the command trajectories between: as good, with half the commands
    assert runs["net_every2"]["total_time_s"] <= 1.10 * clean + lead_cost + 1e-9, runs["net_every2"]
    from swarm_core.results.report_data import open_bag
    steps = runs["net_every2"]["steps"]
    sent = open_bag(tmp_path / "net_every2" / "bag").topics["/robot_0/cmd_vel"].message_count
    assert 0.4 * steps <= sent <= 0.6 * steps, (sent, steps)
    counts = runs["net"]["network"]["counts"]
    assert 0 < counts["total"]["lost"] < counts["total"]["sent"] and counts["total"]["delayed"] > 0, counts
    assert sorted(runs["net"]["network"]["receivers"]) == ["central", "robot_0", "robot_1", "robot_2", "robot_3"]
    assert "network" not in runs["clean"]


def test_net_with_faults_is_refused_with_one_line_and_starts_nothing(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "launch_swarm.py"), "--net", NET, "--fault",
                        "kill:master@20", "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("launch_swarm: --net:") and "faults" in line and "Fix:" in line, r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x").exists()
