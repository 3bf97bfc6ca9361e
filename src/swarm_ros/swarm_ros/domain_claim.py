"""A ROS domain id claimed by one run on this machine, so that two runs started together never share it.

Why. The launcher picks a free ``ROS_DOMAIN_ID`` for each run by checking that no participant holds
the domain's first unicast port; its nodes only take that port seconds later, so two launchers (a
soak and a test, two engineers' runs) starting within those seconds could pick the same domain and
see each other's nodes. A claim closes that window: an exclusive ``flock`` on
``/dev/shm/swarm_transport.domain<d>.lock``, taken without waiting and held by the launcher until it
exits (the kernel drops it if the launcher dies). :func:`claim` either gets it or says the domain is
taken; :func:`claimed` tells whether anyone holds it.
"""

from __future__ import annotations

import fcntl
import os

from swarm_ros import shm

__all__ = ["LOCK_DIR", "claim", "claimed", "lock_path"]

#: Where the claim files live (beside Fast DDS's own files, whose domains they name).
LOCK_DIR = "/dev/shm"

_held: dict[str, int] = {}  # claim file -> the descriptor holding its lock


def lock_path(domain: int, lock_dir: str = LOCK_DIR) -> str:
    """The claim file of ``domain``."""
    return os.path.join(lock_dir, f"swarm_transport.domain{int(domain)}.lock")


def claim(domain: int, lock_dir: str = LOCK_DIR) -> bool:
    """Claim ``domain`` for the rest of this process's life; False when another process holds it.

    True as well when this process already holds it, or when the claim file cannot be made at all
    (no /dev/shm: nothing to coordinate with).
    """
    path = lock_path(domain, lock_dir)
    if path in _held:
        return True
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return False
    _held[path] = fd
    return True


def claimed(domain: int, lock_dir: str = LOCK_DIR) -> bool:
    """True while some process (this one included) holds ``domain``'s claim."""
    path = lock_path(domain, lock_dir)
    return path in _held or shm.lock_held(path)
