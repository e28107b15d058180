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

import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core.robot import GRAVITY, NUM_JOINTS, NUM_LEGS, rotation_from_quat_xyzw


@dataclass(frozen=True)
class EstimatorConfig:
    """Filter constants (config/daemon.yaml, ``estimator``).

    Time constants in seconds; ``mocap_period`` the nominal VICON frame period
    [s]; ``contact_force`` the normal force [N] above which a foot counts as
    in contact; ``yaw_gain`` / ``tilt_gain`` the fraction of the VICON-IMU
    orientation error corrected per fresh frame. VICON outliers: a fresh frame
    whose position is more than ``mocap_max_jump`` [m] from the last accepted
    one, or whose orientation is more than ``mocap_max_turn`` [rad] from the
    estimate, is rejected (a corrupted or swapped pose: one such frame would
    otherwise tilt the estimate into a false fall); after
    ``mocap_relock_frames`` rejections in a row the frames are believed again
    (the robot really moved, e.g. carried).
    """

    mocap_period: float = 0.01
    velocity_time_constant: float = 0.03
    gyro_time_constant: float = 0.005
    joint_rate_time_constant: float = 0.0
    orientation_gain: float = 0.2
    contact_force: float = 1.5
    mocap_max_jump: float = 0.05
    mocap_max_turn: float = 0.35
    mocap_relock_frames: int = 10

    def __post_init__(self):
        for name in ("mocap_period", "velocity_time_constant", "gyro_time_constant",
                     "joint_rate_time_constant", "contact_force", "mocap_max_jump", "mocap_max_turn",
                     "mocap_relock_frames"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.mocap_period <= 0.0:
            raise ValueError("mocap_period must be > 0")
        if not 0.0 <= self.orientation_gain <= 1.0:
            raise ValueError(f"orientation_gain must be in [0, 1], got {self.orientation_gain}")


def _lowpass_alpha(dt: float, tau: float) -> float:
    """Weight of the new sample in a first-order low-pass of time constant tau."""
    return 1.0 if tau <= 0.0 else dt / (tau + dt)


def quat_multiply(a, b) -> tuple[float, float, float, float]:
    """Hamilton product of quaternions (x, y, z, w); any 4-sequences in, floats out."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def quat_conjugate(q) -> tuple[float, float, float, float]:
    return (-q[0], -q[1], -q[2], q[3])


def _norm3(x: float, y: float, z: float) -> float:
    """Euclidean norm, squares summed in order (numpy's norm sums through BLAS, so the
    two may differ in the last bit)."""
    return math.sqrt(x * x + y * y + z * z)


def _norm4(x: float, y: float, z: float, w: float) -> float:
    return math.sqrt(x * x + y * y + z * z + w * w)


def quat_slerp_towards(q_from, q_to, fraction: float) -> tuple[float, float, float, float]:
    """Rotate ``q_from`` a ``fraction`` of the way to ``q_to`` (both x, y, z, w; floats out).

    Scalar float math: this runs once per VICON frame in the control tick, where
    numpy's per-call overhead on 4-vectors would cost more than the arithmetic.
    """
    ex, ey, ez, ew = quat_multiply(q_to, quat_conjugate(q_from))
    if ew < 0.0:
        ex, ey, ez, ew = -ex, -ey, -ez, -ew
    n = _norm3(ex, ey, ez)
    angle = 2.0 * math.atan2(n, ew)
    if angle < 1e-12:
        return (float(q_to[0]), float(q_to[1]), float(q_to[2]), float(q_to[3]))
    half = 0.5 * fraction * angle
    s = math.sin(half)
    out = quat_multiply((ex / n * s, ey / n * s, ez / n * s, math.cos(half)), q_from)
    n_out = _norm4(*out)
    return (out[0] / n_out, out[1] / n_out, out[2] / n_out, out[3] / n_out)


@dataclass
class TrunkEstimate:
    """Estimated robot state at ``t`` [s, robot clock].

    p_WB [m] and quat_WB (x, y, z, w) of the trunk in W; v_WB_W [m/s] in W;
    w_WB_B [rad/s] in B; q, qd (12,) joint angles [rad] / rates [rad/s] in API
    order; contact (4,) bool in leg order; foot_force_W (4, 3) [N] ground force
    on each foot in W; mocap_age [s] from the capture of the pose in use to
    ``t`` (inf before the first).

    The estimator owns one instance and overwrites its arrays in place every
    update (nothing allocated per tick): copy what you keep.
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
        _, _, (r20, r21, r22) = self.R_WB.tolist()
        return math.atan2(r21, r22), -math.asin(min(1.0, max(-1.0, r20)))


class TrunkEstimator:
    """Fuses VICON, IMU and joint data into a :class:`TrunkEstimate`.

    The per-tick updates use scalar float math on 3- and 4-vectors (numpy's
    per-call overhead there costs more than the arithmetic) and write the
    estimate's preallocated arrays in place.
    """

    def __init__(self, config: EstimatorConfig):
        self.config = config
        self._qd_step = np.zeros(NUM_JOINTS)  # scratch of the joint-rate low-pass
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._has_pose = False
        self._last_frame: int | None = None
        self._p_mocap = (0.0, 0.0, 0.0)  # VICON trunk position of the newest fresh frame [m, W]
        self._v_mocap = (0.0, 0.0, 0.0)  # low-passed VICON trunk velocity [m/s, W]
        self._rejected_run = 0  # outlier frames rejected in a row
        self.mocap_rejected = 0  # outlier frames rejected in total
        self.estimate = TrunkEstimate(
            t=0.0, p_WB=np.zeros(3), quat_WB=np.array([0.0, 0.0, 0.0, 1.0]), v_WB_W=np.zeros(3),
            w_WB_B=np.zeros(3), q=np.zeros(NUM_JOINTS), qd=np.zeros(NUM_JOINTS),
            contact=np.zeros(NUM_LEGS, dtype=bool), foot_force_W=np.zeros((NUM_LEGS, 3)),
            mocap_age=np.inf)

    @property
    def has_pose(self) -> bool:
        return self._has_pose

    def update_mocap(self, frame_number: int, p_WB, quat_WB, age: int) -> bool:
        """Feed a motion-capture frame (call only for new frame numbers).

        ``p_WB`` (3,) [m] and ``quat_WB`` (4,) (x, y, z, w), any sequences.
        ``age`` is the trunk's age in frames (0 fresh); stale or never-seen
        poses are ignored. Returns False for a frame rejected as an outlier
        (counted in ``mocap_rejected``; see :class:`EstimatorConfig`).
        """
        if age != 0:
            return True
        cfg = self.config
        px, py, pz = float(p_WB[0]), float(p_WB[1]), float(p_WB[2])
        qx, qy, qz, qw = (float(c) for c in quat_WB)
        n = _norm4(qx, qy, qz, qw)
        quat = (qx / n, qy / n, qz / n, qw / n)
        if self._has_pose and self._rejected_run < cfg.mocap_relock_frames:
            lx, ly, lz = self._p_mocap
            ex, ey, ez, ew = self.estimate.quat_WB.tolist()
            dot = abs(ex * quat[0] + ey * quat[1] + ez * quat[2] + ew * quat[3])
            turn = 2.0 * math.acos(min(1.0, dot))
            if _norm3(px - lx, py - ly, pz - lz) > cfg.mocap_max_jump or turn > cfg.mocap_max_turn:
                self._rejected_run += 1
                self.mocap_rejected += 1
                return False
        if self._rejected_run >= cfg.mocap_relock_frames:  # believed again: start over from it
            self._has_pose, self._last_frame, self._v_mocap = False, None, (0.0, 0.0, 0.0)
        self._rejected_run = 0
        if self._last_frame is not None and frame_number > self._last_frame:
            dt = (frame_number - self._last_frame) * cfg.mocap_period
            alpha = _lowpass_alpha(dt, cfg.velocity_time_constant)
            (lx, ly, lz), (vx, vy, vz) = self._p_mocap, self._v_mocap
            self._v_mocap = (vx + alpha * ((px - lx) / dt - vx), vy + alpha * ((py - ly) / dt - vy),
                             vz + alpha * ((pz - lz) / dt - vz))
        self._last_frame = frame_number
        self._p_mocap = (px, py, pz)
        est = self.estimate
        if not self._has_pose:
            est.quat_WB[:] = quat
            est.v_WB_W[:] = self._v_mocap
        else:
            # Correct the attitude a fraction of the way towards VICON.
            est.quat_WB[:] = quat_slerp_towards(est.quat_WB.tolist(), quat, cfg.orientation_gain)
        self._has_pose = True
        return True

    def update_robot(self, t: float, q, qd, gyro_B, acc_B, foot_force_L, mocap_latency: float,
                     R_WL: np.ndarray | None = None) -> TrunkEstimate:
        """Feed a robot state sample at robot time ``t`` [s] and return the estimate.

        ``q``, ``qd`` (12,) [rad, rad/s], ``gyro_B`` (3,) [rad/s], ``acc_B`` (3,)
        [m/s^2] specific force: arrays or sequences (a decoded message's tuples).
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
        est.q[:] = q
        a_q = _lowpass_alpha(dt, cfg.joint_rate_time_constant) if dt > 0 else 1.0
        step = self._qd_step
        np.subtract(qd, est.qd, out=step)
        step *= a_q
        est.qd += step
        a_w = _lowpass_alpha(dt, cfg.gyro_time_constant) if dt > 0 else 1.0
        wx, wy, wz = est.w_WB_B.tolist()
        wx, wy, wz = (wx + a_w * (float(gyro_B[0]) - wx), wy + a_w * (float(gyro_B[1]) - wy),
                      wz + a_w * (float(gyro_B[2]) - wz))
        est.w_WB_B[:] = (wx, wy, wz)
        if dt > 0:
            # Attitude: integrate the body rate between VICON corrections.
            ax, ay, az = wx * dt, wy * dt, wz * dt
            angle = _norm3(ax, ay, az)
            if angle > 1e-12:
                s = math.sin(0.5 * angle)
                quat = quat_multiply(est.quat_WB.tolist(),
                                     (ax / angle * s, ay / angle * s, az / angle * s,
                                      math.cos(0.5 * angle)))
                n = _norm4(*quat)
                est.quat_WB[:] = (quat[0] / n, quat[1] / n, quat[2] / n, quat[3] / n)
            # Velocity: IMU acceleration (specific force + gravity) in W, pulled to VICON.
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = est.R_WB.tolist()
            fx, fy, fz = float(acc_B[0]), float(acc_B[1]), float(acc_B[2])
            (vx, vy, vz), (mx, my, mz) = est.v_WB_W.tolist(), self._v_mocap
            px = vx + (r00 * fx + r01 * fy + r02 * fz) * dt
            py = vy + (r10 * fx + r11 * fy + r12 * fz) * dt
            pz = vz + ((r20 * fx + r21 * fy + r22 * fz) - GRAVITY) * dt
            alpha = _lowpass_alpha(dt, cfg.velocity_time_constant)
            est.v_WB_W[:] = (px + alpha * (mx - px), py + alpha * (my - py), pz + alpha * (mz - pz))
        if self._has_pose:
            latency = max(0.0, mocap_latency)
            (vx, vy, vz), (mx, my, mz) = est.v_WB_W.tolist(), self._p_mocap
            est.p_WB[:] = (mx + vx * latency, my + vy * latency, mz + vz * latency)
            est.mocap_age = latency
        if R_WL is None:
            est.foot_force_W[:] = foot_force_L
        else:
            np.einsum("lij,lj->li", R_WL, foot_force_L, out=est.foot_force_W)
        np.greater(est.foot_force_W[:, 2], cfg.contact_force, out=est.contact)
        return est
