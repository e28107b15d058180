"""Analytic leg kinematics: round trips, workspace limits, Pinocchio and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lddaemon.core import robot
from lddaemon.model import leg_ik
from lddaemon.model.leg_ik import (
    REFERENCE_SINGULARITY_TOLERANCE,
    SingularLegError,
    UnreachableError,
    leg_fk,
    leg_ik_acceleration,
    leg_ik_motion,
    leg_ik_motion_clamped,
    leg_ik_velocity,
    leg_jacobian,
    leg_jacobian_dot_qd,
    shank_top_fk,
)
from lddaemon.model.rigid_body import RigidBodyModel

SEED = 7
SAMPLES_PER_LEG = 500
# FK(IK(p)) is a few trig evaluations on ~0.2 m: rounding is ~1e-16 m; 1e-9 m
# leaves room for the acos near the straight knee.
POSITION_TOL = 1e-9  # [m]
# Away from singularities (margins below) joint errors are position errors / ~0.02 m.
ANGLE_TOL = 1e-9  # [rad]
# Two implementations of the same chain (math vs Pinocchio SE(3) products).
PINOCCHIO_TOL = 1e-12  # [m]
# Keep samples this far from the singular straight/folded knee [rad] and from the
# hip_ry height in the leg plane [m], where IK is ill-conditioned.
KNEE_MARGIN = 0.05
PLANE_Z_MARGIN = 0.02
# Central differences: step and tolerance (truncation ~ h^2 |f'''|, rounding ~ eps/h).
FD_STEP = 1e-6
FD_TOL = 1e-7
# Second differences for accelerations (rounding ~ eps/h^2), relative to the value scale.
FD2_STEP = 2e-5
FD2_TOL = 1e-5

# Differences of IK need a well-conditioned leg (normalised |det J|, 1 = orthogonal
# columns): near a singularity the higher derivatives of q(t) blow up the truncation error.
CONDITIONING_MIN = 0.1

LEGS = range(robot.NUM_LEGS)


def conditioning(leg: int, q_leg: np.ndarray) -> float:
    J = leg_jacobian(leg, q_leg)
    return abs(np.linalg.det(J)) / np.prod(np.linalg.norm(J, axis=0))


def knee_angle(leg: int, phi: np.ndarray) -> np.ndarray:
    """Knee joint angle for knee bend phi from the straight leg, on the IK branch."""
    beta = math.atan2(robot.FOOT_X, robot.FOOT_Z)
    return robot.KNEE_BEND_SIGN[leg] * phi - robot.FORE[leg] * beta


def sample_branch(leg: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) joint angles within limits, on the knee branch, away from its singular ends."""
    s = robot.leg_slice(leg)
    lo, hi = robot.Q_MIN[s], robot.Q_MAX[s]
    phi_lo, phi_hi = leg_ik._PHI_RANGE[leg]
    q = rng.uniform(lo, hi, size=(n, 3))
    q[:, 2] = knee_angle(leg, rng.uniform(phi_lo + KNEE_MARGIN, phi_hi - KNEE_MARGIN, size=n))
    assert np.all((q >= lo) & (q <= hi))
    return q


def plane_z(leg: int, q_leg: np.ndarray) -> float:
    """z of the foot in the leg plane (hip_rx frame) [m]: undo the hip roll."""
    p = leg_fk(leg, q_leg) - robot.P_B_HIPRX[leg]
    c, s = math.cos(q_leg[0]), math.sin(q_leg[0])
    return -s * p[1] + c * p[2]


@pytest.mark.parametrize("leg", LEGS)
def test_zero_configuration_is_sum_of_offsets(leg):
    expected = (robot.P_B_HIPRX[leg] + robot.P_HIPRX_HIPRY[leg] + robot.P_HIPRY_KNEE[leg]
                + robot.P_KNEE_FOOT[leg])
    np.testing.assert_allclose(leg_fk(leg, np.zeros(3)), expected, atol=1e-15)


