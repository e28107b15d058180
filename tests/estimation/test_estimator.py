"""The trunk estimator's VICON outlier gate (docs/faults.md, bug 4): one corrupted
frame (a flipped attitude, a jumped position) is rejected instead of tilting the
estimate into a false fall; a pose that stays where it jumped is believed again."""

import math

import numpy as np

from lddaemon.estimation.estimator import EstimatorConfig, TrunkEstimator

LEVEL = (0.0, 0.0, 0.0, 1.0)
FLIPPED = (0.0, 1.0, 0.0, 0.0)  # 180 deg about y (the campaign's case 4f)
SPEED_MPS = 0.08  # walking: 0.8 mm per 10 ms frame


def tilt_deg(quat_xyzw) -> float:
    """Angle [deg] between the trunk's z axis and W's z axis."""
    x, y, _, _ = quat_xyzw
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def walked(est: TrunkEstimator, frames: range) -> None:
    for k in frames:
        assert est.update_mocap(k, (SPEED_MPS * 0.01 * k, 0.0, 0.12), LEVEL, 0)


def test_a_flipped_frame_is_rejected_and_leaves_the_attitude_alone():
    est = TrunkEstimator(EstimatorConfig())
    walked(est, range(20))
    assert not est.update_mocap(20, (SPEED_MPS * 0.2, 0.0, 0.12), FLIPPED, 0)
    assert est.mocap_rejected == 1
    assert tilt_deg(est.estimate.quat_WB) < 1e-9  # without the gate: 36 deg (> fall_tilt 35)
    walked(est, range(21, 30))  # the next good frames are taken
    assert est.mocap_rejected == 1


def test_a_jumped_position_is_rejected():
    est = TrunkEstimator(EstimatorConfig())
    walked(est, range(20))
    assert not est.update_mocap(20, (0.3, 0.0, 0.12), LEVEL, 0)
    assert est.update_mocap(21, (SPEED_MPS * 0.21, 0.0, 0.12), LEVEL, 0)


def test_a_pose_that_stays_where_it_jumped_is_believed_again():
    cfg = EstimatorConfig()
    est = TrunkEstimator(cfg)
    walked(est, range(20))
    moved = (0.5, 0.2, 0.12)  # the robot was carried
    taken = [est.update_mocap(20 + k, moved, LEVEL, 0) for k in range(cfg.mocap_relock_frames + 2)]
    assert taken[:cfg.mocap_relock_frames] == [False] * cfg.mocap_relock_frames
    assert taken[cfg.mocap_relock_frames:] == [True, True]
    # believed from a standstill: no velocity from the jump
    assert np.allclose(est._v_mocap, 0.0)
