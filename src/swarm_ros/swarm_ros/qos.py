"""QoS profiles of the swarm's topics, chosen on purpose (docs/ARCHITECTURE.md "ROS names").

* ``SENSOR_QOS`` scans: best effort, volatile, depth 5 (``qos_profile_sensor_data``): a lost scan
  is replaced by the next one; in lockstep agents re-send the current step's scan while the step is
  stalled, so a dropped datagram cannot dead-lock the barrier.
* ``COMMAND_QOS`` cmd_vel: reliable, volatile, depth 10: every command must arrive.
  ``AGENT_COMMAND_QOS`` is the agent's own cmd_vel writer: the same, offering automatic liveliness with a
  lease of :data:`COMMAND_LIVELINESS_LEASE_S`, so a reader learns within about a second that the agent's
  process is gone or stopped (Fast DDS asserts it from its own C++ thread every 2/3 of the lease, whatever
  the Python side is doing; the participant lease, 20 s by default, is what the graph would take). Any
  reader with the default (infinite) requested lease stays compatible, but only a reader that requests
  a finite lease is told (Fast DDS checks the reader's lease): world_sim's one cmd_vel reader per agent
  requests it (:func:`command_watch_qos`; measured here: a SIGKILLed writer reported not alive 1 s after
  the kill; the graph still listed it 14 s later). So world_sim hears only a cmd_vel writer that offers
  a lease of at most the one its reader requests (:func:`command_watch_lease_s`; the agents'
  ``AGENT_COMMAND_QOS`` offers :data:`COMMAND_LIVELINESS_LEASE_S`); any other
  (``ros2 topic pub``, a teleop node) is told incompatible and world_sim logs which topic and why. It
  once had a second, best-effort reader per agent for the lease; one reader is also what Fast DDS
  needs to address a sample to it: a writer with two or more matched readers of different entity ids
  sends every sample and heartbeat to ``ENTITYID_UNKNOWN``, and the receiving participant then offers
  it to every one of its readers (``MessageReceiver::findAllReaders``). Measured here (2-core machine,
  UDPv4 loopback, 1000 TwistStamped/s into a participant that holds 3000 other readers; ``python
  scripts/benchmark_dds_dispatch.py``): 99 us of the receiver's CPU per sample with one reader of the
  topic, 643 us with two, against 98 and 108 us without the 3000 readers. At N = 1000 world_sim
  holds about 3N readers.
* ``STATE_QOS`` poses, odometry, status, object: reliable, volatile, depth 10. In real time their
  readers use ``REALTIME_STREAM_SUB_QOS`` (:func:`state_sub_qos`): best effort, volatile, depth 10. Each
  sample supersedes the one before (an agent acts on the newest pose sample, its robot runs on its command
  trajectory meanwhile), so a retransmission would only arrive late, and a reliable reader costs its
  writer an ack exchange per sample: measured here (2-core machine, one SHM reader in another process),
  a TwistStamped publish took 106 us of the writer's CPU to a reliable reader and 43 us to a best-effort
  one, and world_sim publishes 14 samples per step at 80 steps per second at rate 4. A best-effort reader
  matches the reliable writers, so lockstep (whose barrier needs every sample, reliable readers) keeps
  the same writers.
* ``LATCHED_QOS`` goals, regions, master designation, load, obstacles: reliable, transient local,
  depth 1, so a late joiner still receives the plan in force. ``LATCHED_SUB_QOS`` is the matching
  subscriber side with a deeper queue, so two plans published back to back are both delivered.
* ``AGENT_GOAL_QOS`` ``/robot_<i>/goal`` (strategy centralized: the central node's goal for agent i every
  period): reliable, transient local, depth 10. Every goal must arrive, and one sent before the agent's
  reader matched is still delivered (the writer keeps the last 10; lockstep has at most 2 outstanding).
* ``NEIGHBOUR_QOS`` ``/robot_<i>/flood`` and ``/robot_<i>/consensus`` (strategy decentralized: the rounds an
  agent sends its neighbours inside a held lockstep step): reliable, transient local, depth 50, so no
  round is lost, one sent before a reader matched included (a sender is at most one round ahead).
  ``/robot_<i>/decision`` (an agent's decided state, its step ack) uses ``AGENT_GOAL_QOS``.
* ``ACK_QOS`` step acks: reliable, volatile, depth 100; also ``/swarm/rejections`` (``EVENTS_QOS``).

Recorder side (``world_sim``'s raw subscriptions, deep queues so a burst loses nothing):

* ``RECORD_LATCHED_QOS`` latched topics: reliable, transient local (gets what was sent before it
  joined), depth 50.
* ``RECORD_RELIABLE_QOS`` commands and acks: reliable, volatile, depth 100.
* ``RECORD_SENSOR_QOS`` scans: best effort (a reliable reader would not match sensor data),
  volatile, depth 50; in real time also the commands and command trajectories (:func:`command_record_qos`):
  world_sim is the robots' side of a link that may lose a command, which the trajectory before it covers.

This module is the single source of the swarm's QoS: every node imports it.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

_RELIABLE = ReliabilityPolicy.RELIABLE
_BEST_EFFORT = ReliabilityPolicy.BEST_EFFORT
_VOLATILE = DurabilityPolicy.VOLATILE
_TRANSIENT_LOCAL = DurabilityPolicy.TRANSIENT_LOCAL


def _keep_last(depth: int, reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> QoSProfile:
    """A keep-last profile of ``depth`` messages."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability)


