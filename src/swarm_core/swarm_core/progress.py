"""Mission progress display: a one-line bar on a terminal, plain lines otherwise (CI, pipes).

Used by the headless runner (``scripts/simulate.py``) and the launcher (``scripts/launch_swarm.py``).
Times are sim seconds except the wall-clock rate limits. ROS-free.

On a TTY the bar is redrawn in place with ``\\r`` at most every ``tty_interval`` wall seconds::

    [run 10 agents] |#######.......|  48.2%  t=  55.3 s  transporting  d=  52.1 m  ETA   60 s

When the stream is not a TTY, one plain line is written at most every ``plain_interval`` wall
seconds, and always when the phase changes, so a CI log shows the mission without flooding.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Callable, TextIO


def _format_eta(eta_s: float | None) -> str:
    """``eta_s`` (sim seconds) as a short string; unknown or negative -> ``"?"``."""
    if eta_s is None or not math.isfinite(eta_s) or eta_s < 0.0:
        return "?"
    if eta_s < 100.0:
        return f"{eta_s:.0f} s"
    minutes, seconds = divmod(int(round(eta_s)), 60)
    if minutes < 60:
        return f"{minutes}m{seconds:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class Progress:
    """Progress of one mission towards its target.

    ``total_distance`` (m) is the start-to-target distance; percent done is
    ``1 - distance_to_target / total_distance``, clipped to 0..100 and never decreasing (the swarm
    may step away from the target while it follows a wall). ``stream`` defaults to ``sys.stderr``
    so it does not mix with a program's machine-readable stdout.
    """

    def __init__(
        self,
        label: str,
        total_distance: float,
        stream: TextIO | None = None,
        *,
        width: int = 24,
        tty_interval: float = 0.1,
        plain_interval: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
        is_tty: bool | None = None,
    ) -> None:
        self.label = label
        self.total_distance = float(total_distance) if math.isfinite(total_distance) else 0.0
        self.stream: TextIO = stream if stream is not None else sys.stderr
        self.width = max(int(width), 4)
        self.tty_interval = float(tty_interval)
        self.plain_interval = float(plain_interval)
        self._clock = clock
        if is_tty is None:
            isatty = getattr(self.stream, "isatty", None)
            try:
                is_tty = bool(isatty()) if callable(isatty) else False
            except (ValueError, OSError):
                is_tty = False
        self.is_tty = is_tty
        self._last_emit: float | None = None
        self._last_phase: str | None = None
        self._last_line_len = 0
        self._best_fraction = 0.0
        self._pending: str | None = None
        self._closed = False
        self.lines_written = 0

    def fraction(self, distance_to_target: float) -> float:
        """Share of the start-to-target distance covered, 0..1, never decreasing."""
        if self.total_distance > 0.0 and math.isfinite(distance_to_target):
            frac = 1.0 - distance_to_target / self.total_distance
        else:
            frac = 0.0
        frac = min(max(frac, 0.0), 1.0)
        self._best_fraction = max(self._best_fraction, frac)
        return self._best_fraction

    def _render(self, sim_time: float, phase: str, distance_to_target: float, eta_s: float | None) -> str:
        frac = self.fraction(distance_to_target)
        dist = f"{distance_to_target:7.1f} m" if math.isfinite(distance_to_target) else "      ? m"
        text = (
            f"t={sim_time:7.1f} s  {phase:<12s}  d={dist}  ETA {_format_eta(eta_s):>6s}  {100.0 * frac:5.1f}%"
        )
        if self.is_tty:
            filled = int(round(frac * self.width))
            bar = "#" * filled + "." * (self.width - filled)
            return f"[{self.label}] |{bar}| {text}"
        return f"[{self.label}] {text}"

    def _write_tty(self, line: str) -> None:
        pad = " " * max(self._last_line_len - len(line), 0)
        self.stream.write("\r" + line + pad)
        self.stream.flush()
        self._last_line_len = len(line)

    def _write_plain(self, line: str) -> None:
        self.stream.write(line + "\n")
        self.stream.flush()
        self.lines_written += 1

    def update(self, sim_time: float, phase: str, distance_to_target: float, eta_s: float | None) -> None:
        """Report the state at sim time ``sim_time`` (s); redraws only when the rate limit allows.

        ``distance_to_target`` in metres, ``eta_s`` in sim seconds (``None`` or negative: unknown).
        A phase change is always shown at once.
        """
        if self._closed:
            return
        now = self._clock()
        interval = self.tty_interval if self.is_tty else self.plain_interval
        phase_changed = phase != self._last_phase
        due = self._last_emit is None or (now - self._last_emit) >= interval
        line = self._render(float(sim_time), str(phase), float(distance_to_target), eta_s)
        if not (due or phase_changed):
            self._pending = line
            return
        self._last_emit = now
        self._last_phase = phase
        self._pending = None
        if self.is_tty:
            self._write_tty(line)
        else:
            self._write_plain(line)

    def close(self, final_message: str | None = None) -> None:
        """End the display: flush the last state, end the bar's line, print ``final_message``."""
        if self._closed:
            return
        self._closed = True
        if self.is_tty:
            if self._pending is not None:
                self._write_tty(self._pending)
            if self._last_line_len:
                self.stream.write("\n")
        elif self._pending is not None:
            self._write_plain(self._pending)
        self._pending = None
        if final_message:
            self.stream.write(f"[{self.label}] {final_message}\n")
        self.stream.flush()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
