"""``agent_group``: several agent nodes in one process, for large swarms (``lib/swarm_agent/agent_group``).

Each member is a full :class:`~swarm_agent.agent_node.AgentNode` (node ``agent`` in namespace
``robot_<i>``) with the same topics and behaviour as a single-agent process; they share one
process, one DDS participant and one single-threaded executor, which saves memory and discovery
traffic. Choose the members with ``agent_ids`` (integer list) or ``first_id`` + ``count``; every
other parameter (scenario, n_agents, seed, overrides, sensing_source, lockstep, use_sim_time ...)
applies to all members. ``sensing_source`` "topic" needs one input topic per robot, so groups
support simulated sensing only.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from swarm_core.errors import ConfigError

from swarm_agent.agent_node import AgentNode
from swarm_ros.node_common import run_node_main


class AgentGroupNode(Node):
    """Holds the group's own parameters and builds its member agent nodes.

    Parameters: ``agent_ids`` (int list, wins when non-empty), ``first_id`` (int, default 0),
    ``count`` (int, default 0 = none). The members are in :attr:`members`.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("agent_group", **kwargs)
        ids = list(self.declare_parameter("agent_ids", Parameter.Type.INTEGER_ARRAY).value or [])
        first = self.declare_parameter("first_id", 0).value
        count = self.declare_parameter("count", 0).value
        if not ids:
            if first < 0 or count < 1:
                raise ConfigError("agent_ids", f"no members: agent_ids is empty and first_id = {first}, count = {count}",
                                  "pass agent_ids:=[0,1,2] or first_id:=0 count:=10")
            ids = list(range(first, first + count))
        if len(set(ids)) != len(ids):
            raise ConfigError("agent_ids", f"ids repeat: {ids}", "list each agent id once")
        sensing = self.declare_parameter("sensing_source", "simulated").value
        if sensing != "simulated":
            raise ConfigError("sensing_source", f"'{sensing}' is not supported in a group",
                              "run robots with a real lidar as single agent_node processes")
        self.agent_ids: list[int] = [int(i) for i in ids]
        self.members: list[AgentNode] = []
        for i in self.agent_ids:
            self.members.append(AgentNode(i, context=self.context,
                                          parameter_overrides=[Parameter("agent_id", Parameter.Type.INTEGER, i)]))
        self.get_logger().info(f"group of {len(self.members)} agents: {self.agent_ids}")

    @property
    def exit_code(self) -> int:
        return max([m.exit_code for m in self.members], default=0)


def _build() -> list[Node]:
    group = AgentGroupNode()
    return [group, *group.members]


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_agent/agent_group``."""
    sys.exit(run_node_main("agent_group", _build, args))


if __name__ == "__main__":
    main()
