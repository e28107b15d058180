"""Floating-base inverse dynamics (eq. 3, 4, 7) against independent references.

References: a constrained forward dynamics (KKT) solve written here, Pinocchio's
own constrained forward dynamics, and statics (total weight on the feet).
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

from lddaemon.control import inverse_dynamics as idm
from lddaemon.control.inverse_dynamics import FloatingBaseInverseDynamics, scatter_stance_forces
from lddaemon.core import robot

#: qdd from forward dynamics vs qdd_d. Both solves are backward stable; with
#: cond(KKT) ~ 1e4 and cond_A, cond_R < 1e2 the errors are ~1e-12: 1e-8 is
#: the brief's bound and leaves four orders of margin.
QDD_REL_TOL = 1e-8
#: Contact forces of the KKT solve vs eq. 7, relative to |lambda| (same reasoning).
LAMBDA_REL_TOL = 1e-8
#: Vertical forces vs total weight at rest: a pure statics identity, only
#: round-off of a few 18x18 products (~1e-14).
WEIGHT_REL_TOL = 1e-9
#: Comparisons of two evaluations of the same formula (different QR bases,
#: different LAPACK front ends): round-off only.
SAME_FORMULA_TOL = 1e-10
#: Upper bound on |tau| [N m] and |lambda| [N] in degenerate cases: far above
#: anything physical for a 2.7 kg robot (weight ~27 N), far below overflow.
#: The regularization's analytic bound is 0.57 / sqrt(eps) times the input.
DEGENERATE_BOUND = 1e5

N_CASES_PER_STANCE_SIZE = 12  # 36 random cases: 12 each with 2, 3, 4 feet


def kkt_forward_dynamics(M, h, Jc, Jdot_v, tau):
    """Constrained forward dynamics: [[M, -Jc^T], [Jc, 0]] [qdd; lam] = [S^T tau - h; -Jdot v]."""
    k, nv, nb = Jc.shape[0], robot.NV, robot.NV_BASE
    K = np.zeros((nv + k, nv + k))
    K[:nv, :nv] = M
    K[:nv, nv:] = -Jc.T
    K[nv:, :nv] = Jc
    rhs = np.concatenate([-h, -Jdot_v])
    rhs[nb:nv] += tau
    sol = np.linalg.solve(K, rhs)
    return sol[:nv], sol[nv:]


def pinocchio_forward_dynamics(ref, q_pin, v_api, tau_api, Jc, Jdot_v):
    """Pinocchio's KKT forward dynamics (legacy API), result in API order."""
    tau_pin = np.zeros(robot.NV)
    tau_pin[robot.NV_BASE:] = ref.ordering.to_engine(tau_api)
    a_pin = pin.forwardDynamics(ref.model, ref.data, q_pin, v_api[ref.inv_perm], tau_pin,
                                Jc[:, ref.inv_perm], Jdot_v)
    return a_pin[ref.perm].copy(), ref.data.lambda_c.copy()


def stance_cases():
    """(seed, stance) pairs: every stance set of 2, 3 and 4 feet, cycled."""
    cases = []
    for n in (2, 3, 4):
        sets = list(itertools.combinations(range(robot.NUM_LEGS), n))
        for i in range(N_CASES_PER_STANCE_SIZE):
            stance = np.zeros(robot.NUM_LEGS, bool)
            stance[list(sets[i % len(sets)])] = True
            cases.append((1000 * n + i, stance))
    return cases


def consistent_qdd(ref, rng, M, h, Jc, Jdot_v):
    """A desired acceleration that eq. 4 can realize.

    3 and 4 feet: any qdd with Jc qdd + Jdot v = 0, i.e. -Jc^+ Jdot v + N z.
    2 feet: the trunk's roll about the foot-foot line is unactuated
    (assumption 3 fails), so a random null-space qdd is not realizable; take
    the qdd that a random torque produces (forward dynamics) instead.
    """
    k = Jc.shape[0]
    if k == 6:
        tau = rng.normal(0.0, 0.5, robot.NUM_JOINTS)
        return kkt_forward_dynamics(M, h, Jc, Jdot_v, tau)[0]
    Jpinv = np.linalg.pinv(Jc)
    N = np.eye(robot.NV) - Jpinv @ Jc
    return -Jpinv @ Jdot_v + N @ rng.normal(0.0, 2.0, robot.NV)


