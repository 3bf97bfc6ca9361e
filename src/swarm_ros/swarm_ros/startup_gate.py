"""One DDS participant at a time: the processes on this machine build their participants in turn.

Why (issue 12, the step-0 stall). Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` every
participant listens on Fast DDS shared-memory ports (``/dev/shm/fastrtps_port<P>``, with an
``_el`` lock file that its owner holds with ``flock``), and opens or creates each one under the
port's named mutex (``sem.fastrtps_port<P>_mutex``). Fast DDS 2.14 waits only 2 s for that mutex
(``SharedMemSegment::open_or_create_and_lock_named_mutex``); then it assumes the holder died,
removes the mutex, makes a new one and goes on, and its zombie test
(``SharedMemGlobal::Port::is_zombie``) finds a port whose creator has made the segment but not yet
locked its ``_el`` file: it logs ``Port <P> Zombie. Reset the port`` and deletes the live port. The
creator keeps listening on a segment no one can open any more and never receives from peers that
open the port later (seen twice in a soak: robot_2 reset robot_3's port 15917, robot_3 then logged
``Failed to remove .../fastrtps_port15917_el`` and took nothing for 30 s). ``test/test_shm_race.py``
reproduces it deterministically: a node frozen at that point in its build (an ``LD_PRELOAD`` shim
on ``flock``) gets its port reset by a second node built meanwhile, with the same log lines, and
not when this gate is on. Every participant opens ports numbered machine-wide while it is built
(``fastrtps_port7000``, ``7001``, ... whatever the domain), so two runs, or a run and a test,
starting at the same time race as well.

What. One lock file per machine, beside the shared-memory files it protects
(:data:`DEFAULT_PATH`; :data:`ENV` names another, ``off`` disables the gate). :func:`acquire`
(called by ``node_common.init_ros`` before ``rclpy.init``, and by the launcher before its status
watcher) takes an exclusive ``flock`` on it; :func:`release` (called once the process's nodes exist:
its participant, its ports and its endpoints; world_sim and ``agent_group`` call it as soon as their first
node, hence the participant and its ports, exists, since the thousands of endpoints they add next took
minutes at N = 1000) lets the next process in. Imports and parameter
parsing still overlap; only node construction is serialised. A process that does not get the gate
within :data:`TIMEOUT_S` wall s (a process frozen while holding it) goes on without it and says
so. The kernel drops an flock when its holder dies, so a killed process never blocks the others.
"""

from __future__ import annotations

import fcntl
import os
import time

__all__ = ["ENV", "DEFAULT_PATH", "TIMEOUT_S", "acquire", "release", "held"]

#: Environment variable naming the lock file (default :data:`DEFAULT_PATH`; ``off``: no gate).
ENV = "SWARM_DDS_STARTUP_LOCK"
#: The machine's lock file: in /dev/shm, the directory whose files the race is about.
DEFAULT_PATH = "/dev/shm/swarm_transport.dds_startup.lock"
#: Wall s a process waits for the gate before it goes on without it.
TIMEOUT_S = 30.0
_POLL_S = 0.01

_fd: int | None = None


def acquire(timeout_s: float = TIMEOUT_S) -> str:
    """Take the gate (:data:`ENV`, else :data:`DEFAULT_PATH`); '' or a one-line note why it was not taken."""
    global _fd
    path = os.environ.get(ENV, "") or DEFAULT_PATH
    if path.lower() == "off" or _fd is not None:
        return ""
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        return f"startup gate {path} cannot be opened ({exc.strerror}); creating the DDS participant without it"
    end = time.monotonic() + timeout_s
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if time.monotonic() >= end:
                os.close(fd)
                return (f"startup gate {path} still held by another process after {timeout_s:.0f} s; "
                        "creating the DDS participant without it")
            time.sleep(_POLL_S)
            continue
        _fd = fd
        return ""


def release() -> None:
    """Let the next process create its participant (idempotent; a no-op when the gate is not held)."""
    global _fd
    if _fd is None:
        return
    fd, _fd = _fd, None
    try:
        fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def held() -> bool:
    """True while this process holds the gate."""
    return _fd is not None
