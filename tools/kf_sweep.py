"""The force gain's role, measured: Table I's board at several k_F (issue 15, item 3).

    nice -n 10 .venv/bin/python tools/kf_sweep.py             # the full sweep, every core
    nice -n 10 .venv/bin/python tools/kf_sweep.py --resume    # continue it
    .venv/bin/python tools/kf_sweep.py --report               # re-write the table and plot from the log

Each run is a Table I a) run (``tools/table1.py``: scenario ``box_3cm``, the unperceived
board's height overridden, the same pass test ``table1.judge``) with the controller's k_F
(eq. 9, config/controller.yaml ``k_F``) overridden; default grid: LG-F/ID and MG-F/ID, boards
of 4, 5, 6, 6.5 cm, k_F 0, 0.05, 0.1, 0.2, 0.5, seeds 0-9 (400 runs). Besides pass or fail,
every run measures what the first unexpected contact did (``lddaemon/harness/impacts.py``,
truth at 400 Hz): the peak force of the terrain on the leg that met the board and the trunk's
peak |pitch rate| within 0.3 s after it (that window takes in a fall that starts in it).

Writes, beside ``--out`` (``out/kf_sweep.json``, every run's row with its verdict): the
campaign log ``.jsonl``, ``.md`` (passes per cell and k_F, the mean peaks, the failure causes)
and ``_pass_rate.png`` (pass rate against k_F per controller and height, Wilson 95 %).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # table1.py, campaign_plots.py

import table1  # noqa: E402

from lddaemon.core import robot  # noqa: E402
from lddaemon.harness import campaign  # noqa: E402
from lddaemon.harness.failures import cause_counts  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONTROLLERS = ("MG-F/ID", "LG-F/ID")
DEFAULT_HEIGHTS_CM = (4.0, 5.0, 6.0, 6.5)
DEFAULT_K_F = (0.0, 0.05, 0.1, 0.2, 0.5)


def make_runs(controllers, heights, k_Fs, seeds, **table1_args) -> list[campaign.Run]:
    """table1.make_runs (no flat runs) once per k_F, the gain in the walk and the tags;
    whole repetitions (seed) first."""
    runs = []
    for run in table1.make_runs(controllers, heights, seeds, flat=False, **table1_args):
        for k in k_Fs:
            runs.append(dataclasses.replace(run, walk={**run.walk, "controller_overrides": {"k_F": float(k)}},
                                            tags={**run.tags, "k_F": float(k)}))
    return runs


def _mean(xs) -> str:
    xs = [x for x in xs if x is not None]
    return f"{sum(xs) / len(xs):.1f}" if xs else "-"


def format_markdown(rows: list[dict], controllers, heights, k_Fs) -> str:
    """Passes per (controller, height) and k_F; the impact peaks; the failure causes."""
    ok = [r for r in rows if not r.get("error")]
    cell: dict[tuple, list[dict]] = defaultdict(list)
    for r in ok:
        cell[(r["controller"], float(r["height_cm"]), float(r["k_F"]))].append(r)
    head = "| controller | board [cm] | " + " | ".join(f"k_F {k:g}" for k in k_Fs) + " |"
    rule = "|---|---|" + "---|" * len(k_Fs)

    def table(title: str, text_of) -> list[str]:
        lines = ["", title, "", head, rule]
        for c in controllers:
            for h in heights:
                cells = [text_of(cell.get((c, float(h), float(k)), [])) for k in k_Fs]
                lines.append(f"| {c} | {h:g} | " + " | ".join(cells) + " |")
        return lines

    def passes(rs):
        return f"{sum(r['passed'] for r in rs)}/{len(rs)}" if rs else "-"

    def peak(key):
        return lambda rs: _mean([(r.get("impact") or {}).get(key) for r in rs])

    def causes(rs):
        return cause_counts(r for r in rs if not r["passed"])

    lines = table("Passes (Table I's test: no fall, trunk and every foot beyond the board):", passes)
    lines += table("Peak force of the terrain on the leg at the first unexpected contact, mean over the "
                   f"runs [N] (the robot weighs {robot.TOTAL_MASS * robot.GRAVITY:.1f} N):",
                   peak("peak_force_N"))
    lines += table("Peak trunk |pitch rate| within 0.3 s of that contact, mean over the runs [deg/s]:",
                   peak("peak_pitch_rate_deg_s"))
    lines += table("Failure causes (lddaemon/harness/failures.py):", causes)
    return "\n".join(lines) + "\n"


def write_report(rows, sessions, out: Path, controllers, heights, k_Fs, plots: bool = True) -> str:
    starts = [s["session"] for s in sessions if "session" in s]
    commits = sorted({s.get("commit", "?")[:12] for s in starts})
    seeds = sorted({r["seed"] for r in rows})
    text = (f"# k_F sweep: the force gain of eq. 9 against the unperceived board\n\n"
            f"Commit {', '.join(commits) or '?'}; {len(rows)} runs, seeds "
            f"{seeds[0] if seeds else '-'}-{seeds[-1] if seeds else '-'}; `tools/kf_sweep.py`.\n"
            + format_markdown(rows, controllers, heights, k_Fs))
    out.with_suffix(".md").write_text(text)
    out.write_text(json.dumps(rows, indent=1) + "\n")
    if plots:
        import campaign_plots

        series = [dict(r, series=f"{r['controller']} {r['height_cm']:g} cm") for r in rows]
        campaign_plots.plot_pass_rate(series, Path(f"{out.with_suffix('')}_pass_rate.png"), "k_F",
                                      group_key="series", panel_of=lambda s: s.split()[0],
                                      title="Pass rate against the force gain k_F (unperceived board)",
                                      xlabel="k_F")
    return text


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="*", default=list(DEFAULT_CONTROLLERS))
    p.add_argument("--heights", nargs="*", type=float, default=list(DEFAULT_HEIGHTS_CM), help="[cm]")
    p.add_argument("--k-F", dest="k_F", nargs="*", type=float, default=list(DEFAULT_K_F))
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--first-seed", type=int, default=0)
    campaign.add_arguments(p)
    p.add_argument("--out", type=Path, default=ROOT / "out" / "kf_sweep.json")
    p.add_argument("--report", action="store_true", help="only re-write the table and plot from the log")
    p.add_argument("--no-plots", dest="plots", action="store_false")
    args = p.parse_args(argv)
    unknown = set(args.controllers) - set(table1.CONTROLLERS)
    if unknown:
        p.error(f"unknown controllers {sorted(unknown)}")
    log_path = args.out.with_suffix(".jsonl")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not args.report:
        runs = make_runs(args.controllers, args.heights, args.k_F,
                         range(args.first_seed, args.first_seed + args.repeats))
        res = campaign.run_campaign(runs, log_path, judge=table1.campaign_judge,
                                    meta={"tool": "tools/kf_sweep.py", "k_F": args.k_F},
                                    **campaign.options(args))
        print(res.text())
    sessions, rows = table1.load_rows(log_path)
    print(write_report(rows, sessions, args.out, args.controllers, args.heights, args.k_F, args.plots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
