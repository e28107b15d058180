"""SAFE on a stale state mid-swing sets the swing foot down on the plan first (docs/faults.md
F28; lddaemon/daemon/behaviour.py ``Behaviour.landing``), then holds on four feet; the walk
resumes where the landing left it. Lockstep over memq (reproducible), flat ground, LG-F/ID."""

from __future__ import annotations

import dataclasses

import numpy as np
from ldlcm import daemon_status_t, sim_truth_t

from lddaemon.core import transport
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.walking import LAND_SHORT_S
from lddaemon.harness.lockstep import LockstepPair

OUTAGE_S = 0.3  # [s] every state lost: longer than the rest of a swing, within resume_within_s
AFTER_S = 4.0  # [s] after the states come back (the link's verdict stops the walk ~1.3 s)


def _lose(pair: LockstepPair, loss: float) -> None:
    link = pair.runner.cfg.link
    pair.runner.set_link(dataclasses.replace(link, to_host=dataclasses.replace(link.to_host, loss=loss)))


def test_a_stale_state_mid_swing_sets_the_foot_down_then_the_walk_goes_on():
    tp = transport.Transport("memq://")
    status = tp.subscribe(transport.CH_STATUS, daemon_status_t)
    truth = tp.subscribe(transport.CH_SIM_TRUTH, sim_truth_t)
    cfgs = load_configs("daemon", {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5,
                                   "behaviour.walk_distance_m": 1.5})
    period = cfgs.daemon.period_s
    try:
        pair = LockstepPair(tp, cfgs, "flat", seed=0)
        d, w = pair.daemon, pair.daemon.walker
        # Walk for a second, then wait for the middle of a swing.
        while True:
            pair.period()
            st = status.take()
            if st is None or st.mode_name != "WALKING" or w.plan is None or w.walk_t < 1.0:
                continue
            ph = w.plan.phase_at(w.t)
            if ph.swing_leg >= 0 and 0.4 <= (w.t - ph.t0) / (ph.t1 - ph.t0) <= 0.6:
                break
        leg, touchdown = ph.swing_leg, ph.t1
        assert not truth.take().foot_contact[leg]  # in the air when the states stop
        gains = np.array(d.command.msg.k)
        distance0 = d.behaviour.distance
        _lose(pair, 0.999999)
        safe = []  # (mode, gains as walking, swing foot down) per period of the outage
        for _ in range(round(OUTAGE_S / period)):
            pair.period()
            st, tr = status.take(), truth.take()
            safe.append((st.mode_name, bool(np.array_equal(d.command.msg.k, gains)),
                         bool(tr.foot_contact[leg]), bool(tr.fallen)))
        t_landed = w.t
        _lose(pair, 0.0)
        modes, fallen = [], False
        for _ in range(round(AFTER_S / period)):
            pair.period()
            modes.append(status.take().mode_name)
            fallen = fallen or bool(truth.take().fallen)
        pair.finish()
    finally:
        tp.close()
    in_safe = [s for s in safe if s[0] == "SAFE"]
    assert len(in_safe) >= len(safe) - 4, safe  # SAFE from the fourth tick (30 ms timeout)
    # The walk's own gains while it lands (not the damped hold's), the plan clock run to the
    # swing's touch-down and stopped there, the foot on the ground by the outage's end.
    assert all(s[1] for s in in_safe), safe
    assert abs(t_landed - (touchdown - LAND_SHORT_S)) < 1e-9, (t_landed, touchdown)
    assert safe[-1][2] and not any(s[3] for s in safe), safe
    # Resumed: walking again within a few ticks, on, no fall.
    # Resumed where the landing left it; the outage degraded the link (LINK_DEGRADED), so
    # the walk stops at its next four-leg stance, then goes on when the link is good.
    assert modes[0] == "WALKING" and "BALANCING" in modes and modes[-1] == "WALKING", modes
    assert not fallen
    assert d.behaviour.distance - distance0 > 0.1
