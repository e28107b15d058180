"""Top view of a walk to a goal: planned footholds, actual touch-downs, trunk path.

    .venv/bin/python tools/plot_goal_walk.py                       # docs/goal_walk_1_1_90.png
    .venv/bin/python tools/plot_goal_walk.py --goal 0 0 180 --controller HG-PD --out /tmp/turn.png

Runs the walk in lockstep over memq:// (simulator and daemon in this process,
seed 0 unless --seed) and draws, in W: the foothold each swing was planned to
(the daemon's ``touchdown_target``, the plan in force at its lift-off moved by
the measured drift), where the foot really came down (simulator truth, 30 ms
after the planned touch-down), the truth trunk path and the goal. The title
gives the mean foothold error and the final position and yaw errors.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lddaemon.core import robot  # noqa: E402
from lddaemon.daemon.config import load_configs  # noqa: E402
from lddaemon.harness.experiment import WalkMonitor, goal_walk_in_process  # noqa: E402

COLORS = {robot.FL: "tab:blue", robot.FR: "tab:orange", robot.HL: "tab:green", robot.HR: "tab:red"}
MAX_SIM_S = 90.0


def walk(controller: str, scenario: str, goal, seed: int, speed: float) -> tuple[WalkMonitor, dict]:
    cfgs = load_configs("daemon", {"behaviour.auto_walk": False, "controller": controller,
                                       "behaviour.speed_mps": speed})
    _, monitor = goal_walk_in_process(cfgs, scenario, goal, seed, MAX_SIM_S)
    return monitor, monitor.summary(controller)


def draw(monitor: WalkMonitor, summary: dict, goal, out: Path, title: str) -> None:
    fig, ax = plt.subplots(figsize=(8, 8))
    path = np.array(monitor.trunk_path)
    if len(path):
        ax.plot(path[:, 0], path[:, 1], color="k", lw=1.2, label="trunk (truth)")
    for leg in range(robot.NUM_LEGS):
        tds = [(t, f) for lg, t, f in monitor.touchdowns if lg == leg]
        if not tds:
            continue
        planned = np.array([t for t, _ in tds])
        actual = np.array([f for _, f in tds])
        ax.plot(planned[:, 0], planned[:, 1], "o", mfc="none", mec=COLORS[leg], ms=8,
                label=f"{robot.LEGS[leg]} planned")
        ax.plot(actual[:, 0], actual[:, 1], "x", color=COLORS[leg], ms=6,
                label=f"{robot.LEGS[leg]} touch-down")
    gx, gy, gyaw = goal
    ax.plot([gx], [gy], "*", color="gold", mec="k", ms=16, label="goal")
    ax.annotate("", (gx + 0.1 * math.cos(math.radians(gyaw)), gy + 0.1 * math.sin(math.radians(gyaw))),
                (gx, gy), arrowprops={"arrowstyle": "->", "lw": 1.5})
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (W)")
    ax.set_ylabel("y [m] (W)")
    err = summary.get("foothold_error_mm")
    ax.set_title(f"{title}\nfoothold error {err} mm (mean, W); final "
                 f"{summary.get('final_position_error_m')} m, {summary.get('final_yaw_error_deg')} deg off; "
                 f"falls {summary['falls']}", fontsize=10)
    ax.legend(loc="best", fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"wrote {out}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--goal", nargs=3, type=float, default=(1.0, 1.0, 90.0), metavar=("X", "Y", "YAW_DEG"))
    p.add_argument("--controller", default="LG-F/ID")
    p.add_argument("--scenario", default="flat")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    name = "_".join(f"{v:g}" for v in args.goal)
    out = args.out or robot.REPO_ROOT / "docs" / f"goal_walk_{name}.png"
    monitor, summary = walk(args.controller, args.scenario, args.goal, args.seed, args.speed)
    x, y, yaw = args.goal
    draw(monitor, summary, args.goal, out,
         f"{args.controller} on '{args.scenario}' to ({x:g}, {y:g}) m, {yaw:g} deg, seed {args.seed}")
    return 0 if summary["falls"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
