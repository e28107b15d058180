"""Pushes: the largest impulse on the trunk each controller survives, standing and walking.

    nice -n 10 .venv/bin/python tools/push_sweep.py            # 252 runs: 12 min on 2 loaded cores
    nice -n 10 .venv/bin/python tools/push_sweep.py --quick    # 36 runs: 3 impulses, 1 seed, 1.3 min
    .venv/bin/python tools/push_sweep.py --report              # the tables again from out/push_sweep.jsonl
    .venv/bin/python tools/push_sweep.py --doc docs/pushes.md  # ... and the committed page

Each run stands the robot up on ``flat`` and walks straight ahead, in lockstep over memq://
(:func:`lddaemon.harness.experiment.run_lockstep_walk`, bit-reproducible for a seed), with one
push on the trunk from the simulator (config/sim.yaml ``pushes`` through ``sim_overrides``: a
constant force at the trunk's centre of mass for DURATION_S, the daemon told nothing):

* **standing**: at STAND_PUSH_AT_S of simulated time, while the daemon balances (it balances
  from about 2.0 s, after the stand-up; its automatic walk of STAND_WALK_M starts about 1 s
  later, so the robot must also walk off after the push: the page gives the measured start);
* **walking**: when the trunk is WALK_PUSH_AT_M from where it was set down (truth), on a walk
  of WALK_DISTANCE_M at the daemon's speed;

forward (+x in W, the walking direction) or lateral (+y, to the robot's left), ``impulse`` N s
over DURATION_S; controllers HG-PD, LG-ID, LG-F/ID; seeds differ in sensor noise and link
jitter. The runs are a campaign (:mod:`lddaemon.harness.campaign`: forked processes on every
core, logged to ``out/push_sweep.jsonl`` as they finish, ``--resume``, a progress bar).

Survived (:func:`survival`, derived from the logged summary whenever the log is read): the push
was applied, no fall (truth: trunk or a knee on the ground, or the daemon latched FALL) until
the run ended, the run went on for at least SURVIVE_S after the push started (the walk's end
plus a second standing, or its time bound), and the daemon still controlled the robot at the
end (BALANCING, WALKING or STOPPING, not SAFE or LIMP). The table: per (controller, state,
direction) the largest impulse of the grid that every seed survived, together with every
smaller one of the grid.

Writes ``out/push_sweep.json`` (every run's row and verdict), ``out/push_sweep.md`` (the
tables) and, with ``--doc PATH``, the same page with how it was made.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

from lddaemon.core.robot import TOTAL_MASS
from lddaemon.harness import campaign
from lddaemon.harness.campaign import Run
from lddaemon.harness.experiment import AFTER_WALK_S

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = ("HG-PD", "LG-ID", "LG-F/ID")
STATES = ("standing", "walking")
DIRECTIONS = {"+x": (1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0)}  # forward, lateral (left), in W
DEFAULT_IMPULSES_N_S = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0)
QUICK_IMPULSES_N_S = (1.0, 2.0, 3.0)
DURATION_S = 0.1  # [s] the push's length: 40 servo ticks
STAND_PUSH_AT_S = 2.3  # [s] simulated: 0.3 s into balancing
STAND_WALK_M = 0.2  # [m] the automatic walk after balancing
WALK_PUSH_AT_M = 0.1  # [m] trunk distance from its start (about 1.7 s into the walk)
WALK_DISTANCE_M = 0.3  # [m] the walk, pushed a third of the way
SURVIVE_S = 2.0  # [s] simulated, at least, from the push's start to the run's end
CONTROLLING_MODES = ("BALANCING", "WALKING", "STOPPING")


def push_overrides(state: str, direction: str, impulse: float) -> dict:
    """config/sim.yaml overrides: one push of ``impulse`` [N s] along ``direction``."""
    trigger, at = ("time", STAND_PUSH_AT_S) if state == "standing" else ("distance", WALK_PUSH_AT_M)
    return {"pushes": [{"trigger": trigger, "at": at, "duration": DURATION_S,
                        "impulse_W": [impulse * u for u in DIRECTIONS[direction]]}]}


def make_runs(controllers, impulses, seeds) -> list[Run]:
    """Seed by seed (a stopped sweep leaves whole seeds), then impulse up, state, direction,
    controller."""
    runs = []
    for seed in seeds:
        for impulse in impulses:
            for state in STATES:
                for direction in DIRECTIONS:
                    for c in controllers:
                        distance = STAND_WALK_M if state == "standing" else WALK_DISTANCE_M
                        runs.append(Run(c, "flat", seed, walk={
                            "distance_m": distance,
                            "sim_overrides": push_overrides(state, direction, impulse)},
                            tags={"state": state, "direction": direction, "impulse_n_s": impulse}))
    return runs


def survival(row: dict) -> tuple[bool, str]:
    """(survived, why) of a run's flat row (see the module's docstring)."""
    if row.get("error"):
        return False, f"error: {row['error']}"
    start = (row.get("push_start_s") or [None])[0]
    if start is None:
        return False, f"no push: the run ended at {row.get('sim_time_s')} s before it was due"
    after = row["sim_time_s"] - start  # a run ends at its fall
    if row.get("falls", 0):
        seen = ("the daemon latched FALL" if "FALL" in (row.get("final_faults") or "").split(",")
                else f"the daemon, in {row.get('final_mode')}, had not latched FALL when the run "
                     "stopped at the simulator's fall")
        return False, f"fell {after:.2f} s after the push ({seen})"
    if after < SURVIVE_S - 1e-9:
        return False, f"the run ended {after:.2f} s after the push, under {SURVIVE_S:g} s"
    if row.get("final_mode") not in CONTROLLING_MODES:
        return False, f"the daemon ended in {row.get('final_mode')} ({row.get('final_faults')})"
    return True, f"went on {after:.1f} s after the push, ended {row['final_mode']}"


def judged(row: dict) -> dict:
    row["survived"], row["reason"] = survival(row)
    return row


def campaign_judge(record: dict) -> tuple[bool, str]:
    """For the progress display."""
    r = judged(campaign.flat_row(record))
    return r["survived"], r["reason"]


def rows_of(records) -> list[dict]:
    return [judged(campaign.flat_row(rec)) for rec in records]


def load_rows(log: Path) -> tuple[list[dict], list[dict]]:
    sessions, attempts = campaign.read_log(log)
    return sessions, rows_of(campaign.final_records(attempts).values())


def cells(rows: list[dict]) -> dict[tuple, dict[float, list[bool]]]:
    """(controller, state, direction) -> impulse -> survived per seed."""
    out: dict[tuple, dict[float, list[bool]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        out[(r["controller"], r["state"], r["direction"])][float(r["impulse_n_s"])].append(r["survived"])
    return out


def largest_survived(by_impulse: dict[float, list[bool]]) -> tuple[float | None, float | None]:
    """(the largest impulse survived at every seed with every smaller one of the grid, the largest
    survived at every seed at all); None where there is none."""
    steady = best = None
    broken = False
    for impulse in sorted(by_impulse):
        if all(by_impulse[impulse]):
            best = impulse
            if not broken:
                steady = impulse
        else:
            broken = True
    return steady, best


def _row(cols) -> str:
    return "| " + " | ".join(str(c) for c in cols) + " |"


def format_tables(rows: list[dict], controllers=CONTROLLERS) -> str:
    by_cell = cells(rows)
    impulses = sorted({float(r["impulse_n_s"]) for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    keys = [(s, d) for s in STATES for d in DIRECTIONS]
    top = impulses[-1] if impulses else None
    lines = [f"Largest impulse survived at every seed ({len(seeds)} seeds: {', '.join(map(str, seeds))}), "
             f"and every smaller one of the grid, [N s] (in parentheses J / m, the speed it gives the "
             f"whole {TOTAL_MASS:.2f} kg robot). `< {impulses[0] if impulses else '?'}`: not even the "
             f"smallest; `>= {top}`: the grid's largest; in square brackets a larger impulse that every "
             "seed survived above a failure.\n",
             _row(["controller", *(f"{s} {d}" for s, d in keys)]), "|" + "---|" * (len(keys) + 1)]
    for c in controllers:
        texts = []
        for s, d in keys:
            by_impulse = by_cell.get((c, s, d))
            if not by_impulse:
                texts.append("-")
                continue
            steady, best = largest_survived(by_impulse)
            text = (f"< {impulses[0]}" if steady is None else
                    f">= {steady}" if steady == top else f"{steady} ({steady / TOTAL_MASS:.2f} m/s)")
            if best is not None and best != steady:
                text += f" [{best}]"
            texts.append(text)
        lines.append(_row([c, *texts]))
    lines += ["", "Runs survived per impulse (k of n seeds):", "",
              _row(["controller", "state", "push", *(f"{j} N s" for j in impulses)]),
              "|" + "---|" * (len(impulses) + 3)]
    for c in controllers:
        for s, d in keys:
            by_impulse = by_cell.get((c, s, d), {})
            lines.append(_row([c, s, d, *(f"{sum(by_impulse[j])}/{len(by_impulse[j])}" if j in by_impulse
                                          else "-" for j in impulses)]))
    failed = defaultdict(list)
    for r in rows:
        if not r["survived"]:
            failed[(r["controller"], r["state"], r["direction"])].append(r)
    lines += ["", "The smallest impulse not survived per cell, and why (each seed):", ""]
    for c in controllers:
        for s, d in keys:
            rs = failed.get((c, s, d))
            if not rs:
                continue
            j = min(float(r["impulse_n_s"]) for r in rs)
            why = "; ".join(f"seed {r['seed']}: {r['reason']}" for r in sorted(rs, key=lambda r: r["seed"])
                            if float(r["impulse_n_s"]) == j)
            lines.append(f"- {c} {s} {d}, {j} N s: {why}")
    return "\n".join(lines) + "\n"


def timing_text(rows: list[dict]) -> str:
    """When the pushes came, measured: the standing push against the walk's start, the walking
    push's time (both from the logged summaries)."""
    walk_starts = [r["sim_time_s"] - AFTER_WALK_S - r["walk_time_s"] for r in rows
                   if r["state"] == "standing" and r.get("walk_ended") and not r.get("falls")]
    walk_push = [r["push_start_s"][0] for r in rows if r["state"] == "walking" and r.get("push_start_s")
                 and r["push_start_s"][0] is not None]
    out = []
    if walk_starts:
        out.append(f"Standing runs that walked their course: the automatic walk started "
                   f"{min(walk_starts):.2f}-{max(walk_starts):.2f} s (the push: {STAND_PUSH_AT_S} s to "
                   f"{STAND_PUSH_AT_S + DURATION_S:.1f} s).")
    if walk_push:
        out.append(f"Walking runs: the push started {min(walk_push):.2f}-{max(walk_push):.2f} s "
                   f"(trunk {WALK_PUSH_AT_M} m from its start).")
    return " ".join(out)


