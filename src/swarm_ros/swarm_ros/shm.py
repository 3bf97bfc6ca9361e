"""Fast DDS shared-memory files of a run: clean the ones of its own domain, and see when one is deleted in use.

Why this exists (issue 12, the step-0 stall). With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
rmw_fastrtps (Jazzy) gives every participant Fast DDS's shared-memory transport, and peers on one
host then talk only through it. Every participant listens on *ports*: files
``/dev/shm/fastrtps_port<P>`` (plus ``_el`` / ``_sl`` lock files and a ``sem.fastrtps_port<P>_mutex``).
A writer opens the reader's port by *name* when it first sends to it. So when a listening port's
file is unlinked while its owner runs, the owner keeps waiting on the old, now nameless segment,
and every peer that opens the port afterwards creates a new file of that name and writes there:
the owner still appears in the graph and its own messages go out, yet it never receives another
sample from those peers. That is exactly the stall seen twice (robot_5, robot_3: "up", its
publishers seen and matched, zero samples taken, not even the latched map);
``test/test_shm.py`` reproduces the mechanism with two real processes. What unlinked the file, seen
once in a soak with Fast DDS's warnings on (the launcher turns them on): another participant of the
same run, created at the same moment, logged ``Port 15917 Zombie. Reset the port`` for robot_3's live
port; Fast DDS's zombie test takes and removes a port's ``_el`` lock file, and two participants created
at once can leave a live port looking like a zombie. :mod:`swarm_ros.startup_gate` therefore has the
processes create their participants one at a time. Other ways, tried without reproducing the stall:
``fastdds shm clean`` in a tight loop during 80 start-ups, 64 start-ups reusing the ports of SIGKILLed
participants; a 3 s SIGSTOP of a listener recovers (Fast DDS regenerates a port it marked unhealthy).

Hence, for every run:

* :func:`clean_domain_files` replaces a machine-wide ``fastdds shm clean``: it removes only the
  files of the run's *own* domain's port range (no live participant is in that domain: the launcher
  picks a free one), and only those whose locks no process holds. Other runs are never touched.
* :func:`deleted_in_use` reads ``/proc/<pid>/maps``: a Fast DDS segment a process maps whose file
  is gone shows as ``(deleted)``. The launcher checks its nodes while they run and names any such
  port, so the stall, if anything outside the run causes it again, says why.

Port numbers follow the RTPS well-known ports (7400 + 250 * domain + offset, offset < 250; Fast DDS
uses the same numbers for its shared-memory ports). Ports below 7400 (``fastrtps_port7000`` ...,
one per participant on the machine, whatever its domain) and ``fastrtps_<16 hex>`` data segments
are not per domain and are left to Fast DDS, which resets a zombie one itself when it reuses it.
"""
from __future__ import annotations

import errno
import fcntl
import os
import re
from pathlib import Path

SHM_DIR = Path("/dev/shm")
"""Where Fast DDS (Linux, Boost.Interprocess) keeps its shared-memory ports, segments and locks."""

PORT_BASE = 7400
"""RTPS well-known port base PB (DDSI-RTPS 2.x 9.6.1.1)."""

DOMAIN_GAIN = 250
"""RTPS domain id gain DG: the ports of domain d are PB + DG * d + [0, DG)."""

_PORT_FILE = re.compile(r"^(?:sem\.)?fastrtps_port(\d+)(?:_el|_sl|_mutex)?$")
_DELETED_MAP = re.compile(r"\s(/\S*?fastrtps_port\d+) \(deleted\)$")
_OWN_LOCK = re.compile(r"/fastrtps_port(\d+)_[es]l(?: \(deleted\))?$")


def domain_ports(domain: int) -> range:
    """The RTPS (and Fast DDS shared-memory) port numbers of ``domain``: ``[7400 + 250 d, 7650 + 250 d)``."""
    first = PORT_BASE + DOMAIN_GAIN * domain
    return range(first, first + DOMAIN_GAIN)


