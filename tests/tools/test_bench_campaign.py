"""tools/bench_campaign.py (part of `make bench`): the fixed subset and the numbers of a tiny
campaign (two stand-ups of a second of simulated time)."""

from __future__ import annotations

import pytest

from lddaemon.harness.campaign import Run

from .tool_module import load_tool


@pytest.fixture(scope="module")
def bench():
    return load_tool("bench_campaign")


def test_the_subset_is_48_table1_runs_of_every_controller(bench):
    runs = bench.subset_runs()
    assert len(runs) == 48 and len({r.key for r in runs}) == 48
    assert {r.controller for r in runs} == set(bench.table1.CONTROLLERS)
    assert sorted({str(r.tags["height_cm"]) for r in runs}) == ["2.0", "4.0", "6.0", "flat"]
    assert bench.FULL_TABLE_RUNS == 12 * 9 * 10


def test_the_numbers_of_a_tiny_campaign(bench):
    runs = [Run("HG-PD", "flat", s, walk={"max_sim_s": 1.0}, tags={"height_cm": "flat"}) for s in (0, 1)]
    m = bench.measure(runs, log_path=None, jobs=2, progress="none")
    assert (m["runs"], m["done"], m["errors"]) == (2, 2, 0)
    assert m["runs_per_min"] == pytest.approx(60 * 2 / m["wall_s"], rel=0.01)
    assert m["full_table_estimate_min"] == pytest.approx(1080 / m["runs_per_min"], rel=0.01)
