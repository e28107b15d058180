"""Reproduce the paper's Table I a) in simulation: every controller against an unperceived board.

    nice -n 10 .venv/bin/python tools/table1.py --jobs 2 --repeats 1
    nice -n 10 .venv/bin/python tools/table1.py --jobs 2 --repeats 10 --resume
    .venv/bin/python tools/table1.py --report          # only re-write out/table1.md from the JSON

Each run (controller, height, seed) stands the robot up and walks ``--distance``
on scenario ``box_3cm`` with the board's height overridden
(``features.obstacle.height``), in lockstep, through
:func:`lddaemon.harness.experiment.run_lockstep_walk`: by default simulator and daemon in
one thread over memq:// (bit-reproducible for a seed whatever the machine's
load); ``--transport udpm`` runs the real entry points in two threads over udpm
inside the private network namespace (one port per run). Repetitions differ by ``seed``
(sensor noise, link jitter). Unless ``--no-flat``, each controller also walks
the same course on flat ground per seed, for the foothold-error row. Each run
is a process of its own (forked, ``--jobs`` at a time): a crash or a hang
(``--run-timeout``) costs one run, which is recorded and retried once.

Pass (``judge``): no fall (truth: trunk or a knee on the terrain, or the daemon
latched FALL) AND at the end of the run the trunk and all four feet are beyond
the board's far edge (foot centre minus foot radius > board end, truth).
Failures: F fell; S did not fall but did not cross (walk aborted, or ended
short); X fell before any foot came near the board (the paper's X: the
controller cannot walk at all). Verdicts are re-derived from the stored
summaries whenever the JSON is loaded, so ``--report`` applies the current
``judge``. Side studies: ``--continue-after-fall`` (a run goes on after a
fall), ``--planner-set KEY=VALUE`` (config/planner.yaml overrides).

Writes ``out/table1.json`` (every run's summary plus the verdict, the git
commit and ``git status --short`` of each session) after every finished run,
and ``out/table1.md`` (the table shaped like the paper's, the foothold errors,
and the paper's values). ``--resume`` keeps the runs already in the JSON and
only does the missing (controller, height, seed) cells. Runs are ordered seed
by seed, so stopping early (``--stop-after``) leaves whole repetitions.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

from lddaemon.control.controllers import CONTROLLER_NAMES
from lddaemon.core.robot import FOOT_RADIUS
from lddaemon.core.transport import udpm_url
from sim_robot.scenarios import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = "box_3cm"
FLAT = "flat"  # height key of the flat-ground runs
DEFAULT_HEIGHTS_CM = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 6.5, 7.0)  # the paper's rows


def _board_geometry() -> tuple[float, float]:
    """x [m] of the board's near and far edge (trunk-start relative) in the scenario file."""
    f = load_scenario(SCENARIO).features["obstacle"]
    return f.x - f.length / 2, f.x + f.length / 2


#: The board's x extent [m], from config/scenarios/box_3cm.yaml (0.30 .. 0.40 today).
BOARD_START_X, BOARD_END_X = _board_geometry()
#: A fall with every foot centre this far short of the board's near edge never reached it.
NOT_REACHED_MARGIN_M = 0.05
#: The controllers, in the product's order, which is the paper's column order.
CONTROLLERS = CONTROLLER_NAMES

