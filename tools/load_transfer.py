"""How the load moves between the feet at lift-offs and touch-downs, predicted and real.

    .venv/bin/python tools/load_transfer.py                          # LG-F/ID, flat, seed 0
    .venv/bin/python tools/load_transfer.py --set load_transfer_s=0  # the paper's switch, to compare
    .venv/bin/python tools/load_transfer.py --scenario blocks --seed 18 --distance 1.5

A lockstep walk over memq (simulator and daemon in this process, bit-reproducible for a
seed). Every host period it takes the daemon's predicted contact forces (eq. 7, ``lam_W``,
after ``WholeBodyController``'s load transfer) and stance, and from the simulator the true
force of the ground on each lower leg and the feet's positions. Reports, over the walk:

- ``predicted_jump_N``: the largest change of a foot's predicted force from one tick to
  the next at the ticks where the plan's stance changes (p50 and max over those ticks),
  and ``predicted_jump_other_N`` the same elsewhere;
- ``true_jump_N``: the same for the true normal forces of the feet that stay on the ground
  across a stance change (the loads the other feet take up);
- ``lifting_share``: the share of the robot's weight the lifting foot still carries (true
  normal force) in the last period before its lift-off, mean and max;
- ``stance_slip_mm``: how far the feet move in xy while the plan has them in stance and
  the simulator in contact, summed per stance (mean and max over stances).

Writes ``out/load_transfer.json`` (``--out``). Used for docs/planning.md, "Load transfer".
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from lddaemon.core import config, robot, transport
from lddaemon.harness.experiment import walk_configs
from lddaemon.harness.lockstep import lockstep_pair
from lddaemon.planning.params import PlannerConfig

ROOT = Path(__file__).resolve().parent.parent
START_S = 5.0  # [s] simulated: stand-up and balancing, then the walk (at least 0.05 m/s on average)


def measure(controller: str, scenario: str, distance_m: float, seed: int, planner: dict,
            speed_mps: float = 0.08) -> dict:
    cfgs = walk_configs(controller, distance_m, speed_mps)
    cfgs = dataclasses.replace(cfgs, planner=config.load(PlannerConfig, "planner", planner))
    tp = transport.Transport("memq://")
    rows = []  # per period: stance (4,), predicted (4, 3), true (4, 3), feet (4, 3), walking

    def on_period(pair) -> None:
        d, sim = pair.daemon, pair.runner.sim
        ref = d.behaviour.plan_ref
        walking = ref is not None and d.supervisor.mode.name == "WALKING"
        stance = ref.stance.copy() if walking else np.ones(robot.NUM_LEGS, dtype=bool)
        rows.append((stance, d.wbc.lam_W.copy(), sim.leg_contact_force_W(), sim.foot_positions_W(), walking))

    walked = False
    try:
        for _t in lockstep_pair(tp, cfgs, scenario, START_S + distance_m / 0.05, seed=seed,
                                on_period=on_period):
            if walked and not rows[-1][4]:
                break  # the walk ended (arrived, stopped or fell)
            walked = rows[-1][4]
    finally:
        tp.close()
    weight = robot.TOTAL_MASS * robot.GRAVITY
    walk = [r for r in rows if r[4]]
    st = np.array([r[0] for r in walk])
    lam = np.array([r[1] for r in walk])
    true = np.array([r[2] for r in walk])
    feet = np.array([r[3] for r in walk])
    switch = np.flatnonzero((st[1:] != st[:-1]).any(axis=1)) + 1  # ticks where the stance changes
    other = np.setdiff1d(np.arange(1, len(st)), switch)
    jump = np.linalg.norm(lam[1:] - lam[:-1], axis=2).max(axis=1)  # per tick, the largest foot change
    jump_at = jump[switch - 1]
    kept = st[switch] & st[switch - 1]  # feet on the ground across the change
    true_jump = np.array([np.abs(true[k, kept[i], 2] - true[k - 1, kept[i], 2]).max()
                          for i, k in enumerate(switch)])
    lifting = [true[k - 1, leg, 2] / weight for k in switch for leg in np.flatnonzero(st[k - 1] & ~st[k])]
    # Slip: per foot, the xy path while in stance (plan) and in contact (truth: some normal force).
    slips = []
    for leg in range(robot.NUM_LEGS):
        run = 0.0
        for k in range(1, len(st)):
            on = st[k, leg] and st[k - 1, leg] and true[k, leg, 2] > 0.5 and true[k - 1, leg, 2] > 0.5
            if on:
                run += float(np.hypot(*(feet[k, leg, :2] - feet[k - 1, leg, :2])))
            elif run > 0.0:
                slips.append(run)
                run = 0.0
        if run > 0.0:
            slips.append(run)

    def stats(x) -> dict:
        x = np.asarray(x, dtype=float)
        return {"p50": round(float(np.median(x)), 2), "max": round(float(x.max()), 2),
                "mean": round(float(x.mean()), 2)} if x.size else {}

    return {"controller": controller, "scenario": scenario, "seed": seed, "planner": planner,
            "walk_s": round(len(walk) * 0.01, 2), "stance_changes": int(len(switch)),
            "predicted_jump_N": stats(jump_at), "predicted_jump_other_N": stats(jump[other - 1]),
            "true_jump_N": stats(true_jump), "lifting_share": stats(lifting),
            "stance_slip_mm": stats(1e3 * np.asarray(slips))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controller", default="LG-F/ID")
    ap.add_argument("--scenario", default="flat")
    ap.add_argument("--distance", type=float, default=1.0, help="walk distance [m]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed", type=float, default=0.08, help="desired speed [m/s]")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="planner override, e.g. load_transfer_s=0")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "load_transfer.json")
    a = ap.parse_args(argv)
    planner = {}
    for kv in a.set:
        k, _, v = kv.partition("=")
        planner[k] = float(v)
    res = measure(a.controller, a.scenario, a.distance, a.seed, planner, a.speed)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
