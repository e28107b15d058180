"""Push the simulated robot's trunk now: one sim_push_t on SIM_PUSH (the simulator only).

    tools/netns --join ld .venv/bin/python tools/push.py 0 1.5 0              # 1.5 N s to the left
    tools/netns --join ld .venv/bin/python tools/push.py 2 0 0 --duration 0.05

IMPULSE: x y z [N s] in W (world axes; the robot starts facing +x), delivered by sim-robot as a
constant force at the trunk's centre of mass over ``--duration`` [s] (a whole number of its
2.5 ms servo periods, at most sim_robot.protocol.MAX_PUSH_S), from its next servo tick; it
logs each push it takes and refuses (counts) a bad one. The daemon hears nothing of it: it
feels the push through the robot's sensors, as it would a real one. A hardware bridge has no
such channel. Run it in the simulator's network namespace (tools/netns, README).
"""

from __future__ import annotations

import argparse
import sys
import time

from lddaemon.core.transport import CH_SIM_PUSH, DEFAULT_URL, Transport, TransportOpenError
from sim_robot.protocol import push_msg


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("impulse", nargs=3, type=float, metavar="J", help="impulse x y z [N s] in W")
    p.add_argument("--duration", type=float, default=0.1, help="[s] (default 0.1)")
    p.add_argument("--url", default=DEFAULT_URL, help=f"LCM URL (default: {DEFAULT_URL})")
    args = p.parse_args(argv)
    try:
        tp = Transport(args.url)
    except TransportOpenError as e:
        print(e, file=sys.stderr)
        return 1
    try:
        now_us = time.time_ns() // 1000
        tp.publish(CH_SIM_PUSH, push_msg(args.impulse, args.duration, seq=now_us, utime=now_us))
    finally:
        tp.close()
    print(f"sent SIM_PUSH: {args.impulse} N s in W over {args.duration:g} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
