"""sd_notify end to end: the daemon as a real process, a real notify socket (issue 7).

``python -m lddaemon`` runs with ``$NOTIFY_SOCKET`` pointing at a datagram
socket this test owns (as systemd's) and ``$WATCHDOG_USEC``; a fake robot
publishes states at 100 Hz. Checked in one daemon lifetime:

* no READY=1 (and no WATCHDOG=1) while no robot state has arrived; READY=1,
  once, after the first state;
* WATCHDOG=1 while healthy, never more than WATCHDOG_USEC apart;
* none while the input is stale (the loop keeps ticking but is sick), none
  while the process is stopped (SIGSTOP: the loop itself stalls), and pings
  again after each;
* STOPPING=1 on SIGTERM, as the last datagram, and exit code 0.
"""

from __future__ import annotations

import signal
import time

from ldlcm import daemon_status_t

from .harness import NS, FakeRobot, Listener, NotifyManager, daemon_proc, wait_until

# -> the daemon pings every 200 ms (half the timeout). The timeout leaves the
# loaded test machine as much margin for a late ping as the interval itself.
WATCHDOG_USEC = 400_000
STARTUP_S = 30.0  # [s] process start-up: imports, models (~1 s unloaded)
NO_ROBOT_TICKS = 50  # ticks observed without a robot before it is started
HEALTHY_S = 1.2  # [s] healthy window in which pings are counted (6 nominal)
STALL_S = 1.0  # [s] states withheld (5 ping intervals)
SIGSTOP_S = 0.6  # [s] process stopped (3 ping intervals)
# A ping sent by a tick just before the stale state was detected may be
# stamped by our receiver thread a little after the status that reports it.
EDGE_MARGIN_NS = 100_000_000


def test_notify_ready_watchdog_stopping(tmp_path, udpm_url):
    manager = NotifyManager(tmp_path / "notify")
    listener = Listener(udpm_url)
    daemon = daemon_proc(udpm_url, tmp_path / "daemon.log", env=manager.env(WATCHDOG_USEC))
    robot = None
    try:
        # -- no robot: the daemon ticks, but is neither ready nor pinging.
        wait_until(lambda: len(listener.statuses) >= NO_ROBOT_TICKS, STARTUP_S,
                   "the daemon's status without a robot")
        assert all(st.mode == daemon_status_t.WAITING and st.state_age_ms == -1.0
                   and st.faults & daemon_status_t.STALE_STATE for _, st in listener.statuses)
        assert not manager.times("READY=1") and not manager.times("WATCHDOG=1"), manager.messages

        # -- first state: READY=1.
        t_robot = time.monotonic_ns()
        robot = FakeRobot(udpm_url)
        wait_until(lambda: manager.times("READY=1"), 10.0, "READY=1 after the first state")
        t_ready = manager.times("READY=1")[0]
        first_state_t = listener.states[0][0]
        assert t_ready > t_robot and t_ready >= first_state_t - EDGE_MARGIN_NS
        assert not manager.times("WATCHDOG=1", 0, t_ready), "pinged before READY=1"

        # -- healthy: pings at half the watchdog timeout, never a gap systemd would kill for.
        time.sleep(HEALTHY_S)
        t_healthy_end = time.monotonic_ns()
        pings = manager.times("WATCHDOG=1", t_ready, t_healthy_end)
        gaps_ms = [(b - a) / 1e6 for a, b in zip([t_ready, *pings], pings, strict=False)]
        print(f"healthy: {len(pings)} pings in {HEALTHY_S} s, max gap {max(gaps_ms):.0f} ms")
        assert len(pings) >= HEALTHY_S / (WATCHDOG_USEC * 1e-6 / 2) / 2  # >= half the nominal
        assert max(gaps_ms) < WATCHDOG_USEC / 1000

        # -- stale input: the loop keeps ticking (status says STALE_STATE) but stops pinging.
        n_before = len(listener.statuses)
        robot.pause()
        i_stale, _ = listener.wait_status(lambda st: st.faults & daemon_status_t.STALE_STATE,
                                          5.0, "STALE_STATE", after=n_before)
        t_stale = listener.statuses[i_stale][0]
        time.sleep(STALL_S)
        t_resume = time.monotonic_ns()
        robot.resume()
        sick = [st for t, st in listener.statuses[i_stale:] if t < t_resume]
        stale_pings = manager.times("WATCHDOG=1", t_stale + EDGE_MARGIN_NS, t_resume)
        print(f"stale input: {len(sick)} sick ticks, {len(stale_pings)} pings")
        assert len(sick) >= STALL_S / 0.01 / 2 and all(
            st.faults & daemon_status_t.STALE_STATE for st in sick)
        assert stale_pings == []
        wait_until(lambda: manager.times("WATCHDOG=1", t_resume), 5.0, "pings after the stall")

        # -- the process stops (SIGSTOP): no pings until it continues, then pings again.
        time.sleep(0.1)
        t_sigstop = time.monotonic_ns()
        daemon.send(signal.SIGSTOP)
        time.sleep(SIGSTOP_S)
        t_sigcont = time.monotonic_ns()
        daemon.send(signal.SIGCONT)
        assert manager.times("WATCHDOG=1", t_sigstop + EDGE_MARGIN_NS, t_sigcont) == []
        wait_until(lambda: manager.times("WATCHDOG=1", t_sigcont), 5.0, "pings after SIGCONT")
        # The loop says why its tick came late (lddaemon/daemon/slow_ticks.py): stopped, the
        # process used no CPU, so neither its own work nor another thread was the cause.
        slow = [line for line in daemon.log_text().splitlines() if "slow tick" in line]
        stopped = [line for line in slow if "off the CPU" in line
                   and float(line.split("started ")[1].split(" ms")[0]) >= 0.8 * SIGSTOP_S * 1e3]
        assert stopped, slow

        # -- SIGTERM: STOPPING=1, last; exit code 0.
        t_term = time.monotonic_ns()
        rc = daemon.stop()
        assert rc == 0, daemon.log_text()[-3000:]
        wait_until(lambda: manager.times("STOPPING=1"), 5.0, "STOPPING=1")
        time.sleep(0.1)
        firsts = [m.split("\n", 1)[0] for _, m in manager.messages]
        assert firsts.count("READY=1") == 1 and firsts.count("STOPPING=1") == 1, firsts
        assert firsts[-1] == "STOPPING=1", firsts[-5:]
        assert manager.times("STOPPING=1")[0] > t_term
    finally:
        daemon.kill()
        if robot is not None:
            robot.close()
        listener.close()
        manager.close()
    print(f"READY=1 {(t_ready - first_state_t) / 1e6:.0f} ms after the first state was sent; "
          f"{len(manager.times('WATCHDOG=1'))} pings in all; {len(listener.statuses)} ticks; "
          f"{(time.monotonic_ns() - t_robot) / NS:.1f} s with a robot")
