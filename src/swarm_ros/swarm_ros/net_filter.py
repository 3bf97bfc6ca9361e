"""The network model on the receiving side of a ROS node (issue 7): one filter per node, the model's.

Every node applies :mod:`swarm_core.network` to what it *receives* over a link between robots
(``/swarm/poses`` rows, plans, regions, scans; README "Network model"): the receiver decides each
copy's fate with :meth:`swarm_core.network.model.NetworkModel.fate`, the same counter-based hash of
(seed, class, sender, receiver, message key, attempt) the headless runner draws, and holds the
message until its modelled arrival. No copy of the model lives here; this module is the ROS glue
around it (time base, de-duplication, the report file).

Time base:

* **lockstep** (sim time): a message stamped ``t_j = j dt`` (step j) is offered to the model at the
  first step k > j the node handles (:meth:`NetFilter.step`), and released at the first such step
  with ``t_j + delay <= t_k`` (+1e-9 s), in arrival order: exactly when the headless runner's
  :class:`~swarm_core.network.inbox.DelayedInbox` hands it over (it sends at step j after the
  deliveries of step j). The send time is ``j dt`` computed like the headless ``k * dt``, not the
  stamp's ns, so the outage windows and ties fall alike. The node must have received (over DDS)
  every message stamped before step k when it handles step k: the nodes wait for that.
* **real time** (the node's clock, sim or wall): the fate is decided on receipt with the stamp as
  the send time, and :meth:`NetFilter.take` hands over what has arrived by the clock's ``now``.

A copy received twice (a re-sent scan, a latched plan taken again) is offered once: the key is
(class, sender, message key). Robot-local links (sender == receiver) are exempt unless the spec
says ``local_exempt=false``, as headless. Each message is offered with its nominal size
(:mod:`swarm_core.network.sizes`, from its content counts, as the headless runner computes it), which
a ``bandwidth`` cap charges in its per-link queue.

Counts: the model counts every copy it decides (:class:`~swarm_core.network.counters.NetworkCounters`);
:meth:`NetFilter.write_report` writes them to ``<net_report_dir>/<receiver>.json`` when the node
ends, and the launcher adds every node's file into summary.json ``network``
(:func:`merge_reports`).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, Iterable

from swarm_core.network import DelayedInbox, NetworkCounters, NetworkModel, NetworkSpec, parse_net

#: File name of one node's report under the report directory.
REPORT_SUFFIX = ".json"


def spec_from_parameter(text: str, mission_seed: int) -> NetworkSpec | None:
    """The ``network`` parameter (a ``--net`` string, :func:`swarm_core.network.parse_net`) as the run's
    spec, seeded like the headless runner (:meth:`NetworkSpec.seeded`); None for the perfect network.
    A bad string raises :class:`~swarm_core.network.NetworkConfigError` naming the field."""
    spec = parse_net(text or "", where="network")
    return spec.seeded(mission_seed) if spec.enabled else None


def declare_network(node: Any, receiver: str, timed: bool, mission_seed: int, dt: float,
                    lockstep: bool) -> tuple[NetworkSpec | None, NetFilter, str]:
    """Declare a node's ``network`` (a ``--net`` spec, "" = perfect) and ``net_report_dir`` (where it writes
    its counts when it ends, "" = nowhere) parameters; (the seeded spec or None, the receiver's filter,
    the report dir). ``timed``: the node runs timed plans (``plan_timing: timed``), which the model needs:
    a ConfigError otherwise. ``node`` is the rclpy node (its ``declare_parameter``)."""
    from swarm_core.errors import ConfigError  # noqa: PLC0415

    spec = spec_from_parameter(str(node.declare_parameter("network", "").value), int(mission_seed))
    if spec is not None and not timed:
        raise ConfigError("network", "the network model runs the timed-plan protocol",
                          "also pass overrides plan_timing: timed (scripts/launch_swarm.py --net does)")
    report_dir = str(node.declare_parameter("net_report_dir", "").value)
    return spec, NetFilter(receiver, spec, dt, lockstep), report_dir


class NetFilter:
    """What one receiver (``"central"``, ``"robot_<i>"``) lets through of what reached it over DDS.

    ``spec`` None (or a perfect network) passes everything on at once and counts nothing; ``dt``
    (s) is the step of the lockstep time base.
    """

    def __init__(self, receiver: str, spec: NetworkSpec | None, dt: float, lockstep: bool = True) -> None:
        self.receiver = str(receiver)
        self.model = NetworkModel(spec) if spec is not None and spec.enabled else None
        self.dt = float(dt)
        self.dt_ns = int(round(self.dt * 1e9))
        self.lockstep = bool(lockstep)
        self._report_closed = False  # close_report has run
        self._seen: set[tuple[str, str, int]] = set()
        self._waiting: list[tuple[int, int, str, str, int, int, Any]] = []  # (send step, order, class, sender, key, bytes, item)
        self._order = 0
        self._inbox = DelayedInbox()
        self._passed: list[Any] = []  # perfect network: received, not yet handed over

    @property
    def enabled(self) -> bool:
        """True when the model degrades something (else the filter is a pass-through)."""
        return self.model is not None

    def send_step(self, stamp_ns: int) -> int:
        """The step whose stamp is ``stamp_ns`` (lockstep stamps are ``k dt``)."""
        return int(round(int(stamp_ns) / self.dt_ns))

    def receive(self, topic_class: str, sender: str, key: int, stamp_ns: int, item: Any, size_bytes: int = 0) -> bool:
        """A message of ``topic_class`` from ``sender`` (message ``key``, stamped ``stamp_ns``, nominal size
        ``size_bytes``: :mod:`swarm_core.network.sizes`) has reached this node over DDS; False for a copy
        of one received already (ignored)."""
        ident = (topic_class, str(sender), int(key))
        if ident in self._seen:
            return False
        self._seen.add(ident)
        if self.model is None:
            self._passed.append(item)
        elif self.lockstep:
            self._order += 1
            self._waiting.append((self.send_step(stamp_ns), self._order, topic_class, str(sender), int(key),
                                  int(size_bytes), item))
        else:
            t = int(stamp_ns) * 1e-9
            fate = self.model.fate(topic_class, str(sender), self.receiver, int(key), t, int(size_bytes))
            if not fate.lost:
                self._inbox.put(t + fate.delay, item)
        return True

    def step(self, k: int) -> list[Any]:
        """Lockstep step ``k``: offer every message sent before step k to the model (in send order), then
        hand over, in arrival order, every one that has arrived by ``t_k = k dt``."""
        if self.model is None:
            out, self._passed = self._passed, []
            return out
        ready = sorted(w for w in self._waiting if w[0] < k)
        self._waiting = [w for w in self._waiting if w[0] >= k]
        # fates in each link queue's send order (step, then message key: the headless runner's order of
        # sending, which a bandwidth cap's queue depends on), handed to the inbox in arrival order
        fates = {w[1]: self.model.fate(w[2], w[3], self.receiver, w[4], w[0] * self.dt, w[5])
                 for w in sorted(ready, key=lambda w: (w[0], w[2], w[3], w[4]))}
        for j, order, _cls, _sender, _key, _size, item in ready:
            fate = fates[order]
            if not fate.lost:
                self._inbox.put(j * self.dt + fate.delay, item)
        return self._inbox.take(k * self.dt)

    def take(self, now_s: float) -> list[Any]:
        """Real time: every message that has arrived by ``now_s`` (s of the node's clock), in arrival order."""
        if self.model is None:
            out, self._passed = self._passed, []
            return out
        return self._inbox.take(float(now_s))

    def counts(self) -> dict[str, Any]:
        """summary.json-style counts of this receiver (:meth:`NetworkCounters.to_dict`); {} when perfect."""
        return self.model.counters.to_dict() if self.model is not None else {}

    def write_report(self, directory: str) -> Path | None:
        """Write this receiver's raw counts to ``directory/<receiver>.json`` (atomic); None when the
        directory is empty or the model is off."""
        if not directory or self.model is None:
            return None
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        path = d / f"{self.receiver}{REPORT_SUFFIX}"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"receiver": self.receiver, "counts": self.model.counters.to_raw()}) + "\n")
        os.replace(tmp, path)
        return path


    def close_report(self, directory: str, prog: str) -> None:
        """The node's last word on its counts (its ``close_outputs``): :meth:`write_report` once; later calls do
        nothing. A file that cannot be written is one line on stderr naming ``prog``, not an error."""
        if self._report_closed:
            return
        self._report_closed = True
        try:
            self.write_report(directory)
        except OSError as exc:
            print(f"{prog}: could not write the network counts: {exc}", file=sys.stderr)


def merge_reports(paths: Iterable[Path]) -> tuple[dict[str, Any], list[str]]:
    """Every node's report summed: ``(NetworkCounters.to_dict() of the total, receivers read)``."""
    total = NetworkCounters()
    names = []
    for p in sorted(paths):
        try:
            data = json.loads(Path(p).read_text())
        except (OSError, ValueError):
            continue
        total.merge(NetworkCounters.from_raw(data.get("counts") or {}))
        names.append(str(data.get("receiver", Path(p).stem)))
    return total.to_dict(), names
