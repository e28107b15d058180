"""Line-based COG planner, paper section IV.B, the seven steps.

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
   along x: ``t_s(n) = (SO(n) - SI(n))_x / v_x`` (at least two
   ``swing_min_duration``) and the four-leg time ``(SI(n+1) - SO(n))_x / v_x``,
   so that the time between DCO(n-1) and DCO(n) is their x distance over v_x
   (the paper's step 2 states the distance ||DCO(n), DCO(n+1)||; a time needs
   the speed, and x keeps the x motion uniform).
3. **m = max(0, m_s - g |v_x|)**: ``D(n)`` shifted back by m and forward by m.
4. **|v_y| = max(0, |v_x| (1 - g |v_x| / m_s))**, signed towards the side I of
   pair n (the COG crosses D(n) from the C-side region of pair n to the
   region of pair n + 1 on the other side).
5. **SO(n), SI(n+1)**: the line through DCO(n) along ``(v_x, v_y)`` meets the
   shifted lines. SO(n) = DCO(n) - h u, SI(n+1) = DCO(n) + h u, u the unit
   direction, h = m / (n_hat . u). If that four-leg segment would take less
   than ``four_leg_min_duration``, h is lengthened (more margin, never less).
6. **Quintic splines** SI(n) -> SO(n) (three legs) and SO(n) -> SI(n+1) (four
   legs), velocity ``(v_x, +-v_y)`` and zero acceleration at every knot.
7. **Split at t_s / 2**: hind swing in the first half of SI -> SO, front swing
   in the second half.

Start and stop: the walk starts at rest at the current COG and ends at rest
over the centroid of the final stance. The virtual DCO(-1) (before the first
pair) and DCO(P-1) (after the last) are the projections of these rest points
onto D(-1) and D(P-1); the start and stop segments are four-leg quintics of
duration ``2 dx / v_x`` (mean speed v_x / 2; at least
``start_stop_min_duration``).

The spline is 3-D: ``(x, y)`` of the COG in W and ``z`` the *trunk origin*
height, ``trunk_height`` above the mean foot height of the stance at each knot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot
from lddaemon.planning.footholds import StepSequence, swing_pairs
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.splines import PiecewiseQuintic

# Smallest accepted cos of the angle between the crossing direction and the
# diagonal's normal: below it (path nearly along the line) h = m / cos blows up.
MIN_CROSSING_COS = 0.2

# Intersections of diagonals that are nearer parallel than this |sin| are ignored.
MIN_INTERSECTION_SIN = 1e-3

FOUR_LEG = "four_leg"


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
class CogPlan:
    """Output of :func:`plan_cog`.

    ``spline``: PiecewiseQuintic of ``(x_COG, y_COG, z_trunk)`` [m] in W.
    ``phases``: tuple of :class:`Phase` covering ``[0, duration]``.
    Per pair n (P pairs): ``dco``, ``so`` (P, 2); ``si`` (P, 2) (SI(n) starts
    pair n); ``diagonals`` (P + 1, 2, 2): D(-1) .. D(P-1), endpoints [m];
    ``normals`` (P + 1, 2) unit normals pointing ahead (+x side).
    ``margin`` [m] and ``v_y`` [m/s] in force, ``v_x`` [m/s].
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


def _rest_segment_duration(dx: float, v: float, t_min: float) -> float:
    """Duration [s] of a start/stop segment over ``dx`` [m] between rest and ``v`` [m/s].

    Mean speed v / 2 (``2 dx / v``), lengthened to ``t_min`` only as far as the
    x motion stays monotonic (``dx / (0.4 v)``); at least 1e-3 s.
    """
    t = 2.0 * dx / v
    if t < t_min:
        t = min(t_min, dx / (REST_MONOTONE_FRACTION * v))
    return max(t, 1e-3)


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


def _normal_ahead(a, b) -> np.ndarray:
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    return n if n[0] >= 0.0 else -n


