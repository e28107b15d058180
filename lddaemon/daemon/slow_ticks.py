"""Ticks that start late: where the time went, from the pacer's CPU clocks, in one log line.

A real-time loop that misses its period must say why, or an operator (and the live fuzz,
docs/faults.md "Fuzzing") sees only the gap. :class:`~lddaemon.daemon.rate.TickTiming` has
the loop thread's and the whole process's CPU time over each period; against the wall time
they tell the previous tick's own work from the loop waiting for the GIL held by another
thread of the daemon (the planner process's reader) and from the OS running other
processes while the loop was ready.
"""

from __future__ import annotations

import logging

from lddaemon.daemon import rate

log = logging.getLogger("lddaemon")

SLOW_TICK_LOG_S = 1.0  # [s] at most one "slow tick" line this often (the others are counted)

#: A tick that starts more than this many periods after the one before is reported (the live
#: fuzz's bar is 30 ms at 100 Hz; docs/faults.md, "Fuzzing").
SLOW_TICK_PERIODS = 2.5


def slow_tick_report(t: rate.TickTiming, period_ms: float, previous_compute_ms: float) -> str | None:
    """One line on where the time before tick ``t`` went, or None if it started within
    SLOW_TICK_PERIODS periods (``period_ms`` [ms], nominal) of the one before.

    ``previous_compute_ms``: the work time of the tick before (wall clock). The reading, from
    the CPU clocks of :class:`TickTiming`: if the loop thread ran for less than half the
    interval, other threads of the daemon when they used more than half the rest (they held
    the GIL), else the OS (other processes ran, or it stopped this one); the wall clock alone
    cannot tell, as a process stopped in the middle of a tick's work shows a long work time
    (CI, a SIGSTOP: 600 ms of "work" with 8 ms of CPU). If the loop did run: the tick before's
    own work when it overran the period, else the loop's work between ticks (draining
    messages, a collection in the slack).
    """
    if not t.period_ms > SLOW_TICK_PERIODS * period_ms:
        return None
    idle = t.period_ms - t.thread_cpu_ms
    others = t.process_cpu_ms - t.thread_cpu_ms
    if idle > 0.5 * t.period_ms:
        cause = ("other threads of the daemon held the GIL" if others > 0.5 * idle else
                 "the loop thread was off the CPU (the OS ran other processes, or stopped this one)")
    elif previous_compute_ms > period_ms:
        cause = "the previous tick's own work"
    else:
        cause = "the loop's own work between ticks (draining messages, collecting garbage)"
    return (f"slow tick {t.tick}: started {t.period_ms:.1f} ms after the one before (period "
            f"{period_ms:.0f} ms); the tick before worked {previous_compute_ms:.1f} ms; over that "
            f"interval the loop thread used {t.thread_cpu_ms:.1f} ms of CPU (that work included), "
            f"the daemon's other threads {others:.1f} ms: {cause}")


class SlowTicks:
    """Reports ticks that started late (:func:`slow_tick_report`) of a loop with period
    ``period_ms`` [ms]: one log line at most every ``SLOW_TICK_LOG_S`` [s], the others
    counted into the next one, and all of them in ``count``."""

    def __init__(self, period_ms: float) -> None:
        self.period_ms = period_ms
        self.count = 0  # slow ticks since start
        self._unlogged = 0
        self._next_log_ns = 0

    def observe(self, timing: rate.TickTiming, previous_compute_ms: float, now_ns: int) -> None:
        line = slow_tick_report(timing, self.period_ms, previous_compute_ms)
        if line is None:
            return
        self.count += 1
        if now_ns < self._next_log_ns:
            self._unlogged += 1
            return
        more = f" ({self._unlogged} more since the last such line)" if self._unlogged else ""
        log.warning("%s%s", line, more)
        self._unlogged = 0
        self._next_log_ns = now_ns + round(SLOW_TICK_LOG_S * rate.NS_PER_S)