@pytest.mark.parametrize("seed, stance", stance_cases(),
                         ids=lambda x: "".join(robot.LEGS[i][0:2] for i in np.flatnonzero(x))
                         if isinstance(x, np.ndarray) else str(x))
def test_torques_realize_qdd_and_forces_match_kkt(pinref, seed, stance):
    rng = np.random.default_rng(seed)
    q, v = pinref.random_state(rng)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    Jc, Jdot_v = pinref.stack_stance(J_WF, Jdv, stance)
    qdd_d = consistent_qdd(pinref, rng, M, h, Jc, Jdot_v)
    assert np.linalg.norm(Jc @ qdd_d + Jdot_v) < 1e-9 * max(1.0, np.linalg.norm(qdd_d))

    res = FloatingBaseInverseDynamics().solve(M, h, Jc, qdd_d)
    assert res.valid
    assert res.k == Jc.shape[0] == res.lam.shape[0]

    qdd, lam = kkt_forward_dynamics(M, h, Jc, Jdot_v, res.tau)
    scale = np.linalg.norm(qdd_d)
    assert np.linalg.norm(qdd - qdd_d) < QDD_REL_TOL * scale
    assert np.linalg.norm(lam - res.lam) < LAMBDA_REL_TOL * np.linalg.norm(lam)
    # Residual of the projected dynamics: the assumptions hold here (or qdd_d is consistent).
    assert res.residual < 1e-9 * np.linalg.norm(M @ qdd_d + h)

    qdd_pin, lam_pin = pinocchio_forward_dynamics(pinref, q, v, res.tau, Jc, Jdot_v)
    assert np.linalg.norm(qdd_pin - qdd_d) < QDD_REL_TOL * scale
    assert np.linalg.norm(lam_pin - res.lam) < LAMBDA_REL_TOL * np.linalg.norm(lam)


def test_two_feet_report_underactuation_and_three_four_do_not(pinref):
    rng = np.random.default_rng(7)
    q, v = pinref.random_state(rng)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    fbid = FloatingBaseInverseDynamics()
    for stance, expect_reg in (([1, 0, 0, 1], True), ([1, 1, 1, 0], False), ([1, 1, 1, 1], False)):
        Jc, _ = pinref.stack_stance(J_WF, Jdv, np.array(stance, bool))
        res = fbid.solve(M, h, Jc, np.zeros(robot.NV))
        assert res.regularized_tau is expect_reg, (stance, res)
        assert (res.cond_A > idm.COND_A_MAX) is expect_reg
        assert not res.regularized_lam


def _flip_and_rotate_qr(rng):
    """Wrap _qr_complete: random signs on Q's columns (and R's rows), random rotation of Q_u."""
    original = idm._qr_complete

    def wrapped(a):
        nv, k = a.shape
        Q = original(a)
        d = rng.choice([-1.0, 1.0], nv)
        Q = Q * d
        a[:k] *= d[:k, None]  # R rows (the masked-out part below the diagonal too)
        U, _ = np.linalg.qr(rng.normal(size=(nv - k, nv - k)))
        Q[:, k:] = Q[:, k:] @ U
        return Q

    return wrapped


@pytest.mark.parametrize("seed", range(6))
def test_independent_of_qr_sign_convention(pinref, monkeypatch, seed):
    rng = np.random.default_rng(seed)
    q, v = pinref.random_state(rng)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    stance = np.array([1, 1, 1, 1], bool) if seed % 2 else np.array([0, 1, 1, 1], bool)
    Jc, Jdot_v = pinref.stack_stance(J_WF, Jdv, stance)
    qdd_d = consistent_qdd(pinref, rng, M, h, Jc, Jdot_v)

    ref = FloatingBaseInverseDynamics().solve(M, h, Jc, qdd_d)
    tau0, lam0 = ref.tau.copy(), ref.lam.copy()
    monkeypatch.setattr(idm, "_qr_complete", _flip_and_rotate_qr(rng))
    res = FloatingBaseInverseDynamics().solve(M, h, Jc, qdd_d)
    assert res.valid
    assert np.linalg.norm(res.tau - tau0) < SAME_FORMULA_TOL * np.linalg.norm(tau0)
    assert np.linalg.norm(res.lam - lam0) < SAME_FORMULA_TOL * np.linalg.norm(lam0)


