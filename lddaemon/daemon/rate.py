"""Loop pacing: a fixed-rate keeper on absolute deadlines, a lockstep pacer, timing stats, GC.

Two pacers share one interface (``wait(wait_fn) -> TickTiming``,
``tick_done()``, ``remaining_ns()``, counters and :class:`TimingStats`), so the
daemon's loop does not care which one drives it:

* :class:`RateKeeper` - wall-clock pacing (real robot, real-time sim).
  Deadlines are absolute, ``t0 + k * period`` on ``time.monotonic_ns``, so
  wake-up jitter never accumulates into drift. After an overrun the missed
  deadlines are skipped (the next deadline is the first grid point not yet
  passed and ``skipped_ticks`` counts the dropped ones) instead of running a burst of
  back-to-back ticks to "catch up", which would send the robot a flurry of
  commands computed from the same state.
* :class:`LockstepPacer` - the tick is triggered by a fresh robot state (the
  simulator steps only when it has our command), with a timeout so a dead sim
  still yields ticks in which the daemon can raise STALE_STATE.

Usage in the daemon (``wait_fn`` is :meth:`lddaemon.core.transport.Transport.drain`,
so LCM is handled while waiting and the receive queue never fills)::

    pacer = (LockstepPacer(state_inbox, PERIOD_NS, timeout_s=0.1) if lockstep
             else RateKeeper(PERIOD_NS))
    gc_freeze_after_startup()
    while not stop_requested:
        t = pacer.wait(transport.drain)      # returns at the deadline / on a fresh state
        ... take inboxes, step, publish command + status (t.lateness_ms, t.period_ms,
            pacer.last_compute_ms, pacer.compute.p99(), pacer.deadline_misses, ...)
        pacer.tick_done()
        collect_in_slack(pacer.remaining_ns())

GC: CPython's cyclic collector runs whenever allocations cross a threshold,
i.e. at a random point inside a tick. :func:`gc_freeze_after_startup` moves
everything built at start-up (models, buffers, modules) into the permanent
generation and disables automatic collection; :func:`collect_in_slack` runs a
young-generation collection after the tick's work when the slack before the
next deadline is large enough. Measured on the dev machine (2 vCPU VM,
Python 3.11, :func:`measure_gc_ns`; the daemon can log it at start-up):
a young collection costs ~28 ns per pending tracked object, so gen 0 at the
default 700 pending objects takes ~20 us (7000: ~0.28 ms; gen 1 is about the
same while gen 1 is nearly empty). A full collection with lcm, numpy,
pinocchio and mujoco imported but not frozen takes ~9.5 ms - a whole tick -
and ~25 us once they are frozen. The slack thresholds below leave a wide
margin.
"""

from __future__ import annotations

import bisect
import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

NS_PER_MS = 1_000_000
NS_PER_S = 1_000_000_000

WaitFn = Callable[[float], Any]
"""``wait_fn(timeout_s)``: block up to ``timeout_s`` [s]; may return early (an LCM message)."""


@dataclass(slots=True)
class TickTiming:
    """Timing of the tick that :meth:`RateKeeper.wait` just started.

    One instance per pacer, updated in place each tick (no per-tick
    allocation): copy the fields if you keep them.
    """

    tick: int = -1  # tick number since start (0 for the first)
    deadline_ns: int = 0  # the tick's deadline [ns, monotonic]; lockstep: state receive time
    wake_ns: int = 0  # when the tick started [ns, monotonic]
    lateness_ms: float = 0.0  # wake_ns - deadline_ns [ms], >= 0
    period_ms: float = math.nan  # wake_ns - previous wake_ns [ms]; NaN on the first tick
    skipped: int = 0  # ticks (lockstep: states) dropped just before this one
    timed_out: bool = False  # lockstep only: no fresh state within the timeout
    # CPU time over the same interval as period_ms [ms] (NaN on the first tick): the loop
    # thread's own, and the whole process's (every thread). A period much longer than the
    # thread's CPU is time the loop did not run: waiting, another thread holding the GIL
    # (process CPU much larger than the thread's) or the OS running other processes.
    thread_cpu_ms: float = math.nan
    process_cpu_ms: float = math.nan


