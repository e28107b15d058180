"""LittleDog locomotion control: the daemon side of the system, grouped by kind.

* ``core``: the robot/wire kernel both processes use (robot constants and orderings,
  protocol rules, the LCM transport, config loading, logging);
* ``model``, ``control``, ``planning``, ``estimation``: the math, pure numpy;
* ``daemon``: the 100 Hz daemon process;
* ``telemetry``: the live recorder and its dashboards;
* ``harness``: test support that runs the daemon and ``sim_robot`` together.

The import rules between them: tests/test_architecture.py.
"""
