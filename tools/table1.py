"""Reproduce the paper's Table I a) in simulation: every controller against an unperceived board.

    nice -n 10 .venv/bin/python tools/table1.py                     # the full table, every core
    nice -n 10 .venv/bin/python tools/table1.py --resume            # continue it
    .venv/bin/python tools/table1.py --scheduler tcp://HOST:8786    # on a Dask cluster
    .venv/bin/python tools/table1.py --report    # only re-write the table and plots from out/table1.jsonl

Each run (controller, height, seed) stands the robot up and walks ``--distance``
on scenario ``box_3cm`` with the board's height overridden
(``features.obstacle.height``), in lockstep, through
:func:`lddaemon.harness.experiment.run_lockstep_walk`: by default simulator and daemon in
one thread over memq:// (bit-reproducible for a seed whatever the machine's load);
``--transport udpm`` runs the real entry points in two threads over udpm inside the private
network namespace (one port per run). Repetitions differ by ``seed`` (sensor noise, link
jitter). Unless ``--no-flat``, each controller also walks the same course on flat ground per
seed, for the foothold-error row.

The runs are a campaign (:mod:`lddaemon.harness.campaign`): each a forked process of its
own, on every core (``--jobs``) or on a Dask cluster (``--scheduler tcp://HOST:PORT``); a
crash or a hang (``--run-timeout``) costs one run, which is logged and retried once; every
attempt is appended to ``out/table1.jsonl`` as it finishes (with the git commit and ``git
status --short`` of each session); ``--resume`` keeps the runs already there and does the
rest. Runs are ordered seed by seed, so stopping early (``--stop-after``, Ctrl-C) leaves
whole repetitions. A progress bar on a terminal, one line per run otherwise.

Pass (``judge``): no fall (truth: trunk or a knee on the terrain, or the daemon
latched FALL) AND at the end of the run the trunk and all four feet are beyond
the board's far edge (foot centre minus foot radius > board end, truth).
Failures: F fell; S did not fall but did not cross (walk aborted, or ended
short); X fell before any foot came near the board (the paper's X: the
controller cannot walk at all). Verdicts are re-derived from the logged
summaries whenever the log is read, so ``--report`` applies the current
``judge``. Side studies: ``--continue-after-fall`` (a run goes on after a
fall), ``--planner-set KEY=VALUE`` (config/planner.yaml overrides).

Writes, beside ``--out`` (``out/table1.json``: every run's row with its verdict): the log
``.jsonl``, ``.md`` (the table shaped like the paper's, the foothold errors, the paper's
values, retries and errors) and two figures, ``_pass_rate.png`` (pass rate against height
per controller, Wilson 95 % interval over the seeds) and ``_heatmap.png`` (the table).
``make table1`` is the full table, ``make table1-quick`` 4 controllers x 3 heights x 2 seeds.

``--panel b`` (``make table1-b``) is the paper's Table I b) in spirit: the paper's lower
panel is its real robot, run on "a not high quality" model; here the daemon's model is
made wrong on purpose (:mod:`lddaemon.model.model_error`, :data:`TABLE1B_MODEL_ERROR`: each
link's mass and inertia off by up to 10 %, its COM by up to 3 mm per axis, the drives'
rotor inertia, damping and friction estimates off by up to 50 %), drawn anew per seed while
the simulator stays true; heights 2, 4, 6, 7 cm, 10 seeds, counts out of 10 as in the
paper; ``out/table1_b.*``. ``--model-error KEY=VALUE`` sets other bounds for either panel.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # tools/campaign_plots.py

from lddaemon.control.controllers import CONTROLLER_NAMES  # noqa: E402
from lddaemon.core.robot import FOOT_RADIUS  # noqa: E402
from lddaemon.harness import campaign  # noqa: E402
from lddaemon.harness.campaign import Run  # noqa: E402
from lddaemon.harness.failures import cause_counts  # noqa: E402
from sim_robot.scenarios import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = "box_3cm"
FLAT = "flat"  # height key of the flat-ground runs
DEFAULT_HEIGHTS_CM = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 6.5, 7.0)  # the paper's rows
PANEL_B_HEIGHTS_CM = (2.0, 4.0, 6.0, 7.0)  # the rows of the paper's Table I b)
#: The wrong model of ``--panel b`` (lddaemon.model.model_error.ModelError bounds).
TABLE1B_MODEL_ERROR = {"mass": 0.10, "com_m": 0.003, "drive": 0.5}


def _board_geometry() -> tuple[float, float, float, float]:
    """x [m] of the board's near and far edge (trunk-start relative), and y [m] of its right
    and left end, in the scenario file."""
    f = load_scenario(SCENARIO).features["obstacle"]
    return f.x - f.length / 2, f.x + f.length / 2, f.y - f.width / 2, f.y + f.width / 2


#: The board's extent [m], from config/scenarios/box_3cm.yaml (x 0.30 .. 0.40, y -0.5 .. 0.5
#: today).
BOARD_START_X, BOARD_END_X, BOARD_RIGHT_Y, BOARD_LEFT_Y = _board_geometry()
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
          foot_radius: float = FOOT_RADIUS, board_y: tuple[float, float] = (BOARD_RIGHT_Y, BOARD_LEFT_Y)
          ) -> tuple[str, str]:
    """Verdict of one run's summary: ``(outcome, reason)``, outcome ``"P"``, ``"F"``, ``"S"`` or ``"X"``.

    P: no fall, the trunk and every foot (centre - radius) beyond ``board_end_x`` at the end,
    the trunk between the board's ends ``board_y`` (right, left) in y: a robot that pushed
    against the board's face, turned and walked round its end is not a pass (LG-ID, 7 cm, a
    wrong model, seed 8 ended at y = 0.81 m with the board's end at 0.5: session 16).
    Summaries without ``final_trunk_y_m`` (logs made before it) are judged on x alone.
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
    y = s.get("final_trunk_y_m")
    if y is not None and not board_y[0] < y < board_y[1]:
        return "S", (f"went round the board's end: trunk y = {y:.2f} m (the board spans "
                     f"{board_y[0]:.2f} .. {board_y[1]:.2f} m)")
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
                     f"`git status` is in the campaign log), {meta.get('runs_ok', len(ok))} runs "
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
    lines += ["", cause_table(ok, controllers, heights)]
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


