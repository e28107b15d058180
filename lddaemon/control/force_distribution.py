"""Contact forces with the least friction need: eq. 4's torque moved along the internal forces.

Eq. 4 picks, of all torques that realize ``qdd_d`` with the stance feet fixed, the one
of least norm; eq. 7 then gives the contact forces that go with it. With three or four
stance feet the forces are not fixed by the motion: *internal* forces, which push the
feet against each other and leave the trunk's net wrench unchanged, can be added with
a matching change of the torque. The least-norm torque's internal forces lean each
foot's force about 21 deg toward the trunk's centre on flat ground (docs/planning.md,
pipeline item 7); on a 15 deg ramp the hind feet then need ``|f_t| / f_n`` of
0.6-0.7 on average and beyond 1.0 at times (three-leg support), and the low-gain legs,
whose feedforward torque sets these forces, slide downhill (docs/planning.md, "The
15 deg ramp").

:func:`least_tangential` chooses the internal forces ``d`` that minimise
``sum_i (|(I - n_i n_i^T) f_i|^2 + NORMAL_WEIGHT (n_i . d_i)^2) / f_n,i``: each foot's
squared tangential force about its ground normal ``n_i`` and the change of its normal
force, divided by its (least-norm) normal force ``f_n,i`` (the idea of Righetti et al.,
"Optimal distribution of contact forces with inverse-dynamics control", IJRR 2013,
there through the weight of eq. 4's pseudo-inverse; here as a correction after it).
With every foot on one plane the tangential force is then shared in proportion to the
load and every foot needs the same friction (on a uniform slope, at rest, the forces
are vertical). The motion is unchanged: with ``J_c = [J_b  J_j]`` (base and joint
columns), internal forces ``d`` are those with ``J_b^T d = 0``, and
``M qdd + h = S^T tau + J_c^T lambda`` (eq. 2) still holds with ``lambda + d`` and
``tau - J_j^T d``. The change is scaled back where it would unload a foot below
``min(its normal force, MIN_NORMAL_N)``; with ``mu`` (the daemon passes
``friction_coefficient``, 0.6) only the least fraction of it that brings the feet's
friction need down to ``mu`` is taken: forces that fit the friction the controller
counts on stay the paper's (taken in full everywhere, the forces lost their inward lean
on flat ground too and LG-F/ID crossed the demo course 2 of 5 seeds instead of 5 of 5;
docs/planning.md). Pure numpy.
"""

from __future__ import annotations

import numpy as np

from lddaemon.control.friction import friction_need
from lddaemon.core import robot

#: [N] a foot's normal force is not lowered below this (or its own value, if smaller)
#: by the redistribution: the internal forces must not lift a foot off.
MIN_NORMAL_N = 1.0
#: Weight of a change of a foot's normal force against its tangential force: the
#: least-norm torque's share of the load between the feet is mostly kept. Measured on
#: slope_15 (LG-F/ID, lockstep seeds 0-9, docs/planning.md): 0 -> 9/10 passes, 1 and
#: 10 -> 10/10 (without the 1/f_n weights and with 0, a hind foot at the ramp's foot was
#: unloaded to MIN_NORMAL_N and lifted: 0/5, seeds 0-4).
NORMAL_WEIGHT = 1.0
#: [N] each foot's terms are divided by its normal force, at least this much: the
#: tangential force goes where the load is (on a 15 deg plane every foot then needs
#: tan 15 deg = 0.27; with equal weights the lightly loaded front feet 0.39, and
#: slope_15 passed 7/10 with NORMAL_WEIGHT 1).
WEIGHT_FLOOR_N = 2.0
#: Relative Tikhonov term on the internal forces (directions that change no tangential
#: force, e.g. feet not on one plane pressed along their normals, are left alone).
RIDGE = 1e-6
#: Singular values of J_b^T below this fraction of the largest count as zero.
RANK_TOL = 1e-9
_EYE3 = np.eye(3)


