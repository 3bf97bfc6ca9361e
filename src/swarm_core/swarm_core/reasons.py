"""Failure reasons: the one text of each way a mission ends FAILED that the headless runner and the sim share.

They end up in ``MissionStatus.failure_reason`` and the summary's ``failure_reason``; scripts and
tests match on their first words ("collision:", "timeout:", "object broken:", "no free circle:",
"no clear re-plan:"), so change them here only.
"""

from __future__ import annotations

from typing import Iterable


def collision_reason(obstacle_agents: Iterable[int], agent_pairs: Iterable[tuple[int, int]], t: float) -> str:
    """The first collision at sim time ``t`` (s): the agents that hit an obstacle, else the first touching pair.

    ``obstacle_agents``: ids of agents that touched an obstacle; ``agent_pairs``: (i, j) pairs that
    touched (:class:`swarm_core.metrics.MetricsAccumulator`). At least one of them is non-empty.
    """
    hit = sorted(obstacle_agents)
    if hit:
        return f"collision: agent(s) {hit} hit an obstacle at t = {t:.2f} s"
    pairs = sorted(agent_pairs)
    return f"collision: agents {list(pairs[0])} touched at t = {t:.2f} s"


#: Whose Phase 2 region a blocked one is, per coordination strategy (README "Baselines").
REGION_OWNER = {"proposed": "the master's", "centralized": "the central node's", "decentralized": "the agreed"}


def blocked_reason(seq: int, strategy: str = "proposed") -> str:
    """The Phase 2 region ``seq`` has mode ``blocked``: the fitter found no free circle ahead (Assumption 2).

    The sim sees only the region's mode, not the fitter's own words, so the text names the region and
    who planned it: the master (``proposed``), the central node (``centralized``) or the swarm's
    consensus (``decentralized``).
    """
    return (f"no free circle: {REGION_OWNER.get(strategy, 'the')} region seq {int(seq)} is blocked "
            "(Assumption 2 failed: no free circle of radius r_c ahead)")


def no_free_circle_reason(detail: str) -> str:
    """A planner found no free circle (:class:`swarm_core.errors.NoFreeCircle`; ``detail`` its text)."""
    return f"no free circle: {detail}"


def planning_failure_reason(exc: Exception) -> str:
    """The mission's failure reason when a Phase 1 plan or re-plan raised ``exc``: :func:`no_free_circle_reason`,
    :func:`no_clear_paths_reason`, else (a :class:`~swarm_core.errors.ConfigError` of the plan, e.g. too few
    goals under the object) ``"Phase 1 planning failed: ..."``. The headless runner ends with it and the central
    node sends it in its last step ack, so a ROS run fails with the same words."""
    from swarm_core.errors import NoClearPaths, NoFreeCircle  # noqa: PLC0415 (reasons stays import-light)

    if isinstance(exc, NoFreeCircle):
        return no_free_circle_reason(str(exc))
    if isinstance(exc, NoClearPaths):
        return no_clear_paths_reason(str(exc))
    return f"Phase 1 planning failed: {exc}"


def no_clear_paths_reason(detail: str) -> str:
    """A Phase 1 re-plan found no goal matching whose paths keep clear of the lost robots standing in the
    way (:class:`swarm_core.errors.NoClearPaths`; ``detail`` its text): the swarm stops where it is."""
    return f"no clear re-plan: {detail}"


#: The start of :func:`timeout_reason`'s text (what :func:`is_timeout` recognises).
_TIMEOUT = "timeout: not arrived after "


def timeout_reason(max_time: float) -> str:
    """Not arrived within ``max_time`` s of sim time."""
    return f"{_TIMEOUT}{max_time} s"


def is_timeout(reason: str | None) -> bool:
    """Whether a failure ``reason`` is :func:`timeout_reason`'s (the run reached its ``max_time``)."""
    return bool(reason) and str(reason).startswith(_TIMEOUT)


def broken_reason(why: str) -> str:
    """The object broke; ``why`` is :attr:`swarm_core.object_model.ObjectStatus.reason`."""
    return f"object broken: {why}"