@pytest.mark.parametrize("leg", LEGS)
def test_fk_ik_round_trip_over_workspace(leg):
    rng = np.random.default_rng(SEED + leg)
    s = robot.leg_slice(leg)
    for q in sample_branch(leg, SAMPLES_PER_LEG, rng):
        p = leg_fk(leg, q)
        q_ik = leg_ik.leg_ik(leg, p)
        np.testing.assert_allclose(leg_fk(leg, q_ik), p, atol=POSITION_TOL)
        assert np.all(q_ik >= robot.Q_MIN[s]) and np.all(q_ik <= robot.Q_MAX[s])
        phi = robot.KNEE_BEND_SIGN[leg] * (q_ik[2] - knee_angle(leg, 0.0))
        assert -ANGLE_TOL <= phi <= math.pi + ANGLE_TOL  # on the branch
        if plane_z(leg, q) < -PLANE_Z_MARGIN:  # foot below the hip: the preferred, unique solution
            np.testing.assert_allclose(q_ik, q, atol=ANGLE_TOL)


@pytest.mark.parametrize("leg", LEGS)
def test_round_trip_at_the_ends_of_the_knee_range(leg):
    for phi in leg_ik._PHI_RANGE[leg]:
        q = np.array([0.1, 0.3 * robot.FORE[leg], knee_angle(leg, phi)])
        p = leg_fk(leg, q)
        np.testing.assert_allclose(leg_fk(leg, leg_ik.leg_ik(leg, p)), p, atol=POSITION_TOL)


@pytest.mark.parametrize("leg", LEGS)
def test_knees_point_towards_each_other(leg):
    """A bent leg in the usual posture: the knee lies between the hip and the trunk's middle."""
    q = leg_ik.leg_ik(leg, robot.P_B_HIPRX[leg] + robot.P_HIPRX_HIPRY[leg] + [0.0, 0.0, -0.13])
    knee_x = robot.P_B_HIPRX[leg, 0] - robot.UPPER_LEG_LENGTH * math.sin(q[1])
    assert np.sign(knee_x - robot.P_B_HIPRX[leg, 0]) == -robot.FORE[leg]
    assert np.sign(q[2]) == robot.KNEE_BEND_SIGN[leg]


@pytest.mark.parametrize("leg", LEGS)
def test_unreachable_too_far(leg):
    hip_ry = robot.P_B_HIPRX[leg] + robot.P_HIPRX_HIPRY[leg]
    target = hip_ry + [0.0, 0.0, -(leg_ik.REACH_RANGE[leg][1] + 1e-3)]
    with pytest.raises(UnreachableError, match="outside the reachable range") as info:
        leg_ik.leg_ik(leg, target)
    assert info.value.leg == leg
    np.testing.assert_array_equal(info.value.p_BF_B, target)
    assert robot.LEGS[leg] in str(info.value)


@pytest.mark.parametrize("leg", LEGS)
def test_unreachable_too_close(leg):
    hip_ry = robot.P_B_HIPRX[leg] + robot.P_HIPRX_HIPRY[leg]
    target = hip_ry + [0.0, 0.0, -(leg_ik.REACH_RANGE[leg][0] - 1e-3)]
    with pytest.raises(UnreachableError, match="outside the reachable range"):
        leg_ik.leg_ik(leg, target)
    # Closer to the roll axis than the lateral hip offset: no roll angle fits.
    with pytest.raises(UnreachableError, match="lateral offset"):
        leg_ik.leg_ik(leg, robot.P_B_HIPRX[leg] + [0.05, 0.0, -0.01])


