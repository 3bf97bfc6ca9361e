"""The launcher's watch on its nodes' Fast DDS shared-memory ports: name a deleted one, or restart its node.

A node whose listening port file (``/dev/shm/fastrtps_port<P>``) is deleted while it runs goes deaf:
peers that open the port afterwards create a new file of that name and write there (see
:mod:`swarm_ros.shm`). Two ways it has been seen, both while the run's participants were still being
created: another participant resetting a live port as a ``Zombie`` (issue 12; the start-up gate,
:mod:`swarm_ros.startup_gate`, closes that race), and a peer finding a live port ``NOT Healthy``
(its listener had not answered Fast DDS's 1 s health check, ``SharedMemGlobal::Port::healthy_check``)
and removing it, seen once in a clean-clone CI run on 2026-12-20 (robot_3 removed robot_4's port
7004; the run then ended in "discovery timeout after 60 s: still missing robot_4"). rmw_fastrtps
(Jazzy) builds the shared-memory transport itself under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
with Fast DDS's default 1000 ms health-check timeout and no way to set it from an XML profile.

So the launcher repairs what it can:

* **Before the mission starts** (no ``/swarm/status`` seen yet: the sim is still waiting for every
  peer, nothing has been decided), a node that can be rebuilt from its parameters alone (an agent,
  an agent group, the central node: :func:`restartable`) is stopped and started again, at most
  ``max_restarts`` times; it builds a new participant with new ports, and the sim's discovery
  wait sees it join. The restart is printed and counted (``summary.json``
  ``dds_shm_restarted_before_start``).
* **Afterwards** (or for the sim, the monitor, the recorder, the robot stand-ins, whose state or
  output a restart would lose) the node is only named, once, on stderr and in ``summary.json``
  (``dds_shm_deleted_in_use``): a restart then would change the mission.
"""

from __future__ import annotations

import re
import sys
import time
from typing import Protocol, Sequence

from swarm_ros import shm

__all__ = ["Restartable", "ShmWatch", "restartable"]

_RESTARTABLE = re.compile(r"central|robot_\d+|agents_\d+-\d+")


def restartable(name: str) -> bool:
    """True for the launcher children a restart before the start rebuilds exactly: agents, agent groups, central."""
    return _RESTARTABLE.fullmatch(name) is not None


class Restartable(Protocol):
    """What the watch needs of a launcher child (``launch_swarm.Child``)."""

    name: str
    pid: int

    def poll(self) -> int | None: ...

    def restart(self, reason: str) -> None: ...


class ShmWatch:
    """Checks the children's maps every ``period`` wall s; repairs before the start, names afterwards."""

    def __init__(self, period: float = 2.0, max_restarts: int = 2) -> None:
        self.period = period
        self.max_restarts = max_restarts
        self.found: dict[str, list[str]] = {}  # named (not repaired): node -> its deleted ports
        self.restarted: dict[str, list[list[str]]] = {}  # repaired: node -> the deleted ports of each restart
        self._next = time.monotonic() + period

    def check(self, children: Sequence[Restartable], force: bool = False, before_start: bool = False) -> None:
        """Look at every live child not named yet; ``before_start``: the mission has not begun (may restart)."""
        now = time.monotonic()
        if not force and now < self._next:
            return
        self._next = now + self.period
        for c in children:
            if c.name in self.found or c.poll() is not None:
                continue
            names = shm.deleted_in_use(c.pid)
            if not names:
                continue
            done = len(self.restarted.get(c.name, []))
            if before_start and restartable(c.name) and done < self.max_restarts:
                self.restarted.setdefault(c.name, []).append(names)
                old = c.pid
                c.restart(f"its Fast DDS shared-memory port(s) {', '.join(names)} were deleted before the mission "
                          "started")
                print(f"launch_swarm: {c.name}: its Fast DDS shared-memory file(s) {', '.join(names)} were deleted "
                      f"from /dev/shm while it was starting (it could not have heard its peers); restarted it "
                      f"before the mission started (PID {old} -> PID {c.pid}, restart {done + 1} of "
                      f"{self.max_restarts})", file=sys.stderr)
                continue
            self.found[c.name] = names
            print(f"launch_swarm: {shm.describe_deleted(c.name, names)}", file=sys.stderr)
