"""LCM round-trip benchmark: state out, command back, two processes over udpm.

The measuring process publishes a robot_state_t; an echo process (this file
with ``--echo``) receives it through the project's Transport (decode,
finite check, validator), builds a robot_command_t naming that state's seq
with the protocol helpers, and publishes it back. One round trip is
publish -> matching command accepted, timed with ``time.perf_counter_ns``.
The same path the daemon and the simulator take every tick.

Must run inside tools/netns (udpm multicast on the namespace's lo only):

    tools/netns .venv/bin/python tools/bench_lcm.py [-n 10000]

``run() -> {"lcm_roundtrip": {...}}`` is what tools/bench.py (``make bench``)
merges into out/bench.json. Target: p99_us <= 300.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from ldlcm import operator_command_t, robot_command_t, robot_state_t

from lddaemon.core import protocol
from lddaemon.core.transport import DEFAULT_URL, Transport

URL = DEFAULT_URL
# Own channels, so a bench never disturbs (or is disturbed by) a daemon or
# simulator running in the same namespace.
CH_STATE = "BENCH_LD_STATE"
CH_COMMAND = "BENCH_LD_COMMAND"
CH_STOP = "BENCH_STOP"  # an operator_command_t here ends the echo process
N_ROUND_TRIPS = 10_000
N_WARMUP = 500
TIMEOUT_S = 1.0  # per round trip; a lost packet fails the bench loudly
P99_TARGET_US = 300.0


def _echo(url: str) -> int:
    """Echo loop: answer every state with a command computed from it."""
    tr = Transport(url)
    inbox = tr.subscribe(CH_STATE, robot_state_t, validator=protocol.validate_robot_state)
    stop = tr.subscribe(CH_STOP, operator_command_t)
    state = protocol.StateArrays()
    cmd = protocol.new_command()
    gains = np.full(12, 2.0)
    gc.disable()  # as the real-time setup of the daemon does
    print("ready", flush=True)
    while True:
        tr.drain(1.0)
        if stop.fresh:
            return 0
        msg = inbox.take()
        if msg is None:
            continue
        protocol.state_to_arrays(msg, state)
        cmd.seq += 1
        cmd.utime = time.monotonic_ns() // 1000
        cmd.state_seq = msg.seq
        cmd.state_utime = msg.utime
        protocol.fill_command(cmd, servo_type=robot_command_t.PD, q_d=state.q, k=gains,
                              b=gains * 0.05, ff_d=state.tau)
        tr.publish(CH_COMMAND, cmd)


def run(n: int = N_ROUND_TRIPS, url: str = URL) -> dict:
    """Measure ``n`` round trips; returns ``{"lcm_roundtrip": {p50_us, p99_us, max_us, ...}}``."""
    if os.environ.get("LDD_NETNS") != "1":
        raise RuntimeError("bench_lcm sends udpm multicast: run it inside tools/netns")
    echo = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--echo", url],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout is not None
        if echo.stdout.readline().strip() != "ready":
            raise RuntimeError("echo process did not start")
        tr = Transport(url)
        inbox = tr.subscribe(CH_COMMAND, robot_command_t,
                             validator=protocol.validate_robot_command)
        state = protocol.new_state()
        rng = np.random.default_rng(0)
        protocol.fill_state(state, q=rng.uniform(-0.5, 0.5, 12), qd=rng.normal(0, 1, 12),
                            tau=rng.normal(0, 0.5, 12),
                            foot_force=np.tile([0.0, 0.0, 6.7], (4, 1)))
        state_bytes = len(state.encode())
        samples = np.empty(n, dtype=np.int64)
        gc.disable()
        seq = 0
        for i in range(-N_WARMUP, n):
            seq += 1
            state.seq = seq
            state.utime = time.monotonic_ns() // 1000
            t0 = time.perf_counter_ns()
            tr.publish(CH_STATE, state)
            while True:
                if not tr.wait_for(inbox, TIMEOUT_S):
                    raise RuntimeError(f"no command back for state {seq} within {TIMEOUT_S} s")
                reply = inbox.take()
                if reply is not None and reply.state_seq == seq:
                    break
            t1 = time.perf_counter_ns()
            if i >= 0:
                samples[i] = t1 - t0
        gc.enable()
        command_bytes = len(reply.encode())
        tr.publish(CH_STOP, operator_command_t())
    finally:
        try:
            echo.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            echo.kill()
            echo.wait()
    us = samples / 1000.0
    return {"lcm_roundtrip": {
        "p50_us": round(float(np.percentile(us, 50)), 1),
        "p99_us": round(float(np.percentile(us, 99)), 1),
        "max_us": round(float(us.max()), 1),
        "n": int(n),
        "state_bytes": state_bytes,
        "command_bytes": command_bytes,
        "p99_target_us": P99_TARGET_US,
        "transport": "udpm, two processes, tools/netns; decode + validate on both sides",
    }}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--echo", metavar="URL", help=argparse.SUPPRESS)
    parser.add_argument("-n", type=int, default=N_ROUND_TRIPS, help="round trips to time")
    args = parser.parse_args(argv)
    if args.echo:
        return _echo(args.echo)
    print(json.dumps(run(args.n), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
