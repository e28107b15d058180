"""Fault edges in the log: every fault's first start is logged; one that flaps is counted."""

from __future__ import annotations

import logging

from lddaemon.core import transport
from lddaemon.daemon import app
from lddaemon.daemon.supervisor import Fault

NS = 1_000_000_000
NO_FAULT = Fault(0)


def edges(daemon: app.Daemon, now_s: float, started: Fault, cleared: Fault = NO_FAULT) -> None:
    f = daemon.supervisor.faults
    f.started, f.cleared = started, cleared
    daemon._log_fault_edges(int(now_s * NS))


def test_a_flapping_quiet_fault_is_logged_once_per_interval_with_its_count(caplog):
    tp = transport.Transport("memq://")
    try:
        d = app.Daemon(app.load_configs("daemon"), tp)
        caplog.set_level(logging.INFO, logger="lddaemon")
        edges(d, 0.0, Fault.FRICTION | Fault.FALL)
        for k in range(1, 6):  # FRICTION clears and starts again five times in 5 s
            edges(d, k - 0.5, NO_FAULT, Fault.FRICTION)
            edges(d, k, Fault.FRICTION)
        edges(d, app.FAULT_LOG_REPEAT_S + 0.1, Fault.FRICTION)
        edges(d, 20.0, NO_FAULT, Fault.FALL)  # not quiet: every edge logged
        edges(d, 20.5, Fault.FALL)
    finally:
        tp.close()
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("fault ")]
    assert lines[0] == "fault started: FALL,FRICTION"
    assert lines[1] == "fault cleared: FRICTION"  # the clear of the logged start
    assert lines[2:] == ["fault started: FRICTION (started 5 more times unlogged)", "fault cleared: FALL",
                         "fault started: FALL"], lines
