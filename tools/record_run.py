"""Make one run of a campaign again, with a rerun recording of it (issue 15, item 1).

    .venv/bin/python tools/record_run.py out/table1.jsonl "LG-F/ID box_3cm seed 3 height_cm=5.0"
    .venv/bin/python tools/record_run.py out/terrain_report.jsonl 42f5564c2a9edaab --out /tmp/run.rrd
    rerun out/runs/42f5564c2a9edaab.rrd          # or the web viewer: docs/telemetry.md

RUN is a run's ``key`` (16 hex digits) or its ``label``, as the log and the campaign's
progress lines show them. The run is made again over memq:// in lockstep (bit-reproducible
for a seed: the same walk as in the log, whatever the machine's load) with the dashboards
recorded (default ``out/runs/<key>.rrd``). Prints why the run ended (its ``failure``,
``lddaemon/harness/failures.py``) and whether the new summary equals the logged one, the
load-dependent timing fields aside (it may not if the code changed since the campaign: the
log's session line names its commit). Exit status 0 if it does, 1 if not, 2 for no such run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lddaemon.core.robot import REPO_ROOT
from lddaemon.harness import campaign
from lddaemon.harness.campaign import Run
from lddaemon.harness.experiment import run_lockstep_walk


def find(log: Path, run: str) -> dict | None:
    """The standing record of ``run`` (key or label) in the campaign log ``log``."""
    _, attempts = campaign.read_log(log)
    records = campaign.final_records(attempts).values()
    return next((r for r in records if run in (r["key"], r["label"])), None)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, help="a campaign log (JSON lines)")
    p.add_argument("run", help="the run's key or label")
    p.add_argument("--out", type=Path, default=None, help="the recording (default out/runs/<key>.rrd)")
    args = p.parse_args(argv)
    record = find(args.log, args.run)
    if record is None:
        print(f"record_run: no run {args.run!r} in {args.log}", file=sys.stderr)
        return 2
    out = args.out or REPO_ROOT / "out" / "runs" / f"{record['key']}.rrd"
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"record_run: {record['label']} (key {record['key']}) again, recording to {out}", flush=True)
    summary = run_lockstep_walk(**Run.from_spec(record["run"]).kwargs(campaign.MEMQ_URL), recording=out)
    print(json.dumps(summary.get("failure"), indent=2))
    same = campaign.comparable(summary) == campaign.comparable(record.get("summary"))
    print(f"record_run: wrote {out}; the summary {'equals' if same else 'DIFFERS from'} the logged one")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
