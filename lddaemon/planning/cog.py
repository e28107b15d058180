"""Line-based COG planner, paper section IV.B, the seven steps, in the robot's heading frame.

Names (paper, Fig. 2): for a pair of swings on side I (ipsilateral; C the
contralateral side), IH/IF/CH/CF are the hind/front feet of each side. With
the swing order [LH, LF, RH, RF] the pair n swings IH then IF. Its support
triangles are {IF, CF, CH} (hind swing) and {IH', CF, CH} (front swing); their
intersection, the double support triangle, lies between two diagonals:

* ``D(n-1)`` = IF-CH before the pair (the green line: the COG must be ahead),
* ``D(n)``   = IH'-CF after the pair (the red line: the COG must stay behind).

``D(n)`` is crossed in the four-leg support after pair n; it is also the
IF-CH line of pair n + 1. Per pair n the planner computes:

1. **DCO(n)**: the midpoint on ``D(n)`` between its intersections with the
   previous and the next IF-CH lines ``D(n-1)`` and ``D(n+1)`` (the same foot
   pair two steps later) - the point of the largest achievable margin.
2. **t_s**: the time of the three-leg phase (both swings). We use distances
   along the heading ``f`` of the stance: ``t_s(n) = (SO(n) - SI(n)) . f / v_f``
   (at least the time its swings need: each ``swing_min_duration``, or more where it lifts
   high or steps far with ``swing_max_accel`` set; plus ``load_transfer_s`` for a pair of
   two swings, step 7) and likewise for the four-leg segment (at least
   ``four_leg_min_duration``), so that the forward motion is uniform at ``v_f`` (the
   paper's step 2 states the distance ||DCO(n), DCO(n+1)||; a time needs the speed). A
   segment with little forward motion (turning in place, stepping sideways) takes
   ``2 |SO - SI| / v`` instead (mean speed v / 2).
3. **m = max(0, m_s - g |v_f|)**: ``D(n)`` shifted back by m and forward by m.
4. **|v_y| = max(0, |v_f| (1 - g |v_f| / m_s))**, signed towards the side I of
   pair n (the COG crosses D(n) from the C-side region of pair n to the
   region of pair n + 1 on the other side).
5. **SO(n), SI(n+1)**: the line through DCO(n) along ``u``, the direction of
   ``(v_f, v_y)`` in the heading frame, meets the shifted lines. SO(n) =
   DCO(n) - h u, SI(n+1) = DCO(n) + h u, h = m / (n_hat . u). If that four-leg
   segment would take less than ``four_leg_min_duration``, h is lengthened
   (more margin, never less).
6. **Quintic splines** SI(n) -> SO(n) (three legs) and SO(n) -> SI(n+1) (four
   legs), velocity ``v_f f + v_y l`` (``l`` the heading's left) and zero
   acceleration at every knot.
7. **Split at t_s / 2**: hind swing in the first half of SI -> SO, front swing
   in the second half; here with ``load_transfer_s`` of four-leg support about the
   split, over which the load moves from the front foot to the hind one (the paper's
   switch in one instant makes eq. 7's forces jump; docs/planning.md, "Load transfer").

Heading frame and speed: ``f`` is the planned trunk yaw of the stance after
the crossing. The forward speed ``v_f = alpha v`` scales the desired speed
``v`` by the pair's forward advance over a nominal half cycle
(``alpha = clamp(advance / (step_length / 2), 0, 1)``): a turn in place
(alpha = 0) halts the COG at each knot and crosses the diagonals sideways
(``u = +-l``), which is the paper's figure-eight limit of short steps (Fig. 3d).

Start: from rest at the current COG, the virtual DCO(-1) is the projection of
the COG onto D(-1) and a four-leg start segment (duration ``2 d / v``, mean
speed v / 2; at least ``start_stop_min_duration``) leads to SI(0). A plan made
during a walk (a replan at a lift-off) starts instead from the reference
state it takes over, with position, velocity and acceleration continuous:
at a hind lift-off its first segment is pair 0's three-leg segment; at a front
lift-off (the hind leg has stepped) the rest of it, with the front swing only.
Stop: the walk ends at rest over the centroid of the final stance, DCO(P-1)
being the projection of that point onto D(P-1).

The spline is 6-D: ``(x, y)`` of the COG in W, ``z`` the *trunk origin*
height, ``trunk_height`` above the mean foot height of the stance at each
knot, and the trunk's Z-Y-X angles [rad]: yaw, the stance's planned yaw, and
pitch and roll, the plane of the stance's feet
(:func:`~lddaemon.planning.attitude.stance_attitude`: on a slope, a step or a
barrier the trunk tilts with the ground under its support), each at every
knot with a central-difference rate. The support triangles and margins stay
in the xy plane of W: the COM is projected along gravity, on a slope too.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot
from lddaemon.planning.attitude import trunk_attitude
from lddaemon.planning.footholds import StepSequence, side_legs
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.splines import PiecewiseQuintic
from lddaemon.planning.swing import swing_min_durations
from lddaemon.planning.terrain import HeightMap

# Smallest accepted cos of the angle between the crossing direction and the
# diagonal's normal: below it (path nearly along the line) h = m / cos blows up.
MIN_CROSSING_COS = 0.2

# Intersections of diagonals that are nearer parallel than this |sin| are ignored.
MIN_INTERSECTION_SIN = 1e-3

# A start state slower than this [m/s, rad/s] (and accelerating less than
# REST_ACC) is at rest: the plan begins with the start segment.
REST_SPEED = 1e-6
REST_ACC = 1e-6

FOUR_LEG = "four_leg"

# Spline components.
X, Y, Z, YAW, PITCH, ROLL = range(6)
DIM = 6
ANGLES = (YAW, PITCH, ROLL)


@dataclass(frozen=True)
class Phase:
    """One support phase: ``[t0, t1)`` [s], ``name`` ("four_leg" or "swing_<LEG>"),
    ``swing_leg`` (API index or -1), ``step`` (index into the StepSequence or -1),
    ``stance_index`` (row of ``StepSequence.stances`` holding the feet on the ground,
    the swing foot's row being its lift-off position)."""

    t0: float
    t1: float
    name: str
    swing_leg: int
    step: int
    stance_index: int


@dataclass(frozen=True)
class CogStart:
    """State a COG plan starts from: ``p``, ``v``, ``a`` (6,) each of
    (x_COG, y_COG, z_trunk, yaw, pitch, roll) [m, rad] in W and their rates."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray

    @staticmethod
    def at_rest(c_xy, z_trunk: float, yaw: float, pitch: float = 0.0, roll: float = 0.0) -> CogStart:
        return CogStart(np.array([c_xy[0], c_xy[1], z_trunk, yaw, pitch, roll], dtype=float),
                        np.zeros(DIM), np.zeros(DIM))

    @property
    def resting(self) -> bool:
        return bool(np.abs(self.v).max() < REST_SPEED and np.abs(self.a).max() < REST_ACC)


@dataclass(frozen=True)
class CogPlan:
    """Output of :func:`plan_cog`.

    ``spline``: PiecewiseQuintic of ``(x_COG, y_COG, z_trunk, yaw, pitch, roll)`` [m, rad] in W.
    ``phases``: tuple of :class:`Phase` covering ``[0, duration]``.
    Per pair n (P pairs): ``dco``, ``so`` (P, 2); ``si`` (P, 2) (SI(n) starts
    pair n; NaN for a pair the plan starts inside); ``diagonals`` (P + 1, 2, 2):
    D(-1) .. D(P-1), endpoints [m]; ``normals`` (P + 1, 2) unit normals
    pointing the way the COG crosses. ``margin`` [m] and ``v_y`` [m/s] of the
    first crossing, ``v_x`` [m/s] the desired speed.
    """

    spline: PiecewiseQuintic
    phases: tuple[Phase, ...]
    dco: np.ndarray
    si: np.ndarray
    so: np.ndarray
    diagonals: np.ndarray
    normals: np.ndarray
    margin: float
    v_x: float
    v_y: float

    @property
    def duration(self) -> float:
        return self.spline.duration


# A quintic from rest to speed v over dx (zero accelerations) moves monotonically
# iff dx >= REST_MONOTONE_FRACTION * v * T (its velocity near rest is ~ (30 dx/T - 12 v) s^2).
REST_MONOTONE_FRACTION = 0.4


def _rest_segment_duration(d: float, v: float, d_f: float, v_f_end: float, t_min: float) -> float:
    """Duration [s] of a start/stop segment over ``d`` [m] between rest and a knot.

    Mean speed v / 2 (``2 d / v``), lengthened to ``t_min`` only as far as the
    forward motion stays monotonic (``d_f / (0.4 v_f_end)``, ``d_f`` [m] the
    forward distance and ``v_f_end`` [m/s] the forward speed at the moving end);
    at least 1e-3 s.
    """
    t = 2.0 * d / v
    if t < t_min:
        t = t_min if v_f_end <= REST_SPEED else min(t_min, max(d_f, 0.0) / (REST_MONOTONE_FRACTION * v_f_end))
    return max(t, 1e-3)


def _segment_duration(a, b, f, v_f: float, v: float, t_min: float) -> float:
    """Duration [s] from knot ``a`` to ``b`` (xy): forward distance along ``f`` at ``v_f``,
    or ``2 |b - a| / v`` if that is shorter or there is no forward motion; at least ``t_min``."""
    d = b - a
    t = 2.0 * float(np.hypot(*d)) / v
    along = float(d @ f)
    if v_f > REST_SPEED and along > 0.0:
        t = min(t, along / v_f)
    return max(t, t_min)


def _intersect(a1, b1, a2, b2) -> np.ndarray | None:
    d1, d2 = b1 - a1, b2 - a2
    cross = d1[0] * d2[1] - d1[1] * d2[0]
    if abs(cross) < MIN_INTERSECTION_SIN * np.linalg.norm(d1) * np.linalg.norm(d2):
        return None
    w = a2 - a1
    s = (w[0] * d2[1] - w[1] * d2[0]) / cross
    return a1 + s * d1


def _project(p, a, b) -> np.ndarray:
    d = b - a
    return a + np.dot(p - a, d) / np.dot(d, d) * d


def _normal_along(a, b, u, f) -> np.ndarray:
    """Unit normal of the line a-b on the side ``u`` points to (``f`` if u runs along it)."""
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    s = float(n @ u)
    if abs(s) < 1e-12:
        s = float(n @ f)
    return n if s >= 0.0 else -n


def _heading(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward and left unit vectors (2,) of a heading ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c, s]), np.array([-s, c])


def diagonals(seq: StepSequence) -> np.ndarray:
    """D(-1) .. D(P-1) as endpoint pairs (P + 1, 2, 2) [m] (xy of the two feet), P pairs."""
    groups = seq.groups()
    out = np.empty((len(groups) + 1, 2, 2))
    for g, steps in enumerate(groups):
        side = robot.SIDE[seq.legs[steps[0]]]
        ih, if_ = side_legs(side)
        ch, cf = side_legs(-side)
        if g == 0:
            out[0] = seq.stances[steps[0]][[if_, ch], :2]
        out[g + 1] = seq.stances[steps[-1] + 1][[ih, cf], :2]
    return out


def plan_cog(seq: StepSequence, start: CogStart, c_final_xy: np.ndarray, cfg: PlannerConfig,
             v: float, heightmap: HeightMap | None = None) -> CogPlan:
    """Plan the COG path of ``seq`` (the seven steps; see the module docstring).

    ``start``: the state the plan begins in (:meth:`CogStart.at_rest` before a
    walk), ``c_final_xy`` (2,) [m] COG at the end (at rest), ``v`` [m/s] the
    desired speed, ``heightmap`` the ground the trunk's pitch and roll follow (None: the
    stance feet's plane; :func:`~lddaemon.planning.attitude.trunk_attitude`, and the
    swings' shortest times, :func:`~lddaemon.planning.swing.swing_min_durations`).
    """
    v = float(v)
    if not v > 0.0:
        raise ValueError(f"speed must be > 0, got {v}")
    cf_xy = np.asarray(c_final_xy, dtype=float)
    stances = seq.stances
    swing_min = swing_min_durations(seq, cfg, heightmap)  # (steps,) [s]
    # Knot values of z, yaw, pitch, roll of a stance row (the rows knots use, once each).
    @functools.cache
    def zap(row: int) -> tuple[float, float, float, float]:
        s, yaw = stances[row], float(seq.yaws[row])
        return (float(np.mean(s[:, 2])) + cfg.trunk_height, yaw, *trunk_attitude(s, yaw, cfg, heightmap))
    groups = seq.groups()
    P = len(groups)
    c0 = start.p[:2]
    if P == 0:  # no step: come to rest over the final point
        d = float(np.hypot(*(cf_xy - c0)))
        T = max(cfg.start_stop_min_duration, 2.0 * d / v)
        end = [cf_xy[0], cf_xy[1], *zap(0)]
        rest = np.zeros(DIM)
        spline = PiecewiseQuintic([0.0, T], [start.p, end], [start.v, rest], [start.a, rest])
        empty = np.zeros((0, 2))
        return CogPlan(spline, (Phase(0.0, T, FOUR_LEG, -1, -1, 0),), empty, empty, empty,
                       np.zeros((0, 2, 2)), np.zeros((0, 2)), cfg.margin(v), v, cfg.sway_speed(v))

    D = diagonals(seq)
    last = [steps[-1] + 1 for steps in groups]  # stance row after each pair
    # Crossing i = 0 .. P (DCO(i - 1)): heading, forward fraction alpha, side.
    half = 0.5 * cfg.step_length
    alpha = np.empty(P)
    for g, steps in enumerate(groups):
        f, _ = _heading(seq.yaws[last[g]])
        adv = stances[last[g]][:, :2].mean(axis=0) - stances[steps[0]][:, :2].mean(axis=0)
        alpha[g] = min(max(float(adv @ f) * (2.0 if len(steps) == 1 else 1.0) / half, 0.0), 1.0)
    yaw_x = [seq.yaws[0]] + [seq.yaws[r] for r in last]
    alpha_x = np.concatenate([[alpha[0]], alpha])
    side_x = [-robot.SIDE[seq.legs[groups[0][0]]]] + [robot.SIDE[seq.legs[steps[0]]] for steps in groups]
    # Step 1: DCO(n), n = -1 .. P-1 (index n + 1).
    dco = np.empty((P + 1, 2))
    dco[0] = _project(c0, *D[0])
    dco[P] = _project(cf_xy, *D[P])
    for n in range(P - 1):
        a, b = D[n + 1]
        x_prev = _intersect(a, b, *D[n])
        x_next = _intersect(a, b, *D[n + 2])
        if x_prev is None or x_next is None:
            dco[n + 1] = _project(stances[last[n]][:, :2].mean(axis=0), a, b)
        else:
            dco[n + 1] = 0.5 * (x_prev + x_next)
    # Steps 3-5: crossing velocities, directions and SO / SI around each DCO.
    vel = np.empty((P + 1, 2))
    unit = np.empty((P + 1, 2))
    normals = np.empty((P + 1, 2))
    fwd = np.empty((P + 1, 2))
    h = np.empty(P + 1)
    margins = np.empty(P + 1)
    for i in range(P + 1):
        f, left = _heading(yaw_x[i])
        fwd[i] = f
        v_f = alpha_x[i] * v
        r = cfg.sway_speed(v_f) / v_f if v_f > REST_SPEED else 1.0
        s = side_x[i]
        vel[i] = v_f * (f + s * r * left)
        u = alpha_x[i] * f + s * (alpha_x[i] * r + 1.0 - alpha_x[i]) * left
        unit[i] = u / np.linalg.norm(u)
        normals[i] = _normal_along(*D[i], unit[i], f)
        margins[i] = cfg.margin(v_f)
        h[i] = margins[i] / max(float(normals[i] @ unit[i]), MIN_CROSSING_COS)
        along = float(unit[i] @ f)
        if 0 < i < P and v_f > REST_SPEED and along > 0.0:  # a four-leg segment between two pairs
            h[i] = max(h[i], v_f * cfg.four_leg_min_duration / (2.0 * along))
    so_all = dco - h[:, None] * unit   # SO(n) at index n + 1
    si_all = dco + h[:, None] * unit   # SI(n + 1) at index n + 1

    # Step 6: knots. Step 7: split of each three-leg segment at t_s / 2.
    T_, Pk, Vk, Ak = [0.0], [start.p.copy()], [start.v.copy()], [start.a.copy()]
    phases: list[Phase] = []
    t = 0.0

    def knot(dt, xy, vxy, row):
        nonlocal t
        t += dt
        T_.append(t)
        Pk.append(np.array([xy[0], xy[1], *zap(row)]))
        Vk.append(np.array([vxy[0], vxy[1], 0.0, 0.0, 0.0, 0.0]))
        Ak.append(np.zeros(DIM))

    resting = start.resting and len(groups[0]) == 2
    if resting:
        d = float(np.hypot(*(si_all[0] - c0)))
        dt = _rest_segment_duration(d, v, float((si_all[0] - c0) @ fwd[0]), float(vel[0] @ fwd[0]),
                                    cfg.start_stop_min_duration)
        phases.append(Phase(0.0, dt, FOUR_LEG, -1, -1, 0))
        knot(dt, si_all[0], vel[0], 0)
    pair_segments = []  # (t_SI, t_SO, steps) per pair
    for n, steps in enumerate(groups):
        a_xy = Pk[-1][:2]
        so = so_all[n + 1]
        f_mean = fwd[n] + fwd[n + 1]
        f_mean /= np.linalg.norm(f_mean)
        # The swings' time and, between the two of a pair, the load transfer's (added: the
        # swings keep the time they had; shortened by it, LG-F/ID tripped more on blocks).
        t_min = float(sum(swing_min[k] for k in steps))
        transfer = cfg.load_transfer_s * (len(steps) - 1)
        ts = _segment_duration(a_xy, so, f_mean, alpha[n] * v, v, t_min) + transfer
        pair_segments.append((t, t + ts, steps))
        knot(ts, so, vel[n + 1], last[n])
        if n < P - 1:
            t4 = _segment_duration(so, si_all[n + 1], fwd[n + 1], alpha_x[n + 1] * v, v,
                                   cfg.four_leg_min_duration)
            knot(t4, si_all[n + 1], vel[n + 1], last[n])
    d = float(np.hypot(*(cf_xy - so_all[P])))
    knot(_rest_segment_duration(d, v, float((cf_xy - so_all[P]) @ fwd[P]), float(vel[P] @ fwd[P]),
                                cfg.start_stop_min_duration),
         cf_xy, (0.0, 0.0), last[P - 1])
    _angle_rates(T_, Pk, Vk)
    spline = PiecewiseQuintic(T_, Pk, Vk, Ak)

    # Step 7: split each three-leg segment at t_s / 2, checked against both triangles.
    for n, (ta, tb, steps) in enumerate(pair_segments):
        m = margins[n + 1]
        if len(steps) == 2:
            k_h, k_f = steps
            ih, if_ = int(seq.legs[k_h]), int(seq.legs[k_f])
            t_l, t_h, t_f = split_times(spline, ta, tb, stances[k_h], stances[k_f], ih, if_, m,
                                        (swing_min[k_h], swing_min[k_f]), cfg.load_transfer_s)
            if t_l > ta:
                phases.append(Phase(ta, t_l, FOUR_LEG, -1, -1, k_h))
            phases.append(Phase(t_l, t_h, f"swing_{robot.LEGS[ih]}", ih, k_h, k_h))
        else:  # the front leg of a pair whose hind leg has stepped: lifts off once the COG allows
            k_f = steps[0]
            if_ = int(seq.legs[k_f])
            t_h = ta
            t_f = front_lift_off(spline, ta, tb, stances[k_f], if_, m, swing_min[k_f])
        if t_f > t_h:  # no common point: hind touch-down, four legs, then front lift-off
            phases.append(Phase(t_h, t_f, FOUR_LEG, -1, -1, k_f))
        phases.append(Phase(t_f, tb, f"swing_{robot.LEGS[if_]}", if_, k_f, k_f))
        t_next = pair_segments[n + 1][0] if n < P - 1 else T_[-1]
        phases.append(Phase(tb, t_next, FOUR_LEG, -1, -1, k_f + 1))
    si_out = np.vstack([si_all[0][None] if resting else np.full((1, 2), np.nan), si_all[1:P]])
    return CogPlan(spline, tuple(phases), dco[1:], si_out, so_all[1:], D, normals, float(margins[1]), v,
                   cfg.sway_speed(alpha[0] * v))


def _angle_rates(T_, Pk, Vk) -> None:
    """Yaw, pitch and roll rates at the inner knots: the central differences of the knot
    angles (C2 with the knots' zero angular accelerations); the ends keep theirs (start
    state, rest)."""
    for k in range(1, len(T_) - 1):
        for i in ANGLES:
            Vk[k][i] = (Pk[k + 1][i] - Pk[k - 1][i]) / (T_[k + 1] - T_[k - 1])


# Time step [s] of the feasibility scan in :func:`split_times`.
SPLIT_SCAN_DT = 0.001
# Rounding allowance [m]: SI and SO lie exactly on the margin-shifted lines.
SPLIT_MARGIN_TOL = 1e-9


def triangle_margins(cs: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Signed distances (N,) [m] of xy points ``cs`` (N, 2) to the edges of ``tri`` (3, 2); > 0 inside."""
    e = np.roll(tri, -1, axis=0) - tri
    cross = e[:, 0] * (cs[:, 1:2] - tri[:, 1]) - e[:, 1] * (cs[:, 0:1] - tri[:, 0])
    area2 = e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0]
    return np.min(np.sign(area2) * cross / np.linalg.norm(e, axis=1), axis=1)


