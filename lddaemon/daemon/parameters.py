"""The daemon's run-time parameters (``lddaemon ctl set|get NAME``): name, unit, bounds.

One table, read by the daemon (:class:`~lddaemon.daemon.operator.OperatorDesk`
checks a SET against it) and by ``lddaemon ctl`` (``ctl set`` / ``ctl get`` with no
name list it), so that the two never disagree. Light on purpose: ``ctl`` imports it.
"""

from __future__ import annotations

from dataclasses import dataclass

from lddaemon.control.controllers import K_F_MAX

# Desired walking speed [m/s]: the one bound of the config and the run-time parameter.
SPEED_RANGE = (0.0, 0.3)
# Straight-ahead walk length [m] the run-time parameter accepts.
WALK_DISTANCE_RANGE = (0.0, 50.0)


@dataclass(frozen=True)
class Parameter:
    """One run-time parameter: ``low`` .. ``high`` [unit], ``low`` excluded if ``low_open``."""

    name: str
    unit: str
    low: float
    high: float
    low_open: bool
    what: str

    @property
    def interval(self) -> str:
        """``(0, 0.3]``."""
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]"

    @property
    def bounds(self) -> str:
        """``(0, 0.3] m/s`` (no unit for a dimensionless one, unit "1")."""
        return self.interval if self.unit == "1" else f"{self.interval} {self.unit}"

    def check(self, value: float) -> None:
        """ValueError naming the bounds unless ``value`` is within them (NaN never is)."""
        above_low = value > self.low if self.low_open else value >= self.low
        if not (above_low and value <= self.high):
            raise ValueError(f"{self.name} must be in {self.bounds}, got {value:g}")


PARAMETERS = {p.name: p for p in (
    Parameter("speed", "m/s", *SPEED_RANGE, True,
              "desired walking speed (also `ctl speed V`); from the next step"),
    Parameter("walk_distance", "m", *WALK_DISTANCE_RANGE, False,
              "how far `ctl start` walks straight ahead"),
    Parameter("k_F", "1", 0.0, K_F_MAX, False,
              "force gain of eq. 9 (dimensionless; the force loop is stable below 1)"),
)}
