"""Issue 12's trigger, made deterministic: a participant slow half-way through creating a shared-memory port.

What the two soak stalls logged (see ``swarm_ros.startup_gate``): while the run's processes were
being built, one of them logged ``Port <P> Zombie. Reset the port`` for a live port; its owner
then logged ``Failed to remove .../fastrtps_port<P>_el`` and, mapping a port that no longer had a
name, took nothing from peers that opened the port afterwards (``test_shm.py`` shows that last
step). Read in Fast DDS 2.14.5 (``SharedMemGlobal::open_port_internal``,
``SharedMemSegment::open_or_create_and_lock_named_mutex``): a port is opened or created under a
named mutex, locked with a *2 s timeout*, after which the waiter removes the mutex, makes a new
one and goes on; its zombie test then finds a port whose ``_el`` file exists but is not locked
yet and deletes the port, while its creator is still creating it.

The test (``shm_race_driver.py``, in a private /dev/shm so that no other run is touched) freezes
one node the project's way built (the victim) inside that window with an LD_PRELOAD shim
(``shm_race_hold_flock.c``) and starts a second node:

* gate off (``SWARM_DDS_STARTUP_LOCK=off``, the project before the gate): the second node resets
  the victim's live port, and the victim is left mapping a deleted port, the stall's signature;
  the exact log lines of the soak (``Zombie. Reset`` at the other node, ``Failed to remove ..._el``
  at the victim). This half fails if a Fast DDS release ever stops doing it.
* gate on (the project's default): the second node waits at the start-up gate until the victim is
  built, so nothing is reset and nothing deleted is mapped.

Needs root (a mount namespace), as CI has, and a C compiler for the shim: without either it fails
saying so.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import domain_env, domain_id  # noqa: E402

pytestmark = pytest.mark.usefixtures("ros_workspace")

HERE = Path(__file__).resolve().parent


def _shim(tmp_path: Path) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("test_shm_race needs a C compiler (cc) for its flock shim. Fix: install gcc")
    so = tmp_path / "hold_flock.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-o", str(so), str(HERE / "shm_race_hold_flock.c"), "-ldl"],
                   check=True, capture_output=True, text=True)
    return so


def _race(tmp_path: Path, gate: str, offset: int) -> dict:
    if os.geteuid() != 0:
        pytest.fail("test_shm_race needs root (a mount namespace with its own /dev/shm). Fix: run the suite "
                    "as root (CI does)")
    so = _shim(tmp_path)
    out = tmp_path / "result.json"
    env = domain_env(domain_id(offset))
    env["SWARM_DDS_STARTUP_LOCK"] = "off" if gate == "off" else "/dev/shm/swarm_transport.dds_startup.lock"
    wrapper = 'mount -t tmpfs tmpfs /dev/shm && exec "$0" "$@"'
    proc = subprocess.Popen(["unshare", "-m", "sh", "-c", wrapper, sys.executable, str(HERE / "shm_race_driver.py"),
                             str(so), str(tmp_path), str(out)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        text, _ = proc.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver's own group: it, its two nodes
        proc.communicate()
        pytest.fail("the race driver did not finish in 240 s")
    assert proc.returncode == 0 and out.exists(), f"driver failed (exit {proc.returncode}): {text[-2000:]}"
    res = json.loads(out.read_text())
    assert "error" not in res, res
    assert res["held"].endswith("/fastrtps_port7000_el"), res
    return res


def test_without_the_gate_a_slow_port_creation_gets_its_live_port_reset(tmp_path: Path) -> None:
    res = _race(tmp_path, "off", 64)
    assert res["reset_seen_while_held"] and res["zombie_lines"], (
        "the other node did not reset the frozen node's port: Fast DDS no longer breaks a port's mutex "
        f"after 2 s and resets the port (a newer release?); re-read issue 12: {res}")
    assert res["other_up_while_held"], res
    assert res["victim_deleted"] == ["fastrtps_port7000"], res
    assert any("fastrtps_port7000_el" in x for x in res["failed_removals"]["victim"]), res


def test_with_the_gate_the_other_node_waits_and_nothing_is_reset(tmp_path: Path) -> None:
    res = _race(tmp_path, "on", 65)
    assert res["waited_at_gate"], f"the other node never reached the start-up gate: {res}"
    assert not res["other_up_while_held"], f"the other node was built while the victim was frozen: {res}"
    assert res["both_up"], res
    assert res["zombie_lines"] == [], res
    assert res["victim_deleted"] == [] and res["other_deleted"] == [], res
    assert res["failed_removals"] == {"victim": [], "other": []}, res
