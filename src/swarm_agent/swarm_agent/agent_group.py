"""``agent_group``: several agent nodes in one process, for large swarms (``lib/swarm_agent/agent_group``).

Each member is a full :class:`~swarm_agent.agent_node.AgentNode` (node ``agent`` in namespace
``robot_<i>``) with the same topics and behaviour as a single-agent process; they share one
process, one DDS participant and one single-threaded executor, which saves memory and discovery
traffic.

The per-step topics every member reads alike, ``/swarm/poses`` and ``/swarm/status``, are
subscribed once per process by the group's own node (named by :func:`swarm_ros.topics.group_node_name`, e.g.
``agent_group_0to9``, so world_sim knows whose reader it is before it starts the clock): one DDS delivery
and one decode per step instead of one per member, handed to every member in id order
(:meth:`AgentNode.feed_poses`, :meth:`AgentNode.feed_status`). No node of the process reads ``/clock``:
each member's sim time follows the stamps of the poses it is fed, as a single agent's does
(:class:`swarm_ros.pose_clock.PoseClock`). The plans (goals, region, designation) stay
per member: each passes its own admission (signature, sender, term) and they are rare. Strategy
``decentralized``: each member has its own :class:`~swarm_agent.decentral_role.DecentralRole` (its own
flood, consensus and decision topics; its rounds with the other members go through DDS as with any
other agent).

Lockstep with batches (``agent_batch`` = K, which the launcher sets for lockstep groups; :mod:`swarm_ros.batch`):
the members write their step's scan and cmd_vel into the group's :class:`~swarm_ros.batch.StepBatcher` (one
AgentBatch per kind and step on ``/agent_group_<a>to<b>/{scan,cmd_vel}``; their own topics are not created), and
the group steps its ready members together (:meth:`AgentGroupNode._step_members`): each brings its brain up to its
plans, one scan simulation and one Eq. 1 (:func:`swarm_core.roles.group_commands`) give every member the numbers
it would have computed alone, then each finishes its step (publishing, the master's step, a claim) in id order.

The members answer no services (``start_parameter_services=False`` and ``start_type_description_service``
false: neither the six parameter services nor ``~/get_type_description``): those were 14 of a member's 26
DDS endpoints (a request reader and a reply writer each), and at N = 1000 every endpoint is announced to every
participant of the run. The group node keeps its services (``ros2 param list /agent_group_0to9``: its
own ``agent_ids``, ``first_id``, ``count``, ``sensing_source``, ``use_sim_time``, and the mission parameters it reads to
check ``agent_batch``); a member's parameters are
the process's command line and params file, which every member reads alike (plus its own ``agent_id``),
and ``ros2 param`` cannot reach a member.

Choose the members with ``agent_ids`` (integer list) or ``first_id`` + ``count``; every
other parameter (scenario, n_agents, seed, overrides, sensing_source, lockstep, use_sim_time ...)
applies to all members. ``sensing_source`` "topic" needs one input topic per robot, so groups
support simulated sensing only.
"""

from __future__ import annotations

import sys
from typing import Any, Callable

import rclpy
from geometry_msgs.msg import PoseArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from swarm_core.errors import ConfigError
from swarm_core.roles import group_commands
from swarm_msgs.msg import AgentBatch, MissionStatus

from swarm_agent.agent_node import AgentNode, decode_pose_sample
from swarm_ros import startup_gate, topics
from swarm_ros.convert import stamp_to_ns
from swarm_ros.batch import StepBatcher, batch_groups, declare_batch
from swarm_ros.node_common import declare_mission, default_sim_time, run_node_main
from swarm_ros.pose_clock import PoseClock
from swarm_ros.qos import BATCH_CMD_QOS, BATCH_SCAN_QOS, state_sub_qos


#: Keeps rclpy from starting a node's ``~/get_type_description`` service (rclpy.type_description_service)
NO_TYPE_SERVICE = Parameter("start_type_description_service", Parameter.Type.BOOL, False)


