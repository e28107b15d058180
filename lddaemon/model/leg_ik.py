"""Analytic kinematics of one LittleDog leg in the trunk frame B.

Each leg is a hip roll (``HIP_RX``, axis x of B) followed by two parallel
pitch joints (``HIP_RY``, ``KNEE_RY``, axis y of the hip). With the offsets of
:mod:`lddaemon.core.robot`, the foot centre F of leg ``leg`` with joint angles
``q_leg = (q_rx, q_ry, q_kn)`` [rad] (API order) is::

    p_BF_B = P_B_HIPRX + Rx(q_rx) @ (P_HIPRX_HIPRY
                                     + Ry(q_ry) @ (P_HIPRY_KNEE + Ry(q_kn) @ P_KNEE_FOOT))

Both pitch joints rotate in the *leg plane*, the plane through the hip_ry
joint normal to its axis. In the hip_rx frame the foot is at
``r = (x, d, z)`` with the constant lateral offset ``d = P_HIPRX_HIPRY[leg, 1]``
and ``(x, z)`` the position of the foot in the leg plane.

Branches
--------
*Knee*: the knee angle measured from the straight leg is
``phi = KNEE_BEND_SIGN[leg] * (q_kn + FORE[leg] * beta)`` with
``beta = atan2(FOOT_X, FOOT_Z)`` (the lower leg's foot offset is not on the
shank's axis, so the straight leg is at ``q_kn = -FORE * beta``, not 0). IK
returns the branch ``phi in [0, pi]``: front knees bend rearward (``q_kn``
negative), hind knees forward (positive), the knees pointing towards each
other. The zero configuration of a front leg (``q_kn = 0``) lies on the other
branch by ``beta`` = 0.26 rad; IK never returns it.

*Hip roll*: the foot may lie below (``z <= 0``, the walking posture, preferred)
or above the hip_ry joint in the leg plane (two roll angles); the second is
returned only when the preferred one violates the hip_rx or hip_ry limits.

Hip pitch is unique modulo 2 pi; the representative within the joint limits is
returned. Results outside ``robot.Q_MIN``/``robot.Q_MAX`` raise
:class:`UnreachableError`.

Cost: :func:`leg_ik_motion` runs 4x per 10 ms control tick, on scalar
``math`` and Python floats only (~7 us per leg: the leg-plane foot and the roll's
cosine and sine are computed once for the Jacobian and its derivative); the
array functions wrap the same scalar code.
"""

from __future__ import annotations

import math

import numpy as np

from lddaemon.core import robot

# Targets this far [m] outside the reachable hip_ry-foot distance range are
# clipped onto it instead of rejected: a foot position computed by FK at the
# straight or fully folded knee must come back through IK despite rounding.
REACH_TOLERANCE = 1e-9

# Joint angles this far [rad] outside the limits are accepted (and clipped):
# FK -> IK at a limit must not fail on rounding.
LIMIT_TOLERANCE = 1e-9

# Below this normalised Jacobian determinant |det J| / (|J_0| |J_1| |J_2|)
# (1 for orthogonal columns, 0 at a singularity) the velocity and acceleration
# maps refuse to invert the Jacobian: the joint rates would be amplified by more
# than ~1/SINGULARITY_TOLERANCE. Singular are the straight or fully folded knee
# and a foot at the height of the hip_ry joint in the leg plane (z = 0).
SINGULARITY_TOLERANCE = 1e-3
# The same measure below which leg_ik_motion_clamped treats a target as out of reach: a
# reference's rates near the workspace's edge amplified up to ~1/measure. A hind foot's
# reference coming back into reach with a nearly straight knee (measure 0.016) asked for
# 400 rad/s and 4e6 rad/s^2, eq. 7 for 8 kN, and the saturated feedforward threw the
# robot off all four feet (docs/planning.md, "The leg's reference at its workspace's
# edge"); walking references stay above 0.1 (0.11-0.59 over flat, step, blocks, logs).
REFERENCE_SINGULARITY_TOLERANCE = 0.05

