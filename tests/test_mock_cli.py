"""``sitl-mock``: prints mode/arming lines, ends cleanly (exit 0) on SIGTERM, explains config errors."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from sitl_mock.cli import main
from sitl_mock.testing import free_port


def test_cli_runs_prints_and_stops_cleanly_on_sigterm() -> None:
    listen, send = free_port(), free_port()
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock.cli", "--udp-listen", f"127.0.0.1:{listen}",
                             "--udp-send", f"127.0.0.1:{send}", "--speedup", "5"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        banner = proc.stdout.readline()
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert first.split()[1:] == ["mode", "AUTO.LOITER"]
    assert f"udp listen 127.0.0.1:{listen}" in banner and "speedup 5" in banner
    assert "stopped at t =" in out


def test_cli_config_errors_exit_2(capsys) -> None:
    assert main(["--set", "px4.params.COM_OF_LOS_T=1"]) == 2
    assert "did you mean 'COM_OF_LOSS_T'" in capsys.readouterr().err
    assert main(["--udp-listen", "nonsense"]) == 2
