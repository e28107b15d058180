"""tools/bench_cycle.py (part of `make bench`): a short lockstep walk, measured.

A smoke test of the tool's measurement and of its ratio to computeAllTerms (issue 16);
the speed targets themselves are `make bench`'s, never a timed unit test's.
"""

from __future__ import annotations

import pytest

from .tool_module import load_tool


@pytest.fixture(scope="module")
def bench():
    return load_tool("bench_cycle")


@pytest.mark.slow
def test_a_short_lockstep_walk_is_measured_with_its_ratio_to_compute_all_terms(bench, monkeypatch):
    monkeypatch.setattr(bench, "CAT_EVERY", 50)
    r = bench._run("lockstep", 1.0, warmup=20, ticks=200)
    assert r["complete"] and r["ticks"] == 200
    assert 0.0 < r["compute_p50_ms"] <= r["compute_p99_ms"] <= r["compute_max_ms"]
    # 4 timings of computeAllTerms; the ratios are the tick's percentiles over their median
    # (rounded to 0.1, the percentiles to 1 us: 1 % covers both roundings).
    assert 0.0 < r["compute_all_terms_us"] < 1e3
    for q in ("p50", "p99"):
        expect = 1e3 * r[f"compute_{q}_ms"] / r["compute_all_terms_us"]
        assert r[f"compute_{q}_over_cat"] == pytest.approx(expect, rel=0.01)