def test_public_numpy_backend_gives_the_same_answer(pinref, monkeypatch):
    rng = np.random.default_rng(11)
    q, v = pinref.random_state(rng)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    for stance in ([1, 1, 1, 1], [1, 0, 1, 1], [0, 1, 1, 0], [0, 0, 0, 0]):
        Jc, Jdot_v = pinref.stack_stance(J_WF, Jdv, np.array(stance, bool))
        qdd_d = rng.normal(size=robot.NV)
        monkeypatch.setattr(idm, "BACKEND", "gufunc" if idm._GUFUNCS is not None else "public")
        a = FloatingBaseInverseDynamics().solve(M, h, Jc, qdd_d)
        tau_a, lam_a = a.tau.copy(), a.lam.copy()
        monkeypatch.setattr(idm, "BACKEND", "public")
        b = FloatingBaseInverseDynamics().solve(M, h, Jc, qdd_d)
        assert np.allclose(b.tau, tau_a, rtol=0, atol=SAME_FORMULA_TOL * np.linalg.norm(tau_a))
        lam_scale = max(1.0, np.linalg.norm(lam_a))
        assert np.allclose(b.lam, lam_a, rtol=0, atol=SAME_FORMULA_TOL * lam_scale)
        assert (a.regularized_tau, a.regularized_lam) == (b.regularized_tau, b.regularized_lam)


@pytest.mark.parametrize("posture", ["zero", "bent", "straight"])
def test_standing_at_rest_carries_the_weight(pinref, posture):
    q_api = {"zero": np.zeros(robot.NUM_JOINTS), "bent": pinref.nominal_q_api,
             "straight": pinref.straight_q_api}[posture]
    q = pinref.q_pin([0.0, 0.0, 0.2], np.eye(3), q_api)
    v = np.zeros(robot.NV)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    Jc, _ = pinref.stack_stance(J_WF, Jdv, np.ones(robot.NUM_LEGS, bool))
    res = FloatingBaseInverseDynamics().solve(M, h, Jc, np.zeros(robot.NV))
    assert res.valid
    lam = scatter_stance_forces(res.lam, np.ones(4, bool), np.zeros((4, 3)))
    weight = robot.TOTAL_MASS * robot.GRAVITY
    assert abs(lam[:, 2].sum() - weight) < WEIGHT_REL_TOL * weight
    assert np.linalg.norm(lam[:, :2].sum(axis=0)) < WEIGHT_REL_TOL * weight
    # Left/right symmetric robot, symmetric posture: symmetric vertical loads.
    assert abs(lam[robot.FL, 2] - lam[robot.FR, 2]) < 1e-6 * weight
    assert abs(lam[robot.HL, 2] - lam[robot.HR, 2]) < 1e-6 * weight
    # Straight legs are singular per leg (hip_ry and knee move the foot along x
    # only), but the lateral hip_ry offset lets hip_rx move the foot vertically,
    # so the stacked J_c of four straight legs keeps full rank: no regularization.
    assert not res.regularized_lam and not res.regularized_tau


def _assert_finite_bounded(res):
    assert res.valid
    assert np.isfinite(res.tau).all() and np.isfinite(res.lam).all()
    assert np.abs(res.tau).max() < DEGENERATE_BOUND
    assert res.lam.size == 0 or np.abs(res.lam).max() < DEGENERATE_BOUND
    assert np.isfinite(res.cond_A) and np.isfinite(res.cond_R) and np.isfinite(res.residual)


