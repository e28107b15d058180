"""Whole-body references of a crawl: trunk, feet and joints at any time (paper IV).

:func:`plan_walk` chains the step sequence (:mod:`.footholds`), the COG plan
(:mod:`.cog`) and the swing trajectories (:mod:`.swing`) into a
:class:`WalkPlan`; :meth:`WalkPlan.sample` returns a :class:`Reference`.

Trunk from COG
--------------
The planned path is the robot's centre of mass; the trunk carries 66 % of the
mass. Each leg's mass (hip + upper + lower leg) is lumped at the point
``hip + LEG_COM_FRACTION (foot - hip)`` on the line from its hip_rx joint to
its foot, the fraction computed from the link masses and COM offsets of
:mod:`lddaemon.robot` for a straight leg. With the trunk yaw 0 and the hips
symmetric about the trunk origin this makes the COM linear in the trunk and
foot positions, so the trunk is solved in closed form::

    p_WB_xy = (M c_xy - m_leg k sum_i p_WF_i,xy) / (M - 4 m_leg k),   k = LEG_COM_FRACTION

and its velocity and acceleration follow from the same linear map: the swing
leg pulls the trunk back as it moves forward. The trunk height is the COG
spline's z component (trunk origin height). ``tests/planning`` measures the
remaining error against Pinocchio's COM.

Orientation: the trunk keeps ``R_WB = I`` (flat ground, yaw 0), so
``w_WB = dw_WB = 0`` (stated in W; equal in B).

Joint references are exact IK of the planned feet in B
(:mod:`lddaemon.model.leg_ik`), their rates and accelerations from the leg
Jacobians: ``qd = J^-1 v_BF_B``, ``qdd = J^-1 (a_BF_B - Jdot qd)``. A stance
foot has ``v_WF = a_WF = 0``, so ``v_BF_B = -v_WB``, ``a_BF_B = -a_WB``: the
joint references move the trunk and keep the stance feet still.

Cost: planning (footholds, COG splines, swings) is cheap enough to run at
the start of a walk; each :meth:`WalkPlan.sample` evaluates the splines and
the leg IK on demand (one call per 10 ms tick).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot
from lddaemon.model.leg_ik import leg_ik_motion_clamped
from lddaemon.planning.cog import FOUR_LEG, CogPlan, plan_cog
from lddaemon.planning.footholds import StepSequence, crawl_sequence
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.swing import SwingTrajectory
from lddaemon.planning.terrain import HeightMap


def _leg_com_fraction() -> float:
    """Fraction k of the hip -> foot line at which a straight leg's COM lies."""
    length = robot.UPPER_LEG_LENGTH + robot.FOOT_Z
    upper = 0.0166 / length  # upper leg COM 0.0166 m below hip_ry (littledog.md)
    lower = (robot.UPPER_LEG_LENGTH + 0.0202) / length  # lower leg COM 0.0202 m below the knee
    m = robot.HIP_MASS + robot.UPPER_LEG_MASS + robot.LOWER_LEG_MASS
    return (robot.UPPER_LEG_MASS * upper + robot.LOWER_LEG_MASS * lower) / m  # hip mass at 0


LEG_MASS = robot.HIP_MASS + robot.UPPER_LEG_MASS + robot.LOWER_LEG_MASS
LEG_COM_FRACTION = _leg_com_fraction()
_TRUNK_GAIN = 1.0 / (robot.TOTAL_MASS - robot.NUM_LEGS * LEG_MASS * LEG_COM_FRACTION)

# A swing foot in contact this much [m] above its planned foothold has touched down
# early (WalkPlan.touch_down_early); below it, a contact is the planned touch-down
# within the foot-height estimate's error (a few mm: VICON + kinematics).
EARLY_TOUCHDOWN_MIN = 0.005



def trunk_from_com(c, feet_sum):
    """Trunk xy (2,) from COM xy ``c`` and the sum of the four foot xy (same for derivatives).

    Elementwise: arrays or one coordinate as floats alike.
    """
    return (robot.TOTAL_MASS * c - LEG_MASS * LEG_COM_FRACTION * feet_sum) * _TRUNK_GAIN


