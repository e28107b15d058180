"""tools/bench_inverse_dynamics.py (part of `make bench`) runs and reports its keys.

A smoke test of the tool, not of the control package: the inverse dynamics itself is
checked in tests/control/test_inverse_dynamics.py, its purity in tests/test_architecture.py.
"""

from __future__ import annotations

import importlib.util

from lddaemon.core import robot


def test_bench_runs_and_reports_the_expected_keys():
    path = robot.REPO_ROOT / "tools" / "bench_inverse_dynamics.py"
    spec = importlib.util.spec_from_file_location("bench_inverse_dynamics", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.run(batches=3, reps=10)["inverse_dynamics"]
    for key in ("us_3_feet", "us_4_feet", "compute_all_terms_us", "ratio"):
        assert out[key] > 0.0
