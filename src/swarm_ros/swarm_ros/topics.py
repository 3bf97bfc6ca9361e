"""The swarm's ROS names: every topic and frame, as constants and functions of the agent id.

Agent ids are 0-based; agent ``i`` lives in namespace ``robot_<i>``
(:func:`swarm_core.vocabulary.agent_name`). All positions are metres in frame ``world``. The table of
types, publishers and QoS is docs/ARCHITECTURE.md "ROS names"; the QoS profiles are
:mod:`swarm_ros.qos`.
"""

from __future__ import annotations

from swarm_core.vocabulary import agent_name

#: The world frame of every position, velocity, plan and map.
WORLD_FRAME = "world"

CLOCK = "/clock"  # rosgraph_msgs/Clock, world_sim
OBSTACLES = "/world/obstacles"  # swarm_msgs/ObstacleMap, world_sim, latched
POSES = "/swarm/poses"  # geometry_msgs/PoseArray (index = agent id), world_sim
STATUS = "/swarm/status"  # swarm_msgs/MissionStatus, world_sim
OBJECT = "/swarm/object"  # swarm_msgs/ObjectState, world_sim
MARKERS = "/swarm/markers"  # visualization_msgs/MarkerArray, world_sim
GOALS = "/swarm/goals"  # swarm_msgs/GoalAssignment, central, latched
REGION = "/swarm/region"  # swarm_msgs/VirtualRegion, central then the master, latched
MASTER = "/swarm/master"  # swarm_msgs/MasterDesignation, central, latched
LOAD = "/swarm/load"  # swarm_msgs/ObjectLoad, central, latched
MAP_POINTS = "/swarm/map_points"  # sensor_msgs/PointCloud2, central, latched
STEP_ACK = "/swarm/step_ack"  # swarm_msgs/StepAck, central then the master
REJECTIONS = "/swarm/rejections"  # swarm_msgs/Rejection, world_sim: command messages it rejected
EVENTS = "/swarm/events"  # std_msgs/String (one JSON event), world_sim: faults and the reactions (issue 11)
FAULT_APPLIED = "/swarm/fault_applied"  # std_msgs/String {"applied": "<spec>@<step>"}, the launcher: signal landed
MAP_DELTA = "/swarm/map_delta"  # sensor_msgs/PointCloud2, the master: the obstacle points each plan merged


def robot_ns(agent_id: int) -> str:
    """Namespace of agent ``agent_id`` (0-based), without the leading slash: ``robot_<i>``."""
    return agent_name(agent_id)


#: Node-name prefix of an ``agent_group`` process's own node (:func:`group_node_name`).
GROUP_NODE_PREFIX = "agent_group"
#: rmw's longest node name (RMW_NODE_NAME_MAX_NAME_LENGTH).
NODE_NAME_MAX = 255


def group_node_name(agent_ids: list[int]) -> str:
    """Name of the own node of an ``agent_group`` process holding ``agent_ids``: ``agent_group_<a>to<b>[_<c>to<d>...]``,
    one ``<first>to<last>`` per run of consecutive ids (sorted). The group node alone subscribes to the shared
    per-step topics (``/swarm/poses``, ``/swarm/status``) for its members, so the sim reads from this name whose
    readers those are (:func:`group_members`). ValueError when the name would pass rmw's 255 characters (ids
    scattered over many runs)."""
    ids = sorted(int(i) for i in agent_ids)
    if not ids or ids[0] < 0:
        raise ValueError(f"agent ids must be >= 0 and not empty, got {agent_ids}")
    runs: list[list[int]] = []
    for i in ids:
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    name = GROUP_NODE_PREFIX + "".join(f"_{a}to{b}" for a, b in runs)
    if len(name) > NODE_NAME_MAX:
        raise ValueError(f"{len(runs)} runs of consecutive ids make a {len(name)}-character node name (rmw allows "
                         f"{NODE_NAME_MAX})")
    return name


def group_members(node_name: str) -> list[int]:
    """The agent ids of an ``agent_group`` node named by :func:`group_node_name` (sorted); [] for any other name."""
    if not node_name.startswith(GROUP_NODE_PREFIX + "_"):
        return []
    out: list[int] = []
    for run in node_name[len(GROUP_NODE_PREFIX) + 1:].split("_"):
        a, sep, b = run.partition("to")
        if not (sep and a.isdigit() and b.isdigit()) or int(b) < int(a):
            return []
        out.extend(range(int(a), int(b) + 1))
    return out


def scan_topic(agent_id: int) -> str:
    """``/robot_<i>/scan``: sensor_msgs/LaserScan of agent ``i`` (simulated, or its real lidar republished)."""
    return f"/{robot_ns(agent_id)}/scan"


def cmd_vel_topic(agent_id: int) -> str:
    """``/robot_<i>/cmd_vel``: geometry_msgs/TwistStamped (frame ``world``) of agent ``i``."""
    return f"/{robot_ns(agent_id)}/cmd_vel"


def cmd_trajectory_topic(agent_id: int) -> str:
    """``/robot_<i>/cmd_trajectory``: swarm_msgs/CommandTrajectory (frame ``world``) of agent ``i``, real time only:
    its cmd_vel as sample 0 and the predicted samples after it (swarm_core.command_trajectory)."""
    return f"/{robot_ns(agent_id)}/cmd_trajectory"


def goal_topic(agent_id: int) -> str:
    """``/robot_<i>/goal``: swarm_msgs/AgentGoal, the central node's goal for agent ``i`` every control period
    (strategy ``centralized`` only; the agent executes it)."""
    return f"/{robot_ns(agent_id)}/goal"


def flood_topic(agent_id: int) -> str:
    """``/robot_<i>/flood``: swarm_msgs/NeighbourFlood, agent ``i``'s flood rounds to its neighbours (strategy
    ``decentralized``: Phase 1 scans and flags, the Phase 2 scan round)."""
    return f"/{robot_ns(agent_id)}/flood"


def consensus_topic(agent_id: int) -> str:
    """``/robot_<i>/consensus``: swarm_msgs/ConsensusState, agent ``i``'s consensus rounds (strategy ``decentralized``)."""
    return f"/{robot_ns(agent_id)}/consensus"


def decision_topic(agent_id: int) -> str:
    """``/robot_<i>/decision``: swarm_msgs/AgentDecision, what agent ``i`` holds from the next step (strategy
    ``decentralized``; its step ack, world_sim's barrier waits for it)."""
    return f"/{robot_ns(agent_id)}/decision"


def odom_topic(agent_id: int) -> str:
    """``/robot_<i>/odom``: nav_msgs/Odometry of agent ``i`` (``world`` -> ``robot_<i>/base_link``)."""
    return f"/{robot_ns(agent_id)}/odom"


def lidar_topic(agent_id: int) -> str:
    """``/robot_<i>/lidar/scan``: sensor_msgs/LaserScan of robot ``i``'s own lidar (``swarm_robots/robot_lidar``
    or the real one), the agent's ``scan_input_topic`` in a run without world_sim."""
    return f"/{robot_ns(agent_id)}/lidar/scan"


def base_link_frame(agent_id: int) -> str:
    """``robot_<i>/base_link``: agent ``i``'s body frame (axes parallel to ``world``, heading beta)."""
    return f"{robot_ns(agent_id)}/base_link"
