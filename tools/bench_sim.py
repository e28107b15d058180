"""Benchmark of the simulated robot in lockstep: real-time factor (simulated s per wall s).

``run() -> {"sim_lockstep": {"realtime_factor_lcm": .., "realtime_factor_inprocess": ..}}``

* inprocess: SimRobot in this process, a posture-holding PD command each host
  period, the robot_state_t built and encoded every period (one reused
  message, as sim_robot.main.SimRunner does; no LCM). Median of REPEATS runs,
  next to the ceiling of bare MuJoCo stepping measured in the same run.
* lcm: ``python -m sim_robot --clock lockstep`` in a subprocess, this process
  answering every state with a posture-holding command over udpm (run inside
  tools/netns). Timed from the first to the last state, so start-up is excluded.

Targets (issue 4): >= 10x over LCM, >= 40x in one process.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lddaemon.core.transport import udpm_url  # noqa: E402

SIM_SECONDS = 10.0
REPEATS = 5  # in-process runs of SIM_SECONDS; the median is reported
BENCH_URL = udpm_url(7711)
HOLD_K, HOLD_B = 20.0, 0.1  # posture-holding PD gains [N m/rad], [N m s/rad]


def _inprocess_sim():
    from lddaemon.core import config
    from lddaemon.core.robot import RobotConfig
    from sim_robot.scenarios import load_scenario
    from sim_robot.sim import SimRobot, nominal_posture
    from sim_robot.sim_config import SimConfig

    cfg = config.load(SimConfig, "sim")
    sim = SimRobot(cfg, config.load(RobotConfig, "robot"), load_scenario("flat"), seed=0)
    q0 = nominal_posture(cfg.initial.hip_rx, cfg.initial.hip_ry, cfg.initial.knee_ry)
    return cfg, sim, q0


def realtime_factor_inprocess(sim_seconds: float = SIM_SECONDS) -> float:
    from ldlcm import robot_state_t

    from sim_robot.protocol import state_msg
    from sim_robot.servo import pd_hold

    cfg, sim, q0 = _inprocess_sim()
    periods = round(sim_seconds / cfg.host_period)
    msg = robot_state_t()
    t0 = time.perf_counter()
    for i in range(periods):
        cmd = pd_hold(q0, HOLD_K, HOLD_B)
        cmd.seq = i
        sim.receive(cmd)
        for _ in range(cfg.ticks_per_host_period):
            sim.step_tick()
            sim.capture_vicon()
        state_msg(sim, i, 0, 0, 0, cfg.cpu_temperature, msg).encode()
    return sim_seconds / (time.perf_counter() - t0)


def physics_step_us(steps: int = 12000) -> float:
    """Wall time of one bare ``mj_step`` [us] (no servo, sensors or messages), from
    the standing state the in-process benchmark holds (torques held constant)."""
    import mujoco

    from sim_robot.servo import pd_hold

    cfg, sim, q0 = _inprocess_sim()
    sim.receive(pd_hold(q0, HOLD_K, HOLD_B))
    sim.step(cfg.ticks_per_host_period)  # contacts and warm start as in the benchmark
    t0 = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, nstep=steps)
    return (time.perf_counter() - t0) / steps * 1e6


def inprocess_result(repeats: int = REPEATS) -> dict:
    """The in-process factor as the median of ``repeats`` runs (this machine's load
    varies by 1.5x from one second to the next), with the bare physics' ceiling
    measured in the same run: ``steps_per_period`` steps of ``physics_step_us``."""
    from lddaemon.core import config
    from sim_robot.sim_config import SimConfig

    cfg = config.load(SimConfig, "sim")
    runs = sorted(realtime_factor_inprocess() for _ in range(repeats))
    step_us = physics_step_us()
    steps = cfg.ticks_per_host_period * cfg.physics.substeps
    ceiling = cfg.host_period / (steps * step_us * 1e-6)
    median = runs[len(runs) // 2]
    return {
        "realtime_factor_inprocess": round(median, 2),
        "realtime_factor_inprocess_runs": [round(r, 2) for r in runs],
        "physics_step_us": round(step_us, 2),
        "steps_per_period": steps,
        "physics_only_realtime_factor": round(ceiling, 2),
        # share of the wall time that is not MuJoCo stepping (servo, sensors, state)
        "overhead_fraction": round(1.0 - median / ceiling, 3),
    }


def realtime_factor_lcm(sim_seconds: float = SIM_SECONDS) -> float:
    from lddaemon.core import config
    from sim_robot.posture_client import PostureClient
    from sim_robot.sim import nominal_posture
    from sim_robot.sim_config import SimConfig

    cfg = config.load(SimConfig, "sim")
    client = PostureClient(
        BENCH_URL,
        nominal_posture(cfg.initial.hip_rx, cfg.initial.hip_ry, cfg.initial.knee_ry),
        HOLD_K,
        HOLD_B,
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sim_robot",
            "--clock",
            "lockstep",
            "--url",
            BENCH_URL,
            "--duration",
            str(sim_seconds + 1.0),
        ],
        cwd=ROOT,
    )
    try:
        first = None
        while proc.poll() is None:
            st = client.step(0.2)
            if st is None:
                continue
            if first is None:
                first = (st.utime, time.perf_counter())
            last = (st.utime, time.perf_counter())
            if st.utime >= sim_seconds * 1e6:
                break
    finally:
        if proc.poll() is None:
            proc.terminate()  # SIGTERM: the sim's handler sets its stop flag
        proc.wait(timeout=10)
        client.close()
    return (last[0] - first[0]) / 1e6 / (last[1] - first[1])


def run() -> dict:
    return {
        "sim_lockstep": {
            "realtime_factor_lcm": round(realtime_factor_lcm(), 2),
            **inprocess_result(),
        }
    }


if __name__ == "__main__":
    result = run()
    out = ROOT / "out" / "bench.json"
    out.parent.mkdir(exist_ok=True)
    merged = json.loads(out.read_text()) if out.exists() else {}
    merged.update(result)
    out.write_text(json.dumps(merged, indent=2) + "\n")
    print(json.dumps(result, indent=2))
