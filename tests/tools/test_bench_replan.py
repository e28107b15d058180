"""tools/bench_replan.py (part of `make bench`): its statistics and a short timed walk.

A smoke test of the tool: replanning itself is tested in tests/planning and tests/test_walking.py.
"""

from __future__ import annotations

import pytest

from .tool_module import load_tool


@pytest.fixture(scope="module")
def bench():
    return load_tool("bench_replan")


def test_stats_keys_and_order(bench):
    s = bench.stats([5.0, 1.0, 3.0, 2.0, 4.0])
    assert s["p50_ms"] == 3.0 and s["max_ms"] == 5.0 and s["count"] == 5
    assert s["p50_ms"] <= s["p99_ms"] <= s["max_ms"]


@pytest.mark.slow
def test_a_walk_is_timed_at_every_lift_off(bench):
    times = bench.replan_times("flat", (0.3, 0.0, 0.0))
    assert len(times) >= 8 and all(t > 0.0 for t in times)  # one per lift-off, and the start