# The closed form assumes the chain of littledog.md: hip_ry offset purely lateral,
# knee straight below hip_ry, foot offset in the leg plane. Fail at import if not.
if not (np.all(robot.P_HIPRX_HIPRY[:, [0, 2]] == 0.0) and np.all(robot.P_HIPRY_KNEE[:, :2] == 0.0)
        and np.all(robot.P_KNEE_FOOT[:, 1] == 0.0)
        and np.all(robot.P_HIPRY_KNEE[:, 2] == -robot.UPPER_LEG_LENGTH)
        and np.all(np.hypot(robot.P_KNEE_FOOT[:, 0], robot.P_KNEE_FOOT[:, 2])
                   == np.hypot(robot.FOOT_X, robot.FOOT_Z))):
    raise ImportError("lddaemon.core.robot leg offsets do not have the structure leg_ik assumes")

_L1 = robot.UPPER_LEG_LENGTH  # hip_ry -> knee
_L2 = math.hypot(robot.FOOT_X, robot.FOOT_Z)  # knee -> foot centre
_BETA = math.atan2(robot.FOOT_X, robot.FOOT_Z)  # foot offset angle of the lower leg


def _leg_constants(leg: int) -> tuple[float, float, float, float, float, float]:
    """(hip_x, hip_y, hip_z, d, wx, wz) of ``leg`` as Python floats."""
    hx, hy, hz = (float(c) for c in robot.P_B_HIPRX[leg])
    d = float(robot.P_HIPRX_HIPRY[leg, 1])
    wx = float(robot.P_KNEE_FOOT[leg, 0])
    wz = float(robot.P_KNEE_FOOT[leg, 2])
    return hx, hy, hz, d, wx, wz


_CONST = tuple(_leg_constants(leg) for leg in range(robot.NUM_LEGS))
_FORE = tuple(float(f) for f in robot.FORE)
_BEND = tuple(float(s) for s in robot.KNEE_BEND_SIGN)
_QMIN = tuple(tuple(float(robot.Q_MIN[robot.joint_index(leg, j)]) for j in range(3))
              for leg in range(robot.NUM_LEGS))
_QMAX = tuple(tuple(float(robot.Q_MAX[robot.joint_index(leg, j)]) for j in range(3))
              for leg in range(robot.NUM_LEGS))


def _knee_phi_range(leg: int) -> tuple[float, float]:
    """Knee bend ``phi`` [rad] reachable on the IK branch within the knee limits."""
    # q_kn = BEND * phi - FORE * beta is monotonic in phi.
    lo, hi = _QMIN[leg][robot.KNEE_RY], _QMAX[leg][robot.KNEE_RY]
    a = _BEND[leg] * (lo + _FORE[leg] * _BETA)
    b = _BEND[leg] * (hi + _FORE[leg] * _BETA)
    phi_lo, phi_hi = max(0.0, min(a, b)), min(math.pi, max(a, b))
    if phi_lo > phi_hi:
        raise ValueError(f"leg {robot.LEGS[leg]}: knee limits [{lo}, {hi}] exclude the IK branch")
    return phi_lo, phi_hi


def _distance(phi: float) -> float:
    """hip_ry -> foot distance [m] at knee bend ``phi`` [rad] (law of cosines)."""
    return math.sqrt(max(0.0, _L1 * _L1 + _L2 * _L2 + 2.0 * _L1 * _L2 * math.cos(phi)))


_PHI_RANGE = tuple(_knee_phi_range(leg) for leg in range(robot.NUM_LEGS))
# (min, max) hip_ry -> foot distance [m] per leg on the IK branch within the knee limits.
REACH_RANGE = tuple((_distance(hi), _distance(lo)) for lo, hi in _PHI_RANGE)


