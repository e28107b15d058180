"""Sensor models against direct re-implementations (one numpy draw per sample,
term-by-term quaternion products): block-drawn noise and the precomputed
quaternion-product matrices give the same numbers."""

import numpy as np
import pytest

from lddaemon.core import protocol
from lddaemon.core.config import load
from lddaemon.core.robot import NUM_JOINTS
from sim_robot.sensors import (
    NOISE_BLOCK,
    NUM_TRACKED,
    VICON_BLOCK,
    FootForceSensors,
    Imu,
    JointEncoders,
    NoiseBlock,
    Vicon,
    perturb_quat,
    quat_mul_xyzw_batch,
    small_rotations_xyzw,
)
from sim_robot.sim_config import FootForceConfig, ImuConfig, JointSensorConfig, SimConfig, ViconConfig

ROUNDING = 1e-15  # same formulas, possibly another summation order
SEED = 11


def unit_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_noise_block_is_the_sequential_draws():
    std = np.array([[0.1, 0.0, 2.0], [1.0, 3.0, 0.5]])
    block = NoiseBlock(np.random.default_rng(SEED), std)
    ref = np.random.default_rng(SEED)
    for _ in range(NOISE_BLOCK + 3):  # across a refill
        np.testing.assert_array_equal(block.next(), std * ref.standard_normal(std.shape))


def test_encoders_match_reference():
    cfg = JointSensorConfig(resolution=0.0005, q_noise=0.001, qd_noise=0.01)
    enc = JointEncoders(cfg, np.random.default_rng(SEED))
    ref = np.random.default_rng(SEED)
    data = np.random.default_rng(1)
    q_out, qd_out = np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS)
    for _ in range(NOISE_BLOCK + 3):
        q, qd = data.normal(size=NUM_JOINTS), data.normal(size=NUM_JOINTS)
        enc.measure(q, qd, q_out, qd_out)
        qn = q + ref.normal(0.0, cfg.q_noise, NUM_JOINTS)
        np.testing.assert_array_equal(q_out, np.round(qn / cfg.resolution) * cfg.resolution)
        np.testing.assert_array_equal(qd_out, qd + ref.normal(0.0, cfg.qd_noise, NUM_JOINTS))


def test_imu_matches_reference():
    cfg = ImuConfig(
        quat_noise=0.02, gyro_noise=0.005, gyro_bias=0.002, acc_noise=0.05, acc_bias=0.05,
        gyro_range=35.0, acc_range=157.0,  # far beyond the samples: no saturation here
    )
    imu = Imu(cfg, np.random.default_rng(SEED))
    ref = np.random.default_rng(SEED)
    gyro_bias, acc_bias = ref.normal(0, cfg.gyro_bias, 3), ref.normal(0, cfg.acc_bias, 3)
    data = np.random.default_rng(2)
    g_W = np.array([0.0, 0.0, -9.81])
    for quat in unit_quats(data, 20):
        w, a = data.normal(size=3), data.normal(size=3)
        x, y, z, qw = quat
        R = np.array(  # R_WB of (x, y, z, w)
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * qw), 2 * (x * z + y * qw)],
                [2 * (x * y + z * qw), 1 - 2 * (x * x + z * z), 2 * (y * z - x * qw)],
                [2 * (x * z - y * qw), 2 * (y * z + x * qw), 1 - 2 * (x * x + y * y)],
            ]
        )
        got = imu.measure(quat, R, w, a, g_W)
        q_ref = perturb_quat(quat, cfg.quat_noise, ref)
        gyro_ref = w + gyro_bias + ref.normal(0, cfg.gyro_noise, 3)
        acc_ref = R.T @ (a - g_W) + acc_bias + ref.normal(0, cfg.acc_noise, 3)
        np.testing.assert_allclose(got[0], q_ref, atol=ROUNDING)
        np.testing.assert_allclose(got[1], gyro_ref, atol=ROUNDING)
        np.testing.assert_allclose(got[2], acc_ref, atol=10 * ROUNDING)


def test_vicon_matches_reference():
    cfg = ViconConfig(rate_hz=100.0, latency=0.005, pos_noise=0.001, rot_noise=0.02, dropout=0.0)
    vicon = Vicon(cfg, np.random.default_rng(SEED))
    ref = np.random.default_rng(SEED)
    data = np.random.default_rng(3)
    for n in range(VICON_BLOCK + 3):  # across a refill
        t = n / cfg.rate_hz
        pos, quat = data.normal(size=(NUM_TRACKED, 3)), unit_quats(data, NUM_TRACKED)
        assert vicon.capture_due(t)
        vicon.capture(t, pos, quat)
        (frame,) = vicon.arrived(t + cfg.latency)
        pos_ref = pos + ref.normal(0, cfg.pos_noise, pos.shape)
        q_ref = quat_mul_xyzw_batch(
            quat, small_rotations_xyzw(ref.normal(0, cfg.rot_noise, (NUM_TRACKED, 3)))
        )
        q_ref /= np.linalg.norm(q_ref, axis=1, keepdims=True)
        assert frame.frame_number == n and frame.trunk_age == 0
        got_pos = np.vstack([frame.trunk_pos, frame.upper_pos, frame.lower_pos])
        got_quat = np.vstack([frame.trunk_quat, frame.upper_quat, frame.lower_quat])
        np.testing.assert_allclose(got_pos, pos_ref, atol=ROUNDING)
        np.testing.assert_allclose(got_quat, q_ref, atol=ROUNDING)


def test_readings_saturate_at_the_sensor_range():
    """An impact beyond a sensor's range reads as the range (a real sensor saturates), never
    beyond the host's plausibility bound, which would drop the whole state."""
    ff = FootForceSensors(FootForceConfig(noise=0.1, bias=0.1, range=150.0), np.random.default_rng(SEED))
    f_L = np.array([[0.0, 0.0, 20.0], [0.0, -400.0, 205.0], [1e4, 0.0, 0.0], [0.0, 0.0, 0.0]])
    out = np.empty((4, 3))
    ff.measure(f_L, out)
    np.testing.assert_array_equal(out[1], [out[1, 0], -150.0, 150.0])
    assert out[2, 0] == 150.0 and abs(out[0, 2] - 20.0) < 1.0  # 1 N: bias + noise, 10 sigma
    imu = Imu(ImuConfig(quat_noise=0.0, gyro_noise=0.005, gyro_bias=0.002, acc_noise=0.05,
                        acc_bias=0.05, gyro_range=34.9, acc_range=156.9), np.random.default_rng(SEED))
    _, gyro, acc = imu.measure([0.0, 0.0, 0.0, 1.0], np.eye(3), [50.0, -80.0, 0.1],
                               [0.0, 500.0, 0.0], [0.0, 0.0, -9.81])
    assert gyro[:2] == [34.9, -34.9] and abs(gyro[2] - 0.1) < 0.1
    assert acc[1] == 156.9 and abs(acc[2] - 9.81) < 1.0


def test_a_sensor_range_the_host_would_refuse_is_a_config_error():
    """config/sim.yaml's ranges lie within protocol's bounds; one beyond is refused at
    start-up, naming the key."""
    s = load(SimConfig, "sim").sensors
    assert 0 < s.foot_force.range <= protocol.FOOT_FORCE_MAX
    assert 0 < s.imu.gyro_range <= protocol.GYRO_MAX and 0 < s.imu.acc_range <= protocol.ACC_MAX
    with pytest.raises(ValueError, match="range"):
        load(SimConfig, "sim", {"sensors.foot_force.range": 250.0})
