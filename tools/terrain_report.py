"""Walk controllers to every scenario's goal and tabulate how many runs pass (issue 14).

    .venv/bin/python tools/terrain_report.py --memq            # all scenarios, LG-F/ID and HG-PD, seeds 0-4
    .venv/bin/python tools/terrain_report.py --memq --scenarios barrier blocks --seeds 0
    .venv/bin/python tools/terrain_report.py --memq --scenarios step --set features.platform.height=0.07
    .venv/bin/python tools/terrain_report.py --compare out/old.json out/new.json   # seed by seed

Each run stands the robot up on the scenario (sim_robot places it at ``start``) and sends
it to the scenario's goal (``Scenario.goal_pose``: as written, or 0.3 m beyond the last
feature) with ``run_lockstep_walk`` (lockstep; over memq:// with ``--memq``, else the two
entry points over udpm inside tools/netns), as a campaign (lddaemon.harness.campaign: every
run forked, on every core with ``--memq`` or on a Dask cluster with ``--scheduler``, logged to
out/terrain_report.jsonl as it finishes, retried once on a crash or hang, ``--resume``).

A run **passes** when it did not fall, the daemon reported the goal reached and the truth
trunk ended within ``PASS_POSITION_TOL_M`` of the goal. The table, per scenario and
controller: passes out of N, the mean speed and the foothold error in W (mean over the
runs that took steps, Table I's measure, mm); every run's row (where it ended, why) is in
the JSON. Writes out/terrain_report.json and .md and prints the table; runs that fail are
reported as they are; a run without a result after its retry is in the log, not the table.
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

from campaign_plots import mcnemar_p, wilson_interval  # noqa: E402
from walk_report import markdown_table  # noqa: E402

from lddaemon.core import config as configlib  # noqa: E402
from lddaemon.core.robot import REPO_ROOT  # noqa: E402
from lddaemon.harness import campaign  # noqa: E402
from lddaemon.harness.campaign import Run  # noqa: E402
from lddaemon.harness.failures import cause_counts  # noqa: E402
from sim_robot.scenarios import load_scenario, scenario_names  # noqa: E402

DEFAULT_CONTROLLERS = ("LG-F/ID", "HG-PD")
DEFAULT_SEEDS = (0, 1, 2, 3, 4)
# [m] truth trunk to goal for a pass: the daemon's own arrival test is 3 cm on its estimate
# (config/daemon.yaml goal_tolerance_m); 2 cm more for the estimate's error against truth.
PASS_POSITION_TOL_M = 0.05
TABLE_COLUMNS = ("scenario", "controller", "passes", "fell", "blocked", "mean_speed_mps", "foothold_error_mm",
                 "failure_causes", "pass_rate_95ci")
COMPARE_COLUMNS = ("scenario", "controller", "seeds", "passes_old", "passes_new", "won", "lost", "p")
RUN_COLUMNS = ("scenario", "controller", "seed", "passed", "falls", "reached", "final_position_error_m",
               "final_trunk_x_m", "distance_m", "mean_speed_mps", "foothold_error_mm", "walk_reason")


def judge(row: dict) -> bool:
    """True if the run passed: no error, no fall, goal reached, truth within the tolerance."""
    return ("error" not in row and row.get("falls") == 0 and bool(row.get("reached"))
            and row.get("final_position_error_m") is not None
            and row["final_position_error_m"] <= PASS_POSITION_TOL_M)


def plan_runs(scenarios, controllers, seeds, overrides: dict | None = None, speed_mps: float = 0.08,
              max_sim_s: float | None = None, planner_overrides: dict | None = None,
              tags: dict | None = None) -> list[Run]:
    """The campaign's runs: every scenario x controller x seed, to the scenario's goal (with
    ``overrides``, dotted scenario keys, applied to the scenario first; ``planner_overrides``,
    keys of config/planner.yaml, to the daemon's planner; ``tags``: the caller's labels)."""
    runs = []
    for name, controller, seed in itertools.product(scenarios, controllers, seeds):
        goal = load_scenario(name, overrides).goal_pose
        runs.append(Run(controller, name, seed, overrides, planner_overrides, tags=dict(tags or {}),
                        walk={"speed_mps": speed_mps, "goal": list(goal), "max_sim_s": max_sim_s}))
    return runs


def outcome(row: dict) -> str:
    """A few words on how a run ended, for the progress lines."""
    if row.get("error"):
        return row["error"]
    if row.get("falls"):
        return f"fell at x = {row.get('final_trunk_x_m')} m"
    if not row.get("reached"):
        return f"goal not reached: {row.get('walk_reason') or row.get('final_mode')}"
    return f"goal reached, truth {row.get('final_position_error_m')} m from it"


def to_row(record: dict) -> dict:
    """A campaign record as a report row: the walk's summary plus scenario, seed, controller,
    goal (as sent: x, y [m], yaw [deg]), overrides, the tags, and ``passed``."""
    row = campaign.flat_row(record)
    row["goal"] = list(record["run"]["walk"]["goal"])
    row["passed"] = judge(row)
    return row


def _progress_judge(record: dict) -> tuple[bool, str]:
    row = to_row(record)
    return row["passed"], outcome(row)


def walk_all(runs: list[Run], log_path: Path | None, memq: bool = True, **options) -> list[dict]:
    """Run them as a campaign (lddaemon.harness.campaign: forked, logged to ``log_path``,
    retried once on a crash or hang, resumable; ``options``: run_campaign's) and return one
    row per run that has a result (:func:`to_row`), in the order of ``runs``."""
    res = campaign.run_campaign(runs, log_path, judge=_progress_judge, transport="memq" if memq else "udpm",
                                port_base=7950, **options)
    return [to_row(r) for r in res.records]


def _mean(values) -> float | None:
    values = [v for v in values if v is not None]
    return round(statistics.fmean(values), 4) if values else None


def summarise(rows: list[dict], key=("scenario", "controller")) -> list[dict]:
    """One line per distinct ``key`` (in first-seen order): passes "k/N", the runs that fell
    and those that stopped safely in front of terrain they found no footholds on
    ("blocked"), mean speed [m/s] and mean foothold error in W [mm] over its runs (None
    where no run measured it), and why the runs that did not pass ended (their
    ``failure`` causes, lddaemon/harness/failures.py, counted; "?" for a run without one),
    and the Wilson 95 % interval of the pass rate over its seeds ("0.57-1.00" for 5 of 5)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in key), []).append(r)
    out = []
    for k, rs in groups.items():
        n_pass = sum(bool(r.get("passed")) for r in rs)
        fh = _mean(r.get("foothold_error_mm") for r in rs)
        lo, hi = wilson_interval(n_pass, len(rs))
        out.append({**dict(zip(key, k, strict=True)), "passed": n_pass, "runs": len(rs),
                    "passes": f"{n_pass}/{len(rs)}",
                    "fell": sum(bool(r.get("falls")) for r in rs),
                    "blocked": sum(str(r.get("walk_reason", "")).startswith("blocked") for r in rs),
                    "mean_speed_mps": _mean(r.get("mean_speed_mps") for r in rs if "error" not in r),
                    "foothold_error_mm": None if fh is None else round(fh, 1),
                    "failure_causes": cause_counts(r for r in rs if not r.get("passed")),
                    "pass_rate_95ci": f"{lo:.2f}-{hi:.2f}"})
    return out