def com_from_trunk(p_B, feet_sum):
    """Inverse of :func:`trunk_from_com`."""
    return (p_B / _TRUNK_GAIN + LEG_MASS * LEG_COM_FRACTION * feet_sum) / robot.TOTAL_MASS


@dataclass(frozen=True)
class Reference:
    """Whole-body reference at time ``t`` [s] of a walk. World frame W unless named.

    Trunk: ``p_WB`` (3,) [m], ``R_WB`` (3, 3), ``v_WB_W`` (3,) [m/s],
    ``w_WB_W`` (3,) [rad/s] (in W), ``a_WB_W`` (3,) [m/s^2], ``dw_WB_W`` (3,)
    [rad/s^2]. Planned COM ``p_WCoG`` (3,) (xy planned, z = trunk z).
    Feet (API leg order): ``p_WF``, ``v_WF``, ``a_WF`` (4, 3); ``stance``
    (4,) bool. ``phase``: "four_leg" or "swing_<LEG>"; ``swing_leg`` API index
    or -1; ``p_WF_touchdown`` (3,) planned foothold of the swing leg (NaN if
    none). Joints (API order): ``q_d`` [rad], ``qd_d`` [rad/s], ``qdd_d``
    [rad/s^2], (12,) each.
    """

    t: float
    p_WB: np.ndarray
    R_WB: np.ndarray
    v_WB_W: np.ndarray
    w_WB_W: np.ndarray
    a_WB_W: np.ndarray
    dw_WB_W: np.ndarray
    p_WCoG: np.ndarray
    p_WF: np.ndarray
    v_WF: np.ndarray
    a_WF: np.ndarray
    stance: np.ndarray
    phase: str
    swing_leg: int
    p_WF_touchdown: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    qdd_d: np.ndarray


class WalkPlan:
    """A planned crawl. ``duration`` [s]; :meth:`sample` for t in [0, duration].

    Attributes for inspection and plotting: ``steps`` (StepSequence), ``cog``
    (CogPlan), ``swings`` (one SwingTrajectory per step), ``config``.
    """

    def __init__(self, steps: StepSequence, cog: CogPlan, swings: list[SwingTrajectory],
                 config: PlannerConfig, heightmap: HeightMap | None = None):
        self.steps, self.cog, self.swings, self.config = steps, cog, swings, config
        self.heightmap = heightmap
        self.duration = cog.duration
        self._starts = [float(ph.t0) for ph in cog.phases]  # sorted phase start times [s]

    def phase_at(self, t: float):
        k = bisect.bisect_right(self._starts, t) - 1  # as np.searchsorted(side="right"), cheaper
        return self.cog.phases[min(max(k, 0), len(self.cog.phases) - 1)]

    def sample(self, t: float) -> Reference:
        """The reference at ``t`` [s] (clamped to [0, duration]), evaluated on demand."""
        t = min(max(float(t), 0.0), self.duration)
        ph = self.phase_at(t)
        feet = self.steps.stances[ph.stance_index].copy()
        v_f = np.zeros((robot.NUM_LEGS, 3))
        a_f = np.zeros((robot.NUM_LEGS, 3))
        stance = np.ones(robot.NUM_LEGS, dtype=bool)
        touchdown = np.full(3, np.nan)
        if ph.swing_leg >= 0:
            leg = ph.swing_leg
            feet[leg], v_f[leg], a_f[leg] = self.swings[ph.step](t)
            stance[leg] = False
            touchdown = self.steps.stances[ph.step + 1][leg].copy()
        c, cd, cdd = self.cog.spline(t)
        # Scalar float math from here on: a dozen 3-vector numpy ops per leg would
        # cost more than the arithmetic (this runs every tick).
        feet_l, v_l, a_l = feet.tolist(), v_f.tolist(), a_f.tolist()
        p_B, v_B, a_B = _trunk(c, feet_l), _trunk(cd, v_l), _trunk(cdd, a_l)
        q, qd, qdd = [], [], []
        for leg in range(robot.NUM_LEGS):
            # A foothold out of reach (terrain lower than planned) stretches the leg
            # towards it instead of failing the tick.
            ql, qdl, qddl, _ = leg_ik_motion_clamped(leg, _minus(feet_l[leg], p_B),
                                                     _minus(v_l[leg], v_B), _minus(a_l[leg], a_B))
            q += ql
            qd += qdl
            qdd += qddl
        zero = np.zeros(3)
        return Reference(t, np.array(p_B), np.eye(3), np.array(v_B), zero, np.array(a_B), zero.copy(),
                         np.array([c[0], c[1], c[2]]), feet, v_f, a_f, stance, ph.name, ph.swing_leg,
                         touchdown, np.array(q), np.array(qd), np.array(qdd))

    def touch_down_early(self, t: float, contact, p_WF) -> bool:
        """Adapt the plan to a swing foot that met the ground early (unperceived terrain).

        ``t`` [s] plan time, ``contact`` (4,) bool measured foot contacts,
        ``p_WF`` (4, 3) [m] estimated foot centres in W (API order). If the
        plan's swing foot is lowering, in contact, and more than
        ``EARLY_TOUCHDOWN_MIN`` above its planned foothold, it stops there: the
        swing is floored at that height, and the foot's stance (until its next
        lift-off, which then starts from there) is moved up to it, so that the
        stance leg is not commanded to push the trunk away from the obstacle.
        Only heights change; the COG plan stays. Returns True if the plan changed.
        """
        ph = self.phase_at(t)
        leg = ph.swing_leg
        if leg < 0 or not contact[leg]:
            return False
        sw = self.swings[ph.step]
        z = float(p_WF[leg][2])
        if not sw.lowering(t) or z <= max(sw.z_touch, sw.p1[2] + EARLY_TOUCHDOWN_MIN):
            return False
        sw.touch_down(z)
        legs, stances = self.steps.legs, self.steps.stances.copy()
        later = [k for k in range(ph.step + 1, len(legs)) if legs[k] == leg]
        last_row = later[0] if later else len(stances) - 1  # the stance before its next lift-off
        stances[ph.step + 1:last_row + 1, leg, 2] = z
        self.steps = StepSequence(legs, stances, self.steps.advances)
        if later:
            k, old = later[0], self.swings[later[0]]
            self.swings[k] = SwingTrajectory(stances[k][leg], stances[k + 1][leg], old.t0, old.T,
                                             self.config, self.heightmap)
        return True


