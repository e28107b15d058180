"""Record every LD_COMMAND of a few memq:// lockstep walks, to check that a change
to the daemon's code leaves its behaviour as it was (issue 16 item 5).

``record DIR``: runs the walks of ``WALKS`` (bit-reproducible for a seed), and
writes per walk ``DIR/NAME.npz`` (every command's numeric fields but ``utime``,
the host clock, stacked over the commands) and ``DIR/summary.json`` (the walks'
summaries from :func:`lddaemon.harness.experiment.run_lockstep_walk` and a
SHA-256 of each walk's commands). ``compare REF NEW``: per walk, bit-identical
or the largest absolute difference per field, and the summary keys that
differ (the timing keys excepted: they are the host's).

    tools/netns .venv/bin/python tools/lockstep_digest.py record out/digest_ref
    tools/netns .venv/bin/python tools/lockstep_digest.py compare out/digest_ref out/digest_new
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# name -> run_lockstep_walk keyword arguments (memq:// added)
WALKS: dict[str, dict] = {
    "flat_s0": dict(controller="LG-F/ID", scenario="flat", distance_m=2.0, seed=0),
    "flat_s1": dict(controller="LG-F/ID", scenario="flat", distance_m=2.0, seed=1),
    "flat_hgpd_s0": dict(controller="HG-PD", scenario="flat", distance_m=1.0, seed=0),
    "course_s0": dict(controller="LG-F/ID", scenario="course", distance_m=2.37, seed=0),
    "course_s1": dict(controller="LG-F/ID", scenario="course", distance_m=2.37, seed=1),
    "goal_turn_s0": dict(controller="LG-F/ID", scenario="flat", goal=(1.0, 1.0, 90.0), seed=0),
    "goal_turn_s1": dict(controller="LG-F/ID", scenario="flat", goal=(1.0, 1.0, 90.0), seed=1),
}
# Summary keys measured on the host's clock, not part of the behaviour.
HOST_KEYS = {"deadline_misses", "cycle_compute_p99_ms"}


def _record_walk(kwargs: dict) -> tuple[dict, dict[str, np.ndarray]]:
    import ldlcm

    from lddaemon.core import transport
    from lddaemon.harness import experiment

    rows: dict[str, list] = {}

    def on_command(msg) -> None:
        for name in msg.__slots__:
            if name != "utime":
                rows.setdefault(name, []).append(np.asarray(getattr(msg, name), dtype=float))

    base = experiment.WalkMonitor

    class Recording(base):  # the harness's monitor, also keeping every command
        def __post_init__(self):
            super().__post_init__()
            self.tp.subscribe(transport.CH_COMMAND, ldlcm.robot_command_t, on_message=on_command)

    experiment.WalkMonitor = Recording
    try:
        summary = experiment.run_lockstep_walk(url="memq://", **kwargs)
    finally:
        experiment.WalkMonitor = base
    return summary, {k: np.stack(v) for k, v in rows.items()}


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        h.update(name.encode())
        h.update(np.ascontiguousarray(arrays[name]).tobytes())
    return h.hexdigest()


def record(out: Path, names: list[str]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    result = {}
    for name in names:
        summary, arrays = _record_walk(WALKS[name])
        np.savez_compressed(out / f"{name}.npz", **arrays)
        result[name] = {"commands": int(len(arrays["seq"])), "sha256": _digest(arrays),
                        "summary": summary}
        print(f"{name}: {result[name]['commands']} commands, {result[name]['sha256'][:16]}, "
              f"distance {summary['distance_m']} m, falls {summary['falls']}, "
              f"foothold error {summary['foothold_error_mm']} mm", flush=True)
    (out / "summary.json").write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")


def compare(ref: Path, new: Path) -> bool:
    a, b = (json.loads((d / "summary.json").read_text()) for d in (ref, new))
    same = True
    for name in sorted(set(a) & set(b)):
        if a[name]["sha256"] == b[name]["sha256"]:
            print(f"{name}: bit-identical ({a[name]['commands']} commands)")
            continue
        same = False
        ra, rb = np.load(ref / f"{name}.npz"), np.load(new / f"{name}.npz")
        diffs = {}
        for field in sorted(set(ra.files) | set(rb.files)):
            if field not in ra.files or field not in rb.files or ra[field].shape != rb[field].shape:
                diffs[field] = "shape/field differs"
            else:
                d = float(np.max(np.abs(ra[field] - rb[field]))) if ra[field].size else 0.0
                if d:
                    diffs[field] = f"{d:.3g}"
        sa, sb = a[name]["summary"], b[name]["summary"]
        keys = [k for k in sorted(set(sa) | set(sb)) if k not in HOST_KEYS and sa.get(k) != sb.get(k)]
        print(f"{name}: DIFFERS; max |diff| {diffs}; summary keys differing: "
              + (", ".join(f"{k} {sa.get(k)} -> {sb.get(k)}" for k in keys) or "none"))
    return same


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out", type=Path)
    r.add_argument("--walks", nargs="*", default=list(WALKS), choices=list(WALKS))
    c = sub.add_parser("compare")
    c.add_argument("ref", type=Path)
    c.add_argument("new", type=Path)
    args = parser.parse_args(argv)
    if args.cmd == "record":
        record(args.out, args.walks)
        return 0
    return 0 if compare(args.ref, args.new) else 1


if __name__ == "__main__":
    sys.exit(main())