def least_tangential(Jc: np.ndarray, lam: np.ndarray, normals: np.ndarray,
                     mu: float | None = None) -> np.ndarray:
    """Internal forces ``d`` (k,) [N] to add to ``lam`` (k,) (W, stacked in leg order as
    eq. 7's), minimising the stance feet's tangential forces (module docstring); zero with fewer
    than three feet or no internal force. ``Jc`` (k, 18) the stance Jacobian of eq. 3
    (base columns first); ``normals`` (k/3, 3) unit ground normals at the stance feet, W.
    The torque that goes with ``lam + d`` is ``tau - Jc[:, 6:].T @ d``. ``mu``: if given, the
    least fraction of ``d`` with which no foot needs more than ``mu`` (none if ``lam`` already
    fits; all of it, as scaled for the normal forces, if that does not reach ``mu``)."""
    k = lam.shape[0]
    n_feet = k // 3
    if n_feet < 3:
        return np.zeros(k)
    nrm = np.asarray(normals, dtype=float).reshape(n_feet, 3)
    if mu is not None and friction_need(lam.reshape(n_feet, 3).tolist(), nrm.tolist()) <= mu:
        return np.zeros(k)  # fits: nothing to move (and no solve, most ticks)
    Jb = Jc[:, :robot.NV_BASE]  # (k, 6): d gives the trunk the wrench Jb^T d
    _, s, Vt = np.linalg.svd(Jb.T)  # Jb^T (6, k) = U S V^T
    rank = int(np.count_nonzero(s > RANK_TOL * s[0])) if s.size and s[0] > 0 else 0
    N = Vt[rank:].T  # (k, k - rank): the internal forces
    if N.shape[1] == 0:
        return np.zeros(k)
    fn = np.einsum("ij,ij->i", lam.reshape(n_feet, 3), nrm)
    # Block diagonal, one block per foot: the tangential projectors I - n n^T and the
    # weight on changing the normal forces, each over the foot's (floored) normal force.
    w = 1.0 / np.maximum(fn, WEIGHT_FLOOR_N)
    nn = nrm[:, :, None] * nrm[:, None, :]  # (n, 3, 3) outer products n n^T
    P = np.zeros((n_feet, 3, n_feet, 3))
    W = np.zeros((n_feet, 3, n_feet, 3))
    feet = np.arange(n_feet)
    P[feet, :, feet, :] = w[:, None, None] * (_EYE3 - nn)
    W[feet, :, feet, :] = (w * NORMAL_WEIGHT)[:, None, None] * nn
    P, W = P.reshape(k, k), W.reshape(k, k)
    PN = P @ N
    H = N.T @ PN + N.T @ W @ N
    H += RIDGE * max(float(np.trace(H)), 1e-12) * np.eye(H.shape[0])
    z = -np.linalg.solve(H, PN.T @ lam)
    d = N @ z
    # Scale back where a foot would be unloaded: fn_i + a dn_i >= min(fn_i, MIN_NORMAL_N).
    dn = np.einsum("ij,ij->i", d.reshape(n_feet, 3), nrm)
    a = 1.0
    for f0, df in zip(fn.tolist(), dn.tolist(), strict=True):
        floor = min(f0, MIN_NORMAL_N)
        if df < 0.0 and f0 + df < floor:
            a = min(a, max(0.0, (f0 - floor) / -df))
    if mu is not None:
        a = _least_fraction(lam, d, nrm, mu, a)
    return a * d


def _least_fraction(lam: np.ndarray, d: np.ndarray, nrm: np.ndarray, mu: float, a_max: float) -> float:
    """The least fraction of ``d`` (k,) (at most ``a_max``) with which the feet need at most
    ``mu`` (``lam`` (k,) alone needs more); ``nrm`` (k/3, 3).

    Bisection on the need of ``lam + a d``, in scalar floats (:func:`friction_need`; the same
    bits as numpy's ``lam + a * d``, whose per-call cost on these 12 numbers was most of the
    redistribution's time)."""
    lam_l, d_l, n_l = lam.tolist(), d.tolist(), nrm.tolist()

    def fits(a: float) -> bool:
        f = [x + a * dx for x, dx in zip(lam_l, d_l, strict=True)]
        return not friction_need(zip(f[0::3], f[1::3], f[2::3], strict=True), n_l) > mu  # a nan fits

    if not fits(a_max):
        return a_max
    lo, hi = 0.0, a_max
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if not fits(mid):
            lo = mid
        else:
            hi = mid
    return hi
