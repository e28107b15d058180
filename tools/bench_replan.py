"""Replanning time: how long one plan of the next pairs takes.

The daemon replans at every lift-off (lddaemon/daemon/walking.py), in its planner
process beside the loop (lddaemon/daemon/planner_process.py), started REPLAN_LEAD_S
(30 ms) ahead of the lift-off. This walks the robot in lockstep over memq:// (sim and
daemon in one process, as the tests do) to a goal that needs a turn, on flat ground
and on the perceived rocks (height map: foothold search and terrain profiles), and
times every replanning: the CPU time (``time.thread_time``) of the planner call where
it runs (``Walker.replan_times_ms``; its wall time would count whatever else shares
the core).

    .venv/bin/python tools/bench_replan.py      (or `make bench`, which merges it)

Writes ``replan``: ``p50_ms``, ``p99_ms``, ``max_ms`` over all replannings of
both walks, ``count``, and the same per scenario; ``period_ms`` is the tick
budget they share with the rest of the tick.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from lddaemon.daemon.config import load_configs
from lddaemon.harness.experiment import goal_walk_in_process

WALKS = (("flat", (1.0, 1.0, 90.0)), ("rocks", (1.2, 0.0, 0.0)))
MAX_SIM_S = 60.0


def replan_times(scenario: str, goal) -> list[float]:
    cfgs = load_configs("daemon", {"behaviour.auto_walk": False})
    daemon, _ = goal_walk_in_process(cfgs, scenario, goal, seed=0, max_sim_s=MAX_SIM_S)
    return list(daemon.walker.replan_times_ms)


def stats(times: list[float]) -> dict:
    a = np.asarray(times)
    return {"p50_ms": round(float(np.percentile(a, 50)), 3), "p99_ms": round(float(np.percentile(a, 99)), 3),
            "max_ms": round(float(a.max()), 3), "count": int(a.size)}


def run() -> dict:
    per, every = {}, []
    for scenario, goal in WALKS:
        times = replan_times(scenario, goal)
        per[scenario] = stats(times)
        every += times
    period_ms = 1e3 * load_configs("daemon").daemon.period_s
    return {"replan": {**stats(every), "period_ms": period_ms, "scenarios": per}}


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
    sys.exit(0)
