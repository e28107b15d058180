"""RateKeeper (with and without PhaseLock), LockstepPacer on a fake clock; TimingStats; GC helpers."""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest

from lddaemon.daemon.rate import (
    PHASE_STEP_NS,
    LockstepPacer,
    PhaseLock,
    RateKeeper,
    TimingStats,
    collect_in_slack,
    gc_freeze_after_startup,
    measure_gc_ns,
)

MS = 1_000_000
PERIOD = 10 * MS
T0 = 5 * 10**12  # fake monotonic time of the first tick [ns], arbitrary


class FakeClock:
    """Monotonic clock that moves only when told; ``sleep`` is a wait_fn."""

    def __init__(self, t0: int = T0) -> None:
        self.ns = t0
        self.oversleep_ns = 0  # added to every sleep (wake-up latency)
        self.max_step_ns: int | None = None  # sleeps return early after this (like drain)
        self.sleeps = 0

    def __call__(self) -> int:
        return self.ns

    def sleep(self, timeout_s: float) -> None:
        self.sleeps += 1
        step = round(timeout_s * 1e9)
        if self.max_step_ns is not None and step > self.max_step_ns:
            self.ns += self.max_step_ns  # a message arrived: return early
        else:
            self.ns += step + self.oversleep_ns

    def work(self, ns: int) -> None:
        self.ns += ns


def test_first_tick_immediate_then_absolute_deadlines_without_drift():
    clock = FakeClock()
    rk = RateKeeper(PERIOD, clock_ns=clock)
    rng = np.random.default_rng(7)
    t = rk.wait(clock.sleep)
    assert (t.tick, t.deadline_ns, t.lateness_ms, math.isnan(t.period_ms)) == (0, T0, 0.0, True)
    lateness = []
    for k in range(1, 1001):
        clock.work(int(rng.uniform(0.5, 8.0) * MS))  # compute well inside the period
        rk.tick_done()
        clock.oversleep_ns = int(rng.uniform(0, 0.5) * MS)  # wake-up jitter
        t = rk.wait(clock.sleep)
        assert t.tick == k
        assert t.deadline_ns == T0 + k * PERIOD  # on the grid: jitter never accumulates
        lateness.append(t.lateness_ms)
    assert max(lateness) < 0.5 and rk.deadline_misses == 0 and rk.skipped_ticks == 0
    assert rk.ticks == 1001 and len(rk.compute) == 1000 and rk.compute.max() < 8.0


def test_early_returning_wait_fn_still_waits_for_the_deadline():
    clock = FakeClock()
    clock.max_step_ns = 1 * MS  # e.g. drain returning after each LCM message
    rk = RateKeeper(PERIOD, clock_ns=clock)
    rk.wait(clock.sleep)
    clock.work(2 * MS)
    sleeps = clock.sleeps
    t = rk.wait(clock.sleep)
    assert t.wake_ns == T0 + PERIOD and t.lateness_ms == 0.0 and t.period_ms == 10.0
    assert clock.sleeps - sleeps == 8


