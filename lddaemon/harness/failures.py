"""Why a lockstep run failed, from the simulator's truth (issue 15, item 1).

A :class:`ContactLog` looks at the MuJoCo contacts after every host period of a memq
lockstep run (the simulator is in this process: :func:`~lddaemon.harness.lockstep.lockstep_pair`'s
``on_period``) and keeps the *changes*: a foot, a shank or the trunk that starts or stops
touching a terrain feature other than the floor, and where on it: its ``top`` (contact
normal within 45 deg of vertical), an ``edge`` (on a box's top within a foot radius of
its rim) or a ``face`` (a side). A foot that leaves a feature moving down (faster than
``SLIP_SPEED``) slid off it; moving up, it was lifted.

:func:`classify` turns the contact changes before the fall into one cause, the first
that applies within ``WINDOW_S`` before it:

* ``tripped``: a shank or the trunk against a feature, or a foot against its face;
* ``slipped off``: a foot slid off a feature;
* ``landed on edge``: a foot came down on a feature's edge;
* ``tipped over after landing``: feet on features' tops only, and the robot fell;
* ``fell, no feature touched``: the robot fell with none touched in the window
  (``fell before the feature`` if it never touched one);

and, without a fall: ``stopped`` (CONTROL_ERROR: an IK or model failure), ``blocked``
(no foothold within reach), ``stalled`` (the walk ended short of its goal, or not at
all), ``none`` (it reached its goal, or walked its course). Causes are counted by the
tools (``tools/table1.py``) per cell; a tool's pass test stays its own.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lddaemon.core import robot
from sim_robot.world import TRUNK_GEOM, foot_geom_name, shank_geom_name

# [s] before the fall searched for its cause: a crawl step lasts about 0.3 s; the fall
# itself (trunk or knee down) comes 0.3-1 s after what started it.
WINDOW_S = 1.5
# [m/s] downward speed of a foot leaving a feature above which it slid off (a lifted
# foot leaves upward; a slip off a 3 cm edge falls at 0.2-0.8 m/s).
SLIP_SPEED = 0.05
# cos 45 deg: a contact normal closer to vertical is on a top.
TOP_COS = float(np.cos(np.radians(45.0)))
CAUSES = ("tripped", "slipped off", "landed on edge", "tipped over after landing",
          "fell, no feature touched", "fell before the feature", "stopped", "blocked", "stalled", "none")


@dataclass(frozen=True)
class ContactEvent:
    """A robot part starting (``on``) or ending contact with a terrain feature at ``t`` [s].

    ``part``: "foot", "shank" or "trunk"; ``leg`` API index (-1 for the trunk);
    ``feature``: the terrain geom's name; ``where``: "top", "edge" or "face" (at the
    start; at the end, where it was last); ``vz`` [m/s]: the part's vertical speed (W)
    when the contact ended (0 at a start); ``perceived``: the feature is in the height map.
    """

    t: float
    on: bool
    part: str
    leg: int
    feature: str
    where: str
    vz: float
    perceived: bool


@dataclass
class ContactLog:
    """Contact changes between the robot and the terrain features of one run (see the module).

    :meth:`sample` after every period with the simulator's :class:`~sim_robot.sim.SimRobot`.
    """

    events: list[ContactEvent] = field(default_factory=list)
    _parts: dict | None = None  # robot geom id -> (part, leg)
    _bodies: dict = field(default_factory=dict)  # (part, leg) -> its body id
    _features: dict = field(default_factory=dict)  # terrain geom id -> name
    _perceived: dict = field(default_factory=dict)  # terrain geom name -> in the height map
    _now: dict = field(default_factory=dict)  # (part, leg, feature) -> where (last seen)

    def _index(self, sim) -> None:
        m = sim.model
        named = [("trunk", -1, TRUNK_GEOM)] + [(part, leg, name(leg)) for leg in range(robot.NUM_LEGS)
                                               for part, name in (("foot", foot_geom_name),
                                                                  ("shank", shank_geom_name))]
        self._parts = {}
        for part, leg, name in named:
            g = m.geom(name).id
            self._parts[g] = (part, leg)
            self._bodies[(part, leg)] = int(m.geom_bodyid[g])
        for g in range(m.ngeom):
            name = m.geom(g).name
            if name.startswith("terrain_"):
                self._features[g] = name
                self._perceived[name] = bool(sim.scenario.features[_feature_key(name, sim)].perceived)

    def sample(self, sim) -> None:
        """Record what changed since the last period (``sim``: the SimRobot)."""
        if self._parts is None:
            self._index(sim)
        m, d = sim.model, sim.data
        seen: dict = {}
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            for g_part, g_feat in ((g1, g2), (g2, g1)):  # the robot's geom may come first or second
                part, feat = self._parts.get(g_part), self._features.get(g_feat)
                if part is not None and feat is not None:
                    break
            else:
                continue
            key = (*part, feat)
            where = _where(m, d, g_feat, np.array(c.pos), float(abs(c.frame[2])))
            # Several contact points of one pair: the worst place counts (face > edge > top).
            if key not in seen or _RANK[where] > _RANK[seen[key]]:
                seen[key] = where
        t = float(sim.t)
        for key, where in seen.items():
            if key not in self._now:
                self.events.append(ContactEvent(t, True, *key, where, 0.0, self._perceived[key[2]]))
            self._now[key] = where
        for key in [k for k in self._now if k not in seen]:
            part, leg, feature = key
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, self._bodies[(part, leg)], vel, 0)
            # vel: [rotation, translation] in W
            self.events.append(ContactEvent(t, False, part, leg, feature, self._now.pop(key),
                                            float(vel[5]), self._perceived[feature]))


_RANK = {"top": 0, "edge": 1, "face": 2}


def _feature_key(geom_name: str, sim) -> str:
    """The scenario feature a terrain geom belongs to (``terrain_<feature>[_<i>|_near|_far]``)."""
    name = geom_name[len("terrain_"):]
    while name not in sim.scenario.features:
        if "_" not in name:
            raise KeyError(f"terrain geom {geom_name} belongs to no feature of {sim.scenario.name}")
        name = name.rpartition("_")[0]
    return name


def _where(m, d, g: int, p_W: np.ndarray, nz: float) -> str:
    """"top", "edge" or "face" of terrain geom ``g`` at the contact point ``p_W`` with a
    normal whose |z| in W is ``nz``."""
    if nz < TOP_COS:
        return "face"
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
        local = d.geom_xmat[g].reshape(3, 3).T @ (p_W - d.geom_xpos[g])
        half = m.geom_size[g]
        if min(half[0] - abs(local[0]), half[1] - abs(local[1])) < robot.FOOT_RADIUS:
            return "edge"
    return "top"


def classify(events: list[ContactEvent], fall_t: float | None, summary: dict) -> dict:
    """The cause of a run's end (module docstring): {"cause", "t_s", "detail"}.

    ``events``: a :class:`ContactLog`'s; ``fall_t`` [s]: when the robot was first seen
    fallen (truth or the daemon's FALL; None: it did not fall); ``summary``: the run's
    :meth:`~lddaemon.harness.experiment.WalkMonitor.summary` (final faults, goal state).
    """
    if fall_t is None:
        if "CONTROL_ERROR" in summary.get("final_faults", ""):
            return {"cause": "stopped", "t_s": None, "detail": summary.get("final_faults", "")}
        reason = summary.get("walk_reason", "")
        if reason.startswith("blocked"):
            return {"cause": "blocked", "t_s": None, "detail": reason}
        done = summary.get("reached") if "reached" in summary else summary.get("walk_ended")
        return {"cause": "none" if done else "stalled", "t_s": None, "detail": reason}
    window = [e for e in events if fall_t - WINDOW_S <= e.t <= fall_t]

    def found(cause: str, e: ContactEvent) -> dict:
        leg = robot.LEGS[e.leg] if e.leg >= 0 else "-"
        return {"cause": cause, "t_s": round(e.t, 3),
                "detail": f"{e.part} {leg} on {e.feature} ({e.where}, "
                          f"{'perceived' if e.perceived else 'unperceived'}), "
                          f"{fall_t - e.t:.2f} s before the fall"}

    for e in window:
        if e.on and (e.part in ("shank", "trunk") or e.where == "face"):
            return found("tripped", e)
    for e in window:
        if not e.on and e.part == "foot" and e.vz < -SLIP_SPEED:
            return found("slipped off", e)
    for e in window:
        if e.on and e.part == "foot" and e.where == "edge":
            return found("landed on edge", e)
    on_top = [e for e in window if e.on and e.part == "foot"]
    if on_top:
        return found("tipped over after landing", on_top[-1])
    earlier = [e for e in events if e.t < fall_t]
    cause = "fell, no feature touched" if earlier else "fell before the feature"
    return {"cause": cause, "t_s": None, "detail": f"fell at {fall_t:.2f} s"}


def cause_counts(rows) -> str:
    """"tripped 2, landed on edge 1": the causes of ``rows`` (run summaries or rows with their
    ``failure``), most common first; "?" for a row without one, "-" for no rows."""
    counts = Counter((r.get("failure") or {}).get("cause", "?") for r in rows)
    return ", ".join(f"{c} {n}" for c, n in counts.most_common()) or "-"
