"""``--fault``: the launcher really sends the signals (issue 11 part 4).

The world sim knows the faults (its ``faults`` parameter) and, at the step a fault is due, publishes
a ``fault`` event on ``/swarm/events`` naming the node it hits and holds that step. The
:class:`FaultInjector` maps the node to its process (``robot_<i>`` -> the ``robot_<i>`` child, run
with ``--agents-per-process 1``; ``central`` -> the central node), sends ``SIGKILL`` (waits for the process to end) or ``SIGSTOP`` (waits until the kernel shows
it stopped), then confirms on ``/swarm/fault_applied`` so the sim goes on. A freeze ends with
``SIGCONT`` once the sim's status reaches the step the fault names (``resume_step``).
"""

from __future__ import annotations

import json
import signal
import time
from typing import Any, Callable

#: Wall s to wait for a signalled process to end (kill) or stop (freeze) before confirming anyway.
SIGNAL_WAIT_S = 5.0


def child_for(node: str, children: list[Any]) -> Any | None:
    """The child process hosting ``node`` (``robot_<i>`` or ``central``; the launcher refuses faults with
    agent groups, so each robot is its own child)."""
    return next((c for c in children if c.name == node), None)


def _stopped(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] in ("T", "t")
    except (OSError, IndexError):
        return True  # gone: nothing more to wait for


class FaultInjector:
    """Answers the sim's ``fault`` events with real signals (module docstring)."""

    def __init__(self, children: list[Any], confirm: Callable[[str], None], log: Callable[[str], None]) -> None:
        self.children = children
        self.confirm = confirm
        self.log = log
        self.to_resume: list[tuple[int, Any, str]] = []  # (step, child, spec)
        self.hit: set[str] = set()  # names of the children signalled
        self._done: set[str] = set()

    def on_event(self, data: str) -> None:
        try:
            ev = json.loads(data)
        except ValueError:
            return
        if ev.get("kind") != "fault" or ev.get("fault", {}).get("observed"):
            return  # an observed death (a node that left the graph by itself) needs no signal
        key = f"{ev['fault']['spec']}@{ev['step']}"
        if key in self._done:
            return
        self._done.add(key)
        node = ev.get("node") or ""
        child = child_for(node, self.children) if node else None
        if child is None:
            self.log(f"fault {key}: no process hosts '{node or 'nobody'}'; nothing sent")
            self.confirm(key)
            return
        self.hit.add(child.name)
        deadline = time.monotonic() + SIGNAL_WAIT_S
        if ev["fault"]["kind"] == "kill":
            child.signal(signal.SIGKILL)
            while child.poll() is None and time.monotonic() < deadline:
                time.sleep(0.005)
            self.log(f"fault {key}: SIGKILL to {child.name} (PID {child.pid}) at t = {ev['t_s']:.2f} s")
        else:
            child.signal(signal.SIGSTOP)
            while not _stopped(child.pid) and time.monotonic() < deadline:
                time.sleep(0.005)
            self.to_resume.append((int(ev["resume_step"]), child, key))
            self.log(f"fault {key}: SIGSTOP to {child.name} (PID {child.pid}) at t = {ev['t_s']:.2f} s")
        self.confirm(key)

    def on_step(self, step: int) -> None:
        """The sim reached ``step``: SIGCONT every freeze that ends there."""
        due = [r for r in self.to_resume if r[0] <= step]
        self.to_resume = [r for r in self.to_resume if r[0] > step]
        for _, child, key in due:
            child.signal(signal.SIGCONT)
            self.log(f"fault {key}: SIGCONT to {child.name} (PID {child.pid}) at step {step}")

    def release_all(self) -> None:
        """Before shutting down: continue every stopped child so it can take SIGINT."""
        for _, child, _key in self.to_resume:
            child.signal(signal.SIGCONT)
        self.to_resume = []
