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
(up to :data:`SOCKET_BUFFER_BYTES`), so that a large swarm's per-step burst of small messages fits.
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
  </profiles>
</dds>
"""


#: Bytes: the UDP socket buffers asked for (the kernel caps them at net.core.rmem_max / wmem_max). The default
#: (212992 B) holds only about 200 small datagrams, and a lockstep step is a burst of one scan, one cmd_vel
#: (and in Phase 1 one goal) per agent into the same few sockets: at N = 300 the burst overflowed them and
#: every other step waited 2 s for the re-sends ("no cmd_vel from ... re-sending").
SOCKET_BUFFER_BYTES = 4 * 1024 * 1024


def socket_buffer_bytes() -> int:
    """:data:`SOCKET_BUFFER_BYTES`, or less where the kernel allows less (both limits, Linux)."""
    limit = SOCKET_BUFFER_BYTES
    for name in ("rmem_max", "wmem_max"):
        try:
            limit = min(limit, int(Path(f"/proc/sys/net/core/{name}").read_text()))
        except (OSError, ValueError):
            pass
    return limit


def profile_xml(address: str, peers_range: int = 32, buffer: int | None = None) -> str:
    """The profile text for a participant on IPv4 ``address``; ``peers_range``: participants probed per static peer;
    ``buffer``: UDP socket buffer bytes (default :func:`socket_buffer_bytes`)."""
    return TEMPLATE.format(address=escape(address), peers_range=int(peers_range),
                           buffer=int(socket_buffer_bytes() if buffer is None else buffer))


def write_profile(path: Path, address: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(profile_xml(address))
    return path


def profile_env(path: Path) -> dict[str, str]:
    """The environment that makes Fast DDS (2.x and 3.x) and rmw_fastrtps use the profile at ``path``."""
    return {"FASTRTPS_DEFAULT_PROFILES_FILE": str(path), "FASTDDS_DEFAULT_PROFILES_FILE": str(path),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
