"""External pushes on the trunk: when each configured push acts, and its force (pure numpy).

:class:`PushSchedule` turns config/sim.yaml's ``pushes`` (:class:`~sim_robot.sim_config.PushConfig`)
into the force on the trunk for each servo tick; :class:`~sim_robot.sim.SimRobot` writes it
into MuJoCo's ``xfrc_applied`` (at the trunk's centre of mass, world axes) for the tick's
physics steps. A push starts at the first tick whose start satisfies its trigger and lasts
``round(duration / servo_period)`` whole ticks, so the impulse delivered is ``impulse_W``.
"""

from __future__ import annotations

import math

import numpy as np

from .sim_config import PushConfig


class PushSchedule:
    """The pushes of one run; :meth:`force_W` once per servo tick, in order.

    ``p0_W`` (x, y) [m]: where the trunk was set down (the ``distance`` trigger's origin).
    ``started_s``: per push, the simulated time [s] it started, None until it has.
    """

    def __init__(self, pushes: tuple[PushConfig, ...], servo_period: float, p0_W):
        self.pushes: list[PushConfig] = []
        self._period = servo_period
        self._ticks: list[int] = []
        self._force: list[np.ndarray] = []
        self._p0 = (float(p0_W[0]), float(p0_W[1]))
        self._start_tick: list[int | None] = []
        self._live: list[int] = []  # the pushes not yet over: the only ones a tick looks at
        self._out = np.zeros(3)
        for p in pushes:
            self.add(p)

    def add(self, push: PushConfig) -> None:
        """One more push (an operator's, SIM_PUSH), after the others."""
        self.pushes.append(push)
        self._ticks.append(round(push.duration / self._period))
        self._force.append(np.array(push.force_W))
        self._start_tick.append(None)
        self._live.append(len(self.pushes) - 1)

    @property
    def started_s(self) -> list[float | None]:
        return [None if k is None else round(k * self._period, 6) for k in self._start_tick]

    def _due(self, i: int, tick: int, p_WB) -> bool:
        push = self.pushes[i]
        if push.trigger == "time":
            return tick * self._period >= push.at - 1e-9
        return math.hypot(p_WB[0] - self._p0[0], p_WB[1] - self._p0[1]) >= push.at

    def force_W(self, tick: int, p_WB) -> np.ndarray:
        """(3,) total push force [N] in W over servo tick ``tick`` (its start at
        ``tick * servo_period``), the trunk at ``p_WB`` [m] in W at the tick's start (its
        x and y are read: the free joint's qpos will do).
        The returned array is reused: copy it to keep it."""
        out = self._out
        out[:] = 0.0
        for i in tuple(self._live):
            start = self._start_tick[i]
            if start is None:
                if not self._due(i, tick, p_WB):
                    continue
                self._start_tick[i] = start = tick
            if tick < start + self._ticks[i]:
                out += self._force[i]
            else:
                self._live.remove(i)
        return out
