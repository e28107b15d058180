"""End-to-end: the daemon detects falls the tilt check misses, and none in good walks.

Lockstep over memq:// (simulator and daemon in this one thread, bit-reproducible
for the seed), real MuJoCo and Pinocchio. The simulator's truth (``fallen``: the
trunk or a knee on the terrain) is read here, by the test, to confirm that the
robot really fell; the daemon never sees it.
"""

from __future__ import annotations

import json
import logging
import math

import pytest

from lddaemon.core import transport
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.supervisor import Fault, Mode
from lddaemon.estimation.falls import tilt_deg
from lddaemon.harness.experiment import WalkMonitor, goal_walk_in_process
from lddaemon.harness.lockstep import LockstepPair

WALK_BEFORE_FAILURE_S = 3.0  # [s] of walking before the motors give way (a few steps)
# [N m] every joint's torque limit from then on: standing needs ~0.2-0.4 N m at the knees
# and hips (2.7 kg on four legs), so the legs fold under the trunk and it comes down level.
WEAK_TORQUE_NM = 0.15
# [s] from the failure to the latched FALL. Measured 0.41 s: ~0.25 s for the trunk to
# come down, then the 0.2 s debounce (config/daemon.yaml fall.contact_debounce_s);
# the bound leaves more than twice that.
DETECTION_BOUND_S = 1.0
# [s] the simulator must see the trunk or a knee on the ground within this of the
# failure (measured 0.42 s): the robot did fall, this is no false alarm.
TRUTH_FALL_BOUND_S = 1.5
SIM_LIMIT_S = 20.0  # [s] simulated: stand-up and balance (~3 s) + the walk + the fall


@pytest.mark.slow
def test_motors_giving_way_mid_walk_latch_a_fall_the_tilt_check_misses(caplog):
    tp = transport.Transport("memq://")
    monitor = WalkMonitor(tp)
    cfgs = load_configs("daemon", {"behaviour.auto_walk": True, "controller": "LG-F/ID",
                                       "behaviour.walk_distance_m": 2.0})
    tilt_limit = cfgs.daemon.fall.tilt_deg
    caplog.set_level(logging.WARNING, logger="lddaemon")
    pair = LockstepPair(tp, cfgs, "flat", seed=0)
    daemon, sim = pair.daemon, pair.runner.sim
    walk_t0 = failed_t = fall_t = truth_fall_t = None
    max_tilt = 0.0  # truth tilt [deg] from the failure to the latched FALL
    try:
        while sim.t < SIM_LIMIT_S and (fall_t is None or truth_fall_t is None):
            pair.period()
            if walk_t0 is None and daemon.supervisor.mode == Mode.WALKING:
                walk_t0 = sim.t
            if walk_t0 is not None and failed_t is None and sim.t >= walk_t0 + WALK_BEFORE_FAILURE_S:
                assert not daemon.supervisor.faults.active & Fault.FALL, "FALL while walking normally"
                sim.servo.torque_limit[:] = WEAK_TORQUE_NM  # from the next command on (10 ms)
                failed_t = sim.t
            if failed_t is None:
                continue
            if fall_t is None:
                max_tilt = max(max_tilt, tilt_deg(sim.data.xmat[sim.trunk_id].reshape(3, 3)))
                if daemon.supervisor.faults.active & Fault.FALL:
                    fall_t = sim.t
                    assert daemon.supervisor.mode == Mode.SAFE
            if truth_fall_t is None and monitor.truth is not None and monitor.truth.fallen:
                truth_fall_t = sim.t
        pair.finish()
    finally:
        tp.close()
    assert failed_t is not None, "the walk never started"
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("fall detected")]
    def after(t):
        return None if t is None else round(t - failed_t, 3)

    print(json.dumps({"failure_s": round(failed_t, 3), "fall_latched_after_s": after(fall_t),
                      "truth_fall_after_s": after(truth_fall_t),
                      "max_truth_tilt_deg": round(max_tilt, 1), "log": lines}))
    assert fall_t is not None and fall_t - failed_t <= DETECTION_BOUND_S, "no FALL latched in time"
    assert truth_fall_t is not None and truth_fall_t - failed_t <= TRUTH_FALL_BOUND_S
    assert max_tilt < tilt_limit, "the robot tilted past the tilt limit: not the fall this test is about"
    assert len(lines) == 1 and "tilt:" not in lines[0], lines  # one line, a criterion other than tilt


@pytest.mark.slow
def test_the_demo_walk_on_the_course_raises_no_fall():
    """A goal that turns, across the course's unperceived 2-4 cm blocks (the demo's goal
    before it took the scenario's own): no FALL, and the margins."""
    cfgs = load_configs("daemon", {"behaviour.auto_walk": False, "controller": "LG-F/ID"})
    daemon, monitor = goal_walk_in_process(cfgs, "course", (1.2, 0.25, 45.0))
    s = monitor.summary("LG-F/ID")
    ex = daemon.health.falls.extremes
    print(json.dumps({**{k: round(v, 4) for k, v in ex.items()}, "distance_m": s["distance_m"],
                      "reached": s["reached"], "falls": s["falls"]}))
    assert monitor.walked and s["reached"], s["walk_reason"]
    assert s["falls"] == 0 and "FALL" not in s["final_faults"]
    fc = cfgs.daemon.fall
    assert math.isfinite(ex["trunk_height"]), "the criteria were never evaluated"
    assert ex["trunk_height"] > fc.trunk_min_height_m and ex["clearance"] > fc.body_clearance_m