def diagonals(seq: StepSequence) -> np.ndarray:
    """D(-1) .. D(P-1) as endpoint pairs (P + 1, 2, 2) [m] (xy of the two feet)."""
    pairs = swing_pairs()
    P = seq.num_pairs
    out = np.empty((P + 1, 2, 2))
    if seq.num_steps == 0:
        return out[:0]
    ih0 = seq.legs[0]
    k0 = 0 if pairs[0][0] == ih0 else 1
    if_0, ch_0 = pairs[k0][1], pairs[1 - k0][0]
    out[0] = seq.stances[0][[if_0, ch_0], :2]
    for n in range(P):
        ih = int(seq.legs[2 * n])
        k = 0 if pairs[0][0] == ih else 1
        cf = pairs[1 - k][1]
        out[n + 1] = seq.stances[2 * n + 2][[ih, cf], :2]
    return out


def plan_cog(seq: StepSequence, c0_xy: np.ndarray, z0_trunk: float, c_final_xy: np.ndarray,
             cfg: PlannerConfig, v_x: float | None = None) -> CogPlan:
    """Plan the COG path of ``seq`` (the seven steps; see the module docstring).

    ``c0_xy`` (2,) [m] current COG (at rest), ``z0_trunk`` [m] current trunk
    height, ``c_final_xy`` (2,) [m] COG at the end (at rest). ``v_x`` [m/s]
    overrides ``cfg.v_x``.
    """
    v = cfg.v_x if v_x is None else float(v_x)
    if not v > 0.0:
        raise ValueError(f"v_x must be > 0, got {v}")
    m, vy = cfg.margin(v), cfg.sway_speed(v)
    c0 = np.asarray(c0_xy, dtype=float)
    cf_xy = np.asarray(c_final_xy, dtype=float)
    stances = seq.stances
    z_of = [float(np.mean(s[:, 2])) + cfg.trunk_height for s in stances]
    P = seq.num_pairs
    if P == 0:
        T = cfg.start_stop_min_duration
        spline = PiecewiseQuintic([0.0, T], [[*c0, z0_trunk], [*cf_xy, z_of[0]]], np.zeros((2, 3)),
                                  np.zeros((2, 3)))
        empty = np.zeros((0, 2))
        return CogPlan(spline, (Phase(0.0, T, FOUR_LEG, -1, -1, 0),), empty, empty, empty,
                       np.zeros((0, 2, 2)), np.zeros((0, 2)), m, v, vy)

    D = diagonals(seq)
    normals = np.array([_normal_ahead(a, b) for a, b in D])
    # Step 1: DCO(n), n = -1 .. P-1 (index n + 1).
    dco = np.empty((P + 1, 2))
    dco[0] = _project(c0, *D[0])
    dco[P] = _project(cf_xy, *D[P])
    for n in range(P - 1):
        a, b = D[n + 1]
        x_prev = _intersect(a, b, *D[n])
        x_next = _intersect(a, b, *D[n + 2])
        if x_prev is None or x_next is None:
            dco[n + 1] = _project(stances[2 * n + 2][:, :2].mean(axis=0), a, b)
        else:
            dco[n + 1] = 0.5 * (x_prev + x_next)
    # Steps 3-5: crossing directions and SO / SI around each DCO.
    side = [float(robot.SIDE[seq.legs[0]]) * -1.0] + [float(robot.SIDE[seq.legs[2 * n]]) for n in range(P)]
    vel = np.array([[v, s * vy] for s in side])  # boundary velocity at DCO(n), (P + 1, 2)
    unit = vel / np.linalg.norm(vel, axis=1, keepdims=True)
    h = np.empty(P + 1)
    for i in range(P + 1):
        cos = max(float(normals[i] @ unit[i]), MIN_CROSSING_COS)
        h[i] = m / cos
        if 0 < i < P:  # a four-leg segment between two pairs
            h[i] = max(h[i], v * cfg.four_leg_min_duration / (2.0 * unit[i, 0]))
    so_all = dco - h[:, None] * unit   # SO(n) at index n + 1
    si_all = dco + h[:, None] * unit   # SI(n + 1) at index n + 1

    # Step 6: knots. Step 7: split of each three-leg segment at t_s / 2.
    T_, Pk, Vk = [0.0], [[*c0, z0_trunk]], [[0.0, 0.0, 0.0]]
    phases: list[Phase] = []
    t = 0.0

    def knot(dt, xy, vxy, z):
        nonlocal t
        t += dt
        T_.append(t)
        Pk.append([xy[0], xy[1], z])
        Vk.append([vxy[0], vxy[1], 0.0])

    dt = _rest_segment_duration(si_all[0, 0] - c0[0], v, cfg.start_stop_min_duration)
    phases.append(Phase(0.0, dt, FOUR_LEG, -1, -1, 0))
    knot(dt, si_all[0], vel[0], z_of[0])
    pair_segments = []  # (t_SI, t_SO, ih, if) per pair
    for n in range(P):
        si, so = si_all[n], so_all[n + 1]
        ts = max(2.0 * cfg.swing_min_duration, (so[0] - si[0]) / v)
        pair_segments.append((t, t + ts, int(seq.legs[2 * n]), int(seq.legs[2 * n + 1])))
        knot(ts, so, vel[n + 1], z_of[2 * n + 2])
        if n < P - 1:
            knot((si_all[n + 1, 0] - so[0]) / v, si_all[n + 1], vel[n + 1], z_of[2 * n + 2])
    knot(_rest_segment_duration(cf_xy[0] - so_all[P, 0], v, cfg.start_stop_min_duration),
         cf_xy, (0.0, 0.0), z_of[-1])
    spline = PiecewiseQuintic(T_, Pk, Vk, np.zeros((len(T_), 3)))

    # Step 7: split each three-leg segment at t_s / 2, checked against both triangles.
    for n, (ta, tb, ih, if_) in enumerate(pair_segments):
        t_h, t_f = split_times(spline, ta, tb, stances[2 * n], stances[2 * n + 1], ih, if_, m)
        phases.append(Phase(ta, t_h, f"swing_{robot.LEGS[ih]}", ih, 2 * n, 2 * n))
        if t_f > t_h:  # no common point: hind touch-down, four legs, then front lift-off
            phases.append(Phase(t_h, t_f, FOUR_LEG, -1, -1, 2 * n + 1))
        phases.append(Phase(t_f, tb, f"swing_{robot.LEGS[if_]}", if_, 2 * n + 1, 2 * n + 1))
        t_next = pair_segments[n + 1][0] if n < P - 1 else T_[-1]
        phases.append(Phase(tb, t_next, FOUR_LEG, -1, -1, 2 * n + 2))
    return CogPlan(spline, tuple(phases), dco[1:], si_all[:P], so_all[1:], D, normals, m, v, vy)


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
                m: float) -> tuple[float, float]:
    """Hind touch-down ``t_h`` and front lift-off ``t_f`` [s] of the pair on ``[ta, tb]``.

    The paper's step 7 puts both at ``(ta + tb) / 2``. On strongly irregular
    footholds the COG there may lack the margin in one of the two triangles
    (hind swing: ``before`` without IH; front swing: ``mid`` without IF). Then
    the split moves to the nearest time inside both; if there is none, the
    hind leg touches down when the COG leaves its triangle and the front leg
    lifts off when the COG has entered the next one, with four-leg support in
    between (``t_f > t_h``).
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
    if ok_h[: i_mid + 1].all() and ok_f[i_mid:].all():
        return t_mid, t_mid
    # Last time up to which the hind swing is safe, first time from which the front swing is.
    bad_h = np.flatnonzero(~ok_h)
    t_h = ts[bad_h[0] - 1] if len(bad_h) and bad_h[0] > 0 else (ts[-1] if not len(bad_h) else ts[0])
    bad_f = np.flatnonzero(~ok_f)
    t_f = (ts[bad_f[-1] + 1] if len(bad_f) and bad_f[-1] < len(ts) - 1
           else (ts[0] if not len(bad_f) else ts[-1]))
    if t_f <= t_h:
        t = min(max(t_mid, t_f), t_h)
        return t, t
    return t_h, t_f
