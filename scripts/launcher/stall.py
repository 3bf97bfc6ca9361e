"""What a stalled node's log says about its wait, repeated on the launcher's stderr: a CI run keeps only that."""

from __future__ import annotations

import os
from pathlib import Path

#: Log lines of a stalled node repeated on the launcher's stderr (its own account of the wait, its warnings).
STALL_LINES = 6


def stall_lines(log_path: Path, keep: int = STALL_LINES) -> list[str]:
    """What a stalled node's log says about its wait, for the launcher's stderr (a CI run keeps only that): its
    last "not done after" line (what it waits for and what it has taken) after its last other ROS log lines
    (rejected plans, a role that ended, the re-sync after a freeze), oldest first; Fast DDS lines are left out.
    Empty when the log cannot be read."""
    try:
        with open(log_path, "rb") as fh:
            fh.seek(max(0, fh.seek(0, os.SEEK_END) - 256 * 1024))
            lines = fh.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return []
    ros = [ln.strip() for ln in lines if ln.startswith(("[INFO]", "[WARN]", "[ERROR]"))]
    waits = [ln for ln in ros if "not done after" in ln]
    notes = [ln for ln in ros if "not done after" not in ln][-(keep - 1):]
    return notes + waits[-1:]
