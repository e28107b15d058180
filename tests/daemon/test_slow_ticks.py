"""Slow ticks (lddaemon/daemon/slow_ticks.py) and the pacer's CPU clocks they read
(lddaemon/daemon/rate.py ``TickTiming.thread_cpu_ms``, ``process_cpu_ms``)."""

from __future__ import annotations

import logging
import math
import time

import pytest

from lddaemon.daemon import rate
from lddaemon.daemon.slow_ticks import SLOW_TICK_PERIODS, SlowTicks, slow_tick_report

PERIOD_MS = 10.0


def _timing(period_ms: float, thread_cpu_ms: float, process_cpu_ms: float) -> rate.TickTiming:
    return rate.TickTiming(tick=7, period_ms=period_ms, thread_cpu_ms=thread_cpu_ms,
                           process_cpu_ms=process_cpu_ms)


def test_a_tick_on_time_is_not_reported():
    assert slow_tick_report(_timing(SLOW_TICK_PERIODS * PERIOD_MS, 1.0, 1.0), PERIOD_MS, 1.0) is None
    assert slow_tick_report(rate.TickTiming(), PERIOD_MS, 0.0) is None  # the first tick: NaN


@pytest.mark.parametrize(("timing", "previous_compute_ms", "cause"), [
    # The tick before worked 60 ms itself.
    ((71.0, 62.0, 63.0), 60.0, "the previous tick's own work"),
    # The loop ran 3 ms of 71; another thread of the daemon ran 60.
    ((71.0, 3.0, 63.0), 1.5, "other threads of the daemon held the GIL"),
    # Nobody in the daemon ran: the OS ran something else.
    ((71.0, 3.0, 3.5), 1.5, "the loop thread was off the CPU"),
    # The loop itself was busy between ticks (draining a flood).
    ((71.0, 60.0, 61.0), 1.5, "the loop's own work between ticks"),
    # Stopped in the middle of a tick's work: a long work time on the wall clock, no CPU.
    ((612.0, 7.9, 8.7), 600.0, "the loop thread was off the CPU"),
])
def test_the_cause_follows_the_cpu_clocks(timing, previous_compute_ms, cause):
    line = slow_tick_report(_timing(*timing), PERIOD_MS, previous_compute_ms)
    assert line is not None and cause in line and f"started {timing[0]:.1f} ms" in line, line


def test_one_line_a_second_and_every_slow_tick_counted(caplog):
    slow = SlowTicks(PERIOD_MS)
    late, ok = _timing(40.0, 2.0, 2.0), _timing(10.0, 2.0, 2.0)
    with caplog.at_level(logging.WARNING, logger="lddaemon"):
        for k, t in enumerate([late, late, ok, late]):  # within 0.3 s
            slow.observe(t, 1.0, k * 100_000_000)
        slow.observe(late, 1.0, 1_500_000_000)  # 1.5 s on: a new line, naming the two held back
    lines = [r.getMessage() for r in caplog.records]
    assert slow.count == 4
    assert len(lines) == 2, lines
    assert "(2 more since the last such line)" in lines[1]


def test_the_pacer_measures_the_loop_thread_s_cpu():
    pacer = rate.RateKeeper(round(5 * rate.NS_PER_MS))
    first = pacer.wait()
    assert math.isnan(first.thread_cpu_ms) and math.isnan(first.process_cpu_ms)
    pacer.tick_done()
    # Busy on the thread's own CPU clock (not the wall's): at least 5 ms of CPU by construction.
    t0 = time.thread_time_ns()
    while time.thread_time_ns() - t0 < 5 * rate.NS_PER_MS:
        pass
    busy = pacer.wait()
    assert busy.thread_cpu_ms >= 5.0
    # The process includes the thread. Tolerance: the two clocks are read one after the other
    # and not accounted alike by the kernel (the process's can trail the thread's): 34 us
    # once in CI on the loaded 2-core machine; 0.5 ms keeps the check against 5 ms of work.
    assert busy.process_cpu_ms >= busy.thread_cpu_ms - 0.5
    assert busy.thread_cpu_ms <= busy.period_ms + 0.01  # one thread cannot use more than the wall
    pacer.tick_done()
    time.sleep(0.03)  # asleep: the wall time passes, the thread's CPU nearly not
    idle = pacer.wait()
    assert idle.period_ms >= 30.0
    assert idle.thread_cpu_ms < idle.period_ms - 20.0
