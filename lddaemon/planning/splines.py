"""Quintic polynomial segments and C2 piecewise-quintic paths (paper IV.B, step 6).

Fifth-order splines give continuous acceleration at the joins when each
segment starts and ends with the position, velocity and acceleration of its
neighbours: the inverse dynamics controller needs ``qdd_d`` continuous.
Pure numpy; values are vectors of any dimension ``d``.
"""

from __future__ import annotations

import bisect

import numpy as np


def quintic_coefficients(p0, v0, a0, p1, v1, a1, T: float) -> np.ndarray:
    """Coefficients ``c`` (6, d) of ``p(t) = sum_k c[k] t^k`` on ``[0, T]`` [s].

    Boundary values (d,) at t = 0 (``p0, v0, a0``) and t = T (``p1, v1, a1``).
    """
    if not T > 0.0:
        raise ValueError(f"quintic duration must be > 0, got {T}")
    p0, v0, a0, p1, v1, a1 = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (p0, v0, a0, p1, v1, a1))
    T2, T3, T4, T5 = T * T, T**3, T**4, T**5
    dp = p1 - p0 - v0 * T - 0.5 * a0 * T2
    dv = v1 - v0 - a0 * T
    da = a1 - a0
    c3 = (10.0 * dp - 4.0 * dv * T + 0.5 * da * T2) / T3
    c4 = (-15.0 * dp + 7.0 * dv * T - da * T2) / T4
    c5 = (6.0 * dp - 3.0 * dv * T + 0.5 * da * T2) / T5
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5])


def eval_quintic(c: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration (d,) each of coefficients ``c`` (6, d) at local time ``t``."""
    return tuple(np.array(x) for x in quintic_values(quintic_rows(np.asarray(c)), t))


def quintic_rows(c: np.ndarray) -> tuple[tuple[float, ...], ...]:
    """Per dimension of coefficients ``c`` (6, d), the floats :func:`quintic_values` takes:
    ``c_0 .. c_5`` and the derivatives' ``k c_k`` (velocity) and ``k (k - 1) c_k``
    (acceleration), multiplied as the expressions of :func:`eval_quintic` do first
    (``2.0 * c2 * t`` is ``(2.0 * c2) * t``), so the values stay bit-identical."""
    return tuple((c0, c1, c2, c3, c4, c5, 2.0 * c2, 3.0 * c3, 4.0 * c4, 5.0 * c5,
                  2.0 * c2, 6.0 * c3, 12.0 * c4, 20.0 * c5)
                 for c0, c1, c2, c3, c4, c5 in zip(*np.asarray(c, dtype=float).tolist(), strict=True))


def quintic_values(rows: tuple, t: float) -> tuple[list, list, list]:
    """Position, velocity and acceleration (lists of d floats) at local time ``t`` of the
    quintic of ``rows`` (:func:`quintic_rows`).

    The per-tick path (the COG spline, every 10 ms): numpy's per-operation cost on
    6-vectors is larger than the arithmetic. Each value is the same sum, in the same
    order, as the elementwise array expression, so the results are bit-identical.
    """
    t2, t3, t4, t5 = t * t, t**3, t**4, t**5
    p, v, a = [], [], []
    for c0, c1, c2, c3, c4, c5, v2, v3, v4, v5, a2, a3, a4, a5 in rows:
        p.append(c0 + c1 * t + c2 * t2 + c3 * t3 + c4 * t4 + c5 * t5)
        v.append(c1 + v2 * t + v3 * t2 + v4 * t3 + v5 * t4)
        a.append(a2 + a3 * t + a4 * t2 + a5 * t3)
    return p, v, a


def smoothstep5(s):
    """Quintic blend ``S(s) = 10 s^3 - 15 s^4 + 6 s^5`` clamped to [0, 1], with S' and S''.

    ``s`` a float or an array (evaluated elementwise). S, S', S'' are
    continuous at s = 0 and s = 1 (S' = S'' = 0 there), so a piecewise
    function built from it and constants is C2. A float gives floats, without
    numpy (several calls per tick).
    """
    x = min(max(s, 0.0), 1.0) if isinstance(s, float) else np.clip(s, 0.0, 1.0)
    x2 = x * x
    return (x2 * x * (10.0 - 15.0 * x + 6.0 * x2),
            30.0 * x2 * (1.0 - x) ** 2,
            60.0 * x * (1.0 - x) * (1.0 - 2.0 * x))


class PiecewiseQuintic:
    """A path through knots ``(t_k, p_k, v_k, a_k)``, one quintic per interval.

    ``times`` (K,) strictly increasing [s]; ``positions``, ``velocities``,
    ``accelerations`` (K, d). Position, velocity and acceleration are
    continuous at every knot by construction (each knot's values are shared
    by the two segments meeting there). Outside ``[times[0], times[-1]]`` the
    path is held at the end knots (their velocities should then be zero).
    """

    def __init__(self, times, positions, velocities, accelerations):
        self.times = np.asarray(times, dtype=float)
        P = np.asarray(positions, dtype=float)
        V = np.asarray(velocities, dtype=float)
        A = np.asarray(accelerations, dtype=float)
        if np.any(np.diff(self.times) <= 0.0):
            raise ValueError(f"knot times must increase strictly, got {self.times}")
        self.dim = P.shape[1]
        self.coeffs = np.stack([
            quintic_coefficients(P[k], V[k], A[k], P[k + 1], V[k + 1], A[k + 1],
                                 self.times[k + 1] - self.times[k])
            for k in range(len(self.times) - 1)])  # (K-1, 6, d)
        self._end = (P[-1].copy(), V[-1].copy(), A[-1].copy())
        self._start = (P[0].copy(), V[0].copy(), A[0].copy())
        # The same as Python floats for values() (quintic_values).
        self._times = self.times.tolist()
        self._rows = [quintic_rows(c) for c in self.coeffs]
        self._end_values = tuple(x.tolist() for x in self._end)
        self._start_values = tuple(x.tolist() for x in self._start)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def segment_index(self, t: float) -> int:
        k = bisect.bisect_right(self._times, t) - 1  # as np.searchsorted(side="right"), cheaper
        return min(max(k, 0), len(self._rows) - 1)

    def positions(self, ts: np.ndarray) -> np.ndarray:
        """Positions (N, d) at times ``ts`` (N,) [s], vectorized; held outside the knots."""
        ts = np.clip(np.asarray(ts, dtype=float), self.times[0], self.times[-1])
        k = np.clip(np.searchsorted(self.times, ts, side="right") - 1, 0, len(self.coeffs) - 1)
        powers = (ts - self.times[k])[:, None] ** np.arange(6)
        return np.einsum("nk,nkd->nd", powers, self.coeffs[k])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a) (d,) each at time ``t`` [s]."""
        return tuple(np.array(x) for x in self.values(t))

    def values(self, t: float) -> tuple[list, list, list]:
        """:meth:`__call__` as lists of d floats (bit-identical; the per-tick path). Read
        only: outside the knots the lists are the path's own."""
        if t <= self._times[0]:
            return self._start_values
        if t >= self._times[-1]:
            return self._end_values
        k = self.segment_index(t)
        return quintic_values(self._rows[k], t - self._times[k])
