"""tools/campaign_plots.py: the Wilson interval against values computed independently, the pass
counts, and that both figures are written."""

from __future__ import annotations

import pytest

from .tool_module import load_tool

plots = load_tool("campaign_plots")

# Reference values of the Wilson score 95 % interval (z = 1.96) as commonly tabulated, 4 decimals
# (0 of 10: upper 0.2775, where the normal approximation gives the empty [0, 0]).
WILSON_TOL = 1e-4


@pytest.mark.parametrize("k, n, lo, hi", [(0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0),
                                          (5, 10, 0.2366, 0.7634), (1, 2, 0.0945, 0.9055),
                                          (7, 10, 0.3968, 0.8922)])
def test_wilson_interval(k, n, lo, hi):
    assert plots.wilson_interval(k, n) == pytest.approx((lo, hi), abs=WILSON_TOL)


def test_wilson_interval_bounds():
    assert plots.wilson_interval(0, 0) == (0.0, 1.0)
    for n in (1, 2, 5, 10, 37):
        for k in range(n + 1):
            a, b = plots.wilson_interval(k, n)
            assert 0.0 <= a <= k / n <= b <= 1.0


def test_pass_counts_and_figures(tmp_path):
    rows = [{"controller": c, "height_cm": h, "passed": p}
            for c, h, p in (("A", 1.0, True), ("A", 1.0, False), ("A", 2.0, False), ("B", 1.0, True))]
    rows += [{"controller": "A", "height_cm": "flat", "passed": True},  # not numeric: not a point
             {"controller": "B", "height_cm": 2.0, "passed": True, "error": "crashed"}]  # no result
    assert plots.pass_counts(rows, "height_cm") == {"A": {1.0: (1, 2), 2.0: (0, 1)}, "B": {1.0: (1, 1)}}
    a = plots.plot_pass_rate(rows, tmp_path / "a.png", "height_cm", groups=["A", "B"], title="t")
    b = plots.plot_heatmap(rows, tmp_path / "b.png", "height_cm", [1.0, 2.0], ["A", "B"], title="t")
    for p in (a, b):
        assert p.read_bytes()[:4] == b"\x89PNG"


def _score_test_bounds(k: int, n: int, z: float = plots.Z_95) -> tuple[float, float]:
    """Independent reference: the Wilson interval is the set of p the score test does not reject,
    (k/n - p)^2 <= z^2 p (1 - p) / n; its ends found by bisection."""
    ph = k / n

    def rejected(p: float) -> bool:
        return (ph - p) ** 2 > z * z * p * (1 - p) / n

    def edge(inside: float, outside: float) -> float:
        for _ in range(80):
            mid = (inside + outside) / 2
            inside, outside = (inside, mid) if rejected(mid) else (mid, outside)
        return inside

    return (0.0 if k == 0 else edge(ph, 0.0)), (1.0 if k == n else edge(ph, 1.0))


def test_wilson_interval_inverts_the_score_test():
    for n in (1, 3, 10, 24, 100):
        for k in range(n + 1):
            assert plots.wilson_interval(k, n) == pytest.approx(_score_test_bounds(k, n), abs=1e-9), (k, n)


@pytest.mark.parametrize("won, lost, p", [
    (0, 0, 1.0),       # nothing changed
    (5, 0, 0.0625),    # 2 / 2^5: five one-way flips are not yet 5 % evidence
    (6, 0, 0.03125),
    (3, 1, 0.625),     # 2 (1 + 4) / 16
    (2, 2, 1.0),       # capped at 1
    (1, 7, 0.0703125),  # 2 (1 + 8) / 256, symmetric in won and lost
])
def test_mcnemar_p_exact_values(won, lost, p):
    assert plots.mcnemar_p(won, lost) == pytest.approx(p, rel=1e-12)
    assert plots.mcnemar_p(lost, won) == pytest.approx(p, rel=1e-12)
