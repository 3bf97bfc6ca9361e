"""Run by test_shm_race.py inside a private /dev/shm: one participant frozen half-way through creating a port.

Usage (as root, in a mount namespace of its own with a tmpfs on /dev/shm; the test does that with
``unshare -m``)::

    python shm_race_driver.py SHIM_SO WORKDIR OUT_JSON

The environment says the rest: ``ROS_DOMAIN_ID`` and discovery range, and ``SWARM_DDS_STARTUP_LOCK``
(a path for the start-up gate, or ``off``). Three steps:

1. The *victim* V, a node built the project's way (``node_common.init_ros``, then
   ``startup_gate.release`` once it exists), starts with the flock shim preloaded: it stops inside
   Fast DDS's creation of its shared-memory port 7000, holding that port's named mutex, after the
   segment exists and before its ``_el`` lock file is locked (``shm_race_hold_flock.c``).
2. The *other* node W starts, and so does its participant. Without the gate W reaches port 7000,
   waits Fast DDS's 2 s for the mutex, breaks it, finds the unlocked ``_el`` and logs ``Port 7000
   Zombie. Reset the port``, deleting V's live port. With the gate W waits for V instead (the driver
   checks that W is waiting at the gate, then holds V 3 s more, past Fast DDS's 2 s).
3. V goes on; the driver waits for both nodes to be up, then stops them, and writes what it saw to
   ``OUT_JSON``: the reset lines, the deleted ports each process still mapped
   (:func:`swarm_ros.shm.deleted_in_use`, the stall's signature), each node's ``Failed to remove``
   lines (logged when a port is closed, so at the stop), and whether W was built while V was
   still frozen.

Every process started here is ended by its PID before the driver exits (SIGTERM, then SIGKILL).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from swarm_ros import shm

_PEER = r"""
import sys
import rclpy
from std_msgs.msg import String
from swarm_ros import node_common, startup_gate
stop = node_common.init_ros()
node = rclpy.create_node(sys.argv[1])
node.create_subscription(String, "/shm_race", lambda m: None, 10)
node.create_publisher(String, "/shm_race", 10)
startup_gate.release()
print("up", flush=True)
while not stop.requested:
    rclpy.spin_once(node, timeout_sec=0.1)
node.destroy_node()
rclpy.try_shutdown()
"""


class Peer:
    """A ``python -c _PEER name`` child; its output lines collected by a reader thread."""

    def __init__(self, name: str, env: dict[str, str]) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", _PEER, name], env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True)
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def has(self, text: str) -> bool:
        return any(text in x for x in list(self.lines))

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


def _until(pred, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def _opened(pid: int, path: str) -> bool:
    """True when process ``pid`` has ``path`` open (W waiting at the start-up gate)."""
    try:
        return any(os.readlink(f"/proc/{pid}/fd/{fd}") == path for fd in os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return False


def main(argv: list[str]) -> int:
    shim, work, out = argv
    work_dir = Path(work)
    (work_dir / "go").unlink(missing_ok=True)
    (work_dir / "reached").unlink(missing_ok=True)
    env = dict(os.environ, SWARM_DDS_WARNINGS="1", PYTHONUNBUFFERED="1")
    gate = env.get("SWARM_DDS_STARTUP_LOCK", "")
    v_env = dict(env, LD_PRELOAD=shim, SHIM_DIR=work, SHIM_PORT="7000", SHIM_NTH="2")
    result: dict[str, object] = {"gate": gate}
    v = Peer("race_victim", v_env)
    w: Peer | None = None
    try:
        if not _until(lambda: (work_dir / "reached").exists(), 60):
            result["error"] = "the victim never reached port 7000's lock: " + " | ".join(v.lines[-5:])
            return 0
        result["held"] = (work_dir / "reached").read_text().strip()
        w = Peer("race_other", env)
        if gate.lower() == "off":
            result["reset_seen_while_held"] = _until(lambda: w.has("Zombie"), 30)
            _until(lambda: w.has("up"), 30)  # W's build finishes while V is still frozen
        else:
            result["waited_at_gate"] = _until(lambda: _opened(w.proc.pid, gate), 60)
            _until(lambda: w.has("up"), 3.0)  # watch W for 3 s, past Fast DDS's 2 s mutex timeout
        result["other_up_while_held"] = w.has("up")
        (work_dir / "go").touch()
        result["both_up"] = _until(lambda: v.has("up") and w.has("up"), 60)
        result["victim_deleted"] = shm.deleted_in_use(v.proc.pid)
        result["other_deleted"] = shm.deleted_in_use(w.proc.pid)
        return 0
    finally:
        (work_dir / "go").touch()
        for p in (w, v):
            if p is not None:
                p.stop()
        # after the stop: a port's owner logs the failed removal of its _el file when it closes the port
        logs = {"victim": v.lines, "other": w.lines if w is not None else []}
        result["zombie_lines"] = [x for lines in logs.values() for x in lines if "Zombie" in x]
        result["failed_removals"] = {k: [x for x in lines if "Failed to remove" in x] for k, lines in logs.items()}
        result["victim_log"] = v.lines[-20:]
        Path(out).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