@pytest.mark.parametrize("offset", [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2])
def test_near_straight_legs_stay_finite_and_bounded(pinref, offset):
    rng = np.random.default_rng(3)
    q_api = pinref.straight_q_api + offset * (pinref.nominal_q_api - pinref.straight_q_api)
    q = pinref.q_pin([0.0, 0.0, 0.2], np.eye(3), q_api)
    v = rng.normal(0.0, 0.5, robot.NV)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    fbid = FloatingBaseInverseDynamics()
    for stance in ([1, 1, 1, 1], [1, 1, 1, 0], [1, 0, 0, 1]):
        Jc, _ = pinref.stack_stance(J_WF, Jdv, np.array(stance, bool))
        res = fbid.solve(M, h, Jc, rng.normal(0.0, 5.0, robot.NV))
        _assert_finite_bounded(res)


def test_rank_deficient_jacobians_stay_finite_and_bounded(pinref):
    rng = np.random.default_rng(5)
    q, v = pinref.random_state(rng)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    fbid = FloatingBaseInverseDynamics()
    qdd = rng.normal(0.0, 5.0, robot.NV)
    duplicate = np.vstack([J_WF[0], J_WF[0], J_WF[1], J_WF[2]])          # same foot twice
    dup_row = np.vstack([J_WF[0], J_WF[1], J_WF[2]])
    dup_row[4] = dup_row[3]                                               # duplicate row
    zero_row = dup_row.copy()
    zero_row[5] = 0.0
    nearly = np.vstack([J_WF[0], J_WF[1], J_WF[2], J_WF[0] + 1e-10 * rng.normal(size=(3, 18))])
    for Jc in (duplicate, dup_row, zero_row, nearly, np.zeros((12, 18))):
        res = fbid.solve(M, h, Jc, qdd)
        _assert_finite_bounded(res)
        assert res.regularized_lam and res.cond_R >= idm.COND_R_MAX
    _assert_finite_bounded(fbid.solve(M, h, J_WF[0], qdd))  # one foot: least squares


def test_non_finite_input_gives_invalid_zero_output(pinref):
    rng = np.random.default_rng(6)
    q, v = pinref.random_state(rng)
    M, h, J_WF, Jdv, _ = pinref.terms(q, v)
    Jc, _ = pinref.stack_stance(J_WF, Jdv, np.ones(4, bool))
    fbid = FloatingBaseInverseDynamics()
    for bad in ("M", "h", "Jc", "qdd"):
        args = {"M": M.copy(), "h": h.copy(), "Jc": Jc.copy(), "qdd": np.zeros(robot.NV)}
        args[bad].flat[3] = np.nan
        res = fbid.solve(args["M"], args["h"], args["Jc"], args["qdd"])
        assert not res.valid
        assert (res.tau == 0).all() and (res.lam == 0).all()
    # A following good call recovers.
    assert fbid.solve(M, h, Jc, np.zeros(robot.NV)).valid


def test_flight_returns_joint_rows_of_inverse_dynamics(pinref):
    rng = np.random.default_rng(8)
    q, v = pinref.random_state(rng)
    M, h, *_ = pinref.terms(q, v)
    qdd = rng.normal(size=robot.NV)
    res = FloatingBaseInverseDynamics().solve(M, h, np.zeros((0, robot.NV)), qdd)
    b = M @ qdd + h
    assert res.valid and res.lam.shape == (0,)
    assert np.allclose(res.tau, b[robot.NV_BASE:], rtol=0, atol=1e-12)
    assert res.residual == pytest.approx(np.linalg.norm(b[:robot.NV_BASE]))


def test_bad_shapes_raise():
    fbid = FloatingBaseInverseDynamics()
    M, h, q = np.eye(robot.NV), np.zeros(robot.NV), np.zeros(robot.NV)
    with pytest.raises(ValueError, match="Jc must be"):
        fbid.solve(M, h, np.zeros((15, robot.NV)), q)
    with pytest.raises(ValueError, match="Jc must be"):
        fbid.solve(M, h, np.zeros((12, 12)), q)


def test_scatter_stance_forces():
    lam = np.arange(9.0)
    out = scatter_stance_forces(lam, np.array([1, 0, 1, 1], bool), np.full((4, 3), 7.0))
    assert np.array_equal(out, [[0, 1, 2], [0, 0, 0], [3, 4, 5], [6, 7, 8]])
    with pytest.raises(ValueError):
        scatter_stance_forces(lam, np.array([1, 0, 0, 1], bool), np.zeros((4, 3)))
