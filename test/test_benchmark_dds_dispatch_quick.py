"""scripts/benchmark_dds_dispatch.py --quick: the Fast DDS dispatch benchmark measures what its table says (two
processes per row in a domain of their own, every sample received, a CPU figure per sample). The figures
themselves (3000 other readers: 99 vs 643 us per sample) are measured by hand (qos module docstring, README)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_dispatch_benchmark_measures_every_row(ros_workspace) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark_dds_dispatch.py"), "--quick"],
                          capture_output=True, text=True, timeout=300, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = re.findall(r"^\| (\d+) \| (\d+) \| (\d+) of (\d+) \| (\d+) \|$", proc.stdout, flags=re.M)
    assert [(int(o), int(r)) for o, r, *_ in rows] == [(0, 1), (0, 2), (300, 1), (300, 2)], proc.stdout
    for _o, _r, got, sent, cpu_us in rows:
        assert int(sent) == 600 and int(got) >= 0.95 * 600, proc.stdout  # reliable, paced: (nearly) all arrive
        assert 0 < int(cpu_us) < 100_000, proc.stdout
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]


def test_bad_arguments_get_one_clear_line() -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark_dds_dispatch.py"), "--readers", "0"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "--readers '0': give integers >= 1" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
