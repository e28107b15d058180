"""Walk every requested controller on a scenario in lockstep and tabulate the results.

    tools/netns .venv/bin/python tools/walk_report.py                 # the README's table
    tools/netns .venv/bin/python tools/walk_report.py --controllers LG-F/ID HG-PD \\
        --scenario flat --distance 2.15
    tools/netns .venv/bin/python tools/walk_report.py --controllers LG-F/ID --goal 1 1 90 --seeds 0 1 2 3 4
    tools/netns .venv/bin/python tools/walk_report.py --controllers LG-F/ID --velocity 0.06 0 0.1 20

Each run stands the robot up and walks the course with the real entry points
(sim_robot + lddaemon over udpm, lockstep; seed 0 unless ``--seeds``), straight
ahead or to a ``--goal`` / at a ``--velocity``, and reports the metrics of
lddaemon.harness.experiment.WalkMonitor. The runs are a campaign (lddaemon.harness.campaign:
forked, logged to out/walk_report.jsonl, retried once on a crash or hang, ``--resume``,
``--scheduler`` with ``--memq``). Writes out/walk_report.json and prints a Markdown table.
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
from lddaemon.harness import campaign

COLUMNS = ("controller", "scenario", "seed", "distance_m", "mean_speed_mps", "falls", "foothold_error_mm",
           "foothold_error_trunk_mm", "cycle_compute_p99_ms")
GOAL_COLUMNS = ("reached", "final_position_error_m", "final_yaw_error_deg")


def markdown_table(rows: list[dict], columns: tuple[str, ...]) -> str:
    """A Markdown table of ``rows`` (dicts) with these columns (missing values blank)."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join("" if r.get(k) is None else str(r[k]) for k in columns) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="*", default=list(CONTROLLER_NAMES))
    p.add_argument("--scenario", default="flat")
    p.add_argument("--distance", type=float, default=1.0, help="planned course length [m]")
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    p.add_argument("--seeds", nargs="*", type=int, default=[0])
    walk = p.add_mutually_exclusive_group()
    walk.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "YAW_DEG"),
                      help="walk to this pose in W [m, m, deg] instead of straight ahead")
    walk.add_argument("--velocity", nargs=4, type=float, metavar=("VX", "VY", "WZ", "S"),
                      help="walk at this velocity [m/s, m/s, rad/s] for S seconds")
    p.add_argument("--memq", action="store_true",
                   help="simulator and daemon in one process over memq:// (bit-reproducible, no netns)")
    campaign.add_arguments(p)
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "walk_report.json",
                   help="the rows; beside it the campaign log (.jsonl)")
    args = p.parse_args(argv)
    if not args.memq and os.environ.get("LDD_NETNS") != "1":
        print("run inside the private network namespace: tools/netns ... (see README)", file=sys.stderr)
        return 2
    columns = COLUMNS + (GOAL_COLUMNS if args.goal or args.velocity else ())
    walk = {"distance_m": args.distance, "speed_mps": args.speed, "goal": args.goal,
            "velocity": args.velocity}
    runs = [campaign.Run(c, args.scenario, seed, walk=walk)
            for c, seed in itertools.product(args.controllers, args.seeds)]
    # Without --memq one run at a time: udpm runs share the namespace's multicast.
    opts = dict(campaign.options(args), jobs=args.jobs if args.memq else 1)
    res = campaign.run_campaign(runs, args.out.with_suffix(".jsonl"), port_base=7900,
                                transport="memq" if args.memq else "udpm", **opts)
    rows = res.rows()
    for r in rows:
        print(json.dumps({k: r.get(k) for k in columns + ("error",) if k in r}), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=2) + "\n")
    print("\n" + markdown_table(rows, columns))
    return 0


if __name__ == "__main__":
    sys.exit(main())