def cause_table(runs: list[dict], controllers, heights) -> str:
    """Why the failed board runs failed (lddaemon/harness/failures.py, from the simulator's
    truth), counted per cell; runs without a cause (made before it was recorded) as "?"."""
    failed: dict[tuple, list[dict]] = defaultdict(list)
    for r in runs:
        if r["height_cm"] != FLAT and r["outcome"] != "P":
            failed[(r["controller"], float(r["height_cm"]))].append(r)
    lines = ["Failure causes of the runs that did not pass (counts; `failures.py`: tripped = a shank, "
             "the trunk or a foot against a face; landed on edge; slipped off; tipped over after landing; "
             "fell before the feature; stopped; blocked; stalled; none = walked its course but did "
             "not cross by the table's test):\n", _row(["obstacle [cm]", *controllers]),
             "|" + "---|" * (len(controllers) + 1)]
    for h in heights:
        cells = (cause_counts(failed[(c, float(h))]) for c in controllers)
        lines.append(_row([_height_label(h), *cells]))
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- runs

def make_runs(controllers, heights, seeds, course_m: float = 0.8, speed_mps: float = 0.08, flat: bool = True,
              continue_after_fall: bool = False, planner_overrides: dict | None = None,
              model_error: dict | None = None) -> list[Run]:
    """The campaign's runs, seed by seed (so a stopped campaign leaves whole repetitions),
    then height (``FLAT`` first when ``flat``), then controller in the paper's order.
    ``model_error``: the daemon's wrong model's bounds (run_lockstep_walk), drawn per seed."""
    walk = {"distance_m": course_m, "speed_mps": speed_mps, "stop_when_fallen": not continue_after_fall}
    if model_error:
        walk["model_error"] = dict(model_error)
    runs = []
    for seed in seeds:
        for h in ([FLAT] if flat else []) + [float(h) for h in heights]:
            for c in controllers:
                board = h != FLAT
                runs.append(Run(c, SCENARIO if board else FLAT, seed,
                                {"features.obstacle.height": h / 100.0} if board else None,
                                planner_overrides, walk=walk, tags={"height_cm": h}))
    return runs


def verdict(row: dict, board_start: float = BOARD_START_X, board_end: float = BOARD_END_X) -> dict:
    """Set ``outcome``, ``reason``, ``passed`` and ``crossed`` of a flat run row from its summary."""
    if row["height_cm"] == FLAT:
        walked = not row.get("error") and row.get("falls") == 0
        row["outcome"], row["reason"] = ("P" if walked else "F"), "flat ground"
    else:
        row["outcome"], row["reason"] = judge(row, board_start, board_end)
    row["passed"] = row["outcome"] == "P"
    # Geometry only (fall or not): did the trunk and all feet end beyond the board?
    row["crossed"] = judge(dict(row, falls=0), board_start, board_end)[0] == "P"
    return row


def campaign_judge(record: dict) -> tuple[bool, str]:
    """For the progress display: the verdict of one campaign record."""
    r = verdict(campaign.flat_row(record))
    return r["passed"], f"{r['outcome']}: {r['reason']}"


def rows_of(records) -> list[dict]:
    return [verdict(campaign.flat_row(rec)) for rec in records]


