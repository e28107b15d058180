"""Walk in lockstep over a lossy or slow simulated link and tabulate what happened (issue 17 item 4).

    .venv/bin/python tools/link_sweep.py              # every condition, LG-F/ID and HG-PD, seeds 0-2
    .venv/bin/python tools/link_sweep.py --onset 1    # the link changes after 1 s of walking
    .venv/bin/python tools/link_sweep.py --conditions cmd_loss_60 --controllers HG-PD --seeds 0 1 2 3 4
    .venv/bin/python tools/link_sweep.py --conditions state_outage --for 0.3 --seeds 0 \
        --onset 1.0 1.13 1.26 1.39 1.52 1.65 1.78 1.91    # every state lost for 0.3 s, 8 gait phases

Each condition is a set of config/sim.yaml overrides of the simulated radio (``link.to_robot`` /
``link.to_host``: latency, jitter, loss); every controller walks ``--distance`` straight ahead
on flat ground for each seed over memq:// (bit-reproducible for a seed; in lockstep the
state's way up and the command's way down add on the command's path, sim_robot/main.py).
Without ``--onset`` the link is so from the start (stand-up included:
``run_lockstep_walk(sim_overrides=...)``, the run ends 1 s after the walk ends or at a fall);
with ``--onset S [S ...]`` it changes once the robot has walked S seconds (a run per onset and
seed) and the run goes on for ``--run`` seconds after that; with ``--for L`` the link is the
configured one again L seconds after the onset (``state_outage``: a stall of the robot's
states; ``lddaemon.harness.experiment.link_change_walk``); ``estop`` keeps the link and sends
an operator ESTOP at the onset. The runs are a
campaign (lddaemon.harness.campaign: forked, logged to OUT.jsonl, ``--resume``). Per condition
and controller: runs that walked the course (from the start) or were still walking at the end
(``--onset``) without a fall; runs that fell; runs that ended short without a fall, the daemon
having stopped the walk ("stopped") or still walking at the time bound ("unfinished"); the mean
distance walked (after the onset with ``--onset``); the runs in which the daemon flagged the
link (LINK_DEGRADED / LINK_LOST in any status) and, with ``--onset``, the mean time from the
onset to the flag and to the end of walking, and the mean and largest trunk tilt after it
(the truth's max(|roll|, |pitch|)). Writes OUT.json and OUT.md and prints the table.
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
from lddaemon.daemon.supervisor import LINK_FAULTS, Fault, Mode  # noqa: E402
from lddaemon.harness import campaign  # noqa: E402
from lddaemon.harness.experiment import WALKING_MODES  # noqa: E402

# name: config/sim.yaml overrides (both directions' latency is one-way, jitter U(0, jitter) [s]).
CONDITIONS = {
    "none": {},
    "cmd_loss_20": {"link.to_robot.loss": 0.2},
    "state_loss_20": {"link.to_host.loss": 0.2},
    "latency_20ms_jitter_5ms": {"link.to_robot.latency": 0.02, "link.to_robot.jitter": 0.005,
                                "link.to_host.latency": 0.02, "link.to_host.jitter": 0.005},
    "cmd_loss_60": {"link.to_robot.loss": 0.6},
    "state_loss_60": {"link.to_host.loss": 0.6},
    "state_outage": {"link.to_host.loss": 0.999999},  # every state lost (1.0 is refused), with --for
    "estop": {},  # the link as configured, an operator ESTOP at the onset (OPERATOR)
}
OPERATOR = {"estop": "ESTOP"}  # condition -> operator command sent at the onset
DEFAULT_CONTROLLERS = ("LG-F/ID", "HG-PD")
DEFAULT_SEEDS = (0, 1, 2)
# [1] a course counts as walked when the trunk covered this part of it (the goal's arrival
# tolerance is 3 cm; the monitor measures from the first WALKING status).
WALKED_FRACTION = 0.9
LINK_FAULT_NAMES = tuple(f.name for f in Fault if f & LINK_FAULTS)
WALKING_MODE_NAMES = tuple(Mode(m).name for m in WALKING_MODES)
COLUMNS = ("condition", "controller", "runs", "walked", "fell", "stopped", "unfinished", "mean_distance_m",
           "link_flagged", "mean_flag_after_s", "mean_stop_after_s", "watchdog_freezes",
           "mean_max_tilt_deg", "max_tilt_deg")


def plan_runs(conditions, controllers, seeds, distance_m: float, onsets: list[float] | None = None,
              run_s: float = 6.0, change_s: float | None = None) -> list[campaign.Run]:
    """The runs; ``onsets`` [s]: a run per onset of a link that changes while walking, for
    ``run_s`` after it, back to the configured link after ``change_s`` (None: for good); tags."""
    def tags(name, onset):
        if onset is None:
            return {"condition": name}
        label = name if change_s is None else f"{name} for {change_s:g} s"
        return {"condition": label, "onset_s": onset, "run_s": run_s, "change_s": change_s,
                "operator": OPERATOR.get(name)}
    return [campaign.Run(c, "flat", s, walk={"distance_m": distance_m, "sim_overrides": CONDITIONS[name]},
                         tags=tags(name, onset))
            for name, c, onset, s in itertools.product(conditions, controllers, onsets or [None], seeds)]


def walk_then_degrade(spec, url: str) -> dict:
    """campaign work for a run tagged with ``onset_s``: link_change_walk (memq:// only)."""
    from lddaemon.harness.experiment import link_change_walk

    walk, tags = spec["walk"], spec["tags"]
    try:
        s = link_change_walk(spec["controller"], walk["sim_overrides"], seed=spec["seed"],
                             onset_s=tags["onset_s"], run_s=tags["run_s"], distance_m=walk["distance_m"],
                             change_s=tags.get("change_s"), operator=tags.get("operator"))
    except Exception as e:  # noqa: BLE001 - a run's failure is a result of the campaign
        return {"summary": None, "error": f"{type(e).__name__}: {e}"}
    return {"summary": s, "error": None}


def outcome(row: dict) -> str:
    """How a run ended: "error", "fell", "walked" (the course, or still walking at the end of a
    run with an onset; no fall), "stopped" (the daemon ended the walk short, no fall) or
    "unfinished" (still walking, short of the course, at the time bound)."""
    if row.get("error"):
        return "error"
    if row.get("falls"):
        return "fell"
    if "walking_at_end" in row:
        return "walked" if row["walking_at_end"] else "stopped"
    if row["distance_m"] >= WALKED_FRACTION * row["walk"]["distance_m"]:
        return "walked"
    return "unfinished" if row.get("final_mode") in WALKING_MODE_NAMES else "stopped"



def link_flagged(row: dict) -> bool:
    return any(f in str(row.get("faults_seen", "")).split(",") for f in LINK_FAULT_NAMES)


def _mean(values) -> float | None:
    values = [v for v in values if v is not None]
    return round(statistics.fmean(values), 3) if values else None


def summarise(rows: list[dict]) -> list[dict]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["condition"], r["controller"]), []).append(r)
    out = []
    for (cond, ctl), rs in groups.items():
        ends = [outcome(r) for r in rs]
        ok = [r for r in rs if "error" not in r]
        out.append({"condition": cond, "controller": ctl, "runs": len(rs), "walked": ends.count("walked"),
                    "fell": ends.count("fell"), "stopped": ends.count("stopped"),
                    "unfinished": ends.count("unfinished"),
                    "mean_distance_m": _mean(r.get("distance_after_onset_m", r["distance_m"]) for r in ok),
                    "link_flagged": sum(link_flagged(r) for r in ok),
                    "mean_flag_after_s": _mean(r.get("link_fault_after_s") for r in ok),
                    "mean_stop_after_s": _mean(r.get("stopped_walking_after_s") for r in ok),
                    "watchdog_freezes": sum(r.get("watchdog_freezes", 0) for r in ok),
                    "mean_max_tilt_deg": _mean(r.get("max_tilt_after_onset_deg") for r in ok),
                    "max_tilt_deg": max((r["max_tilt_after_onset_deg"] for r in ok
                                         if r.get("max_tilt_after_onset_deg") is not None), default=None)})
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--conditions", nargs="+", choices=sorted(CONDITIONS), default=list(CONDITIONS))
    p.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS))
    p.add_argument("--seeds", nargs="+", type=int, default=list(DEFAULT_SEEDS))
    p.add_argument("--distance", type=float, default=None,
                   help="course straight ahead [m] (default 1, with --onset 2)")
    p.add_argument("--onset", type=float, nargs="+", default=None, metavar="S",
                   help="the link changes after S seconds of walking, a run per S (default: from the start)")
    p.add_argument("--run", type=float, default=6.0, metavar="S", help="with --onset: seconds after it")
    p.add_argument("--for", dest="change_s", type=float, default=None, metavar="L",
                   help="with --onset: the configured link again L seconds after it (an outage)")
    p.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "link_sweep")
    campaign.add_arguments(p, jobs_default=1)
    args = p.parse_args(argv)
    distance = args.distance or (1.0 if args.onset is None else 2.0)
    if args.change_s is not None and args.onset is None:
        p.error("--for needs --onset")
    runs = plan_runs(args.conditions, args.controllers, args.seeds, distance, args.onset, args.run,
                     args.change_s)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.onset is not None:
        campaign.prepare()  # the imports, once before the forks (run_campaign does it for its own work)
    res = campaign.run_campaign(runs, args.out.with_suffix(".jsonl"),
                                judge=lambda rec: (outcome(campaign.flat_row(rec)) != "fell", ""),
                                work=None if args.onset is None else walk_then_degrade,
                                **campaign.options(args))
    rows = res.rows()
    table = markdown_table(summarise(rows), COLUMNS)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    args.out.with_suffix(".md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
