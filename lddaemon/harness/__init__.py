"""The harness that runs both processes for tests, tools and the demo (test support, not product).

* :mod:`~lddaemon.harness.lockstep`: the simulated robot and the daemon in one
  thread on one transport, period by period (``LockstepPair``, ``lockstep_pair``);
* :mod:`~lddaemon.harness.rig`: real ``lddaemon`` / ``sim-robot`` processes on
  LCM, a link relay for fault injection, listeners and waits;
* :mod:`~lddaemon.harness.experiment`: a walk measured from outside the
  controller (``WalkMonitor``, ``run_lockstep_walk``), for the walking tests,
  the Table I campaign and the demo;
* :mod:`~lddaemon.harness.campaign`: grids of those walks, each forked, logged as JSON
  lines, retried once, resumable, on every core or a Dask cluster (Table I, the terrain
  report and sweeps, the walk report);
* :mod:`~lddaemon.harness.demo`: ``make demo``;
* :mod:`~lddaemon.harness.soak`: ``make soak``, the demo's two processes walking back and
  forth in real time for 30 minutes, measured.

Only the harness joins the two sides: it is the one part of ``lddaemon`` that
imports ``sim_robot`` and reads ``SIM_TRUTH`` (tests/test_architecture.py).
"""