class UnreachableError(ValueError):
    """A foot target the leg cannot reach on its knee branch within its joint limits.

    Attributes: ``leg`` (API leg index), ``p_BF_B`` (the target (3,) [m], trunk frame).
    """

    def __init__(self, leg: int, p_BF_B: np.ndarray, reason: str):
        self.leg = leg
        self.p_BF_B = np.array(p_BF_B, dtype=float)
        p = ", ".join(f"{c:+.4f}" for c in self.p_BF_B)
        super().__init__(
            f"leg {robot.LEGS[leg]}: foot target p_BF_B = ({p}) m unreachable: {reason}")


class SingularLegError(ValueError):
    """The leg Jacobian is (near) singular; joint rates for a foot velocity are undefined.

    Attributes: ``leg`` (API leg index), ``q_leg`` (3,) [rad], ``measure`` (the
    normalised determinant, compared with :data:`SINGULARITY_TOLERANCE`).
    """

    def __init__(self, leg: int, q_leg: np.ndarray, measure: float):
        self.leg = leg
        self.q_leg = np.array(q_leg, dtype=float)
        self.measure = measure
        q = ", ".join(f"{c:+.4f}" for c in self.q_leg)
        super().__init__(
            f"leg {robot.LEGS[leg]}: Jacobian singular at q_leg = ({q}) rad "
            f"(normalised |det J| = {measure:.2e} < {SINGULARITY_TOLERANCE:g}; "
            "knee straight or folded, or foot level with the hip_ry joint)")


def _plane(leg: int, q_ry: float, q_kn: float) -> tuple[float, float, float, float]:
    """Foot (x, z) from hip_ry and knee->foot (fx, fz) in the leg plane, hip_rx frame [m]."""
    _, _, _, _, wx, wz = _CONST[leg]
    s = q_ry + q_kn
    cs, ss = math.cos(s), math.sin(s)
    fx = wx * cs + wz * ss  # Ry(q_ry + q_kn) @ P_KNEE_FOOT
    fz = -wx * ss + wz * cs
    x = -_L1 * math.sin(q_ry) + fx  # + Ry(q_ry) @ P_HIPRY_KNEE
    z = -_L1 * math.cos(q_ry) + fz
    return x, z, fx, fz


# The public functions take and return numpy arrays; the per-tick work
# (:func:`leg_ik_motion`) runs on the scalar cores below, which take and return
# Python floats: numpy's per-call overhead on 3-vectors costs more than the math.

def _floats3(v) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def leg_fk(leg: int, q_leg: np.ndarray) -> np.ndarray:
    """Foot centre position ``p_BF_B`` (3,) [m] in the trunk frame B.

    ``q_leg`` (3,) [rad]: (HIP_RX, HIP_RY, KNEE_RY) of API leg ``leg``.
    """
    hx, hy, hz, d, _, _ = _CONST[leg]
    q_rx, q_ry, q_kn = _floats3(q_leg)
    x, z, _, _ = _plane(leg, q_ry, q_kn)
    c, s = math.cos(q_rx), math.sin(q_rx)
    return np.array([hx + x, hy + c * d - s * z, hz + s * d + c * z])


# Upper end of the shank capsule's axis below the knee [m] (the capsule, caps included,
# spans SHANK_LENGTH about SHANK_CENTRE_Z, on the foot's x offset; littledog.md).
SHANK_TOP_Z = robot.SHANK_CENTRE_Z - (0.5 * robot.SHANK_LENGTH - robot.SHANK_RADIUS)


def shank_top_fk(leg: int, q_leg: np.ndarray) -> np.ndarray:
    """Upper end of the shank capsule's axis ``p_BS_B`` (3,) [m] in B: its axis runs from
    there to just above the foot centre, radius ``robot.SHANK_RADIUS`` (a hind shank
    reaches that far ahead of its knee, a front one behind). It is the point
    ``(px, 0, pz) = (-FORE FOOT_X, 0, -SHANK_TOP_Z)`` of the lower leg's frame (origin at
    the knee)."""
    hx, hy, hz, d, _, _ = _CONST[leg]
    q_rx, q_ry, q_kn = _floats3(q_leg)
    x, z, fx, fz = _plane(leg, q_ry, q_kn)
    px, pz = -robot.FORE[leg] * robot.FOOT_X, -SHANK_TOP_Z
    s = q_ry + q_kn
    cs, ss = math.cos(s), math.sin(s)
    x, z = x - fx + px * cs + pz * ss, z - fz - px * ss + pz * cs  # knee + Ry(s) (px, 0, pz)
    c, sn = math.cos(q_rx), math.sin(q_rx)
    return np.array([hx + x, hy + c * d - sn * z, hz + sn * d + c * z])


