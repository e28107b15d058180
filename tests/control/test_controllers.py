"""The twelve controllers and their mapping onto robot_command_t (sign of eq. 9)."""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.control.controllers import (
    CONTROLLER_NAMES,
    GAIN_SCALES,
    K_F_MAX,
    LAWS,
    ControllerConfig,
    ControllerSpec,
    ServoMapper,
    parse_controller,
)
from lddaemon.core import config, robot
from lddaemon.core.robot import RobotConfig

#: Two evaluations of the same product in different association order: round-off.
ALGEBRA_TOL = 1e-12
#: The robot's servo period (robot_command_t.lcm, littledog.md "Timing": 400 Hz).
SERVO_DT = 1.0 / 400.0
#: kd dt / I must stay well below 2 (explicit-Euler-like damping on the joint
#: inertia); we require a factor-2 margin.
DAMPING_STEP_MAX = 1.0


@pytest.fixture(scope="module")
def cfg() -> ControllerConfig:
    return config.load(ControllerConfig, "controller")


def test_all_twelve_names_parse_in_table_order():
    assert len(CONTROLLER_NAMES) == 12
    assert CONTROLLER_NAMES[:4] == ("HG-PD", "HG-F", "HG-F/ID", "HG-ID")
    for name in CONTROLLER_NAMES:
        spec = parse_controller(name)
        assert spec.name == name
        assert spec == ControllerSpec.parse(name)
        assert spec.gain_set in GAIN_SCALES and spec.law in LAWS
        assert spec.force_control == (spec.law in ("F", "F/ID"))
        assert spec.feedforward == (spec.law in ("ID", "F/ID"))


@pytest.mark.parametrize("bad", ["HG-PID", "lg-f/id", "LG_F/ID", "LG-", "F/ID", "", "XG-PD", None])
def test_bad_names_list_the_valid_ones(bad):
    with pytest.raises(ValueError) as err:
        parse_controller(bad)
    for name in CONTROLLER_NAMES:
        assert name in str(err.value)


def test_config_loads_and_validates(cfg, tmp_path):
    assert cfg.spec == parse_controller(cfg.controller)
    with pytest.raises(config.ConfigError, match=r"controller\.yaml.*valid controllers: HG-PD"):
        config.load(ControllerConfig, "controller", {"controller": "LG-PID"})
    with pytest.raises(config.ConfigError,
                       match=r"key 'high_gains.knee_ry': kd must be finite and >= 0"):
        config.load(ControllerConfig, "controller", {"high_gains.knee_ry.kd": -0.1})
    for bad in (-1.0, K_F_MAX + 0.1, float("nan")):
        with pytest.raises(config.ConfigError, match=r"k_F must be in \[0, 5\]"):
            config.load(ControllerConfig, "controller", {"k_F": bad})
    bad = tmp_path / "controller.yaml"
    bad.write_text((robot.CONFIG_DIR / "controller.yaml").read_text() + "\nkd_scale: 2.0\n")
    with pytest.raises(config.ConfigError, match=r"key 'kd_scale': unknown key"):
        config.load(ControllerConfig, bad)


def test_gain_sets_scale_kp_and_kd(cfg):
    mapper = ServoMapper(cfg)
    kp_hg = cfg.high_gains.per_joint("kp")
    kd_hg = cfg.high_gains.per_joint("kd")
    for leg in range(robot.NUM_LEGS):
        assert kp_hg[robot.joint_index(leg, robot.KNEE_RY)] == cfg.high_gains.knee_ry.kp
        assert kd_hg[robot.joint_index(leg, robot.HIP_RX)] == cfg.high_gains.hip_rx.kd
    zeros12, zeros4 = np.zeros(robot.NUM_JOINTS), np.zeros(robot.NUM_LEGS, bool)
    cases = (("HG-PD", 1.0), ("MG-F", 0.5), ("LG-ID", 1.0 / 6.0), ("LG-F/ID", 1.0 / 6.0))
    for name, scale in cases:
        out = mapper.map(parse_controller(name), zeros12, zeros12, zeros12, np.zeros((4, 3)),
                         zeros4, np.zeros((4, 3, robot.NV)), np.tile(np.eye(3), (4, 1, 1)))
        assert np.allclose(out.k, scale * kp_hg, rtol=1e-15, atol=0)
        assert np.allclose(out.b, scale * kd_hg, rtol=1e-15, atol=0)
        assert (out.k >= 0).all() and (out.b >= 0).all()  # the robot refuses negative gains
    assert np.allclose(mapper.gains(parse_controller("LG-PD"))[0] * 6, kp_hg)
    assert np.allclose(mapper.gains(parse_controller("MG-PD"))[1] * 2, kd_hg)