def load_rows(log: Path) -> tuple[list[dict], list[dict]]:
    """``(sessions, rows)`` of a campaign log: every run's standing record, judged now."""
    sessions, attempts = campaign.read_log(log)
    return sessions, rows_of(campaign.final_records(attempts).values())


# ----------------------------------------------------------------------------- reports

def write_report(rows: list[dict], sessions: list[dict], md_path: Path, controllers=CONTROLLERS,
                 heights=DEFAULT_HEIGHTS_CM) -> str:
    starts = [s["session"] for s in sessions if "session" in s]
    last = starts[-1] if starts else {}
    commits = sorted({s.get("commit", "?")[:12] for s in starts})
    meta = {"commit": ", ".join(commits) or "?", "sessions": len(starts),
            "runs_ok": sum(not r.get("error") for r in rows),
            "runs_error": sum(bool(r.get("error")) for r in rows),
            "distance_m": last.get("distance_m"), "speed_mps": last.get("speed_mps")}
    model_error = last.get("model_error")
    text = ("# Table I a) reproduced in simulation\n\n" if not model_error else
            "# Table I b) in spirit: the daemon's model wrong, the simulator true\n\n"
            f"Model error (lddaemon/model/model_error.py), drawn per seed: {model_error}.\n\n")
    text += format_markdown(rows, controllers, heights, meta)
    walls = [r["wall_s"] for r in rows if r.get("wall_s") is not None]
    if walls:
        text += (f"\nWall time per run: mean {sum(walls) / len(walls):.1f} s, max {max(walls):.1f} s "
                 f"({len(walls)} runs).\n")
    retried = [r for r in rows if (r.get("attempt") or 1) > 1]
    errors = [r for r in rows if r.get("error")]
    ends = [s["session_end"] for s in sessions if "session_end" in s]
    text += (f"\nCampaign log `{md_path.with_suffix('.jsonl').name}`: {len(starts)} sessions, wall "
             f"{sum(e.get('wall_s', 0) for e in ends) / 60:.1f} min in all; runs retried after a crash or "
             f"hang: {len(retried)}; runs without a result after the retry: {len(errors)}"
             + "".join(f"\n- {r['controller']} {r['height_cm']} cm seed {r['seed']}: {r['error']}"
                       for r in errors) + "\n")
    md_path.write_text(text)
    return text


def write_plots(rows: list[dict], out_stem: Path, controllers=CONTROLLERS, heights=DEFAULT_HEIGHTS_CM,
                subtitle: str = "") -> list[Path]:
    """``<stem>_pass_rate.png`` (pass rate against board height per controller, Wilson 95 %
    interval over the seeds) and ``<stem>_heatmap.png`` (the table, cells as in the Markdown)."""
    import campaign_plots

    board = [r for r in rows if r["height_cm"] != FLAT]
    present = [c for c in controllers if any(r["controller"] == c for r in board)]
    hs = [float(h) for h in heights if any(r["height_cm"] == float(h) for r in board)]
    panel = ("b) in spirit (the daemon's model wrong)" if any(r["walk"].get("model_error") for r in board)
             else "a)")
    title = f"Table I {panel} in simulation: the unperceived board" + (f" ({subtitle})" if subtitle else "")
    a = campaign_plots.plot_pass_rate(board, Path(f"{out_stem}_pass_rate.png"), "height_cm", groups=present,
                                      panel_of=lambda c: c.split("-")[0] + " gains", title=title,
                                      xlabel="board height [cm]")
    b = campaign_plots.plot_heatmap(board, Path(f"{out_stem}_heatmap.png"), "height_cm", hs, present,
                                    cell_text=lambda rs: cell_text([r["outcome"] for r in rs]),
                                    title=title + "\nP: all passed, F: none (fell), X: never reached "
                                                  "the board, k/n: k of n", row_label=_height_label,
                                    row_axis="board height [cm]")
    return [a, b]