def write_report(rows: list[dict], sessions: list[dict], md_path: Path, controllers=CONTROLLERS,
                 doc_path: Path | None = None) -> str:
    starts = [s["session"] for s in sessions if "session" in s]
    commits = sorted({s.get("commit", "?")[:12] for s in starts})
    dirty = any(not line.startswith("??") for s in starts  # untracked files aside
                for line in (s.get("git_status_short") or "").splitlines())
    argv = " ".join(starts[-1].get("argv", [])) if starts else "?"
    ends = [s["session_end"] for s in sessions if "session_end" in s]
    walls = [r["wall_s"] for r in rows if r.get("wall_s") is not None]
    errors = [r for r in rows if r.get("error")]
    text = "# Pushes on the trunk: the largest survived per controller\n\n"
    text += format_tables(rows, controllers)
    text += (f"\n{timing_text(rows)}\n\nMade by `{argv}` at commit {', '.join(commits) or '?'}"
             + (" (with uncommitted changes)" if dirty else "")
             + f": {len(rows)} runs, {len(errors)} without a result, wall "
             f"{sum(e.get('wall_s', 0) for e in ends) / 60:.1f} min"
             + (f" (a run {sum(walls) / len(walls):.1f} s on average)" if walls else "") + ".\n")
    md_path.write_text(text)
    if doc_path is not None:
        doc_path.write_text(text + "\n" + METHOD)
    return text


