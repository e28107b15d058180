"""Process-level helpers for the daemon's integration tests (run inside tools/netns).

The process rig itself lives in :mod:`lddaemon.harness.rig` (shared with
``tools/fault_campaign.py``) and is re-exported here:

* ``Proc``, ``daemon_proc``, ``sim_proc`` - the two programs as real subprocesses;
* ``Listener`` - LD_STATUS / LD_COMMAND / LD_STATE / SIM_TRUTH recorded with receive times;
* ``Rig`` / ``RigOptions`` - simulator + daemon (+ ``LinkRelay``) started with the robot balancing;
* ``malformed_packet``, ``status_line``, ``fault_lines``, ``is_hold_command``, ``wait_until``.

Test-only helpers defined here:

* :class:`NotifyManager` - a bound AF_UNIX datagram socket standing in for
  systemd's ``$NOTIFY_SOCKET``; records every datagram with its receive time.
* :class:`FakeRobot` - publishes valid robot_state_t + mocap_t at 100 Hz (a
  robot that never moves); states can be paused to make the input go stale.
* :func:`assert_fault_edges_logged_once` - every fault edge in the status
  stream has exactly one log line.

Timing is only ever compared with generous margins: the machine is a noisy
2-core VM, so the tests assert orderings and counts, not milliseconds.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from pathlib import Path

from lddaemon.core import protocol, transport
from lddaemon.daemon.fault_log import QUIET_FAULTS
from lddaemon.daemon.supervisor import Fault, fault_names
from lddaemon.harness.rig import (  # noqa: F401 - re-exported for the tests
    MALFORMED_KINDS,
    NS,
    REPO,
    STOP_TIMEOUT_S,
    LinkRelay,
    Listener,
    Proc,
    Rig,
    RigOptions,
    daemon_proc,
    fault_lines,
    is_hold_command,
    malformed_packet,
    sim_proc,
    status_line,
    tick_rate_hz,
    wait_until,
)


def assert_fault_edges_logged_once(statuses: list, log: str, logs: str = "") -> dict[str, int]:
    """Every fault start and clear in ``statuses`` ((recv_ns, daemon_status_t) of one daemon
    run, complete) is logged exactly once in ``log`` (issue 7); the daemon's QUIET_FAULTS
    at least their first start and at most every one.

    Call after the daemon has exited, so that its log and the statuses are
    complete. Returns the number of starts per fault name.
    """
    ticks = [st.tick for _, st in statuses]
    assert ticks == list(range(1, len(ticks) + 1)), "statuses missing: cannot compare"
    starts = {}
    prev = 0
    edges = {f: [0, 0] for f in Fault}
    for _, st in statuses:
        assert st.fault_names == fault_names(st.faults)  # each fault shows by bit and by name
        for f in Fault:
            edges[f][0] += bool(st.faults & f and not prev & f)
            edges[f][1] += bool(prev & f and not st.faults & f)
        prev = st.faults
    for f, (started, cleared) in edges.items():
        if f & QUIET_FAULTS:  # at most one logged start per FAULT_LOG_REPEAT_S, the first always
            assert min(started, 1) <= len(fault_lines(log, "started", f.name)) <= started, (f.name, logs)
        else:
            assert len(fault_lines(log, "started", f.name)) == started, (f.name, logs)
            assert len(fault_lines(log, "cleared", f.name)) == cleared, (f.name, logs)
        starts[f.name] = started
    return starts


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
    healthy. :meth:`pause`: nothing is published from its return on (stale input) until
    :meth:`resume`.
    """

    PERIOD_NS = 10_000_000
    TRUNK_HEIGHT = 0.2  # [m] p_WB z; any plausible pose will do

    def __init__(self, url: str):
        self.tp = transport.Transport(url)
        self.states_on = threading.Event()
        self.states_on.set()
        # Held from the check of states_on to the end of the publish: a state checked before
        # pause() but published after it (the thread preempted between the two on a loaded
        # machine) made a stale-input test see a fresh state (CI, session 11).
        self._publishing = threading.Lock()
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
            with self._publishing:
                if not self.states_on.is_set():
                    continue
                now_us = time.monotonic_ns() // 1000
                state.seq, state.utime = self.sent, k * self.PERIOD_NS // 1000
                mocap.seq = mocap.frame_number = self.sent
                mocap.utime = mocap.capture_utime = now_us
                self.tp.publish(transport.CH_STATE, state)
                self.tp.publish(transport.CH_MOCAP, mocap)
                self.sent += 1

    def pause(self) -> None:
        """No state or pose is published after this returns (until :meth:`resume`)."""
        with self._publishing:
            self.states_on.clear()

    def resume(self) -> None:
        self.states_on.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.tp.close()