def _subtitle(rows: list[dict], sessions: list[dict]) -> str:
    seeds = sorted({r["seed"] for r in rows})
    commits = sorted({s["session"].get("commit", "?")[:8] for s in sessions if "session" in s})
    return f"seeds {seeds[0]}-{seeds[-1]}, commit {', '.join(commits)}" if seeds else ""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--panel", choices=("a", "b"), default="a",
                   help="a: Table I a) (the true model); b: the daemon's model wrong (TABLE1B_MODEL_ERROR), "
                        "heights 2 4 6 7, out/table1_b.json by default")
    p.add_argument("--controllers", nargs="*", default=list(CONTROLLERS))
    p.add_argument("--heights", nargs="*", type=float, default=None,
                   help=f"[cm] (default: a {list(DEFAULT_HEIGHTS_CM)}, b {list(PANEL_B_HEIGHTS_CM)})")
    p.add_argument("--model-error", nargs="*", default=None, metavar="KEY=VALUE",
                   help="the daemon's model wrong: bounds mass=FRACTION com_m=METRES drive=FRACTION "
                        f"(default: none for a, {TABLE1B_MODEL_ERROR} for b)")
    p.add_argument("--repeats", type=int, default=10, help="seeds first-seed .. first-seed + repeats - 1")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--no-flat", dest="flat", action="store_false",
                   help="skip the flat-ground runs (foothold-error row)")
    p.add_argument("--distance", type=float, default=0.8,
                   help="planned course [m]; the hind feet end about 0.15 m behind the trunk")
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    campaign.add_arguments(p)
    p.add_argument("--stop-after", type=float, default=None, help="start no new run after this many minutes")
    p.add_argument("--transport", choices=("memq", "udpm"), default="memq",
                   help="memq: simulator and daemon in one thread per run, bit-reproducible whatever the "
                        "load (default); udpm: two threads over the network, inside tools/netns, local only")
    p.add_argument("--port-base", type=int, default=7800)
    p.add_argument("--continue-after-fall", action="store_true",
                   help="do not end a run at the first fall (a knee touching the board counts as one)")
    p.add_argument("--planner-set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="config/planner.yaml overrides, e.g. swing_clearance=0.05 (a sensitivity study)")
    p.add_argument("--out", type=Path, default=None,
                   help="the judged rows; beside it the campaign log (.jsonl), the table (.md) and the "
                        "plots (_pass_rate.png, _heatmap.png)")
    p.add_argument("--report", action="store_true",
                   help="only re-write the table and the plots from the campaign log")
    p.add_argument("--no-plots", dest="plots", action="store_false")
    args = p.parse_args(argv)
    panel_b = args.panel == "b"
    if args.heights is None:
        args.heights = list(PANEL_B_HEIGHTS_CM if panel_b else DEFAULT_HEIGHTS_CM)
    if args.out is None:
        args.out = ROOT / "out" / ("table1_b.json" if panel_b else "table1.json")
    from lddaemon.core.config import ConfigError, parse_overrides
    from lddaemon.harness.experiment import model_error_of

    try:
        model_error = (parse_overrides(args.model_error) if args.model_error is not None
                       else dict(TABLE1B_MODEL_ERROR) if panel_b else None)
        if model_error:
            model_error_of(model_error, 0)  # bad bounds fail here, not in every run
    except (ConfigError, ValueError, TypeError) as e:
        p.error(f"--model-error: {e}")
    unknown = set(args.controllers) - set(CONTROLLERS)
    if unknown:
        p.error(f"unknown controllers {sorted(unknown)}; valid: {', '.join(CONTROLLERS)}")
    controllers = [c for c in CONTROLLERS if c in args.controllers]
    md_path, log_path = args.out.with_suffix(".md"), args.out.with_suffix(".jsonl")
    stem = args.out.with_suffix("")

    def report(rows, sessions) -> None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
        print(write_report(rows, sessions, md_path, controllers, args.heights))
        if args.plots:
            for path in write_plots(rows, stem, controllers, args.heights, _subtitle(rows, sessions)):
                print(f"wrote {path}")

    if args.report:
        sessions, rows = load_rows(log_path)
        report(rows, sessions)
        return 0
    if args.transport == "udpm" and os.environ.get("LDD_NETNS") != "1":
        print("udpm: run inside the private network namespace: tools/netns ... (see README)", file=sys.stderr)
        return 2
    planner_overrides = parse_overrides(args.planner_set)
    runs = make_runs(controllers, args.heights, range(args.first_seed, args.first_seed + args.repeats),
                     args.distance, args.speed, args.flat, args.continue_after_fall, planner_overrides,
                     model_error)
    meta = {"tool": "tools/table1.py", "distance_m": args.distance, "speed_mps": args.speed,
            "scenario": SCENARIO, "continue_after_fall": args.continue_after_fall,
            "planner_overrides": planner_overrides, "model_error": model_error,
            "board_x_m": [BOARD_START_X, BOARD_END_X],
            "pass_criterion": "no fall and, at the end, trunk x and every foot (x - foot radius) "
                              "beyond the board's far edge (truth)"}
    res = campaign.run_campaign(runs, log_path, judge=campaign_judge, transport=args.transport,
                                port_base=args.port_base, meta=meta,
                                stop_after_s=None if args.stop_after is None else 60.0 * args.stop_after,
                                **campaign.options(args))
    sessions, _ = campaign.read_log(log_path)
    report(rows_of(res.records), sessions)
    print(res.text())
    return res.exit_code


if __name__ == "__main__":
    sys.exit(main())
