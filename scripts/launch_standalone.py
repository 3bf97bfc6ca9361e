"""``scripts/launch_swarm.py --robots standalone``: the swarm run the way real robots are run.

No ``world_sim``: nothing simulates the world and nothing owns a clock. Every node runs on ROS time
(``use_sim_time:=false``, the system clock) in real time (``lockstep:=false``), and the set started is
the one a real deployment has (docs: README "Running it the way real robots are run"):

per robot ``i``
    ``swarm_robots/robot_driver`` (cmd_vel -> odometry: the robot's base), ``swarm_robots/robot_lidar``
    (LaserScan from the map on ``/robot_<i>/lidar/scan``: the robot's lidar) and
    ``swarm_agent/agent_node`` (``sensing_source:=topic scan_input_topic:=/robot_<i>/lidar/scan``: the
    robot's computer);
once
    ``swarm_central/central_node``, ``swarm_robots/pose_source`` (``/swarm/poses`` from the odometries:
    motion capture's place), ``swarm_sim/object_monitor`` (object, fragility, status, the end) and
    ``swarm_sim/bag_recorder`` (``<out>/bag``).

The monitor is the run's primary process (its exit ends the run: 0 arrived, 1 failed); the
recorder closes the bag by itself on the final status. Real time only: ``--rate`` is implied 1, and
any other rate is a ConfigError, since without a simulated clock nothing can run faster or slower
than the wall clock.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import yaml
from swarm_core.errors import ConfigError
from swarm_core.realtime_margins import realtime_margins

ROBOT_MODES = ("sim", "standalone")
#: The primary child (its exit ends the run) and the recorder, by name.
PRIMARY, RECORDER = "object_monitor", "bag_recorder"


def lidar_topic(i: int) -> str:
    """``/robot_<i>/lidar/scan`` (swarm_ros.topics.lidar_topic, without importing rclpy here)."""
    return f"/robot_{i}/lidar/scan"


def check_config(cfg: dict[str, Any], rate_given: float | None) -> None:
    """Standalone settings: real time (rate 1, implied when not given) and one agent per process."""
    rate = float(cfg["rate"]) if rate_given is None else float(rate_given)
    if rate_given is None and rate == 0.0:
        rate = 1.0  # the config file's lockstep default: standalone implies real time
    if rate != 1.0:
        raise ConfigError("--rate", f"{rate:g} with --robots standalone: the robots run on their own clocks in real "
                          "time (no simulated clock to run faster, slower or in lockstep)",
                          "drop --rate (or pass --rate 1); use --robots sim for lockstep or another rate")
    if int(cfg["agents_per_process"]) != 1:
        raise ConfigError("--agents-per-process", f"{cfg['agents_per_process']} with --robots standalone: each agent "
                          "runs on its own robot", "drop --agents-per-process (or pass 1)")
    if cfg.get("swarm_key"):
        raise ConfigError("--swarm-key", "not passed to the standalone nodes yet (the monitor and recorder do not "
                          "check signatures)", "drop --swarm-key, or use --robots sim")
    cfg["rate"] = 1.0


def executables() -> list[tuple[str, str]]:
    """(package, executable) of every node a standalone run starts."""
    return [("swarm_sim", "object_monitor"), ("swarm_sim", "bag_recorder"), ("swarm_central", "central_node"),
            ("swarm_robots", "pose_source"), ("swarm_robots", "robot_driver"), ("swarm_robots", "robot_lidar"),
            ("swarm_agent", "agent_node")]


def _margins(dt: float) -> dict[str, Any]:
    """The agents' ``plan_latency`` (s) and ``cmd_horizon`` (samples) at real time x1 for period ``dt``."""
    m = realtime_margins(1.0, dt)
    return {"plan_latency": m.plan_latency, "cmd_horizon": m.cmd_horizon}


def build_commands(cfg: dict[str, Any], scenario: Any, out: Path,
                   find_executable: Callable[[str, str], Path]) -> list[tuple[str, list[str]]]:
    """(name, argv) of every child, the monitor first; parameters through YAML files in ``<out>/params``."""
    pdir = out / "params"
    pdir.mkdir(parents=True, exist_ok=True)
    n = int(scenario.n_agents)
    mission = {"scenario": str(cfg["scenario"]), "n_agents": n, "seed": int(scenario.seed),
               "overrides": yaml.safe_dump(cfg["overrides"], default_flow_style=True).strip() if cfg["overrides"] else "",
               "use_sim_time": False}
    # who must have matched before the first sample: the N agents, central, the monitor/recorder, the launcher
    net = {"network": cfg["net"], "net_report_dir": str(out / "net")} if cfg.get("net") else {}
    files = {  # the network model between the robots: applied by the agents and central on receipt (net_filter)
        "mission": {"/**": {"ros__parameters": {**mission, "lockstep": False, **net,
                                                **_margins(scenario.params.dt)}}},
        "pose_source": {"/pose_source": {"ros__parameters": {**mission, "expect_subscribers": n + 3}}},
        "object_monitor": {"/object_monitor": {"ros__parameters": {**mission, "expect_subscribers": n + 3}}},
        "bag_recorder": {"/bag_recorder": {"ros__parameters": {**mission, "out_dir": str(out)}}},
    }
    for name, data in files.items():
        (pdir / f"{name}.yaml").write_text(yaml.safe_dump(data, sort_keys=False))

    def node(pkg: str, exe: str, params: str, *extra: str) -> list[str]:
        return [str(find_executable(pkg, exe)), "--ros-args", "--params-file", str(pdir / f"{params}.yaml"), *extra]

    cmds = [(PRIMARY, node("swarm_sim", "object_monitor", "object_monitor")),
            (RECORDER, node("swarm_sim", "bag_recorder", "bag_recorder")),
            ("central", node("swarm_central", "central_node", "mission")),
            ("pose_source", node("swarm_robots", "pose_source", "pose_source"))]
    for i in range(n):
        robot = ("-r", f"__ns:=/robot_{i}", "-p", f"agent_id:={i}")
        cmds += [(f"robot_{i}_driver", node("swarm_robots", "robot_driver", "mission", *robot)),
                 (f"robot_{i}_lidar", node("swarm_robots", "robot_lidar", "mission", *robot)),
                 (f"robot_{i}", node("swarm_agent", "agent_node", "mission", "-p", f"agent_id:={i}",
                                     "-p", "sensing_source:=topic", "-p", f"scan_input_topic:={lidar_topic(i)}"))]
    return cmds


def wait_for_recorder(children: list[Any], timeout: float) -> None:
    """After the monitor's exit: give the recorder ``timeout`` s to record the final status and close the bag."""
    rec = [c for c in children if c.name == RECORDER]
    end = time.monotonic() + timeout
    while rec and rec[0].poll() is None and time.monotonic() < end:
        time.sleep(0.05)