#: The paper's Table I a) (simulation), transcribed from the reference text, cells in
#: CONTROLLERS order. "X": cannot walk at all; None: no entry in the paper (the controller
#: had already failed at a lower height).
_P, _F, _X, _N = "P", "F", "X", None
PAPER_TABLE1A: dict[float, tuple] = {
    1.0: (_P, _P, _P, _P, _P, _P, _P, _P, _X, _X, _P, _P),
    2.0: (_P, _P, _P, _P, _P, _P, _P, _P, _X, _X, _P, _P),
    3.0: (_P, _P, _P, _P, _P, _P, _P, _P, _X, _X, _P, _P),
    4.0: (_F, _F, _P, _F, _F, _P, _P, _P, _X, _X, _P, _P),
    5.0: (_N, _N, _F, _F, _F, _F, _P, _F, _X, _X, _P, _P),
    6.0: (_N, _N, _N, _N, _N, _N, _F, _F, _X, _X, _P, _F),
    6.5: (_N, _N, _N, _N, _N, _N, _N, _N, _X, _X, _P, _F),
    7.0: (_N, _N, _N, _N, _N, _N, _N, _N, _X, _X, _F, _F),
}
#: The paper's last row, average foothold tracking in simulation [mm] (0.12 cm -> 1.2 mm).
PAPER_TRACKING_MM = (1.2, 1.1, 2.5, 2.1, 3.9, 3.4, 2.9, 2.9, None, None, 6.3, 3.9)


# ----------------------------------------------------------------------------- verdict

def judge(s: dict, board_start_x: float = BOARD_START_X, board_end_x: float = BOARD_END_X,
          foot_radius: float = FOOT_RADIUS) -> tuple[str, str]:
    """Verdict of one run's summary: ``(outcome, reason)``, outcome ``"P"``, ``"F"``, ``"S"`` or ``"X"``.

    P: no fall, the trunk and every foot (centre - radius) beyond ``board_end_x`` at the end.
    X: fell with every foot still short of the board (never reached it).
    F: fell (the simulator saw the trunk or a knee on the terrain, or the daemon latched FALL).
    S: did not fall but did not cross (the daemon aborted the walk, or it ended short).
    P is a pass; F, S and X are failures.
    """
    feet = s.get("final_feet_x_m")
    trunk = s.get("final_trunk_x_m")
    if s.get("error") or feet is None or trunk is None:
        return "F", "no result: " + str(s.get("error", "missing final positions"))
    if s.get("falls", 0) > 0:
        if max(feet) < board_start_x - NOT_REACHED_MARGIN_M:
            return "X", f"fell before reaching the board (feet x <= {max(feet):.2f} m)"
        return "F", f"fell (trunk at x = {trunk:.2f} m)"
    if trunk <= board_end_x or min(feet) - foot_radius <= board_end_x:
        return "S", (f"stopped short: trunk x = {trunk:.2f} m, rearmost foot x = {min(feet):.2f} m "
                     f"(board ends at {board_end_x:.2f} m)")
    return "P", "crossed without falling"


# ----------------------------------------------------------------------------- table

def _height_label(h: float) -> str:
    return f"{h:.1f}"


def cell_text(outcomes: list[str]) -> str:
    """"P" when every run passed; "X" / "S" when every run failed that way, "F" for other
    unanimous failures; else "<passes>/<runs>"; "" for no runs."""
    if not outcomes:
        return ""
    n_pass = sum(o == "P" for o in outcomes)
    if n_pass == len(outcomes):
        return "P"
    if n_pass == 0:
        for kind in ("X", "S"):
            if all(o == kind for o in outcomes):
                return kind
        return "F"
    return f"{n_pass}/{len(outcomes)}"