class TimingStats:
    """Ring buffer of the last ``size`` samples (e.g. compute time [ms]) with percentiles.

    :meth:`add` writes into a preallocated float64 array and keeps the samples held
    in a sorted list as well (one bisection and one move of at most ``size``
    pointers, ~1 us for 1000 samples), so that :meth:`percentile` is two look-ups,
    cheap enough to call every tick. Percentiles use numpy's default ("linear")
    definition over the samples held; a NaN sample sorts as +inf.
    """

    def __init__(self, size: int = 1000) -> None:
        if size < 1:
            raise ValueError(f"TimingStats size must be >= 1, got {size}")
        self.size = size
        self._buf = np.zeros(size)
        self._sorted: list[float] = []  # the samples held, ascending
        self._next = 0
        self.total = 0  # samples ever added

    def add(self, value: float) -> None:
        value = float(value)
        if self.total >= self.size:  # the oldest sample leaves the window
            del self._sorted[bisect.bisect_left(self._sorted, _sort_key(float(self._buf[self._next])))]
        bisect.insort(self._sorted, _sort_key(value))
        self._buf[self._next] = value
        self._next = (self._next + 1) % self.size
        self.total += 1

    def __len__(self) -> int:
        return min(self.total, self.size)

    def values(self) -> np.ndarray:
        """A copy of the samples held, oldest first."""
        n = len(self)
        if n < self.size:
            return self._buf[:n].copy()
        return np.concatenate((self._buf[self._next:], self._buf[: self._next]))

    def percentile(self, q: float) -> float:
        """``q``-th percentile (0..100) of the samples held; NaN when empty."""
        n = len(self)
        if n == 0:
            return math.nan
        h = (n - 1) * (q / 100.0)
        lo = int(math.floor(h))
        hi = min(lo + 1, n - 1)
        upper = self._sorted[hi]
        if hi == lo:
            return upper
        lower = self._sorted[lo]
        return lower + (h - lo) * (upper - lower)

    def p50(self) -> float:
        return self.percentile(50.0)

    def p99(self) -> float:
        return self.percentile(99.0)

    def max(self) -> float:
        n = len(self)
        return float(self._buf[:n].max()) if n else math.nan

    def mean(self) -> float:
        n = len(self)
        return float(self._buf[:n].mean()) if n else math.nan

    def summary(self) -> str:
        """One line for logs, e.g. ``p50 1.20 p99 2.31 max 3.02 (n=1000)``."""
        return f"p50 {self.p50():.2f} p99 {self.p99():.2f} max {self.max():.2f} (n={len(self)})"

    def clear(self) -> None:
        self._next = 0
        self.total = 0
        self._sorted.clear()


def _sort_key(value: float) -> float:
    """A sample as held in the sorted list: NaN as +inf (bisection needs an order)."""
    return math.inf if math.isnan(value) else value


class Pacer(Protocol):
    """What the daemon's loop needs from a pacer."""

    period_ns: int
    timing: TickTiming
    compute: TimingStats
    lateness: TimingStats
    ticks: int
    deadline_misses: int
    skipped_ticks: int
    last_compute_ms: float
    last_overran: bool

    def wait(self, wait_fn: WaitFn = ...) -> TickTiming: ...
    def tick_done(self, now_ns: int | None = None) -> float: ...
    def remaining_ns(self, now_ns: int | None = None) -> int: ...