def _jacobian(leg: int, q_rx: float, q_ry: float, q_kn: float) -> tuple[tuple[float, float, float], ...]:
    """Rows of :func:`leg_jacobian` as float triples."""
    return _jacobian_at(leg, _plane(leg, q_ry, q_kn), math.cos(q_rx), math.sin(q_rx))


def _jacobian_at(leg: int, plane: tuple[float, float, float, float], c: float,
                 s: float) -> tuple[tuple[float, float, float], ...]:
    """:func:`_jacobian` from the leg-plane foot ``plane`` (:func:`_plane`) and the cosine
    ``c`` and sine ``s`` of the hip roll (shared with :func:`_jacobian_dot_qd_at`)."""
    _, _, _, d, _, _ = _CONST[leg]
    x, z, fx, fz = plane
    # Columns in the hip_rx frame, then rotated by Rx(q_rx):
    #   roll:  e_x x r = (0, -z, d);  pitch: e_y x (x, 0, z) = (z, 0, -x);  knee: (fz, 0, -fx).
    return ((0.0, z, fz),
            (-c * z - s * d, s * x, s * fx),
            (-s * z + c * d, -c * x, -c * fx))


def leg_jacobian(leg: int, q_leg: np.ndarray) -> np.ndarray:
    """Jacobian ``d p_BF_B / d q_leg`` (3, 3) [m/rad], rows x, y, z of B, columns API joints."""
    return np.array(_jacobian(leg, *_floats3(q_leg)))


def _jacobian_dot_qd(leg: int, q_rx: float, q_ry: float, q_kn: float,
                     w_rx: float, w_ry: float, w_kn: float) -> tuple[float, float, float]:
    """:func:`leg_jacobian_dot_qd` on floats."""
    return _jacobian_dot_qd_at(leg, _plane(leg, q_ry, q_kn), math.cos(q_rx), math.sin(q_rx),
                               w_rx, w_ry, w_kn)


def _jacobian_dot_qd_at(leg: int, plane: tuple[float, float, float, float], c: float, s: float,
                        w_rx: float, w_ry: float, w_kn: float) -> tuple[float, float, float]:
    """:func:`_jacobian_dot_qd` from the leg-plane foot and the hip roll's cosine and sine
    (see :func:`_jacobian_at`)."""
    _, _, _, d, _, _ = _CONST[leg]
    x, z, fx, fz = plane
    w_s = w_ry + w_kn
    # Leg-plane velocity and acceleration (zero qdd); d fx/ds = fz, d fz/ds = -fx.
    xd = z * w_ry + fz * w_kn
    zd = -x * w_ry - fx * w_kn
    xdd = zd * w_ry - fx * w_s * w_kn
    zdd = -xd * w_ry - fz * w_s * w_kn
    # In the hip_rx frame, r = (x, d, z), rd = (xd, 0, zd):
    #   a = w_rx^2 e_x x (e_x x r) + 2 w_rx e_x x rd + rdd
    #     = (xdd, -w_rx^2 d - 2 w_rx zd, -w_rx^2 z + zdd)
    ay = -w_rx * w_rx * d - 2.0 * w_rx * zd
    az = -w_rx * w_rx * z + zdd
    return xdd, c * ay - s * az, s * ay + c * az