def _mean(xs: list[float]) -> float | None:
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def _fmt(x: float | None, nd: int = 1) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def _row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def format_markdown(runs: list[dict], controllers=CONTROLLERS, heights=DEFAULT_HEIGHTS_CM,
                    meta: dict | None = None) -> str:
    """The measured table in the paper's shape, the foothold-error rows and the paper's values."""
    controllers = list(controllers)
    ok = [r for r in runs if not r.get("error")]
    by_cell: dict[tuple, list[str]] = defaultdict(list)
    for r in ok:
        if r["height_cm"] != FLAT:
            by_cell[(r["controller"], float(r["height_cm"]))].append(r["outcome"])
    counts = sorted({len(v) for v in by_cell.values()})
    header = _row(["obstacle [cm]", *controllers])
    rule = "|" + "---|" * (len(controllers) + 1)
    lines = []
    if meta:
        lines.append(f"Commit {meta.get('commit', '?')} ({meta.get('sessions', 1)} sessions; their "
                     f"`git status` is in the JSON), {meta.get('runs_ok', len(ok))} runs "
                     f"(+ {meta.get('runs_error', 0)} errors), distance {meta.get('distance_m')} m, "
                     f"speed {meta.get('speed_mps')} m/s, scenario `{SCENARIO}`.\n")
    lines.append("Measured (simulation, lockstep). P: every run passed; F: no run passed (at least one "
                 "fell); S: no run fell, none crossed (the walk was aborted in front of the board); X: every "
                 "run fell before reaching the board; k/n: k of n runs passed. "
                 f"Runs per cell: {', '.join(map(str, counts)) or '-'}.\n")
    lines += [header, rule]
    for h in heights:
        cells = (cell_text(by_cell.get((c, float(h)), [])) for c in controllers)
        lines.append(_row([_height_label(h), *cells]))
    # Foothold-error rows.
    flat = defaultdict(list)
    flat_w = defaultdict(list)
    box = defaultdict(list)
    box_w = defaultdict(list)
    for r in ok:
        if r["height_cm"] == FLAT:
            if r.get("falls", 0) == 0:
                flat[r["controller"]].append(r.get("foothold_error_trunk_mm"))
                flat_w[r["controller"]].append(r.get("foothold_error_mm"))
        elif r["outcome"] == "P":
            box[r["controller"]].append(r.get("foothold_error_trunk_mm"))
            box_w[r["controller"]].append(r.get("foothold_error_mm"))

    def frow(label, d):
        return _row([label, *(_fmt(_mean(d.get(c, []))) if d.get(c) else "fail" if label.startswith("flat")
                              and any(r["controller"] == c and r["height_cm"] == FLAT for r in ok) else "-"
                              for c in controllers)])
    lines.append(frow("flat: foothold error rel. trunk [mm]", flat))
    lines.append(frow("flat: foothold error in W [mm]", flat_w))
    lines.append(frow("passed board runs: rel. trunk [mm]", box))
    lines.append(frow("passed board runs: in W [mm]", box_w))
    idx = {c: i for i, c in enumerate(CONTROLLERS)}
    lines.append(_row(["paper sim, avg. tracking [mm]",
                       *(_fmt(PAPER_TRACKING_MM[idx[c]]) if PAPER_TRACKING_MM[idx[c]] is not None
                         else "fail" for c in controllers)]))
    # The paper's table, same shape.
    lines += ["", "The paper's Table I a) (simulation, 10 repetitions each, all unanimous); "
              "X: cannot take a step; (F): no entry in the paper, failed at a lower height.\n",
              header, rule]
    for h in sorted(set(PAPER_TABLE1A) | {float(h) for h in heights}):
        paper = PAPER_TABLE1A.get(h)
        lines.append(_row([_height_label(h), *((paper[idx[c]] or "(F)") if paper else "n/a"
                                               for c in controllers)]))
    # Agreement cell by cell (P vs not-P).
    agree = total = 0
    diffs = []
    for h in heights:
        for c in controllers:
            got = by_cell.get((c, float(h)))
            paper = PAPER_TABLE1A.get(float(h))
            if not got or paper is None:
                continue
            want_pass = paper[idx[c]] == "P"
            got_text = cell_text(got)
            total += 1
            if (got_text == "P") == want_pass and "/" not in got_text:
                agree += 1
            else:
                want = paper[idx[c]] or "(F)"
                diffs.append(f"{c} {_height_label(h)} cm: measured {got_text}, paper {want}")
    lines += ["", f"Agreement with the paper (pass vs. not pass, unanimous cells): {agree} of {total} cells."]
    if diffs:
        lines += ["", "Cells that differ:", ""] + [f"- {d}" for d in diffs]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- running

