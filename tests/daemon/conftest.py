"""A daemon alone over memq://, fed robot states by hand (no simulator)."""

from __future__ import annotations

import pytest
from ldlcm import daemon_status_t

from lddaemon.core import transport
from lddaemon.daemon import app, rate
from lddaemon.daemon.config import load_configs
from lddaemon.harness.lockstep import no_wait


class DaemonAlone:
    """A daemon over memq:// fed robot states by hand, one tick per state."""

    def __init__(self):
        self.tp = transport.Transport("memq://")
        self.status = self.tp.subscribe(transport.CH_STATUS, daemon_status_t)
        self.daemon = app.Daemon(load_configs("daemon"), self.tp)
        self.pacer = rate.LockstepPacer(self.daemon.state_in, 10_000_000, timeout_s=0.0)

    def status_after(self, state) -> daemon_status_t:
        """Deliver ``state``, run the tick it starts, return the daemon's status."""
        self.tp.publish(transport.CH_STATE, state)
        self.tp.drain(0.0)
        self.daemon.step(self.pacer, no_wait)
        self.tp.drain(0.0)
        return self.status.take()

    def close(self) -> None:
        self.daemon.close()
        self.tp.close()


@pytest.fixture
def alone():
    d = DaemonAlone()
    yield d
    d.close()
