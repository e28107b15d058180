"""Moved to :mod:`lddaemon.harness.experiment`; this name stays importable."""

from lddaemon.harness.experiment import WalkMonitor, run_lockstep_walk  # noqa: F401
