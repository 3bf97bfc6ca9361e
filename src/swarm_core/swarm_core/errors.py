"""Errors for bad input: each names the field, the reason and the fix, and prints as one line."""

from __future__ import annotations


class ConfigError(ValueError):
    """A bad parameter, scenario file or message field.

    ``str(err)`` reads ``"<field>: <reason>. Fix: <fix>"`` so command-line tools can print it as
    is, without a traceback.
    """

    def __init__(self, field: str, reason: str, fix: str) -> None:
        self.field = field
        self.reason = reason
        self.fix = fix
        super().__init__(f"{field}: {reason}. Fix: {fix}")


class NoFreeCircle(RuntimeError):
    """No free virtual circle of radius r_c can be fitted (the paper's Assumption 2 fails)."""


class NoClearPaths(RuntimeError):
    """No goal assignment keeps every live agent's straight Phase 1 path clear of the robots that stand
    (agents declared lost, :func:`swarm_core.assignment.blocked_paths`): the re-plan cannot form safely."""
