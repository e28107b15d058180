"""tools/bench_inverse_dynamics.py (part of `make bench`) runs and reports its keys.

A smoke test of the tool, not of the control package: the inverse dynamics itself is
checked in tests/control/test_inverse_dynamics.py, its purity in tests/test_architecture.py.
"""

from __future__ import annotations

from .tool_module import load_tool


def test_bench_runs_and_reports_the_expected_keys():
    bench = load_tool("bench_inverse_dynamics")
    out = bench.run(batches=3, reps=10)["inverse_dynamics"]
    for key in ("us_3_feet", "us_4_feet", "compute_all_terms_us", "ratio"):
        assert out[key] > 0.0
