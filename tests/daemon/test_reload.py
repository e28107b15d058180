"""SIGHUP reloads gains and planner parameters at the next tick; a bad file is refused.

The daemon runs as a real process on memq:// (no robot needed: it keeps
ticking while it waits for one), with a daemon config file of its own so the
test can break it on disk between two SIGHUPs. SIGTERM then exits cleanly.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

from lddaemon.core.robot import CONFIG_DIR

START_TIMEOUT_S = 20.0  # imports of Pinocchio and MuJoCo on a loaded 2-core machine


def _wait_for(proc: subprocess.Popen, text: str, timeout_s: float) -> list[str]:
    lines, deadline = [], time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return lines
    raise AssertionError(f"{text!r} not logged; got:\n{''.join(lines)}")


def test_sighup_reloads_and_sigterm_stops(tmp_path):
    daemon_yaml = tmp_path / "daemon.yaml"
    shutil.copy(CONFIG_DIR / "daemon.yaml", daemon_yaml)
    proc = subprocess.Popen([sys.executable, "-m", "lddaemon", "--config", str(daemon_yaml),
                             "--url", "memq://"], stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(proc, "lddaemon running", START_TIMEOUT_S)
        proc.send_signal(signal.SIGHUP)
        _wait_for(proc, "reloaded controller and planner parameters", 5.0)
        daemon_yaml.write_text(daemon_yaml.read_text().replace("period_s: 0.01", "period_s: fast"))
        proc.send_signal(signal.SIGHUP)
        refused = _wait_for(proc, "reload refused", 5.0)[-1]
        assert "daemon.yaml" in refused and "period_s" in refused  # names the file and the key
        assert proc.poll() is None, "a bad file on reload must not stop the daemon"
        proc.send_signal(signal.SIGTERM)
        lines = _wait_for(proc, "safe command published", 5.0)
        assert proc.wait(timeout=5) == 0, "".join(lines)
    finally:
        if proc.poll() is None:
            proc.kill()
