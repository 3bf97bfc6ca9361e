"""The Fast DDS XML profile of a participant on a simulated host: UDPv4 only, one interface.

Fast DDS (2.14, the Jazzy wheels) reads the file named by ``FASTRTPS_DEFAULT_PROFILES_FILE``
(``FASTDDS_DEFAULT_PROFILES_FILE`` for 3.x; both are set) and applies its
``is_default_profile`` participant profile to every participant rmw_fastrtps creates. rmw_fastrtps
(Jazzy, ``participant.cpp``) keeps that profile's transports only when
``ROS_AUTOMATIC_DISCOVERY_RANGE`` is ``SUBNET`` (or ``SYSTEM_DEFAULT``): under ``LOCALHOST`` it
replaces them with its own shared-memory + UDPv4 pair, under ``OFF`` it allows no peer. So a
``--hosts`` run uses ``SUBNET`` with this profile: built-in transports off (no shared memory, no
default UDP on every interface), one UDPv4 transport whitelisted to the host's address, so that
every byte, discovery and data, crosses the bridge. Its socket buffers are as large as the kernel allows
(up to :data:`SOCKET_BUFFER_BYTES`), so that a large swarm's per-step burst of small messages fits, and
its default DataWriter profile makes a reliable writer repair a lost sample after
:func:`heartbeat_period_s` (0.1 s up to N = 300, else Fast DDS's 3 s; rmw_fastrtps starts every writer from the default
DataWriter profile and sets only the ROS QoS, the publish mode, the memory policy and data sharing on it, so the writer
times stay as written here).
Discovery stays the default simple discovery
(multicast 239.255.0.1 through the bridge) unless ``ROS_DISCOVERY_SERVER`` makes the participant a
discovery-server client.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import escape

TEMPLATE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- written by scripts/launcher/dds_profile.py: UDPv4 only on {address} (no shared memory) -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>swarm_udpv4</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>{address}</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>{peers_range}</maxInitialPeersRange>
        <sendBufferSize>{buffer}</sendBufferSize>
        <receiveBufferSize>{buffer}</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="swarm_udpv4_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>swarm_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="swarm_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>{hb_sec}</sec>
          <nanosec>{hb_nanosec}</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
"""


#: Bytes: the UDP socket buffers asked for (the kernel caps them at net.core.rmem_max / wmem_max). The default
#: (212992 B) holds only about 200 small datagrams, and a lockstep step is a burst of one scan, one cmd_vel
#: (and in Phase 1 one goal) per agent into the same few sockets: at N = 300 the burst overflowed them and
#: every other step waited 2 s for the re-sends ("no cmd_vel from ... re-sending").
SOCKET_BUFFER_BYTES = 4 * 1024 * 1024


#: Seconds between a reliable writer's periodic heartbeats in a run of up to :data:`SHORT_HEARTBEAT_MAX_N` agents.
SHORT_HEARTBEAT_S = 0.1
#: Agents: the largest run that gets :data:`SHORT_HEARTBEAT_S`; larger ones keep :data:`FASTDDS_HEARTBEAT_S`.
SHORT_HEARTBEAT_MAX_N = 300
#: Seconds: Fast DDS's own heartbeat period (``WriterTimes::heartbeatPeriod``).
FASTDDS_HEARTBEAT_S = 3.0


def heartbeat_period_s(n_agents: int) -> float:
    """Seconds between a reliable writer's periodic heartbeats in a run of ``n_agents``.

    A reader learns that it lost a sample only from the writer's next sample or heartbeat, and a lockstep step
    writes each reliable sample once (a cmd_vel per agent, the sim's status and poses) and waits for it: with Fast
    DDS's 3 s every loss stalls the step until world_sim's 2 s re-send (which does not bring a lost cmd_vel back)
    and then the heartbeat. But a writer heartbeats every period for as long as a reader has not acknowledged a
    sample (Fast DDS ``StatefulWriter::send_periodic_heartbeat``), and world_sim reads one reliable cmd_vel writer
    per agent through one socket, the one whose overflow loses the samples. Measured (2026-12-21, this 2-core
    machine, three or ten groups of 100, UDPv4 loopback, ``open_field``; world_sim's drops from ``ss -uam``):

    - N = 300 with the kernel's default 212992-byte buffers, 60 steps: 159.5 s of stepping and 26 re-send
      warnings with 3 s; 67.0 s and 55.6 s (2 and 0) with 0.1 s for every writer; 153.4 s (24) with 0.1 s only
      for world_sim's ``/swarm/status``, ``/swarm/poses`` and ``/clock`` (so the lost samples were cmd_vels);
    - N = 1000 with 4 MiB buffers: 3 s made 30 steps in 195.7 s (world_sim's socket dropped 30,275 datagrams);
      0.5 s made 6 steps in 215.0 s (513,734 dropped), 0.1 s 13 steps in 214.6 s.

    Hence the short period up to :data:`SHORT_HEARTBEAT_MAX_N` agents and Fast DDS's beyond.
    """
    return SHORT_HEARTBEAT_S if int(n_agents) <= SHORT_HEARTBEAT_MAX_N else FASTDDS_HEARTBEAT_S


def socket_buffer_bytes() -> int:
    """:data:`SOCKET_BUFFER_BYTES`, or less where the kernel allows less (both limits, Linux)."""
    limit = SOCKET_BUFFER_BYTES
    for name in ("rmem_max", "wmem_max"):
        try:
            limit = min(limit, int(Path(f"/proc/sys/net/core/{name}").read_text()))
        except (OSError, ValueError):
            pass
    return limit


def profile_xml(address: str, peers_range: int = 32, buffer: int | None = None, n_agents: int = 0) -> str:
    """The profile text for a participant on IPv4 ``address``; ``peers_range``: participants probed per static peer;
    ``buffer``: UDP socket buffer bytes (default :func:`socket_buffer_bytes`); ``n_agents``: the run's N (sets
    :func:`heartbeat_period_s`)."""
    hb_ns = round(heartbeat_period_s(n_agents) * 1e9)
    return TEMPLATE.format(address=escape(address), peers_range=int(peers_range),
                           buffer=int(socket_buffer_bytes() if buffer is None else buffer),
                           hb_sec=hb_ns // 1_000_000_000, hb_nanosec=hb_ns % 1_000_000_000)


def write_profile(path: Path, address: str, n_agents: int = 0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(profile_xml(address, n_agents=n_agents))
    return path


def profile_env(path: Path) -> dict[str, str]:
    """The environment that makes Fast DDS (2.x and 3.x) and rmw_fastrtps use the profile at ``path``."""
    return {"FASTRTPS_DEFAULT_PROFILES_FILE": str(path), "FASTDDS_DEFAULT_PROFILES_FILE": str(path),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
