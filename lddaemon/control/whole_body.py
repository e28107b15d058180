"""One control tick of the paper's controller, from a reference to the robot's servo inputs.

Given the model evaluated at the *measured* state (``RigidBodyModel.update``)
and a whole-body reference (desired joint angles/rates, the desired
generalized acceleration ``qdd_d`` and the stance set):

1. inverse dynamics torque ``tau_ID`` (eq. 4) and predicted contact forces
   ``lambda`` (eq. 7) for the stance feet; with ``force_distribution:
   least_tangential`` (config/controller.yaml), where those forces need more friction
   than ``friction_coefficient``, the internal forces of three or four stance feet are
   moved toward the least tangential force about the ground's normals, as far as
   needed, ``tau_ID`` with them (:mod:`lddaemon.control.force_distribution`); and a
   stance foot the plan is loading or unloading (``load`` below 1: just landed, about to
   lift off) hands its force on to the others, the solution blended with the one
   without that foot (``WholeBodyController._transfer_load``);
2. the control law of eq. 6 and the force term of eq. 9 mapped onto what the
   robot executes at 400 Hz (:class:`~lddaemon.control.controllers.ServoMapper`);
3. limits: ``q_d`` inside the joint range, ``ff_d`` inside the motor torque
   limit, and the user torque limits of the command set to the motor limit so
   the robot's servo clips the PD + force terms there too.

Pure numpy, no I/O; buffers allocated once.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lddaemon.control.controllers import ControllerConfig, ControllerSpec, ServoMapper, ServoSetpoints
from lddaemon.control.force_distribution import least_tangential
from lddaemon.control.friction import FLAT_NORMALS
from lddaemon.control.inverse_dynamics import (
    FloatingBaseInverseDynamics,
    InverseDynamicsResult,
    scatter_stance_forces,
)
from lddaemon.core import robot
from lddaemon.core.robot import RobotConfig
from lddaemon.model.rigid_body import RigidBodyModel


@dataclass
class WholeBodyReference:
    """Desired motion for one tick.

    ``q_d`` (12,) [rad], ``qd_d`` (12,) [rad/s]: joint set points, API order;
    ``vdot_d`` (18,): desired generalized acceleration in Pinocchio's
    convention (base linear/angular in B, then joints) [m/s^2, rad/s^2];
    ``stance`` (4,) bool: feet assumed fixed on the ground (constraints of eq. 2);
    ``load`` (4,): the share of its eq. 7 force each stance foot is to carry (1: all of it;
    the plan ramps it at touch-downs and lift-offs, docs/planning.md "Load transfer").
    """

    q_d: np.ndarray
    qd_d: np.ndarray
    vdot_d: np.ndarray
    stance: np.ndarray
    load: np.ndarray

    @classmethod
    def zeros(cls) -> WholeBodyReference:
        return cls(np.zeros(robot.NUM_JOINTS), np.zeros(robot.NUM_JOINTS), np.zeros(robot.NV),
                   np.ones(robot.NUM_LEGS, dtype=bool), np.ones(robot.NUM_LEGS))

    def on_four_feet(self) -> None:
        """All four feet in stance, each carrying its full share."""
        self.stance[:] = True
        self.load[:] = 1.0

    def joint_accelerations(self) -> np.ndarray:
        """View of the joint part of ``vdot_d`` (12,)."""
        return self.vdot_d[robot.NV_BASE:]


FRICTION_SMOOTHING_RAD_S = 0.05  # [rad/s] joint rate over which the friction term turns on


class WholeBodyController:
    """Eqs. 4, 6, 7 and 9 for one tick; see the module docstring."""

    def __init__(self, model: RigidBodyModel, robot_config: RobotConfig, config: ControllerConfig):
        self.model = model
        self.fbid = FloatingBaseInverseDynamics()
        self.set_config(config)
        self.tau_limit = robot_config.per_joint("torque_limit")
        # The drive's own losses (config/robot.yaml estimates, the same numbers the
        # simulator uses): part of the inverse dynamics model, compensated in tau_ID.
        self.joint_damping = robot_config.per_joint("damping")
        self.joint_friction = robot_config.per_joint("friction")
        self._drive = np.zeros(robot.NUM_JOINTS)
        self._friction = np.zeros(robot.NUM_JOINTS)
        self._tau_lo = -self.tau_limit
        # stance_jacobian's (J_c, Jdot_v_c) for k = 0..4 stance legs, allocated once.
        self._stance_buffers = tuple((np.zeros((3 * k, robot.NV)), np.zeros(3 * k))
                                     for k in range(robot.NUM_LEGS + 1))
        self.lam_W = np.zeros((robot.NUM_LEGS, 3))
        self._lam_sub = np.zeros((robot.NUM_LEGS, 3))
        self.result: InverseDynamicsResult | None = None
        # Joint range kept slightly inside the hard limits so the servo never
        # drives a joint into its end stop.
        margin = 0.02
        self.q_lo = robot.Q_MIN + margin
        self.q_hi = robot.Q_MAX - margin

    def set_config(self, config: ControllerConfig) -> None:
        self.config = config
        self.mapper = ServoMapper(config)

    @property
    def k_F(self) -> float:
        """The scalar force gain of eq. 9 in force."""
        return self.config.k_F

    def set_k_F(self, k_F: float) -> None:
        """Run-time k_F; ValueError (from :class:`ControllerConfig`'s one check) if out of bounds."""
        self.set_config(replace(self.config, k_F=k_F))

    def _solve(self, stance: np.ndarray, vdot_d: np.ndarray, normals_W: np.ndarray) -> InverseDynamicsResult:
        """Eqs. 4 and 7 with the feet of ``stance`` (4,) bool fixed, the least-tangential
        correction with it where configured (``normals_W`` (4, 3)); the result is the
        solver's for that number of feet, overwritten by the next solve with as many."""
        m = self.model
        Jc, _ = m.stance_jacobian(stance, out=self._stance_buffers[int(np.count_nonzero(stance))])
        res = self.fbid.solve(m.M, m.h, Jc, vdot_d)
        if self.config.force_distribution == "least_tangential" and res.valid and res.k >= 9:
            d = least_tangential(Jc, res.lam, normals_W[stance], self.config.friction_coefficient)
            res.lam += d
            res.tau -= Jc[:, robot.NV_BASE:].T @ d
        return res

    def _transfer_load(self, ref: WholeBodyReference, normals_W: np.ndarray,
                       res: InverseDynamicsResult) -> None:
        """Four stance feet, some with ``load`` below 1: ``res`` (and ``lam_W``) become the
        blend of the solutions with all four feet and with each such foot left out, weighted
        ``1 - load`` (all four: the rest). Each is a solution of eq. 2 for the same ``qdd_d``
        (it keeps every stance foot still), so the blend is one too; at a load of 0 it is the
        solution the next tick computes with that foot in the air, at 1 the four-foot one,
        so eq. 7's forces move continuously where the constraint set switches."""
        partial = np.flatnonzero(ref.stance & (ref.load < 1.0))
        w_out = 1.0 - ref.load[partial]
        total = float(w_out.sum())
        if total > 1.0:  # more to hand on than one foot's share: shares of the feet left out
            w_out /= total
            total = 1.0
        tau = (1.0 - total) * res.tau
        lam = (1.0 - total) * self.lam_W
        for leg, w in zip(partial.tolist(), w_out.tolist(), strict=True):
            sub = ref.stance.copy()
            sub[leg] = False
            r = self._solve(sub, ref.vdot_d, normals_W)
            if not r.valid:
                return  # the four-foot solution stands
            tau += w * r.tau
            lam += w * scatter_stance_forces(r.lam, sub, self._lam_sub)
        res.tau[:] = tau
        self.lam_W[:] = lam
        res.lam[:] = lam[ref.stance].ravel()

    def compute(self, ref: WholeBodyReference, spec: ControllerSpec,
                normals_W: np.ndarray | None = None) -> ServoSetpoints:
        """Servo inputs for ``ref`` under controller ``spec`` (model already updated).
        ``normals_W`` (4, 3): unit ground normals at the feet, W (None: vertical), for
        ``force_distribution: least_tangential`` (redistributed where eq. 7's forces need
        more than ``friction_coefficient``). On four feet, ``ref.load`` below 1 hands a
        foot's force on (:meth:`_transfer_load`)."""
        m = self.model
        n = FLAT_NORMALS if normals_W is None else normals_W
        res = self._solve(ref.stance, ref.vdot_d, n)
        self.result = res
        scatter_stance_forces(res.lam, ref.stance, self.lam_W)
        if res.valid and res.k == 3 * robot.NUM_LEGS and ref.load.min() < 1.0:
            self._transfer_load(ref, n, res)
        # tau_ID of eq. 4 plus the drive losses at the desired joint rates: viscous
        # damping and Coulomb friction, smoothed over FRICTION_SMOOTHING_RAD_S.
        d, f = self._drive, self._friction
        np.multiply(self.joint_damping, ref.qd_d, out=d)
        np.tanh(np.multiply(ref.qd_d, 1.0 / FRICTION_SMOOTHING_RAD_S, out=f), out=f)
        f *= self.joint_friction
        d += f
        d += res.tau
        out = self.mapper.map(spec, ref.q_d, ref.qd_d, d, self.lam_W, ref.stance, m.J_WF, m.R_WL)
        # Clip as maximum then minimum (what np.clip computes, without its wrapper's cost).
        np.minimum(np.maximum(out.q_d, self.q_lo, out=out.q_d), self.q_hi, out=out.q_d)
        np.minimum(np.maximum(out.ff_d, self._tau_lo, out=out.ff_d), self.tau_limit, out=out.ff_d)
        return out
