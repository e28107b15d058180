"""Sweep one feature's size over a list of values and report the largest that passes 5/5 (issue 14).

    .venv/bin/python tools/terrain_sweep.py --memq                          # step, barrier and gap
    .venv/bin/python tools/terrain_sweep.py --memq --sweep gap --values 0.05 0.10 0.15 --controllers LG-F/ID

Each value is a scenario override (a dotted key, as ``run_lockstep_walk``'s
``scenario_overrides``): the step's height (``step``: ``features.platform.height``), the
barrier's height (``barrier``: ``features.barrier.height``), the gap's width (``gap``:
``features.gap.width``; the gap scenario's goal is computed from the far edge, so it moves
with the width). Every value is walked to the scenario's goal by each controller for each
seed through tools/terrain_report.py (the same campaign runner, the same pass test; the log
is out/terrain_sweep.jsonl, ``--resume`` continues it, ``--scheduler`` runs it on a cluster).
Reported per sweep and controller: passes at each value, the largest value that passed
every seed, and the largest value up to which every value passed every seed (None where none
did). Writes
out/terrain_sweep.json and .md and prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/terrain_report.py

import terrain_report
from walk_report import markdown_table  # noqa: E402

from lddaemon.core import config as configlib  # noqa: E402
from lddaemon.core.robot import REPO_ROOT  # noqa: E402

# name: (scenario, override key, default values [m])
SWEEPS = {
    "step": ("step", "features.platform.height", (0.03, 0.05, 0.07, 0.09, 0.11)),
    "barrier": ("barrier", "features.barrier.height", (0.04, 0.06, 0.08, 0.10, 0.12)),
    "gap": ("gap", "features.gap.width", (0.05, 0.10, 0.15, 0.20, 0.25)),
}
COLUMNS = ("sweep", "controller", "feature", "passes", "largest_passing", "largest_all_below")


def plan_sweep(name: str, values, args) -> list:
    """Every value x controller x seed of one sweep: terrain_report runs, tagged with the sweep,
    its key and the value."""
    scenario, key, _ = SWEEPS[name]
    runs = []
    for v in values:
        runs += terrain_report.plan_runs([scenario], args.controllers, args.seeds, {key: v}, args.speed,
                                         args.max_sim_s, configlib.parse_overrides(args.planner_overrides),
                                         tags={"sweep": name, "feature": key, "value": v})
    return runs


def findings(rows: list[dict]) -> list[dict]:
    """Per (sweep, controller): passes per value ("0.05: 5/5, ..."), the largest value whose
    every run passed, and the largest value with every value up to it passing every run."""
    out = []
    # (A row's "key" is its run's campaign key, one per run: the tag is "feature".)
    for s in terrain_report.summarise(rows, key=("sweep", "controller", "feature", "value")):
        line = next((o for o in out if (o["sweep"], o["controller"]) == (s["sweep"], s["controller"])), None)
        if line is None:
            line = {"sweep": s["sweep"], "controller": s["controller"], "feature": s["feature"],
                    "values": []}
            out.append(line)
        line["values"].append((s["value"], s["passed"], s["runs"]))
    for line in out:
        vals = sorted(line["values"])
        ok = [v for v, k, n in vals if k == n]
        line["largest_passing"] = max(ok, default=None)
        below = None
        for v, k, n in vals:
            if k != n:
                break
            below = v
        line["largest_all_below"] = below
        line["passes"] = ", ".join(f"{v:g}: {k}/{n}" for v, k, n in vals)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sweep", nargs="*", choices=sorted(SWEEPS), default=list(SWEEPS))
    p.add_argument("--values", nargs="*", type=float, default=None,
                   help="values [m] to try (default: each sweep's own list)")
    terrain_report.add_run_arguments(p)
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "terrain_sweep.json")
    args = p.parse_args(argv)
    if not terrain_report.check_transport(args):
        return 2
    runs = [r for name in args.sweep for r in plan_sweep(name, args.values or SWEEPS[name][2], args)]
    rows = terrain_report.walk_all(runs, args.out.with_suffix(".jsonl"), args.memq,
                                   **terrain_report.campaign_options(args))
    found = findings(rows)
    table = markdown_table(found, COLUMNS)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"findings": found, "runs": rows}, indent=2) + "\n")
    args.out.with_suffix(".md").write_text(table + "\n")
    print("\n" + table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
