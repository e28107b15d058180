"""Process-level helpers for the daemon's integration tests (run inside tools/netns).

* :class:`Proc` - ``python -m lddaemon`` / ``python -m sim_robot`` as a real
  subprocess, its log in a file.
* :class:`Listener` - records LD_STATUS, LD_COMMAND and LD_STATE in a background
  thread, each message stamped with the test's monotonic receive time [ns].
* :class:`NotifyManager` - a bound AF_UNIX datagram socket standing in for
  systemd's ``$NOTIFY_SOCKET``; records every datagram with its receive time.
* :class:`FakeRobot` - publishes valid robot_state_t + mocap_t at 100 Hz (a
  robot that never moves); states can be paused to make the input go stale.

Timing is only ever compared with generous margins: the machine is a noisy
2-core VM, so the tests assert orderings and counts, not milliseconds.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import ldlcm

from lddaemon import protocol, transport

REPO = Path(__file__).resolve().parents[2]
NS = 1_000_000_000
STOP_TIMEOUT_S = 15.0  # a clean exit after SIGTERM takes ~0.1 s; generous for a loaded VM


def wait_until(pred: Callable[[], object], timeout_s: float, what: str, poll_s: float = 0.01):
    """Poll ``pred`` until it returns something truthy (returned) or fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(poll_s)


class Proc:
    """A Python subprocess (``python ARGS...``) started in the repo, output to ``log_path``."""

    def __init__(self, args: list[str], log_path: Path, env: dict[str, str] | None = None):
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 - closed in stop()/kill()
        self.popen = subprocess.Popen([sys.executable, *args], cwd=REPO, stdout=self._log,
                                      stderr=subprocess.STDOUT, env=env)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def send(self, sig: int) -> None:
        self.popen.send_signal(sig)

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace")

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """SIGTERM and wait; returns the exit code (fails if it does not exit in time)."""
        if self.alive():
            self.popen.send_signal(signal.SIGCONT)  # in case a test left it stopped
            self.popen.send_signal(signal.SIGTERM)
        try:
            rc = self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"pid {self.pid} did not exit {timeout_s} s after SIGTERM; "
                                 f"log:\n{self.log_text()[-3000:]}") from None
        self._log.close()
        return rc

    def kill(self) -> None:
        if self.alive():
            self.popen.send_signal(signal.SIGCONT)
            self.popen.kill()
            self.popen.wait(5)
        self._log.close()


def daemon_proc(url: str, log_path: Path, *sets: str, env: dict[str, str] | None = None) -> Proc:
    """``python -m lddaemon --url URL --set ...`` (real time, 100 Hz)."""
    args = ["-m", "lddaemon", "--url", url]
    for s in sets:
        args += ["--set", s]
    return Proc(args, log_path, env=env)


def sim_proc(url: str, log_path: Path, scenario: str = "flat") -> Proc:
    """``python -m sim_robot`` in real time (sim_robot.main.run behind its CLI)."""
    return Proc(["-m", "sim_robot", "--url", url, "--clock", "realtime", "--scenario", scenario],
                log_path)


class Listener:
    """Records the daemon's traffic: ``statuses``, ``commands``, ``states`` as (recv_ns, msg).

    Lists are appended by the drain thread only (list.append is atomic);
    read them through :meth:`snapshot`-style copies (``list(...)``).
    """

    def __init__(self, url: str):
        self.tp = transport.Transport(url)
        self.statuses: list[tuple[int, ldlcm.daemon_status_t]] = []
        self.commands: list[tuple[int, ldlcm.robot_command_t]] = []
        self.states: list[tuple[int, ldlcm.robot_state_t]] = []
        def record(into: list) -> Callable[[object], None]:
            return lambda m: into.append((time.monotonic_ns(), m))

        self.tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t,
                          protocol.validate_daemon_status, on_message=record(self.statuses))
        self.tp.subscribe(transport.CH_COMMAND, ldlcm.robot_command_t,
                          on_message=record(self.commands))
        self.tp.subscribe(transport.CH_STATE, ldlcm.robot_state_t, on_message=record(self.states))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="listener", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.tp.drain(0.02)

    def last_status(self) -> ldlcm.daemon_status_t | None:
        return self.statuses[-1][1] if self.statuses else None

    def wait_status(self, pred: Callable[[ldlcm.daemon_status_t], bool], timeout_s: float,
                    what: str, after: int = 0) -> tuple[int, ldlcm.daemon_status_t]:
        """First (index, status) at index >= ``after`` satisfying ``pred``."""
        def find():
            items = self.statuses
            for i in range(after, len(items)):
                if pred(items[i][1]):
                    return i + 1  # truthy even for index 0
            return None

        i = wait_until(find, timeout_s, what) - 1
        return i, self.statuses[i][1]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.tp.close()


class NotifyManager:
    """What systemd listens on: a bound SOCK_DGRAM socket; ``messages`` = [(recv_ns, text)]."""

    def __init__(self, path: Path):
        self.path = str(path)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(self.path)
        self.sock.settimeout(0.05)
        self.messages: list[tuple[int, str]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="notify", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            self.messages.append((time.monotonic_ns(), data.decode()))

    def env(self, watchdog_usec: int) -> dict[str, str]:
        """Environment for the daemon: NOTIFY_SOCKET and WATCHDOG_USEC (no WATCHDOG_PID)."""
        env = {k: v for k, v in os.environ.items() if k not in ("WATCHDOG_PID", "NOTIFY_SOCKET")}
        env["NOTIFY_SOCKET"] = self.path
        env["WATCHDOG_USEC"] = str(watchdog_usec)
        return env

    def times(self, first_line: str, t0_ns: int = 0, t1_ns: int | None = None) -> list[int]:
        """Receive times [ns] of datagrams whose first line is ``first_line``, in [t0, t1)."""
        return [t for t, m in list(self.messages) if m.split("\n", 1)[0] == first_line
                and t >= t0_ns and (t1_ns is None or t < t1_ns)]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.sock.close()


class FakeRobot:
    """Publishes robot_state_t (zero posture, at rest) and mocap_t (fresh trunk pose) at 100 Hz.

    It never reacts to commands: enough for the daemon to become ready and
    healthy. :attr:`states_on` cleared: nothing is published (stale input).
    """

    PERIOD_NS = 10_000_000
    TRUNK_HEIGHT = 0.2  # [m] p_WB z; any plausible pose will do

    def __init__(self, url: str):
        self.tp = transport.Transport(url)
        self.states_on = threading.Event()
        self.states_on.set()
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake-robot", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        state = protocol.new_state()
        state.battery_voltage = 20.0
        state.cpu_temperature = 45.0
        mocap = protocol.new_mocap()
        mocap.trunk_pos = [0.0, 0.0, self.TRUNK_HEIGHT]
        mocap.trunk_age = 0
        t0 = time.monotonic_ns()
        k = 0
        while not self._stop.is_set():
            k += 1
            deadline = t0 + k * self.PERIOD_NS
            delay = deadline - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / NS)
            if not self.states_on.is_set():
                continue
            now_us = time.monotonic_ns() // 1000
            state.seq, state.utime = self.sent, k * self.PERIOD_NS // 1000
            mocap.seq = mocap.frame_number = self.sent
            mocap.utime = mocap.capture_utime = now_us
            self.tp.publish(transport.CH_STATE, state)
            self.tp.publish(transport.CH_MOCAP, mocap)
            self.sent += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.tp.close()
