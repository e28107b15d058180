"""Whole-body references of a crawl: trunk, feet and joints at any time (paper IV).

:func:`plan_walk` chains the footholds (:mod:`.gait`), the COG plan
(:mod:`.cog`) and the swing trajectories (:mod:`.swing`) into a
:class:`WalkPlan`; :meth:`WalkPlan.sample` returns a :class:`Reference`. A
daemon makes a new plan at every lift-off from the measured stance, taking
over the reference where the previous plan left it (see "Joining plans").

Trunk from COG
--------------
The planned path is the robot's centre of mass; the trunk carries 66 % of the
mass. Each leg's mass (hip + upper + lower leg) is lumped at the point
``hip + LEG_COM_FRACTION (foot - hip)`` on the line from its hip_rx joint to
its foot, the fraction computed from the link masses and COM offsets of
:mod:`lddaemon.robot` for a straight leg. With the hips symmetric about the
trunk origin this makes the COM linear in the trunk and
foot positions, whatever the trunk's yaw (the hips' offsets rotate with it
and still sum to zero), so the trunk is solved in closed form::

    p_WB_xy = (M c_xy - m_leg k sum_i p_WF_i,xy) / (M - 4 m_leg k),   k = LEG_COM_FRACTION

and its velocity and acceleration follow from the same linear map: the swing
leg pulls the trunk back as it moves forward. The trunk height is the COG
spline's z component (trunk origin height). ``tests/planning`` measures the
remaining error against Pinocchio's COM.

Orientation: the spline's Z-Y-X angles, ``R_WB = Rz(yaw) Ry(pitch) Rx(roll)``
(:mod:`.attitude`: yaw as planned, pitch and roll with the plane of the stance
feet), ``w_WB`` and ``dw_WB`` from the angles' rates
(:func:`~lddaemon.planning.attitude.body_rates_zyx`).

Joint references are exact IK of the planned feet in B
(:mod:`lddaemon.model.leg_ik`), their rates and accelerations from the leg
Jacobians: ``qd = J^-1 v_BF_B``, ``qdd = J^-1 (a_BF_B - Jdot qd)``, with
``r = R^T (p_WF - p_WB)`` and ``w``, ``dw`` in B::

    v_BF_B = R^T (v_WF - v_WB) - w x r
    a_BF_B = R^T (a_WF - a_WB) - 2 w x v_BF_B - w x (w x r) - dw x r

A stance foot has ``v_WF = a_WF = 0``: the joint references move the trunk
and keep the stance feet still.

Load: in four-leg support the foot that landed takes up its share of eq. 7's forces
over the first ``load_transfer_s`` and the foot about to lift off hands its share on
over the last (quintic ramps, :meth:`WalkPlan.load`; inside a pair the two overlap);
the controller blends its solution with the one without that foot
(:class:`~lddaemon.control.whole_body.WholeBodyController`), so that eq. 7's forces
do not jump where the stance changes.

Joining plans
-------------
A daemon replans at every lift-off. The new plan starts from the COG state
(:class:`~lddaemon.planning.cog.CogStart`) and the stance feet of the
reference it replaces, so trunk, feet and joint references are continuous
(C2). A foot lands off its foothold: the daemon moves it, once per stance,
to where it is measured (:meth:`WalkPlan.stand_at`, blended in C2 over
``STAND_BLEND_S``; a new plan takes over a blend in progress,
:meth:`WalkPlan.join`), so that the stance legs hold the trunk relative
to the real feet. The robot still drifts from its reference (feet slip):
:func:`stance_drift` measures that drift from the stance feet, and the daemon
takes it out through what the plan aims at (its targets seen in the
reference's frame) and sees the height map through it, so that the footholds
the planner picks are looked up where the real feet will go
(docs/planning.md, "Replanning").

Cost: a plan of a few pairs (footholds, COG splines, swings) takes a few ms
(``make bench``: ``replan``); each :meth:`WalkPlan.sample` evaluates the
splines and the leg IK on demand (one call per 10 ms tick).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot
from lddaemon.model.leg_ik import leg_ik_motion_clamped
from lddaemon.planning.attitude import body_rates_zyx, rotation_zyx, trunk_attitude
from lddaemon.planning.cog import FOUR_LEG, PITCH, ROLL, YAW, CogPlan, CogStart, plan_cog
from lddaemon.planning.footholds import StepSequence, lift_off_fits, nominal_feet_B
from lddaemon.planning.gait import StepPlan, Target, plan_steps, wrap_angle
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.splines import smoothstep5
from lddaemon.planning.swing import SwingTrajectory, step_swing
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
# Plans made at most per replanning: the first, and again with the lift-off poses of its
# footholds that failed (plan_walk).
LIFT_OFF_TRIES = 2
# A stance foot measured this much [m] below its planned height sank (slid off the edge of
# an unperceived block it touched down early on): its planned height follows it down by
# at most SETTLE_STEP_M per call (a tick), to within SETTLE_MIN_M of the measured height
# and not below the map's ground (WalkPlan.settle).
SETTLE_MIN_M = 0.005
SETTLE_STEP_M = 0.002



def stance_drift(ref_WF: np.ndarray, meas_WF: np.ndarray, use=None) -> tuple[np.ndarray, np.ndarray, float]:
    """The planar rigid motion that best takes the reference feet onto the measured ones.

    ``ref_WF``, ``meas_WF`` (4, 3) [m, W]; ``use`` (4,) bool: the feet to fit
    (default all; at least two). Returns (measured centroid (2,), reference
    centroid (2,), rotation theta [rad]) with ``meas ~ c_m + R(theta) (ref -
    c_r)`` in the least-squares sense (2-D Procrustes). Fitted over feet that
    stood since the previous plan (whose reference was then the measured foot),
    it is their slip: the drift of the robot from its reference, without the
    trunk's sway and wobble and without the landing error of a foot that has
    just touched down (one foot 2 cm off would turn the whole plan by degrees).
    """
    use = np.ones(len(ref_WF), dtype=bool) if use is None else np.asarray(use, dtype=bool)
    r, m = np.asarray(ref_WF)[use, :2], np.asarray(meas_WF)[use, :2]
    c_r, c_m = r.mean(axis=0), m.mean(axis=0)
    H = (r - c_r).T @ (m - c_m)
    theta = math.atan2(H[0, 1] - H[1, 0], H[0, 0] + H[1, 1])
    return c_m, c_r, theta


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
    [rad/s^2], (12,) each. ``load`` (4,): each stance foot's share of its force
    (:meth:`WalkPlan.load`).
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
    load: np.ndarray


class WalkPlan:
    """A planned crawl. ``duration`` [s]; :meth:`sample` for t in [0, duration].

    Attributes for inspection and plotting: ``steps`` (StepSequence), ``cog``
    (CogPlan), :meth:`swing` (the SwingTrajectory of a step), ``swing_phases`` (the
    COG plan's swing phases in order), ``config``, ``step_plan`` (the
    :class:`~lddaemon.planning.gait.StepPlan`: poses, blocked).
    """

    def __init__(self, steps: StepSequence, cog: CogPlan, config: PlannerConfig,
                 heightmap: HeightMap | None = None, step_plan: StepPlan | None = None):
        self.steps, self.cog, self.config = steps, cog, config
        self._swings: dict[int, SwingTrajectory] = {}
        self.heightmap = heightmap
        self.step_plan = step_plan
        self.duration = cog.duration
        self._starts = [float(ph.t0) for ph in cog.phases]  # sorted phase start times [s]
        self.swing_phases = [ph for ph in cog.phases if ph.swing_leg >= 0]
        self._swing_t0 = [float(ph.t0) for ph in self.swing_phases]
        # Stance feet moved to where they were measured, blended in: (leg, t0 [s], T [s],
        # dxy (2,) [m]); the foot stands at its row's xy less dxy (1 - S((t - t0) / T)).
        self._blends: list[tuple[int, float, float, np.ndarray]] = []
        # The loads at this plan's start (WalkPlan.join: where the plan it replaces left them).
        self._load0 = np.ones(robot.NUM_LEGS)

    def swing(self, step: int) -> SwingTrajectory:
        """The swing of ``step``, made when first asked for (a replanned walk uses only its
        first two)."""
        sw = self._swings.get(step)
        if sw is None:
            ph = next(p for p in self.cog.phases if p.step == step and p.swing_leg >= 0)
            sw = step_swing(self.steps, step, ph.t0, ph.t1 - ph.t0, self.config, self.heightmap)
            self._swings[step] = sw
        return sw

    def phase_at(self, t: float):
        k = bisect.bisect_right(self._starts, t) - 1  # as np.searchsorted(side="right"), cheaper
        return self.cog.phases[min(max(k, 0), len(self.cog.phases) - 1)]

    def load(self, t: float) -> np.ndarray:
        """Each foot's share (4,) of its eq. 7 force at ``t`` [s]: 0 in the air and 1 on the
        ground, but in four-leg support (one phase or several) ramped (quintic) from 0 over
        its first ``load_transfer_s`` for the foot that landed at its start and to 0 over its
        last for the foot that lifts off at its end (where the support is shorter, over all
        of it). A plan ramps on from the loads it joined with (:meth:`join`); a lift-off
        right at a touch-down (no four-leg support between: a swing that had to wait for the
        COG used up the time) switches in one tick."""
        t = min(max(float(t), 0.0), self.duration)
        return self._load(t, self.phase_at(t))

    def _load(self, t: float, ph) -> np.ndarray:
        """:meth:`load` at ``t`` [s] (in range) in its phase ``ph``."""
        load = np.ones(robot.NUM_LEGS)
        if ph.swing_leg >= 0:
            load[ph.swing_leg] = 0.0
            return load
        T = self.config.load_transfer_s
        if T <= 0.0:
            return load
        i = bisect.bisect_right(self._swing_t0, t)  # swings before t: [0, i)
        t_start = self.swing_phases[i - 1].t1 if i > 0 else 0.0
        t_end = self.swing_phases[i].t0 if i < len(self.swing_phases) else math.inf
        ramp = max(min(T, t_end - t_start), 1e-9)
        up = smoothstep5((t - t_start) / ramp)[0]
        if i > 0:
            load[self.swing_phases[i - 1].swing_leg] = up
        else:  # what the plan it replaced left ramps on up
            load += (self._load0 - 1.0) * (1.0 - up)
        if i < len(self.swing_phases):  # (one the plan it replaced had unloaded is not loaded again)
            leg = self.swing_phases[i].swing_leg
            held = load[leg] if i > 0 else self._load0[leg]
            load[leg] = min(held, 1.0 - smoothstep5((t - (t_end - ramp)) / ramp)[0])
        return load

    def taking_load(self, t: float) -> np.ndarray:
        """(4,) bool: the foot that landed less than ``load_transfer_s`` before ``t`` [s], still
        taking up its load (:meth:`load`). It has not settled: measured 10 ms after its
        touch-down for the stance to follow (the daemon's replanning), HG-PD's foothold error on
        flat went from 2.8 to 6.2 mm (docs/planning.md, "Load transfer")."""
        t = min(max(float(t), 0.0), self.duration)
        ph = self.phase_at(t)
        landing = np.zeros(robot.NUM_LEGS, dtype=bool)
        i = bisect.bisect_right(self._swing_t0, t)
        if i > 0 and ph.swing_leg < 0:
            leg = self.swing_phases[i - 1].swing_leg
            landing[leg] = bool(self._load(t, ph)[leg] < 1.0)
        return landing

    def cog_state(self, t: float) -> CogStart:
        """The COG spline's state at ``t`` [s]: where a plan replacing this one starts."""
        p, v, a = self.cog.spline(min(max(float(t), 0.0), self.duration))
        return CogStart(p, v, a)

    def sample(self, t: float, swing_map=None) -> Reference:
        """The reference at ``t`` [s] (clamped to [0, duration]), evaluated on demand.

        ``swing_map``: None, or ``(A (2, 2), b (2,))``, the planar rigid map
        ``x -> A x + b`` that takes the trunk as estimated onto the reference's
        (both in the reference's frame). The swing foot's target is moved by it,
        blended in over the first half of the swing (:data:`SWING_MAP_RISE`), so
        that the leg, moved relative to the reference trunk, puts the foot on its
        foothold from the trunk where it really is ("a swing leg goes to the
        planned world foothold"); :meth:`hold_foothold` then keeps the stance there.
        """
        t = min(max(float(t), 0.0), self.duration)
        ph = self.phase_at(t)
        feet, v_f, a_f = self._feet(t, ph, swing_map)
        load = self._load(t, ph)
        stance = np.ones(robot.NUM_LEGS, dtype=bool)
        touchdown = np.full(3, np.nan)
        if ph.swing_leg >= 0:
            stance[ph.swing_leg] = False
            touchdown = self.steps.stances[ph.step + 1][ph.swing_leg].copy()
        # Scalar float math from here on: a dozen 3-vector numpy ops per leg would
        # cost more than the arithmetic (this runs every tick).
        c, cd, cdd = self.cog.spline.values(t)
        feet_l, v_l, a_l = feet.tolist(), v_f.tolist(), a_f.tolist()
        p_B, v_B, a_B = _trunk(c, feet_l), _trunk(cd, v_l), _trunk(cdd, a_l)
        angles = (c[YAW], c[PITCH], c[ROLL])
        R = rotation_zyx(*angles)
        w_B, dw_B = body_rates_zyx(angles, (cd[YAW], cd[PITCH], cd[ROLL]), (cdd[YAW], cdd[PITCH], cdd[ROLL]))
        q, qd, qdd = [], [], []
        for leg in range(robot.NUM_LEGS):
            r, vr, ar = _in_trunk(R, w_B, dw_B, _minus(feet_l[leg], p_B), _minus(v_l[leg], v_B),
                                  _minus(a_l[leg], a_B))
            # A foothold out of reach (terrain lower than planned) stretches the leg
            # towards it instead of failing the tick.
            ql, qdl, qddl, _ = leg_ik_motion_clamped(leg, r, vr, ar)
            q += ql
            qd += qdl
            qdd += qddl
        Rm = np.array(R)
        return Reference(t, np.array(p_B), Rm, np.array(v_B), Rm @ w_B, np.array(a_B),
                         Rm @ dw_B, np.array([c[0], c[1], c[2]]), feet, v_f, a_f, stance,
                         ph.name, ph.swing_leg, touchdown, np.array(q), np.array(qd), np.array(qdd), load)

    def _feet(self, t: float, ph, swing_map=None, blended: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Feet positions, velocities, accelerations (4, 3) each at ``t`` in phase ``ph``;
        ``blended`` False: the stance feet being moved (:meth:`stand_at`) where they go."""
        feet = self.steps.stances[ph.stance_index].copy()
        v_f = np.zeros((robot.NUM_LEGS, 3))
        a_f = np.zeros((robot.NUM_LEGS, 3))
        for leg, t0, T, dxy in self._blends if blended else ():
            if leg != ph.swing_leg and t < t0 + T:
                S, dS, ddS = smoothstep5((t - t0) / T)
                feet[leg, :2] -= (1.0 - S) * dxy
                v_f[leg, :2] = (dS / T) * dxy
                a_f[leg, :2] = (ddS / (T * T)) * dxy
        if ph.swing_leg >= 0:
            leg = ph.swing_leg
            feet[leg], v_f[leg], a_f[leg] = self.swing(ph.step)(t)
            if swing_map is not None:
                _map_swing(swing_map, (t - ph.t0) / (ph.t1 - ph.t0), 1.0 / (ph.t1 - ph.t0),
                           feet[leg], v_f[leg], a_f[leg])
        return feet, v_f, a_f

    def feet_at(self, t: float) -> np.ndarray:
        """The feet (4, 3) [m, W] of :meth:`sample` at ``t`` [s] (no swing map), without the
        trunk and joint references it also solves for, a stance foot being moved
        (:meth:`stand_at`) where it goes: a replanning's stance, the drift's reference."""
        t = min(max(float(t), 0.0), self.duration)
        return self._feet(t, self.phase_at(t), blended=False)[0]

    def trunk_pose(self, t: float) -> tuple[float, float, float]:
        """The reference trunk's planar pose (x, y [m], yaw [rad]) at ``t`` [s], without the
        joint references :meth:`sample` also solves for."""
        x, y, _, yaw, _, _ = self.trunk_pose_zyx(t)
        return x, y, yaw

    def trunk_pose_zyx(self, t: float) -> tuple[float, float, float, float, float, float]:
        """The reference trunk's pose ``(x, y, z, yaw, pitch, roll)`` [m, rad] at ``t`` [s]."""
        t = min(max(float(t), 0.0), self.duration)
        feet, _, _ = self._feet(t, self.phase_at(t))
        c = self.cog.spline.values(t)[0]
        x, y, z = _trunk(c, feet.tolist())
        return x, y, z, c[YAW], c[PITCH], c[ROLL]

    def other_side_yaw(self, step: int, leg: int) -> float | None:
        """Planned yaw [rad] of the pose the other side than ``leg``'s last stepped to before
        ``step`` (None if it did not step in this plan: the start's yaw is used)."""
        legs = self.steps.legs
        for k in range(step - 1, -1, -1):
            if robot.SIDE[legs[k]] != robot.SIDE[leg]:
                return float(self.step_plan.step_poses[k][2])
        return None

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
        sw = self.swing(ph.step)
        z = float(p_WF[leg][2])
        if not sw.lowering(t) or z <= max(sw.z_touch, sw.p1[2] + EARLY_TOUCHDOWN_MIN):
            return False
        sw.touch_down(z)
        self._move_foothold(ph.step, z=z)
        return True

    def settle(self, t: float, contact, p_WF) -> bool:
        """Follow a stance foot down that stands lower than planned (unperceived terrain).

        ``t``, ``contact``, ``p_WF`` as :meth:`touch_down_early`. A stance foot in contact
        more than ``SETTLE_MIN_M`` below its planned height (a foot that touched down early
        on an unperceived block's edge and slid off it) has its height lowered toward the
        measured one by at most ``SETTLE_STEP_M``, not below the height map's ground, until
        its next lift-off: held where the plan thought it was, the leg lifted it off the
        ground it had slid onto and the trunk tipped over that corner (the real-time
        course demo). Only heights change; the COG plan stays. True if the plan changed.
        """
        ph = self.phase_at(t)
        row = self.steps.stances[ph.stance_index]  # a move below changes only its own leg's column
        changed = False
        for leg in range(robot.NUM_LEGS):
            if leg == ph.swing_leg or not contact[leg]:
                continue
            z_plan, z = float(row[leg, 2]), float(p_WF[leg][2])
            if z >= z_plan - SETTLE_MIN_M:
                continue
            if self.heightmap is not None:
                z = max(z, float(self.heightmap.height_at(row[leg, :2])) + robot.FOOT_RADIUS)
            if z < z_plan:
                self._move_stance(leg, ph.stance_index, z=max(z, z_plan - SETTLE_STEP_M))
                changed = True
        return changed

    def join_heights(self, feet: np.ndarray) -> None:
        """Start this plan's stance from the heights of ``feet`` (4, 3) [m], the feet of the
        plan it replaces at the join: that plan moved them while this one was made, up where
        a swing foot touched down early on unperceived ground (:meth:`touch_down_early`),
        down where a stance foot slid off an edge (:meth:`settle`). Dropped, a foot that had
        landed 3.7 cm up on the course's first block was pushed back down toward the floor
        and the trunk tipped over it (lockstep, the real-time replanning lead: docs/planning.md)."""
        for leg in range(robot.NUM_LEGS):
            if feet[leg, 2] != self.steps.stances[0][leg, 2]:
                self._move_stance(leg, 0, z=float(feet[leg, 2]))

    def hold_foothold(self, step: int, xy) -> None:
        """The foot of ``step`` stands at ``xy`` (2,) [m] (where a mapped swing put it) until
        its next lift-off, which then starts from there."""
        self._move_foothold(step, xy=xy)

    def stand_at(self, leg: int, t: float, xy) -> None:
        """``leg``'s foot, in stance at ``t`` [s], stands at ``xy`` (2,) [m] (where it was
        measured) until its next lift-off, which then starts from there; moved there over
        ``STAND_BLEND_S`` (C2: a step in a stance leg's q_d is a step in its PD torque),
        finished before that lift-off. Its height stays (:meth:`touch_down_early` and
        :meth:`settle` own it)."""
        ph = self.phase_at(t)
        dxy = np.asarray(xy, dtype=float) - self.steps.stances[ph.stance_index][leg, :2]
        lift = next((p.t0 for p in self.cog.phases if p.swing_leg == leg and p.t0 > t), self.duration)
        T = min(STAND_BLEND_S, lift - t)
        self._blends = [b for b in self._blends if b[0] != leg and t < b[1] + b[2]]
        if T > 0.0:
            self._blends.append((leg, t, T, dxy))
        self._move_stance(leg, ph.stance_index, xy=xy)

    def join(self, old: WalkPlan, t_join: float) -> None:
        """Take over what the plan ``old`` changed since this one was made from its
        :meth:`feet_at` (``t_join`` [s]: the join, this plan's 0): its heights
        (:meth:`join_heights`) and its feet moved by :meth:`stand_at` still on their way."""
        self.join_heights(old.feet_at(t_join))
        # The loads just before the join (a lift-off: the lifting foot's is 0 there).
        self._load0 = old.load(math.nextafter(t_join, -math.inf))
        self._blends = [(leg, t0 - t_join, T, dxy) for leg, t0, T, dxy in old._blends if t_join < t0 + T]

    def _move_foothold(self, step: int, xy=None, z: float | None = None) -> None:
        self._move_stance(int(self.steps.legs[step]), step + 1, xy, z)

    def _move_stance(self, leg: int, first_row: int, xy=None, z: float | None = None) -> None:
        """Move ``leg``'s foot to ``xy`` and/or height ``z`` in the stance rows from
        ``first_row`` to the one before its next lift-off."""
        legs, stances = self.steps.legs, self.steps.stances.copy()
        later = [k for k in range(first_row, len(legs)) if legs[k] == leg]
        last_row = later[0] if later else len(stances) - 1  # the stance before its next lift-off
        if xy is not None:
            stances[first_row:last_row + 1, leg, :2] = xy
        if z is not None:
            stances[first_row:last_row + 1, leg, 2] = z
        self.steps = StepSequence(legs, stances, self.steps.yaws)
        if later:  # its next swing starts from there (made again when asked for)
            self._swings.pop(later[0], None)


# [s] a stance foot moved to where it was measured (WalkPlan.stand_at) gets there over
# this long (or until its lift-off, if sooner).
STAND_BLEND_S = 0.2

# Fraction of a swing over which a swing map is blended in (smoothstep): in full
# from mid-swing on, while the foot still moves across, well before it comes down.
SWING_MAP_RISE = 0.5


def swing_aim(ref_pose, est_pose, p1: np.ndarray, max_shift_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The swing map ``(A (2, 2), b (2,))`` of :meth:`WalkPlan.sample`: the planar rigid map
    that takes the trunk as estimated, ``est_pose`` (x, y [m], yaw [rad]), onto the
    reference's ``ref_pose`` (both in the reference's frame), scaled down as a whole so that
    it moves the foothold ``p1`` (2,) [m] by at most ``max_shift_m``: a trunk far off its
    reference (a wobble, a stumble) is not chased (15 mm let the low-gain trunk's wobble
    feed into the footholds: a fall in 1 of 4 runs)."""
    ref_xy = np.array([ref_pose[0], ref_pose[1]])
    est_xy = np.asarray(est_pose[:2], dtype=float)
    d = wrap_angle(ref_pose[2] - est_pose[2])  # the estimate wraps at +-pi, the reference does not
    A = np.array([[math.cos(d), -math.sin(d)], [math.sin(d), math.cos(d)]])
    b = ref_xy - A @ est_xy
    n = float(np.hypot(*(A @ p1 + b - p1)))
    if n > max_shift_m:
        k = max_shift_m / n
        d *= k
        A = np.array([[math.cos(d), -math.sin(d)], [math.sin(d), math.cos(d)]])
        b = ref_xy - A @ (ref_xy + k * (est_xy - ref_xy))
    return A, b


def _map_swing(swing_map, s: float, ds: float, p, v, a) -> None:
    """Move a swing foot's xy (``p``, ``v``, ``a`` (3,), changed in place) by the planar
    map ``x -> A x + b`` blended in with ``W = S(s / SWING_MAP_RISE)``, ``s`` the
    swing's progress and ``ds`` its rate [1/s]: ``x + W (A x + b - x)`` and its
    derivatives (the map itself held constant)."""
    A, b = swing_map
    W, dW, ddW = smoothstep5(s / SWING_MAP_RISE)
    k = ds / SWING_MAP_RISE
    dW, ddW = dW * k, ddW * k * k
    M = A - np.eye(2)
    d = M @ p[:2] + b
    dv, da = M @ v[:2], M @ a[:2]
    p[:2] += W * d
    a[:2] += W * da + 2.0 * dW * dv + ddW * d
    v[:2] += W * dv + dW * d


def _in_trunk(R: list, w, dw, x, xd, xdd):
    """``r = R^T x`` and its first two derivatives in B for a trunk ``R`` (rows, nested
    lists) turning at ``w`` [rad/s] with ``dw`` [rad/s^2] (both in B; see the module
    docstring)."""
    rx, ry, rz = _transpose_times3(R, x)
    ux, uy, uz = _transpose_times3(R, xd)
    gx, gy, gz = _transpose_times3(R, xdd)
    wx, wy, wz = w
    # v = R^T xd - w x r
    vx, vy, vz = ux - (wy * rz - wz * ry), uy - (wz * rx - wx * rz), uz - (wx * ry - wy * rx)
    # a = R^T xdd - 2 w x v - w x (w x r) - dw x r
    cx, cy, cz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx  # w x r
    ax = gx - 2.0 * (wy * vz - wz * vy) - (wy * cz - wz * cy) - (dw[1] * rz - dw[2] * ry)
    ay = gy - 2.0 * (wz * vx - wx * vz) - (wz * cx - wx * cz) - (dw[2] * rx - dw[0] * rz)
    az = gz - 2.0 * (wx * vy - wy * vx) - (wx * cy - wy * cx) - (dw[0] * ry - dw[1] * rx)
    return (rx, ry, rz), (vx, vy, vz), (ax, ay, az)


def _transpose_times3(R: list, x) -> tuple[float, float, float]:
    """``R^T x`` for ``R`` as rows (nested lists) and ``x`` three floats."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    x0, x1, x2 = x
    return (r00 * x0 + r10 * x1 + r20 * x2, r01 * x0 + r11 * x1 + r21 * x2,
            r02 * x0 + r12 * x1 + r22 * x2)


def _trunk(c: list, feet: list) -> tuple[float, float, float]:
    """Trunk (3,) from the COG spline value ``c`` (its floats, x y z first) and the feet
    (4 x 3 floats): xy from :func:`trunk_from_com`, z from the spline (positions and their
    derivatives alike)."""
    cx, cy, cz = c[:3]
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
    return _transpose_times3(R, x.tolist())


def _quat_xyzw(R: list) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of ``R`` given as rows (nested lists), w >= 0.

    Shepperd's method: the largest of w, x, y, z is found from the diagonal
    first, so the result is accurate at any angle (a turn through 180 deg too).
    """
    t = R[0][0] + R[1][1] + R[2][2]
    if t > 0.0:
        w = 0.5 * math.sqrt(1.0 + t)
        k = 0.25 / w
        q = ((R[2][1] - R[1][2]) * k, (R[0][2] - R[2][0]) * k, (R[1][0] - R[0][1]) * k, w)
    elif R[0][0] >= R[1][1] and R[0][0] >= R[2][2]:
        x = 0.5 * math.sqrt(max(0.0, 1.0 + R[0][0] - R[1][1] - R[2][2]))
        k = 0.25 / x
        q = (x, (R[0][1] + R[1][0]) * k, (R[0][2] + R[2][0]) * k, (R[2][1] - R[1][2]) * k)
    elif R[1][1] >= R[2][2]:
        y = 0.5 * math.sqrt(max(0.0, 1.0 - R[0][0] + R[1][1] - R[2][2]))
        k = 0.25 / y
        q = ((R[0][1] + R[1][0]) * k, y, (R[1][2] + R[2][1]) * k, (R[0][2] - R[2][0]) * k)
    else:
        z = 0.5 * math.sqrt(max(0.0, 1.0 - R[0][0] - R[1][1] + R[2][2]))
        k = 0.25 / z
        q = ((R[0][2] + R[2][0]) * k, (R[1][2] + R[2][1]) * k, z, (R[1][0] - R[0][1]) * k)
    return q if q[3] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def plan_walk(p_WF: np.ndarray, start: CogStart, next_leg: int, target_of, config: PlannerConfig, v: float,
              heightmap: HeightMap | None = None, max_pairs: int | None = None,
              other_yaw: float | None = None, reached_tol: tuple[float, float] | None = None) -> WalkPlan:
    """Plan the next pairs of a crawl from the stance ``p_WF`` (4, 3) [m, W] (API order).

    ``start``: the COG state the plan begins in (:meth:`CogStart.at_rest` from
    a standing robot, :meth:`WalkPlan.cog_state` of the plan it replaces);
    ``next_leg``: the leg that lifts off first; ``target_of(j)``: the
    :class:`~lddaemon.planning.gait.Target` of pair j; ``v`` [m/s] desired
    speed; ``heightmap`` perceived terrain (None: flat); ``max_pairs`` horizon
    (None: until the target); ``other_yaw`` [rad] planned yaw of the pose the other side stepped to
    (default: the start's trunk yaw); ``reached_tol`` (m, rad): a target this
    close counts as reached (default: to the millimetre).
    A foothold that cannot be found shortens the walk (``step_plan.blocked``).
    """
    p_WF = np.asarray(p_WF, dtype=float).reshape(robot.NUM_LEGS, 3)
    lift_offs: dict[int, tuple] = {}
    for attempt in range(LIFT_OFF_TRIES):
        sp = plan_steps(p_WF, next_leg, target_of, config, heightmap, max_pairs, yaw0=float(start.p[YAW]),
                        other_yaw=other_yaw, lift_off_poses=lift_offs,
                        **({} if reached_tol is None else {"reached_tol": reached_tol}))
        steps = sp.steps
        final = steps.stances[-1]
        cog = plan_cog(steps, start, final[:, :2].mean(axis=0), config, v, heightmap)
        plan = WalkPlan(steps, cog, config, heightmap, sp)
        if heightmap is None or attempt == LIFT_OFF_TRIES - 1:
            break
        # A hind foothold whose knee, at the leg's next lift-off as this plan moves the
        # trunk, would meet the terrain: planned again with that pose checked too.
        conflicts = lift_off_conflicts(plan, heightmap, config)
        new = {k: pose for k, pose in conflicts.items() if k not in lift_offs}
        if not new:
            break
        lift_offs.update({k: (pose,) for k, pose in new.items()})
    return plan


def lift_off_conflicts(plan: WalkPlan, hm: HeightMap, cfg: PlannerConfig) -> dict[int, tuple]:
    """Hind steps of ``plan`` whose foot does not leave the ground again cleanly: step
    index -> the trunk pose ``(x, y, z, yaw, pitch, roll)`` [m, rad] at its leg's next
    lift-off in the plan, where :func:`~lddaemon.planning.footholds.lift_off_fits` fails.
    Hind legs only: their knees point forward and move forward as the foot lifts, into
    what is ahead (a front knee moves back and up, away from it; checking the front legs
    too changed no pass rate on the blocks board: 21 of 40 either way)."""
    swings = plan.swing_phases
    out = {}
    for i, ph in enumerate(swings):
        if robot.IS_FRONT[ph.swing_leg]:
            continue
        nxt = next((q for q in swings[i + 1:] if q.swing_leg == ph.swing_leg), None)
        if nxt is None:
            continue
        pose = plan.trunk_pose_zyx(nxt.t0)
        if not lift_off_fits(ph.swing_leg, plan.steps.stances[ph.step + 1][ph.swing_leg], (pose,), hm, cfg):
            out[ph.step] = pose
    return out


def plan_to_goal(p_WF: np.ndarray, p_WB: np.ndarray, yaw: float, goal, config: PlannerConfig, v: float,
                 heightmap: HeightMap | None = None, max_pairs: int | None = None) -> WalkPlan:
    """A whole walk from rest to ``goal`` (x, y, yaw) [m, rad] in W: a robot standing on
    ``p_WF`` (4, 3) with its trunk at ``p_WB`` (3,), yaw ``yaw`` [rad] (tools, tests)."""
    p_WF = np.asarray(p_WF, dtype=float).reshape(robot.NUM_LEGS, 3)
    c0 = com_from_trunk(np.asarray(p_WB[:2], dtype=float), p_WF[:, :2].sum(axis=0))
    target = Target(tuple(float(g) for g in goal))
    start = CogStart.at_rest(c0, float(p_WB[2]), yaw, *trunk_attitude(p_WF, yaw, config))
    return plan_walk(p_WF, start, robot.CRAWL_SWING_ORDER[0],
                     lambda _j: target, config, v, heightmap, max_pairs)


def standing_stance(config: PlannerConfig, p_WB=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    """Nominal foot centres (4, 3) [m] in W for a trunk at ``p_WB`` with yaw ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(p_WB, dtype=float) + nominal_feet_B(config) @ R.T


__all__ = ["FOUR_LEG", "Reference", "WalkPlan", "generalized_reference", "plan_walk", "plan_to_goal",
           "standing_stance", "trunk_from_com", "com_from_trunk", "CogPlan", "CogStart"]