METHOD = f"""## How it was measured

`tools/push_sweep.py` (its docstring has the details), generated from the campaign log by
`.venv/bin/python tools/push_sweep.py --report --doc docs/pushes.md`. Every run: flat ground,
lockstep over memq:// (simulator and daemon in one thread, bit-reproducible for a seed), the
stand-up, then one push from the simulator (config/sim.yaml `pushes`, `docs/sim_robot.md`,
"Pushes"): a constant force at the trunk's centre of mass for {DURATION_S} s, `impulse` N s in
W, forward (+x, the walking direction) or lateral (+y, to the left). The daemon is not told.

- **standing**: at {STAND_PUSH_AT_S} s simulated, while the daemon balances; its automatic walk
  of {STAND_WALK_M} m starts later (the measured start above): the robot must also walk off.
- **walking**: when the trunk is {WALK_PUSH_AT_M} m from where it was set down (truth), on a
  {WALK_DISTANCE_M} m walk.
- **survived**: the push applied, no fall (truth: trunk or a knee on the ground, or the daemon's
  FALL latch) until the run ended, at least {SURVIVE_S} s after the push (the walk's end and
  {AFTER_WALK_S} s standing), and the daemon in BALANCING, WALKING or STOPPING at the end.

Limits of the method: "standing" is a push before the walk (the lockstep walk has no way to
keep the daemon from its automatic walk), so a standing run must recover and then walk off;
only +x and +y were pushed (not backward or to the right: the crawl's leg order is not
left-right symmetric, so -y may differ); one duration ({DURATION_S} s), through the centre of
mass (no torque); flat ground only; the walking push comes at one distance, so at one phase of
the crawl per controller and seed; the grid's step is the table's resolution; the daemon's
model is the simulator's (README, "Estimates"), so the LG controllers' numbers are for a
perfect model.
"""


