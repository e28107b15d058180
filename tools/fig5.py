"""The paper's Fig. 5 from a run: a knee's angle against its reference, and its torque split
into feedforward (eq. 4) and feedback (issue 15, item 4).

    .venv/bin/python tools/fig5.py                 # every controller with inverse dynamics
    .venv/bin/python tools/fig5.py --controllers LG-F/ID --seconds 4

For each controller: a lockstep walk over memq (simulator and daemon in this process,
bit-reproducible for a seed) on flat ground, ``--distance`` straight ahead; from the robot's
own state messages (LD_STATE, what a hardware bridge sends too) over ``--seconds`` of steady
walking, starting ``--settle`` seconds after the walk began: the joint angle ``q`` and its
set point ``q_d``, the torque commanded to the motor ``tau`` (after all limits: the total),
the feedforward ``ff_d`` in force (the inverse dynamics of eq. 4, with eq. 6's contact forces),
and the feedback ``tau - ff_d`` (PD and the force loop of eq. 9). Reports, per controller,
RMS(feedforward) / RMS(feedback) for the right hind knee (the paper's joint) and over all
twelve joints; writes ``out/fig5.json`` and, for the first controller (LG-F/ID by default),
the figure ``docs/fig5_<controller>.png`` (two panels: q against q_d; total, feedforward and
feedback torque).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import ldlcm
import numpy as np

from lddaemon.control.controllers import CONTROLLER_NAMES, ControllerSpec
from lddaemon.core import robot, transport
from lddaemon.daemon.config import load_configs
from lddaemon.harness.lockstep import lockstep_pair

ID_CONTROLLERS = tuple(c for c in CONTROLLER_NAMES if ControllerSpec.parse(c).feedforward)
JOINT = robot.joint_index(robot.HR, robot.KNEE_RY)  # the paper's Fig. 5: the right hind knee
WALKING = ldlcm.daemon_status_t.WALKING


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def record(controller: str, distance_m: float, settle_s: float, seconds: float, seed: int) -> dict:
    """One walk; the LD_STATE series of the steady window (times [s] from the window's start)."""
    cfgs = load_configs("daemon", {"behaviour.auto_walk": True, "controller": controller,
                                   "behaviour.walk_distance_m": distance_m})
    tp = transport.Transport("memq://")
    status = tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t)
    rows: list[tuple] = []
    walk_t0 = None

    def on_state(s: ldlcm.robot_state_t) -> None:
        if walk_t0 is not None and walk_t0 + settle_s <= s.utime * 1e-6 < walk_t0 + settle_s + seconds:
            rows.append((s.utime * 1e-6 - walk_t0 - settle_s, list(s.q), list(s.q_d), list(s.tau),
                         list(s.ff_d)))

    tp.subscribe(transport.CH_STATE, ldlcm.robot_state_t, on_message=on_state)
    try:
        for t in lockstep_pair(tp, cfgs, scenario="flat", duration_s=60.0, seed=seed):
            s = status.msg
            if walk_t0 is None and s is not None and s.mode == WALKING:
                walk_t0 = t
            if walk_t0 is not None and (t > walk_t0 + settle_s + seconds or s.mode != WALKING):
                break
    finally:
        tp.close()
    if not rows or rows[-1][0] < 0.9 * seconds:
        raise RuntimeError(f"{controller}: the walk did not last {settle_s + seconds:.1f} s "
                           f"(window {rows[-1][0] if rows else 0:.1f} s)")
    t = np.array([r[0] for r in rows])
    q, q_d, tau, ff = (np.array([r[k] for r in rows]) for k in (1, 2, 3, 4))
    fb = tau - ff
    return {"controller": controller, "seed": seed, "t": t, "q": q, "q_d": q_d, "tau": tau, "ff": ff,
            "fb": fb,
            "knee_rms_ff": rms(ff[:, JOINT]), "knee_rms_fb": rms(fb[:, JOINT]),
            "knee_ratio": rms(ff[:, JOINT]) / rms(fb[:, JOINT]),
            "all_ratio": rms(ff) / rms(fb),
            "knee_tracking_rms_deg": math.degrees(rms(q[:, JOINT] - q_d[:, JOINT]))}


def plot(r: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = r["t"]
    fig, (a, b) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
    a.plot(t, np.degrees(r["q_d"][:, JOINT]), "k--", label="q_d (reference)")
    a.plot(t, np.degrees(r["q"][:, JOINT]), "C0", label="q (measured)")
    a.set_ylabel("HR knee angle [deg]")
    a.legend(loc="upper right")
    a.set_title(f"{r['controller']}, flat ground, seed {r['seed']}: right hind knee "
                f"(RMS tracking error {r['knee_tracking_rms_deg']:.2f} deg)")
    b.plot(t, r["tau"][:, JOINT], "k", label="total (commanded to the motor)")
    b.plot(t, r["ff"][:, JOINT], "C2", label="feedforward (inverse dynamics, eq. 4)")
    b.plot(t, r["fb"][:, JOINT], "C3", label="feedback (PD + force loop)")
    b.set_ylabel("HR knee torque [N m]")
    b.set_xlabel("time in the steady window [s]")
    b.legend(loc="upper right", fontsize=8)
    b.set_title(f"RMS(feedforward) / RMS(feedback) = {r['knee_ratio']:.2f}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", nargs="*", choices=ID_CONTROLLERS, help="the first is plotted",
                   default=["LG-F/ID", *(c for c in ID_CONTROLLERS if c != "LG-F/ID")])
    p.add_argument("--distance", type=float, default=1.5, help="walk length [m]")
    p.add_argument("--settle", type=float, default=3.0, help="[s] of walking before the window")
    p.add_argument("--seconds", type=float, default=6.0, help="[s] of the window")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=robot.REPO_ROOT / "out" / "fig5.json")
    p.add_argument("--figure", type=Path, default=None, help="default docs/fig5_<first controller>.png")
    args = p.parse_args(argv)
    results = []
    for c in args.controllers:
        r = record(c, args.distance, args.settle, args.seconds, args.seed)
        print(f"{c}: HR knee RMS feedforward {r['knee_rms_ff']:.3f} N m, "
              f"feedback {r['knee_rms_fb']:.3f} N m, "
              f"ratio {r['knee_ratio']:.2f}; all joints {r['all_ratio']:.2f}; "
              f"knee tracking {r['knee_tracking_rms_deg']:.2f} deg RMS", flush=True)
        results.append(r)
    first = results[0]
    name = first["controller"].lower().replace("/", "_")
    figure = args.figure or robot.REPO_ROOT / "docs" / f"fig5_{name}.png"
    plot(first, figure)
    keys = ("controller", "seed", "knee_rms_ff", "knee_rms_fb", "knee_ratio", "all_ratio",
            "knee_tracking_rms_deg")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"window_s": args.seconds, "settle_s": args.settle,
                                    "distance_m": args.distance,
                                    "results": [{k: r[k] for k in keys} for r in results]}, indent=2) + "\n")
    print(f"fig5: wrote {figure} and {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