@pytest.mark.parametrize("leg", LEGS)
def test_unreachable_beyond_joint_limits(leg):
    s = robot.leg_slice(leg)
    q_knee = knee_angle(leg, 1.0)
    # hip roll past its upper limit, foot well below the hip
    q = np.array([robot.Q_MAX[s][0] + 0.1, 0.2, q_knee])
    with pytest.raises(UnreachableError, match="hip_rx outside its limits"):
        leg_ik.leg_ik(leg, leg_fk(leg, q))
    # hip pitch past its limit on the side the leg swings furthest (foot above the hip)
    q_ry = robot.Q_MAX[s][1] + 0.1 if robot.IS_FRONT[leg] else robot.Q_MIN[s][1] - 0.1
    with pytest.raises(UnreachableError, match="hip_ry outside its limits"):
        leg_ik.leg_ik(leg, leg_fk(leg, np.array([0.0, q_ry, q_knee])))
    # knee folded past its limit: too close
    phi = leg_ik._PHI_RANGE[leg][1] + 0.1
    with pytest.raises(UnreachableError, match="knee limits"):
        leg_ik.leg_ik(leg, leg_fk(leg, np.array([0.0, 0.2, knee_angle(leg, phi)])))


@pytest.fixture(scope="module")
def rigid_body() -> RigidBodyModel:
    return RigidBodyModel()


def test_fk_and_jacobian_agree_with_pinocchio(rigid_body):
    rng = np.random.default_rng(SEED)
    q = rigid_body.q.copy()
    q[:7] = [0, 0, 0, 0, 0, 0, 1]  # trunk at the identity: W = B
    for _ in range(20):
        q_api = rng.uniform(robot.Q_MIN, robot.Q_MAX)
        q[7:] = rigid_body.ordering.to_engine(q_api)
        rigid_body.update(q, np.zeros(robot.NV))
        for leg in LEGS:
            q_leg = q_api[robot.leg_slice(leg)]
            np.testing.assert_allclose(leg_fk(leg, q_leg), rigid_body.p_WF[leg], atol=PINOCCHIO_TOL)
            lower = rigid_body.data.oMf[rigid_body.lower_leg_frame_ids[leg]]  # origin at the knee joint
            top = lower.act(np.array([-robot.FORE[leg] * robot.FOOT_X, 0.0, -leg_ik.SHANK_TOP_Z]))
            np.testing.assert_allclose(shank_top_fk(leg, q_leg), top, atol=PINOCCHIO_TOL)
            cols = robot.NV_BASE + rigid_body.ordering.engine_from_api[robot.leg_slice(leg)]
            np.testing.assert_allclose(leg_jacobian(leg, q_leg), rigid_body.J_WF[leg][:, cols],
                                       atol=PINOCCHIO_TOL)


@pytest.mark.parametrize("leg", LEGS)
def test_jacobians_vs_finite_differences(leg):
    rng = np.random.default_rng(SEED + 10 + leg)
    for q in sample_branch(leg, 20, rng):
        J = leg_jacobian(leg, q)
        for k in range(3):
            dq = np.zeros(3)
            dq[k] = FD_STEP
            fd = (leg_fk(leg, q + dq) - leg_fk(leg, q - dq)) / (2 * FD_STEP)
            np.testing.assert_allclose(J[:, k], fd, atol=FD_TOL)
        qd = rng.normal(size=3)
        fd = (leg_jacobian(leg, q + FD_STEP * qd) @ qd
              - leg_jacobian(leg, q - FD_STEP * qd) @ qd) / (2 * FD_STEP)
        np.testing.assert_allclose(leg_jacobian_dot_qd(leg, q, qd), fd, atol=FD_TOL)