def _trunk(c: np.ndarray, feet: list) -> tuple[float, float, float]:
    """Trunk (3,) from the COG spline value ``c`` (3,) and the feet (4 x 3 floats): xy from
    :func:`trunk_from_com`, z from the spline (positions and their derivatives alike)."""
    cx, cy, cz = c.tolist()
    (sx, sy, _), *others = feet
    for fx, fy, _ in others:  # summed in leg order, as numpy's sum over axis 0
        sx += fx
        sy += fy
    return trunk_from_com(cx, sx), trunk_from_com(cy, sy), cz


def _minus(a, b) -> tuple[float, float, float]:
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


def generalized_reference(ref: Reference, ordering: robot.JointOrdering,
                          out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None):
    """Pinocchio ``(q (19,), v (18,), vdot (18,))`` of a reference.

    ``v = [R^T v_WB_W, w_WB_B, qd]`` and ``vdot`` its time derivative:
    ``d/dt (R^T v_WB_W) = R^T a_WB_W - w_WB_B x (R^T v_WB_W)``. Joints in the
    engine order of ``ordering`` (e.g. ``RigidBodyModel().ordering``).
    ``out``: arrays of these shapes to fill (and return) instead of allocating.
    """
    q, v, vdot = out if out is not None else (np.empty(robot.NQ), np.empty(robot.NV),
                                              np.empty(robot.NV))
    R = ref.R_WB.tolist()
    w_B = _transpose_times(R, ref.w_WB_W)
    v_lin = _transpose_times(R, ref.v_WB_W)
    a_lin = _transpose_times(R, ref.a_WB_W)
    (wx, wy, wz), (vx, vy, vz) = w_B, v_lin
    a_lin = (a_lin[0] - (wy * vz - wz * vy), a_lin[1] - (wz * vx - wx * vz),  # - w_B x v_lin
             a_lin[2] - (wx * vy - wy * vx))
    dw_B = _transpose_times(R, ref.dw_WB_W)  # d/dt (R^T w_W) = R^T dw_W - w_B x w_B, and w_B x w_B = 0
    nb, jb = robot.NV_BASE, robot.NQ_BASE
    q[:3] = ref.p_WB
    q[3:jb] = _quat_xyzw(R)
    v[:3], v[3:nb] = v_lin, w_B
    vdot[:3], vdot[3:nb] = a_lin, dw_B
    np.take(ref.q_d, ordering.api_from_engine, out=q[jb:])  # ordering.to_engine without a copy
    np.take(ref.qd_d, ordering.api_from_engine, out=v[nb:])
    np.take(ref.qdd_d, ordering.api_from_engine, out=vdot[nb:])
    return q, v, vdot


