"""Draw a planned crawl like Fig. 3 of the paper: footholds, diagonals, margins, COG path, SI/SO/DCO.

    python tools/plot_walk.py --speed 0.06 --out docs/fig3_v006.png
    python tools/plot_walk.py --all          # every docs/fig3_*.png
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from lddaemon.core import config, robot  # noqa: E402
from lddaemon.planning import PlannerConfig, standing_stance  # noqa: E402
from lddaemon.planning.cog import CogStart, plan_cog  # noqa: E402
from lddaemon.planning.gait import Target, plan_steps  # noqa: E402
from lddaemon.planning.references import com_from_trunk  # noqa: E402

DOCS = Path(__file__).resolve().parent.parent / "docs"
COLORS = {robot.FL: "tab:blue", robot.FR: "tab:orange", robot.HL: "tab:green", robot.HR: "tab:red"}


def plan(cfg, speed, distance, step_length=None):
    """(CogPlan, StepSequence) of a walk of ``distance`` straight ahead from a nominal stance."""
    if step_length is not None:
        cfg = dataclasses.replace(cfg, step_length=step_length)
    p_WB = np.array([0.0, 0.0, cfg.trunk_height + robot.FOOT_RADIUS])
    p_WF = standing_stance(cfg, p_WB)
    goal = Target((distance, 0.0, 0.0))
    seq = plan_steps(p_WF, robot.CRAWL_SWING_ORDER[0], lambda _j: goal, cfg).steps
    c0 = com_from_trunk(p_WB[:2], p_WF[:, :2].sum(axis=0))
    start = CogStart.at_rest(c0, float(p_WB[2]), 0.0)
    return plan_cog(seq, start, seq.stances[-1][:, :2].mean(axis=0), cfg, speed), seq


def draw(ax, cog, seq, label=None, color="k", details=True):
    t = np.arange(0.0, cog.duration, 0.005)
    c = np.array([cog.spline(s)[0][:2] for s in t])
    ax.plot(c[:, 0], c[:, 1], color=color, lw=1.6, label=label or "COG path")
    if not details:
        return
    for leg in range(robot.NUM_LEGS):
        pts = np.unique(seq.stances[:, leg, :2].round(9), axis=0)
        ax.plot(pts[:, 0], pts[:, 1], "o", color=COLORS[leg], ms=6, label=f"{robot.LEGS[leg]} footholds")
    for i, ((a, b), n) in enumerate(zip(cog.diagonals, cog.normals, strict=True)):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.55", lw=0.8, label="diagonals" if i == 0 else None)
        for sgn in (-1, 1):
            aa, bb = a + sgn * cog.margin * n, b + sgn * cog.margin * n
            ax.plot([aa[0], bb[0]], [aa[1], bb[1]], ":", color="tab:red" if sgn < 0 else "tab:green", lw=0.8,
                    label=(("margin behind (SO side)" if sgn < 0 else "margin ahead (SI side)")
                           if i == 0 else None))
    ax.plot(cog.dco[:, 0], cog.dco[:, 1], "*", color="gold", mec="k", ms=11, label="DCO")
    ax.plot(cog.si[:, 0], cog.si[:, 1], "^", color="tab:green", mec="k", ms=7, label="SI")
    ax.plot(cog.so[:, 0], cog.so[:, 1], "v", color="tab:red", mec="k", ms=7, label="SO")
    # Arrows: the boundary velocity (v_x, v_y) at each SO / SI knot (Fig. 3b).
    sp = cog.spline
    for k in range(1, len(sp.times) - 1):
        p, v, _ = sp(sp.times[k])
        d = 0.012 * v[:2] / np.linalg.norm(v[:2])
        ax.annotate("", p[:2] + d, p[:2], arrowprops={"arrowstyle": "->", "color": "k", "lw": 0.7})


def figure(cfg, out: Path, speed: float, distance: float, step_length=None, title="", zoom=False):
    cog, seq = plan(cfg, speed, distance, step_length)
    fig, ax = plt.subplots(figsize=(11, 4.5))
    draw(ax, cog, seq)
    if zoom:  # the paper's Fig. 3d is drawn at a different scale too
        c = np.array([cog.spline(s)[0][:2] for s in np.arange(0.0, cog.duration, 0.01)])
        ax.set_xlim(c[:, 0].min() - 0.01, c[:, 0].max() + 0.01)
        ax.set_ylim(c[:, 1].min() - 0.008, c[:, 1].max() + 0.008)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    mean_speed = distance / cog.duration
    ax.set_title(title or f"v_x = {speed:.3f} m/s, step {step_length or cfg.step_length:.3f} m: margin m = "
                 f"{cog.margin * 1e3:.1f} mm, |v_y| = {cog.v_y * 1e3:.1f} mm/s, "
                 f"mean speed {mean_speed:.3f} m/s")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"wrote {out}")


def speeds_figure(cfg, out: Path, speeds, distance):
    fig, ax = plt.subplots(figsize=(11, 4.0))
    for i, (v, col) in enumerate(zip(speeds, ["tab:purple", "tab:blue", "tab:cyan", "tab:olive"],
                                     strict=False)):
        cog, seq = plan(cfg, v, distance)
        draw(ax, cog, seq, label=f"v_x = {v:.2f} m/s", color=col, details=(i == 0))
    ax.set_aspect("equal")
    ax.set_title("Fig. 3c: the faster the COG travels the straighter the path")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"wrote {out}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speed", type=float, default=0.08, help="desired mean speed v_x [m/s]")
    parser.add_argument("--distance", type=float, default=0.32, help="walk distance [m]")
    parser.add_argument("--step-length", type=float, default=None, help="step length [m]")
    parser.add_argument("--out", type=Path, default=None, help="PNG to write")
    parser.add_argument("--all", action="store_true", help="write every docs/fig3_*.png")
    parser.add_argument("--config", default="planner", help="planner config file")
    args = parser.parse_args(argv)
    cfg = config.load(PlannerConfig, args.config)
    if args.all:
        DOCS.mkdir(exist_ok=True)
        for v in (0.03, 0.06, 0.10):
            figure(cfg, DOCS / f"fig3_v{round(v * 100):03d}.png", v, args.distance)
        speeds_figure(cfg, DOCS / "fig3_speeds.png", (0.03, 0.06, 0.09, 0.12), args.distance)
        figure(cfg, DOCS / "fig3_short_steps.png", 0.03, 0.10, step_length=0.02,
               title="Fig. 3d: short steps (2 cm): the COG halts and moves back - the figure-eight pattern",
               zoom=True)
        return 0
    speed = args.speed
    out = args.out or DOCS / f"fig3_v{round(speed * 100):03d}.png"
    figure(cfg, out, speed, args.distance, args.step_length)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