@pytest.mark.parametrize("leg", LEGS)
def test_velocity_and_acceleration_maps(leg):
    """Joint motion of IK along a foot path p(t) = p + v t + a t^2 / 2, by differences."""
    rng = np.random.default_rng(SEED + 20 + leg)
    for q in sample_branch(leg, 20, rng):
        if plane_z(leg, q) > -PLANE_Z_MARGIN or conditioning(leg, q) < CONDITIONING_MIN:
            continue  # keep to the well-conditioned, unique-solution region
        # Swing-foot magnitudes: ~0.2 m/s, ~2 m/s^2.
        p, v, a = leg_fk(leg, q), 0.2 * rng.normal(size=3), 2.0 * rng.normal(size=3)

        def q_at(t, p=p, v=v, a=a):
            return leg_ik.leg_ik(leg, p + v * t + 0.5 * a * t * t)

        qd = leg_ik_velocity(leg, q, v)
        np.testing.assert_allclose(leg_jacobian(leg, q) @ qd, v, atol=1e-12)
        fd_qd = (q_at(FD_STEP) - q_at(-FD_STEP)) / (2 * FD_STEP)
        np.testing.assert_allclose(qd, fd_qd, rtol=0, atol=FD_TOL * max(1.0, np.abs(qd).max()))

        qdd = leg_ik_acceleration(leg, q, qd, a)
        fd_qdd = (q_at(FD2_STEP) - 2 * q_at(0.0) + q_at(-FD2_STEP)) / FD2_STEP**2
        scale = max(1.0, np.abs(qdd).max())
        np.testing.assert_allclose(qdd, fd_qdd, rtol=0, atol=FD2_TOL * scale)


@pytest.mark.parametrize("leg", LEGS)
def test_singular_leg_is_refused(leg):
    q_straight = np.array([0.0, 0.3, knee_angle(leg, 0.0)])
    with pytest.raises(SingularLegError, match="singular") as info:
        leg_ik_velocity(leg, q_straight, np.array([0.0, 0.0, 0.1]))
    assert info.value.leg == leg
    with pytest.raises(SingularLegError):
        leg_ik_acceleration(leg, q_straight, np.zeros(3), np.zeros(3))


def test_clamped_motion_stretches_towards_an_unreachable_target():

    for leg in range(robot.NUM_LEGS):
        hip = robot.P_B_HIPRX[leg]
        far = hip + np.array([0.0, 0.0, -0.19])  # just beyond the leg (reach 0.177 m from hip_ry)
        q, qd, qdd, clamped = leg_ik_motion_clamped(leg, far, (0.1, 0, 0), (1.0, 0, 0))
        assert clamped and qd == (0.0, 0.0, 0.0) and qdd == (0.0, 0.0, 0.0)
        p = leg_fk(leg, np.array(q))
        direction = (far - hip) / np.linalg.norm(far - hip)
        # The foot ends on the hip-target line (tolerance: IK round-off), nearly at full reach.
        assert np.linalg.norm(np.cross(p - hip, direction)) < 1e-9
        assert np.linalg.norm(p - hip) > 0.9 * 0.17
        # A reachable target is untouched.
        q0, _, _, clamped0 = leg_ik_motion_clamped(leg, p, (0, 0, 0), (0, 0, 0))
        assert not clamped0 and np.allclose(q0, q, atol=1e-9)


def test_clamped_motion_pulls_a_target_beyond_a_joint_limit_towards_the_hip():
    """Feet high and wide (swings over unperceived blocks with the trunk shifted
    sideways; targets logged on the demo course) need hip_rx beyond its limit: the
    clamped IK returns angles within the limits instead of raising."""
    from lddaemon.model.leg_ik import _SAFE_POINT, leg_ik

    for leg in range(robot.NUM_LEGS):
        leg_ik(leg, _SAFE_POINT[leg])  # the fallback's centre is reachable
    for leg, target in ((2, (-0.1097, 0.0863, -0.0311)), (0, (0.1044, 0.0895, -0.0359))):
        wide = np.array(target)  # [m] in B
        with pytest.raises(UnreachableError, match="hip_rx"):
            leg_ik(leg, wide)
        q, qd, qdd, clamped = leg_ik_motion_clamped(leg, wide, (0.1, 0, 0), (1.0, 0, 0))
        assert clamped and qd == (0.0, 0.0, 0.0) and qdd == (0.0, 0.0, 0.0)
        lo, hi = robot.Q_MIN[robot.leg_slice(leg)], robot.Q_MAX[robot.leg_slice(leg)]
        assert np.all(np.array(q) >= lo) and np.all(np.array(q) <= hi)
        p = leg_fk(leg, np.array(q))
        assert np.linalg.norm(p - wide) < 0.5 * np.linalg.norm(np.array(_SAFE_POINT[leg]) - wide)


