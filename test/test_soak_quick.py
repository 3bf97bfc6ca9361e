"""scripts/soak.py --quick: three launcher runs (agent groups on a loaded machine, SIGINT, SIGTERM on a
loaded machine); each must end as it should (exit 0/1, or 130 when stopped) with a consistent bag and
every node reaching step 0. The 100-run soak is run by hand (issue 12)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_soak_passes(tmp_path, ros_workspace) -> None:
    out = tmp_path / "soak"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "soak.py"), "--quick", "--out", str(out),
                           "--timeout", "300"], capture_output=True, text=True, timeout=900,
                          env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = json.loads((out / "soak.json").read_text())
    assert len(rows) == 3
    assert [r["exit"] for r in rows[1:]] == [130, 130]
    assert all(r["bag_consistent"] and not r["startup_stall"] for r in rows)
    assert "| runs | arrived |" in proc.stdout
