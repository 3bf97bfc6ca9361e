#!/usr/bin/env python3
"""Launch the whole swarm as separate processes, show progress, shut down cleanly, write summary.json.

    scripts/launch_swarm.py [--config config/default.yaml] [--scenario NAME|PATH] [--agents N]
                            [--seed S] [--rate R] [--out DIR] [--domain-id D]
                            [--agents-per-process K] [--set key=value ...] [--swarm-key FILE]
                            [--no-progress] [--hosts K] [--discovery simple|server]
                            [--transport auto|shm|udp]

Starts, by their installed entry points (``install/<pkg>/lib/<pkg>/<exe>``, or the same path under
any ``AMENT_PREFIX_PATH`` prefix on a stock install):

* ``swarm_sim/world_sim`` (owns ``/clock``, records ``<out>/bag``),
* ``swarm_central/central_node``,
* N ``swarm_agent/agent_node`` processes (``--agents-per-process K`` > 1: ``agent_group``
  processes of K agents each, for large swarms),

each in its own process group, with a fresh ``ROS_DOMAIN_ID`` (``--domain-id``, default derived
from this process's PID) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``; the Fast DDS shared-memory
files of that domain that dead processes left are removed first (:func:`swarm_ros.shm.clean_domain_files`),
and a node whose shared-memory port is deleted while it runs is restarted if the mission has not started
yet, else named (:mod:`launcher.shm_watch`). Node logs go to
``<out>/logs/``. ``--rate 0`` (default) is lockstep: deterministic, as fast as the nodes go;
``--rate R > 0`` runs in real time times R.

``--hosts K`` (root) runs the nodes on K simulated hosts, Linux network namespaces on a private
bridge, Fast DDS over UDPv4 only; ``--discovery server`` uses a Fast DDS discovery server the
launcher starts and stops (both in ``scripts/launcher/``, see :mod:`launcher.topology`); ``--transport udp``
(``auto``: from N = 200 agents on) keeps the run on this host over UDPv4 on the loopback only. Every
namespace, veth and the bridge are removed afterwards, also after a crash of the launcher.

The scenario is validated before anything starts: a bad one prints one line (field, reason, fix)
and exits 2. On Ctrl-C (SIGINT) or SIGTERM the launcher forwards SIGINT to every child, waits,
then escalates to SIGTERM and SIGKILL; no process is left behind. Afterwards it reads the bag and
writes ``<out>/summary.json`` with the headless runner's keys plus ``wall_time_s`` and
``real_time_factor``. Exit status: 0 arrived, 1 mission failed, 2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
for _path in (ROOT / "src" / "swarm_core", ROOT / "src" / "swarm_ros", ROOT / "scripts"):  # + the launcher package
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from launcher.shm_watch import ShmWatch  # noqa: E402
from launcher.stall import stall_lines  # noqa: E402
from launcher.topology import Topology, add_arguments as add_topology_arguments  # noqa: E402
from swarm_core import launch_defaults  # noqa: E402
from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.realtime_margins import realtime_margins  # noqa: E402
from swarm_ros import domain_claim, shm, startup_gate  # noqa: E402  (no rclpy: file-system helpers only)

import launch_standalone  # noqa: E402  (--robots standalone: no world_sim, the real deployment's set)

EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Wall s the launcher waits for its own DDS participant to close (StatusWatcher.close).
WATCHER_CLOSE_TIMEOUT_S = 10.0
#: Set when that participant did not close: main() then exits without the interpreter's clean-up.
_HUNG_DDS = False

CONFIG_KEYS = {"scenario", "agents", "seed", "rate", "out", "agents_per_process", "overrides", "world_sim", "shutdown",
               "swarm_key", "robots", "faults", "net", "batch"}
WORLD_SIM_KEYS = set(launch_defaults.WORLD_SIM)
SHUTDOWN_KEYS = set(launch_defaults.SHUTDOWN)


# ------------------------------------------------------------------------------------ configuration
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default=str(ROOT / "config" / "default.yaml"), help="launcher YAML file")
    ap.add_argument("--scenario", help="built-in scenario name or YAML path")
    ap.add_argument("--agents", type=int, help="number of agents N (0 = the scenario's)")
    ap.add_argument("--seed", type=int, help="mission seed (-1 = the scenario's)")
    ap.add_argument("--rate", type=float, help="0 = lockstep as fast as possible; > 0 = real time x rate")
    ap.add_argument("--out", help="output directory (bag/, summary.json, logs/)")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID for the run (default: derived from the PID)")
    ap.add_argument("--agents-per-process", type=int, help="agents per process (1 = agent_node each)")
    ap.add_argument("--no-batch", dest="batch", action="store_false", default=None,
                    help="agent groups write each agent's cmd_vel and scan on its own topics (default in lockstep: one "
                         "batch per group and step, swarm_ros.batch)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="mission parameter override (Params field), repeatable, e.g. --set v_max=1.0")
    ap.add_argument("--swarm-key", metavar="FILE",
                    help="sign plans and designations with this key file (HMAC-SHA256); every node rejects unsigned ones")
    ap.add_argument("--robots", choices=launch_standalone.ROBOT_MODES,
                    help="sim (default): world_sim simulates the robots; standalone: no world_sim, per robot a "
                         "driver, a lidar and the agent, plus central, pose source, monitor and recorder (real time)")
    ap.add_argument("--fault", dest="faults", action="append", default=[], metavar="SPEC",
                    help="inject a fault at a sim time (repeatable; lockstep or real time, --agents-per-process 1): kill:agent=3@60, kill:master@80, "
                         "freeze:master@40+2, kill:central@5 (SIGKILL / SIGSTOP+SIGCONT to that process)")
    ap.add_argument("--net", metavar="SPEC",
                    help="network model between the robots (the headless runner's parser, "
                         "swarm_core.network.parse_net), e.g. loss=0.1,delay=0.05,jitter=0.02; flies timed plans")
    ap.add_argument("--no-progress", action="store_true", help="do not show progress")
    add_topology_arguments(ap)  # --hosts, --discovery (scripts/launcher/topology.py)
    return ap.parse_args(argv)


def load_config(args: argparse.Namespace) -> dict[str, Any]:
    """The launcher's settings: the YAML file, then the command line on top. Raises ConfigError."""
    path = Path(args.config)
    if not path.is_file():
        raise ConfigError("--config", f"no such file '{path}'", "pass an existing YAML file (see config/default.yaml)")
    try:
        cfg = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(str(path), f"malformed YAML ({' '.join(str(exc).split())[:120]})",
                          "fix the YAML syntax") from None
    if not isinstance(cfg, dict):
        raise ConfigError(str(path), "must be a mapping of settings", "see config/default.yaml")
    for key in cfg:
        if key not in CONFIG_KEYS:
            raise ConfigError(f"{path}: {key}", "unknown setting", f"use only: {', '.join(sorted(CONFIG_KEYS))}")
    for section, keys in (("world_sim", WORLD_SIM_KEYS), ("shutdown", SHUTDOWN_KEYS)):
        sub = cfg.get(section) or {}
        if not isinstance(sub, dict):
            raise ConfigError(f"{path}: {section}", "must be a mapping", "see config/default.yaml")
        for key in sub:
            if key not in keys:
                raise ConfigError(f"{path}: {section}.{key}", "unknown setting", f"use only: {', '.join(sorted(keys))}")
        cfg[section] = sub
    overrides = cfg.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise ConfigError(f"{path}: overrides", "must be a mapping of Params fields", "write e.g. {v_max: 1.0}")
    for item in args.set:
        if "=" not in item:
            raise ConfigError("--set", f"'{item}' is not key=value", "write e.g. --set v_max=1.0")
        key, value = item.split("=", 1)
        try:
            overrides[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ConfigError(f"--set {key}", f"value '{value}' is not valid YAML", "write a number, word or [x, y]") \
                from None
    cfg["overrides"] = overrides
    for key, value in (("scenario", args.scenario), ("agents", args.agents), ("seed", args.seed), ("rate", args.rate),
                       ("out", args.out), ("agents_per_process", args.agents_per_process), ("swarm_key", args.swarm_key),
                       ("robots", args.robots), ("batch", args.batch)):
        if value is not None:
            cfg[key] = value
    # a setting the config file leaves out (and the command line does not give): the one default
    cfg.setdefault("scenario", launch_defaults.SCENARIO)
    cfg.setdefault("agents", launch_defaults.N_AGENTS)
    cfg.setdefault("seed", launch_defaults.SEED)
    cfg.setdefault("rate", launch_defaults.RATE)
    cfg.setdefault("agents_per_process", launch_defaults.AGENTS_PER_PROCESS)
    if cfg.get("swarm_key"):
        from swarm_core.signing import load_key  # noqa: PLC0415
        cfg["swarm_key"] = str(Path(cfg["swarm_key"]).resolve())
        load_key(cfg["swarm_key"], field="--swarm-key")  # a missing or short key file fails before any node starts
    cfg.setdefault("robots", "sim")
    cfg.setdefault("batch", True)
    if not isinstance(cfg["batch"], bool):
        raise ConfigError("batch", f"bad value {cfg['batch']!r}", "write batch: true or batch: false (or pass --no-batch)")
    cfg["faults"] = [str(f) for f in (cfg.get("faults") or [])] + list(args.faults)
    if args.net is not None:
        cfg["net"] = args.net
    cfg["net"] = str(cfg.get("net") or "")
    from swarm_core.network import parse_net  # noqa: PLC0415
    if parse_net(cfg["net"]).enabled:  # a bad spec is a ConfigError naming the field (NetworkConfigError)
        overrides["plan_timing"] = "timed"  # the network runs the timed-plan protocol, as in the headless runner
    checks = (("agents", int, lambda v: v >= 0, "pass --agents 10 (0 = the scenario's N)"),
              ("seed", int, lambda v: v >= -1, "pass --seed 0 (-1 = the scenario's seed)"),
              ("rate", (int, float), lambda v: math.isfinite(v) and v >= 0, "pass --rate 0 (lockstep) or e.g. --rate 1"),
              ("agents_per_process", int, lambda v: v >= 1, "pass --agents-per-process 1 (or K > 1)"))
    for key, typ, ok, fix in checks:
        v = cfg[key]
        if isinstance(v, bool) or not isinstance(v, typ) or not ok(v):
            raise ConfigError(key, f"bad value {v!r}", fix)
    if cfg["robots"] not in launch_standalone.ROBOT_MODES:
        raise ConfigError("robots", f"unknown mode {cfg['robots']!r}", f"use one of: {', '.join(launch_standalone.ROBOT_MODES)}")
    if cfg["robots"] == "standalone":
        launch_standalone.check_config(cfg, args.rate)
    if not isinstance(cfg["scenario"], str) or not cfg["scenario"]:
        raise ConfigError("scenario", "is empty", "pass --scenario narrow_corners (or a YAML path)")
    sd = cfg["shutdown"]
    for key, default in launch_defaults.SHUTDOWN.items():
        v = sd.setdefault(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise ConfigError(f"shutdown.{key}", f"must be a positive number of seconds, got {v!r}", f"set {key}: {default}")
    if args.domain_id is not None and not 0 <= args.domain_id <= 101:
        raise ConfigError("--domain-id", f"{args.domain_id} is out of range", "pass a ROS_DOMAIN_ID in 0..101")
    return cfg


def find_executable(pkg: str, exe: str) -> Path:
    """``<prefix>/lib/<pkg>/<exe>`` from this checkout's install/ or any AMENT_PREFIX_PATH prefix."""
    prefixes = [ROOT / "install" / pkg] + [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        cand = prefix / "lib" / pkg / exe
        if cand.is_file() and os.access(cand, os.X_OK):
            return cand
    raise ConfigError(f"{pkg}/{exe}", "executable not found (the workspace is not built or not sourced)",
                      "run scripts/bootstrap.sh, then '. scripts/env.sh' (or colcon build and source install/setup.bash)")


def dds_env() -> dict[str, str]:
    """The DDS environment of every process of a run (the tests' harness uses the same)."""
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def _domain_in_use(domain: int) -> bool:
    """True when a DDS participant of ``domain`` holds its first unicast port (7410 + 250 d), or a run has
    claimed the domain (:mod:`swarm_ros.domain_claim`)."""
    if domain_claim.claimed(domain):
        return True
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(("127.0.0.1", 7410 + 250 * domain))
    except OSError:
        return True
    finally:
        sock.close()
    return False


def first_free_domain(first: int, claim: bool = False) -> int | None:
    """The first ROS_DOMAIN_ID not in use among ``1 + (first + i) % 101``, i = 0..100; ``None`` if all are.

    ``claim``: also claim it for this process (:func:`swarm_ros.domain_claim.claim`, atomic: a domain
    another launcher claims in the meantime is skipped).
    """
    for i in range(101):
        d = 1 + (first + i) % 101
        if not _domain_in_use(d) and (not claim or domain_claim.claim(d)):
            return d
    return None


def free_domain_id(seed: int) -> int:
    """A ROS_DOMAIN_ID in 1..101 derived from ``seed`` (the PID), skipping domains already in use, claimed
    for this launcher until it exits."""
    first = seed % 101
    found = first_free_domain(first, claim=True)
    return found if found is not None else 1 + first


# ------------------------------------------------------------------------------------ processes
def _die_with_parent() -> None:
    """In the child before exec (Linux): get SIGTERM if the launcher dies, even by SIGKILL (no orphans)."""
    try:
        import ctypes  # noqa: PLC0415

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


class Child:
    """One child process in its own process group, its log file and how it ended."""

    def __init__(self, name: str, cmd: list[str], env: dict[str, str], log_dir: Path) -> None:
        self.name = name
        self.cmd, self.env = cmd, env
        self.log_path = log_dir / f"{name}.log"
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in close()
        self._start()

    def _start(self) -> None:
        self.proc = subprocess.Popen(self.cmd, env=self.env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=_die_with_parent)
        self.pid = self.proc.pid

    def restart(self, reason: str, timeout: float = 10.0) -> None:
        """Stop the child (SIGTERM to its group, SIGKILL after ``timeout`` s) and start the same command again.

        Only before the mission starts (launcher.shm_watch): the new process appends to the same log,
        after a line giving ``reason``.
        """
        escalate([self], ((signal.SIGTERM, timeout), (signal.SIGKILL, 5.0)))
        self._log.write(f"\n[launch_swarm] restarting {self.name} (PID {self.pid}): {reason}\n".encode())
        self._log.flush()
        self._start()

    def poll(self) -> int | None:
        return self.proc.poll()

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the child's process group (its pgid is its PID), if it still runs."""
        if self.proc.poll() is not None:
            return
        try:
            os.killpg(self.pid, sig)
        except ProcessLookupError:
            pass
        except PermissionError:
            os.kill(self.pid, sig)

    def close(self) -> None:
        self._log.close()

    def tail(self, lines: int = 5) -> str:
        try:
            text = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


def escalate(children: list[Child], steps: tuple[tuple[int, float], ...]) -> None:
    """For each ``(signal, timeout s)`` of ``steps``: send it to the children still running and wait up to
    the timeout for them to end; then SIGKILL every child's process group (stragglers a child left, by
    its group id). The one stopping rule of a child: :func:`stop_all` and :meth:`Child.restart` use it."""
    for sig, timeout in steps:
        alive = [c for c in children if c.poll() is None]
        if not alive:
            break
        for c in alive:
            c.signal(sig)
        end = time.monotonic() + timeout
        while time.monotonic() < end and any(c.poll() is None for c in alive):
            time.sleep(0.05)
    for c in children:
        try:
            os.killpg(c.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def stop_all(children: list[Child], sigint_timeout: float, sigterm_timeout: float) -> None:
    """SIGINT every child, wait; then SIGTERM, wait; then SIGKILL. Reaps every process group."""
    escalate(children, ((signal.SIGINT, sigint_timeout), (signal.SIGTERM, sigterm_timeout), (signal.SIGKILL, 5.0)))
    for c in children:
        c.close()


def dump_stacks(children: list[Child], reason: str) -> None:
    """Ask the children a stall names (``robot_<i>``, ``central``) to write their Python stacks to their logs.

    Every node registers ``faulthandler`` on SIGUSR1 (``swarm_ros.node_common.StopRequest``), so
    the log of a silent node shows where each of its threads was when the mission gave up on it.
    """
    named = [c for c in children if c.poll() is None and (f"{c.name}," in reason + "," or f"{c.name} " in reason)]
    for c in named:
        try:
            os.kill(c.pid, signal.SIGUSR1)
        except (ProcessLookupError, PermissionError):
            continue
        print(f"launch_swarm: {c.name} stalled; its thread stacks are in {c.log_path}", file=sys.stderr)
        for line in stall_lines(c.log_path):
            print(f"launch_swarm:   {c.name}: {line}", file=sys.stderr)
    if named:
        time.sleep(0.5)


def _data(msg: Any) -> str:
    """A std_msgs/String's text (typed Any: rclpy's message types are opaque to mypy)."""
    return str(msg.data)


# ------------------------------------------------------------------------------------ progress
class StatusWatcher:
    """Subscribes to /swarm/status (own rclpy context) to show progress and to time the run."""

    def __init__(self, domain_id: int, label: str, total_distance: float, show: bool) -> None:
        import rclpy  # noqa: PLC0415 - only once the environment is set
        from rclpy.context import Context  # noqa: PLC0415
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415
        from rclpy.signals import SignalHandlerOptions  # noqa: PLC0415
        from swarm_msgs.msg import MissionStatus  # noqa: PLC0415

        self._rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("launcher", context=self.ctx, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.node.create_subscription(MissionStatus, "/swarm/status", self._on_status, qos)
        self.injector: Any = None  # launcher.faults.FaultInjector when the run injects faults
        self._applied_pub: Any = None
        self.first_wall: float | None = None
        self.last_wall: float | None = None
        self.last_sim = 0.0
        self.origin: float | None = None
        self.phase = ""
        self.final: Any = None
        self.progress = None
        if show:
            try:
                from swarm_core.progress import Progress  # noqa: PLC0415
                self.progress = Progress(label, total_distance)
            except ImportError:
                self.progress = None

    def _on_status(self, msg: Any) -> None:
        now = time.monotonic()
        if self.first_wall is None:
            self.first_wall = now
        self.last_wall = now
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if self.origin is None:  # standalone runs stamp on the system clock: show mission time
            self.origin = stamp if stamp > 1e8 else 0.0
        self.last_sim = stamp - self.origin
        self.phase = msg.phase_name
        if self.injector is not None:
            self.injector.on_step(int(msg.step))
        if msg.phase >= 4:
            self.final = msg
        if self.progress is not None:
            self.progress.update(self.last_sim, msg.phase_name, float(msg.distance_to_target),
                                 float(msg.eta_s) if msg.eta_s >= 0 else None)

    def inject(self, injector: Any) -> None:
        """Answer the sim's fault events (/swarm/events) with ``injector`` and confirm on /swarm/fault_applied."""
        from std_msgs.msg import String  # noqa: PLC0415
        from swarm_ros.qos import EVENT_LOG_QOS  # noqa: PLC0415

        self.injector = injector
        self._applied_pub = self.node.create_publisher(String, "/swarm/fault_applied", EVENT_LOG_QOS)
        injector.confirm = lambda key: self._applied_pub.publish(String(data=json.dumps({"applied": key})))
        self.node.create_subscription(String, "/swarm/events", lambda m: injector.on_event(_data(m)), EVENT_LOG_QOS)

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def close(self, timeout: float = WATCHER_CLOSE_TIMEOUT_S) -> bool:
        """Close the progress line and the watcher's participant; False when the participant did not close
        within ``timeout`` wall s. Seen once (2026-12-20, real time, after a SIGKILLed robot): Fast DDS
        2.14 deadlocked inside ``delete_datawriter`` (its event thread waiting for the PDP mutex while a
        receive thread, removing the dead participant's writers, held it and waited for the event thread),
        and the launcher hung for good after every node had exited. The close runs in a daemon thread
        so that the run still ends, writes its summary and exits (:func:`main` then skips the
        interpreter's clean-up, which would wait on the same locks)."""
        if self.progress is not None:
            self.progress.close()

        def _close() -> None:
            self.executor.shutdown()
            self.node.destroy_node()
            self._rclpy.try_shutdown(context=self.ctx)

        worker = threading.Thread(target=_close, name="watcher-close", daemon=True)
        worker.start()
        worker.join(timeout)
        return not worker.is_alive()


# ------------------------------------------------------------------------------------ the run
def _stop_flag() -> dict[str, Any]:
    flag: dict[str, Any] = {"signal": None}

    def handler(signum: int, _frame: Any) -> None:
        flag["signal"] = signum

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return flag


def batch_size(cfg: dict[str, Any], scenario: Any) -> int:
    """The ``agent_batch`` of the run: the group size K when agent groups (K > 1) run in lockstep without timed
    plans (``--net``) and with a strategy other than decentralized, unless ``--no-batch``; else 0 (per-agent
    topics). swarm_ros.batch says why."""
    k = int(cfg["agents_per_process"])
    ok = (k > 1 and cfg.get("batch", True) and float(cfg["rate"]) == 0.0 and cfg.get("robots", "sim") == "sim"
          and scenario.params.plan_timing != "timed" and scenario.params.strategy != "decentralized")
    return k if ok else 0


def build_commands(cfg: dict[str, Any], scenario: Any, out: Path) -> list[tuple[str, list[str]]]:
    """(name, argv) of every child; parameters go in through YAML params files in ``<out>/params``."""
    pdir = out / "params"
    pdir.mkdir(parents=True, exist_ok=True)
    lockstep = float(cfg["rate"]) == 0.0
    mission = {"scenario": str(cfg["scenario"]), "n_agents": int(scenario.n_agents), "seed": int(scenario.seed),
               "overrides": yaml.safe_dump(cfg["overrides"], default_flow_style=True).strip() if cfg["overrides"] else ""}
    if cfg.get("swarm_key"):
        mission["swarm_key_file"] = cfg["swarm_key"]  # every node signs and checks with it (swarm_core.signing)
    ws = cfg["world_sim"]
    sim_params = {**mission, "mode": "lockstep" if lockstep else "realtime",
                  "rate": float(cfg["rate"]) if not lockstep else 1.0, "out_dir": str(out),
                  "expect_launcher": True}  # the clock waits for this launcher's status reader (StatusWatcher)
    for key in WORLD_SIM_KEYS:
        if key in ws:
            sim_params[key] = float(ws[key]) if key != "record" else bool(ws[key])
    if cfg.get("net"):  # every node applies the model to what it receives (swarm_ros.net_filter)
        mission.update(network=cfg["net"], net_report_dir=str(out / "net"))
    agents = {**mission, "lockstep": lockstep}
    if not lockstep:  # plans and command trajectories cover a wall-clock margin (swarm_core.realtime_margins)
        margins = realtime_margins(float(cfg["rate"]), scenario.params.dt, scenario.params.replan_period,
                                   scenario.params.control_period)
        agents.update(plan_latency=margins.plan_latency, cmd_horizon=margins.cmd_horizon,
                      realtime_master_timeout=margins.master_timeout, control_every=margins.control_every)
        sim_params["realtime_master_timeout"] = margins.master_timeout  # the sim's admission judges claims alike
    if scenario.params.strategy == "decentralized":
        sim_params["expect_central"] = False
    if cfg.get("faults"):
        sim_params["faults"] = ",".join(cfg["faults"])  # lockstep: the sim holds each fault's step (launcher/faults.py)
    if batch_size(cfg, scenario):  # the groups' outputs as batches; every node derives the groups from K
        agents["agent_batch"] = sim_params["agent_batch"] = int(cfg["agents_per_process"])
    files = {
        "mission": {"/**": {"ros__parameters": agents}},
        "world_sim": {"/world_sim": {"ros__parameters": sim_params}},
    }
    for name, data in files.items():
        (pdir / f"{name}.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    mission_file, sim_file = str(pdir / "mission.yaml"), str(pdir / "world_sim.yaml")
    cmds = [("world_sim", [str(find_executable("swarm_sim", "world_sim")), "--ros-args", "--params-file", sim_file])]
    if scenario.params.strategy != "decentralized":  # decentralized: no central node (the agents decide)
        cmds.append(("central", [str(find_executable("swarm_central", "central_node")), "--ros-args",
                                 "--params-file", mission_file]))
    n, k = scenario.n_agents, int(cfg["agents_per_process"])
    if k <= 1:
        exe = str(find_executable("swarm_agent", "agent_node"))
        for i in range(n):
            cmds.append((f"robot_{i}", [exe, "--ros-args", "--params-file", mission_file, "-p", f"agent_id:={i}"]))
    else:
        exe = str(find_executable("swarm_agent", "agent_group"))
        for first in range(0, n, k):
            count = min(k, n - first)
            cmds.append((f"agents_{first}-{first + count - 1}",
                         [exe, "--ros-args", "--params-file", mission_file, "-p", f"first_id:={first}",
                          "-p", f"count:={count}"]))
    return cmds


def network_summary(net: str, seed: int, report_dir: Path) -> dict[str, Any]:
    """summary.json ``network``: the spec (seeded as the nodes seed it) and every node's counts summed
    (each node writes its receive-side counts when it ends, :mod:`swarm_ros.net_filter`)."""
    from swarm_ros.net_filter import merge_reports, spec_from_parameter  # noqa: PLC0415

    spec = spec_from_parameter(net, seed)
    counts, receivers = merge_reports(report_dir.glob("*.json")) if report_dir.is_dir() else ({}, [])
    return {"spec": spec.to_dict() if spec is not None else None, "counts": counts, "receivers": receivers}


def _break_figures(summary: dict[str, Any]) -> str:
    """The final line's object figures: the largest pad offset (the default break criterion, mm) and strain."""
    off = summary.get("max_support_offset")
    head = f"max support offset {off * 1000:.3f} mm, " if isinstance(off, float) else ""
    return f"{head}max strain {summary.get('max_strain') or 0.0:.4g}"


def write_summary(out: Path, summary: dict[str, Any]) -> Path:
    path = out / "summary.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    os.replace(tmp, path)
    return path


def run(argv: list[str] | None = None) -> int:
    t_launch = time.monotonic()
    t_launch_unix = time.time()
    args = parse_args(argv)
    try:
        cfg = load_config(args)
        from swarm_core.scenario import load_scenario  # noqa: PLC0415
        scenario = load_scenario(cfg["scenario"], n_agents=int(cfg["agents"]) or None,
                                 seed=None if int(cfg["seed"]) == -1 else int(cfg["seed"]),
                                 overrides=cfg["overrides"], check_path=True)
        from swarm_core.strategies import check_ros_supported  # noqa: PLC0415
        standalone = cfg["robots"] == "standalone"
        check_ros_supported(scenario.params, lockstep=float(cfg["rate"]) == 0 and not standalone,
                            faults=bool(cfg["faults"]), network=bool(cfg["net"]))
        from swarm_core.timed_plan import check_ros_timing  # noqa: PLC0415
        check_ros_timing(scenario.params, lockstep=float(cfg["rate"]) == 0 and not standalone)
        if cfg["net"] and cfg["faults"]:
            raise ConfigError("--net", "the network model runs without faults so far",
                              "drop the --fault options, or --net")
        if cfg["faults"]:
            from swarm_core.faults import parse_faults  # noqa: PLC0415
            parse_faults(cfg["faults"], scenario.n_agents)
            if standalone:
                raise ConfigError("--fault", "faults are injected in runs with world_sim only (it knows the sim time)",
                                  "drop --robots standalone, or the --fault options")
            if int(cfg["agents_per_process"]) != 1:
                raise ConfigError("--fault", "a fault hits one robot's process, and agent_group processes hold several",
                                  "run with --agents-per-process 1")
        for pkg, exe in launch_standalone.executables() if standalone else (
                ("swarm_sim", "world_sim"), ("swarm_central", "central_node"),
                ("swarm_agent", "agent_node" if int(cfg["agents_per_process"]) <= 1 else "agent_group")):
            find_executable(pkg, exe)
        try:
            import rclpy  # noqa: F401, PLC0415
            import swarm_msgs.msg  # noqa: F401, PLC0415
        except ImportError as exc:
            raise ConfigError("environment", f"cannot import ROS 2 ({exc})",
                              "source the workspace first: '. scripts/env.sh' (or source install/setup.bash)") from None
        topo = Topology.from_args(args, n_agents=scenario.n_agents)
        out = Path(cfg.get("out") or (ROOT / "runs" / datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")))
        if (out / "bag").exists():
            raise ConfigError("--out", f"'{out}' already holds a bag", "choose a new --out directory")
    except ConfigError as exc:
        print(f"launch_swarm: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    out.mkdir(parents=True, exist_ok=True)
    log_dir = out / "logs"
    log_dir.mkdir(exist_ok=True)
    domain = args.domain_id if args.domain_id is not None else free_domain_id(os.getpid())
    if not domain_claim.claim(domain):
        print(f"launch_swarm: ROS_DOMAIN_ID {domain} is claimed by another run on this machine; the two runs will "
              "see each other's nodes. Fix: leave --domain-id out (a free domain is picked) or pass another one",
              file=sys.stderr)
    dds = {"ROS_DOMAIN_ID": str(domain), **dds_env()}
    # Fast DDS's own warnings into the node logs (swarm_ros.dds_log): a port it resets is on record
    env = dict(os.environ, **dds, PYTHONUNBUFFERED="1", SWARM_DDS_WARNINGS=os.environ.get("SWARM_DDS_WARNINGS", "1"))
    flag = _stop_flag()  # from here on Ctrl-C is a request the loop below answers (no traceback)
    try:
        topo_lines = topo.start(out)
    except ConfigError as exc:
        topo.stop()
        print(f"launch_swarm: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    watcher_env = topo.launcher_env(dict(os.environ, **dds))
    for key in set(os.environ) - set(watcher_env):
        del os.environ[key]
    os.environ.update(watcher_env)  # the launcher's own status watcher too
    p = scenario.params
    mode = "lockstep" if float(cfg["rate"]) == 0 else f"real time x{cfg['rate']:g}"
    mode += ", standalone robots (no world_sim)" if standalone else ""
    label = f"{scenario.name} N={scenario.n_agents}"
    print(f"launch_swarm: {scenario.name}, N = {scenario.n_agents}, seed {scenario.seed}, {mode}, "
          f"ROS_DOMAIN_ID {domain}; output {out}", file=sys.stderr)
    for line in topo_lines:
        print(f"launch_swarm: {line}", file=sys.stderr)
    if not standalone and float(cfg["rate"]) > 2 and int(cfg["agents_per_process"]) == 1 and scenario.n_agents > 4:
        print(f"launch_swarm: note: real time x{cfg['rate']:g} with one process per agent on one computer; on a "
              "2-core machine N = 10 broke the object at rate 4 this way and arrived up to rate 5 with "
              "--agents-per-process 5 (README \"Real time: how fast\")", file=sys.stderr)

    stale = shm.clean_domain_files(domain)
    if stale:
        print(f"launch_swarm: removed {len(stale)} Fast DDS shared-memory files of domain {domain} that dead "
              "processes had left", file=sys.stderr)
    children: list[Child] = []
    services: list[Child] = []  # started before the nodes, stopped after them (the discovery server)
    shm_watch = ShmWatch()
    watcher: StatusWatcher | None = None
    t_first_status: float | None = None
    hosts_of: dict[str, int] = {}
    interrupted = False
    config_failed = False
    sim_code: int | None = None
    try:
        cmds = launch_standalone.build_commands(cfg, scenario, out, find_executable) if standalone else \
            build_commands(cfg, scenario, out)
        total = float(math.hypot(*(scenario.starts.mean(axis=0) - scenario.target)))
        for name, cmd, senv in topo.services(env):
            services.append(Child(name, cmd, senv, log_dir))
            if not topo.service_ready(services[-1].log_path, lambda: services[-1].poll() is None):
                raise ConfigError(name, f"did not start ({services[-1].tail(2) or 'no output'})",
                                  f"see {services[-1].log_path}, or use --discovery simple")
        for name, cmd in cmds:  # before any DDS thread exists here (preexec_fn after fork must stay simple)
            ccmd, cenv, hosts_of[name] = topo.place(name, cmd, env)
            children.append(Child(name, ccmd, cenv, log_dir))
        # DDS participants are created one at a time on this machine (swarm_ros.startup_gate: a Fast DDS
        # shared-memory race between participants created at the same moment leaves one deaf); the nodes
        # take the same gate in init_ros
        note = startup_gate.acquire()
        try:
            watcher = StatusWatcher(domain, label, total, show=not args.no_progress)
        finally:
            startup_gate.release()
        if note:
            print(f"launch_swarm: {note}", file=sys.stderr)
        if cfg["faults"]:
            from launcher.faults import FaultInjector  # noqa: PLC0415
            injector = FaultInjector(children, lambda key: None, lambda line: print(f"launch_swarm: {line}",
                                                                                   file=sys.stderr))
            watcher.inject(injector)
        sim = children[0]
        print(f"launch_swarm: started {len(children)} processes (PIDs {', '.join(str(c.pid) for c in children)}); "
              f"logs in {log_dir}", file=sys.stderr)
        while True:
            if flag["signal"] is not None:
                interrupted = True
                print(f"\nlaunch_swarm: {signal.Signals(flag['signal']).name} received: stopping every node",
                      file=sys.stderr)
                break
            sim_code = sim.poll()
            if sim_code is not None:
                break
            watcher.spin(0.05)
            shm_watch.check(children, before_start=watcher.first_wall is None)
        if not interrupted and watcher.final is not None and "stalled" in watcher.final.failure_reason:
            shm_watch.check(children, force=True)
            dump_stacks(children[1:], watcher.final.failure_reason)
    except ConfigError as exc:
        print(f"launch_swarm: {exc}", file=sys.stderr)
        config_failed = True
    finally:
        cfg_sd = cfg["shutdown"]
        if standalone and children and not interrupted:
            launch_standalone.wait_for_recorder(children, cfg_sd["sigint_timeout"])
        # the sim (standalone: the monitor) first (it finalises the bag), then everyone else, then the services
        if watcher is not None and watcher.injector is not None:
            watcher.injector.release_all()  # a frozen child must run to take SIGINT
        if children:
            stop_all(children[:1], cfg_sd["sigint_timeout"], cfg_sd["sigterm_timeout"])
            stop_all(children[1:], cfg_sd["sigint_timeout"], cfg_sd["sigterm_timeout"])
        stop_all(services, cfg_sd["sigint_timeout"], cfg_sd["sigterm_timeout"])
        if watcher is not None:
            t_first_status = watcher.first_wall
            if not watcher.close():
                global _HUNG_DDS  # noqa: PLW0603 - main() must not wait for the stuck participant at exit
                _HUNG_DDS = True
                print(f"launch_swarm: the launcher's own DDS participant did not close within "
                      f"{WATCHER_CLOSE_TIMEOUT_S:.0f} s (a Fast DDS deadlock, see StatusWatcher.close); "
                      "the run's nodes have ended, going on", file=sys.stderr)
        removed = topo.stop()
        if removed:
            print(f"launch_swarm: hosts removed: {', '.join(removed)}", file=sys.stderr)
    if config_failed:
        return EXIT_CONFIG
    wall = time.monotonic() - t_launch
    sim_code = children[0].poll() if children else None
    for c in children[1:]:
        code = c.poll()
        faulted = watcher is not None and watcher.injector is not None and c.name in watcher.injector.hit
        if code not in (0, None, -signal.SIGINT, 130) and not interrupted and not faulted:
            print(f"launch_swarm: {c.name} (PID {c.pid}) exited with {code}; last log lines:\n{c.tail()}",
                  file=sys.stderr)
    summary: dict[str, Any] = {}
    try:
        from swarm_core.results.run_summary import summary_from_bag  # noqa: PLC0415
        summary = summary_from_bag(out / "bag", p.dt)
    except Exception as exc:  # noqa: BLE001 - a summary must still be written, saying why
        summary = {"failure_reason": f"could not read the bag: {' '.join(str(exc).split())}",
                   "reached_target": False}
    summary.update({"scenario": scenario.name, "agents": scenario.n_agents, "seed": scenario.seed,
                    "strategy": scenario.params.strategy})
    if interrupted and not summary.get("reached_target"):
        summary["failure_reason"] = summary.get("failure_reason") or "interrupted"
    stepping_wall = ((watcher.last_wall - watcher.first_wall)
                     if (watcher and watcher.first_wall is not None and watcher.last_wall is not None) else None)
    sim_time = float(summary.get("sim_time_s") or 0.0)
    summary["outcome"] = "arrived" if summary.get("reached_target") else ("interrupted" if interrupted else "failed")
    summary["object_intact"] = not summary.get("object_broken", False)
    summary["mode"] = "lockstep" if float(cfg["rate"]) == 0 else "realtime"
    summary["wall_time_s"] = wall
    summary["stepping_wall_time_s"] = stepping_wall
    summary["real_time_factor"] = (sim_time / stepping_wall) if stepping_wall else None
    summary["processes"] = len(children)
    summary["agent_batch"] = batch_size(cfg, scenario)  # 0: every agent on its own topics (swarm_ros.batch)
    summary["startup_wall_time_s"] = (t_first_status - t_launch) if t_first_status is not None else None
    summary["launch_time_unix"] = t_launch_unix  # wall clock (s since 1970) at the launcher's start
    summary["hosts"] = topo.k
    summary["discovery"] = topo.discovery
    summary["transport"] = topo.transport
    if topo.k:
        summary["process_hosts"] = {name: hosts_of.get(name) for name in (c.name for c in children)}
    summary["robots"] = cfg["robots"]
    summary["world_sim_exit_code" if not standalone else "monitor_exit_code"] = sim_code
    summary["bag"] = str(out / "bag")
    if cfg["net"]:
        summary["network"] = network_summary(cfg["net"], scenario.seed, out / "net")
    if shm_watch.found:
        summary["dds_shm_deleted_in_use"] = shm_watch.found
    if shm_watch.restarted:
        summary["dds_shm_restarted_before_start"] = shm_watch.restarted
    spath = write_summary(out, summary)
    ok = bool(summary.get("reached_target"))
    if ok:
        print(f"launch_swarm: ARRIVED at t = {summary['total_time_s']:.2f} s (phase 1 {summary['phase1_time_s']:.2f} s,"
              f" phase 2 {summary['phase2_time_s']:.2f} s), {_break_figures(summary)}, "
              f"{wall:.1f} s wall, {summary['real_time_factor'] or 0:.1f}x real time", file=sys.stderr)
    else:
        print(f"launch_swarm: mission FAILED: {summary.get('failure_reason') or 'see the logs'}", file=sys.stderr)
        if sim_code not in (0, 1) and children and not interrupted:
            print(f"launch_swarm: {children[0].name} exited with {sim_code}; last log lines:\n{children[0].tail()}",
                  file=sys.stderr)
    print(f"launch_swarm: bag {out / 'bag'}, summary {spath}", file=sys.stderr)
    if interrupted:
        return EXIT_INTERRUPTED
    return EXIT_OK if ok else EXIT_FAILED


def main() -> None:
    code = run()
    if _HUNG_DDS:  # a daemon thread is stuck inside Fast DDS: the interpreter's exit would wait on it
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    main()
