"""SAFE during a walk sets the swing foot down on the plan first (docs/faults.md F28;
lddaemon/daemon/behaviour.py ``Behaviour.landing``), then holds on four feet: a stale state
(the walk resumes where the landing left it) and an e-stop (then the damped hold and LIMP).
Lockstep over memq (reproducible), flat ground, LG-F/ID."""

from __future__ import annotations

import dataclasses

import numpy as np
from ldlcm import daemon_status_t, operator_command_t, sim_truth_t

from lddaemon.core import protocol, transport
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.walking import LAND_SHORT_S
from lddaemon.harness.lockstep import LockstepPair

OUTAGE_S = 0.3  # [s] every state lost: longer than the rest of a swing, within resume_within_s
AFTER_S = 4.0  # [s] after the states come back (the link's verdict stops the walk ~1.3 s)
ESTOP_RUN_S = 3.5  # [s] after the e-stop: past safety.limp_after_s (3 s)


def _lose(pair: LockstepPair, loss: float) -> None:
    link = pair.runner.cfg.link
    pair.runner.set_link(dataclasses.replace(link, to_host=dataclasses.replace(link.to_host, loss=loss)))


class _MidSwing:
    """A walk stood up and walked for a second, stopped in lockstep at the middle of a swing
    (``leg`` in the air, touching down at plan time ``touchdown``)."""

    def __init__(self, tp: transport.Transport):
        self.status = tp.subscribe(transport.CH_STATUS, daemon_status_t)
        self.truth = tp.subscribe(transport.CH_SIM_TRUTH, sim_truth_t)
        self.cfgs = load_configs("daemon", {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5,
                                            "behaviour.walk_distance_m": 1.5})
        self.pair = LockstepPair(tp, self.cfgs, "flat", seed=0)
        d, w = self.pair.daemon, self.pair.daemon.walker
        while True:
            self.pair.period()
            st = self.status.take()
            if st is None or st.mode_name != "WALKING" or w.plan is None or w.walk_t < 1.0:
                continue
            ph = w.plan.phase_at(w.t)
            if ph.swing_leg >= 0 and 0.4 <= (w.t - ph.t0) / (ph.t1 - ph.t0) <= 0.6:
                break
        self.leg, self.touchdown = ph.swing_leg, ph.t1
        assert not self.truth.take().foot_contact[self.leg]  # in the air
        self.walk_gains = np.array(d.command.msg.k)

    def run(self, seconds: float) -> list[tuple]:
        """(mode, the command's gains as walking, swing foot down, fallen) per period."""
        d, out = self.pair.daemon, []
        for _ in range(round(seconds / self.cfgs.daemon.period_s)):
            self.pair.period()
            st, tr = self.status.take(), self.truth.take()
            out.append((st.mode_name, bool(np.array_equal(d.command.msg.k, self.walk_gains)),
                        bool(tr.foot_contact[self.leg]), bool(tr.fallen)))
        return out


def test_a_stale_state_mid_swing_sets_the_foot_down_then_the_walk_goes_on():
    tp = transport.Transport("memq://")
    try:
        m = _MidSwing(tp)
        d, w = m.pair.daemon, m.pair.daemon.walker
        distance0 = d.behaviour.distance
        _lose(m.pair, 0.999999)
        safe = m.run(OUTAGE_S)
        t_landed = w.t
        _lose(m.pair, 0.0)
        after = m.run(AFTER_S)
        m.pair.finish()
    finally:
        tp.close()
    in_safe = [s for s in safe if s[0] == "SAFE"]
    assert len(in_safe) >= len(safe) - 4, safe  # SAFE from the fourth tick (30 ms timeout)
    # The walk's own gains while it lands (not the damped hold's), the plan clock run to the
    # swing's touch-down and stopped there, the foot on the ground by the outage's end.
    assert all(s[1] for s in in_safe), safe
    assert abs(t_landed - (m.touchdown - LAND_SHORT_S)) < 1e-9, (t_landed, m.touchdown)
    assert safe[-1][2] and not any(s[3] for s in safe), safe
    # Resumed where the landing left it; the outage degraded the link (LINK_DEGRADED), so
    # the walk stops at its next four-leg stance, then goes on when the link is good.
    modes = [s[0] for s in after]
    assert modes[0] == "WALKING" and "BALANCING" in modes and modes[-1] == "WALKING", modes
    assert not any(s[3] for s in after)
    assert d.behaviour.distance - distance0 > 0.1


def test_an_estop_mid_swing_sets_the_foot_down_then_holds_then_goes_limp():
    tp = transport.Transport("memq://")
    try:
        m = _MidSwing(tp)
        hold_kp = m.cfgs.daemon.safety.hold_kp
        resume_ticks = round(m.cfgs.daemon.safety.resume_within_s / m.cfgs.daemon.period_s)
        estop = operator_command_t()
        estop.seq, estop.command = protocol.next_operator_seq(0), operator_command_t.ESTOP
        tp.publish(transport.CH_OPERATOR, estop)
        ticks = m.run(ESTOP_RUN_S)
        gains_at_end = np.array(m.pair.daemon.command.msg.k)
        m.pair.finish()
    finally:
        tp.close()
    modes = [s[0] for s in ticks]
    assert modes[0] == "SAFE" and modes[-1] == "LIMP", modes
    landing = ticks[:resume_ticks]
    assert all(s[0] == "SAFE" and s[1] for s in landing)  # the walk's gains while landing
    assert any(s[2] for s in landing)  # the swing foot set down
    held = [s for s in ticks[resume_ticks + 1:] if s[0] == "SAFE"]
    assert held and not any(s[1] for s in held)  # then the damped hold
    assert np.all(gains_at_end == 0.0) and hold_kp > 0  # LIMP
    # No fall while SAFE holds it: LIMP then lets the robot down onto its knees (the truth's
    # "fallen" is a knee on the ground).
    assert not any(s[3] for s in ticks if s[0] == "SAFE"), [(s[0], s[3]) for s in ticks if s[3]][:3]