def test_overrun_skips_missed_ticks_instead_of_bursting():
    clock = FakeClock()
    rk = RateKeeper(PERIOD, clock_ns=clock, grace_ns=0)
    wakes = []
    for k in range(12):
        t = rk.wait(clock.sleep)
        wakes.append(t.wake_ns - T0)
        clock.work(25 * MS if k == 3 else 2 * MS)  # tick 3 (at 30 ms) runs until 55 ms
        assert rk.tick_done() == (25.0 if k == 3 else 2.0)
        assert rk.last_overran == (k == 3)
    # 40 and 50 ms were missed; the next tick runs on the grid at 60 ms, then normally.
    assert [w // MS for w in wakes] == [0, 10, 20, 30, 60, 70, 80, 90, 100, 110, 120, 130]
    assert rk.deadline_misses == 1 and rk.skipped_ticks == 2
    assert np.diff(wakes).min() >= PERIOD  # no burst of back-to-back ticks


def test_skip_counts_and_lands_on_the_grid():
    clock = FakeClock()
    rk = RateKeeper(PERIOD, clock_ns=clock, grace_ns=0)
    rk.wait(clock.sleep)
    clock.work(20 * MS)  # ends exactly on the 20 ms deadline: run it, skip only 10 ms
    t = rk.wait(clock.sleep)
    assert (t.deadline_ns - T0, t.skipped, t.lateness_ms) == (20 * MS, 1, 0.0)
    clock.work(int(101.5 * MS))  # ends at 121.5 ms: 30..120 missed (10 ticks) -> 130
    t = rk.wait(clock.sleep)
    assert (t.deadline_ns - T0, t.skipped) == (130 * MS, 10)
    assert rk.skipped_ticks == 11 and rk.deadline_misses == 2
    assert t.period_ms == 110.0


def test_grace_runs_a_slightly_late_tick_instead_of_skipping_it():
    clock = FakeClock()
    rk = RateKeeper(PERIOD, clock_ns=clock, grace_ns=1 * MS)
    rk.wait(clock.sleep)
    clock.work(int(10.4 * MS))  # overran by 0.4 ms (< grace)
    t = rk.wait(clock.sleep)
    assert t.deadline_ns == T0 + PERIOD and t.skipped == 0
    assert t.lateness_ms == pytest.approx(0.4)
    assert rk.deadline_misses == 1 and rk.skipped_ticks == 0
    clock.work(1 * MS)
    t = rk.wait(clock.sleep)  # back on the grid, not shifted
    assert t.deadline_ns == T0 + 2 * PERIOD


def test_wait_records_compute_when_tick_done_was_not_called():
    clock = FakeClock()
    rk = RateKeeper(PERIOD, clock_ns=clock)
    rk.wait(clock.sleep)
    clock.work(3 * MS)
    assert rk.remaining_ns() == 7 * MS
    rk.wait(clock.sleep)
    assert rk.last_compute_ms == 3.0 and rk.compute.total == 1
    assert rk.next_deadline_ns == T0 + 2 * PERIOD
    rk.reset()
    clock.work(1000 * MS)
    t = rk.wait(clock.sleep)  # re-anchored: no skipping, no lateness
    assert t.skipped == 0 and t.lateness_ms == 0.0 and t.deadline_ns == clock.ns


class FakeInbox:
    """The fields of transport.Inbox the lockstep pacer reads."""

    def __init__(self) -> None:
        self.fresh = False
        self.count = 0
        self.recv_ns = 0


def test_lockstep_ticks_on_fresh_state_and_times_out():
    clock = FakeClock()
    inbox = FakeInbox()
    pacer = LockstepPacer(inbox, PERIOD, timeout_s=0.1, clock_ns=clock)

    def drain(timeout_s: float) -> None:  # the sim answers 3 ms into the wait
        clock.sleep(min(timeout_s, 0.003))
        if sim_alive:
            inbox.fresh, inbox.count, inbox.recv_ns = True, inbox.count + 1, clock.ns

    sim_alive = True
    for _ in range(5):
        t = pacer.wait(drain)
        assert not t.timed_out and t.lateness_ms == 0.0
        inbox.fresh = False  # the loop takes the state
        clock.work(2 * MS)
        pacer.tick_done()
    assert t.period_ms == 5.0 and pacer.ticks == 5 and pacer.deadline_misses == 0

    # Two states arrive while a (slow) tick computes: one is superseded.
    t = pacer.wait(drain)
    inbox.fresh = False
    clock.work(12 * MS)
    inbox.fresh, inbox.count, inbox.recv_ns = True, inbox.count + 2, clock.ns - 1 * MS
    pacer.tick_done()
    assert pacer.deadline_misses == 1  # 12 ms > the nominal 10 ms period
    t = pacer.wait(drain)
    assert t.skipped == 1 and pacer.skipped_ticks == 1 and t.lateness_ms == 1.0
    inbox.fresh = False

    sim_alive = False
    start = clock.ns
    t = pacer.wait(drain)
    assert t.timed_out and pacer.timeouts == 1 and clock.ns - start == 100 * MS


class FakeRobot:
    """States every PERIOD from ``phase_ns`` on, each ``jitter_ms`` late or early at
    random (uniform), into ``inbox``; ``drain`` is the loop's wait_fn (it returns at
    each arrival, as the transport's drain does)."""

    def __init__(self, clock: FakeClock, inbox: FakeInbox, phase_ns: int, jitter_ms: float, seed: int,
                 period_ns: int = PERIOD):
        self.clock, self.inbox = clock, inbox
        self.period_ns = period_ns
        self.rng = np.random.default_rng(seed)
        self.jitter_ms = jitter_ms
        self.k = 0
        self.phase_ns = phase_ns
        self.next_ns = self._arrival()

    def _arrival(self) -> int:
        jitter_ns = round(self.rng.uniform(-1, 1) * self.jitter_ms * MS)
        return T0 + self.phase_ns + self.k * self.period_ns + jitter_ns

    def drain(self, timeout_s: float) -> None:
        end = self.clock.ns + round(timeout_s * 1e9)
        if self.next_ns <= end:
            self.clock.ns = max(self.clock.ns, self.next_ns)
            self.inbox.fresh, self.inbox.count, self.inbox.recv_ns = True, self.inbox.count + 1, self.clock.ns
            self.k += 1
            self.next_ns = self._arrival()
        else:
            self.clock.ns = end


def run_loop(pacer, robot: FakeRobot, inbox: FakeInbox, ticks: int, compute_ms: float = 2.0):
    """The daemon's loop on the fake robot: per tick (its start, the age of the state it
    took [ns], or None when no new state had come)."""
    out = []
    for _ in range(ticks):
        t = pacer.wait(robot.drain)
        out.append((t.wake_ns, robot.clock.ns - inbox.recv_ns if inbox.fresh else None))
        inbox.fresh = False  # the loop takes the state
        robot.clock.work(round(compute_ms * MS))
        pacer.tick_done()
    return out


@pytest.mark.parametrize("phase_ms", [0.5, 3.0, 5.0, 7.5, 9.5])
def test_phase_lock_ticks_when_the_state_arrives(phase_ms):
    """Whatever the robot's phase, after the lock-in every tick starts on the arrival of
    its own state (age 0: the fake drain returns at the arrival) with states +-2 ms late
    or early, one tick per state; without the lock the age is the phase difference."""
    late, window = 3 * MS, 6 * MS
    ticks = 400
    clock, inbox = FakeClock(), FakeInbox()
    robot = FakeRobot(clock, inbox, round(phase_ms * MS), jitter_ms=2.0, seed=3)
    lock = PhaseLock(inbox, PERIOD, late, window)
    out = run_loop(RateKeeper(PERIOD, clock_ns=clock, phase_lock=lock), robot, inbox, ticks)
    # Lock-in: at most half a period at PHASE_STEP_NS per tick, with the gain's tail.
    settled = out[2 * (PERIOD // 2) // PHASE_STEP_NS:]
    ages = [age for _, age in settled]
    assert None not in ages and max(ages) == 0  # every tick had a new state, at once
    starts = np.diff([start for start, _ in settled]) / MS
    assert 10.0 - 2 * 2.0 - 0.5 <= starts.min() and starts.max() <= 10.0 + 2 * 2.0 + 0.5
    assert robot.k - ticks <= 1  # one tick per state: none ran twice on one period

    clock, inbox = FakeClock(), FakeInbox()
    robot = FakeRobot(clock, inbox, round(phase_ms * MS), jitter_ms=0.0, seed=3)
    free = run_loop(RateKeeper(PERIOD, clock_ns=clock), robot, inbox, 50)
    ages = [age for _, age in free[1:]]
    # A state waits for the grid; one that came while the last tick computed (2 ms) is
    # stamped when the wait drains it, as on the transport.
    assert ages == [round((10.0 - max(phase_ms, 2.0)) * MS)] * len(ages)


@pytest.mark.parametrize("robot_period_ms", [9.7, 10.3])
def test_phase_lock_follows_a_robot_clock_a_few_percent_off(robot_period_ms):
    """docs/lcm.md, "Timing": a state stream 3 % off the daemon's period is followed: the
    grid's period becomes the robot's, every tick on its state's arrival (at 5 % some
    ticks act on a state up to 8.5 ms old: the lock's 0.5 ms a tick)."""
    clock, inbox = FakeClock(), FakeInbox()
    robot = FakeRobot(clock, inbox, 5 * MS, jitter_ms=1.0, seed=1, period_ns=round(robot_period_ms * MS))
    lock = PhaseLock(inbox, PERIOD, 3 * MS, 6 * MS)
    out = run_loop(RateKeeper(PERIOD, clock_ns=clock, phase_lock=lock), robot, inbox, 600)[100:]
    assert max(age for _, age in out) == 0
    starts = [start for start, _ in out]
    assert (starts[-1] - starts[0]) / (len(starts) - 1) == pytest.approx(robot_period_ms * MS, rel=1e-3)


def test_phase_lock_late_state_goes_to_the_next_tick_and_the_grid_runs_free_without_states():
    clock, inbox = FakeClock(), FakeInbox()
    robot = FakeRobot(clock, inbox, 2 * MS, jitter_ms=0.0, seed=0)
    lock = PhaseLock(inbox, PERIOD, 3 * MS, 6 * MS)
    rk = RateKeeper(PERIOD, clock_ns=clock, phase_lock=lock)
    run_loop(rk, robot, inbox, 100)
    deadline = rk.next_deadline_ns
    assert abs(deadline - robot.next_ns - 3 * MS) < 10  # locked 3 ms after the arrival (to rounding)
    robot.next_ns += 5 * MS  # one state 5 ms late: after its tick's deadline
    start, age = run_loop(rk, robot, inbox, 1)[0]
    assert start == deadline and age is None  # the tick ran on time, without it
    # The next tick runs on the arrival of the next state, 5 ms after the late one, which
    # came before its window opened and is superseded.
    late_arrival = robot.next_ns
    start, age = run_loop(rk, robot, inbox, 1)[0]
    assert start == robot.clock.ns - 2 * MS and start - late_arrival == 5 * MS and age == 0
    robot.next_ns = 10**18  # the robot falls silent: the grid runs on at the period
    starts = [s for s, _ in run_loop(rk, robot, inbox, 20)]
    assert set(np.diff(starts)) == {PERIOD}


def test_phase_lock_refuses_a_window_outside_the_period():
    with pytest.raises(ValueError, match="late_ns <= window_ns < period_ns"):
        PhaseLock(FakeInbox(), PERIOD, 3 * MS, PERIOD)
    with pytest.raises(ValueError):
        PhaseLock(FakeInbox(), PERIOD, 4 * MS, 3 * MS)


def test_real_clock_pacing_with_transport_drain():
    """Real monotonic clock, real LCM drain: sanity only (noisy machine), numbers printed."""
    from lddaemon.core.transport import Transport

    tr = Transport("memq://")
    rk = RateKeeper(PERIOD)
    periods, lateness = [], []
    first_deadline = None
    for _ in range(50):
        t = rk.wait(tr.drain)
        first_deadline = t.deadline_ns if first_deadline is None else first_deadline
        if not math.isnan(t.period_ms):
            periods.append(t.period_ms)
        lateness.append(t.lateness_ms)
        rk.tick_done()
    tr.close()
    periods_a = np.array(periods)
    print(f"\nreal clock 100 Hz x50: period mean {periods_a.mean():.3f} ms "
          f"min {periods_a.min():.3f} max {periods_a.max():.3f}; lateness p50 "
          f"{np.median(lateness):.3f} max {max(lateness):.3f} ms; skipped {rk.skipped_ticks}")
    assert rk.ticks == 50
    assert min(lateness) >= 0.0
    # Absolute deadlines: the grid holds however late single wake-ups are.
    assert (rk.timing.deadline_ns - first_deadline) % PERIOD == 0
    assert rk.timing.deadline_ns - first_deadline == (49 + rk.skipped_ticks) * PERIOD


@pytest.mark.parametrize("size,n", [(1000, 1), (1000, 2), (1000, 537), (1000, 1000), (1000, 4321),
                                    (10000, 12345), (7, 3)])
def test_timing_stats_percentiles_match_numpy(size, n):
    rng = np.random.default_rng(size + n)
    samples = rng.lognormal(0.0, 0.7, n)
    stats = TimingStats(size)
    for x in samples:
        stats.add(x)
    held = samples[-size:]
    np.testing.assert_array_equal(stats.values(), held)
    for q in (0, 1, 25, 50, 90, 99, 99.9, 100):
        assert stats.percentile(q) == pytest.approx(np.percentile(held, q), rel=1e-12, abs=0)
        # the interpolation between the same order statistics as before issue 16's sorted list
        srt = np.sort(held)
        h = (len(held) - 1) * (q / 100.0)
        lo = int(math.floor(h))
        hi = min(lo + 1, len(held) - 1)
        assert stats.percentile(q) == (srt[hi] if hi == lo else srt[lo] + (h - lo) * (srt[hi] - srt[lo]))
    assert stats.p50() == pytest.approx(np.median(held), rel=1e-12)
    assert stats.max() == held.max() and stats.mean() == pytest.approx(held.mean())
    assert len(stats) == min(n, size) and stats.total == n
    assert "p99" in stats.summary()


def test_timing_stats_empty_and_buffers_reused():
    stats = TimingStats(10)
    assert math.isnan(stats.p99()) and math.isnan(stats.max()) and math.isnan(stats.mean())
    buf, held = stats._buf, stats._sorted
    for i in range(25):
        stats.add(float(i))
        stats.p99()
    assert stats._buf is buf and stats._sorted is held and len(held) == 10  # nothing reallocated per tick
    stats.clear()
    assert len(stats) == 0
    with pytest.raises(ValueError):
        TimingStats(0)


@pytest.fixture
def gc_restored():
    was_enabled = gc.isenabled()
    yield
    gc.unfreeze()
    if was_enabled:
        gc.enable()


def make_cycles(n: int) -> None:
    for i in range(n):
        a: list = [i]
        a.append(a)


def test_gc_freeze_and_collect_in_slack(gc_restored):
    gc_freeze_after_startup()
    assert not gc.isenabled() and gc.get_freeze_count() > 0
    make_cycles(1000)
    assert gc.get_count()[0] >= 700
    assert collect_in_slack(1 * MS) == -1  # not enough slack: garbage waits
    assert gc.get_count()[0] >= 700
    assert collect_in_slack(8 * MS) == 0
    assert gc.get_count()[0] < 700
    assert collect_in_slack(8 * MS) == -1  # nothing due
    for _ in range(10):
        gc.collect(0)
    assert collect_in_slack(3 * MS) == -1  # gen 1 due, but it wants more slack; gen 0 not due
    assert collect_in_slack(8 * MS) == 1
    assert gc.get_count()[1] == 0


def test_measure_gc_cost(gc_restored):
    gc_freeze_after_startup()
    gen0 = measure_gc_ns(0)
    print(f"\ngc.collect(0) with 700 pending objects: {gen0 / 1000:.1f} us")
    assert 0 < gen0 < 2 * MS  # far below the gen-0 slack threshold
