"""Sim time from the pose samples: an agent's ROS clock follows the stamps of the ``/swarm/poses`` it takes.

Every step the sim publishes ``/clock`` t_k and then the poses stamped t_k (protocol order, world_sim
``_publish_state``), so an agent that acts on the poses already holds the step's sim time. A ``/clock``
reader per agent process (rclpy's time source) is one more DDS delivery and Python callback per step for
each process, and one more reader the sim's ``/clock`` write wakes (README, "A lockstep that scales"). With ``use_sim_time`` true, :class:`PoseClock` drops that reader and sets the node's
ROS clock to each newer pose stamp instead (``ROSClock.set_ros_time_override``, the call rclpy's time
source makes per ``/clock`` sample). The clock thus reads t_k from the moment the node holds step k's poses,
where a ``/clock`` reader would read it a little earlier; it never goes back. With ``use_sim_time`` false
(real robots, ``--robots standalone``) nothing changes: the node runs on the system clock.
"""

from __future__ import annotations

from rclpy.clock import ROSClock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.time import Time


class PoseClock:
    """Drives ``node``'s ROS clock from pose stamps when it runs on sim time (``use_sim_time``)."""

    def __init__(self, node: Node) -> None:
        clock = node.get_clock()
        self._clock: ROSClock | None = None
        if node.get_parameter("use_sim_time").value and isinstance(clock, ROSClock):
            # rclpy keeps a node's time source private; detaching it destroys its /clock subscription and
            # leaves the clock on ROS time at its last value (0: not started), which advance() moves on
            node._time_source.detach_node()  # noqa: SLF001
            self._clock = clock
        self._last_ns = -1

    @property
    def active(self) -> bool:
        """True when the node's clock follows the pose stamps (sim time), False on the system clock."""
        return self._clock is not None

    def advance(self, stamp_ns: int) -> None:
        """Take the stamp (ns, sim time) of a pose sample just received; an older one leaves the clock as it is."""
        if self._clock is not None and stamp_ns > self._last_ns:
            self._last_ns = stamp_ns
            self._clock.set_ros_time_override(Time(nanoseconds=stamp_ns, clock_type=ClockType.ROS_TIME))
