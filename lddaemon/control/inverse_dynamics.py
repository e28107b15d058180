"""Floating-base inverse dynamics by QR decomposition of the contact Jacobian.

Implements section II.B and eq. 7 of the paper (Buchli et al., "Compliant
quadruped locomotion over rough terrain", after Mistry 2009):

* eq. 3: ``J_c^T = Q [R; 0]``, ``Q`` (18, 18) orthogonal, ``R`` (k, k) upper triangular;
* eq. 4: ``tau = (S_u Q^T S^T)^+ S_u Q^T [M qdd_d + h]``, ``S_u = [0_{(18-k) x k}  I]``;
* eq. 7: ``lambda = R^-1 S_c Q^T [M qdd_d + h - S^T tau]``, ``S_c = [I_k  0]``.

Conventions (differ from the paper's notation, same equations)
-------------------------------------------------------------
Generalized coordinates follow Pinocchio's free flyer with the base FIRST:
``v`` (18,) = ``[v_WB_B (3) [m/s], w_WB_B (3) [rad/s], qd (12) [rad/s]]``, joints
in LittleDog API order. The paper writes the joints first; here the actuated
selection matrix is therefore ``S = [0_{12 x 6}  I_12]`` (``S^T tau`` fills the last
12 rows). ``M`` (18, 18) and ``h`` (18,) = ``C(q, v) v + g(q)`` are the matching
inertia matrix and nonlinear effects. ``J_c`` (k, 18) stacks the world-aligned
(LOCAL_WORLD_ALIGNED) Jacobians of the k/3 stance feet in leg order, and
``lambda`` (k,) [N] are the forces of the ground ON the robot at those feet, in
W, stacked the same way, so that ``M qdd + h = S^T tau + J_c^T lambda`` (eq. 2).

Why the answer does not depend on the QR sign convention
--------------------------------------------------------
Only the subspaces matter. The rows ``S_u Q^T`` are an orthonormal basis of
the null space of ``J_c``; eq. 4 is the minimum-norm (least-squares if
inconsistent) solution of "the projected dynamics hold", and changing the
orthonormal basis changes neither the solution set nor the residual norm.
Flipping column i of ``Q`` together with row i of ``R`` (the only freedom when
``R`` is invertible) flips both sides of ``R lambda = S_c Q^T [...]`` row i,
so eq. 7 is unchanged. ``numpy`` (LAPACK ``geqrf``) does not make ``diag(R)``
positive and we do not need it to.

Numerics and graceful degradation
---------------------------------
``A = S_u Q^T S^T`` ((18-k), 12) is a block of an orthogonal matrix, so its
singular values lie in [0, 1]. Eq. 4's right pseudo-inverse is evaluated from
the eigen decomposition of the Gram matrix ``G = A A^T`` (or ``A^T A`` when
18-k > 12, i.e. k < 6, where the left pseudo-inverse is the right one), which
costs one small symmetric eigen solve and yields the exact condition number
``cond_A = sigma_max(A) / sigma_min(A)`` at the same time. Eq. 7 uses ``R^-1``
(R is triangular, so the inverse is cheap and accurate) and reports the
Frobenius-norm condition number ``cond_R = |R|_F |R^-1|_F`` (orthogonally
invariant, ``kappa_2 <= cond_R <= k kappa_2``; an exact 2-norm one would need a
second eigen solve per tick). The exact path is taken when ``cond_R <=
COND_R_MAX``, which guarantees ``kappa_2(R) <= COND_R_MAX``.

Regularization engages only when a condition number passes its threshold
(:data:`COND_A_MAX`, :data:`COND_R_MAX`, both on the 2-norm condition number of
``A`` resp. ``R``). Then the Gram system ``G y = b`` is solved with the
spectral filter ``1/w -> w / (w^2 + eps^2)`` (Tikhonov on ``G``), with
``eps^2 = max(0, (w_max / C^2)^2 - w_min^2)``: zero exactly at the threshold, so
the output is continuous when a posture crosses it, and eigen directions well
above ``w_max / C^2`` keep a relative accuracy of ``(eps / w)^2``. The gain
from right-hand side to output is then at most ``0.57 / sqrt(eps)`` per eigen
direction (~6e3 for A, whose ``w_max <= 1``), never NaN or inf. Typical values
on the LittleDog (random stance postures) are ``cond_A`` < 30 and ``cond_R``
< 250; the thresholds sit well above. Assumption 3 of the paper (rank 6 of the
base part of ``J_c``) always fails for two (diagonal) stance feet: the trunk can
roll about the line through the feet with all joints locked, ``A`` loses one
rank and the regularized path returns the least-squares torque (the residual
is reported). Non-finite inputs give ``valid = False`` and zero outputs.

``k = 0`` (flight): eq. 4 with ``Q = I`` gives ``tau = S [M qdd_d + h]``, the
joint rows of the inverse dynamics (the fixed-base-style torque for the given
``qdd_d``, including its base acceleration); ``lambda`` is empty and the base
rows, which no torque can satisfy in flight, are reported as the residual.

Performance: all buffers are allocated at construction; the LAPACK calls
(geqrf/orgqr, syevd, getrf/getri through numpy's linalg gufuncs, see
:data:`BACKEND`) allocate their small outputs, which numpy does not let us
avoid. See ``tools/bench_inverse_dynamics.py`` for measured timings.
"""