def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError) as e:
        return f"git failed: {e}"


def run_one(task: dict) -> dict:
    """One walk in this (worker) process; the summary plus the task's keys and the wall time."""
    import logging
    logging.disable(logging.WARNING)  # the daemon's per-fault warnings would flood the log
    from lddaemon.harness.experiment import run_lockstep_walk

    t0 = time.monotonic()
    row = dict(task)
    try:
        scenario, overrides = (FLAT, None) if task["height_cm"] == FLAT else (
            SCENARIO, {"features.obstacle.height": task["height_cm"] / 100.0})
        s = run_lockstep_walk(task["controller"], scenario, task["course_m"], task["speed_mps"],
                              url=task["url"], seed=task["seed"], scenario_overrides=overrides,
                              stop_when_fallen=not task.get("continue_after_fall", False),
                              planner_overrides=task.get("planner_overrides") or None)
        row.update(s)
        if s.get("final_trunk_x_m") is None:  # the monitor heard nothing: no run took place
            row["error"] = "no SIM_TRUTH received"
    except Exception as e:  # recorded, the campaign goes on
        row["error"] = f"{type(e).__name__}: {e}"
    row["wall_s"] = round(time.monotonic() - t0, 2)
    return row


def _key(r: dict) -> tuple:
    return (r["controller"], str(r["height_cm"]), int(r["seed"]))


def _verdict(r: dict, board_start: float, board_end: float) -> None:
    """Set ``outcome``, ``reason`` and ``crossed`` of a run row from its summary (pure)."""
    if r["height_cm"] == FLAT:
        walked = not r.get("error") and r.get("falls") == 0
        r["outcome"], r["reason"] = ("P" if walked else "F"), "flat ground"
    else:
        r["outcome"], r["reason"] = judge(r, board_start, board_end)
    # Geometry only (fall or not): did the trunk and all feet end beyond the board?
    r["crossed"] = judge(dict(r, falls=0), board_start, board_end)[0] == "P"


def _load(path: Path) -> dict:
    """The JSON, with every verdict re-derived from the summaries by the current ``judge``."""
    doc = json.loads(path.read_text())
    board = (doc["sessions"][-1].get("board_x_m") if doc.get("sessions") else None) or (BOARD_START_X,
                                                                                         BOARD_END_X)
    for r in doc["runs"]:
        if "walk_completed" in r:  # the field's first name, in the first sessions' runs
            r["walk_ended"] = r.pop("walk_completed")
        if r.get("final_trunk_x_m") is None and not r.get("error"):  # rows of the first runner
            r["error"] = "no SIM_TRUTH received"
        _verdict(r, *board)
    return doc


