"""Fall detection from what the real robot reports (pure numpy).

LittleDog has no knee or trunk contact sensors: only foot force sensors, an
IMU, joint encoders and VICON. A fall is inferred from them by four criteria
(thresholds in config/daemon.yaml ``fall``, with their reasons):

* ``tilt``: |roll| or |pitch| of the trunk beyond ``tilt_deg``, relative to the
  trunk orientation the plan asks for when there is one (the trunk tilts with
  the terrain, up to planner.yaml max_trunk_tilt_deg); immediate, and armed in
  every mode (a robot on its side or back).
* ``trunk_low``: the trunk origin less than ``trunk_min_height_m`` above the
  ground under it, for ``contact_debounce_s``.
* ``body_contact``: the lowest point of the trunk box (its four bottom corners)
  or of a knee (the knee joint less the shank radius), from the VICON pose and
  the forward kinematics of the measured joints, less than
  ``body_clearance_m`` above the ground under it, for ``contact_debounce_s``: the
  trunk or a knee on the terrain, as the sensors show it.
* ``weight_off_feet``: the part of the robot's weight not carried by its feet,
  ``(m f_z - sum of the feet's vertical forces) / (m g)`` with ``f_z`` the
  vertical IMU specific force in W, above ``unsupported_fraction`` for
  ``unsupported_debounce_s``: something other than the feet (a knee, the belly,
  an obstacle the robot is high-centred on, perceived or not) carries the
  robot. Using ``m f_z`` rather than ``m g`` as what the feet should carry
  makes free fall (stepping down: feet and IMU both near zero) no fall.

The last three are armed only while the robot should be standing
(BALANCING, WALKING, STOPPING): standing up starts sitting or lying.

"The ground under a point" is the lower of the perceived height map there and
the plane of the feet in contact (their centres less the foot radius; a
least-squares plane through three or four, the mean height of one or two).
The lower of the two: the map is blind to unperceived obstacles and blurs
edges over its cells, the feet plane does not follow steps under the trunk;
taking the lower one errs towards "not fallen" on terrain and loses nothing
on the ground the robot lies on, where both agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core.robot import FOOT_RADIUS, GRAVITY, NUM_LEGS, SHANK_RADIUS, TRUNK_HALF_SIZE

CRITERIA = ("tilt", "trunk_low", "body_contact", "weight_off_feet")
_DEBOUNCED = CRITERIA[1:]


@dataclass(frozen=True)
class FallConfig:
    """Fall criteria (config/daemon.yaml ``fall``): see the module docstring.

    tilt_deg [deg]; trunk_min_height_m [m]; body_clearance_m [m];
    contact_debounce_s [s] (trunk_low, body_contact); unsupported_fraction [1]
    of m g; unsupported_debounce_s [s].
    """

    tilt_deg: float
    trunk_min_height_m: float
    body_clearance_m: float
    contact_debounce_s: float
    unsupported_fraction: float
    unsupported_debounce_s: float

    def __post_init__(self):
        if not 0.0 < self.tilt_deg < 90.0:
            raise ValueError(f"tilt_deg must be in (0, 90), got {self.tilt_deg}")
        if not self.trunk_min_height_m > 0.0:
            raise ValueError(f"trunk_min_height_m must be > 0, got {self.trunk_min_height_m}")
        if not self.body_clearance_m >= 0.0:
            raise ValueError(f"body_clearance_m must be >= 0, got {self.body_clearance_m}")
        if not 0.0 < self.unsupported_fraction <= 1.0:
            raise ValueError(f"unsupported_fraction must be in (0, 1], got {self.unsupported_fraction}")
        for name in ("contact_debounce_s", "unsupported_debounce_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class FallVerdict:
    """The criterion that fired, its measured value and its limit (units of the criterion:
    deg for tilt, m for trunk_low and body_contact, fraction of m g for weight_off_feet)."""

    criterion: str
    value: float
    limit: float
    where: str = ""  # body_contact: which point ("trunk", "knee FL", ...)

    def describe(self) -> str:
        if self.criterion == "tilt":
            return f"tilt: trunk tilted {self.value:.1f} deg (limit {self.limit:.1f} deg)"
        if self.criterion == "trunk_low":
            return f"trunk_low: trunk {self.value:.3f} m above the ground (limit {self.limit:.3f} m)"
        if self.criterion == "body_contact":
            return (f"body_contact: {self.where} {self.value:.3f} m above the ground "
                    f"(limit {self.limit:.3f} m)")
        return (f"weight_off_feet: {100 * self.value:.0f}% of the weight not on the feet "
                f"(limit {100 * self.limit:.0f}%)")


@dataclass
class FallSignals:
    """What the detector measured at its last update (nan where it could not be measured).

    tilt_deg [deg]; trunk_height [m] of the trunk origin above the ground;
    clearance [m] of the lowest trunk corner or knee (``clearance_where``);
    unsupported [1]: fraction of m g not carried by the feet.
    """

    tilt_deg: float = math.nan
    trunk_height: float = math.nan
    clearance: float = math.nan
    clearance_where: str = ""
    unsupported: float = math.nan


# Bottom corners of the trunk box in B (4, 3) [m].
_HX, _HY, _HZ = TRUNK_HALF_SIZE
TRUNK_CORNERS_B = np.array([[sx * _HX, sy * _HY, -_HZ] for sx in (1, -1) for sy in (1, -1)])
_POINT_NAMES = ("trunk",) * 4 + tuple(f"knee {leg}" for leg in ("FL", "FR", "HL", "HR"))


def tilt_deg(R_WB: np.ndarray) -> float:
    """max(|roll|, |pitch|) [deg] of ``R_WB`` (3, 3) (ZYX Euler angles)."""
    r20, r21, r22 = float(R_WB[2, 0]), float(R_WB[2, 1]), float(R_WB[2, 2])
    roll, pitch = math.atan2(r21, r22), -math.asin(min(1.0, max(-1.0, r20)))
    return math.degrees(max(abs(roll), abs(pitch)))


def feet_ground(p_WF: np.ndarray, contact: np.ndarray):
    """The ground of the feet in contact as a function xy (N, 2) -> z (N,), or None.

    ``p_WF`` (4, 3) foot centres [m, W]; ``contact`` (4,) bool. Three or four
    feet: the least-squares plane z = a + b x + c y through their lowest points
    (centre less FOOT_RADIUS); one or two, or feet in a line: their mean height;
    none: None.
    """
    feet = [p for p, c in zip(np.asarray(p_WF).tolist(), np.asarray(contact).tolist(), strict=True) if c]
    if not feet:
        return None
    k = len(feet)
    x, y, z = [p[0] for p in feet], [p[1] for p in feet], [p[2] - FOOT_RADIUS for p in feet]
    if k < 3:
        zm = sum(z) / k  # as np.mean: summed in order (fewer than 8 values)
        return lambda xy: np.full(len(xy), zm)
    # The plane through the centroid from the 2x2 normal equations of the centred
    # points, in scalar floats: np.linalg.lstsq costs ~70 us here, every tick.
    mx, my, mz = sum(x) / k, sum(y) / k, sum(z) / k
    dx, dy, dz = [v - mx for v in x], [v - my for v in y], [v - mz for v in z]
    sxx, syy = sum(a * a for a in dx), sum(b * b for b in dy)
    sxy = sum(a * b for a, b in zip(dx, dy, strict=True))
    sxz = sum(a * c for a, c in zip(dx, dz, strict=True))
    syz = sum(b * c for b, c in zip(dy, dz, strict=True))
    det = sxx * syy - sxy * sxy
    if det <= 1e-12 * max(sxx * syy, 1e-30):  # feet in a line: their mean height
        return lambda xy: np.full(len(xy), mz)
    b, c = (syy * sxz - sxy * syz) / det, (sxx * syz - sxy * sxz) / det
    return lambda xy: mz + (xy[:, 0] - mx) * b + (xy[:, 1] - my) * c


class FallDetector:
    """The four fall criteria over time (module docstring), one :meth:`update` per tick.

    ``mass`` [kg]: the robot's total mass (the weight the feet must carry).
    ``signals``: what was measured at the last update; ``extremes``: the
    least trunk height and clearance and the largest unsupported fraction and
    tilt seen while armed since the last :meth:`reset` (margins, for reports).
    """

    def __init__(self, config: FallConfig, mass: float):
        self.config = config
        self.mass = mass
        # In B, then W: the trunk origin, the trunk box's bottom corners, the knees, the
        # feet (13, 3) [m]; one transform for all of them.
        self._points_B = np.zeros((13, 3))
        self._points_B[1:5] = TRUNK_CORNERS_B
        self._points_W = np.zeros((13, 3))
        self._radius = np.array([0.0] * 4 + [SHANK_RADIUS] * NUM_LEGS)
        self.signals = FallSignals()
        self.reset()

    def reset(self) -> None:
        """Forget the debounce timers and extremes."""
        self._since: dict[str, float | None] = dict.fromkeys(_DEBOUNCED)
        self.extremes = {"trunk_height": math.inf, "clearance": math.inf, "unsupported": -math.inf,
                         "tilt_deg": 0.0}

    def update(self, t: float, armed: bool, p_WB: np.ndarray, R_WB: np.ndarray, p_BK: np.ndarray,
               p_BF: np.ndarray, contact: np.ndarray, foot_force_W: np.ndarray, acc_B: np.ndarray,
               heightmap=None, R_ref: np.ndarray | None = None) -> FallVerdict | None:
        """Evaluate the criteria at time ``t`` [s]; the first that fires, else None.

        ``armed``: the robot should be standing (else only tilt is checked and
        the debounce timers restart). ``p_WB`` (3,) [m] and ``R_WB`` (3, 3):
        trunk pose in W; ``p_BK`` (4, 3) knee joints and ``p_BF`` (4, 3) foot
        centres [m] in B (forward kinematics of the measured joints);
        ``contact`` (4,) bool; ``foot_force_W`` (4, 3) [N] ground force on
        each foot in W; ``acc_B`` (3,) [m/s^2] IMU specific force in B (about
        (0, 0, g) at rest); ``heightmap``: anything with ``height_at(xy (N, 2))
        -> (N,)`` in W (the perceived terrain), or None. ``R_ref`` (3, 3): the planned
        trunk orientation, against which the tilt is measured (None: against level).
        """
        cfg, sig = self.config, self.signals
        sig.tilt_deg = tilt_deg(R_WB if R_ref is None else R_ref.T @ R_WB)
        if sig.tilt_deg > cfg.tilt_deg:
            return FallVerdict("tilt", sig.tilt_deg, cfg.tilt_deg)
        if not armed:
            self._since = dict.fromkeys(_DEBOUNCED)
            sig.trunk_height = sig.clearance = sig.unsupported = math.nan
            sig.clearance_where = ""
            return None
        pts_B, pts = self._points_B, self._points_W
        pts_B[5:9] = p_BK
        pts_B[9:] = p_BF
        np.matmul(pts_B, R_WB.T, out=pts)
        pts += p_WB  # row 0: p_WB itself (the origin of B)
        ground = self._ground(pts[:9, :2], pts[9:], contact, heightmap)
        if ground is None:
            sig.trunk_height = sig.clearance = math.nan
            sig.clearance_where = ""
        else:
            sig.trunk_height = float(p_WB[2] - ground[0])
            clear = pts[1:9, 2] - self._radius - ground[1:]
            i = int(np.argmin(clear))
            sig.clearance, sig.clearance_where = float(clear[i]), _POINT_NAMES[i]
        f_z = float(R_WB[2] @ acc_B)  # vertical specific force in W [m/s^2]
        sig.unsupported = (self.mass * f_z - sum(foot_force_W[:, 2].tolist())) / (self.mass * GRAVITY)
        ex = self.extremes
        ex["tilt_deg"] = max(ex["tilt_deg"], sig.tilt_deg)
        ex["unsupported"] = max(ex["unsupported"], sig.unsupported)
        if ground is not None:
            ex["trunk_height"] = min(ex["trunk_height"], sig.trunk_height)
            ex["clearance"] = min(ex["clearance"], sig.clearance)
        checks = (("trunk_low", sig.trunk_height < cfg.trunk_min_height_m, sig.trunk_height,
                   cfg.trunk_min_height_m, cfg.contact_debounce_s, ""),
                  ("body_contact", sig.clearance < cfg.body_clearance_m, sig.clearance,
                   cfg.body_clearance_m, cfg.contact_debounce_s, sig.clearance_where),
                  ("weight_off_feet", sig.unsupported > cfg.unsupported_fraction, sig.unsupported,
                   cfg.unsupported_fraction, cfg.unsupported_debounce_s, ""))
        verdict = None
        for name, holds, value, limit, debounce, where in checks:  # nan < x is False: not holding
            if not holds:
                self._since[name] = None
                continue
            since = self._since[name]
            if since is None:
                self._since[name] = since = t
            if verdict is None and t - since >= debounce - 1e-9:
                verdict = FallVerdict(name, value, limit, where)
        return verdict

    @staticmethod
    def _ground(xy: np.ndarray, p_WF: np.ndarray, contact: np.ndarray, heightmap) -> np.ndarray | None:
        """Ground height (N,) [m] under ``xy`` (N, 2): the lower of map and feet plane."""
        feet = feet_ground(p_WF, contact)
        mapped = None if heightmap is None else np.asarray(heightmap.height_at(xy), dtype=float)
        if feet is None:
            return mapped
        under = feet(xy)
        return under if mapped is None else np.minimum(under, mapped)
