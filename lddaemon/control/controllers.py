"""The twelve controllers of the paper (section V.A) and their mapping onto robot_command_t.

Controllers
-----------
A controller is named ``"<gains>-<law>"``, e.g. ``"LG-F/ID"``:

* gain sets: ``HG`` (high gains, from config), ``MG`` = HG / 2, ``LG`` = HG / 6;
  both ``kp`` and ``kd`` are scaled;
* laws: ``PD`` (joint PD only), ``F`` (PD + force control), ``F/ID`` (PD + force
  control + inverse dynamics feedforward), ``ID`` (PD + inverse dynamics
  feedforward).

Mapping onto what the robot accepts (``lcmtypes/robot_command_t.lcm``)
-------------------------------------------------------------------
The robot's 400 Hz servo computes, per joint and per leg,

    tau = k (q_d - q) + b (qd_d - qd) + ff_d + force_gain[leg] (F_m,L - f_d,L)

with ``F_m,L`` the measured foot force (force of the ground on the foot) in the
sensor frame L (the lower-leg link), i.e. the force error is MEASURED MINUS
DESIRED. The paper's control law is eq. 6 plus eq. 9:

    tau = tau_ID - K_P (q - q_d) - K_D (qd - qd_d) + k_F J_F^T (F_m,W - lambda_W)

where ``tau_ID`` comes from eq. 4, ``lambda_W`` (the predicted ground force on
the foot, W frame) from eq. 7, ``J_F`` (3 x 3) is the block of the foot's
world-aligned Jacobian ``J_WF`` for the leg's own joints (columns
``robot.NV_BASE + robot.leg_slice(leg)``) and ``k_F`` a dimensionless force gain.
Matching term by term:

* ``k = K_P``, ``b = K_D`` (the robot's sign is the same: it servoes towards
  the set point);
* ``ff_d = tau_ID`` for ID and F/ID, else 0;
* force term: with ``F_W = R_WL F_L`` (both measured and desired forces are
  forces of the ground on the foot),
  ``k_F J_F^T (F_m,W - lambda_W) = k_F J_F^T R_WL (F_m,L - R_WL^T lambda_W)``, so
  ``force_gain[leg] = k_F J_F^T R_WL`` [N m/N] and ``f_d[leg] = R_WL^T lambda_W``
  [N] for stance legs under F and F/ID (under F the desired force still comes
  from eq. 7; only the feedforward is left out). Swing legs, PD and ID: zeros
  (no force control).

Sign check: ``J_F^T F`` is the joint torque equivalent to a force ``F`` applied
at the foot. When the ground pushes harder than predicted (``F_m - lambda``
pointing up), the extra torque is that of an additional upward push on the
foot, so the leg yields (the foot is lifted relative to the trunk) instead of
pushing on into unexpected terrain: negative force feedback, as the paper
intends ("counteract the PD controller").

All output arrays are allocated once (:class:`ServoSetpoints`) and overwritten
every tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lddaemon.core import robot

#: Gain sets and their scale relative to HG (paper, section V.A).
GAIN_SCALES = {"HG": 1.0, "MG": 1.0 / 2.0, "LG": 1.0 / 6.0}
#: Control laws (paper, section V.A).
LAWS = ("PD", "F", "F/ID", "ID")
#: All twelve controller names, in the order of the paper's Table I.
CONTROLLER_NAMES = tuple(f"{g}-{law}" for g in GAIN_SCALES for law in LAWS)


@dataclass(frozen=True)
class ControllerSpec:
    """One of the twelve controllers: a gain set and a control law."""

    gain_set: str  # "HG", "MG" or "LG"
    law: str       # "PD", "F", "F/ID" or "ID"

    def __post_init__(self):
        if self.gain_set not in GAIN_SCALES or self.law not in LAWS:
            raise ValueError(f"unknown controller {self.gain_set!r}-{self.law!r}; "
                             f"valid controllers: {', '.join(CONTROLLER_NAMES)}")

    @classmethod
    def parse(cls, name: str) -> ControllerSpec:
        """Parse ``"<HG|MG|LG>-<PD|F|F/ID|ID>"``; ValueError lists the valid names."""
        if not isinstance(name, str) or name not in CONTROLLER_NAMES:
            raise ValueError(f"unknown controller {name!r}; valid controllers: "
                             f"{', '.join(CONTROLLER_NAMES)}")
        gain_set, law = name.split("-", 1)
        return cls(gain_set, law)

    @property
    def name(self) -> str:
        return f"{self.gain_set}-{self.law}"

    @property
    def gain_scale(self) -> float:
        """Scale of kp and kd relative to the HG set."""
        return GAIN_SCALES[self.gain_set]

    @property
    def force_control(self) -> bool:
        """Laws F and F/ID close the foot force loop (eq. 9)."""
        return self.law in ("F", "F/ID")

    @property
    def feedforward(self) -> bool:
        """Laws ID and F/ID add the inverse dynamics torque (eq. 4, 6)."""
        return self.law in ("ID", "F/ID")


def parse_controller(name: str) -> ControllerSpec:
    """Alias of :meth:`ControllerSpec.parse`."""
    return ControllerSpec.parse(name)


@dataclass(frozen=True)
class JointGains:
    """PD gains of one joint type: kp [N m/rad], kd [N m s/rad], both >= 0."""

    kp: float
    kd: float

    def __post_init__(self):
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class HighGains(robot.PerJointType):
    """The HG gain set, per joint type (every leg uses the same gains); ``per_joint("kp")``."""

    hip_rx: JointGains
    hip_ry: JointGains
    knee_ry: JointGains


# ControllerConfig.force_distribution: eq. 7's forces of the least-norm torque (the paper),
# or the internal forces chosen for the least tangential force (force_distribution.py).
FORCE_DISTRIBUTIONS = ("least_norm", "least_tangential")

# Largest k_F accepted, from the file or at run time [dimensionless]. The on-board force
# loop is stable for k_F < 1 (config/controller.yaml); a larger value is allowed for
# experiments, one beyond this is a typo.
K_F_MAX = 5.0


@dataclass(frozen=True)
class ControllerConfig:
    """``config/controller.yaml``: gains and the default controller.

    * ``controller``: default controller name, one of :data:`CONTROLLER_NAMES`.
    * ``high_gains``: HG gains per joint type (MG and LG are derived).
    * ``k_F`` [dimensionless]: the scalar force gain of eq. 9 (scale of ``J^T``), in
      ``[0, K_F_MAX]``; the wire carries the matrices ``force_gain[leg] = k_F J^T R_WL``.
    * ``friction_coefficient`` (> 0): the friction the controller counts on; eq. 7's
      predicted forces needing more at a stance foot raise the FRICTION status flag
      (:mod:`lddaemon.control.friction`).
    * ``force_distribution``: the contact forces of a stance with internal forces, one of
      :data:`FORCE_DISTRIBUTIONS`: ``least_norm`` those of eq. 4's least-norm torque
      (eq. 7, the paper); ``least_tangential`` those with the least tangential force about
      the perceived ground's normals, the torque moved to match
      (:mod:`lddaemon.control.force_distribution`).

    The bound is checked here only; the run-time setter
    (:meth:`~lddaemon.control.whole_body.WholeBodyController.set_k_F`) builds a
    new config, so the same check refuses a bad value there.
    """

    controller: str
    high_gains: HighGains
    k_F: float
    friction_coefficient: float
    force_distribution: str

    def __post_init__(self):
        if self.controller not in CONTROLLER_NAMES:
            raise ValueError(f"controller: unknown controller {self.controller!r}; "
                             f"valid controllers: {', '.join(CONTROLLER_NAMES)}")
        if not 0.0 <= self.k_F <= K_F_MAX:  # False for NaN too
            raise ValueError(f"k_F must be in [0, {K_F_MAX:g}], got {self.k_F}")
        if not self.friction_coefficient > 0.0:
            raise ValueError(f"friction_coefficient must be > 0, got {self.friction_coefficient}")
        if self.force_distribution not in FORCE_DISTRIBUTIONS:
            raise ValueError(f"force_distribution must be one of {', '.join(FORCE_DISTRIBUTIONS)}, "
                             f"got {self.force_distribution!r}")

    @property
    def spec(self) -> ControllerSpec:
        """The default controller."""
        return ControllerSpec.parse(self.controller)


class ServoSetpoints:
    """What the control law sets in ``robot_command_t`` (arrays in API order, overwritten per tick).

    Only the set points and gains of the PD + force servo; the whole command
    (servo types, torque limits, sequence numbers) is the daemon's to fill.


    * ``q_d`` (12,) [rad], ``qd_d`` (12,) [rad/s]: PD set points.
    * ``k`` (12,) [N m/rad], ``b`` (12,) [N m s/rad]: PD gains, >= 0.
    * ``ff_d`` (12,) [N m]: feedforward torque.
    * ``force_gain`` (4, 3, 3) [N m/N]: per leg, rows joints, columns force
      components in the sensor frame L.
    * ``f_d`` (4, 3) [N]: desired foot force, sensor frame L, force of the
      ground on the foot.
    """

    __slots__ = ("q_d", "qd_d", "k", "b", "ff_d", "force_gain", "f_d")

    def __init__(self):
        n, legs = robot.NUM_JOINTS, robot.NUM_LEGS
        self.q_d = np.zeros(n)
        self.qd_d = np.zeros(n)
        self.k = np.zeros(n)
        self.b = np.zeros(n)
        self.ff_d = np.zeros(n)
        self.force_gain = np.zeros((legs, robot.JOINTS_PER_LEG, 3))
        self.f_d = np.zeros((legs, 3))


class ServoMapper:
    """Maps a controller's outputs onto the robot's servo law (see module docstring)."""

    def __init__(self, config: ControllerConfig):
        self.config = config
        kp = config.high_gains.per_joint("kp")
        kd = config.high_gains.per_joint("kd")
        self._kp = {g: s * kp for g, s in GAIN_SCALES.items()}
        self._kd = {g: s * kd for g, s in GAIN_SCALES.items()}
        self._cols = tuple(slice(robot.NV_BASE + robot.leg_slice(leg).start,
                                 robot.NV_BASE + robot.leg_slice(leg).stop)
                           for leg in range(robot.NUM_LEGS))
        self._J_F = np.zeros((robot.NUM_LEGS, 3, robot.JOINTS_PER_LEG))  # J_F of each leg
        self.out = ServoSetpoints()

    def gains(self, spec: ControllerSpec) -> tuple[np.ndarray, np.ndarray]:
        """``(kp, kd)`` (12,) each, API order, for ``spec``'s gain set (read-only use)."""
        return self._kp[spec.gain_set], self._kd[spec.gain_set]

    def map(self, spec: ControllerSpec, q_d: np.ndarray, qd_d: np.ndarray, tau_id: np.ndarray,
            lam_W: np.ndarray, stance: np.ndarray, J_WF: np.ndarray,
            R_WL: np.ndarray) -> ServoSetpoints:
        """Fill and return :attr:`out` for one tick.

        * ``spec``: the controller.
        * ``q_d`` (12,) [rad], ``qd_d`` (12,) [rad/s]: desired joint state, API order.
        * ``tau_id`` (12,) [N m]: inverse dynamics torque (eq. 4), API order.
        * ``lam_W`` (4, 3) [N]: predicted force of the ground on each foot (eq. 7),
          W frame, leg order; rows of swing legs are ignored (see
          :func:`lddaemon.control.inverse_dynamics.scatter_stance_forces`).
        * ``stance`` (4,) bool: stance legs.
        * ``J_WF`` (4, 3, 18): world-aligned foot Jacobians, columns in ``v`` order
          (base first, then joints in API order).
        * ``R_WL`` (4, 3, 3): orientation of each lower-leg link (force sensor frame) in W.
        """
        out = self.out
        out.q_d[:] = q_d
        out.qd_d[:] = qd_d
        out.k[:] = self._kp[spec.gain_set]
        out.b[:] = self._kd[spec.gain_set]
        if spec.feedforward:
            out.ff_d[:] = tau_id
        else:
            out.ff_d.fill(0.0)
        if spec.force_control:
            # All legs in two stacked products (cheaper than 4 x 2 small ones), then
            # the swing legs' rows zeroed.
            J_F = self._J_F
            for leg in range(robot.NUM_LEGS):
                J_F[leg] = J_WF[leg][:, self._cols[leg]]
            np.matmul(J_F.transpose(0, 2, 1), R_WL, out=out.force_gain)
            out.force_gain *= self.config.k_F                                 # k_F J^T R_WL
            np.matmul(R_WL.transpose(0, 2, 1), lam_W[:, :, None], out=out.f_d[:, :, None])  # R_WL^T lambda_W
            for leg in range(robot.NUM_LEGS):
                if not stance[leg]:
                    out.force_gain[leg] = 0.0
                    out.f_d[leg] = 0.0
        else:
            out.force_gain.fill(0.0)
            out.f_d.fill(0.0)
        return out
