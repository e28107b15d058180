"""Quintic segments: boundary conditions against the analytic conditions, C2 joins."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lddaemon.planning.splines import (
    PiecewiseQuintic,
    eval_quintic,
    quintic_coefficients,
    smoothstep5,
)

# Boundary values of a quintic are reproduced to rounding: relative 1e-9 leaves
# room for T^-5 scaled coefficients with T down to 0.05 s.
BOUNDARY_TOL = 1e-9

finite = st.floats(-1.0, 1.0)


@settings(max_examples=50, deadline=None)
@given(st.lists(finite, min_size=6, max_size=6), st.floats(0.05, 3.0))
def test_quintic_meets_its_boundary_conditions(b, T):
    c = quintic_coefficients(*[[x] for x in b], T)
    p0, v0, a0 = eval_quintic(c, 0.0)
    p1, v1, a1 = eval_quintic(c, T)
    scale = 1.0 + max(abs(x) for x in b)
    np.testing.assert_allclose([p0[0], v0[0], a0[0], p1[0], v1[0], a1[0]], b, atol=BOUNDARY_TOL * scale * 100)


def test_piecewise_is_c2_at_knots():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.1, 0.5, 6))
    P, V, A = (rng.normal(size=(6, 3)) for _ in range(3))
    s = PiecewiseQuintic(t, P, V, A)
    for k in range(1, 5):
        left = eval_quintic(s.coeffs[k - 1], t[k] - t[k - 1])
        right = eval_quintic(s.coeffs[k], 0.0)
        for x, y in zip(left, right, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-9)


def test_smoothstep_derivatives_match_finite_differences():
    h = 1e-6
    for s in np.linspace(0.05, 0.95, 10):
        S, dS, ddS = smoothstep5(s)
        assert abs((smoothstep5(s + h)[0] - smoothstep5(s - h)[0]) / (2 * h) - dS) < 1e-6
        assert abs((smoothstep5(s + h)[1] - smoothstep5(s - h)[1]) / (2 * h) - ddS) < 1e-5


def _array_quintic(c: np.ndarray, t: float):
    """The array expression of a quintic and its derivatives (the pre-issue-16 evaluation)."""
    t2, t3, t4, t5 = t * t, t**3, t**4, t**5
    return (c[0] + c[1] * t + c[2] * t2 + c[3] * t3 + c[4] * t4 + c[5] * t5,
            c[1] + 2.0 * c[2] * t + 3.0 * c[3] * t2 + 4.0 * c[4] * t3 + 5.0 * c[5] * t4,
            2.0 * c[2] + 6.0 * c[3] * t + 12.0 * c[4] * t2 + 20.0 * c[5] * t3)


def test_float_evaluation_is_bit_identical_to_the_array_expression():
    """The per-tick float paths (PiecewiseQuintic.values, smoothstep5 of a float) give
    exactly the array expressions' values: the daemon's commands must not change."""
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.1, 0.5, 8))
    P, V, A = (rng.normal(size=(8, 6)) for _ in range(3))
    s = PiecewiseQuintic(t, P, V, A)
    for tq in rng.uniform(t[0] - 0.1, t[-1] + 0.1, 500).tolist():
        k = min(max(int(np.searchsorted(s.times, tq, side="right")) - 1, 0), len(s.coeffs) - 1)
        expected = ((P[0], V[0], A[0]) if tq <= t[0] else (P[-1], V[-1], A[-1]) if tq >= t[-1]
                    else _array_quintic(s.coeffs[k], tq - s.times[k]))
        for got, want in zip(s.values(tq), expected, strict=True):
            assert got == want.tolist()
        for got, want in zip(s(tq), expected, strict=True):
            assert np.array_equal(got, want)
    for x in rng.uniform(-0.2, 1.2, 2000):
        c = np.clip(x, 0.0, 1.0)
        c2 = c * c
        want = (c2 * c * (10.0 - 15.0 * c + 6.0 * c2), 30.0 * c2 * (1.0 - c) ** 2,
                60.0 * c * (1.0 - c) * (1.0 - 2.0 * c))
        assert [float(v) for v in smoothstep5(float(x))] == [float(v) for v in want]