def _save(path: Path, doc: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(path)


def write_report(doc: dict, md_path: Path, controllers=CONTROLLERS, heights=DEFAULT_HEIGHTS_CM) -> str:
    runs = doc["runs"]
    last = doc["sessions"][-1] if doc.get("sessions") else {}
    commits = sorted({x.get("commit", "?")[:12] for x in doc.get("sessions", [])})
    meta = {"commit": ", ".join(commits) or "?", "sessions": len(doc.get("sessions", [])),
            "runs_ok": sum(not r.get("error") for r in runs),
            "runs_error": sum(bool(r.get("error")) for r in runs),
            "distance_m": last.get("distance_m"), "speed_mps": last.get("speed_mps")}
    text = "# Table I a) reproduced in simulation\n\n" + format_markdown(runs, controllers, heights, meta)
    walls = [r["wall_s"] for r in runs if "wall_s" in r]
    if walls:
        text += (f"\nWall time per run: mean {sum(walls) / len(walls):.1f} s, max {max(walls):.1f} s "
                 f"({len(walls)} runs).\n")
    md_path.write_text(text)
    return text


def _child(task: dict, conn) -> None:
    conn.send(run_one(task))
    conn.close()
    os._exit(0)  # skip interpreter teardown (LCM and MuJoCo destructors) once the row is sent


def run_processes(queue: list[dict], jobs: int, record, t_start: float, stop_after: float | None,
                  run_timeout: float) -> None:
    """Run ``queue`` (popped from the end) in ``jobs`` forked processes, one process per run.

    A run whose process dies (a segfault in a native library) or exceeds ``run_timeout`` wall
    seconds is recorded with an ``error`` and does not take the other runs down.
    """
    import multiprocessing.connection as mpc

    # Import the heavy modules once, before forking, so that each run starts at once.
    import lddaemon.daemon.app  # noqa: F401
    import lddaemon.harness.experiment  # noqa: F401
    import lddaemon.harness.lockstep  # noqa: F401
    ctx = multiprocessing.get_context("fork")
    running: dict = {}  # reader connection -> (process, task, start time)
    while queue or running:
        while queue and len(running) < jobs and (stop_after is None
                                                 or time.monotonic() - t_start < 60 * stop_after):
            task = queue.pop()
            reader, writer = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(task, writer), daemon=True)
            proc.start()
            writer.close()
            running[reader] = (proc, task, time.monotonic())
        if not running:
            break
        ready = mpc.wait(list(running), timeout=1.0)
        for reader in ready:
            proc, task, t0 = running.pop(reader)
            try:
                row = reader.recv()
            except (EOFError, OSError):
                proc.join(5)
                row = dict(task, error=f"worker died (exit code {proc.exitcode})",
                           wall_s=round(time.monotonic() - t0, 2))
            reader.close()
            proc.join(5)
            record(row)
        now = time.monotonic()
        for reader, (proc, task, t0) in list(running.items()):
            if now - t0 > run_timeout:
                proc.kill()
                proc.join(5)
                reader.close()
                del running[reader]
                record(dict(task, error=f"timed out after {run_timeout:.0f} s", wall_s=round(now - t0, 2)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="*", default=list(CONTROLLERS))
    p.add_argument("--heights", nargs="*", type=float, default=list(DEFAULT_HEIGHTS_CM), help="[cm]")
    p.add_argument("--repeats", type=int, default=10, help="seeds first-seed .. first-seed + repeats - 1")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--no-flat", dest="flat", action="store_false",
                   help="skip the flat-ground runs (foothold-error row)")
    p.add_argument("--distance", type=float, default=0.8,
                   help="planned course [m]; the hind feet end about 0.15 m behind the trunk")
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--resume", action="store_true", help="skip cells already in the output file")
    p.add_argument("--stop-after", type=float, default=None, help="start no new run after this many minutes")
    p.add_argument("--transport", choices=("memq", "udpm"), default="memq",
                   help="memq: simulator and daemon in one thread per run, bit-reproducible whatever the "
                        "load (default); udpm: two threads over the network, inside tools/netns")
    p.add_argument("--port-base", type=int, default=7800)
    p.add_argument("--continue-after-fall", action="store_true",
                   help="do not end a run at the first fall (a knee touching the board counts as one)")
    p.add_argument("--planner-set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="config/planner.yaml overrides, e.g. swing_clearance=0.05 (a sensitivity study)")
    p.add_argument("--run-timeout", type=float, default=180.0, help="wall seconds before a run is killed")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "table1.json")
    p.add_argument("--report", action="store_true", help="only re-write the Markdown from the JSON")
    args = p.parse_args(argv)
    unknown = set(args.controllers) - set(CONTROLLERS)
    if unknown:
        p.error(f"unknown controllers {sorted(unknown)}; valid: {', '.join(CONTROLLERS)}")
    controllers = [c for c in CONTROLLERS if c in args.controllers]
    md_path = args.out.with_suffix(".md")
    if args.report:
        doc = _load(args.out)
        print(write_report(doc, md_path, controllers, args.heights))
        return 0
    if args.transport == "udpm" and os.environ.get("LDD_NETNS") != "1":
        print("udpm: run inside the private network namespace: tools/netns ... (see README)", file=sys.stderr)
        return 2

    def url(port: int) -> str:  # udpm: one port per run, no cross-talk
        return "memq://" if args.transport == "memq" else udpm_url(port)

    board_start, board_end = _board_geometry()
    from lddaemon.core.config import parse_overrides
    planner_overrides = parse_overrides(args.planner_set)
    doc = {"sessions": [], "runs": []}
    if args.resume and args.out.exists():
        doc = _load(args.out)
    done = {_key(r) for r in doc["runs"] if not r.get("error")}
    doc["runs"] = [r for r in doc["runs"] if not r.get("error")]  # failed runs are retried
    session = {"started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "commit": _git("rev-parse", "HEAD").strip(),
               "git_status_short": _git("status", "--short"), "argv": sys.argv[1:],
               "distance_m": args.distance, "speed_mps": args.speed, "scenario": SCENARIO,
               "continue_after_fall": args.continue_after_fall, "planner_overrides": planner_overrides,
               "board_x_m": [board_start, board_end], "jobs": args.jobs, "transport": args.transport,
               "pass_criterion": "no fall and, at the end, trunk x and every foot (x - foot radius) "
                                 "beyond the board's far edge (truth)"}
    doc["sessions"].append(session)
    args.out.parent.mkdir(parents=True, exist_ok=True)

    heights: list = ([FLAT] if args.flat else []) + list(args.heights)
    tasks = []
    port = args.port_base
    for seed in range(args.first_seed, args.first_seed + args.repeats):
        for h in heights:
            for c in controllers:
                t = {"controller": c, "height_cm": h, "seed": seed, "course_m": args.distance,
                     "speed_mps": args.speed, "continue_after_fall": args.continue_after_fall,
                     "planner_overrides": planner_overrides}
                if _key(t) in done:
                    continue
                t["url"] = url(port)
                port += 1
                tasks.append(t)
    print(f"{len(tasks)} runs to do ({len(done)} already done), {args.jobs} jobs", flush=True)
    session["crashed_or_timed_out"] = []
    t_start = time.monotonic()
    n_done = 0
    queue = list(reversed(tasks))  # pop() from the end: in order
    retried: set = set()

    def record(r: dict) -> None:
        nonlocal n_done
        if r.get("error") and _key(r) not in retried:  # one retry within the session
            session["crashed_or_timed_out"].append({k: r.get(k) for k in
                                                    ("controller", "height_cm", "seed", "error")})
            retried.add(_key(r))
            t = {k: r.get(k) for k in ("controller", "height_cm", "seed", "course_m", "speed_mps",
                                       "continue_after_fall", "planner_overrides")}
            t["url"] = url(args.port_base + 5000 + len(retried))
            queue.insert(0, t)
            print(f"  {r['controller']} h={r['height_cm']} seed={r['seed']}: {r['error']}; retried later",
                  flush=True)
            return
        _verdict(r, board_start, board_end)
        doc["runs"].append(r)
        n_done += 1
        _save(args.out, doc)
        print(f"[{n_done}/{len(tasks)} {time.monotonic() - t_start:6.0f} s] {r['controller']:8s} "
              f"h={r['height_cm']} seed={r['seed']}: {r['outcome']} ({r['reason']}) "
              f"d={r.get('distance_m')} m, wall {r['wall_s']} s", flush=True)

    run_processes(queue, args.jobs, record, t_start, args.stop_after, args.run_timeout)
    session["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    session["wall_s"] = round(time.monotonic() - t_start, 1)
    session["runs_done"] = n_done
    session["runs_not_started"] = len(queue)
    _save(args.out, doc)
    print(write_report(doc, md_path, controllers, args.heights))
    return 0


if __name__ == "__main__":
    sys.exit(main())
