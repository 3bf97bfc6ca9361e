"""Progress: bar on a TTY, rate-limited plain lines otherwise."""

from __future__ import annotations

import io

from swarm_core.progress import Progress


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class TtyStream(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_are_rate_limited_and_phase_changes_shown() -> None:
    clock = FakeClock()
    out = io.StringIO()
    prog = Progress("demo", 100.0, stream=out, clock=clock, plain_interval=5.0)
    assert not prog.is_tty
    for k in range(100):  # 100 updates over 10 s of wall time, one phase change at k = 50
        clock.now = 0.1 * k
        phase = "forming" if k < 50 else "transporting"
        prog.update(sim_time=0.5 * k, phase=phase, distance_to_target=100.0 - k, eta_s=100.0 - k)
    prog.close("arrived")
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    # first update, phase change at k=50 (t=5.0), t=10 s not reached -> pending flushed at close
    assert lines[0].startswith("[demo] t=    0.0 s  forming")
    assert any("transporting" in ln for ln in lines[1:2])
    assert lines[-1] == "[demo] arrived"
    assert len(lines) == 4  # first, phase change, last state at close, final message
    assert "t=   49.5 s" in lines[-2] and "99.0%" in lines[-2]


def test_tty_redraws_one_line_with_bar_and_fields() -> None:
    clock = FakeClock()
    out = TtyStream()
    prog = Progress("run", 50.0, stream=out, clock=clock, tty_interval=0.1, width=10)
    assert prog.is_tty
    prog.update(12.3, "transporting", 25.0, 40.0)
    clock.now = 0.01  # too soon: not drawn
    prog.update(12.4, "transporting", 24.0, 39.0)
    text = out.getvalue()
    assert text.count("\r") == 1
    assert "|#####.....|" in text and "t=   12.3 s" in text and "d=   25.0 m" in text
    assert "ETA   40 s" in text and "50.0%" in text
    clock.now = 1.0
    prog.update(20.0, "transporting", 0.0, 0.0)
    prog.close()
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "|##########|" in text and "100.0%" in text


def test_unknown_eta_percent_clipped_and_monotone() -> None:
    out = io.StringIO()
    clock = FakeClock()
    prog = Progress("x", 10.0, stream=out, clock=clock, plain_interval=0.0)
    prog.update(0.0, "planning", 20.0, None)  # farther than the start: 0 %
    prog.update(1.0, "planning", 5.0, -1.0)
    prog.update(2.0, "planning", 8.0, float("nan"))  # stepped back: percent does not drop
    lines = out.getvalue().splitlines()
    assert "ETA      ?" in lines[0] and "  0.0%" in lines[0]
    assert " 50.0%" in lines[1] and " 50.0%" in lines[2]
    assert "ETA      ?" in lines[2]


def test_zero_total_distance_and_long_eta_format() -> None:
    out = io.StringIO()
    prog = Progress("z", 0.0, stream=out, clock=FakeClock())
    prog.update(0.0, "planning", 3.0, 3725.0)
    prog.close()
    prog.update(1.0, "planning", 3.0, 1.0)  # after close: ignored
    text = out.getvalue()
    assert "1h02m" in text and "0.0%" in text
    assert text.count("\n") == 1


def test_default_stream_is_stderr(capsys) -> None:
    prog = Progress("s", 1.0)
    prog.update(0.0, "planning", 1.0, None)
    prog.close("done")
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "[s] done" in captured.err