SENSOR_QOS: QoSProfile = qos_profile_sensor_data
COMMAND_QOS = _keep_last(10, _RELIABLE, _VOLATILE)
#: Wall s: the liveliness lease the agent's cmd_vel writer offers (AGENT_COMMAND_QOS).
COMMAND_LIVELINESS_LEASE_S = 1.0
AGENT_COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=_RELIABLE,
                               durability=_VOLATILE, liveliness=LivelinessPolicy.AUTOMATIC,
                               liveliness_lease_duration=Duration(seconds=COMMAND_LIVELINESS_LEASE_S))
STATE_QOS = _keep_last(10, _RELIABLE, _VOLATILE)
#: An agent group's batched step outputs (swarm_ros.batch, lockstep only): the cmd_vel batch is written as an agent's
#: cmd_vel (AGENT_COMMAND_QOS, so world_sim's reader watches the group's liveliness), the scan batch reliable: one
#: lost sample would be K scans, and in lockstep the barrier waits for them anyway
BATCH_CMD_QOS = AGENT_COMMAND_QOS
BATCH_SCAN_QOS = STATE_QOS
LATCHED_QOS = _keep_last(1, _RELIABLE, _TRANSIENT_LOCAL)
LATCHED_SUB_QOS = _keep_last(10, _RELIABLE, _TRANSIENT_LOCAL)
ACK_QOS = _keep_last(100, _RELIABLE, _VOLATILE)
AGENT_GOAL_QOS = _keep_last(10, _RELIABLE, _TRANSIENT_LOCAL)
NEIGHBOUR_QOS = _keep_last(50, _RELIABLE, _TRANSIENT_LOCAL)
EVENTS_QOS = ACK_QOS
RECORD_LATCHED_QOS = _keep_last(50, _RELIABLE, _TRANSIENT_LOCAL)
#: The deepest keep-last history Fast DDS 2.14 keeps: its default ``max_samples_per_instance`` (400), which
#: rmw_fastrtps does not raise; a deeper ROS depth is cut to it with a ``HISTORY DEPTH ... is inconsistent``
#: warning in every node log (seen with the 100000 and 10000 these two profiles asked for before).
FASTDDS_MAX_DEPTH = 400
#: ``/swarm/map_delta``: the master's map deltas, reliable, transient local, as deep as Fast DDS keeps
#: (map_replica.py; every agent takes them live from the start, a late joiner gets the newest 400)
MAP_DELTA_QOS = _keep_last(FASTDDS_MAX_DEPTH, _RELIABLE, _TRANSIENT_LOCAL)
#: ``/swarm/events`` and ``/swarm/fault_applied``: the events kept for a late reader (the launcher, the bag), the
#: newest 400
EVENT_LOG_QOS = _keep_last(FASTDDS_MAX_DEPTH, _RELIABLE, _TRANSIENT_LOCAL)
RECORD_RELIABLE_QOS = _keep_last(100, _RELIABLE, _VOLATILE)
RECORD_SENSOR_QOS = _keep_last(50, _BEST_EFFORT, _VOLATILE)
REALTIME_STREAM_SUB_QOS = _keep_last(10, _BEST_EFFORT, _VOLATILE)


def state_sub_qos(lockstep: bool) -> QoSProfile:
    """A reader's QoS for poses, odometry and status: ``STATE_QOS`` in lockstep, else ``REALTIME_STREAM_SUB_QOS``."""
    return STATE_QOS if lockstep else REALTIME_STREAM_SUB_QOS


def command_record_qos(lockstep: bool) -> QoSProfile:
    """The base of world_sim's cmd_vel reader (:func:`command_watch_qos`): ``RECORD_RELIABLE_QOS`` in lockstep,
    else ``RECORD_SENSOR_QOS`` (the same as its cmd_trajectory reader, which exists only in real time)."""
    return RECORD_RELIABLE_QOS if lockstep else RECORD_SENSOR_QOS


def command_watch_lease_s(n_agents: int) -> float:
    """Wall s: the liveliness lease world_sim's cmd_vel readers request in a run of ``n_agents``:
    :data:`COMMAND_LIVELINESS_LEASE_S` up to N = 100, N / 100 s beyond (10 s at N = 1000).

    Fast DDS times a writer's liveliness by the *reader's* requested lease (``StatefulReader::matched_writer_add``
    registers the writer with the reader's lease), so the agents keep offering 1 s (compatible with any longer
    request: offered <= requested) while a large run tolerates longer stalls of Fast DDS's threads. Seen at
    N = 1000 on the 2-core machine (2026-12-21, load 6-30): at step 0, 7 of 1000 live agents' writers went
    unasserted for 5.6-6.0 s and one for 19.8 s in step 1, and were taken as killed; the Phase 1 re-plan round
    them then failed the mission. A death is still seen within the lease plus the grace."""
    return max(COMMAND_LIVELINESS_LEASE_S, float(n_agents) / 100.0)


def command_watch_qos(lockstep: bool, lease_s: float = COMMAND_LIVELINESS_LEASE_S) -> QoSProfile:
    """world_sim's one reader of an agent's cmd_vel: :func:`command_record_qos`, requesting automatic liveliness
    with a lease of ``lease_s`` (:func:`command_watch_lease_s`; at least the :data:`COMMAND_LIVELINESS_LEASE_S`
    that ``AGENT_COMMAND_QOS`` offers), so the reader is told within that lease that the agent's process is gone
    or stopped; a writer offering a longer lease or none does not match it."""
    base = command_record_qos(lockstep)
    return QoSProfile(history=base.history, depth=base.depth, reliability=base.reliability,
                      durability=base.durability, liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=Duration(seconds=lease_s))
