"""Where each process of a run lives and how its participants find each other: ``--hosts``, ``--discovery``.

The launcher asks a :class:`Topology` for

* :meth:`Topology.start`: make the hosts (:mod:`launcher.hosts`) and the DDS profiles; lines to print;
* :meth:`Topology.services`: processes to start before the nodes (the discovery server), as
  ``(name, argv, env)``;
* :meth:`Topology.place`: a node's argv and environment (its host's namespace, profile, discovery);
* :meth:`Topology.launcher_env`: the environment of the launcher's own status watcher;
* :meth:`Topology.stop`: teardown (idempotent; a janitor does it too if the launcher dies).

Placement with ``--hosts K``: ``world_sim`` and ``central`` (and the discovery server) on host 0,
the agent processes round-robin over hosts 1 .. K-1 (all on host 0 when K = 1). Without
``--hosts`` everything stays on this host with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
(rmw_fastrtps then uses shared memory + UDPv4, as before), unless ``--transport udp`` (or ``auto`` with
N >= :data:`UDP_FROM_N`) puts every participant of the run on UDPv4 over the loopback only: the same
profile as a simulated host's, whitelisted to 127.0.0.1 (nothing leaves the machine). Shared memory
fails at start-up at N = 300 and more on a busy 2-core machine: Fast DDS's 1 s port health check times
out under the load and removes live ports, and the 512 kB segments overflow ("Buffer is being
invalidated"), README "A lockstep that scales".
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Callable

from launcher.discovery import MODES, DiscoveryServer, free_port
from launcher.dds_profile import SOCKET_BUFFER_BYTES, profile_env, socket_buffer_bytes, write_profile
from launcher.errors import ConfigError
from launcher.hosts import HostNetwork, check_available

HOST0_NAMES = ("world_sim", "central", "discovery_server")
TRANSPORTS = ("auto", "shm", "udp")
#: ``--transport auto`` takes UDPv4 over the loopback from this many agents on (one host, no ``--hosts``)
UDP_FROM_N = 200
LOOPBACK = "127.0.0.1"
#: set per run by the launcher (discovery always, profiles with --hosts), not taken from the user's shell
_DISCOVERY_KEYS = ("ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT")
_PROFILE_KEYS = ("ROS_STATIC_PEERS", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                 "ROS_LOCALHOST_ONLY")  # the last: rcl would ignore the discovery range and bring shared memory back


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--hosts", type=int, default=0, metavar="K",
                    help="run on K simulated hosts (network namespaces, root only): world_sim and central on "
                         "host 0, agents on the others; Fast DDS over UDPv4 only (default 0: this host)")
    ap.add_argument("--discovery", default="simple", choices=MODES,
                    help="DDS discovery: 'simple' (multicast/peers) or 'server' (a Fast DDS discovery server "
                         "the launcher starts and stops)")
    ap.add_argument("--transport", default="auto", choices=TRANSPORTS,
                    help="Fast DDS transport on this host (no --hosts): 'shm' (rmw_fastrtps's shared memory + "
                         f"UDPv4), 'udp' (UDPv4 over the loopback only), 'auto' (udp from N = {UDP_FROM_N} "
                         "agents on, else shm)")


class Topology:
    """One run's hosts, discovery and transport. ``hosts`` = 0: this host; ``discovery``: 'simple' or 'server';
    ``transport`` (this host only): 'shm', 'udp' or 'auto' (resolved with ``n_agents``, :data:`UDP_FROM_N`)."""

    def __init__(self, hosts: int, discovery: str, tag: str | None = None, transport: str = "auto",
                 n_agents: int = 0) -> None:
        if isinstance(hosts, bool) or not isinstance(hosts, int) or hosts < 0:
            raise ConfigError("--hosts", f"bad value {hosts!r}", "pass --hosts 4 (or 0 for this host)")
        if discovery not in MODES:
            raise ConfigError("--discovery", f"unknown mode {discovery!r}", f"pass one of: {', '.join(MODES)}")
        if transport not in TRANSPORTS:
            raise ConfigError("--transport", f"unknown transport {transport!r}", f"pass one of: {', '.join(TRANSPORTS)}")
        if hosts and transport == "shm":
            raise ConfigError("--transport", "shm with --hosts: simulated hosts talk over UDPv4 only",
                              "drop --transport (or pass udp)")
        self.k = hosts
        #: 'udp' or 'shm': every run on simulated hosts is UDPv4 only
        self.transport = "udp" if hosts or transport == "udp" or (transport == "auto" and n_agents >= UDP_FROM_N) \
            else "shm"
        self.discovery = discovery
        self.n_agents = int(n_agents)  # sets the profiles' heartbeat period (dds_profile.heartbeat_period_s)
        self.tag = str(os.getpid()) if tag is None else tag
        self.net: HostNetwork | None = None
        self.server: DiscoveryServer | None = None
        self._profiles: dict[int, Path] = {}
        self._agent_slot = 0
        if self.k:
            check_available()  # one clear line before anything starts
        if self.discovery == "server":
            from launcher.discovery import server_tool  # noqa: PLC0415 - fail early when the tool is missing
            server_tool()

    @classmethod
    def from_args(cls, args: argparse.Namespace, n_agents: int = 0) -> Topology:
        return cls(int(getattr(args, "hosts", 0) or 0), str(getattr(args, "discovery", "simple")),
                   transport=str(getattr(args, "transport", "auto")), n_agents=n_agents)

    @property
    def profiled(self) -> bool:
        """Whether every participant gets a UDPv4-only profile (simulated hosts, or ``udp`` on this host)."""
        return self.transport == "udp"

    # ---------------------------------------------------------------------------------- set-up
    def start(self, out: Path) -> list[str]:
        """Make the namespaces, profiles and the server's address; returns lines for the launcher to print."""
        lines: list[str] = []
        if self.k:
            self.net = HostNetwork.plan(self.k, self.tag)
            self.net.create()
            ddir = out / "dds"
            for i in range(self.k):
                self._profiles[i] = write_profile(ddir / f"host{i}.xml", self.net.address(i), self.n_agents)
            self._profiles[-1] = write_profile(ddir / "launcher.xml", self.net.bridge_address, self.n_agents)
            lines.append(f"hosts: {self.net.describe()}; Fast DDS over UDPv4 only (profiles in {ddir})")
        elif self.transport == "udp":
            self._profiles[0] = self._profiles[-1] = write_profile(out / "dds" / "loopback.xml", LOOPBACK,
                                                                   self.n_agents)
            own = [k for k in _PROFILE_KEYS if os.environ.get(k)]
            lines.append(f"transport: Fast DDS over UDPv4 on the loopback only, no shared memory "
                         f"(profile {self._profiles[0]})"
                         + (f"; your {', '.join(own)} not used (--transport shm keeps them)" if own else ""))
        if self.profiled and (buffer := socket_buffer_bytes()) < SOCKET_BUFFER_BYTES:
            lines.append(f"note: UDP socket buffers capped at {buffer} bytes by net.core.rmem_max/"
                         f"wmem_max; a large swarm's per-step burst may overflow them (raise both to "
                         f"{SOCKET_BUFFER_BYTES}: sysctl -w net.core.rmem_max={SOCKET_BUFFER_BYTES} "
                         f"net.core.wmem_max={SOCKET_BUFFER_BYTES})")
        if self.discovery == "server":
            if self.net is not None:
                self.server = DiscoveryServer(self.net.address(0), 11811)
            else:
                self.server = DiscoveryServer("127.0.0.1", free_port(int(self.tag) if self.tag.isdigit() else 0))
            lines.append(f"discovery: Fast DDS discovery server at {self.server.locator} "
                         f"(ROS_DISCOVERY_SERVER; for the ros2 CLI add ROS_SUPER_CLIENT=TRUE)")
        return lines

    def _host_env(self, base: dict[str, str], host: int) -> dict[str, str]:
        drop = _DISCOVERY_KEYS + (_PROFILE_KEYS if self.profiled else ())
        env = {k: v for k, v in base.items() if k not in drop}
        if self.profiled:
            env.update(profile_env(self._profiles[host if self.net is not None else 0]))
        if self.server is not None:
            env.update(self.server.client_env())
        return env

    def launcher_env(self, base: dict[str, str]) -> dict[str, str]:
        """The DDS variables of the launcher's own participant (the status watcher), on top of ``base``."""
        return self._host_env(base, -1)

    def services(self, base: dict[str, str]) -> list[tuple[str, list[str], dict[str, str]]]:
        """Processes to start before the nodes and to stop after them: ``(name, argv, env)``."""
        if self.server is None:
            return []
        cmd = self.server.command()
        env = self._host_env(base, 0)
        env.pop("ROS_DISCOVERY_SERVER", None)  # the server is no client of itself
        if self.net is not None:
            cmd = self.net.wrap(0, cmd)
        return [("discovery_server", cmd, env)]

    @staticmethod
    def service_ready(log: Path, alive: Callable[[], bool]) -> bool:
        """Whether a service from :meth:`services` (the discovery server) is up: polls its log, bounded."""
        return DiscoveryServer.wait_ready(log, alive)

    def host_of(self, name: str) -> int:
        """Host index of process ``name``: 0 for the sim, central and the server; agents round-robin on 1..K-1."""
        if self.k <= 1 or name in HOST0_NAMES:
            return 0
        host = 1 + self._agent_slot % (self.k - 1)
        self._agent_slot += 1
        return host

    def place(self, name: str, cmd: list[str], base: dict[str, str]) -> tuple[list[str], dict[str, str], int]:
        """``(argv, env, host)`` of node ``name`` (call once per process, in start order)."""
        host = self.host_of(name) if self.k else 0
        env = self._host_env(base, host)
        if self.net is not None:
            cmd = self.net.wrap(host, cmd)
        return cmd, env, host

    # ---------------------------------------------------------------------------------- teardown
    def stop(self) -> list[str]:
        """Remove the hosts (after every process ended); returns the names removed."""
        if self.net is None:
            return []
        return self.net.teardown()
