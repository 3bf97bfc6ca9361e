"""Mission parameters: the paper's Table I plus what the paper leaves out.

Every field has a unit (SI: metres, seconds, radians) and a default. Table I values are the
defaults of the first block; the second block holds the physically sensible choices the paper does
not state (sensor range, agent size, top speed, time step, Phase 2 cadence, tolerances). Scenario
files and command lines override them through :meth:`Params.from_dict`, which rejects unknown
keys, wrong types and out-of-range values with a :class:`~swarm_core.errors.ConfigError`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from typing import Any, Mapping

from swarm_core.errors import ConfigError
from swarm_core.object_model import BREAK_CRITERIA
from swarm_core.packing import centroid_spacing, check_theorem1, theorem1_n_max

REPULSION_FORMS = ("squared", "literal")
SEGMENT_PAIR_RULES = ("opposite_max_min", "two_largest")
MATCHING_RULES = ("index", "total", "bottleneck", "squared")
#: Coordination strategies (README "Baselines"; swarm_core/strategies/): the paper's semi-decentralised
#: scheme and the two baselines of its Table II.
STRATEGIES = ("proposed", "centralized", "decentralized")
PLAN_TIMINGS = ("step", "timed")


@dataclasses.dataclass(frozen=True)
class Params:
    """All tunable numbers of a mission (SI units)."""

    # --- Table I of the paper ---
    k_c: float = 5.0  # Eq. 1 convergence gain, 1/s
    k_r: float = 2.5  # Eq. 1 repulsion gain, 1/s
    r_s: float = 0.0575  # Eq. 1 repulsion region, m
    m: int = 8  # range beams per agent (Eqs. 2-5)
    r_c: float = 8.5  # virtual circle radius, m
    target: tuple[float, float] = (100.0, 100.0)  # target T, m, world frame
    n: int = 49  # sub-squares per side of the packed square (Theorem 1)
    n_agents: int = 10  # N, number of agents

    # --- left out by the paper; defaults chosen as plausible, see README "Parameters" ---
    repulsion: str = "squared"  # Eq. 1 exponent: "squared" exp(-d^2/r_s^2) (NOTES.md) or "literal" exp(-d/r_s^2)
    sensor_range: float = 25.0  # max range of each beam, m (>= 2 r_c)
    sensor_noise_std: float = 0.0  # Gaussian range noise, m
    beta: float = 0.0  # constant agent heading beta_i, rad (agents never rotate)
    agent_radius: float = 0.025  # body radius for collision checks, m (< half the centroid spacing)
    v_max: float = 1.5  # top speed of an agent, m/s
    dt: float = 0.05  # integration and control period, s
    phase2_step: float = 0.6  # longest move of the circle centre per Phase 2 plan, m
    replan_period: float = 0.5  # Phase 2 planning period of the master, s
    control_period: float = -1.0  # real time: sim s between an agent's control ticks; -1 = auto (swarm_core.realtime_margins)
    scan_period: float = 0.1  # real time: sim s between the scans an agent publishes (a 10 Hz lidar; see realtime_scan_every); lockstep: one per step
    circle_margin: float = 0.3  # free circle keeps this clearance from every sensed obstacle point, m
    accumulate_points: bool = True  # the fitter keeps obstacle points seen earlier
    convergence_tol: float = 0.01  # Phase 1 converged when every agent is this close to its goal, m
    load_duration: float = 1.0  # time the formation holds still while the object is placed, s
    arrival_tol: float = 0.5  # target reached when the circle centre is this close to T, m
    strain_tol: float = 0.02  # object breaks above this relative change of support distances, 1
    speed_spread_tol: float = 0.25  # object breaks above this max-min agent speed spread, m/s (criterion "strain")
    break_criterion: str = "rigid_fit"  # "rigid_fit": pads deformed past pad_tol, accel past accel_tol, footprint hit; "strain": strain_tol / speed_spread_tol (object_model.py)
    pad_tol: float = 0.01  # a support's largest offset from the object's fitted rigid motion (pad compliance), m
    accel_tol: float = 0.0  # the object's largest acceleration, m/s^2; 0 = no limit (velocity-controlled robots step v_max/dt)
    plan_timing: str = "step"  # "step": a plan takes effect the next step, goals jump (the paper); "timed": plans carry their effect time and the circle's path (timed_plan.py)
    plan_lead: float = -1.0  # timed plans: s between a decision and its effect; -1 = auto (replan_period + the network's delay bound + dt)
    segment_pair: str = "opposite_max_min"  # how the two segments are chosen (NOTES.md, Eq. 10)
    matching: str = "squared"  # agent-to-goal matching: "index" (paper's Eqs. 11-12 order), "total", "bottleneck" or "squared" (min sum of squared distances: with phase1_sync collision-free forming, CAPT)
    phase1_sync: bool = True  # Phase 1: each agent's speed limit is scaled so all arrive together (Eq. 1's synchronous convergence under v_max)
    max_time: float = 900.0  # mission fails past this sim time, s
    master_timeout: float = 0.3  # lockstep liveness: the master is silent after this much sim time without an ack, s (then term + 1)
    agent_timeout: float = 1.0  # lockstep liveness: an agent is lost after this much sim time without a command, s
    support_margin: float = 0.05  # agent loss once loaded: go on only if the object's centre lies this far inside the remaining supports' hull, m

    # --- coordination strategy and its costs (README "Baselines", swarm_core/strategies/) ---
    strategy: str = "proposed"  # "proposed" (central Phase 1, master Phase 2), "centralized", "decentralized"
    comm_range: float = 15.0  # decentralized: agents closer than this talk directly (graph edges), m
    consensus_tol: float = 0.001  # decentralized: consensus ends when every edge's disagreement is below this, m
    consensus_max_rounds: int = 50  # decentralized: at most this many consensus rounds per decision
    msg_latency: float = 0.0  # time one message occupies a node's link, s (0: coordination is free)

    @property
    def centroid_spacing(self) -> float:
        """Closest triangle-centroid spacing 2 r_c / (3 n), m (Theorem 1; :func:`swarm_core.packing.centroid_spacing`)."""
        return centroid_spacing(self.r_c, self.n)

    @property
    def n_max(self) -> int:
        """Largest n allowed by Theorem 1, floor(r_c / (3 r_s)) (:func:`swarm_core.packing.theorem1_n_max`)."""
        return theorem1_n_max(self.r_c, self.r_s)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], where: str = "params") -> "Params":
        """Build validated parameters from a mapping (scenario file, command line).

        ``where`` prefixes field names in errors, e.g. ``"narrow_corners.yaml: params"``.
        """
        if not isinstance(values, Mapping):
            raise ConfigError(where, f"expected a mapping of parameter names to values, got {type(values).__name__}",
                              "write the parameters as 'name: value' lines")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in values.items():
            if key not in fields:
                close = difflib.get_close_matches(str(key), fields, n=1)
                hint = f"did you mean '{close[0]}'?" if close else f"known parameters: {', '.join(sorted(fields))}"
                raise ConfigError(f"{where}.{key}", "unknown parameter", f"remove it or rename it; {hint}")
            kwargs[key] = _coerce(f"{where}.{key}", fields[key].default, value)
        params = cls(**kwargs)
        params.validate(where)
        return params

    def replace(self, **changes: Any) -> "Params":
        """Return a validated copy with ``changes`` applied."""
        merged = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        merged.update(changes)
        return Params.from_dict(merged)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for summary.json and ROS parameters)."""
        out = dataclasses.asdict(self)
        out["target"] = list(self.target)
        return out

    def validate(self, where: str = "params") -> None:
        """Raise :class:`ConfigError` for any value outside its physical range."""
        positive = ("k_c", "r_s", "r_c", "sensor_range", "agent_radius", "v_max", "dt", "phase2_step",
                    "replan_period", "scan_period", "convergence_tol", "arrival_tol", "strain_tol", "speed_spread_tol",
                    "max_time", "comm_range", "consensus_tol", "pad_tol", "master_timeout", "agent_timeout")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{where}.{name}", f"must be a positive finite number, got {value}",
                                  f"set {name} to a value > 0 (SI units)")
        if not (math.isfinite(self.control_period) and (self.control_period >= self.dt or self.control_period == -1.0)):
            raise ConfigError(f"{where}.control_period", f"must be >= dt = {self.dt} s or -1 (auto), got {self.control_period}",
                              "set control_period to -1 or a multiple of dt")
        if not (math.isfinite(self.plan_lead) and (self.plan_lead >= 0 or self.plan_lead == -1.0)):
            raise ConfigError(f"{where}.plan_lead", f"must be >= 0 s or -1 (auto), got {self.plan_lead}",
                              "set plan_lead to -1 or a lead in seconds")
        for name in ("k_r", "sensor_noise_std", "circle_margin", "load_duration", "msg_latency", "accel_tol",
                     "support_margin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"{where}.{name}", f"must be >= 0, got {value}", f"set {name} to 0 or more")
        if self.m < 3:
            raise ConfigError(f"{where}.m", f"needs at least 3 beams, got {self.m}", "set m to 3 or more (Table I: 8)")
        if self.n < 1:
            raise ConfigError(f"{where}.n", f"must be >= 1, got {self.n}", "set n to 1 or more (Table I: 49)")
        if self.n_agents < 1:
            raise ConfigError(f"{where}.n_agents", f"must be >= 1, got {self.n_agents}", "use at least one agent")
        check_theorem1(self.r_c, self.r_s, self.n, field=f"{where}.n")
        if 2 * self.agent_radius >= self.centroid_spacing:
            raise ConfigError(
                f"{where}.agent_radius",
                f"agents of radius {self.agent_radius} m cannot sit on goals {self.centroid_spacing:.4f} m apart",
                f"set agent_radius < {self.centroid_spacing / 2:.4f} m or lower n")
        if self.sensor_range < 2 * self.r_c:
            raise ConfigError(f"{where}.sensor_range",
                              f"{self.sensor_range} m is shorter than the circle diameter 2 r_c = {2 * self.r_c} m",
                              f"set sensor_range >= {2 * self.r_c}")
        if self.phase2_step >= self.r_c:
            raise ConfigError(f"{where}.phase2_step", f"{self.phase2_step} m is not smaller than r_c = {self.r_c} m",
                              "use a step well below r_c so consecutive circles overlap")
        if self.replan_period < self.dt:
            raise ConfigError(f"{where}.replan_period", f"{self.replan_period} s is shorter than dt = {self.dt} s",
                              "set replan_period >= dt")
        if self.consensus_max_rounds < 1:
            raise ConfigError(f"{where}.consensus_max_rounds", f"must be >= 1, got {self.consensus_max_rounds}",
                              "allow at least one consensus round (default 50)")
        choices = (("repulsion", REPULSION_FORMS), ("segment_pair", SEGMENT_PAIR_RULES), ("matching", MATCHING_RULES),
                   ("strategy", STRATEGIES), ("break_criterion", BREAK_CRITERIA), ("plan_timing", PLAN_TIMINGS))
        for name, allowed in choices:
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{where}.{name}", f"unknown choice '{getattr(self, name)}'",
                                  f"use one of: {', '.join(allowed)}")
        if len(self.target) != 2 or not all(math.isfinite(v) for v in self.target):
            raise ConfigError(f"{where}.target", f"must be two finite numbers [x, y], got {self.target}",
                              "write target: [x, y] in metres")

    @property
    def realtime_scan_every(self) -> int:
        """Real time: an agent publishes its scan on every this many-th control tick (>= 1): ``scan_period`` in
        control steps, at most ``replan_every`` (the master plans with a scan of each agent at least that fresh)."""
        return max(1, min(int(round(self.scan_period / self.dt)), self.replan_every))

    @property
    def replan_every(self) -> int:
        """Phase 2 planning period in control steps (>= 1)."""
        return max(1, int(round(self.replan_period / self.dt)))


def _coerce(field: str, default: Any, value: Any) -> Any:
    """Convert ``value`` to the type of ``default`` or raise a :class:`ConfigError`."""
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        raise ConfigError(field, f"expected true or false, got {value!r}", "write true or false")
    if isinstance(default, int):
        if isinstance(value, bool) or not (isinstance(value, int) or (isinstance(value, float) and value.is_integer())):
            raise ConfigError(field, f"expected a whole number, got {value!r}", "write an integer such as 10")
        return int(value)
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = " (units are implied: SI, no suffix)" if isinstance(value, str) else ""
            raise ConfigError(field, f"expected a number, got {value!r}{hint}", "write a plain number such as 0.5")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(field, f"expected a string, got {value!r}", "write a word such as squared")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(default):
            raise ConfigError(field, f"expected a list of {len(default)} numbers, got {value!r}",
                              "write [x, y] in metres")
        return tuple(_coerce(f"{field}[{i}]", d, v) for i, (d, v) in enumerate(zip(default, value)))
    return value