def split_times(spline, ta: float, tb: float, before: np.ndarray, mid: np.ndarray, ih: int, if_: int,
                m: float, swing_min: tuple[float, float],
                transfer: float = 0.0) -> tuple[float, float, float]:
    """Hind lift-off ``t_l``, touch-down ``t_h`` and front lift-off ``t_f`` [s] of the pair on ``[ta, tb]``.

    The paper's step 7 puts ``t_h = t_f = (ta + tb) / 2`` and ``t_l = ta``. On
    strongly irregular footholds the COG there may lack the margin in one of
    the two triangles (hind swing: ``before`` without IH; front swing: ``mid``
    without IF). Then the split moves to the nearest time inside both; if there
    is none, the hind leg touches down when the COG leaves its triangle and the
    front leg lifts off when the COG has entered the next one, with four-leg
    support in between (``t_f > t_h``). A plan made from measured feet may
    start with the COG short of the hind triangle's margin: the hind leg then
    lifts off when the COG has entered it (``t_l > ta``). Each swing keeps at
    least its ``swing_min`` [s] (hind, front) (less margin rather than a swing too
    fast to track).
    ``transfer`` [s]: the split point becomes four-leg support this long about it
    (``t_f - t_h``, shortened where a swing would get less than ``swing_min``), over
    which the load moves from the front foot to the hind one (``load_transfer_s``);
    the COG is in both triangles there, so each swing's checks still hold.
    """
    keep = np.ones(len(before), dtype=bool)
    keep[ih] = False
    tri_h = before[keep, :2]
    keep[:] = True
    keep[if_] = False
    tri_f = mid[keep, :2]
    ts = np.linspace(ta, tb, max(3, int(np.ceil((tb - ta) / SPLIT_SCAN_DT)) + 1))
    cs = spline.positions(ts)[:, :2]
    ok_h = triangle_margins(cs, tri_h) >= m - SPLIT_MARGIN_TOL
    ok_f = triangle_margins(cs, tri_f) >= m - SPLIT_MARGIN_TOL
    t_mid = 0.5 * (ta + tb)
    i_mid = int(np.argmin(np.abs(ts - t_mid)))
    good = np.flatnonzero(ok_h[: i_mid + 1])
    min_h, min_f = swing_min
    i_l = min(int(good[0]) if len(good) else 0, int(np.searchsorted(ts, max(ta, tb - (min_h + min_f)))))
    t_l = float(ts[i_l])
    # A late hind lift-off moves the split so that both swings keep their time.
    t_mid = min(max(t_mid, t_l + min_h), max(t_l, tb - min_f))
    i_mid = int(np.argmin(np.abs(ts - t_mid)))
    if ok_h[i_l: i_mid + 1].all() and ok_f[i_mid:].all():
        return t_l, *_transfer_window(t_mid, t_l, tb, swing_min, transfer)
    # Last time up to which the hind swing is safe, first time from which the front swing is.
    bad_h = np.flatnonzero(~ok_h[i_l:]) + i_l
    t_h = ts[bad_h[0] - 1] if len(bad_h) and bad_h[0] > i_l else (ts[-1] if not len(bad_h) else ts[i_l])
    t_h = float(max(t_h, min(t_l + min_h, tb - min_f)))
    bad_f = np.flatnonzero(~ok_f)
    t_f = (ts[bad_f[-1] + 1] if len(bad_f) and bad_f[-1] < len(ts) - 1
           else (ts[0] if not len(bad_f) else ts[-1]))
    t_f = float(min(t_f, max(t_h, tb - min_f)))
    if t_f <= t_h:
        return t_l, *_transfer_window(min(max(t_mid, t_f), t_h), t_l, tb, swing_min, transfer)
    return t_l, t_h, t_f


