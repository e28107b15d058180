"""lddaemon.harness.lockstep.lockstep_pair: simulator and daemon in one thread over memq://
(the demo's fallback without network namespaces): the daemon stands the robot up."""

import dataclasses
import math

from ldlcm import daemon_status_t, robot_state_t, sim_truth_t

from lddaemon.core import transport
from lddaemon.daemon.config import load_configs
from lddaemon.harness.lockstep import LockstepPair, lockstep_pair

SIM_S = 6.0  # [s] simulated: stand-up (behaviour.standup_s = 2 s) + balancing, with margin
MIN_BALANCING_S = 2.0  # [s] simulated time the daemon must have been balancing at the end
MIN_TRUNK_Z = 0.12  # [m] trunk origin above the floor when standing (sitting/lying is lower)


def test_pair_stands_up_over_memq():
    tp = transport.Transport("memq://")
    # Subscribers of the caller share the one transport with the pair.
    status = tp.subscribe(transport.CH_STATUS, daemon_status_t)
    state = tp.subscribe(transport.CH_STATE, robot_state_t)
    truth = tp.subscribe(transport.CH_SIM_TRUTH, sim_truth_t)
    cfgs = load_configs("daemon", {"behaviour.auto_walk": False})
    balancing_since = math.nan
    periods = 0
    t = 0.0
    try:
        for t in lockstep_pair(tp, cfgs, scenario="course", duration_s=SIM_S):
            periods += 1
            st = status.take()
            assert st is not None, f"no daemon status in the period ending at {t:.2f} s"
            if st.mode_name == "BALANCING" and math.isnan(balancing_since):
                balancing_since = t
            elif st.mode_name != "BALANCING":
                balancing_since = math.nan
    finally:
        tp.close()
    assert abs(t - SIM_S) < 1e-9 and periods == round(SIM_S / cfgs.daemon.period_s)
    # one state per period, each answered by the daemon (lockstep)
    assert state.count == periods and status.count == periods
    assert state.msg.command_seq > 0
    assert not state.msg.status & robot_state_t.FROZEN
    assert SIM_S - balancing_since >= MIN_BALANCING_S, f"balancing since {balancing_since} s"
    assert status.msg.fault_names in ("", "DEADLINE"), status.msg.fault_names
    assert not truth.msg.fallen and truth.msg.qpos[2] > MIN_TRUNK_Z


def test_a_lost_state_still_gets_its_tick():
    """A state lost on the simulated up link gets a daemon tick on the state before, as the
    real-time loop's deadline gives it: a command every period, so that the robot's
    watchdog never freezes it (before session 13 it froze hundreds of times in 30 walks at
    60 % state loss), and the state's age counts a period per such tick: STALE_STATE once
    it passes safety.state_timeout_ms, as in real time. Lockstep over memq, balancing."""
    tp = transport.Transport("memq://")
    state = tp.subscribe(transport.CH_STATE, robot_state_t)
    status = tp.subscribe(transport.CH_STATUS, daemon_status_t)
    cfgs = load_configs("daemon", {"behaviour.auto_walk": False})
    period = cfgs.daemon.period_s

    def lose(pair, loss):
        pair.runner.set_link(dataclasses.replace(pair.runner.cfg.link, to_host=dataclasses.replace(
            pair.runner.cfg.link.to_host, loss=loss)))

    try:
        pair = LockstepPair(tp, cfgs, "flat", seed=0)
        for _ in range(round(3.0 / period)):  # stand up, then lose half the states
            pair.period()
        lose(pair, 0.5)
        ticks0, states0 = pair.daemon.tick_count, state.count
        periods = round(2.0 / period)
        for _ in range(periods):
            pair.period()
        received = state.count - states0
        ticks = pair.daemon.tick_count - ticks0
        freezes = pair.daemon.health.watchdog_freezes
        lose(pair, 0.999999)  # then all of them: stale after the timeout, not before
        n0 = pair.daemon.health.ticks_without_state  # the last state may be one already lost
        stale = []
        for _ in range(8):
            pair.period()
            stale.append(bool(status.take().faults & daemon_status_t.STALE_STATE))
        pair.finish()
    finally:
        tp.close()
    assert received < 0.7 * periods  # about half the states were lost on the way ...
    assert ticks == periods  # ... and every period had its tick
    assert freezes == 0
    # the last state's age: n0 + 1, n0 + 2, ... periods; stale once beyond the timeout (30 ms)
    timeout_ticks = round(cfgs.daemon.safety.state_timeout_ms * 1e-3 / period)
    assert stale == [n0 + k + 1 > timeout_ticks for k in range(8)], (n0, stale)
