"""Real processes, real time: `sitl-mock` and `offboard run`, then SIGINT mid-flight → Hold, exit 0."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from offboard.daemon.outcome import HandOver, StopCause
from offboard.hil.judge import read_flight
from sitl_mock.testing import free_port

BIN = Path(sys.executable).parent


def _wait_for_line(proc: subprocess.Popen[str], needle: str, timeout_s: float) -> list[str]:
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    os.set_blocking(proc.stdout.fileno(), False)
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line:
            lines.append(line)
            if needle in line:
                return lines
        else:
            time.sleep(0.05)
    raise AssertionError(f"{needle!r} not seen in {timeout_s} s: {lines}")


def test_sigint_mid_flight_hands_over_to_hold_and_exits_0(tmp_path: Path) -> None:
    p_vehicle, p_daemon = free_port(), free_port()
    mock = subprocess.Popen([str(BIN / "sitl-mock"), "--udp-listen", f"127.0.0.1:{p_vehicle}",
                             "--udp-send", f"127.0.0.1:{p_daemon}", "--speedup", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    daemon = None
    try:
        daemon = subprocess.Popen([str(BIN / "offboard"), "run", "--connect", f"udpin:127.0.0.1:{p_daemon}",
                                   "--record", str(tmp_path / "f.mcap")],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        _wait_for_line(mock, "armed", 30.0)
        time.sleep(3.0)  # climbing under the law
        daemon.send_signal(signal.SIGINT)
        out, _ = daemon.communicate(timeout=30)
        assert daemon.returncode == 0, out
        # What the recording says the flight came to (the same typed result as a live one).
        res = read_flight(tmp_path / "f.mcap").result
        assert res.stop.cause is StopCause.SIGNAL and res.handover == HandOver("AUTO.LOITER", confirmed=True)
        assert res.ok
        # The mock saw the switch to Hold while still armed (holding in the air).
        lines = _wait_for_line(mock, "AUTO.LOITER", 10.0)
        assert not any("disarmed" in line for line in lines)
        assert (tmp_path / "f.mcap").stat().st_size > 10_000
        assert "result: ok — stop requested (signal)" in out  # the summary printed for people
    finally:
        for proc in (daemon, mock):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
