"""Simulated LittleDog: a MuJoCo robot that behaves like the real one on the wire.

Modules: world (MjSpec world), scenarios (terrain YAML), servo (on-board servo
law and watchdog, pure numpy), sensors, link, sim (SimRobot: the MuJoCo
adapter), protocol (LCM messages), main (process, clocks), posture_client
(a minimal host for tests and benchmarks). See docs/sim_robot.md.

It imports from ``lddaemon`` only the kernel, ``lddaemon.core``, as a hardware
bridge would; the pairing with the daemon lives in ``lddaemon.harness``.
"""