def compare(old: list[dict], new: list[dict], key=("scenario", "controller")) -> list[dict]:
    """Two reports' rows run by run (matched on ``key`` and seed; a run in one report only is
    left out): per ``key`` and over all (scenario "all"), the seeds both ran, the passes in
    each, the seeds that pass only in ``new`` ("won") and only in ``old`` ("lost"), and the
    exact McNemar ``p`` of that split (tools/campaign_plots.py). On the terrain board a
    seed's outcome flips with any change of the walk (docs/planning.md, "Seeds and
    noise"), so a difference of a few passes in 5 or 20 seeds is read against ``p``."""
    def index(rows):
        return {(*(r.get(k) for k in key), r.get("seed")): bool(r.get("passed")) for r in rows}

    a, b = index(old), index(new)
    groups: dict[tuple, list[tuple[bool, bool]]] = {}
    for k in a:  # in the old report's order
        if k in b:
            groups.setdefault(k[:-1], []).append((a[k], b[k]))
    every = [pair for pairs in groups.values() for pair in pairs]
    out = []
    for k, pairs in [*groups.items(), (("all",) + ("",) * (len(key) - 1), every)]:
        won = sum(n and not o for o, n in pairs)
        lost = sum(o and not n for o, n in pairs)
        out.append({**dict(zip(key, k, strict=True)), "seeds": len(pairs),
                    "passes_old": sum(o for o, _ in pairs), "passes_new": sum(n for _, n in pairs),
                    "won": won, "lost": lost, "p": round(mcnemar_p(won, lost), 3)})
    return out


