"""Sensor models of LittleDog: noise, quantisation, bias, VICON timing, battery.

Pure numpy; each model owns its own random stream (seeded by the caller) so
adding a draw in one sensor does not change another's noise. Inputs are true
values from :class:`sim_robot.sim.SimRobot`; shapes and frames are given per
method. Quaternions are (x, y, z, w) as on the wire.

Speed: a numpy call on a 3- or 12-vector costs ~0.5-5 us of overhead, more
than its arithmetic, and these models run 100-400 times per simulated second.
So noise is drawn in blocks (:class:`NoiseBlock`: one ``standard_normal``
call per ``NOISE_BLOCK`` samples; within a stream the samples and their order
are those of one draw per sample), 3- and 4-vectors use plain floats, and
outputs go into preallocated buffers.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core.robot import NUM_JOINTS, NUM_LEGS

from .sim_config import (
    BatteryConfig,
    FootForceConfig,
    ImuConfig,
    JointSensorConfig,
    ViconConfig,
)

# Samples per NoiseBlock refill: ~1 s of 400 Hz encoder noise in one call.
NOISE_BLOCK = 256


class NoiseBlock:
    """Zero-mean normal noise, std ``std`` per component (the sample's shape), drawn in blocks.

    :meth:`next` returns the next sample, shaped like ``std`` (a view into the
    block: valid until the block after next is drawn; copy it to keep it).
    The samples are ``std * z`` with ``z`` the stream's standard normals in
    draw order, so a block is the same numbers as ``block`` separate
    ``rng.normal(0, std)`` draws.
    """

    def __init__(self, rng: np.random.Generator, std, block: int = NOISE_BLOCK):
        self.rng = rng
        self.std = np.asarray(std, float)
        self.block = block
        self._buf = np.zeros((0, *self.std.shape))
        self._i = 0

    def next(self) -> np.ndarray:
        if self._i == len(self._buf):
            self._buf = self.rng.standard_normal((self.block, *self.std.shape))
            self._buf *= self.std
            self._i = 0
        row = self._buf[self._i]
        self._i += 1
        return row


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


def perturb_quat(quat_xyzw: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    """``quat`` rotated by a random small body-frame rotation of std ``std`` per axis.

    The IMU's orientation noise, one draw per sample (:class:`Imu` computes the
    same with block-drawn noise and plain floats; this is its test reference)."""
    if std == 0.0:
        return quat_xyzw / np.sqrt(quat_xyzw @ quat_xyzw)
    h = rng.normal(0.0, std / 2, 3)  # first order: exp(rot / 2) ~ (rot / 2, 1), renormalised
    q = quat_mul_xyzw(quat_xyzw, np.array([h[0], h[1], h[2], 1.0]))
    return q / np.sqrt(q @ q)


class JointEncoders:
    """Angle: true + noise, quantised to ``resolution``; velocity: true + noise."""

    def __init__(self, cfg: JointSensorConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        # one stream: per sample the angle noise (if any), then the velocity noise
        std = [cfg.q_noise] * NUM_JOINTS if cfg.q_noise else []
        std += [cfg.qd_noise] * NUM_JOINTS if cfg.qd_noise else []
        self._noise = NoiseBlock(rng, std) if std else None
        self._qd_at = NUM_JOINTS if cfg.q_noise else 0

    def measure(self, q: np.ndarray, qd: np.ndarray, q_out: np.ndarray, qd_out: np.ndarray) -> None:
        """True q, qd (12,) [rad, rad/s] -> measured into q_out, qd_out (12,) (no allocation)."""
        c = self.cfg
        n = self._noise.next() if self._noise is not None else None
        if c.q_noise:
            np.add(q, n[:NUM_JOINTS], out=q_out)
            q = q_out
        if c.resolution:
            np.divide(q, c.resolution, out=q_out)  # round(q / res) * res, in place
            np.rint(q_out, out=q_out)
            q_out *= c.resolution
        elif q is not q_out:
            q_out[:] = q
        if c.qd_noise:
            np.add(qd, n[self._qd_at :], out=qd_out)
        else:
            qd_out[:] = qd


class FootForceSensors:
    """3-axis foot force (4, 3) [N] in the lower-leg frame: true + bias + noise, saturated at
    ``range``."""

    def __init__(self, cfg: FootForceConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.bias = (
            rng.normal(0.0, cfg.bias, (NUM_LEGS, 3)) if cfg.bias else np.zeros((NUM_LEGS, 3))
        )
        self._noise = NoiseBlock(rng, np.full((NUM_LEGS, 3), cfg.noise)) if cfg.noise else None

    def measure(self, f_L: np.ndarray, out: np.ndarray) -> None:
        np.add(f_L, self.bias, out=out)
        if self._noise is not None:
            out += self._noise.next()
        # The load cell's range; maximum then minimum is np.clip without its wrapper's cost
        # (this runs every servo tick with force control on).
        r = self.cfg.range
        np.minimum(np.maximum(out, -r, out=out), r, out=out)


class Imu:
    """IMU at the trunk origin, axes of B.

    measure(quat_WB (x, y, z, w), R_WB (3, 3), w_WB_B [rad/s], a_WB_W [m/s^2]
    trunk origin acceleration in W, g_W gravity vector in W) -> lists of
    floats (quat (4), gyro (3), specific force R_WB^T (a - g) in B (3),
    (0, 0, +9.81) at rest), gyro and specific force saturated at their ranges.
    Inputs may be numpy arrays or float sequences. Plain-float arithmetic: three
    3-vectors per state, where numpy's per-call overhead would cost more than the math.
    """

    def __init__(self, cfg: ImuConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.gyro_bias = rng.normal(0.0, cfg.gyro_bias, 3) if cfg.gyro_bias else np.zeros(3)
        self.acc_bias = rng.normal(0.0, cfg.acc_bias, 3) if cfg.acc_bias else np.zeros(3)
        self._gb = self.gyro_bias.tolist()
        self._ab = self.acc_bias.tolist()
        # per sample: quaternion rotation vector / 2 (first order, as perturb_quat), gyro, acc
        std = [cfg.quat_noise / 2] * 3 if cfg.quat_noise else []
        std += [cfg.gyro_noise] * 3 if cfg.gyro_noise else []
        std += [cfg.acc_noise] * 3 if cfg.acc_noise else []
        self._noise = NoiseBlock(rng, std) if std else None

    def measure(self, quat_WB, R_WB, w_WB_B, a_WB_W, g_W):
        c = self.cfg
        n = self._noise.next().tolist() if self._noise is not None else []
        i = 0
        ax, ay, az, aw = (float(v) for v in quat_WB)
        if c.quat_noise:  # quat * (h, 1), h = rot / 2 (perturb_quat), then renormalised
            bx, by, bz = n[0], n[1], n[2]
            i = 3
            ax, ay, az, aw = (
                aw * bx + ax + ay * bz - az * by,
                aw * by - ax * bz + ay + az * bx,
                aw * bz + ax * by - ay * bx + az,
                aw - ax * bx - ay * by - az * bz,
            )
        s = 1.0 / math.sqrt(ax * ax + ay * ay + az * az + aw * aw)
        quat = [ax * s, ay * s, az * s, aw * s]
        gb = self._gb
        w = w_WB_B.tolist() if isinstance(w_WB_B, np.ndarray) else w_WB_B
        if c.gyro_noise:
            gyro = [w[0] + gb[0] + n[i], w[1] + gb[1] + n[i + 1], w[2] + gb[2] + n[i + 2]]
            i += 3
        else:
            gyro = [w[0] + gb[0], w[1] + gb[1], w[2] + gb[2]]
        R = np.asarray(R_WB, float).reshape(9).tolist()
        a = a_WB_W.tolist() if isinstance(a_WB_W, np.ndarray) else a_WB_W
        g = g_W.tolist() if isinstance(g_W, np.ndarray) else g_W
        vx, vy, vz = a[0] - g[0], a[1] - g[1], a[2] - g[2]
        ab = self._ab
        acc = [  # R_WB^T v + bias
            R[0] * vx + R[3] * vy + R[6] * vz + ab[0],
            R[1] * vx + R[4] * vy + R[7] * vz + ab[1],
            R[2] * vx + R[5] * vy + R[8] * vz + ab[2],
        ]
        if c.acc_noise:
            acc = [acc[0] + n[i], acc[1] + n[i + 1], acc[2] + n[i + 2]]
        gr, ar = c.gyro_range, c.acc_range  # saturation
        return quat, [min(max(v, -gr), gr) for v in gyro], [min(max(v, -ar), ar) for v in acc]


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
    """Row-wise Hamilton products of (n, 4) (x, y, z, w) quaternions (the test
    reference of :class:`Vicon`'s precomputed product matrices)."""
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


def quat_right_mul_matrices(r: np.ndarray) -> np.ndarray:
    """(..., 4, 4) matrices M with M @ q = q * r (Hamilton, (x, y, z, w)) for r (..., 4)."""
    rx, ry, rz, rw = np.moveaxis(r, -1, 0)
    return np.stack(
        [
            np.stack([rw, rz, -ry, rx], -1),
            np.stack([-rz, rw, rx, ry], -1),
            np.stack([ry, -rx, rw, rz], -1),
            np.stack([-rx, -ry, -rz, rw], -1),
        ],
        -2,
    )


# VICON frames per noise block (~1.3 s at 100 Hz).
VICON_BLOCK = 128


class Vicon:
    """Motion capture: frames at ``rate_hz`` of the simulated clock, noisy, late.

    Frame ``n`` is due at capture time ``n / rate_hz``; the simulator captures
    it at the first servo tick at or after that (so 120 Hz frames are
    quantised to the 2.5 ms tick). Each body is missed with probability
    ``dropout``; a missed body keeps its last pose and its age grows by one.
    The frame reaches the host ``latency`` later (no loss: VICON does not use
    the robot's radio link). Tracked body rows: trunk, upper legs, lower legs.

    Noise: position + N(0, pos_noise) per axis; orientation q * exp(rot / 2)
    with rot ~ N(0, rot_noise) per axis (body frame; unit times unit: no
    renormalisation). Noise is drawn ``VICON_BLOCK`` frames at a time (per frame: the 27 position
    samples, then the 27 rotation samples, as one draw per frame would) and
    each rotation is turned into its quaternion-product matrix once per
    block, so a capture is a few array operations.
    """

    def __init__(self, cfg: ViconConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.next_frame = 0
        self.pos = np.zeros((NUM_TRACKED, 3))
        self.quat = np.tile([0.0, 0.0, 0.0, 1.0], (NUM_TRACKED, 1))
        self.age = np.full(NUM_TRACKED, -1)
        self._zero_age = np.zeros(NUM_TRACKED, int)
        self._zero_age.flags.writeable = False  # shared by every frame without dropout
        self._pending: list[tuple[float, int, ViconFrame]] = []
        self.next_due = 0.0  # capture time of the next frame [s]
        self._blk_i = VICON_BLOCK
        self._pos_blk = self._rot_blk = None

    def _refill(self) -> None:
        c = self.cfg
        width = NUM_TRACKED * 3 * (bool(c.pos_noise) + bool(c.rot_noise))
        z = self.rng.standard_normal((VICON_BLOCK, width))
        at = 0
        if c.pos_noise:
            self._pos_blk = z[:, : NUM_TRACKED * 3].reshape(VICON_BLOCK, NUM_TRACKED, 3)
            self._pos_blk *= c.pos_noise
            at = NUM_TRACKED * 3
        if c.rot_noise:
            rot = z[:, at:].reshape(VICON_BLOCK * NUM_TRACKED, 3) * c.rot_noise
            r = small_rotations_xyzw(rot).reshape(VICON_BLOCK, NUM_TRACKED, 4)
            self._rot_blk = quat_right_mul_matrices(r)  # (block, 9, 4, 4)
        self._blk_i = 0

    def capture_due(self, t: float) -> bool:
        return t + 1e-9 >= self.next_due

    def capture(self, t: float, pos: np.ndarray, quat: np.ndarray) -> None:
        """Capture the due frame from true poses in W: pos (9, 3), quat (9, 4)
        (x, y, z, w), rows trunk, upper legs FL..HR, lower legs FL..HR.
        The frame owns new arrays (the inputs are not kept)."""
        c = self.cfg
        if (c.pos_noise or c.rot_noise) and self._blk_i == VICON_BLOCK:
            self._refill()
        i = self._blk_i
        self._blk_i += 1
        pos = pos + self._pos_blk[i] if c.pos_noise else np.array(pos, float)
        if c.rot_noise:
            # unit times unit quaternion: unit to rounding, no renormalisation needed
            quat = np.matmul(self._rot_blk[i], quat[:, :, None])[:, :, 0]
        else:
            quat = np.array(quat, float)
        if c.dropout:
            seen = self.rng.random(NUM_TRACKED) >= c.dropout
            self.pos[seen], self.quat[seen] = pos[seen], quat[seen]
            self.age = np.where(seen, 0, np.where(self.age >= 0, self.age + 1, -1))
            p, qt, a = self.pos.copy(), self.quat.copy(), self.age.copy()
        else:  # fresh arrays every frame: the frame can own them without a copy
            self.pos, self.quat, self.age = pos, quat, self._zero_age
            p, qt, a = pos, quat, self._zero_age
        n = self.next_frame
        L = slice(1, 1 + NUM_LEGS)
        LL = slice(1 + NUM_LEGS, NUM_TRACKED)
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
        self.next_due = self.next_frame / c.rate_hz

    def arrived(self, t: float) -> list[ViconFrame] | tuple:
        """Frames whose arrival time is at or before ``t``, oldest first."""
        pending = self._pending
        if not pending or pending[0][0] > t + 1e-9:
            return ()
        out = []
        while pending and pending[0][0] <= t + 1e-9:
            out.append(heapq.heappop(pending)[2])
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
