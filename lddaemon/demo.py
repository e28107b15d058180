"""Demo entry point (`make demo`).

The walking demo (sim_robot + lddaemon over LCM) is not assembled yet; until it
is, this loads the shared LittleDog description into both engines and prints
what it finds, which is the most complete thing that exists.
"""

from __future__ import annotations

import argparse
import sys

import pinocchio as pin

from lddaemon import robot
from sim_robot.world import load_robot_spec


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--memq", action="store_true", help="single process over memq://")
    parser.add_argument("--controller", default="LG-F/ID")
    parser.add_argument("--scenario", default="course")
    parser.parse_args(argv)
    print("lddaemon demo: the walking demo is not assembled yet; showing the robot model instead")
    model = pin.buildModelFromUrdf(str(robot.URDF_PATH), pin.JointModelFreeFlyer())
    mj = load_robot_spec().compile()
    print(f"Pinocchio: nq={model.nq} nv={model.nv} mass={sum(i.mass for i in model.inertias):.4f} kg")
    print(f"MuJoCo:    nq={mj.nq} nv={mj.nv} mass={mj.body_mass.sum():.4f} kg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
