"""Standing up works on every shipped scenario: the daemon stands the robot up where sim_robot
places it (feet on the terrain at the scenario's start) and it balances, no fall, the trunk at
the commanded height above its feet.

Lockstep over memq:// (simulator and daemon in this process, bit-reproducible; about 1 s of
wall time per run): stand-up (``behaviour.standup_s``) with the stand-up controller, then
balancing with the walking controller; no walk is sent (``auto_walk`` off).
"""

from __future__ import annotations

import math

import ldlcm
import numpy as np
import pytest

from lddaemon.control.controllers import ControllerConfig
from lddaemon.core import config, robot, transport
from lddaemon.daemon.config import load_configs
from lddaemon.harness.experiment import WalkMonitor
from lddaemon.harness.lockstep import LockstepPair
from lddaemon.planning.params import PlannerConfig
from sim_robot.scenarios import load_scenario, scenario_names

BALANCE_FOR_S = 1.0  # [s] of balancing the robot must hold after the stand-up
RUN_S = 5.0  # [s] simulated: wait for the first states, stand up (2 s), balance
# [m] trunk origin above the mean foot centre vs the planner's trunk_height: the stance sags
# under the weight (measured on flat ground: LG-F/ID 1.0 mm, HG-PD 2.4 mm, no feedforward) and
# on the 10 deg incline by 2.9 / 4.4 mm (the pitched stance); 8 mm leaves room for seeds.
HEIGHT_TOL_M = 0.008
DRIFT_TOL_M = 0.02  # [m] horizontal trunk motion from where it stood up: no sliding or tipping
TILT_TOL_DEG = 5.0  # [deg] trunk roll/pitch beyond the floor's incline


def stand(scenario: str, controller: str) -> dict:
    cfgs = load_configs("daemon", {"behaviour.auto_walk": False, "controller": controller})
    tp = transport.Transport("memq://")
    monitor = WalkMonitor(tp)
    balancing_since = None
    xy_at_balance = None
    try:
        pair = LockstepPair(tp, cfgs, scenario)
        while pair.period() < RUN_S and not monitor.falls:
            if monitor.status is not None and monitor.status.mode == ldlcm.daemon_status_t.BALANCING:
                if balancing_since is None:
                    balancing_since = monitor.t
                    xy_at_balance = np.array(monitor.truth.qpos[0:2])
            else:
                balancing_since = None
        pair.finish()
    finally:
        tp.close()
    q = monitor.truth
    w, x, y, z = q.qpos[3:7]
    return {
        "falls": monitor.falls,
        "mode": monitor.status.mode_name,
        "balanced_s": 0.0 if balancing_since is None else monitor.t - balancing_since,
        "height_m": float(q.qpos[2] - np.mean(np.asarray(q.p_WF)[:, 2])),
        "drift_m": (float(np.hypot(*(np.array(q.qpos[0:2]) - xy_at_balance)))
                    if xy_at_balance is not None else None),
        "roll_deg": math.degrees(math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))),
        "pitch_deg": math.degrees(math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))),
        "friction_ratio": monitor.status.friction_ratio,
        "faults": monitor.status.fault_names,
        "lam_W": pair.daemon.wbc.lam_W.copy(),  # eq. 7's forces of the last command [N]
    }


@pytest.mark.parametrize("controller", ["LG-F/ID", "HG-PD"])
@pytest.mark.parametrize("scenario", scenario_names())
def test_stands_up_and_balances_on_every_scenario(scenario, controller):
    s = stand(scenario, controller)
    print(scenario, controller, s)
    trunk_height = config.load(PlannerConfig, "planner").trunk_height
    slope_deg = load_scenario(scenario).floor.slope_deg
    assert s["falls"] == 0 and s["mode"] == "BALANCING", s
    assert s["balanced_s"] >= BALANCE_FOR_S, s
    assert abs(s["height_m"] - trunk_height) <= HEIGHT_TOL_M, s
    assert s["drift_m"] <= DRIFT_TOL_M, s
    assert abs(s["roll_deg"]) <= TILT_TOL_DEG and abs(s["pitch_deg"]) <= slope_deg + TILT_TOL_DEG, s


@pytest.mark.parametrize("scenario", ["flat", "slope"])
def test_the_friction_the_stance_needs_is_reported(scenario):
    """The status' friction_ratio is eq. 7's last forces against the incline's normal,
    computed here from the scenario's geometry (not the height map the daemon uses); the
    forces carry the weight; no FRICTION flag below the configured coefficient."""
    s = stand(scenario, "LG-F/ID")
    lam = s.pop("lam_W")
    print(scenario, s, "\n", np.round(lam, 2))
    theta = math.radians(load_scenario(scenario).floor.slope_deg)
    n = np.array([-math.sin(theta), 0.0, math.cos(theta)])  # uphill towards +x
    fn = lam @ n
    ratio = float(np.max(np.linalg.norm(lam - fn[:, None] * n, axis=1) / fn))
    # The height map's normals come from central differences of a plane: exact to rounding
    # of its float32 heights.
    assert s["friction_ratio"] == pytest.approx(ratio, abs=1e-4), s
    assert lam[:, 2].sum() == pytest.approx(robot.TOTAL_MASS * robot.GRAVITY, rel=0.05)  # at rest
    controller = config.load(ControllerConfig, "controller")
    assert (s["friction_ratio"] > controller.friction_coefficient) == ("FRICTION" in s["faults"]), s
