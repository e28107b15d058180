"""Foothold error at touch-down measured on simulator truth (the figure of Table I).

The daemon reports its own foothold error (``daemon_status_t.foothold_error``, from its
estimate: VICON + kinematics). This module measures the same thing on truth, from the
wire only: a touch-down is the end of a swing in ``LD_STATUS`` (``swing_leg`` changes), its
planned foothold the last ``touchdown_target`` of that swing; the truth foot
(``sim_truth_t.p_WF``) is read :data:`SETTLE_S` after the planned touch-down, so that the
foot has settled. Used by the recorder (dashboards) and by the harness's walk metrics
(``summary.json``), so the two report the same numbers. Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SETTLE_S = 0.03  # [s] after the planned touch-down before the foot position is read


@dataclass
class Touchdown:
    """One touch-down: ``leg`` (API order), the planned foothold ``target`` and trunk position
    ``trunk_target`` (W, m) at time ``t`` [s, truth clock]; once measured, the truth foot
    ``foot`` (W, m), ``error_m`` = |foot - target| and ``trunk_error_m``, the same with both
    sides relative to the trunk (truth trunk vs trunk_target)."""

    leg: int
    target: np.ndarray
    trunk_target: np.ndarray
    t: float
    foot: np.ndarray | None = None
    error_m: float = float("nan")
    trunk_error_m: float = float("nan")


class TouchdownJudge:
    """Feed :meth:`on_status` with each status and :meth:`on_truth` with each truth message, both
    on the truth clock; :meth:`on_truth` returns the touch-downs measured by then."""

    def __init__(self, settle_s: float = SETTLE_S):
        self.settle_s = settle_s
        self._pending: list[Touchdown] = []
        self._swing_leg = -1
        self._target = np.zeros(3)

    def on_status(self, t: float, swing_leg: int, touchdown_target, trunk_target) -> None:
        """A status at truth time ``t`` [s]: ``swing_leg`` (-1 none), its targets (W, m)."""
        if self._swing_leg >= 0 and swing_leg != self._swing_leg:
            self._pending.append(Touchdown(self._swing_leg, self._target.copy(),
                                           np.asarray(trunk_target, dtype=float).copy(), t))
        self._swing_leg = swing_leg
        if swing_leg >= 0:
            self._target[:] = touchdown_target

    def on_truth(self, t: float, p_WF: np.ndarray, p_WB: np.ndarray) -> list[Touchdown]:
        """Truth at ``t`` [s]: feet ``p_WF`` (4, 3) and trunk ``p_WB`` (3,) in W [m]."""
        done = []
        while self._pending and t >= self._pending[0].t + self.settle_s:
            td = self._pending.pop(0)
            td.foot = np.array(p_WF[td.leg], dtype=float)
            td.error_m = float(np.linalg.norm(td.foot - td.target))
            rel = (td.foot - np.asarray(p_WB, dtype=float)) - (td.target - td.trunk_target)
            td.trunk_error_m = float(np.linalg.norm(rel))
            done.append(td)
        return done