def leg_jacobian_dot_qd(leg: int, q_leg: np.ndarray, qd_leg: np.ndarray) -> np.ndarray:
    """``Jdot(q) @ qd`` (3,) [m/s^2]: foot acceleration in B at zero joint acceleration.

    ``q_leg`` [rad], ``qd_leg`` [rad/s], (3,) each, API joint order.
    """
    return np.array(_jacobian_dot_qd(leg, *_floats3(q_leg), *_floats3(qd_leg)))


def _within(leg: int, joint: int, q: float) -> bool:
    return _QMIN[leg][joint] - LIMIT_TOLERANCE <= q <= _QMAX[leg][joint] + LIMIT_TOLERANCE


def _wrap_into_limits(leg: int, joint: int, q: float) -> float | None:
    """Representative of angle ``q`` modulo 2 pi within the joint limits, or None."""
    for candidate in (q, q - 2.0 * math.pi, q + 2.0 * math.pi):
        if _within(leg, joint, candidate):
            return min(max(candidate, _QMIN[leg][joint]), _QMAX[leg][joint])
    return None


def _ik(leg: int, p_BF_B) -> tuple[float, float, float]:
    """:func:`leg_ik` on floats (``p_BF_B`` any 3-sequence)."""
    hx, hy, hz, d, wx, wz = _CONST[leg]
    px, py, pz = float(p_BF_B[0]) - hx, float(p_BF_B[1]) - hy, float(p_BF_B[2]) - hz

    # Hip roll: in the y-z plane the foot is at the constant lateral offset d
    # from the roll axis, and at |z| below or above it in the leg plane.
    rho2 = py * py + pz * pz
    if math.sqrt(rho2) < abs(d) - REACH_TOLERANCE:
        raise UnreachableError(
            leg, p_BF_B, f"{math.sqrt(rho2):.4f} m from the hip_rx axis, less than the lateral "
            f"offset {abs(d):.4f} m")
    z_abs = math.sqrt(max(0.0, rho2 - d * d))

    # Knee from the hip_ry -> foot distance (the same for both roll solutions).
    dist = math.hypot(px, z_abs)
    d_min, d_max = REACH_RANGE[leg]
    if not d_min - REACH_TOLERANCE <= dist <= d_max + REACH_TOLERANCE:
        raise UnreachableError(
            leg, p_BF_B, f"hip_ry-foot distance {dist:.4f} m outside the reachable range "
            f"[{d_min:.4f}, {d_max:.4f}] m (knee limits [{_QMIN[leg][2]}, {_QMAX[leg][2]}] rad)")
    cos_phi = (dist * dist - _L1 * _L1 - _L2 * _L2) / (2.0 * _L1 * _L2)
    phi = math.acos(min(1.0, max(-1.0, cos_phi)))
    phi = min(max(phi, _PHI_RANGE[leg][0]), _PHI_RANGE[leg][1])
    q_kn = _BEND[leg] * phi - _FORE[leg] * _BETA
    # Hip_ry -> foot vector (kx, kz) in the leg plane at q_ry = 0; Ry(a) adds a to atan2(x, z).
    ck, sk = math.cos(q_kn), math.sin(q_kn)
    k_angle = math.atan2(wx * ck + wz * sk, -_L1 - wx * sk + wz * ck)

    roll_target = math.atan2(pz, py)
    roll_ok = False
    for z in (-z_abs, z_abs):  # foot below the hip first
        q_rx = _wrap_into_limits(leg, robot.HIP_RX, math.remainder(
            roll_target - math.atan2(z, d), 2.0 * math.pi))
        if q_rx is None:
            continue
        roll_ok = True
        q_ry = _wrap_into_limits(leg, robot.HIP_RY, math.remainder(
            math.atan2(px, z) - k_angle, 2.0 * math.pi))
        if q_ry is not None:
            return q_rx, q_ry, q_kn
    joint = "hip_ry" if roll_ok else "hip_rx"
    j = robot.HIP_RY if roll_ok else robot.HIP_RX
    raise UnreachableError(
        leg, p_BF_B, f"needs {joint} outside its limits [{_QMIN[leg][j]}, {_QMAX[leg][j]}] rad")