def write(out: Path, rows: list[dict], table: str) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=2) + "\n")
    out.with_suffix(".md").write_text(table + "\n")


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """The options terrain_report and terrain_sweep share (and the campaign's)."""
    p.add_argument("--controllers", nargs="*", default=list(DEFAULT_CONTROLLERS))
    p.add_argument("--seeds", nargs="*", type=int, default=list(DEFAULT_SEEDS))
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    p.add_argument("--max-sim-s", type=float, default=None,
                   help="cut every run after this much simulated time [s] "
                        "(default: run_lockstep_walk's bound)")
    p.add_argument("--memq", action="store_true",
                   help="simulator and daemon in one process over memq:// (bit-reproducible, no netns)")
    campaign.add_arguments(p)
    p.add_argument("--planner", dest="planner_overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config/planner.yaml override for the daemon, e.g. m_s=0.02")


def check_transport(args) -> bool:
    if not args.memq and os.environ.get("LDD_NETNS") != "1":
        print("run inside the private network namespace (tools/netns ...) or pass --memq", file=sys.stderr)
        return False
    if not args.memq and args.scheduler:
        print("--scheduler runs over memq only: pass --memq", file=sys.stderr)
        return False
    return True


def campaign_options(args) -> dict:
    """run_campaign keywords from the command line: without --memq one run at a time (udpm
    runs share the namespace's multicast)."""
    return dict(campaign.options(args), jobs=args.jobs if args.memq else 1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", nargs="*", default=scenario_names(), help="default: every shipped one")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override for every scenario, e.g. goal.x=0.5 or features.gap.width=0.12")
    add_run_arguments(p)
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "terrain_report.json")
    p.add_argument("--table-from", type=Path, metavar="JSON",
                   help="only tabulate the runs of an earlier report's JSON (nothing is run)")
    p.add_argument("--compare", type=Path, nargs=2, metavar=("OLD", "NEW"),
                   help="compare two reports' JSON seed by seed (won, lost, McNemar p; nothing is run)")
    args = p.parse_args(argv)
    if args.compare is not None:
        old, new = (json.loads(path.read_text()) for path in args.compare)
        print(markdown_table(compare(old, new), COMPARE_COLUMNS))
        return 0
    if args.table_from is not None:
        print(markdown_table(summarise(json.loads(args.table_from.read_text())), TABLE_COLUMNS))
        return 0
    if not check_transport(args):
        return 2
    overrides = configlib.parse_overrides(args.overrides)
    runs = plan_runs(args.scenarios, args.controllers, args.seeds, overrides, args.speed,
                     args.max_sim_s, configlib.parse_overrides(args.planner_overrides))
    rows = walk_all(runs, args.out.with_suffix(".jsonl"), args.memq, **campaign_options(args))
    table = markdown_table(summarise(rows), TABLE_COLUMNS)
    write(args.out, rows, table)
    print("\n" + table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
