"""Independent Pinocchio reference for the control tests.

Built straight from the URDF (not from lddaemon.model), so the tests of the
control code do not share a possible bug with the model wrapper. Everything
returned is in the project convention: ``v`` = [v_WB_B, w_WB_B, qd (API order)].
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lddaemon.core import robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: A walking posture: front knees bent rearward, hind knees forward (littledog.md),
#: feet roughly under the hips. API order per leg: hip_rx, hip_ry, knee_ry.
NOMINAL_Q_API = np.concatenate([
    np.array([0.0, 0.5 * robot.FORE[leg], -1.0 * robot.FORE[leg]]) for leg in range(robot.NUM_LEGS)
])

#: Straight, vertical legs: hip_ry = 0 and the knee turned so that hip_ry, knee
#: and foot centre are collinear (the foot is offset from the knee in x, so this
#: is not q = 0). A kinematic singularity of every leg; with four feet J_c loses
#: a rank (the vertical internal force).
STRAIGHT_Q_API = np.concatenate([
    np.array([0.0, 0.0, np.arctan2(robot.P_KNEE_FOOT[leg, 0], -robot.P_KNEE_FOOT[leg, 2])])
    for leg in range(robot.NUM_LEGS)
])


class PinReference:
    """Pinocchio free-flyer model with terms in project (API) ordering."""

    def __init__(self):
        self.model = pin.buildModelFromUrdf(str(robot.URDF_PATH), pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        names = [self.model.names[j] for j in range(2, self.model.njoints)]
        self.ordering = robot.JointOrdering.from_engine_names(names)
        # v_api = v_pin[perm]; v_pin = v_api[inv_perm]
        self.perm = np.concatenate([np.arange(robot.NV_BASE),
                                    robot.NV_BASE + self.ordering.engine_from_api])
        self.inv_perm = np.argsort(self.perm)
        self.foot_ids = [self.model.getFrameId(n) for n in robot.FOOT_NAMES]
        self.lower_leg_ids = [self.model.getFrameId(f"{leg.lower()}_lower_leg")
                              for leg in robot.LEGS]

    def q_pin(self, p_WB, R_WB, q_api) -> np.ndarray:
        quat = pin.Quaternion(R_WB).coeffs()  # x, y, z, w
        return np.concatenate([p_WB, quat, self.ordering.to_engine(np.asarray(q_api, float))])

    def terms(self, q_pin: np.ndarray, v_api: np.ndarray):
        """``M`` (18,18), ``h`` (18,), ``J_WF`` (4,3,18), ``Jdot_v`` (4,3), ``R_WL`` (4,3,3)."""
        m, d = self.model, self.data
        v_pin = v_api[self.inv_perm]
        pin.computeAllTerms(m, d, q_pin, v_pin)
        pin.updateFramePlacements(m, d)
        M = np.triu(d.M) + np.triu(d.M, 1).T
        M = M[np.ix_(self.perm, self.perm)]
        h = d.nle[self.perm].copy()
        pin.forwardKinematics(m, d, q_pin, v_pin, np.zeros(m.nv))
        pin.updateFramePlacements(m, d)
        J = np.zeros((robot.NUM_LEGS, 3, robot.NV))
        Jdv = np.zeros((robot.NUM_LEGS, 3))
        R_WL = np.zeros((robot.NUM_LEGS, 3, 3))
        for leg in range(robot.NUM_LEGS):
            Jf = pin.computeFrameJacobian(m, d, q_pin, self.foot_ids[leg], _LWA)[:3]
            J[leg] = Jf[:, self.perm]
            Jdv[leg] = pin.getFrameClassicalAcceleration(m, d, self.foot_ids[leg], _LWA).linear
            R_WL[leg] = d.oMf[self.lower_leg_ids[leg]].rotation
        return M, h, J, Jdv, R_WL

    nominal_q_api = NOMINAL_Q_API
    straight_q_api = STRAIGHT_Q_API

    @staticmethod
    def stack_stance(J_WF: np.ndarray, Jdot_v: np.ndarray, stance):
        """``Jc`` (3k, 18) and ``Jdot_c v`` (3k,) of the stance legs, leg order."""
        legs = [leg for leg in range(robot.NUM_LEGS) if stance[leg]]
        if not legs:
            return np.zeros((0, robot.NV)), np.zeros(0)
        return np.vstack([J_WF[leg] for leg in legs]), np.concatenate([Jdot_v[leg] for leg in legs])

    def random_state(self, rng: np.random.Generator, joint_spread=0.3, tilt=0.3, speed=0.5):
        """Random trunk pose, joints around :data:`NOMINAL_Q_API`, random ``v`` (API order)."""
        R_WB = pin.exp3(rng.normal(0.0, tilt, 3))
        q_api = NOMINAL_Q_API + rng.uniform(-joint_spread, joint_spread, robot.NUM_JOINTS)
        q = self.q_pin(rng.normal(0.0, 0.1, 3) + [0, 0, 0.2], R_WB, q_api)
        v = rng.normal(0.0, speed, robot.NV)
        return q, v


@pytest.fixture(scope="session")
def pinref() -> PinReference:
    return PinReference()