def leg_ik(leg: int, p_BF_B: np.ndarray) -> np.ndarray:
    """Joint angles ``q_leg`` (3,) [rad], API order, placing the foot centre at ``p_BF_B`` [m] (B).

    Closed form on the knee branch of ``robot.KNEE_BEND_SIGN`` (see the module
    docstring). Raises :class:`UnreachableError` when the target is too far
    from or too close to the hip, or needs a joint beyond its limits.
    """
    return np.array(_ik(leg, p_BF_B))


_Inverse = tuple[tuple[float, float, float], tuple[float, float, float],
                 tuple[float, float, float], float]


def _inverse(leg: int, q_leg: tuple[float, float, float],
             J: tuple[tuple[float, float, float], ...] | None = None,
             tolerance: float = SINGULARITY_TOLERANCE) -> _Inverse:
    """Rows ``(b x c, c x a, a x b)`` of ``det J(q_leg) J^-1`` and ``det`` (Cramer's rule, 3x3).

    ``J``: the Jacobian at ``q_leg`` if already made (:func:`_jacobian_at`). Cheaper
    than LAPACK here. Raises :class:`SingularLegError` when the normalised
    determinant ``|det J| / prod |J_i|`` is below ``tolerance``
    (:data:`SINGULARITY_TOLERANCE`).
    """
    (a0, b0, c0), (a1, b1, c1), (a2, b2, c2) = _jacobian(leg, *q_leg) if J is None else J
    # Columns a, b, c of J; rows of J^-1 are (b x c, c x a, a x b) / det.
    bc = (b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0)
    ca = (c1 * a2 - c2 * a1, c2 * a0 - c0 * a2, c0 * a1 - c1 * a0)
    ab = (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)
    det = a0 * bc[0] + a1 * bc[1] + a2 * bc[2]
    norms = math.sqrt((a0 * a0 + a1 * a1 + a2 * a2) * (b0 * b0 + b1 * b1 + b2 * b2)
                      * (c0 * c0 + c1 * c1 + c2 * c2))
    measure = abs(det) / max(norms, 1e-300)
    if measure < tolerance:
        raise SingularLegError(leg, np.array(q_leg), measure)
    return bc, ca, ab, det


def _solve(inverse: _Inverse, r0: float, r1: float, r2: float) -> tuple[float, float, float]:
    """``J^-1 (r0, r1, r2)`` from :func:`_inverse`."""
    bc, ca, ab, det = inverse
    return ((bc[0] * r0 + bc[1] * r1 + bc[2] * r2) / det,
            (ca[0] * r0 + ca[1] * r1 + ca[2] * r2) / det,
            (ab[0] * r0 + ab[1] * r1 + ab[2] * r2) / det)


def leg_ik_velocity(leg: int, q_leg: np.ndarray, v_BF_B: np.ndarray) -> np.ndarray:
    """Joint rates ``qd_leg`` (3,) [rad/s] giving foot velocity ``v_BF_B`` (3,) [m/s] in B.

    ``q_leg`` (3,) [rad]. Solves ``J qd = v`` exactly. Near a singularity
    (:data:`SINGULARITY_TOLERANCE`) raises :class:`SingularLegError` rather than
    returning amplified or damped (silently wrong) rates: the caller decides.
    """
    return np.array(_solve(_inverse(leg, _floats3(q_leg)), *_floats3(v_BF_B)))


def leg_ik_acceleration(leg: int, q_leg: np.ndarray, qd_leg: np.ndarray,
                        a_BF_B: np.ndarray) -> np.ndarray:
    """Joint accelerations ``qdd_leg`` (3,) [rad/s^2] for foot acceleration ``a_BF_B`` [m/s^2] in B.

    ``q_leg`` [rad], ``qd_leg`` [rad/s], (3,) each. Solves
    ``J qdd = a - Jdot qd``; raises :class:`SingularLegError` like
    :func:`leg_ik_velocity`.
    """
    q = _floats3(q_leg)
    jx, jy, jz = _jacobian_dot_qd(leg, *q, *_floats3(qd_leg))
    ax, ay, az = _floats3(a_BF_B)
    return np.array(_solve(_inverse(leg, q), ax - jx, ay - jy, az - jz))


