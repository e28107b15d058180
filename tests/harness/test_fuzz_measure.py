"""The live fuzz's measure of the daemon's loop (lddaemon/harness/fuzz.py): from the daemon's
own clock and tick counter in the statuses, so that statuses the fuzzer heard late or never
do not read as a stalled loop, and a stall of the loop does, wherever it falls."""

from __future__ import annotations

import pytest

from lddaemon.harness.fuzz import daemon_rate_windows
from lddaemon.harness.rig import daemon_tick_rate

PERIOD_US = 10_000  # the daemon's 100 Hz


def _statuses(seconds: float, stall_at_s: float | None = None, stall_s: float = 0.0) -> list[tuple[int, int]]:
    """(utime [us], tick) of a 100 Hz loop over ``seconds``, which stops for ``stall_s`` at
    ``stall_at_s`` (no ticks meanwhile, as when a tick hangs)."""
    stall = (-1, -1) if stall_at_s is None else (round(stall_at_s * 1e6), round((stall_at_s + stall_s) * 1e6))
    out, t, tick = [], 0, 0
    while t < seconds * 1e6:
        if stall[0] <= t < stall[1]:
            t = stall[1]
            continue
        out.append((t, tick))
        tick += 1
        t += PERIOD_US
    return out


def test_a_steady_loop_reads_100_hz_whatever_the_listener_lost():
    pts = _statuses(10.0)
    every_tenth = pts[::10]  # nine statuses in ten lost on the way
    burst_lost = pts[:300] + pts[550:]  # 2.5 s heard nothing
    for heard in (pts, every_tenth, burst_lost):
        rates = daemon_rate_windows(heard, 0, 10_000_000)
        # The tick counter over the daemon's clock: exact but for one period at a window's
        # bracket (a status 10 ms outside it), so within 1 %.
        assert rates and min(rates) == pytest.approx(100.0, rel=0.01), rates
    assert daemon_tick_rate(every_tenth) == pytest.approx(100.0, rel=0.01)


@pytest.mark.parametrize("stall_at_s", [3.0, 3.6, 4.95])
def test_a_stall_shows_in_the_second_it_overlaps(stall_at_s):
    pts = _statuses(10.0, stall_at_s=stall_at_s, stall_s=0.5)
    rates = daemon_rate_windows(pts, 0, 10_000_000)
    # Half a second without ticks: some bracketing span of 1-1.5 s holds it, so its rate is at
    # most 100 * (span - 0.5) / span, under 70 Hz for any such span.
    assert min(rates) < 70.0, rates
    assert max(rates) == pytest.approx(100.0, rel=0.01)


def test_too_few_statuses_give_no_rate():
    assert daemon_tick_rate([(0, 0)]) != daemon_tick_rate([(0, 0)])  # nan
    assert daemon_rate_windows([(0, 0)], 0, 500_000) == []