class AgentGroupNode(Node):
    """Holds the group's own parameters and builds its member agent nodes.

    Parameters: ``agent_ids`` (int list, wins when non-empty), ``first_id`` (int, default 0),
    ``count`` (int, default 0 = none). The members are in :attr:`members`.
    """

    def __init__(self, **kwargs) -> None:
        ids = _member_ids(kwargs.get("parameter_overrides"), kwargs.get("context"))
        try:
            name = topics.group_node_name(ids)
        except ValueError as exc:
            raise ConfigError("agent_ids", str(exc), "give a group runs of consecutive ids (first_id:=0 count:=10)") from None
        super().__init__(name, **kwargs)
        # the process's participant and its ports exist now (the probe node made them): the members only add
        # endpoints, so the next process may build its participant meanwhile (swarm_ros.startup_gate; held
        # through 100 members, it kept the other groups of an N = 1000 run waiting the gate's 30 s each)
        startup_gate.release()
        default_sim_time(self)  # as every member
        self.sim_clock = PoseClock(self)  # as every member: sim time from the pose stamps, no /clock reader
        for pname, kind in (("agent_ids", Parameter.Type.INTEGER_ARRAY), ("first_id", 0), ("count", 0)):
            self.declare_parameter(pname, kind)  # read already (_member_ids); declared so `ros2 param` shows them
        sensing = self.declare_parameter("sensing_source", "simulated").value
        if sensing != "simulated":
            raise ConfigError("sensing_source", f"'{sensing}' is not supported in a group",
                              "run robots with a real lidar as single agent_node processes")
        self.agent_ids: list[int] = [int(i) for i in ids]
        self.batcher = self._make_batcher()
        self.members: list[AgentNode] = []
        for i in self.agent_ids:
            self.members.append(AgentNode(i, shared_inputs=True, batcher=self.batcher, context=self.context,
                                          start_parameter_services=False,
                                          parameter_overrides=[Parameter("agent_id", Parameter.Type.INTEGER, i),
                                                               Parameter("agent_batch", Parameter.Type.INTEGER,
                                                                         self.batch_k), NO_TYPE_SERVICE]))
        self.n_agents = self.members[0].n_agents
        self.lockstep = self.members[0].lockstep
        #: steps taken for several members at once (one scan simulation and one Eq. 1 for all, _step_together)
        self.joint_steps = 0
        self._stepping = False
        if self.batcher is not None:  # the plain lockstep step (batches exclude timed plans and decentralized)
            for m in self.members:
                m.step_hook = self._step_members
        #: samples taken by the shared subscriptions (each handed to every member)
        self.samples = {topics.POSES: 0, topics.STATUS: 0}
        self._poses_sub = self.create_subscription(PoseArray, topics.POSES, self._on_poses,
                                                   state_sub_qos(self.lockstep), raw=True)
        self.create_subscription(MissionStatus, topics.STATUS, self._on_status, state_sub_qos(self.lockstep))
        self.get_logger().info(f"group of {len(self.members)} agents: {self.agent_ids}; one {topics.POSES} and one "
                               f"{topics.STATUS} reader for all")

    def _make_batcher(self) -> StepBatcher | None:
        """The group's :class:`~swarm_ros.batch.StepBatcher` when ``agent_batch`` K > 0 (lockstep; the members write
        their step's scan and cmd_vel into it), None otherwise. The group must be one of the runs of K ids every
        node derives from K (:func:`swarm_ros.batch.batch_groups`), or nobody would read its batches."""
        scenario = declare_mission(self)
        k = self.batch_k = declare_batch(self, bool(self.declare_parameter("lockstep", True).value), scenario.params)
        if k == 0:
            return None
        if self.agent_ids not in batch_groups(scenario.n_agents, k):
            raise ConfigError("agent_batch", f"the group {self.agent_ids} is not one of the batched groups of K = {k} "
                              f"consecutive ids of N = {scenario.n_agents} (0..{k - 1}, {k}..{2 * k - 1}, ...)",
                              f"start groups first_id:=<multiple of {k}> count:={k}, or pass agent_batch:=0")
        return StepBatcher(self, self.agent_ids, {"cmd_vel": BATCH_CMD_QOS, "scan": BATCH_SCAN_QOS}, AgentBatch)

    def _put_poses(self, data: bytes) -> bool:
        sample = decode_pose_sample(self, data, self.n_agents)
        if sample is None:
            return False
        stamp_ns, pos = sample
        self.sim_clock.advance(stamp_ns)
        pos.setflags(write=False)  # one array for every member: a write would be a bug, so it raises
        self.samples[topics.POSES] += 1
        for m in self.members:
            m.feed_poses(stamp_ns, pos)
        return True

    def _on_poses(self, data: bytes) -> None:
        self._feed(lambda: self._take_poses(data))

    def _take_poses(self, data: bytes) -> None:
        if not self._put_poses(data):
            return
        if not self.lockstep:
            # real time: a stalled process has newer samples queued; every member takes them all and acts on
            # the newest (AgentNode.poses_arrived), as a single agent drains its own subscription
            sub = self._poses_sub
            with sub.handle:
                while (info := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    self._put_poses(info[0])
        for m in self.members:
            m.poses_arrived()

    def _on_status(self, msg: MissionStatus) -> None:
        self.samples[topics.STATUS] += 1
        self._feed(lambda: self._give_status(msg))

    def _give_status(self, msg: MissionStatus) -> None:
        for m in self.members:
            m.feed_status(msg)

    def _feed(self, feed: Callable[[], None]) -> None:
        """Hand a shared sample to every member; with joint steps the members' step hooks wait meanwhile (one
        look at who is ready afterwards, not one per member)."""
        if self.batcher is None:
            feed()
            return
        self._stepping = True
        try:
            feed()
        finally:
            self._stepping = False
        self._step_members()

    def _step_members(self) -> None:
        """Lockstep with batches: take every member's ready step, members of one stamp together (a member's
        callback calls this instead of stepping alone, :attr:`AgentNode.step_hook`). Re-entered from inside a step
        (a member's master or claim), it returns: the loop here looks again until no member is ready."""
        if self._stepping:
            return
        self._stepping = True
        try:
            while ready := [(m, r) for m in self.members if (r := m.step_ready()) is not None]:
                by_stamp: dict[int, list[tuple[AgentNode, int, MissionStatus]]] = {}
                for m, (step, status) in ready:
                    by_stamp.setdefault(stamp_to_ns(status.header.stamp), []).append((m, step, status))
                for stamp_ns, items in sorted(by_stamp.items()):
                    self._step_together(stamp_ns, items)
        finally:
            self._stepping = False

    def _step_together(self, stamp_ns: int, items: list[tuple[AgentNode, int, MissionStatus]]) -> None:
        """Step ``items`` (member, step, status) of the pose sample stamped ``stamp_ns`` (ns): each member brings
        its brain up to its plans, then one scan simulation (noise-free sensing: the members' sensors are the same
        map) and one Eq. 1 (:func:`swarm_core.roles.group_commands`) serve them all, with the numbers each would
        have computed alone; then each finishes its step in id order."""
        for m, step, status in items:
            m.begin_step(step, status)
        members = [m for m, _, _ in items]
        positions = members[0].poses_at(stamp_ns)
        ids = [m.agent_id for m in members]
        params = members[0].params
        sensor = members[0].sensor
        ranges = None
        if sensor is not None and params.sensor_noise_std == 0.0:
            ranges = sensor.scan(positions[ids], params.beta)
        v = group_commands([m.brain for m in members], positions)
        for j, (m, step, status) in enumerate(items):
            m.finish_step(step, status, stamp_ns, positions, None if ranges is None else ranges[j], v[j])
        self.joint_steps += len(items) > 1

    @property
    def exit_code(self) -> int:
        return max([m.exit_code for m in self.members], default=0)


def _member_ids(overrides: list[Parameter] | None, context: Any = None) -> list[int]:
    """The members from ``agent_ids`` (wins when non-empty) or ``first_id`` + ``count``, read before the node
    exists (its name says who they are): from ``parameter_overrides`` and the command line's ``-p``."""
    probe = rclpy.create_node("_agent_group_probe", context=context, start_parameter_services=False,
                              enable_rosout=False, parameter_overrides=[*(overrides or []), NO_TYPE_SERVICE])  # hidden name
    try:
        ids = list(probe.declare_parameter("agent_ids", Parameter.Type.INTEGER_ARRAY).value or [])
        first = probe.declare_parameter("first_id", 0).value
        count = probe.declare_parameter("count", 0).value
    finally:
        probe.destroy_node()
    if not ids:
        if first < 0 or count < 1:
            raise ConfigError("agent_ids", f"no members: agent_ids is empty and first_id = {first}, count = {count}",
                              "pass agent_ids:=[0,1,2] or first_id:=0 count:=10")
        ids = list(range(first, first + count))
    if len(set(ids)) != len(ids):
        raise ConfigError("agent_ids", f"ids repeat: {ids}", "list each agent id once")
    return [int(i) for i in ids]


def _build() -> list[Node]:
    group = AgentGroupNode()
    return [group, *group.members]


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_agent/agent_group``."""
    sys.exit(run_node_main("agent_group", _build, args))


if __name__ == "__main__":
    main()
