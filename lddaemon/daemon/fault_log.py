"""The fault log: each fault's start and clear logged once, at its edge.

The supervisor's :class:`~lddaemon.daemon.supervisor.Faults` hold the edges
of the last tick; :class:`FaultLog` writes them to the daemon's log. One of
QUIET_FAULTS (they come and go with the load or the terrain: DEADLINE,
FRICTION) that starts again within FAULT_LOG_REPEAT_S of its last logged start
is counted instead, its clear not logged either; the count goes with its next
logged start. Every other edge is logged.
"""

from __future__ import annotations

import logging

from lddaemon.daemon.rate import NS_PER_S
from lddaemon.daemon.supervisor import FAULT_BITS, Fault, Faults

log = logging.getLogger("lddaemon")

FAULT_LOG_REPEAT_S = 10.0  # [s] a quiet fault's start is logged at most once in this long
QUIET_FAULTS = Fault.DEADLINE | Fault.FRICTION
_QUIET_BITS = int(QUIET_FAULTS)


class FaultLog:
    """Logs the fault edges of each tick (see the module docstring)."""

    def __init__(self):
        self._logged: dict[Fault, tuple[int, int]] = {}  # fault -> (last logged start [ns], unlogged)

    def log_edges(self, faults: Faults, now_ns: int) -> None:
        """Log the faults that started and cleared this tick (``faults.started``,
        ``faults.cleared``) at host time ``now_ns`` (monotonic)."""
        f, quiet = faults, self._logged
        if not (f.started or f.cleared):  # the usual tick: nothing to look at
            return
        started, started_bits, cleared_bits = [], int(f.started), int(f.cleared)
        for bit, b in FAULT_BITS:
            if started_bits & b:
                last, skipped = quiet.get(bit, (None, 0))
                if b & _QUIET_BITS and last is not None and \
                        now_ns - last < FAULT_LOG_REPEAT_S * NS_PER_S:
                    quiet[bit] = (last, skipped + 1)
                    continue
                quiet[bit] = (now_ns, 0)
                started.append(bit.name + (f" (started {skipped} more times unlogged)" if skipped else ""))
        if started:
            log.warning("fault started: %s", ",".join(started))
        cleared = [bit.name for bit, b in FAULT_BITS
                   if cleared_bits & b and quiet.get(bit, (None, 0))[1] == 0]
        if cleared:
            log.info("fault cleared: %s", ",".join(cleared))
