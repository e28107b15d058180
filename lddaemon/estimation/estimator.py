"""Trunk state estimation from motion capture, IMU and joint sensors (pure numpy).

Inputs per control tick: the newest robot state (joint angles and rates, IMU,
foot forces) and the newest motion-capture frame. No simulator truth.

* **Orientation** R_WB: the IMU quaternion between frames (the robot's own
  attitude filter, drift-free in roll/pitch), corrected in yaw and drift by the
  VICON orientation with a complementary filter whenever a fresh frame arrives.
* **Position** p_WB: the VICON trunk position of the newest fresh frame,
  extrapolated over its latency (capture time to now) with the velocity
  estimate; stale frames (age > 0) are not used again.
* **Linear velocity** v_WB_W: VICON position differences divided by the frame
  time (frame-number gaps count as dropped frames, so a gap does not inflate
  the velocity), low-pass filtered and fused with the IMU specific force
  rotated to W plus gravity (complementary filter: the IMU carries the high
  frequencies, VICON the low ones).
* **Angular velocity** w_WB_B: the IMU gyro, lightly low-pass filtered.
* **Joint rates**: the robot's qd, lightly low-pass filtered.
* **Contact**: a foot is in contact when the normal part of its measured force
  exceeds a threshold; the controller combines this with the plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lddaemon.robot import GRAVITY, NUM_JOINTS, NUM_LEGS, rotation_from_quat_xyzw


@dataclass(frozen=True)
class EstimatorConfig:
    """Filter constants (config/daemon.yaml, ``estimator``).

    Time constants in seconds; ``mocap_period`` the nominal VICON frame period
    [s]; ``contact_force`` the normal force [N] above which a foot counts as
    in contact; ``yaw_gain`` / ``tilt_gain`` the fraction of the VICON-IMU
    orientation error corrected per fresh frame.
    """

    mocap_period: float = 0.01
    velocity_time_constant: float = 0.03
    gyro_time_constant: float = 0.005
    joint_rate_time_constant: float = 0.0
    orientation_gain: float = 0.2
    contact_force: float = 1.5

    def __post_init__(self):
        for name in ("mocap_period", "velocity_time_constant", "gyro_time_constant",
                     "joint_rate_time_constant", "contact_force"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.mocap_period <= 0.0:
            raise ValueError("mocap_period must be > 0")
        if not 0.0 <= self.orientation_gain <= 1.0:
            raise ValueError(f"orientation_gain must be in [0, 1], got {self.orientation_gain}")


def _lowpass_alpha(dt: float, tau: float) -> float:
    """Weight of the new sample in a first-order low-pass of time constant tau."""
    return 1.0 if tau <= 0.0 else dt / (tau + dt)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def quat_slerp_towards(q_from: np.ndarray, q_to: np.ndarray, fraction: float) -> np.ndarray:
    """Rotate ``q_from`` a ``fraction`` of the way to ``q_to`` (both x, y, z, w)."""
    err = quat_multiply(q_to, quat_conjugate(q_from))
    if err[3] < 0.0:
        err = -err
    angle = 2.0 * np.arctan2(np.linalg.norm(err[:3]), err[3])
    if angle < 1e-12:
        return q_to.copy()
    axis = err[:3] / np.linalg.norm(err[:3])
    half = 0.5 * fraction * angle
    step = np.concatenate([axis * np.sin(half), [np.cos(half)]])
    out = quat_multiply(step, q_from)
    return out / np.linalg.norm(out)


@dataclass
class TrunkEstimate:
    """Estimated robot state at ``t`` [s, robot clock].

    p_WB [m] and quat_WB (x, y, z, w) of the trunk in W; v_WB_W [m/s] in W;
    w_WB_B [rad/s] in B; q, qd (12,) joint angles [rad] / rates [rad/s] in API
    order; contact (4,) bool in leg order; foot_force_W (4, 3) [N] ground force
    on each foot in W; mocap_age [s] from the capture of the pose in use to
    ``t`` (inf before the first).
    """

    t: float
    p_WB: np.ndarray
    quat_WB: np.ndarray
    v_WB_W: np.ndarray
    w_WB_B: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    contact: np.ndarray
    foot_force_W: np.ndarray
    mocap_age: float

    @property
    def R_WB(self) -> np.ndarray:
        return rotation_from_quat_xyzw(self.quat_WB)

    def roll_pitch(self) -> tuple[float, float]:
        """Trunk roll and pitch [rad] (ZYX Euler angles)."""
        R = self.R_WB
        return float(np.arctan2(R[2, 1], R[2, 2])), float(-np.arcsin(np.clip(R[2, 0], -1.0, 1.0)))


class TrunkEstimator:
    """Fuses VICON, IMU and joint data into a :class:`TrunkEstimate`."""

    def __init__(self, config: EstimatorConfig):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._has_pose = False
        self._last_frame: int | None = None
        self._last_frame_pos = np.zeros(3)
        self._p_mocap = np.zeros(3)
        self._v_mocap = np.zeros(3)
        self.estimate = TrunkEstimate(
            t=0.0, p_WB=np.zeros(3), quat_WB=np.array([0.0, 0.0, 0.0, 1.0]), v_WB_W=np.zeros(3),
            w_WB_B=np.zeros(3), q=np.zeros(NUM_JOINTS), qd=np.zeros(NUM_JOINTS),
            contact=np.zeros(NUM_LEGS, dtype=bool), foot_force_W=np.zeros((NUM_LEGS, 3)),
            mocap_age=np.inf)
        self._imu_to_vicon = np.array([0.0, 0.0, 0.0, 1.0])  # yaw/drift correction of the IMU attitude

    @property
    def has_pose(self) -> bool:
        return self._has_pose

    def update_mocap(self, frame_number: int, p_WB: np.ndarray, quat_WB: np.ndarray,
                     age: int) -> None:
        """Feed a motion-capture frame (call only for new frame numbers).

        ``age`` is the trunk's age in frames (0 fresh); stale or never-seen
        poses are ignored.
        """
        if age != 0:
            return
        cfg = self.config
        if self._last_frame is not None and frame_number > self._last_frame:
            dt = (frame_number - self._last_frame) * cfg.mocap_period
            v_meas = (p_WB - self._last_frame_pos) / dt
            alpha = _lowpass_alpha(dt, cfg.velocity_time_constant)
            self._v_mocap += alpha * (v_meas - self._v_mocap)
        self._last_frame = frame_number
        self._last_frame_pos = np.array(p_WB, dtype=float)
        self._p_mocap = self._last_frame_pos
        quat = np.asarray(quat_WB, dtype=float) / np.linalg.norm(quat_WB)
        if not self._has_pose:
            self.estimate.quat_WB = quat
            self.estimate.v_WB_W = self._v_mocap.copy()
        else:
            # Correct the attitude a fraction of the way towards VICON.
            self.estimate.quat_WB = quat_slerp_towards(self.estimate.quat_WB, quat, cfg.orientation_gain)
        self._has_pose = True

    def update_robot(self, t: float, q: np.ndarray, qd: np.ndarray, gyro_B: np.ndarray,
                     acc_B: np.ndarray, foot_force_L: np.ndarray, mocap_latency: float,
                     R_WL: np.ndarray | None = None) -> TrunkEstimate:
        """Feed a robot state sample at robot time ``t`` [s] and return the estimate.

        ``mocap_latency`` [s]: age of the newest pose, from its capture to this
        sample (the caller combines the host receive time and the latency the
        motion capture reports, so no clock has to be shared).
        ``foot_force_L`` (4, 3) [N] in each lower-leg frame; ``R_WL`` (4, 3, 3)
        lower-leg orientations (from the model at the previous estimate) to
        express them in W; without it the forces are taken as world-aligned.
        """
        cfg = self.config
        est = self.estimate
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        est.t = t
        est.q = np.array(q, dtype=float)
        a_q = _lowpass_alpha(dt, cfg.joint_rate_time_constant) if dt > 0 else 1.0
        est.qd = est.qd + a_q * (np.asarray(qd, dtype=float) - est.qd)
        a_w = _lowpass_alpha(dt, cfg.gyro_time_constant) if dt > 0 else 1.0
        est.w_WB_B = est.w_WB_B + a_w * (np.asarray(gyro_B, dtype=float) - est.w_WB_B)
        if dt > 0:
            # Attitude: integrate the body rate between VICON corrections.
            w = est.w_WB_B * dt
            angle = np.linalg.norm(w)
            if angle > 1e-12:
                dq = np.concatenate([w / angle * np.sin(0.5 * angle), [np.cos(0.5 * angle)]])
                est.quat_WB = quat_multiply(est.quat_WB, dq)
                est.quat_WB /= np.linalg.norm(est.quat_WB)
            # Velocity: IMU acceleration (specific force + gravity) in W, pulled to VICON.
            a_W = rotation_from_quat_xyzw(est.quat_WB) @ np.asarray(acc_B, dtype=float)
            a_W[2] -= GRAVITY
            v_pred = est.v_WB_W + a_W * dt
            alpha = _lowpass_alpha(dt, cfg.velocity_time_constant)
            est.v_WB_W = v_pred + alpha * (self._v_mocap - v_pred)
        if self._has_pose:
            latency = max(0.0, mocap_latency)
            est.p_WB = self._p_mocap + est.v_WB_W * latency
            est.mocap_age = latency
        forces = np.asarray(foot_force_L, dtype=float)
        est.foot_force_W = forces if R_WL is None else np.einsum("lij,lj->li", R_WL, forces)
        est.contact = est.foot_force_W[:, 2] > cfg.contact_force
        return est