def test_clamped_motion_holds_a_target_at_a_near_singular_posture():
    """A hind foot's reference far behind and out from its hip (11 cm, 6 cm; logged on the
    `step` scenario as it came back into reach) at a posture whose Jacobian's measure is
    0.016: inverted, a 0.5 m/s foot velocity needs ~200 rad/s (and the rates' own Jdot qd
    5e5 rad/s^2). The clamped IK treats it like a target out of reach: pulled in to a
    posture of measure >= REFERENCE_SINGULARITY_TOLERANCE, held at rest, within 1 cm."""

    leg, q_near = 2, np.array([0.47, 0.67, 0.3])
    p = leg_fk(leg, q_near)
    assert leg_ik.SINGULARITY_TOLERANCE < conditioning(leg, q_near) < REFERENCE_SINGULARITY_TOLERANCE
    _, qd_raw, _ = leg_ik_motion(leg, p, (0.0, 0.0, 0.5), (0.0, 0.0, 0.0))
    assert max(map(abs, qd_raw)) > 100.0  # what the reference asked for before
    q, qd, qdd, clamped = leg_ik_motion_clamped(leg, p, (0.0, 0.0, 0.5), (0.0, 0.0, 0.0))
    assert clamped and qd == (0.0, 0.0, 0.0) and qdd == (0.0, 0.0, 0.0)
    assert conditioning(leg, np.array(q)) >= REFERENCE_SINGULARITY_TOLERANCE
    assert np.linalg.norm(leg_fk(leg, np.array(q)) - p) < 0.01


@pytest.mark.parametrize("leg", LEGS)
def test_clamped_motion_answers_every_target_within_limits_and_well_conditioned(leg):
    """The references' IK never raises (a tick must not fail on its reference): for targets
    anywhere in a 0.5 m box about the hip, within reach or not, it returns angles within the
    joint limits at a posture of measure >= REFERENCE_SINGULARITY_TOLERANCE."""

    rng = np.random.default_rng(40 + leg)
    hip = robot.P_B_HIPRX[leg]
    lo, hi = robot.Q_MIN[robot.leg_slice(leg)], robot.Q_MAX[robot.leg_slice(leg)]
    for p in hip + rng.uniform([-0.25, -0.25, -0.25], [0.25, 0.25, 0.1], size=(2000, 3)):
        q, qd, qdd, _ = leg_ik_motion_clamped(leg, p, (0.1, 0.0, 0.0), (0.0, 0.0, 1.0))
        q = np.array(q)
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
        assert conditioning(leg, q) >= REFERENCE_SINGULARITY_TOLERANCE * (1 - 1e-9)
        assert np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))


@pytest.mark.parametrize("leg", LEGS)
def test_motion_in_one_pass_is_bit_identical_to_the_three_maps(leg):
    """leg_ik_motion (the tick's path: the leg-plane foot and the roll's sine and cosine
    computed once) returns exactly what leg_ik, leg_ik_velocity and leg_ik_acceleration do."""

    rng = np.random.default_rng(10 + leg)
    for q in sample_branch(leg, 300, rng):
        if conditioning(leg, q) < 10 * leg_ik.SINGULARITY_TOLERANCE:
            continue
        p, v, a = leg_fk(leg, q), rng.normal(0.0, 0.2, 3), rng.normal(0.0, 2.0, 3)
        q1, qd1, qdd1 = leg_ik_motion(leg, p, v, a)
        q0 = leg_ik.leg_ik(leg, p)
        assert list(q1) == q0.tolist()
        assert list(qd1) == leg_ik_velocity(leg, q0, v).tolist()
        assert list(qdd1) == leg_ik_acceleration(leg, q0, leg_ik_velocity(leg, q0, v), a).tolist()
