"""Walk in lockstep over a lossy or slow simulated link and tabulate what happened (issue 17 item 4).

    .venv/bin/python tools/link_sweep.py              # every condition, LG-F/ID and HG-PD, seeds 0-2
    .venv/bin/python tools/link_sweep.py --conditions cmd_loss_60 --controllers HG-PD --seeds 0 1 2 3 4

Each condition is a set of config/sim.yaml overrides of the simulated radio (``link.to_robot`` /
``link.to_host``: latency, jitter, loss; ``run_lockstep_walk(sim_overrides=...)``); every
controller walks ``--distance`` straight ahead on flat ground for each seed over memq://
(bit-reproducible for a seed; in lockstep the state's way up and the command's way down add on
the command's path, sim_robot/main.py). The runs are a campaign (lddaemon.harness.campaign:
forked, logged to out/link_sweep.jsonl, ``--resume``). Per condition and controller: runs that
walked the whole course without a fall, runs that fell, runs the daemon stopped safely (no fall,
the course not finished), the mean distance walked, and whether the daemon flagged the link
(LINK_DEGRADED / LINK_LOST in any status). Writes out/link_sweep.json and .md and prints the table.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/walk_report.py

from walk_report import markdown_table  # noqa: E402

from lddaemon.core.robot import REPO_ROOT  # noqa: E402
from lddaemon.harness import campaign  # noqa: E402

# name: config/sim.yaml overrides (both directions' latency is one-way, jitter U(0, jitter) [s]).
CONDITIONS = {
    "none": {},
    "cmd_loss_20": {"link.to_robot.loss": 0.2},
    "state_loss_20": {"link.to_host.loss": 0.2},
    "latency_20ms_jitter_5ms": {"link.to_robot.latency": 0.02, "link.to_robot.jitter": 0.005,
                                "link.to_host.latency": 0.02, "link.to_host.jitter": 0.005},
    "cmd_loss_60": {"link.to_robot.loss": 0.6},
    "state_loss_60": {"link.to_host.loss": 0.6},
}
DEFAULT_CONTROLLERS = ("LG-F/ID", "HG-PD")
DEFAULT_SEEDS = (0, 1, 2)
# [1] a course counts as walked when the trunk covered this part of it (the goal's arrival
# tolerance is 3 cm; the monitor measures from the first WALKING status).
WALKED_FRACTION = 0.9
LINK_FAULTS = ("LINK_DEGRADED", "LINK_LOST")
COLUMNS = ("condition", "controller", "runs", "walked", "fell", "stopped_safely", "mean_distance_m",
           "link_flagged", "watchdog_freezes")


def plan_runs(conditions, controllers, seeds, distance_m: float) -> list[campaign.Run]:
    return [campaign.Run(c, "flat", s, walk={"distance_m": distance_m, "sim_overrides": CONDITIONS[name]},
                         tags={"condition": name})
            for name, c, s in itertools.product(conditions, controllers, seeds)]


def outcome(row: dict) -> str:
    """How a run ended: "error", "fell", "walked" (the course, no fall) or "stopped" (safely short)."""
    if row.get("error"):
        return "error"
    if row.get("falls"):
        return "fell"
    return "walked" if row["distance_m"] >= WALKED_FRACTION * row["walk"]["distance_m"] else "stopped"


def link_flagged(row: dict) -> bool:
    return any(f in str(row.get("faults_seen", "")).split(",") for f in LINK_FAULTS)


def summarise(rows: list[dict]) -> list[dict]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["condition"], r["controller"]), []).append(r)
    out = []
    for (cond, ctl), rs in groups.items():
        ends = [outcome(r) for r in rs]
        ok = [r for r in rs if "error" not in r]
        distance = round(statistics.fmean(r["distance_m"] for r in ok), 3) if ok else None
        out.append({"condition": cond, "controller": ctl, "runs": len(rs), "walked": ends.count("walked"),
                    "fell": ends.count("fell"), "stopped_safely": ends.count("stopped"),
                    "mean_distance_m": distance,
                    "link_flagged": sum(link_flagged(r) for r in ok),
                    "watchdog_freezes": sum(r.get("watchdog_freezes", 0) for r in ok)})
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--conditions", nargs="+", choices=sorted(CONDITIONS), default=list(CONDITIONS))
    p.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS))
    p.add_argument("--seeds", nargs="+", type=int, default=list(DEFAULT_SEEDS))
    p.add_argument("--distance", type=float, default=1.0, help="course straight ahead [m]")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "link_sweep")
    campaign.add_arguments(p, jobs_default=1)
    args = p.parse_args(argv)
    runs = plan_runs(args.conditions, args.controllers, args.seeds, args.distance)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    res = campaign.run_campaign(runs, args.out.with_suffix(".jsonl"),
                                judge=lambda rec: (outcome(campaign.flat_row(rec)) != "fell", ""),
                                **campaign.options(args))
    rows = res.rows()
    table = markdown_table(summarise(rows), COLUMNS)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    args.out.with_suffix(".md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