ZERO3 = (0.0, 0.0, 0.0)
# Shrink factors tried, in order, on an unreachable target (leg_ik_motion_clamped).
WORKSPACE_SHRINK = (0.998, 0.995, 0.99, 0.98, 0.96, 0.93, 0.9)
LIMIT_SHRINK = (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0)
# Per leg, the foot straight below its hip_ry joint at mid reach, in B [m].
_SAFE_POINT = tuple((hx, hy + d, hz - 0.5 * sum(REACH_RANGE[leg]))
                    for leg, (hx, hy, hz, d, _, _) in enumerate(_CONST))


def leg_ik_motion_clamped(leg: int, p_BF_B, v_BF_B, a_BF_B):
    """:func:`leg_ik_motion`, pulling an unreachable target back into the workspace.

    Returns ``(q_leg, qd_leg, qdd_leg, clamped)``. A target out of reach (or at
    a posture whose Jacobian's measure is below
    :data:`REFERENCE_SINGULARITY_TOLERANCE`) is moved towards the hip_rx joint along the line
    joining them, by the first factor of :data:`WORKSPACE_SHRINK` that works;
    a target that needs a joint beyond its limits is moved towards the foot
    below the hip (:data:`LIMIT_SHRINK`). The clamped target is held (zero
    rate and acceleration): the leg goes as far as it can in that direction
    instead of the controller failing.
    """
    try:
        return (*leg_ik_motion(leg, p_BF_B, v_BF_B, a_BF_B, REFERENCE_SINGULARITY_TOLERANCE), False)
    except (UnreachableError, SingularLegError) as e:
        error = e
    # Out of reach: towards the hip_rx joint. Beyond a joint limit (e.g. hip_rx for a
    # foot high and wide): towards the foot under its hip at mid reach, which every leg
    # reaches (tests/model), so the last factor, 0, always works.
    for centre, factors in ((robot.P_B_HIPRX[leg], WORKSPACE_SHRINK), (_SAFE_POINT[leg], LIMIT_SHRINK)):
        d = [float(p_BF_B[i]) - centre[i] for i in range(3)]
        for k in factors:
            try:
                return (*leg_ik_motion(leg, [centre[i] + k * d[i] for i in range(3)], ZERO3, ZERO3,
                                       REFERENCE_SINGULARITY_TOLERANCE), True)
            except (UnreachableError, SingularLegError) as e:
                error = e
    raise error


def leg_ik_motion(leg: int, p_BF_B, v_BF_B, a_BF_B, tolerance: float = SINGULARITY_TOLERANCE
                  ) -> tuple[tuple[float, float, float], ...]:
    """:func:`leg_ik`, :func:`leg_ik_velocity` and :func:`leg_ik_acceleration` in one pass.

    Foot position [m], velocity [m/s] and acceleration [m/s^2] in B (any
    3-sequences) -> ``(q_leg, qd_leg, qdd_leg)`` [rad, rad/s, rad/s^2], float
    triples in API joint order, bit-identical to the three functions; the
    Jacobian is built and inverted once. Raises like them (``tolerance``: of the
    Jacobian's measure, :func:`_inverse`).
    """
    q = _ik(leg, p_BF_B)
    # The leg-plane foot and the roll's cosine and sine once, for J and Jdot qd alike.
    plane = _plane(leg, q[1], q[2])
    c, s = math.cos(q[0]), math.sin(q[0])
    inverse = _inverse(leg, q, _jacobian_at(leg, plane, c, s), tolerance)
    qd = _solve(inverse, *_floats3(v_BF_B))
    jx, jy, jz = _jacobian_dot_qd_at(leg, plane, c, s, *qd)
    ax, ay, az = _floats3(a_BF_B)
    return q, qd, _solve(inverse, ax - jx, ay - jy, az - jz)
