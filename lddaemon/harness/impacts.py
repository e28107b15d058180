"""What the unexpected contact did: peak leg force and trunk pitch rate (issue 15, item 3).

The paper's claim for low gains and force control is compliance on contact: a leg that
meets an unperceived obstacle gives way instead of pushing the robot over. A memq lockstep
run measures it from the simulator's truth at the servo rate (400 Hz; a 100 Hz sample
misses an impact's peak): :class:`ImpactLog` samples after every servo tick
(:func:`~lddaemon.harness.lockstep.lockstep_pair`'s ``on_tick``) the terrain's force on each
lower leg (foot and shank, :meth:`sim_robot.sim.SimRobot.leg_contact_force_W`) and the
trunk's pitch rate; :func:`impact_summary` takes the first contact of a robot part with an
unperceived feature (a :class:`~lddaemon.harness.failures.ContactLog` event) and reports,
over ``WINDOW_S`` after it, the peak force on that leg and the peak |pitch rate|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lddaemon.core import robot
from lddaemon.harness.failures import ContactEvent

#: [s] after the first unexpected contact searched for its peaks: the touch, the leg's
#: give and the trunk's answer (a crawl step lasts about 0.3 s).
WINDOW_S = 0.3
#: [s] before the contact event included: ContactLog sees a contact at the end of the host
#: period (10 ms) in which it began.
LEAD_S = 0.01


@dataclass
class ImpactLog:
    """Per servo tick: time [s], |force of the terrain| on each lower leg [N] (4,), trunk
    pitch rate [rad/s] (about the trunk's y axis). :meth:`sample` with the SimRobot."""

    t: list[float] = field(default_factory=list)
    force_N: list[np.ndarray] = field(default_factory=list)
    pitch_rate: list[float] = field(default_factory=list)

    def sample(self, sim) -> None:
        self.t.append(float(sim.t))
        self.force_N.append(np.linalg.norm(sim.leg_contact_force_W(), axis=1))
        self.pitch_rate.append(float(sim.data.qvel[4]))  # free joint: w_WB_B, y = pitch


def impact_summary(events: list[ContactEvent], log: ImpactLog) -> dict | None:
    """The first unexpected contact (a foot, shank or the trunk starting to touch an
    unperceived feature) and its peaks: {"t_s", "part", "leg", "where", "peak_force_N",
    "peak_pitch_rate_deg_s"}; None if the run met no unperceived feature. For the trunk the
    force is the largest over the legs."""
    first = next((e for e in events if e.on and not e.perceived), None)
    if first is None or not log.t:
        return None
    t = np.asarray(log.t)
    window = (t >= first.t - LEAD_S) & (t <= first.t + WINDOW_S)
    if not window.any():
        return None
    forces = np.asarray(log.force_N)[window]
    leg_force = forces[:, first.leg] if first.leg >= 0 else forces.max(axis=1)
    pitch_rate = np.abs(np.asarray(log.pitch_rate)[window])
    return {"t_s": round(first.t, 3), "part": first.part,
            "leg": robot.LEGS[first.leg] if first.leg >= 0 else "-", "where": first.where,
            "peak_force_N": round(float(leg_force.max()), 2),
            "peak_pitch_rate_deg_s": round(math.degrees(float(pitch_rate.max())), 2)}
