"""A minimal host: answers every robot_state_t with a posture-holding PD command.

Used by tests and ``tools/bench_sim.py`` (it is not the controller). The
command is a pure function of the state (its utime and seq), so lockstep runs
with it are bit-reproducible.
"""

from __future__ import annotations

import threading

import numpy as np
from ldlcm import robot_state_t

from lddaemon.core.transport import CH_COMMAND, CH_STATE, Transport

from .protocol import command_to_msg
from .servo import pd_hold


class PostureClient:
    """Subscribe LD_STATE; for each new state publish PD to ``q_hold`` (12,) [rad].

    ``states`` keeps every received state (encoded bytes) if ``record``;
    ``stop_after`` states: stop answering (to test the watchdog).
    """

    def __init__(self, url: str, q_hold: np.ndarray, k: float, b: float, record: bool = False):
        self.transport = Transport(url)
        self.inbox = self.transport.subscribe(CH_STATE, robot_state_t)
        self.cmd = pd_hold(q_hold, k, b)
        # The command message is built once and only its header changes per
        # state (``cmd`` is fixed after construction; ``reenable`` may change).
        self._msg = command_to_msg(self.cmd, 0, 0)
        self.record = record
        self.states: list[bytes] = []
        self.last: robot_state_t | None = None
        self.seq = 0
        self.answer = True
        self.reenable = False

    def step(self, timeout_s: float = 0.05) -> robot_state_t | None:
        """Wait for a new state, answer it; returns the state (None on timeout)."""
        if not self.transport.wait_for(self.inbox, timeout_s):
            return None
        st = self.inbox.take()
        self.last = st
        if self.record:
            self.states.append(st.encode())
        if self.answer:
            self.cmd.reenable = self.reenable
            m = self._msg
            # utime: the state's own clock, so the command bytes are deterministic
            m.utime, m.seq, m.state_seq, m.state_utime = st.utime, self.seq, st.seq, st.utime
            m.reenable = int(self.reenable)
            self.transport.publish(CH_COMMAND, m)
            self.seq += 1
        return st

    def run(self, stop: threading.Event, until_utime: int | None = None) -> None:
        while not stop.is_set():
            st = self.step()
            if st is not None and until_utime is not None and st.utime >= until_utime:
                return

    def close(self) -> None:
        self.transport.close()
