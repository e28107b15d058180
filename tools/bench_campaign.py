"""Campaign throughput: a fixed 48-run subset of Table I a), timed, and the full table extrapolated.

    .venv/bin/python tools/bench_campaign.py      (or `make bench`, which merges it)

The subset (:func:`subset_runs`): all twelve controllers x (flat ground and the 2, 4 and 6 cm
board) x seed 0, the runs exactly as tools/table1.py makes them (0.8 m at 0.08 m/s over
memq://), run by :func:`lddaemon.harness.campaign.run_campaign` on every core of this
machine, as ``make table1`` would. It spans the table's mix of run lengths: walks that cross
(flat, 2 cm), that split (4 cm), that fall on the board (6 cm) and that fall at once (LG-PD,
LG-F).

Writes ``campaign``: ``runs`` (48), ``wall_s``, ``runs_per_min``, ``mean_run_wall_s`` (one
run's own wall time, in its process), ``jobs``, passes, errors and retries, and
``full_table_runs`` (12 controllers x (8 heights + flat) x 10 seeds = 1080) with
``full_table_estimate_min`` = full_table_runs / runs_per_min: it assumes the subset's mix of
run lengths is the table's. ``load_avg_1min`` before and after: this machine is shared, and
the numbers scale with what else runs on it.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
sys.path.insert(0, str(TOOLS))

import table1  # noqa: E402

from lddaemon.harness import campaign  # noqa: E402

SUBSET_HEIGHTS_CM = (2.0, 4.0, 6.0)  # with flat ground: 4 rows of the table's 9
SUBSET_SEEDS = (0,)
FULL_TABLE_RUNS = len(table1.CONTROLLERS) * (len(table1.DEFAULT_HEIGHTS_CM) + 1) * 10
LOG = TOOLS.parent / "out" / "bench_campaign.jsonl"


def subset_runs() -> list:
    """The 48 runs: every controller x (flat, 2, 4, 6 cm) x seed 0, as tools/table1.py makes them."""
    return table1.make_runs(table1.CONTROLLERS, SUBSET_HEIGHTS_CM, SUBSET_SEEDS, flat=True)


def measure(runs, log_path: Path | None = LOG, jobs: int | None = None, progress: str = "plain") -> dict:
    """Run ``runs`` as a campaign (not resumed) and return its throughput numbers."""
    load0 = os.getloadavg()[0]
    res = campaign.run_campaign(runs, log_path, jobs=jobs, judge=table1.campaign_judge, progress=progress,
                                stream=sys.stdout)
    walls = [r["wall_s"] for r in res.records if r.get("wall_s") is not None]
    per_min = 60.0 * res.counts.done / res.wall_s if res.wall_s > 0 else None
    return {"runs": len(runs), "done": res.counts.done, "passes": res.counts.passes,
            "errors": res.counts.errors, "retries": res.counts.retries, "executor": res.executor,
            "jobs": jobs or os.cpu_count(), "wall_s": res.wall_s,
            "runs_per_min": None if per_min is None else round(per_min, 2),
            "mean_run_wall_s": round(sum(walls) / len(walls), 2) if walls else None,
            "full_table_runs": FULL_TABLE_RUNS,
            "full_table_estimate_min": None if not per_min else round(FULL_TABLE_RUNS / per_min, 1),
            "load_avg_1min": [round(load0, 2), round(os.getloadavg()[0], 2)]}


def run() -> dict:
    runs = subset_runs()
    assert len(runs) == 48, len(runs)
    return {"campaign": {**measure(runs), "subset": "12 controllers x (flat, 2, 4, 6 cm) x seed 0, "
                                                   "tools/table1.py runs over memq://",
                         "log": str(LOG.relative_to(TOOLS.parent))}}


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
    sys.exit(0)
