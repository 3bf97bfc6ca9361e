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

__all__ = ["STRATEGIES", "ROS_STRATEGIES", "Coordinator", "Phase2Step", "make_coordinator", "check_ros_supported"]

#: The strategies the ROS nodes run (the baselines are headless only so far: README "Baselines").
ROS_STRATEGIES = ("proposed",)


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


def check_ros_supported(params: Params) -> None:
    """Raise :class:`ConfigError` for a mission the ROS nodes cannot run as asked, instead of silently
    running the proposed scheme: a baseline strategy (headless only), or a modelled ``msg_latency``
    (a ROS run has its real network; the model is for the headless runner)."""
    if params.strategy not in ROS_STRATEGIES:
        raise ConfigError("strategy", f"'{params.strategy}' runs headless only; the ROS nodes implement "
                          f"{', '.join(ROS_STRATEGIES)}",
                          f"run it with scripts/simulate.py --set strategy={params.strategy} or "
                          "scripts/experiment.py (headless, without --ros), or drop the setting for ROS")
    if params.msg_latency != 0:
        raise ConfigError("msg_latency", f"{params.msg_latency} s is a headless model; a ROS run has its real network",
                          "drop msg_latency for ROS runs (use it with scripts/simulate.py or scripts/experiment.py)")
