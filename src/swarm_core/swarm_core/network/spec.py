"""What the network model is told: per topic class, loss, delay, jitter, bandwidth (ROS-free).

A *link* is one sender -> one receiver (``"central"``, ``"robot_<i>"``, ``"mocap"``). Messages
between robots travel over links that the model degrades; robot-local links (an agent and its own
body: its ``cmd_vel``, its ``odom``, an agent's own plan or scan) are exempt by default. Topic
classes (:data:`TOPIC_CLASSES`):

=========  =====================================================  ==========  ==================
class      topics                                                 reliable    a lost copy
=========  =====================================================  ==========  ==================
``plan``   ``/swarm/goals``, ``/swarm/master``, ``/swarm/map_points``  yes    is re-sent after ``retransmit`` s
``region`` ``/swarm/region`` (a stream: the next plan supersedes)  no          is gone
``scan``   ``/robot_<j>/scan`` -> the planner in charge            no          is gone
``pose``   ``/swarm/poses`` rows of the other robots -> an agent   no          is gone
=========  =====================================================  ==========  ==================

``/swarm/status``, ``/swarm/step_ack``, ``/swarm/load``, ``/clock`` and the bag are the
simulator's lockstep machinery and loading station, not links between robots: never degraded.

Per link: ``loss`` (probability 0..1 that one copy is lost), ``delay`` (mean one-way delay, s),
``jitter`` (half-width of the uniform spread of the delay around its mean, s: the delay of a copy
is ``max(0, delay + jitter (2u - 1))``; two messages sent ``< 2 jitter`` apart can swap order),
``bandwidth`` (bit/s, 0 = unlimited: each copy occupies its link ``8 bytes / bandwidth`` s, in a
FIFO queue per class and link, :meth:`~swarm_core.network.model.NetworkModel.fate`; sizes from
:mod:`swarm_core.network.sizes`), ``retransmit`` (s between attempts of a reliable class). ``outages``: sim-time windows
``[t0, t1)`` in which every copy sent is lost (reliable classes are retried after them).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

from swarm_core.network.errors import NetworkConfigError

#: Topic classes the model degrades, and whether each is reliable (a lost copy is re-sent).
TOPIC_CLASSES: dict[str, bool] = {"plan": True, "region": False, "scan": False, "pose": False}
#: Attempts of a reliable message before it counts as lost for good.
MAX_ATTEMPTS = 50
_LINK_KEYS = ("loss", "delay", "jitter", "bandwidth", "retransmit")


@dataclasses.dataclass(frozen=True)
class LinkSpec:
    """Degradation of one topic class on every inter-robot link (see module docstring; SI units)."""

    loss: float = 0.0  # probability a copy is lost, 0..1
    delay: float = 0.0  # mean one-way delay, s
    jitter: float = 0.0  # half-width of the uniform delay spread, s
    bandwidth: float = 0.0  # bit/s, 0 = unlimited
    retransmit: float = 0.1  # s between attempts (reliable classes)

    def validate(self, where: str) -> None:
        if not (math.isfinite(self.loss) and 0.0 <= self.loss <= 1.0):
            raise NetworkConfigError(f"{where}.loss", f"must be a probability in [0, 1], got {self.loss}",
                                     "write e.g. loss=0.1 for 10 %")
        for name in ("delay", "jitter", "bandwidth"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise NetworkConfigError(f"{where}.{name}", f"must be a finite number >= 0, got {v}",
                                         f"write {name}=0 or more (SI units: s, bit/s)")
        if not (math.isfinite(self.retransmit) and self.retransmit > 0.0):
            raise NetworkConfigError(f"{where}.retransmit", f"must be > 0 s, got {self.retransmit}",
                                     "write retransmit=0.1 (seconds between attempts)")

    @property
    def degraded(self) -> bool:
        """True when this class is not a perfect link."""
        return self.loss > 0 or self.delay > 0 or self.jitter > 0 or self.bandwidth > 0

    @property
    def delay_bound(self) -> float:
        """Longest delay of a copy that is not lost (s): ``delay + jitter`` (bandwidth not included)."""
        return self.delay + self.jitter


@dataclasses.dataclass(frozen=True)
class NetworkSpec:
    """The whole model: one :class:`LinkSpec` per topic class, the seed, exemptions and outages."""

    classes: tuple[tuple[str, LinkSpec], ...] = tuple((c, LinkSpec()) for c in TOPIC_CLASSES)
    seed: int = 0  # model seed (the mission seed unless set)
    local_exempt: bool = True  # robot-local links are never degraded
    outages: tuple[tuple[float, float], ...] = ()  # sim-time windows [t0, t1) that lose every copy

    def link(self, topic_class: str) -> LinkSpec:
        for name, spec in self.classes:
            if name == topic_class:
                return spec
        raise NetworkConfigError("network.class", f"unknown topic class '{topic_class}'",
                                 f"use one of: {', '.join(TOPIC_CLASSES)}")

    @property
    def enabled(self) -> bool:
        """True when any class is degraded or an outage is set (else the model changes nothing)."""
        return bool(self.outages) or any(s.degraded for _, s in self.classes)

    def delay_bound(self, *topic_classes: str) -> float:
        """Largest :attr:`LinkSpec.delay_bound` (s) over ``topic_classes`` (all when none given)."""
        names = topic_classes or tuple(TOPIC_CLASSES)
        return max(self.link(c).delay_bound for c in names)

    def with_seed(self, seed: int) -> "NetworkSpec":
        return dataclasses.replace(self, seed=int(seed))

    def seeded(self, mission_seed: int) -> "NetworkSpec":
        """The spec a run uses: its own ``seed`` when set (non-zero), else the mission seed (headless
        runner and every ROS node alike, so they draw the same fates)."""
        return self if self.seed else self.with_seed(mission_seed)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (summary.json ``network.spec``, ROS parameter)."""
        return {"seed": self.seed, "local_exempt": self.local_exempt, "outages": [list(o) for o in self.outages],
                "classes": {name: dataclasses.asdict(s) for name, s in self.classes}}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None, where: str = "network") -> "NetworkSpec":
        """From a config mapping: ``{loss, delay, jitter, bandwidth, retransmit}`` for every class,
        optionally overridden per class under ``classes: {scan: {loss: 0.2}}``, plus ``seed``,
        ``local_exempt``, ``outages: [[t0, t1], ...]``. The output of :meth:`to_dict` reads back."""
        if values is None:
            return cls()
        if not isinstance(values, Mapping):
            raise NetworkConfigError(where, f"expected a mapping, got {type(values).__name__}",
                                     "write e.g. network: {loss: 0.1, delay: 0.05, jitter: 0.02}")
        known = set(_LINK_KEYS) | {"classes", "seed", "local_exempt", "outages"}
        for key in values:
            if key not in known:
                raise NetworkConfigError(f"{where}.{key}", "unknown setting", f"use one of: {', '.join(sorted(known))}")
        base = _link_from(values, where, LinkSpec())
        per = values.get("classes") or {}
        if not isinstance(per, Mapping):
            raise NetworkConfigError(f"{where}.classes", "expected a mapping of class -> settings",
                                     "write classes: {scan: {loss: 0.2}}")
        classes = []
        for name in TOPIC_CLASSES:
            spec = base
            if name in per:
                spec = _link_from(per[name], f"{where}.classes.{name}", base)
            classes.append((name, spec))
        for name in per:
            if name not in TOPIC_CLASSES:
                raise NetworkConfigError(f"{where}.classes.{name}", "unknown topic class",
                                         f"use one of: {', '.join(TOPIC_CLASSES)}")
        outages = tuple(_outage(o, f"{where}.outages[{i}]") for i, o in enumerate(values.get("outages") or ()))
        seed = values.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise NetworkConfigError(f"{where}.seed", f"expected a whole number, got {seed!r}", "write seed: 1")
        exempt = values.get("local_exempt", True)
        if not isinstance(exempt, bool):
            raise NetworkConfigError(f"{where}.local_exempt", f"expected true or false, got {exempt!r}",
                                     "write local_exempt: true")
        return cls(classes=tuple(classes), seed=int(seed), local_exempt=exempt, outages=outages)


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NetworkConfigError(field, f"expected a number, got {value!r}", "write a plain number (SI units)")
    return float(value)