def _transfer_window(t: float, t_l: float, tb: float, swing_min: tuple[float, float],
                     transfer: float) -> tuple[float, float]:
    """Hind touch-down and front lift-off [s] ``transfer`` [s] apart about the split ``t``
    (inside the window where the COG is in both triangles), the hind swing (from ``t_l``) and
    the front one (to ``tb``) keeping their ``swing_min`` [s] (hind, front) where they had it."""
    half = 0.5 * transfer
    return min(t, max(t - half, t_l + swing_min[0])), max(t, min(t + half, tb - swing_min[1]))


def front_lift_off(spline, ta: float, tb: float, stance: np.ndarray, if_: int, m: float,
                   swing_min: float) -> float:
    """Lift-off time [s] of a front leg swinging on ``[ta, tb]`` alone (its hind leg has stepped).

    The earliest time from which the COG keeps the margin ``m`` in the triangle
    of ``stance`` without ``if_`` until ``tb``; at the latest ``tb - swing_min``
    (the swing needs its time: a COG plan made from irregular measured feet may
    enter the triangle late, and then the margin is what is left).
    """
    keep = np.ones(len(stance), dtype=bool)
    keep[if_] = False
    ts = np.linspace(ta, tb, max(3, int(np.ceil((tb - ta) / SPLIT_SCAN_DT)) + 1))
    ok = triangle_margins(spline.positions(ts)[:, :2], stance[keep, :2]) >= m - SPLIT_MARGIN_TOL
    bad = np.flatnonzero(~ok)
    t_f = ta if not len(bad) else (ts[bad[-1] + 1] if bad[-1] < len(ts) - 1 else tb)
    return float(min(t_f, max(ta, tb - swing_min)))
