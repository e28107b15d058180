"""lddaemon.harness.lockstep.lockstep_pair: simulator and daemon in one thread over memq://
(the demo's fallback without network namespaces): the daemon stands the robot up."""

import math

from ldlcm import daemon_status_t, robot_state_t, sim_truth_t

from lddaemon.core import transport
from lddaemon.daemon.config import load_configs
from lddaemon.harness.lockstep import lockstep_pair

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