def _transpose_times(R: list, x: np.ndarray) -> tuple[float, float, float]:
    """``R^T x`` for ``R`` given as rows (nested lists) and ``x`` (3,), in floats."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    x0, x1, x2 = x.tolist()
    return (r00 * x0 + r10 * x1 + r20 * x2, r01 * x0 + r11 * x1 + r21 * x2,
            r02 * x0 + r12 * x1 + r22 * x2)


def _quat_xyzw(R: list) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of ``R`` given as rows (nested lists)."""
    w = 0.5 * math.sqrt(max(0.0, 1.0 + R[0][0] + R[1][1] + R[2][2]))
    if w < 1e-6:
        raise ValueError("rotation near 180 deg not supported")
    return ((R[2][1] - R[1][2]) / (4 * w), (R[0][2] - R[2][0]) / (4 * w),
            (R[1][0] - R[0][1]) / (4 * w), w)


def plan_walk(p_WF: np.ndarray, p_WB: np.ndarray, distance: float, config: PlannerConfig,
              v_x: float | None = None, heightmap: HeightMap | None = None,
              step_length: float | None = None, perturb_xy: np.ndarray | None = None) -> WalkPlan:
    """Plan a crawl of ``distance`` [m] along +x of W from a four-leg stance at rest.

    ``p_WF`` (4, 3) [m] current foot centres (API order), ``p_WB`` (3,) [m]
    current trunk position (yaw 0 assumed). ``v_x`` [m/s] desired mean speed
    (default ``config.v_x``), ``heightmap`` perceived terrain (None: flat),
    ``step_length`` [m] override, ``perturb_xy`` (N, 2) [m] foothold offsets
    (tests). Raises :class:`~lddaemon.planning.footholds.NoFootholdError` or
    :class:`~lddaemon.model.leg_ik.UnreachableError` when the walk is infeasible.
    """
    p_WF = np.asarray(p_WF, dtype=float).reshape(robot.NUM_LEGS, 3)
    p_WB = np.asarray(p_WB, dtype=float).reshape(3)
    steps = crawl_sequence(p_WF, p_WB, distance, config, heightmap, perturb_xy, step_length)
    c0 = com_from_trunk(p_WB[:2], p_WF[:, :2].sum(axis=0))
    final = steps.stances[-1]
    c_final = final[:, :2].mean(axis=0)
    cog = plan_cog(steps, c0, float(p_WB[2]), c_final, config, v_x)
    swings = []
    for ph in cog.phases:
        if ph.swing_leg >= 0:
            swings.append(SwingTrajectory(steps.stances[ph.step][ph.swing_leg],
                                          steps.stances[ph.step + 1][ph.swing_leg],
                                          ph.t0, ph.t1 - ph.t0, config, heightmap))
    return WalkPlan(steps, cog, swings, config, heightmap)


def standing_stance(config: PlannerConfig, p_WB=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Nominal foot centres (4, 3) [m] in W for a trunk at ``p_WB`` (yaw 0)."""
    from lddaemon.planning.footholds import nominal_feet_B
    return np.asarray(p_WB, dtype=float) + nominal_feet_B(config)


__all__ = ["FOUR_LEG", "Reference", "WalkPlan", "generalized_reference", "plan_walk",
           "standing_stance", "trunk_from_com", "com_from_trunk", "CogPlan"]