def _random_leg_data(pinref, rng):
    q, v = pinref.random_state(rng)
    _, _, J_WF, _, R_WL = pinref.terms(q, v)
    lam_W = rng.normal(0.0, 5.0, (4, 3))
    F_m_W = lam_W + rng.normal(0.0, 2.0, (4, 3))  # measured = predicted + an error
    return J_WF, R_WL, lam_W, F_m_W


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_feedforward_and_force_terms_per_law(pinref, cfg, name):
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    J_WF, R_WL, lam_W, F_m_W = _random_leg_data(pinref, rng)
    spec = parse_controller(name)
    stance = np.array([1, 0, 1, 1], bool)
    q_d, qd_d, tau_id = (rng.normal(size=robot.NUM_JOINTS) for _ in range(3))
    out = ServoMapper(cfg).map(spec, q_d, qd_d, tau_id, lam_W, stance, J_WF, R_WL)
    assert np.array_equal(out.q_d, q_d) and np.array_equal(out.qd_d, qd_d)
    if spec.feedforward:
        assert np.array_equal(out.ff_d, tau_id)
    else:
        assert (out.ff_d == 0).all()
    if not spec.force_control:
        assert (out.force_gain == 0).all() and (out.f_d == 0).all()
        return
    k_F = cfg.k_F
    for leg in range(robot.NUM_LEGS):
        if not stance[leg]:
            assert (out.force_gain[leg] == 0).all() and (out.f_d[leg] == 0).all()
            continue
        J_leg = J_WF[leg][:, robot.NV_BASE + robot.leg_slice(leg).start:
                          robot.NV_BASE + robot.leg_slice(leg).stop]
        # What the robot computes (robot_command_t): force_gain (F_m,L - f_d,L) ...
        F_m_L = R_WL[leg].T @ F_m_W[leg]
        robot_term = out.force_gain[leg] @ (F_m_L - out.f_d[leg])
        # ... is the paper's eq. 9, scaled: k_F J^T (F_m,W - lambda_W).
        paper_term = k_F * J_leg.T @ (F_m_W[leg] - lam_W[leg])
        assert np.allclose(robot_term, paper_term, rtol=0,
                           atol=ALGEBRA_TOL * max(1.0, np.abs(paper_term).max()))
        # f_d is lambda in the sensor frame.
        assert np.allclose(R_WL[leg] @ out.f_d[leg], lam_W[leg], rtol=0, atol=ALGEBRA_TOL * 10)


def test_force_feedback_yields_to_extra_ground_force(pinref, cfg):
    """An unexpected upward ground force makes the motors push the foot up (the leg yields).

    The power of the force-control torque on a joint motion that lifts the foot
    relative to the trunk (qd = J_leg^-1 e_z) is k_F dF . e_z > 0.
    """
    rng = np.random.default_rng(42)
    J_WF, R_WL, _, _ = _random_leg_data(pinref, rng)
    lam_W = np.tile([0.0, 0.0, 7.0], (4, 1))
    out = ServoMapper(cfg).map(parse_controller("LG-F/ID"), *(np.zeros(12),) * 3, lam_W,
                               np.ones(4, bool), J_WF, R_WL)
    for leg in range(robot.NUM_LEGS):
        F_m_W = lam_W[leg] + [0.0, 0.0, 3.0]  # the ground pushes 3 N harder than predicted
        tau_F = out.force_gain[leg] @ (R_WL[leg].T @ F_m_W - out.f_d[leg])
        cols = slice(robot.NV_BASE + 3 * leg, robot.NV_BASE + 3 * leg + 3)
        qd_up = np.linalg.solve(J_WF[leg][:, cols], [0.0, 0.0, 1.0])
        assert tau_F @ qd_up == pytest.approx(cfg.k_F * 3.0, rel=1e-9)


def test_hg_damping_keeps_the_400hz_servo_stable(pinref, cfg):
    """kd_HG * dt / I < DAMPING_STEP_MAX for each joint, I = smallest diagonal
    inertia (others locked) over postures sampled in the joint limits (link,
    from the URDF) + rotor inertia (config/robot.yaml). hip_rx is lightest with
    the leg folded (~1.2e-4 kg m^2 + rotor), the knee everywhere (5.4e-5 + rotor)."""
    rotor = config.load(RobotConfig, "robot").per_joint("rotor_inertia")
    kd = cfg.high_gains.per_joint("kd")
    rng = np.random.default_rng(0)
    I_min = np.full(robot.NUM_JOINTS, np.inf)
    for _ in range(200):
        q = pinref.q_pin([0.0, 0.0, 0.2], np.eye(3), rng.uniform(robot.Q_MIN, robot.Q_MAX))
        M, *_ = pinref.terms(q, np.zeros(robot.NV))
        I_min = np.minimum(I_min, np.diag(M)[robot.NV_BASE:])
    step = kd * SERVO_DT / (I_min + rotor)
    report = dict(zip(robot.API_JOINT_NAMES, step.round(2), strict=True))
    assert step.max() < DAMPING_STEP_MAX, report


def test_run_time_k_F_has_the_config_bound(cfg):
    # One bound, checked in ControllerConfig: the run-time setter (`lddaemon ctl set k_F`)
    # refuses what the file would, with the same message, and keeps the old value.
    from lddaemon.control.whole_body import WholeBodyController
    from lddaemon.model.rigid_body import RigidBodyModel

    robot_cfg = config.load(RobotConfig, "robot")
    wbc = WholeBodyController(RigidBodyModel(robot_cfg), robot_cfg, cfg)
    wbc.set_k_F(K_F_MAX)
    assert wbc.k_F == K_F_MAX and wbc.mapper.config.k_F == K_F_MAX
    for bad in (-0.1, K_F_MAX + 0.1, float("nan")):
        with pytest.raises(ValueError) as at_run_time:
            wbc.set_k_F(bad)
        with pytest.raises(config.ConfigError) as in_the_file:
            config.load(ControllerConfig, "controller", {"k_F": bad})
        assert str(at_run_time.value) in str(in_the_file.value)
        assert wbc.k_F == K_F_MAX