def lock_held(path: str | Path) -> bool:
    """True when some process holds an flock (shared or exclusive) on ``path``; False if free or gone."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        return exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES)
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def clean_domain_files(domain: int, shm_dir: Path = SHM_DIR) -> list[str]:
    """Remove the Fast DDS port files of ``domain`` that no process holds; returns the removed names.

    A port's files (segment, ``_el``/``_sl`` locks, ``sem.*_mutex``) go together, and only when none
    of its lock files is locked by anyone: a port some process still listens on is kept. Call it
    before the run's first participant starts, for a domain no participant uses.
    """
    ports = domain_ports(domain)
    by_port: dict[int, list[Path]] = {}
    try:
        names = os.listdir(shm_dir)
    except OSError:
        return []
    for name in names:
        m = _PORT_FILE.match(name)
        if m and int(m.group(1)) in ports:
            by_port.setdefault(int(m.group(1)), []).append(shm_dir / name)
    removed: list[str] = []
    for _port, files in sorted(by_port.items()):
        if any(f.name.endswith(("_el", "_sl")) and lock_held(f) for f in files):
            continue
        for f in files:
            try:
                f.unlink()
                removed.append(f.name)
            except FileNotFoundError:
                pass
            except OSError:
                continue
    return removed


def _own_ports(pid: int | str) -> set[str]:
    """Ports ``pid`` listens on: it keeps its own ports' ``_el``/``_sl`` lock files open (a writer only maps a peer's)."""
    found: set[str] = set()
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return found
    for fd in fds:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        m = _OWN_LOCK.search(target)
        if m:
            found.add(m.group(1))
    return found


def deleted_in_use(pid: int | str = "self") -> list[str]:
    """Fast DDS shared-memory *ports* that process ``pid`` listens on but that are no longer in the file system.

    Reads ``/proc/<pid>/maps`` (Linux): a segment it maps whose file is gone shows as ``(deleted)``;
    and ``/proc/<pid>/fd``: only a port whose ``_el``/``_sl`` lock file ``pid`` holds open is its own
    (a participant also maps the ports of the peers it writes to, and a peer's deleted port does not
    make ``pid`` deaf). Returns the sorted base names (``fastrtps_port31663``, ...), empty when there
    are none or the process is gone. Data segments (``fastrtps_<16 hex>``) are not reported: a
    writer's participant removes its segment's file when it ends while its readers still map it, so
    a deleted one is normal (seen in every launcher run).
    """
    try:
        text = Path(f"/proc/{pid}/maps").read_text(errors="replace")
    except OSError:
        return []
    mapped = {Path(m.group(1)).name for line in text.splitlines() if (m := _DELETED_MAP.search(line))}
    if not mapped:
        return []
    own = _own_ports(pid)
    return sorted(name for name in mapped if name.removeprefix("fastrtps_port") in own)


def listening_ports(pid: int | str = "self") -> list[str]:
    """The Fast DDS shared-memory ports process ``pid`` listens on (``fastrtps_port7000``, ...), sorted.

    Its own ports are those whose ``_el`` (unicast) or ``_sl`` (multicast) lock file it keeps open
    (and locked) while it runs; empty when there are none or the process is gone.
    """
    return sorted(f"fastrtps_port{p}" for p in _own_ports(pid))


def describe_deleted(node: str, names: list[str]) -> str:
    """One line naming what a deleted in-use port means for ``node`` and what to do about it."""
    return (f"{node}: its Fast DDS shared-memory file(s) {', '.join(names)} were deleted from /dev/shm while "
            f"{node} was using them; peers that open them afterwards cannot deliver to {node} (it stalls). "
            "Known ways: Fast DDS resetting it as a 'Zombie' while participants are created at the same moment "
            "(see the node logs; swarm_ros.startup_gate serialises creation unless SWARM_DDS_STARTUP_LOCK=off), "
            "rm /dev/shm/... or 'fastdds shm clean' by another process; do not clean /dev/shm while ROS 2 processes run")
