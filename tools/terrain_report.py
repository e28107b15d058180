"""Walk controllers to every scenario's goal and tabulate how many runs pass (issue 14).

    .venv/bin/python tools/terrain_report.py --memq --jobs 2   # all scenarios, LG-F/ID and HG-PD, seeds 0-4
    .venv/bin/python tools/terrain_report.py --memq --scenarios barrier blocks --seeds 0
    .venv/bin/python tools/terrain_report.py --memq --scenarios step --set features.platform.height=0.07

Each run stands the robot up on the scenario (sim_robot places it at ``start``) and sends
it to the scenario's goal (``Scenario.goal_pose``: as written, or 0.3 m beyond the last
feature) with ``run_lockstep_walk`` (lockstep; over memq:// with ``--memq``, else the two
entry points over udpm inside tools/netns), through tools/walk_report.py's runner.

A run **passes** when it did not fall, the daemon reported the goal reached and the truth
trunk ended within ``PASS_POSITION_TOL_M`` of the goal. The table, per scenario and
controller: passes out of N, the mean speed and the foothold error in W (mean over the
runs that took steps, Table I's measure, mm); every run's row (where it ended, why) is in
the JSON. Writes out/terrain_report.json and .md and prints the table; runs that fail are
reported as they are.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/walk_report.py

from walk_report import markdown_table, run_walks  # noqa: E402

from lddaemon.core import config as configlib  # noqa: E402
from lddaemon.core.robot import REPO_ROOT  # noqa: E402
from lddaemon.core.transport import udpm_url  # noqa: E402
from sim_robot.scenarios import load_scenario, scenario_names  # noqa: E402

DEFAULT_CONTROLLERS = ("LG-F/ID", "HG-PD")
DEFAULT_SEEDS = (0, 1, 2, 3, 4)
# [m] truth trunk to goal for a pass: the daemon's own arrival test is 3 cm on its estimate
# (config/daemon.yaml goal_tolerance_m); 2 cm more for the estimate's error against truth.
PASS_POSITION_TOL_M = 0.05
TABLE_COLUMNS = ("scenario", "controller", "passes", "fell", "blocked", "mean_speed_mps", "foothold_error_mm")
RUN_COLUMNS = ("scenario", "controller", "seed", "passed", "falls", "reached", "final_position_error_m",
               "final_trunk_x_m", "distance_m", "mean_speed_mps", "foothold_error_mm", "walk_reason")


def judge(row: dict) -> bool:
    """True if the run passed: no error, no fall, goal reached, truth within the tolerance."""
    return ("error" not in row and row.get("falls") == 0 and bool(row.get("reached"))
            and row.get("final_position_error_m") is not None
            and row["final_position_error_m"] <= PASS_POSITION_TOL_M)


def plan_runs(scenarios, controllers, seeds, memq: bool, overrides: dict | None = None,
              speed_mps: float = 0.08, max_sim_s: float | None = None,
              planner_overrides: dict | None = None) -> list[dict]:
    """run_lockstep_walk keyword sets: every scenario x controller x seed, to the scenario's
    goal (with ``overrides``, dotted scenario keys, applied to the scenario first;
    ``planner_overrides``, keys of config/planner.yaml, to the daemon's planner)."""
    ports = itertools.count(7950)
    runs = []
    for name, controller, seed in itertools.product(scenarios, controllers, seeds):
        goal = load_scenario(name, overrides).goal_pose
        runs.append(dict(controller=controller, scenario=name, speed_mps=speed_mps, seed=seed, goal=goal,
                         url="memq://" if memq else udpm_url(next(ports)),
                         scenario_overrides=dict(overrides) if overrides else None, max_sim_s=max_sim_s,
                         planner_overrides=dict(planner_overrides) if planner_overrides else None))
    return runs


def walk_all(runs: list[dict], jobs: int = 1, echo: bool = True) -> list[dict]:
    """Run them (walk_report.run_walks) and return one row per run: the walk's summary plus
    scenario, seed, goal, overrides and ``passed``."""
    rows = []
    for run, s in run_walks(runs, jobs):
        s = dict(s, scenario=run["scenario"], seed=run["seed"], controller=run["controller"],
                 goal=list(run["goal"]), scenario_overrides=run["scenario_overrides"],
                 planner_overrides=run.get("planner_overrides"))
        s["passed"] = judge(s)
        rows.append(s)
        if echo:
            print(json.dumps({k: s.get(k) for k in RUN_COLUMNS + ("error",) if k in s}), flush=True)
    return rows


def _mean(values) -> float | None:
    values = [v for v in values if v is not None]
    return round(statistics.fmean(values), 4) if values else None


def summarise(rows: list[dict], key=("scenario", "controller")) -> list[dict]:
    """One line per distinct ``key`` (in first-seen order): passes "k/N", the runs that fell
    and those that stopped safely in front of terrain they found no footholds on
    ("blocked"), mean speed [m/s] and mean foothold error in W [mm] over its runs (None
    where no run measured it)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in key), []).append(r)
    out = []
    for k, rs in groups.items():
        n_pass = sum(bool(r.get("passed")) for r in rs)
        fh = _mean(r.get("foothold_error_mm") for r in rs)
        out.append({**dict(zip(key, k, strict=True)), "passed": n_pass, "runs": len(rs),
                    "passes": f"{n_pass}/{len(rs)}",
                    "fell": sum(bool(r.get("falls")) for r in rs),
                    "blocked": sum(str(r.get("walk_reason", "")).startswith("blocked") for r in rs),
                    "mean_speed_mps": _mean(r.get("mean_speed_mps") for r in rs if "error" not in r),
                    "foothold_error_mm": None if fh is None else round(fh, 1)})
    return out


def write(out: Path, rows: list[dict], table: str) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=2) + "\n")
    out.with_suffix(".md").write_text(table + "\n")


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """The options terrain_report and terrain_sweep share."""
    p.add_argument("--controllers", nargs="*", default=list(DEFAULT_CONTROLLERS))
    p.add_argument("--seeds", nargs="*", type=int, default=list(DEFAULT_SEEDS))
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    p.add_argument("--max-sim-s", type=float, default=None,
                   help="cut every run after this much simulated time [s] "
                        "(default: run_lockstep_walk's bound)")
    p.add_argument("--memq", action="store_true",
                   help="simulator and daemon in one process over memq:// (bit-reproducible, no netns)")
    p.add_argument("--jobs", type=int, default=1, help="runs in parallel (with --memq)")
    p.add_argument("--planner", dest="planner_overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config/planner.yaml override for the daemon, e.g. m_s=0.02")


def check_transport(args) -> bool:
    if not args.memq and os.environ.get("LDD_NETNS") != "1":
        print("run inside the private network namespace (tools/netns ...) or pass --memq", file=sys.stderr)
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", nargs="*", default=scenario_names(), help="default: every shipped one")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override for every scenario, e.g. goal.x=0.5 or features.gap.width=0.12")
    add_run_arguments(p)
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "terrain_report.json")
    p.add_argument("--table-from", type=Path, metavar="JSON",
                   help="only tabulate the runs of an earlier report's JSON (nothing is run)")
    args = p.parse_args(argv)
    if args.table_from is not None:
        print(markdown_table(summarise(json.loads(args.table_from.read_text())), TABLE_COLUMNS))
        return 0
    if not check_transport(args):
        return 2
    overrides = configlib.parse_overrides(args.overrides)
    runs = plan_runs(args.scenarios, args.controllers, args.seeds, args.memq, overrides, args.speed,
                     args.max_sim_s, configlib.parse_overrides(args.planner_overrides))
    rows = walk_all(runs, args.jobs if args.memq else 1)
    table = markdown_table(summarise(rows), TABLE_COLUMNS)
    write(args.out, rows, table)
    print("\n" + table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
