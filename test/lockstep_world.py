"""The world side of the lockstep protocol for in-process node tests, built on swarm_core.protocol.

* :class:`FakeWorld`: what world_sim publishes for a step (obstacle map, ``/swarm/poses``,
  ``/swarm/status`` with the plans in force and the phase they imply) and what it listens to
  (``cmd_vel``, scans, step acks and every latched plan), without integrating anything: the test
  says which positions and plans each step has. Used against one agent (test_ros_agent.py).
* :class:`LockstepWorld`: a :class:`FakeWorld` around :class:`swarm_core.roles.WorldModel` that
  steps like world_sim: it waits for every ``cmd_vel`` of the step, the ack of the planner in charge
  and every plan that ack names, then integrates. Every decision (phase, planner in charge, arrival,
  distance to T) is a :mod:`swarm_core.protocol` call, so it cannot drift from the sim or the
  headless runner. Used against the central node and N agents (test_ros_central.py).
* :class:`FakePeers`: the fake central node and fake agents' publishers (plans and other agents'
  scans) for a test that drives one real node.

No recording, no markers, no /clock (lockstep nodes stamp from the status).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseArray, TwistStamped
from sensor_msgs.msg import LaserScan, PointCloud2
from swarm_core.protocol import Schedule, distance_to_target, phase_in_force, planner_in_charge
from swarm_core.roles import WorldModel
from swarm_core.sensing import RangeSensor
from swarm_core.vocabulary import REGION_MODES, MissionPhase
from swarm_msgs.msg import (GoalAssignment, MasterDesignation, MissionStatus, ObjectLoad, ObstacleMap, StepAck,
                            VirtualRegion)
from swarm_ros import convert, topics
from swarm_ros.qos import ACK_QOS, COMMAND_QOS, LATCHED_QOS, LATCHED_SUB_QOS, SENSOR_QOS, STATE_QOS

from ros_harness import Harness


class FakeWorld:
    """world_sim's topics on the harness's fake node; records what the nodes under test send.

    ``agents``: ids whose ``cmd_vel`` is recorded (default all N); ``scans_of``: ids whose scans are
    recorded. Recorded: ``cmds[stamp ns][agent] -> [TwistStamped, ...]`` (duplicates kept),
    ``scans[agent] -> [LaserScan, ...]``, ``acks[step] -> [StepAck, ...]``, the newest plan per
    seq/term in ``goals``, ``regions``, ``loads``, ``masters`` and every region in ``region_log``.
    """

    def __init__(self, h: Harness, scenario, agents=None, scans_of=()) -> None:
        self.h, self.s, self.p = h, scenario, scenario.params
        self.n = scenario.n_agents
        self.schedule = Schedule.of(self.p)
        node = h.fake
        self.obstacles = node.create_publisher(ObstacleMap, topics.OBSTACLES, LATCHED_QOS)
        self.poses = node.create_publisher(PoseArray, topics.POSES, STATE_QOS)
        self.status = node.create_publisher(MissionStatus, topics.STATUS, STATE_QOS)
        self.cmds: dict[int, dict[int, list[TwistStamped]]] = {}
        self.scans: dict[int, list[LaserScan]] = {i: [] for i in scans_of}
        self.acks: dict[int, list[StepAck]] = {}
        self.goals: dict[int, GoalAssignment] = {}
        self.regions: dict[int, VirtualRegion] = {}
        self.region_log: list[VirtualRegion] = []
        self.loads: dict[int, ObjectLoad] = {}
        self.masters: dict[int, MasterDesignation] = {}
        for i in (range(self.n) if agents is None else agents):
            node.create_subscription(TwistStamped, topics.cmd_vel_topic(i), lambda m, i=i: self._on_cmd(i, m),
                                     COMMAND_QOS)
        for i in scans_of:
            node.create_subscription(LaserScan, topics.scan_topic(i), self.scans[i].append, SENSOR_QOS)
        node.create_subscription(StepAck, topics.STEP_ACK, lambda m: self.acks.setdefault(m.step, []).append(m),
                                 ACK_QOS)
        latched = LATCHED_SUB_QOS  # the agents' side: a deep queue, two plans back to back both arrive
        node.create_subscription(GoalAssignment, topics.GOALS, lambda m: self.goals.__setitem__(m.seq, m), latched)
        node.create_subscription(VirtualRegion, topics.REGION, self._on_region, latched)
        node.create_subscription(ObjectLoad, topics.LOAD, lambda m: self.loads.__setitem__(m.seq, m), latched)
        node.create_subscription(MasterDesignation, topics.MASTER, lambda m: self.masters.__setitem__(m.term, m),
                                 latched)

    # --- recording ------------------------------------------------------------------------------
    def _on_cmd(self, i: int, msg: TwistStamped) -> None:
        self.cmds.setdefault(convert.stamp_to_ns(msg.header.stamp), {}).setdefault(i, []).append(msg)

    def _on_region(self, msg: VirtualRegion) -> None:
        self.regions[msg.seq] = msg
        self.region_log.append(msg)

    def stamp_ns(self, k: int) -> int:
        """t_k = k dt in integer ns."""
        return int(round(k * self.p.dt * 1e9))

    def cmds_at(self, k: int, agent: int) -> list[TwistStamped]:
        """Every ``cmd_vel`` of ``agent`` stamped t_k (one, once the agent has acted in step k)."""
        return self.cmds.get(self.stamp_ns(k), {}).get(agent, [])

    def velocities(self, k: int) -> np.ndarray | None:
        """``(N, 2)`` step-k commands (m/s, the last of each agent), or None while one is missing."""
        got = self.cmds.get(self.stamp_ns(k), {})
        if len(got) < self.n:
            return None
        return np.array([[got[i][-1].twist.linear.x, got[i][-1].twist.linear.y] for i in range(self.n)])

    def acks_at(self, k: int, node: str | None = None) -> list[StepAck]:
        """The step-k acks (of planner ``node`` only, when given)."""
        return [a for a in self.acks.get(k, []) if node is None or a.node == node]

    def holds_plans_of(self, ack: StepAck) -> bool:
        """True when every plan ``ack`` names has arrived (the barrier's last condition)."""
        return ((ack.goals_seq == 0 or ack.goals_seq in self.goals)
                and (ack.region_seq == 0 or ack.region_seq in self.regions)
                and (ack.load_seq == 0 or ack.load_seq in self.loads)
                and (ack.master_term == 0 or ack.master_term in self.masters))

    # --- publishing -----------------------------------------------------------------------------
    def wait_matched(self, timeout: float, subscribers: int | None = None) -> None:
        """Wait until ``subscribers`` nodes (default N agents + central) take poses and status; then
        publish the obstacle map (latched)."""
        want = self.n + 1 if subscribers is None else subscribers
        self.h.spin_until(lambda: self.status.get_subscription_count() >= want
                          and self.poses.get_subscription_count() >= want, timeout, "every node matched")
        self.publish_map()

    def publish_map(self) -> None:
        self.obstacles.publish(ObstacleMap(header=convert.header(convert.ns_to_stamp(0)), scenario=self.s.name,
                                           bounds=convert.array_to_polygon(self.s.bounds),
                                           obstacles=[convert.array_to_polygon(o) for o in self.s.obstacles]))

    def publish_step(self, k: int, positions: np.ndarray, phase: MissionPhase | None = None,
                     distance: float = 50.0, goals_seq: int = 0, region_seq: int = 0, load_seq: int = 0,
                     master_term: int = 0, master_id: int = -1, silent_agents: list[int] | None = None) -> None:
        """Step k's ``/swarm/poses`` then ``/swarm/status`` (stamp t_k) naming the plans in force.

        ``phase`` default: the one those plans put the mission in (``protocol.phase_in_force``);
        ``silent_agents``: the ids the status names silent at step k (default none).
        """
        if phase is None:
            phase = phase_in_force(MissionPhase.PLANNING, goals_seq, load_seq, master_term)
        stamp = convert.ns_to_stamp(self.stamp_ns(k))
        self.poses.publish(convert.array_to_pose_array(positions, stamp))
        self.status.publish(MissionStatus(header=convert.header(stamp), step=k, phase=int(phase),
                                          phase_name=phase.label, distance_to_target=float(distance),
                                          goals_seq=goals_seq, region_seq=region_seq, load_seq=load_seq,
                                          master_term=master_term, master_id=master_id,
                                          silent_agents=list(silent_agents or [])))


class LockstepWorld(FakeWorld):
    """A :class:`FakeWorld` that integrates a :class:`WorldModel` under the world sim's lockstep barrier.

    ``positions`` / ``phase_log``: the positions (N, 2) and phase of every step published.
    """

    def __init__(self, h: Harness, scenario) -> None:
        super().__init__(h, scenario)
        self.world = WorldModel(scenario, scenario.seed)
        self.in_force = dict(goals_seq=0, region_seq=0, load_seq=0, master_term=0)
        self.phase = MissionPhase.PLANNING
        self.positions: list[np.ndarray] = []
        self.phase_log: list[int] = []

    def _master_id(self) -> int:
        term = self.in_force["master_term"]
        return int(self.masters[term].master_id) if term in self.masters else -1

    def _plan_center(self) -> np.ndarray | None:
        goals = self.goals.get(self.in_force["goals_seq"])
        return None if goals is None else np.array([goals.center.x, goals.center.y])

    def run(self, max_steps: int, timeout_per_step: float = 20.0) -> int:
        """Step until ARRIVED/FAILED or ``max_steps``; returns the number of steps integrated."""
        w, f = self.world, self.in_force
        arrived = False
        for k in range(max_steps):
            # plans acknowledged at step k-1 are in force at k; the phase follows (world_sim's rule)
            phase = phase_in_force(self.phase, f["goals_seq"], f["load_seq"], f["master_term"], arrived)
            if phase == MissionPhase.TRANSPORTING and self.phase != MissionPhase.TRANSPORTING:
                c = self.loads[f["load_seq"]].center
                w.load_object(np.array([c.x, c.y]))
            self.phase = w.phase = phase
            if phase.ended:
                return k
            self.positions.append(w.positions.copy())
            self.phase_log.append(int(phase))
            st = w.object_status()
            dist = distance_to_target(self.s.target, st.center if st.loaded else None, self._plan_center(),
                                      w.positions)
            self.publish_step(k, w.positions, phase, dist, master_id=self._master_id(), **f)
            charge = planner_in_charge(f["master_term"], self._master_id()).name
            if phase == MissionPhase.TRANSPORTING:
                region = self.regions.get(f["region_seq"])
                arrived = self.schedule.arrived(REGION_MODES[region.mode] if region is not None else None, dist)

            def done() -> bool:
                acks = self.acks_at(k, charge)
                return self.velocities(k) is not None and bool(acks) and self.holds_plans_of(acks[-1])

            self.h.spin_until(done, timeout_per_step, f"step {k} to complete")
            ack = self.acks_at(k, charge)[-1]
            if any(q in self.regions and self.schedule.region_blocked(REGION_MODES[self.regions[q].mode])
                   for q in range(f["region_seq"] + 1, ack.region_seq + 1)):
                self.phase = MissionPhase.FAILED
                return k
            for key in f:
                f[key] = max(f[key], getattr(ack, key))
            v = self.velocities(k)
            del self.cmds[self.stamp_ns(k)]
            w.step(v)
            if w.object_status().broken or w.collisions:
                self.phase = MissionPhase.FAILED
                return k + 1
        return max_steps


class FakePeers:
    """Publishers of the nodes around one node under test: the central node's plans and fake agents' scans.

    The plans and designations come from a node named ``central`` (namespace ``/``), as the
    acceptance rules require (swarm_core.admission); :meth:`master_region` gives a fake master's
    region publisher (a node in ``/robot_<j>``). ``scan_pubs[j]`` for every agent id in ``scanners``;
    ``sensor``: the scenario's noiseless range sensor, to make those scans.
    """

    def __init__(self, h: Harness, scenario, scanners=()) -> None:
        from rclpy.node import Node

        self.h = h
        central = h.add(Node("central", context=h.ctx))
        node = h.fake
        p = scenario.params
        self.goals = central.create_publisher(GoalAssignment, topics.GOALS, LATCHED_QOS)
        self.region = central.create_publisher(VirtualRegion, topics.REGION, LATCHED_QOS)
        self.master = central.create_publisher(MasterDesignation, topics.MASTER, LATCHED_QOS)
        self.points = central.create_publisher(PointCloud2, topics.MAP_POINTS, LATCHED_QOS)
        self.scan_pubs = {j: node.create_publisher(LaserScan, topics.scan_topic(j), SENSOR_QOS) for j in scanners}
        self.sensor = RangeSensor(scenario.obstacles, scenario.bounds, p.sensor_range, p.m)

    def master_region(self, agent_id: int):
        """A ``/swarm/region`` publisher of a fake master: a node in namespace ``/robot_<agent_id>``."""
        from rclpy.node import Node

        node = self.h.add(Node("agent", namespace=f"/robot_{agent_id}", context=self.h.ctx))
        return node.create_publisher(VirtualRegion, topics.REGION, LATCHED_QOS)
