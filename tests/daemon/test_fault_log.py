"""Fault edges in the log: every fault's first start is logged; one that flaps is counted."""

from __future__ import annotations

import logging

from lddaemon.daemon.fault_log import FAULT_LOG_REPEAT_S, FaultLog
from lddaemon.daemon.supervisor import Fault, Faults

NS = 1_000_000_000
NO_FAULT = Fault(0)


def test_a_flapping_quiet_fault_is_logged_once_per_interval_with_its_count(caplog):
    fault_log = FaultLog()

    def edges(now_s: float, started: Fault, cleared: Fault = NO_FAULT) -> None:
        fault_log.log_edges(Faults(started=started, cleared=cleared), int(now_s * NS))

    caplog.set_level(logging.INFO, logger="lddaemon")
    edges(0.0, Fault.FRICTION | Fault.FALL)
    for k in range(1, 6):  # FRICTION clears and starts again five times in 5 s
        edges(k - 0.5, NO_FAULT, Fault.FRICTION)
        edges(k, Fault.FRICTION)
    edges(FAULT_LOG_REPEAT_S + 0.1, Fault.FRICTION)
    edges(20.0, NO_FAULT, Fault.FALL)  # not quiet: every edge logged
    edges(20.5, Fault.FALL)
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("fault ")]
    assert lines[0] == "fault started: FALL,FRICTION"
    assert lines[1] == "fault cleared: FRICTION"  # the clear of the logged start
    assert lines[2:] == ["fault started: FRICTION (started 5 more times unlogged)", "fault cleared: FALL",
                         "fault started: FALL"], lines


def test_a_tick_without_edges_logs_nothing(caplog):
    caplog.set_level(logging.INFO, logger="lddaemon")
    FaultLog().log_edges(Faults(active=Fault.FALL), 0)
    assert not caplog.records