from __future__ import annotations

import math

import numpy as np

from lddaemon.core import robot

#: Largest tolerated 2-norm condition number of A = S_u Q^T S^T before eq. 4 is
#: regularized. sigma_max(A) <= 1, so this bounds the torque gain on the least
#: actuated null-space direction; normal postures are below ~30.
COND_A_MAX = 1.0e4
#: Largest tolerated 2-norm condition number of R (= that of J_c) before eq. 7
#: is regularized; normal stance postures (also four straight legs) are below
#: ~250, dependent contact rows (a foot counted twice) go to ~1e16.
COND_R_MAX = 1.0e4
#: Reported condition number when a matrix is singular in floating point.
COND_SINGULAR = 1.0e16
#: Floor of eps^2 in the spectral filter, for degenerate Gram matrices whose
#: largest eigenvalue itself is ~0 (keeps the output finite).
_EPS2_FLOOR = 1.0e-300

MAX_CONSTRAINTS = 3 * robot.NUM_LEGS


# --- LAPACK access -----------------------------------------------------------
# numpy's public qr/eigh/inv spend most of their time in Python wrappers
# (np.linalg.qr(mode="complete") on 18 x 12: ~18 us, of which ~2 us is LAPACK
# geqrf + orgqr). The wrappers call the gufuncs of numpy.linalg._umath_linalg;
# we call those directly when they exist with the signatures we know, and fall
# back to the public API otherwise (tests run both backends). Failures show up
# as NaN (FP errors are silenced around the calls) and are caught by the
# finiteness checks, never as exceptions in the control loop.
def _load_gufuncs():
    try:
        from numpy.linalg import _umath_linalg as ul
    except ImportError:
        return None
    expected = {"qr_r_raw": "(m,n)->(p)", "qr_complete": "(m,n),(n)->(m,m)",
                "eigh_lo": "(m,m)->(m),(m,m)", "inv": "(m, m)->(m, m)"}
    for name, signature in expected.items():
        f = getattr(ul, name, None)
        if f is None or getattr(f, "signature", None) != signature:
            return None
    return ul


_GUFUNCS = _load_gufuncs()
#: "gufunc" (numpy's LAPACK gufuncs, fast) or "public" (numpy.linalg API).
BACKEND = "gufunc" if _GUFUNCS is not None else "public"


def _qr_complete(a: np.ndarray) -> np.ndarray:
    """Householder QR of ``a`` (n, k), n >= k: returns ``Q`` (n, n); ``R`` is left
    in the upper triangle of ``a[:k]`` (the part below holds reflector data)."""
    if BACKEND == "gufunc":
        tau = _GUFUNCS.qr_r_raw(a)          # geqrf, in place
        return _GUFUNCS.qr_complete(a, tau)  # orgqr
    Q, R = np.linalg.qr(a, mode="complete")
    a[:R.shape[1]] = R[:R.shape[1]]
    return Q