def grid(quick: bool, impulses=None, seeds: int | None = None) -> tuple[tuple[float, ...], range]:
    """The impulses [N s] and seeds of a sweep: the default one, ``--quick``'s, or as given."""
    impulses = tuple(impulses or (QUICK_IMPULSES_N_S if quick else DEFAULT_IMPULSES_N_S))
    return impulses, range(seeds if seeds is not None else (1 if quick else 3))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="*", default=list(CONTROLLERS), choices=CONTROLLERS)
    p.add_argument("--impulses", nargs="*", type=float, default=None,
                   help=f"[N s] (default {' '.join(map(str, DEFAULT_IMPULSES_N_S))})")
    p.add_argument("--seeds", type=int, default=None, help="seeds 0 .. N-1 (default 3)")
    p.add_argument("--quick", action="store_true",
                   help=f"impulses {' '.join(map(str, QUICK_IMPULSES_N_S))} N s, one seed")
    campaign.add_arguments(p)
    p.add_argument("--out", type=Path, default=ROOT / "out" / "push_sweep.json",
                   help="the judged rows; beside it the campaign log (.jsonl) and the tables (.md)")
    p.add_argument("--report", action="store_true", help="only re-write the tables from the campaign log")
    p.add_argument("--doc", type=Path, default=None, help="also write the page (docs/pushes.md)")
    args = p.parse_args(argv)
    impulses, seeds = grid(args.quick, args.impulses, args.seeds)
    controllers = [c for c in CONTROLLERS if c in args.controllers]
    md_path, log_path = args.out.with_suffix(".md"), args.out.with_suffix(".jsonl")

    def report(rows, sessions) -> None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
        print(write_report(rows, sessions, md_path, controllers, args.doc))

    if args.report:
        sessions, rows = load_rows(log_path)
        report(rows, sessions)
        return 0
    runs = make_runs(controllers, impulses, seeds)
    meta = {"tool": "tools/push_sweep.py", "impulses_n_s": list(impulses), "duration_s": DURATION_S,
            "stand_push_at_s": STAND_PUSH_AT_S, "walk_push_at_m": WALK_PUSH_AT_M,
            "survive_s": SURVIVE_S}
    res = campaign.run_campaign(runs, log_path, judge=campaign_judge, meta=meta, **campaign.options(args))
    sessions, _ = campaign.read_log(log_path)
    report(rows_of(res.records), sessions)
    print(res.text())
    return res.exit_code


if __name__ == "__main__":
    sys.exit(main())
