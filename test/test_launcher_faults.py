"""``--fault`` on the command lines (one clear line, exit 2) and the launcher's FaultInjector, which really
signals a process: SIGKILL waits for it to end, SIGSTOP until the kernel shows it stopped, SIGCONT at the
freeze's end step; each fault is confirmed once."""

from __future__ import annotations

import json
import subprocess
import sys

from launcher_harness import ROOT, LAUNCHER, launcher_env, pid_alive

sys.path.insert(0, str(ROOT / "scripts"))

from launcher.faults import FaultInjector, _stopped, child_for  # noqa: E402


class _Child:
    """A launcher Child stand-in around a real process (``sleep``) in its own session."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.proc = subprocess.Popen(["sleep", "60"], start_new_session=True)
        self.pid = self.proc.pid

    def poll(self):
        return self.proc.poll()

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)


def _event(spec: str, node: str, step: int, **extra) -> str:
    kind = spec.split(":", 1)[0]
    return json.dumps({"kind": "fault", "node": node, "step": step, "t_s": step * 0.05,
                       "fault": {"spec": spec, "kind": kind}, **extra})


def test_injector_kills_stops_and_continues_the_named_process_and_confirms_once():
    kids = [_Child("world_sim"), _Child("central"), _Child("robot_0"), _Child("robot_1")]
    confirmed: list[str] = []
    inj = FaultInjector(kids, confirmed.append, lambda _line: None)
    try:
        assert child_for("robot_1", kids) is kids[3] and child_for("robot_7", kids) is None
        inj.on_event(_event("kill:agent=1@3", "robot_1", 60))
        assert kids[3].poll() is not None and confirmed == ["kill:agent=1@3@60"]
        inj.on_event(_event("kill:agent=1@3", "robot_1", 60))  # the latched event again: nothing more
        assert confirmed == ["kill:agent=1@3@60"]
        inj.on_event(_event("freeze:master@4+1", "robot_0", 80, resume_step=100))
        assert _stopped(kids[2].pid) and confirmed[-1] == "freeze:master@4+1@80"
        inj.on_step(99)
        assert _stopped(kids[2].pid)
        inj.on_step(100)
        for _ in range(200):
            if not _stopped(kids[2].pid):
                break
            subprocess.run(["sleep", "0.01"], check=True)
        assert not _stopped(kids[2].pid) and pid_alive(kids[2].pid)
        inj.on_event(_event("kill:master@1", "", 20))  # no master in force: nothing sent, still confirmed
        assert confirmed[-1] == "kill:master@1@20" and kids[0].poll() is None and kids[1].poll() is None
        assert inj.hit == {"robot_1", "robot_0"}
    finally:
        for c in kids:
            c.signal(18)  # SIGCONT, then end it
            c.signal(9)
            c.proc.wait(timeout=10)


def test_bad_faults_are_one_line_and_exit_2():
    env = launcher_env()
    for argv, needle in ((["--fault", "boom:master@3"], "unknown fault kind"),
                         (["--fault", "kill:agent=40@3"], "not one of"),
                         (["--fault", "kill:master@3", "--agents-per-process", "2"], "--agents-per-process 1"),
                         (["--fault", "kill:master@3", "--robots", "standalone"], "world_sim only")):
        r = subprocess.run([sys.executable, str(LAUNCHER), "--no-progress", *argv], env=env, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 2, (argv, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, (argv, r.stderr)
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--scenario", "open_field",
                        "--fault", "freeze:master@3"], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "needs a duration" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_stall_lines_repeat_the_nodes_last_wait_after_its_last_ros_lines_without_fast_dds(tmp_path):
    from launcher.stall import stall_lines

    log = tmp_path / "robot_4.log"
    log.write_text("\n".join([
        "[INFO] [1.0] [robot_4.agent]: agent 4/5 up",
        "\x1b[37;1m2026-12-21 22:45:08.838 [RTPS_TRANSPORT_SHM Warning] Buffer is being invalidated",
        "[INFO] [2.0] [robot_4.agent]: step 411 not done after 5 s: waiting for /swarm/region 12; taken: ...",
        "[WARN] [3.0] [robot_4.agent]: rejected /swarm/region seq 12 from robot_0: unknown_publisher (...)",
        "[INFO] [4.0] [robot_4.agent]: step 411 not done after 10 s: waiting for /swarm/region 12; taken: ...",
        "Thread 0x00007f (most recent call first):",
    ]) + "\n")
    assert stall_lines(log) == [
        "[INFO] [1.0] [robot_4.agent]: agent 4/5 up",
        "[WARN] [3.0] [robot_4.agent]: rejected /swarm/region seq 12 from robot_0: unknown_publisher (...)",
        "[INFO] [4.0] [robot_4.agent]: step 411 not done after 10 s: waiting for /swarm/region 12; taken: ..."]
    assert stall_lines(log, keep=2)[0].startswith("[WARN]")
    assert stall_lines(tmp_path / "absent.log") == []
