"""Walking on a wrong model: success and foothold error per controller (issue 17, item 5).

    nice -n 10 .venv/bin/python tools/model_error_sweep.py            # every core
    nice -n 10 .venv/bin/python tools/model_error_sweep.py --resume
    .venv/bin/python tools/model_error_sweep.py --report              # from the log only

Each run walks ``--distance`` straight ahead on ``--scenario`` (flat by default) in lockstep
with the daemon's model deliberately wrong and the simulator true
(:mod:`lddaemon.model.model_error`, drawn anew per seed): at level L every body's mass and
rotational inertia off by up to L (uniform), its COM by up to ``--com-mm`` per axis, and the
drives' rotor inertia, damping and friction estimates by up to ``--drive``; level 0 is the
true model. Default: the twelve controllers, levels 0, 10, 20, 30 %, seeds 0-4.

Pass: no fall (truth or the daemon's FALL), the walk ended by the daemon (its course done)
and at least ``PASS_FRACTION`` of the course walked. Writes, beside ``--out``
(``out/model_error_sweep.json``): the campaign log ``.jsonl`` and ``.md``: passes per
controller and level, the mean foothold error at touch-down in W and relative to the trunk
(``lddaemon/harness/experiment.py``; runs without a fall), and the failure causes.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

from lddaemon.control.controllers import CONTROLLER_NAMES
from lddaemon.harness import campaign
from lddaemon.harness.campaign import Run
from lddaemon.harness.failures import cause_counts

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_LEVELS = (0.0, 0.1, 0.2, 0.3)
#: Share of the planned course a passing walk covers (the crawl stops within a step of it).
PASS_FRACTION = 0.9


def bounds(level: float, com_m: float, drive: float) -> dict | None:
    """The ModelError bounds of one level; None (the true model) at level 0."""
    return None if level == 0.0 else {"mass": level, "com_m": com_m, "drive": drive}


def make_runs(controllers, levels, seeds, scenario="flat", distance_m=0.8, com_m=0.003,
              drive=0.5) -> list[Run]:
    """Seed by seed (whole repetitions first), then level, then controller."""
    runs = []
    for seed in seeds:
        for level in levels:
            for c in controllers:
                walk = {"distance_m": distance_m}
                error = bounds(float(level), com_m, drive)
                if error:
                    walk["model_error"] = error
                runs.append(Run(c, scenario, seed, walk=walk, tags={"level": float(level)}))
    return runs


def judge(s: dict, distance_m: float) -> tuple[bool, str]:
    if s.get("error"):
        return False, f"no result: {s['error']}"
    if s.get("falls", 0) > 0:
        return False, f"fell after {s.get('distance_m', 0):.2f} m"
    if not s.get("walk_ended") or s.get("distance_m", 0.0) < PASS_FRACTION * distance_m:
        return False, f"stalled after {s.get('distance_m', 0):.2f} m"
    return True, f"walked {s['distance_m']:.2f} m"


def campaign_judge(record: dict) -> tuple[bool, str]:
    row = campaign.flat_row(record)
    return judge(row, row["walk"]["distance_m"])


def rows_of(log: Path) -> tuple[list[dict], list[dict]]:
    sessions, attempts = campaign.read_log(log)
    rows = []
    for rec in campaign.final_records(attempts).values():
        row = campaign.flat_row(rec)
        row["passed"], row["reason"] = judge(row, row["walk"]["distance_m"])
        rows.append(row)
    return sessions, rows


def format_markdown(rows: list[dict], controllers, levels) -> str:
    cell: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        if not r.get("error"):
            cell[(r["controller"], float(r["level"]))].append(r)

    def mean(rs, key) -> str:
        xs = [r[key] for r in rs if r.get(key) is not None and r.get("falls", 0) == 0]
        return f"{sum(xs) / len(xs):.1f}" if xs else "-"

    def causes(rs) -> str:
        return cause_counts(r for r in rs if not r["passed"])

    head = "| controller | " + " | ".join(f"{100 * lv:g} %" for lv in levels) + " |"
    rule = "|---|" + "---|" * len(levels)
    out = []
    for title, text_of in (("Passes (no fall, the course walked):",
                            lambda rs: f"{sum(r['passed'] for r in rs)}/{len(rs)}" if rs else "-"),
                           ("Foothold error at touch-down in W [mm], mean over the runs without a fall:",
                            lambda rs: mean(rs, "foothold_error_mm")),
                           ("Foothold error relative to the trunk [mm]:",
                            lambda rs: mean(rs, "foothold_error_trunk_mm")),
                           ("Failure causes (lddaemon/harness/failures.py):", causes)):
        out += ["", title, "", head, rule]
        out += [f"| {c} | " + " | ".join(text_of(cell.get((c, float(lv)), [])) for lv in levels) + " |"
                for c in controllers]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="*", default=list(CONTROLLER_NAMES))
    p.add_argument("--levels", nargs="*", type=float, default=list(DEFAULT_LEVELS),
                   help="mass and inertia error bounds (fractions); 0 is the true model")
    p.add_argument("--com-mm", type=float, default=3.0, help="[mm] COM offset bound per axis")
    p.add_argument("--drive", type=float, default=0.5, help="drive estimate error bound (fraction)")
    p.add_argument("--scenario", default="flat")
    p.add_argument("--distance", type=float, default=0.8, help="[m] the course")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=0)
    campaign.add_arguments(p)
    p.add_argument("--out", type=Path, default=ROOT / "out" / "model_error_sweep.json")
    p.add_argument("--report", action="store_true", help="only re-write the table from the log")
    args = p.parse_args(argv)
    unknown = set(args.controllers) - set(CONTROLLER_NAMES)
    if unknown:
        p.error(f"unknown controllers {sorted(unknown)}; valid: {', '.join(CONTROLLER_NAMES)}")
    controllers = [c for c in CONTROLLER_NAMES if c in args.controllers]
    log_path = args.out.with_suffix(".jsonl")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not args.report:
        from lddaemon.harness.experiment import model_error_of

        try:
            for level in args.levels:
                model_error_of(bounds(level, args.com_mm / 1e3, args.drive) or {}, 0)
        except (ValueError, TypeError) as e:
            p.error(str(e))
        runs = make_runs(controllers, args.levels, range(args.first_seed, args.first_seed + args.repeats),
                         args.scenario, args.distance, args.com_mm / 1e3, args.drive)
        res = campaign.run_campaign(runs, log_path, judge=campaign_judge, meta={
            "tool": "tools/model_error_sweep.py", "levels": args.levels, "com_mm": args.com_mm,
            "drive": args.drive, "scenario": args.scenario, "distance_m": args.distance},
            **campaign.options(args))
        print(res.text())
    sessions, rows = rows_of(log_path)
    starts = [s["session"] for s in sessions if "session" in s]
    last = starts[-1] if starts else {}
    text = (f"# Walking on a wrong model (tools/model_error_sweep.py)\n\nCommit "
            f"{', '.join(sorted({s.get('commit', '?')[:12] for s in starts})) or '?'}; {len(rows)} runs; "
            f"scenario `{last.get('scenario')}`, {last.get('distance_m')} m; at each level L > 0: masses and "
            f"inertias +-L, COM +-{last.get('com_mm')} mm per axis, drive estimates "
            f"+-{100 * (last.get('drive') or 0):g} % (uniform, per seed); the simulator true.\n"
            + format_markdown(rows, controllers, args.levels))
    args.out.with_suffix(".md").write_text(text)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
