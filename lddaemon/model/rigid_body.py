"""Floating-base rigid-body model of LittleDog (Pinocchio), evaluated once per tick.

Conventions are Pinocchio's (see :mod:`lddaemon.core.robot`):

* ``q`` (19,): ``[p_WB (3) [m], quat_WB (x, y, z, w), joint angles (12) [rad]]``
* ``v`` (18,): ``[v_WB_B (3) [m/s], w_WB_B (3) [rad/s], joint rates (12) [rad/s]]``

with base velocities in the trunk frame B and joints in *Pinocchio's* order
(``self.ordering`` maps to and from API order; the constructor checks that
the two are the same, which the controller relies on). Generalized forces
(``h``, rows of ``J^T f``) are the duals of ``v``.

Feet and legs are indexed in API leg order (FL, FR, HL, HR). F is the foot
centre (the foot sphere's centre), L the lower-leg link frame (the frame of
the foot force sensor), W the world.

All outputs are preallocated arrays, overwritten in place by :meth:`update`;
copy them if you keep them across ticks.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from lddaemon.core import robot
from lddaemon.core.robot import JointOrdering, RobotConfig
from lddaemon.model.model_error import ModelErrorDraw

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RigidBodyModel:
    """Pinocchio free-flyer model of ``robot.URDF_PATH`` with its terms for one state.

    Call :meth:`update` once per tick, then read (all in SI units, W frame
    unless named otherwise, columns/entries in Pinocchio ``v`` order):

    * ``M`` (18, 18): joint-space inertia matrix, full and symmetric [kg, kg m, kg m^2].
    * ``h`` (18,): nonlinear effects ``C(q, v) v + g(q)`` (Pinocchio ``nle``).
    * ``p_WF`` (4, 3) [m], ``v_WF`` (4, 3) [m/s]: foot centre positions and velocities.
    * ``J_WF`` (4, 3, 18): foot Jacobians, ``v_WF[i] = J_WF[i] @ v`` (LOCAL_WORLD_ALIGNED).
    * ``Jdot_v_WF`` (4, 3) [m/s^2]: ``Jdot v``, the classical foot acceleration at
      zero ``vdot``: ``a_WF = J_WF vdot + Jdot_v_WF``.
    * ``p_WCoM`` (3,) [m], ``J_CoM`` (3, 18): centre of mass and its Jacobian.
    * ``R_WL`` (4, 3, 3): orientation of each lower-leg link (force sensor frame).
    * ``p_WK`` (4, 3) [m]: knee joint positions (the lower-leg frames' origins).
    * ``R_WB`` (3, 3): trunk orientation.

    ``robot_config``: if given, its per-joint ``rotor_inertia`` [kg m^2]
    (reflected through the gear) is added as armature to the joint diagonal of
    ``M``, as the simulator does. ``inertia_error``: a deliberately wrong model
    (:mod:`lddaemon.model.model_error`) applied to the bodies' inertias; the
    drive part of that error is the caller's (in ``robot_config``).
    """

    def __init__(self, robot_config: RobotConfig | None = None,
                 inertia_error: ModelErrorDraw | None = None):
        self.model = pin.buildModelFromUrdf(str(robot.URDF_PATH), pin.JointModelFreeFlyer())
        if self.model.nq != robot.NQ or self.model.nv != robot.NV:
            raise ValueError(f"{robot.URDF_PATH}: Pinocchio model has nq={self.model.nq}, "
                             f"nv={self.model.nv}; expected {robot.NQ}, {robot.NV}")
        # Actuated joints in Pinocchio's order: joints 2.. (0 universe, 1 free flyer),
        # each one DOF; order them by their velocity index to be safe.
        actuated = sorted(range(2, self.model.njoints), key=lambda j: self.model.idx_vs[j])
        self.ordering = JointOrdering.from_engine_names([self.model.names[j] for j in actuated])
        # The joint part of v, h, M and J (and so the inverse dynamics torques of
        # control/inverse_dynamics.py) is in Pinocchio's order, and control/whole_body.py
        # and controllers.py use it as API order without permuting. That holds only
        # because Pinocchio orders this URDF's joints as the API does; stop here if not.
        if not np.array_equal(self.ordering.engine_from_api, np.arange(robot.NUM_JOINTS)):
            raise ValueError(f"{robot.URDF_PATH}: Pinocchio's joint order "
                             f"{[self.model.names[j] for j in actuated]} is not the API order "
                             f"{list(robot.API_JOINT_NAMES)}; the controller would mix up joints")
        if robot_config is not None:
            armature = self.model.armature.copy()
            rotor_inertia = robot_config.per_joint("rotor_inertia")  # API order
            armature[robot.NV_BASE:] = self.ordering.to_engine(rotor_inertia)
            self.model.armature = armature
        if inertia_error is not None:
            self._perturb_inertias(inertia_error)
        self.data = self.model.createData()

        self.foot_frame_ids = tuple(self._frame_id(name) for name in robot.FOOT_NAMES)
        self.lower_leg_frame_ids = tuple(self._frame_id(f"{leg.lower()}_lower_leg")
                                         for leg in robot.LEGS)
        self.trunk_joint_id = 1  # the free flyer; its placement is X_WB

        nv = robot.NV
        self.q = pin.neutral(self.model)
        self.v = np.zeros(nv)
        self.M = np.zeros((nv, nv))
        self.h = np.zeros(nv)
        self.p_WF = np.zeros((robot.NUM_LEGS, 3))
        self.v_WF = np.zeros((robot.NUM_LEGS, 3))
        self.J_WF = np.zeros((robot.NUM_LEGS, 3, nv))
        self.Jdot_v_WF = np.zeros((robot.NUM_LEGS, 3))
        self.p_WCoM = np.zeros(3)
        self.J_CoM = np.zeros((3, nv))
        self.R_WL = np.zeros((robot.NUM_LEGS, 3, 3))
        self.p_WK = np.zeros((robot.NUM_LEGS, 3))
        self.R_WB = np.eye(3)
        self._lower = np.tri(nv, k=-1, dtype=bool)  # strictly lower triangle of M
        self._leg_frames = tuple(zip(self.foot_frame_ids, self.lower_leg_frame_ids, strict=True))
        self.update(self.q, self.v)

    def _perturb_inertias(self, error: ModelErrorDraw) -> None:
        """Each body's inertia (joints 1.. in order: the trunk, then the links) as ``error`` has it."""
        bodies = self.model.njoints - 1
        if bodies != robot.NUM_BODIES or len(error.mass_scale) != bodies:
            raise ValueError(f"model error drawn for {len(error.mass_scale)} bodies; the model has "
                             f"{bodies}, the robot module says {robot.NUM_BODIES}")
        for i in range(bodies):
            inertia = self.model.inertias[i + 1]
            mass, lever, rot = error.perturb_inertia(i, inertia.mass, inertia.lever, inertia.inertia)
            self.model.inertias[i + 1] = pin.Inertia(mass, lever, rot)

    def _frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ValueError(f"{robot.URDF_PATH}: no frame '{name}' in the Pinocchio model")
        return self.model.getFrameId(name)

    @property
    def total_mass(self) -> float:
        """Total mass [kg] of the model."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Evaluate every term for the state ``q`` (19,), ``v`` (18,) (Pinocchio order, see module).

        One ``computeAllTerms`` pass (M, nle, joint Jacobians, COM and its
        Jacobian, and the joint accelerations at zero ``vdot``, from which
        ``Jdot v`` follows), plus frame placements.
        """
        model, data = self.model, self.data
        self.q[:] = q
        self.v[:] = v
        pin.computeAllTerms(model, data, self.q, self.v)
        pin.updateFramePlacements(model, data)
        # Pinocchio's contract fills only the upper triangle of M; mirror it.
        np.copyto(self.M, data.M)
        np.copyto(self.M, self.M.T, where=self._lower)
        self.h[:] = data.nle
        self.p_WCoM[:] = data.com[0]
        self.J_CoM[:] = data.Jcom
        self.R_WB[:] = data.oMi[self.trunk_joint_id].rotation
        oMf = data.oMf  # one binding lookup instead of eight
        for i, (fid, lid) in enumerate(self._leg_frames):
            self.p_WF[i] = oMf[fid].translation
            self.J_WF[i] = pin.getFrameJacobian(model, data, fid, _LWA)[:3]
            # data.a holds the joint accelerations of the computeAllTerms pass at
            # vdot = 0; the classical (not spatial) acceleration is d/dt v_WF.
            self.Jdot_v_WF[i] = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).linear
            self.R_WL[i] = oMf[lid].rotation
            self.p_WK[i] = oMf[lid].translation
        np.matmul(self.J_WF, self.v, out=self.v_WF)

    def stance_jacobian(self, stance_mask: np.ndarray,
                        out: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Stacked contact Jacobian of the stance feet and its ``Jdot v``.

        ``stance_mask`` (4,) bool, API leg order. Returns ``J_c`` (3k, 18) and
        ``Jdot_v_c`` (3k,) [m/s^2], k = number of stance legs, three rows (x, y,
        z of W) per stance leg in leg order. ``out`` may give arrays of exactly
        these shapes to fill instead of allocating.
        """
        mask = np.asarray(stance_mask, dtype=bool)
        if mask.shape != (robot.NUM_LEGS,):
            raise ValueError(f"stance_mask must have shape ({robot.NUM_LEGS},), got {mask.shape}")
        k = int(mask.sum())
        if out is None:
            J_c, Jdot_v_c = np.empty((3 * k, robot.NV)), np.empty(3 * k)
        else:
            J_c, Jdot_v_c = out
            if J_c.shape != (3 * k, robot.NV) or Jdot_v_c.shape != (3 * k,):
                raise ValueError(f"out shapes {J_c.shape}, {Jdot_v_c.shape} do not fit "
                                 f"{k} stance legs")
        row = 0
        for leg in range(robot.NUM_LEGS):
            if mask[leg]:
                J_c[row:row + 3] = self.J_WF[leg]
                Jdot_v_c[row:row + 3] = self.Jdot_v_WF[leg]
                row += 3
        return J_c, Jdot_v_c
