"""Walk every requested controller on a scenario in lockstep and tabulate the results.

    tools/netns .venv/bin/python tools/walk_report.py                 # the README's table
    tools/netns .venv/bin/python tools/walk_report.py --controllers LG-F/ID HG-PD \\
        --scenario flat --distance 2.15

Each run stands the robot up and walks the course with the real entry points
(sim_robot + lddaemon over udpm, lockstep, seed 0) and reports the metrics of
lddaemon.harness.experiment.WalkMonitor. Writes out/walk_report.json and prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from pathlib import Path

from lddaemon.control.controllers import CONTROLLER_NAMES
from lddaemon.core.robot import REPO_ROOT
from lddaemon.core.transport import udpm_url
from lddaemon.harness.experiment import run_lockstep_walk

COLUMNS = ("controller", "scenario", "distance_m", "mean_speed_mps", "falls", "foothold_error_mm",
           "foothold_error_trunk_mm", "cycle_compute_p99_ms")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="*", default=list(CONTROLLER_NAMES))
    p.add_argument("--scenario", default="flat")
    p.add_argument("--distance", type=float, default=1.0, help="planned course length [m]")
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "walk_report.json")
    args = p.parse_args(argv)
    if os.environ.get("LDD_NETNS") != "1":
        print("run inside the private network namespace: tools/netns ... (see README)", file=sys.stderr)
        return 2
    ports = itertools.count(7900)
    rows = []
    for controller in args.controllers:
        url = udpm_url(next(ports))
        s = run_lockstep_walk(controller, args.scenario, args.distance, args.speed, url=url)
        s["scenario"] = args.scenario
        rows.append(s)
        print(json.dumps({k: s[k] for k in COLUMNS}), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")
    print("\n| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
    for s in rows:
        print("| " + " | ".join(str(s[k]) for k in COLUMNS) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
