"""scripts/realtime_sweep.py --quick: the full ROS system in real time (rate 2) on a machine with one core
kept busy by a spinning process (issue 7 part 3): the short open-ground mission (N = 4) arrives with the
object intact, the robots ran on command trajectories (world_sim's figures are read back), and the
spinner is gone afterwards. The N = 10 narrow_corners sweep over rates and loads is run by hand
(README "Real time: how fast, under what load")."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_realtime_run_on_a_loaded_machine_arrives_intact(tmp_path, ros_workspace) -> None:
    out = tmp_path / "rt"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "realtime_sweep.py"), "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=420, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    rows = json.loads((out / "realtime_sweep.json").read_text())["rows"]
    assert len(rows) == 1, proc.stdout[-3000:] + proc.stderr[-3000:]
    row = rows[0]
    assert row["load"] == "busy" and row["rate"] == 2.0 and "load average" in row["uptime_before"]
    assert proc.returncode == 0 and row["intact"], f"{row['failure_reason']}\n{proc.stdout[-3000:]}"
    assert row["max_support_offset_mm"] is not None and row["max_support_offset_mm"] < 10.0  # pad_tol
    assert row["fresh"] > 0 and row["predicted"] is not None  # world_sim followed trajectories
    assert "| rate | load | runs | arrived | broken |" in proc.stdout
    assert row["busy_pid"] and not Path(f"/proc/{row['busy_pid']}").exists()  # the spinner was ended by its PID
