"""Coordination strategies: the paper's scheme and the two baselines of its Table II (ROS-free).

``make_coordinator(scenario, seed)`` returns the :class:`~swarm_core.strategies.base.Coordinator` of
``scenario.params.strategy``: ``proposed`` (:mod:`.proposed`), ``centralized`` (:mod:`.centralized`)
or ``decentralized`` (:mod:`.decentralized`). The headless runner (:mod:`swarm_core.mission`) calls
only that interface; the traffic model is in :mod:`.costs`, the graph and consensus in :mod:`.graph`.
"""

from __future__ import annotations

from swarm_core.errors import ConfigError
from swarm_core.params import STRATEGIES, Params
from swarm_core.scenario import Scenario
from swarm_core.strategies.base import Coordinator, Phase2Step

__all__ = ["STRATEGIES", "ROS_STRATEGIES", "LOCKSTEP_ONLY_STRATEGIES", "Coordinator", "Phase2Step", "make_coordinator", "check_ros_supported"]

#: The strategies the ROS nodes run (README "Baselines").
ROS_STRATEGIES = ("proposed", "centralized", "decentralized")
#: Of those, the ones built for the lockstep protocol only (``--rate 0``, world_sim, no faults, step timing).
LOCKSTEP_ONLY_STRATEGIES = ("centralized", "decentralized")


def make_coordinator(scenario: Scenario, seed: int) -> Coordinator:
    """The coordinator of ``scenario.params.strategy`` for a mission with ``seed``."""
    from swarm_core.strategies.centralized import CentralizedCoordinator
    from swarm_core.strategies.decentralized import DecentralizedCoordinator
    from swarm_core.strategies.proposed import ProposedCoordinator

    kinds: dict[str, type[Coordinator]] = {"proposed": ProposedCoordinator, "centralized": CentralizedCoordinator,
                                           "decentralized": DecentralizedCoordinator}
    name = scenario.params.strategy
    if name not in kinds:
        raise ConfigError("strategy", f"unknown choice '{name}'", f"use one of: {', '.join(STRATEGIES)}")
    return kinds[name](scenario, seed)


def check_ros_supported(params: Params, lockstep: bool | None = None, faults: bool = False,
                        network: bool = False) -> None:
    """Raise :class:`ConfigError` for a mission the ROS nodes cannot run as asked, instead of silently
    running something else: a strategy the nodes do not implement, a
    lockstep-only strategy (``centralized``, ``decentralized``) in real time (``lockstep`` False; None = not known here, the
    node checks it once it has read its ``lockstep`` parameter), with injected ``faults``, or with timed
    plans or a ``network`` model (``--net``); or a modelled ``msg_latency`` (a ROS run has its real network; the model
    is for the headless runner)."""
    name = params.strategy
    if name not in ROS_STRATEGIES:
        raise ConfigError("strategy", f"'{name}' runs headless only; the ROS nodes implement "
                          f"{', '.join(ROS_STRATEGIES)}",
                          f"run it with scripts/simulate.py --set strategy={name} or "
                          "scripts/experiment.py (headless, without --ros), or drop the setting for ROS")
    if name in LOCKSTEP_ONLY_STRATEGIES:
        if lockstep is False:
            raise ConfigError("strategy", f"'{name}' runs through ROS in lockstep only (its real-time mode, "
                              "standalone robots included, is not built)",
                              f"run it with --rate 0 (lockstep), or headless with scripts/simulate.py --set strategy={name}")
        if faults:
            raise ConfigError("--fault", f"faults are injected into the proposed protocol only, not strategy '{name}'",
                              "drop the --fault options, or the strategy setting")
        if params.plan_timing != "step" or network:
            raise ConfigError("plan_timing", f"'{params.plan_timing}' with strategy '{name}': its ROS lockstep runs "
                              "step timing only (no --net network model)",
                              "drop plan_timing / --net for this strategy, or use strategy proposed")
    if params.msg_latency != 0:
        raise ConfigError("msg_latency", f"{params.msg_latency} s is a headless model; a ROS run has its real network",
                          "drop msg_latency for ROS runs (use it with scripts/simulate.py or scripts/experiment.py)")
