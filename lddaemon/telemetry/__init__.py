"""Telemetry: the LCM traffic recorded to rerun, beside the 100 Hz loop, never in it.

* :mod:`~lddaemon.telemetry.recorder`: :class:`~lddaemon.telemetry.recorder.TelemetryRecorder`,
  a subscriber that batches the robot protocol, the daemon's status and the
  simulator's truth into rerun columns;
* :mod:`~lddaemon.telemetry.dashboards`: the entity tree and the dashboards (blueprints);
* :mod:`~lddaemon.telemetry.cli`: ``lddaemon-telemetry``, the live recorder as a process.

It reads only the kernel (:mod:`lddaemon.core`): no daemon, no simulator.
"""