class _PacerBase:
    """Counters, stats and compute-time bookkeeping shared by both pacers."""

    def __init__(self, period_ns: int, clock_ns: Callable[[], int], stats_size: int) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns}")
        self.period_ns = int(period_ns)
        self.clock_ns = clock_ns
        self.timing = TickTiming()
        self.compute = TimingStats(stats_size)  # compute time per tick [ms]
        self.lateness = TimingStats(stats_size)  # wake-up lateness per tick [ms]
        self.ticks = 0
        self.deadline_misses = 0  # ticks whose work ran past the next deadline
        self.skipped_ticks = 0  # ticks dropped after overruns (lockstep: states not acted on)
        self.last_compute_ms = 0.0
        self.last_overran = False  # the last finished tick missed its deadline
        self._tick_start_ns = 0
        self._in_tick = False
        self._thread_ns = self._process_ns = 0  # CPU clocks at the last tick's start [ns]

    def _budget_end_ns(self) -> int:
        raise NotImplementedError

    def tick_done(self, now_ns: int | None = None) -> float:
        """Record the end of the tick's work; returns its compute time [ms].

        Called by the loop right after publishing; :meth:`wait` calls it
        itself if the loop did not.
        """
        if not self._in_tick:
            return self.last_compute_ms
        now = self.clock_ns() if now_ns is None else now_ns
        self._in_tick = False
        self.last_compute_ms = (now - self._tick_start_ns) / NS_PER_MS
        self.compute.add(self.last_compute_ms)
        self.last_overran = now > self._budget_end_ns()
        if self.last_overran:
            self.deadline_misses += 1
        return self.last_compute_ms

    def remaining_ns(self, now_ns: int | None = None) -> int:
        """Time left before the next deadline [ns] (negative when already late)."""
        now = self.clock_ns() if now_ns is None else now_ns
        return self._budget_end_ns() - now

    def _start_tick(self, wake_ns: int, deadline_ns: int, skipped: int,
                    timed_out: bool) -> TickTiming:
        t = self.timing
        first = t.tick < 0
        t.period_ms = math.nan if first else (wake_ns - t.wake_ns) / NS_PER_MS
        thread_ns, process_ns = time.thread_time_ns(), time.process_time_ns()
        t.thread_cpu_ms = math.nan if first else (thread_ns - self._thread_ns) / NS_PER_MS
        t.process_cpu_ms = math.nan if first else (process_ns - self._process_ns) / NS_PER_MS
        self._thread_ns, self._process_ns = thread_ns, process_ns
        t.tick = self.ticks
        t.deadline_ns = deadline_ns
        t.wake_ns = wake_ns
        t.lateness_ms = max(0, wake_ns - deadline_ns) / NS_PER_MS
        t.skipped = skipped
        t.timed_out = timed_out
        self.lateness.add(t.lateness_ms)
        self.ticks += 1
        self._tick_start_ns = wake_ns
        self._in_tick = True
        return t


#: PhaseLock: the part of the phase error taken out per tick (arrival jitter is averaged
#: over about four ticks) and the most per tick [ns] (below RateKeeper's default grace, a
#: tenth of the 10 ms period, so a correction never skips a tick by itself).
PHASE_GAIN = 0.25
PHASE_STEP_NS = 500_000


class PhaseLock:
    """What makes a :class:`RateKeeper` follow the robot's states: each tick starts when
    the state it is for arrives, at the latest ``late_ns`` after that state's usual arrival.

    The robot sends a state every period on its own clock. A grid of arbitrary phase acts
    on each state up to a period after it arrived: in four real-time demo runs the mean
    state age at the tick was 1.9, 2.6, 4.9 and 7.4 ms, a delay the low-gain legs feel
    (lockstep on the course, LG-F/ID seeds 0-9, from a state to its command applied: 4 ms,
    none fell; 8 ms, 1; 12 ms, 3, each `tripped` on a block). A grid locked just after the mean
    arrival is not enough: the simulator's states arrive 6-14 ms apart (p1-p99, its
    Python loop and the link's jitter), and with the deadline 1.5 ms after the mean 15 %
    of the ticks missed their state.

    So the grid's deadline is kept ``late_ns`` after the mean arrival (a state later than
    that waits for the next tick), and the tick starts early, as soon as a fresh state is
    in, if it came within ``window_ns`` before the deadline (one tick per period: the
    next window opens after this deadline). The phase: at each tick after a new state, the next
    deadline moves toward (that state's arrival + ``late_ns``) by ``PHASE_GAIN`` times
    the error (wrapped into one period), at most ``PHASE_STEP_NS``; with no new state the
    grid runs free. ``inbox``: the robot state's :class:`~lddaemon.core.transport.Inbox`
    (``recv_ns``, ``count``, ``fresh``), stamped on the pacer's clock while the loop waits
    in the transport's drain.
    """

    def __init__(self, inbox: Any, period_ns: int, late_ns: int, window_ns: int) -> None:
        if not (0 <= late_ns <= window_ns < period_ns):
            raise ValueError(f"need 0 <= late_ns <= window_ns < period_ns, got {late_ns}, {window_ns}")
        self.inbox = inbox
        self.period_ns = int(period_ns)
        self.late_ns = int(late_ns)
        self.window_ns = int(window_ns)
        self._seen = inbox.count

    def correction_ns(self, deadline_ns: int) -> int:
        """How far to move the deadline ``deadline_ns`` [ns] (negative: earlier)."""
        if self.inbox.count == self._seen:
            return 0
        self._seen = self.inbox.count
        half = self.period_ns // 2
        error = (deadline_ns - self.inbox.recv_ns - self.late_ns + half) % self.period_ns - half
        return -max(-PHASE_STEP_NS, min(PHASE_STEP_NS, round(PHASE_GAIN * error)))

    def wake_ns(self, deadline_ns: int) -> int:
        """When the tick of ``deadline_ns`` may start: now if a fresh state came within
        the window, else at the deadline. A state from before the window (one the last
        tick missed) does not start it early: ticks at the window's opening on such a
        state would miss the next one too, a lag that holds itself."""
        opens = deadline_ns - self.window_ns
        return opens if self.inbox.fresh and self.inbox.recv_ns >= opens else deadline_ns


