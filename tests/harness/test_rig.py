"""The fault rig's loop rate (lddaemon/harness/rig.py ``tick_rate_hz``): the daemon's own
ticks over its own clock, as the statuses carry them, not the listener's arrival rate."""

from __future__ import annotations

import ldlcm
import pytest

from lddaemon.harness.rig import tick_rate_hz

PERIOD_US = 10_000  # the daemon's 100 Hz


def _status(utime_us: int, tick: int, arrival_ns: int) -> tuple[int, ldlcm.daemon_status_t]:
    st = ldlcm.daemon_status_t()
    st.utime, st.tick = utime_us, tick
    return arrival_ns, st


def test_statuses_heard_late_or_lost_do_not_lower_the_rate():
    # 2 s of a steady loop; the listener heard one status in five, all in a burst at the end
    # (its arrival rate: 40 statuses in a few ms, or, spread, 20 Hz).
    heard = [_status(k * PERIOD_US, k, 2_000_000_000 + k) for k in range(0, 200, 5)]
    assert tick_rate_hz(heard) == pytest.approx(100.0, rel=1e-9)


def test_a_stalled_loop_reads_slow():
    # 100 ticks, then a 1 s stall (no ticks), then 100 more: 199 tick intervals in 2.99 s.
    times = [k * PERIOD_US for k in range(100)] + [1_990_000 + k * PERIOD_US for k in range(100)]
    heard = [_status(t, k, t * 1000) for k, t in enumerate(times)]
    assert tick_rate_hz(heard) == pytest.approx(199 / 2.98, rel=1e-9)
    assert tick_rate_hz(heard) < 70.0


def test_out_of_order_arrivals_are_sorted_by_the_daemon_s_clock():
    heard = [_status(k * PERIOD_US, k, 0) for k in (3, 0, 2, 1, 9)]
    assert tick_rate_hz(heard) == pytest.approx(100.0, rel=1e-9)


def test_fewer_than_two_statuses_give_no_rate():
    r = tick_rate_hz([_status(0, 0, 0)])
    assert r != r  # nan
