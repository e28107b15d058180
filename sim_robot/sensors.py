"""Sensor models of LittleDog: noise, quantisation, bias, VICON timing, battery.

Pure numpy; each model owns its own random stream (seeded by the caller) so
adding a draw in one sensor does not change another's noise. Inputs are true
values from :class:`sim_robot.sim.SimRobot`; shapes and frames are given per
method. Quaternions are (x, y, z, w) as on the wire.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from lddaemon.robot import NUM_JOINTS, NUM_LEGS

from .sim_config import (
    BatteryConfig,
    FootForceConfig,
    ImuConfig,
    JointSensorConfig,
    ViconConfig,
)


def quat_mul_xyzw(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def small_rotation_xyzw(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the rotation vector ``rot`` [rad]."""
    angle = float(np.linalg.norm(rot))
    if angle < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    axis = rot / angle
    return np.concatenate([axis * np.sin(angle / 2), [np.cos(angle / 2)]])


def perturb_quat(quat_xyzw: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    """``quat`` rotated by a random small body-frame rotation of std ``std`` per axis."""
    if std == 0.0:
        return quat_xyzw / np.sqrt(quat_xyzw @ quat_xyzw)
    h = rng.normal(0.0, std / 2, 3)  # first order: exp(rot / 2) ~ (rot / 2, 1), renormalised
    q = quat_mul_xyzw(quat_xyzw, np.array([h[0], h[1], h[2], 1.0]))
    return q / np.sqrt(q @ q)


class JointEncoders:
    """Angle: true + noise, quantised to ``resolution``; velocity: true + noise."""

    def __init__(self, cfg: JointSensorConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng

    def measure(self, q: np.ndarray, qd: np.ndarray, q_out: np.ndarray, qd_out: np.ndarray) -> None:
        c = self.cfg
        qn = q + self.rng.normal(0.0, c.q_noise, NUM_JOINTS) if c.q_noise else q
        q_out[:] = np.round(qn / c.resolution) * c.resolution if c.resolution else qn
        qd_out[:] = qd + self.rng.normal(0.0, c.qd_noise, NUM_JOINTS) if c.qd_noise else qd


class FootForceSensors:
    """3-axis foot force (4, 3) [N] in the lower-leg frame: true + bias + noise."""

    def __init__(self, cfg: FootForceConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.bias = (
            rng.normal(0.0, cfg.bias, (NUM_LEGS, 3)) if cfg.bias else np.zeros((NUM_LEGS, 3))
        )

    def measure(self, f_L: np.ndarray, out: np.ndarray) -> None:
        out[:] = f_L + self.bias
        if self.cfg.noise:
            out += self.rng.normal(0.0, self.cfg.noise, (NUM_LEGS, 3))


class Imu:
    """IMU at the trunk origin, axes of B.

    measure(quat_WB (x, y, z, w), w_WB_B [rad/s], a_WB_W [m/s^2] trunk origin
    acceleration in W, g_W gravity vector in W) -> (quat, gyro, specific force
    R_WB^T (a - g) in B, (0, 0, +9.81) at rest).
    """

    def __init__(self, cfg: ImuConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.gyro_bias = rng.normal(0.0, cfg.gyro_bias, 3) if cfg.gyro_bias else np.zeros(3)
        self.acc_bias = rng.normal(0.0, cfg.acc_bias, 3) if cfg.acc_bias else np.zeros(3)

    def measure(
        self,
        quat_WB: np.ndarray,
        R_WB: np.ndarray,
        w_WB_B: np.ndarray,
        a_WB_W: np.ndarray,
        g_W: np.ndarray,
    ):
        c = self.cfg
        quat = perturb_quat(quat_WB, c.quat_noise, self.rng)
        gyro = (
            w_WB_B
            + self.gyro_bias
            + (self.rng.normal(0.0, c.gyro_noise, 3) if c.gyro_noise else 0.0)
        )
        acc = R_WB.T @ (a_WB_W - g_W) + self.acc_bias
        if c.acc_noise:
            acc = acc + self.rng.normal(0.0, c.acc_noise, 3)
        return quat, gyro, acc


@dataclass
class ViconFrame:
    """One motion-capture frame as it reaches the host."""

    frame_number: int
    capture_time: float  # [s] simulated time of capture
    arrival_time: float  # [s] capture + latency
    trunk_pos: np.ndarray  # (3,) p_WB [m]
    trunk_quat: np.ndarray  # (4,) (x, y, z, w)
    trunk_age: int
    upper_pos: np.ndarray  # (4, 3)
    upper_quat: np.ndarray  # (4, 4)
    upper_age: np.ndarray  # (4,)
    lower_pos: np.ndarray
    lower_quat: np.ndarray
    lower_age: np.ndarray


def quat_mul_xyzw_batch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamilton products of (n, 4) (x, y, z, w) quaternions."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=1,
    )


def small_rotations_xyzw(rot: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions of (n, 3) rotation vectors [rad]."""
    angle = np.linalg.norm(rot, axis=1, keepdims=True)
    safe = np.where(angle > 1e-12, angle, 1.0)
    return np.concatenate([rot / safe * np.sin(angle / 2), np.cos(angle / 2)], axis=1)


NUM_TRACKED = 1 + 2 * NUM_LEGS  # trunk, upper legs FL..HR, lower legs FL..HR


class Vicon:
    """Motion capture: frames at ``rate_hz`` of the simulated clock, noisy, late.

    Frame ``n`` is due at capture time ``n / rate_hz``; the simulator captures
    it at the first servo tick at or after that (so 120 Hz frames are
    quantised to the 2.5 ms tick). Each body is missed with probability
    ``dropout``; a missed body keeps its last pose and its age grows by one.
    The frame reaches the host ``latency`` later (no loss: VICON does not use
    the robot's radio link). Tracked body rows: trunk, upper legs, lower legs.
    """

    def __init__(self, cfg: ViconConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.next_frame = 0
        self.pos = np.zeros((NUM_TRACKED, 3))
        self.quat = np.tile([0.0, 0.0, 0.0, 1.0], (NUM_TRACKED, 1))
        self.age = np.full(NUM_TRACKED, -1)
        self._pending: list[tuple[float, int, ViconFrame]] = []

    def capture_due(self, t: float) -> bool:
        return t + 1e-9 >= self.next_frame / self.cfg.rate_hz

    def capture(self, t: float, pos: np.ndarray, quat: np.ndarray) -> None:
        """Capture the due frame from true poses in W: pos (9, 3), quat (9, 4)
        (x, y, z, w), rows trunk, upper legs FL..HR, lower legs FL..HR."""
        c = self.cfg
        if c.pos_noise:
            pos = pos + self.rng.normal(0.0, c.pos_noise, pos.shape)
        if c.rot_noise:
            quat = quat_mul_xyzw_batch(
                quat, small_rotations_xyzw(self.rng.normal(0.0, c.rot_noise, (NUM_TRACKED, 3)))
            )
            quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        if c.dropout:
            seen = self.rng.random(NUM_TRACKED) >= c.dropout
            self.pos[seen], self.quat[seen] = pos[seen], quat[seen]
            self.age = np.where(seen, 0, np.where(self.age >= 0, self.age + 1, -1))
        else:
            self.pos, self.quat = pos, quat
            self.age = np.zeros(NUM_TRACKED, int)
        n = self.next_frame
        L = slice(1, 1 + NUM_LEGS)
        LL = slice(1 + NUM_LEGS, NUM_TRACKED)
        p, qt, a = self.pos.copy(), self.quat.copy(), self.age.copy()
        frame = ViconFrame(
            frame_number=n,
            capture_time=n / c.rate_hz,
            arrival_time=t + c.latency,
            trunk_pos=p[0],
            trunk_quat=qt[0],
            trunk_age=int(a[0]),
            upper_pos=p[L],
            upper_quat=qt[L],
            upper_age=a[L],
            lower_pos=p[LL],
            lower_quat=qt[LL],
            lower_age=a[LL],
        )
        heapq.heappush(self._pending, (frame.arrival_time, n, frame))
        self.next_frame += 1

    def arrived(self, t: float) -> list[ViconFrame]:
        """Frames whose arrival time is at or before ``t``, oldest first."""
        out = []
        while self._pending and self._pending[0][0] <= t + 1e-9:
            out.append(heapq.heappop(self._pending)[2])
        return out


class Battery:
    """Voltage V = v_full - drain_rate t - r_internal I, current
    I = idle + current_per_nm2 * sum(tau^2) (copper losses of the motors)."""

    def __init__(self, cfg: BatteryConfig):
        self.cfg = cfg
        self.voltage = cfg.v_full
        self.current = cfg.idle_current

    def update(self, t: float, tau: np.ndarray) -> None:
        c = self.cfg
        self.current = c.idle_current + c.current_per_nm2 * float(tau @ tau)
        self.voltage = c.v_full - c.drain_rate * t - c.r_internal * self.current

    @property
    def undervoltage(self) -> bool:
        return self.voltage < self.cfg.v_min