class RateKeeper(_PacerBase):
    """Fixed-rate pacing on absolute deadlines ``t0 + k * period_ns``.

    ``t0`` is the time of the first :meth:`wait` (which returns at once).
    ``grace_ns``: when the previous tick overran its deadline by at most this
    much, the late tick still runs (immediately, its lateness recorded) rather
    than being skipped - dropping a whole 10 ms tick for a 50 us overrun would
    leave the robot on a stale command twice as long. Beyond the grace the
    missed deadlines are skipped. ``grace_ns=0`` gives the strict rule.
    ``phase_lock``: the grid follows the robot's states (:class:`PhaseLock`).
    """

    def __init__(self, period_ns: int, clock_ns: Callable[[], int] = time.monotonic_ns,
                 grace_ns: int | None = None, stats_size: int = 1000,
                 phase_lock: PhaseLock | None = None) -> None:
        super().__init__(period_ns, clock_ns, stats_size)
        self.grace_ns = self.period_ns // 10 if grace_ns is None else int(grace_ns)
        self.phase_lock = phase_lock
        self._deadline_ns: int | None = None

    def _budget_end_ns(self) -> int:
        if self._deadline_ns is None:
            return self.clock_ns()
        return self._deadline_ns + self.period_ns

    @property
    def next_deadline_ns(self) -> int | None:
        """Deadline of the next tick [ns, monotonic] (before skipping), None before start."""
        return None if self._deadline_ns is None else self._deadline_ns + self.period_ns

    def reset(self) -> None:
        """Re-anchor the grid at the next :meth:`wait` (e.g. after a deliberate long pause)."""
        self._deadline_ns = None

    def wait(self, wait_fn: WaitFn = time.sleep) -> TickTiming:
        """Block until the next deadline, calling ``wait_fn(remaining_s)`` repeatedly.

        ``wait_fn`` may return early (an LCM message was handled); waiting
        continues until the deadline. Returns the shared :class:`TickTiming`.
        """
        lock = self.phase_lock
        now = self.clock_ns()
        if self._in_tick:
            self.tick_done(now)
        skipped = 0
        if self._deadline_ns is None:
            deadline = now
        else:
            deadline = self._deadline_ns + self.period_ns
            if lock is not None:
                deadline += lock.correction_ns(deadline)
            if now - deadline > self.grace_ns:
                skipped = -(-(now - deadline) // self.period_ns)  # ceil
                deadline += skipped * self.period_ns  # first grid point not yet passed
                self.skipped_ticks += skipped
        while True:
            remaining = (deadline if lock is None else lock.wake_ns(deadline)) - now
            if remaining <= 0:
                break
            wait_fn(remaining / NS_PER_S)
            now = self.clock_ns()
        self._deadline_ns = deadline
        return self._start_tick(now, deadline, skipped, False)


class LockstepPacer(_PacerBase):
    """Ticks paced by fresh robot states instead of the wall clock.

    ``inbox`` is the transport's robot-state :class:`~lddaemon.core.transport.Inbox`
    (its ``recv_ns`` must come from the same ``clock_ns``; Transport's default
    is ``time.monotonic_ns`` too). :meth:`wait` calls ``wait_fn`` (the
    transport's drain) until ``inbox.fresh`` is set or ``timeout_s`` passes; it
    never takes the message - the loop does. On timeout the tick still runs
    with ``timing.timed_out = True`` so the daemon can flag STALE_STATE and
    keep publishing status.

    ``lateness_ms`` is the age of the state when the tick starts (reaction
    latency), ``skipped`` the states that arrived while the previous tick ran
    and were superseded. ``period_ns`` is the nominal period: a tick whose
    compute exceeds it counts as a deadline miss (it would have missed on
    the wall clock), and it is the slack budget for :func:`collect_in_slack`.
    """

    def __init__(self, inbox: Any, period_ns: int, timeout_s: float = 0.1,
                 clock_ns: Callable[[], int] = time.monotonic_ns, stats_size: int = 1000) -> None:
        super().__init__(period_ns, clock_ns, stats_size)
        self.inbox = inbox
        self.timeout_ns = int(timeout_s * NS_PER_S)
        self.timeouts = 0
        self._seen = inbox.count

    def _budget_end_ns(self) -> int:
        return self._tick_start_ns + self.period_ns

    def wait(self, wait_fn: WaitFn = time.sleep) -> TickTiming:
        now = self.clock_ns()
        if self._in_tick:
            self.tick_done(now)
        give_up = now + self.timeout_ns
        while not self.inbox.fresh:
            remaining = give_up - now
            if remaining <= 0:
                break
            wait_fn(remaining / NS_PER_S)
            now = self.clock_ns()
        if self.inbox.fresh:
            skipped = max(0, self.inbox.count - self._seen - 1)
            self._seen = self.inbox.count
            self.skipped_ticks += skipped
            return self._start_tick(now, self.inbox.recv_ns, skipped, False)
        self.timeouts += 1
        return self._start_tick(now, now, 0, True)


# --- garbage collection ------------------------------------------------------

# Slack needed before a collection is attempted [ns]: several times the
# measured cost (module docstring), so a collection never pushes the next
# wake-up late even on a noisy machine.
GEN0_MIN_SLACK_NS = 2 * NS_PER_MS
GEN1_MIN_SLACK_NS = 4 * NS_PER_MS
# Pending tracked allocations before gen 0 is worth collecting (CPython's default).
GEN0_THRESHOLD = 700
GEN1_THRESHOLD = 10  # gen-0 collections before a gen-1 collection (CPython default)


def gc_freeze_after_startup() -> None:
    """Collect everything, move survivors to the permanent generation, disable automatic GC.

    Call once, after start-up (models, buffers, subscriptions built) and
    before the loop. From then on only :func:`collect_in_slack` collects.
    """
    gc.collect()
    gc.freeze()
    gc.disable()


def collect_in_slack(slack_ns: int, *, gen0_min_slack_ns: int = GEN0_MIN_SLACK_NS,
                     gen1_min_slack_ns: int = GEN1_MIN_SLACK_NS) -> int:
    """Collect a young generation if due and ``slack_ns`` allows; returns the generation or -1.

    ``slack_ns`` is the time left before the next deadline
    (``pacer.remaining_ns()`` after ``tick_done()``). Generation 1 when enough
    gen-0 collections have accumulated and the slack exceeds
    ``gen1_min_slack_ns``; else generation 0 when enough tracked objects are
    pending and the slack exceeds ``gen0_min_slack_ns``. Generation 2 is never
    collected in the loop (run ``gc.collect()`` at a safe point such as a
    SIGHUP reload or while WAITING if long-lived garbage matters).
    """
    count0, count1, _ = gc.get_count()
    if count1 >= GEN1_THRESHOLD and slack_ns >= gen1_min_slack_ns:
        gc.collect(1)
        return 1
    if count0 >= GEN0_THRESHOLD and slack_ns >= gen0_min_slack_ns:
        gc.collect(0)
        return 0
    return -1


def measure_gc_ns(generation: int = 0, pending: int = GEN0_THRESHOLD, repeats: int = 20) -> int:
    """Median wall time [ns] of ``gc.collect(generation)`` with ``pending`` fresh containers.

    Each repeat allocates ``pending`` small tracked objects (half of them in
    reference cycles, so the collector has real work) and times one collection.
    """
    samples = []
    for _ in range(repeats):
        junk: list = []
        for i in range(pending // 2):
            a: list = [i]
            a.append(a)  # a cycle: only the collector frees it
            junk.append({"k": i})
            junk.append(a)
        del junk
        t0 = time.perf_counter_ns()
        gc.collect(generation)
        samples.append(time.perf_counter_ns() - t0)
    samples.sort()
    return samples[len(samples) // 2]
