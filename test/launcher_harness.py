"""Starting and ending the launcher (scripts/launch_swarm.py) as a test's child, without rclpy.

The end-to-end tests (``test_ros_e2e``, ``test_ros_hosts``, ``test_ros_launcher``,
``test_ros_standalone``) run the launcher in its own session and check afterwards that every
process it started is gone; these helpers are that shared part.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO, Any, Callable

ROOT = Path(__file__).resolve().parents[1]
LAUNCHER = ROOT / "scripts" / "launch_swarm.py"


def launcher_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this process's environment) with localhost-only discovery, unbuffered output
    and ``src/swarm_core`` first on ``PYTHONPATH``."""
    env = dict(os.environ if base is None else base, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = str(ROOT / "src" / "swarm_core") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def start_launcher(args: list[str], stderr_path: Path, env: dict[str, str] | None = None,
                   script: Path = LAUNCHER) -> tuple[subprocess.Popen, IO[bytes]]:
    """``script --no-progress args`` in a new session, stderr to ``stderr_path``; (process, stderr file)."""
    err = open(stderr_path, "wb")  # noqa: SIM115 - the caller closes it after the run
    proc = subprocess.Popen([sys.executable, str(script), "--no-progress", *args], env=launcher_env(env),
                            stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)
    return proc, err


def kill_group(proc: subprocess.Popen) -> None:
    """Test clean-up: SIGKILL the launcher's process group (its PID) if it still runs, and reap it."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


def finish_launcher(proc: subprocess.Popen, err: IO[bytes], stderr_path: Path, timeout: float = 900) -> tuple[int, str]:
    """Wait up to ``timeout`` s for the launcher ``proc`` of :func:`start_launcher`, then clean up (:func:`kill_group`,
    close ``err``); (its exit code, its stderr text). Fails when a node it started is still alive."""
    try:
        code = proc.wait(timeout=timeout)
    finally:
        kill_group(proc)
        err.close()
    text = stderr_path.read_text(errors="replace")
    assert not [p for p in child_pids(text) + restarted_pids(text) if pid_alive(p)], "child processes left behind"
    return code, text


def wait_for(cond: Callable[[], Any], timeout: float, what: str) -> Any:
    """Poll ``cond`` every 0.05 s until it returns something truthy (returned), or fail after ``timeout`` s
    naming ``what``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def launcher_text_with_pids(stderr_path: Path, timeout: float = 240) -> str:
    """The launcher's stderr text once it holds the "(PIDs ...)" line of the children it started."""
    return wait_for(lambda: (t := stderr_path.read_text(errors="replace")) and "(PIDs " in t and t, timeout,
                    "the launcher's PID line")


def child_pids(stderr_text: str) -> list[int]:
    """The node PIDs the launcher printed ("(PIDs 1, 2, ...)") in its stderr."""
    m = re.search(r"\(PIDs ([0-9, ]+)\)", stderr_text)
    return [int(x) for x in m.group(1).split(",")] if m else []


def restarted_pids(stderr_text: str) -> list[int]:
    """The PIDs of the nodes the launcher restarted before the start ("(PID 1 -> PID 2, restart ...")."""
    return [int(x) for x in re.findall(r"-> PID (\d+), restart", stderr_text)]


def pid_alive(pid: int) -> bool:
    """True while ``pid`` runs; a zombie (exited, not yet reaped) counts as dead."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except (OSError, IndexError):
        return False


def experiment_ros(args: list[str], out: Path, domain: int, timeout: float = 900) -> tuple[str, dict]:
    """``scripts/experiment.py --ros ARGS --out OUT --domain-id DOMAIN`` in its own session (cleaned up by
    :func:`kill_group`); (its stdout, its one ``ros_check.json`` row). Fails unless it exited 0 with one
    run in which headless and ROS agree (same outcome, total time within 1e-9 s)."""
    import json  # noqa: PLC0415

    cmd = [sys.executable, str(ROOT / "scripts" / "experiment.py"), "--ros", *args, "--out", str(out),
           "--domain-id", str(domain)]
    proc = subprocess.Popen(cmd, env=launcher_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    finally:
        kill_group(proc)
    assert proc.returncode == 0, stderr[-3000:]
    rows = json.loads((out / "ros_check.json").read_text())
    assert len(rows) == 1 and rows[0]["agree"] is True, rows
    r = rows[0]
    assert r["headless_outcome"] == r["ros_outcome"] == "arrived" and r["abs_diff_total_s"] <= 1e-9
    assert r["launcher_exit"] == 0 and "1/1 agree" in stdout
    return stdout, r
