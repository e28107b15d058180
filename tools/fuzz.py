"""Live fuzz: broken packets on every channel the daemon and the simulated robot read.

For each channel (LD_STATE, LD_MOCAP, LD_HEIGHTMAP, LD_OPERATOR into the daemon, LD_COMMAND
into the robot) a fresh pair of real processes (lddaemon.harness.rig.Rig, udpm) stands the
robot up; the fuzzer then publishes ``--packets`` packets on the channel at ``--rate``
while the robot stands, and again while it walks: random bytes, a right fingerprint before
random bytes, truncations, bit flips, overwrites, trailing bytes and replays of the real
messages it hears, real messages of another type, NaN / inf / extremes in any float,
absurd counts and enum codes (lddaemon.harness.fuzz.KINDS). Measured per channel and phase:
the daemon's loop from its own clock and tick counter in each status (the rate over the whole
run and in its slowest second, the longest period between two ticks), the gap between statuses
as the fuzzer received them and the statuses it lost (its own socket shares the flooded group),
deadline misses, what the receivers counted (the daemon's rejected_messages; the robot's late
commands and refusals; per reason from each process's exit line), modes, faults, freezes,
falls, and whether every command the daemon sent stayed within the robot's limits.

    tools/netns .venv/bin/python tools/fuzz.py        # 100,000 per channel and phase at 1,000/s, ~20 min
    tools/netns .venv/bin/python tools/fuzz.py --packets 2000 --channels LD_STATE

Writes ``--out`` (JSON, default out/fuzz.json) and the table beside it (.md). The verdict of
a row is derived from its measurements (:func:`verdict`).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
from pathlib import Path

from lddaemon.core import config as configlib
from lddaemon.core import transport
from lddaemon.core.robot import REPO_ROOT, RobotConfig
from lddaemon.harness.fuzz import BASELINE, CHANNEL_TYPES, FuzzMeasure, fuzz_rig

OUT = REPO_ROOT / "out" / "fuzz.json"
PORT0 = 27400
# The slowest 1 s window of the daemon's ticks during the fuzz against its rate in the 2 s
# before it: "the loop keeps its rate". Relative, because the shared 2-core machine alone moves the rate
# (44-82 Hz at a load average of 14, docs/faults.md); the absolute rates are in the table.
MIN_RATE_FRACTION = 0.9
# [ms] the longest period between two of the daemon's ticks: three periods (the state timeout
# is 30 ms). Judged on the daemon's own report (status period_ms), not on when the fuzzer heard
# the statuses: under a flood the fuzzer's listener stalled for seconds and then received the
# statuses in a burst while the daemon ticked at 100 Hz (session 16, docs/faults.md "Fuzzing").
MAX_GAP_MS = 30.0


def verdict(r: FuzzMeasure) -> tuple[str, str]:
    """("ok" | "BUG", why) from the measurements of a row alone."""
    bad = []
    if not r.daemon_alive:
        bad.append("daemon died")
    if not r.sim_alive:
        bad.append("robot died")
    if r.fell:
        bad.append("fell")
    if r.commands_out_of_limits:
        bad.append(f"{r.commands_out_of_limits} commands out of limits")
    if r.tick_rate_min_hz < MIN_RATE_FRACTION * r.tick_rate_before_hz:
        bad.append(f"loop {r.tick_rate_min_hz:.0f} Hz in its slowest second "
                   f"({r.tick_rate_before_hz:.0f} Hz before)")
    if r.max_tick_period_ms > MAX_GAP_MS:
        bad.append(f"a tick {r.max_tick_period_ms:.0f} ms after the one before")
    if r.phase == "walking" and "WALKING" not in r.modes:
        bad.append("never walking")
    return ("BUG" if bad else "ok"), ", ".join(bad) or "-"


def markdown(rows: list[dict]) -> str:
    """The table: one line per (channel, phase), the verdict judged from the row."""
    head = ("| channel | phase | packets | rate [Hz] | loop [Hz]: before / mean / slowest s | longest "
            "tick period [ms] (listener: longest status gap [ms], statuses lost) | daemon CPU [cores]: "
            "before / during | dropped (daemon / robot, both phases, by reason) | late cmds | modes | "
            "faults | freezes | fell | cmds out of limits | verdict |")
    lines = [head, "|" + "---|" * 15]
    for r in rows:
        ch = r["channel"]
        if "error" in r:  # no fuzz: the rig could not walk (what the fuzz before it left)
            lines.append(f"| {ch} | {r['phase']} | - | - | - | - | - | - | - | - | - | - | - | - | "
                         f"**BUG**: {_cell(r['error'].split(';')[0][:120])} |")
            continue
        v, why = verdict(_measure(r))
        drops = " ".join(f"{k}={n}" for k, n in r["daemon_dropped_by_reason"].get(ch, {}).items())
        rdrops = " ".join(f"{k}={n}" for k, n in r["robot_dropped_by_reason"].get(ch, {}).items())
        rate = f"{r['tick_rate_before_hz']:.0f} / {r['tick_rate_hz']:.1f} / {r['tick_rate_min_hz']:.0f}"
        lines.append(
            f"| {ch} | {r['phase']} | {r['packets']} | {r['packets'] / r['duration_s']:.0f} | {rate} | "
            f"{r['max_tick_period_ms']:.0f} ({r['max_status_gap_ms']:.0f}, {r['statuses_lost']}) | "
            f"{r['daemon_cpu_before']:.2f} / {r['daemon_cpu_during']:.2f} | "
            f"{drops or '-'} / {rdrops or '-'} | {r['late_commands']} | "
            f"{_modes(r['modes'])} | {','.join(r['faults_seen']) or '-'} | {r['robot_freezes']} | "
            f"{'yes' if r['fell'] else 'no'} | {r['commands_out_of_limits']} of {r['commands_checked']} | "
            f"**{v}**{'' if v == 'ok' else ': ' + why} |")
    return "\n".join(lines)


def _modes(modes: list[str]) -> str:
    """The modes a row went through, each once in order of first entry, and how often it changed."""
    seen = list(dict.fromkeys(modes))
    return ", ".join(seen) + (f" ({len(modes) - 1} changes)" if len(modes) > 1 else "")


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def row_verdict(row: dict) -> tuple[str, str]:
    """:func:`verdict` of a stored row; a row without a fuzz (the rig could not walk) is a BUG."""
    if "error" in row:
        return "BUG", row["error"][:160]
    return verdict(_measure(row))


def _measure(row: dict) -> FuzzMeasure:
    fields = FuzzMeasure.__dataclass_fields__
    return FuzzMeasure(**{k: v for k, v in row.items() if k in fields})


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--packets", type=int, default=100_000, help="per channel and phase")
    p.add_argument("--rate", type=float, default=1000.0, help="packets per second")
    p.add_argument("--channels", nargs="*", default=list(CHANNEL_TYPES), choices=[*CHANNEL_TYPES, BASELINE],
                   help=f"'{BASELINE}': the control, the same time with nothing sent")
    p.add_argument("--phases", nargs="*", default=["standing", "walking"], choices=["standing", "walking"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=OUT)
    p.add_argument("--workdir", type=Path, default=None, help="the processes' logs (default: a temp dir)")
    args = p.parse_args(argv)
    # this process's own transports hear the fuzz too (they drop it, counted): no log lines
    logging.getLogger(transport.__name__).setLevel(logging.ERROR)
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="fuzz_"))
    tau_limit = configlib.load(RobotConfig, "robot").per_joint("torque_limit")
    rows: list[dict] = []
    started = time.monotonic()
    for i, ch in enumerate(args.channels):
        print(f"[{time.monotonic() - started:7.1f} s] {ch}: {args.packets} packets x {len(args.phases)} "
              f"phases at {args.rate:.0f}/s ...", flush=True)
        rows += fuzz_rig(transport.udpm_url(PORT0 + i), workdir / ch, [ch], args.phases, args.packets,
                         args.rate, args.seed + i, tau_limit)
        for r in rows[-len(args.phases):]:
            print("   ", r["phase"], *row_verdict(r), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"rows": rows, "packets": args.packets, "rate_hz": args.rate,
                                    "wall_time_s": round(time.monotonic() - started, 1),
                                    "workdir": str(workdir)}, indent=1) + "\n")
    table = markdown(rows)
    args.out.with_suffix(".md").write_text(table + "\n")
    print(table)
    return 0 if all(row_verdict(r)[0] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