def _link_from(values: Any, where: str, base: LinkSpec) -> LinkSpec:
    if not isinstance(values, Mapping):
        raise NetworkConfigError(where, f"expected a mapping, got {type(values).__name__}",
                                 "write e.g. {loss: 0.1, delay: 0.05}")
    changes = {}
    for key in _LINK_KEYS:
        if key in values:
            changes[key] = _number(values[key], f"{where}.{key}")
    for key in values:
        if key not in _LINK_KEYS and key not in ("classes", "seed", "local_exempt", "outages"):
            raise NetworkConfigError(f"{where}.{key}", "unknown link setting", f"use one of: {', '.join(_LINK_KEYS)}")
    spec = dataclasses.replace(base, **changes)
    spec.validate(where)
    return spec


def _outage(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise NetworkConfigError(where, f"expected [t0, t1] in sim seconds, got {value!r}", "write outages: [[20, 25]]")
    t0, t1 = _number(value[0], where), _number(value[1], where)
    if not (math.isfinite(t0) and math.isfinite(t1) and 0 <= t0 < t1):
        raise NetworkConfigError(where, f"needs 0 <= t0 < t1, got [{t0}, {t1}]", "write outages: [[20, 25]]")
    return (t0, t1)


def parse_net(text: str, where: str = "--net") -> NetworkSpec:
    """``"loss=0.1,delay=0.05,jitter=0.02"`` -> :class:`NetworkSpec`.

    Keys: ``loss delay jitter bandwidth retransmit`` for every class, ``<class>.<key>`` for one
    class (e.g. ``scan.loss=0.3``), ``seed=S``, ``outage=T0-T1`` (repeatable), ``local_exempt=false``.
    An empty string or ``off`` is the perfect network.
    """
    text = (text or "").strip()
    if text in ("", "off", "none"):
        return NetworkSpec()
    top: dict[str, Any] = {}
    per: dict[str, dict[str, Any]] = {}
    outages: list[list[float]] = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise NetworkConfigError(f"{where} {item}", "expected key=value", "write e.g. --net loss=0.1,delay=0.05")
        key, raw = (s.strip() for s in item.split("=", 1))
        if key == "outage":
            parts = raw.split("-")
            if len(parts) != 2:
                raise NetworkConfigError(f"{where} outage", f"expected T0-T1, got {raw!r}", "write outage=20-25 (sim s)")
            outages.append([_parse_float(p, f"{where} outage") for p in parts])
        elif key == "local_exempt":
            if raw.lower() not in ("true", "false"):
                raise NetworkConfigError(f"{where} local_exempt", f"expected true or false, got {raw!r}",
                                         "write local_exempt=false")
            top[key] = raw.lower() == "true"
        elif key == "seed":
            try:
                top[key] = int(raw)
            except ValueError:
                raise NetworkConfigError(f"{where} seed", f"expected a whole number, got {raw!r}", "write seed=3") from None
        elif "." in key:
            cls_name, sub = key.split(".", 1)
            per.setdefault(cls_name, {})[sub] = _parse_float(raw, f"{where} {key}")
        else:
            top[key] = _parse_float(raw, f"{where} {key}")
    if per:
        top["classes"] = per
    if outages:
        top["outages"] = outages
    return NetworkSpec.from_dict(top, where)


def _parse_float(raw: str, field: str) -> float:
    try:
        return float(raw)
    except ValueError:
        raise NetworkConfigError(field, f"expected a number, got {raw!r}", "write a plain number, e.g. 0.05") from None