def _eigh(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and eigenvectors of symmetric ``G`` (lower triangle)."""
    if BACKEND == "gufunc":
        return _GUFUNCS.eigh_lo(G)
    try:
        return np.linalg.eigh(G)
    except np.linalg.LinAlgError:
        n = G.shape[0]
        return np.full(n, np.nan), np.full((n, n), np.nan)


def _inv(R: np.ndarray) -> np.ndarray:
    """Inverse of square ``R``; NaN-filled if singular in floating point."""
    if BACKEND == "gufunc":
        return _GUFUNCS.inv(R)
    try:
        return np.linalg.inv(R)
    except np.linalg.LinAlgError:
        return np.full(R.shape, np.nan)


class InverseDynamicsResult:
    """Output of :meth:`FloatingBaseInverseDynamics.solve` (reused, overwritten per call).

    * ``tau`` (12,) [N m]: joint torques, API order (eq. 4).
    * ``lam`` (k,) [N]: predicted contact forces of the ground on the stance
      feet, W frame, stacked in leg order (eq. 7); empty for k = 0.
    * ``k``: number of constraint rows.
    * ``cond_A``: 2-norm condition number of ``A = S_u Q^T S^T`` (1 for k = 0).
    * ``cond_R``: Frobenius-norm condition number ``|R|_F |R^-1|_F`` of ``R``
      (orthogonally invariant, ``kappa_2 <= cond_R <= k kappa_2``; 1 for k = 0;
      ``COND_SINGULAR`` when ``R`` is singular in floating point).
    * ``regularized_tau`` / ``regularized_lam``: the regularized path was taken.
    * ``residual``: ``|S_u Q^T (M qdd_d + h - S^T tau)|_2`` [N, N m mixed]: ~0
      when ``qdd_d`` is realizable; > 0 when an assumption of the paper fails
      (under-actuation, flight, inconsistent ``qdd_d``).
    * ``valid``: False if the inputs were non-finite or LAPACK failed; then
      ``tau`` and ``lam`` are zero and ``residual`` is inf.
    """

    __slots__ = ("tau", "lam", "k", "cond_A", "cond_R", "regularized_tau",
                 "regularized_lam", "residual", "valid")

    def __init__(self, k: int):
        self.tau = np.zeros(robot.NUM_JOINTS)
        self.lam = np.zeros(k)
        self.k = k
        self.cond_A = 1.0
        self.cond_R = 1.0
        self.regularized_tau = False
        self.regularized_lam = False
        self.residual = 0.0
        self.valid = True

    def __repr__(self) -> str:
        return (f"InverseDynamicsResult(k={self.k}, valid={self.valid}, cond_A={self.cond_A:.3g}, "
                f"cond_R={self.cond_R:.3g}, regularized_tau={self.regularized_tau}, "
                f"regularized_lam={self.regularized_lam}, residual={self.residual:.3g})")


class _Workspace:
    """Buffers for one constraint count k."""

    def __init__(self, k: int):
        nv, nj = robot.NV, robot.NUM_JOINTS
        m = nv - k  # rows of A = S_u Q^T S^T
        self.k = k
        self.m = m
        self.gram_rows = m <= nj  # G = A A^T (m x m) if True, else A^T A (12 x 12)
        g = m if self.gram_rows else nj
        self.JcT = np.zeros((nv, k))  # QR input, overwritten by LAPACK
        self.R = np.zeros((k, k))
        self.triu = np.triu(np.ones((k, k)))
        self.G = np.zeros((g, g))
        self.gb = np.zeros(g)   # right-hand side of the Gram system if k < 6
        self.y = np.zeros(g)    # its solution
        self.tmp = np.zeros(g)
        self.Qtb = np.zeros(nv)  # Q^T (M qdd_d + h)
        self.r_u = np.zeros(m)   # projected residual
        self.c = np.zeros(k)     # S_c Q^T (M qdd_d + h - S^T tau)
        self.RtR = np.zeros((k, k))
        self.ck = np.zeros(k)
        self.tmp_k = np.zeros(k)
        self.result = InverseDynamicsResult(k)


def _filtered_gram_solve(G: np.ndarray, rhs: np.ndarray, cond_max: float,
                         tmp: np.ndarray, out: np.ndarray) -> tuple[float, bool]:
    """Solve the symmetric PSD system ``G out = rhs`` with spectral filtering.

    ``G`` is a Gram matrix ``X X^T``; ``cond_max`` bounds the condition number
    of ``X`` (so ``cond_max**2`` that of ``G``). Returns ``(cond_X, regularized)``.
    Exact (``1/w``) if ``w_min >= w_max / cond_max^2``, else the filter
    ``w / (w^2 + eps^2)`` with ``eps^2 = (w_max / cond_max^2)^2 - w_min^2``.
    """
    w, V = _eigh(G)
    w_max = float(w[-1])
    w_min = float(w[0])
    limit = w_max / (cond_max * cond_max)
    cond = math.sqrt(w_max / w_min) if w_max > 0.0 and w_min > 0.0 else COND_SINGULAR
    cond = min(cond, COND_SINGULAR)
    np.dot(V.T, rhs, out=tmp)
    if w_min >= limit and w_min > 0.0:
        tmp /= w
        regularized = False
    else:
        eps2 = max(limit * limit - max(w_min, 0.0) ** 2, _EPS2_FLOOR)
        tmp *= w / (w * w + eps2)
        regularized = True
    np.dot(V, tmp, out=out)
    return cond, regularized


class FloatingBaseInverseDynamics:
    """Eq. 3, 4 and 7 for up to four stance feet, with buffers allocated once.

    Usage, once per control tick::

        fbid = FloatingBaseInverseDynamics()          # at start-up
        res = fbid.solve(M, h, Jc, qdd_d)             # res.tau (12,), res.lam (k,)

    The result object (one per k) is overwritten by the next call with the
    same k; copy what you keep.
    """

    def __init__(self):
        self._ws = tuple(_Workspace(k) for k in range(MAX_CONSTRAINTS + 1))
        self._b0 = np.zeros(robot.NV)

    def solve(self, M: np.ndarray, h: np.ndarray, Jc: np.ndarray,
              qdd_d: np.ndarray) -> InverseDynamicsResult:
        """Inverse dynamics torques (eq. 4) and predicted contact forces (eq. 7).

        Parameters (generalized coordinates as in the module docstring):

        * ``M`` (18, 18): inertia matrix [kg, kg m, kg m^2], symmetric.
        * ``h`` (18,): nonlinear effects ``C v + g`` [N, N m].
        * ``Jc`` (k, 18), k in 0..12: stacked world-aligned stance-foot
          Jacobians (3 rows per foot, leg order) [1, m].
        * ``qdd_d`` (18,): desired generalized acceleration, in the null space
          of the constraints (``Jc qdd_d + Jdot_c v = 0``) for eq. 4 to be exact
          [m/s^2, rad/s^2].

        Returns the :class:`InverseDynamicsResult` for this k.
        """
        if Jc.ndim != 2 or Jc.shape[0] > MAX_CONSTRAINTS or Jc.shape[1] != robot.NV:
            raise ValueError(f"Jc must be (k <= {MAX_CONSTRAINTS}, {robot.NV}), got {Jc.shape}")
        ws = self._ws[Jc.shape[0]]
        res = ws.result
        b0 = self._b0
        with np.errstate(all="ignore"):  # failures become NaN, checked below
            np.dot(M, qdd_d, out=b0)
            b0 += h  # M qdd_d + h
            if ws.k == 0:
                self._solve_flight(b0, res)
            else:
                self._solve_stance(Jc, b0, ws, res)
            # One scalar check covers tau and lam (NaN and inf propagate).
            check = float(res.tau @ res.tau) + float(res.lam @ res.lam) + res.residual
        if not math.isfinite(check):
            res.tau.fill(0.0)
            res.lam.fill(0.0)
            res.residual = math.inf
            res.valid = False
        else:
            res.valid = True
        return res

    # -- k = 0 ------------------------------------------------------------------
    @staticmethod
    def _solve_flight(b0: np.ndarray, res: InverseDynamicsResult) -> None:
        nb = robot.NV_BASE
        res.tau[:] = b0[nb:]
        res.cond_A = 1.0
        res.cond_R = 1.0
        res.regularized_tau = False
        res.regularized_lam = False
        res.residual = math.sqrt(float(b0[:nb] @ b0[:nb]))

    # -- k > 0 ------------------------------------------------------------------
    @staticmethod
    def _solve_stance(Jc: np.ndarray, b0: np.ndarray, ws: _Workspace,
                      res: InverseDynamicsResult) -> None:
        k, nb = ws.k, robot.NV_BASE
        # Eq. 3: Jc^T = Q [R; 0].
        np.copyto(ws.JcT, Jc.T)
        Q = _qr_complete(ws.JcT)
        R = np.multiply(ws.JcT[:k], ws.triu, out=ws.R)
        Qt = Q.T
        np.dot(Qt, b0, out=ws.Qtb)
        b_u = ws.Qtb[k:]           # S_u Q^T [M qdd_d + h]
        A = Qt[k:, nb:]            # S_u Q^T S^T, (18-k, 12)

        # Eq. 4: tau = A^+ b_u.
        if ws.gram_rows:           # right pseudo-inverse A^T (A A^T)^-1
            np.dot(A, A.T, out=ws.G)
            res.cond_A, res.regularized_tau = _filtered_gram_solve(
                ws.G, b_u, COND_A_MAX, ws.tmp, ws.y)
            np.dot(A.T, ws.y, out=res.tau)
        else:                      # k < 6: left pseudo-inverse (A^T A)^-1 A^T
            np.dot(A.T, A, out=ws.G)
            np.dot(A.T, b_u, out=ws.gb)
            res.cond_A, res.regularized_tau = _filtered_gram_solve(
                ws.G, ws.gb, COND_A_MAX, ws.tmp, res.tau)

        # Residual of the projected dynamics (0 when the assumptions hold).
        np.dot(A, res.tau, out=ws.r_u)
        np.subtract(b_u, ws.r_u, out=ws.r_u)
        res.residual = math.sqrt(float(ws.r_u @ ws.r_u))

        # Eq. 7: c = S_c Q^T (b0 - S^T tau) = Qtb[:k] - (Q^T)[:k, nb:] tau.
        np.dot(Qt[:k, nb:], res.tau, out=ws.c)
        np.subtract(ws.Qtb[:k], ws.c, out=ws.c)
        Rinv = _inv(R)
        cond_F = math.sqrt(float(np.vdot(R, R)) * float(np.vdot(Rinv, Rinv)))
        if not cond_F < COND_SINGULAR:  # also catches NaN from a singular R
            cond_F = COND_SINGULAR
        res.cond_R = cond_F
        if cond_F <= COND_R_MAX:  # kappa_2 <= cond_F: the filter would be exact too
            np.dot(Rinv, ws.c, out=res.lam)
            res.regularized_lam = False
        else:  # filtered least squares on the normal equations R^T R lam = R^T c
            np.dot(R.T, R, out=ws.RtR)
            np.dot(R.T, ws.c, out=ws.ck)
            _, res.regularized_lam = _filtered_gram_solve(ws.RtR, ws.ck, COND_R_MAX,
                                                          ws.tmp_k, res.lam)


def stance_rows(stance: np.ndarray) -> int:
    """Number of constraint rows ``k = 3 * sum(stance)`` of a (4,) stance mask."""
    return 3 * int(np.count_nonzero(stance))


def scatter_stance_forces(lam: np.ndarray, stance: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Per-leg forces ``out`` (4, 3) [N, W] from stacked ``lam`` (3 * n_stance,).

    Rows of swing legs are set to zero. ``stance`` (4,) bool, API leg order.
    """
    out.fill(0.0)
    i = 0
    for leg in range(robot.NUM_LEGS):
        if stance[leg]:
            out[leg] = lam[i:i + 3]
            i += 3
    if i != lam.shape[0]:
        raise ValueError(f"lam has {lam.shape[0]} entries, stance mask needs {i}")
    return out
