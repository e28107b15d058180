"""The daemon's tick: operator requests are consumed by the tick they arrive in."""

from __future__ import annotations

from lddaemon.daemon.supervisor import Fault, Mode


def test_an_operator_request_in_safe_is_not_kept_and_is_logged(alone, caplog):
    """docs/faults.md, bug 9: START while SAFE is not acted on, not kept for later (a walk
    must not start by itself when the fault clears), and the log says so."""
    daemon = alone.daemon
    daemon.supervisor.force(Mode.SAFE)
    daemon.supervisor.faults.update(Fault.STALE_STATE)
    daemon.requests.start = True
    with caplog.at_level("WARNING", logger="lddaemon"):
        daemon.tick(1_000_000)
    assert "operator start ignored: SAFE" in caplog.text
    assert not daemon.requests.start
