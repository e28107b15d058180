"""The walker in real time (lddaemon/daemon/walking.py): the loop never waits for a plan.

Simulator and daemon in lockstep over memq:// (reproducible), the walker switched to its
real-time rule (``wait`` False) and the planner process's answers made to look slow by
as many ticks as wanted.
"""

from __future__ import annotations

import ldlcm
import pytest


class _Slow:
    """A plan's future that says "not done" for its first ``ticks`` asks (one per tick
    of the daemon that waits on it), then waits for the plan: real-time planning made
    as slow as wanted, deterministically."""

    def __init__(self, future, ticks: int):
        self.future, self.left = future, ticks

    def done(self) -> bool:
        self.left -= 1
        if self.left >= 0:
            return False
        self.future.result()
        return True

    def result(self, timeout=None):
        return self.future.result(timeout)

    def cancel(self) -> bool:
        return self.future.cancel()


def _real_time_walk(monkeypatch, start_ticks: int, replan_ticks: int, sim_s: float,
                    stop_when_planning: bool = False):
    """Stand up and walk 1 m (flat, LG-F/ID, lockstep over memq) with a real-time walker
    (``wait`` False) whose first plan says not done for ``start_ticks`` ticks and each
    replanning for ``replan_ticks`` ticks past its lift-off; the statuses and the walker.
    ``stop_when_planning``: an operator STOP at the first status in phase "planning"."""
    from ldlcm import daemon_status_t, operator_command_t

    from lddaemon.core import protocol, transport
    from lddaemon.daemon import planner_process
    from lddaemon.daemon.config import load_configs
    from lddaemon.harness.lockstep import LockstepPair

    real, first = planner_process.submit, []

    def slow(fn, *args):
        ticks = replan_ticks if first else start_ticks
        first.append(fn)
        return _Slow(real(fn, *args), ticks)

    monkeypatch.setattr(planner_process, "submit", slow)
    tp = transport.Transport("memq://")
    cfgs = load_configs("daemon", {"behaviour.auto_walk": True, "behaviour.balance_s": 0.5,
                                   "behaviour.walk_distance_m": 1.0})
    pair = LockstepPair(tp, cfgs, "flat", seed=0)
    pair.daemon.walker.wait = False
    statuses = tp.subscribe(transport.CH_STATUS, daemon_status_t)
    seen = []
    try:
        while pair.runner.sim.t < sim_s:
            pair.period()
            if (s := statuses.take()) is not None:
                seen.append((s.mode, s.phase, s.fault_names, tuple(pair.daemon.command.msg.q_d)))
                if stop_when_planning and s.phase == "planning":
                    stop_when_planning = False
                    stop = operator_command_t()
                    stop.seq, stop.command = protocol.next_operator_seq(0), operator_command_t.STOP
                    tp.publish(transport.CH_OPERATOR, stop)
        return seen, pair.daemon.walker, pair.daemon.behaviour.distance
    finally:
        pair.daemon.close()
        tp.close()


def test_real_time_a_walk_starts_when_its_first_plan_is_in(monkeypatch):
    """The first plan from rest (15-40 ms, more under load) is not made in the tick: the
    robot holds its posture in WALKING, phase "planning", until the plan is in; then it
    walks (made in the tick, it froze the robot's watchdog at walk starts under load)."""
    seen, walker, distance = _real_time_walk(monkeypatch, start_ticks=25, replan_ticks=0, sim_s=7.0)
    walking = [s for s in seen if s[0] == ldlcm.daemon_status_t.WALKING]
    planning = [s for s in walking if s[1] == "planning"]
    assert len(planning) == 25  # exactly the ticks the plan said not done
    assert walking[:25] == planning  # first, and the posture held all along
    assert len({s[3] for s in planning}) == 1
    assert distance > 0.25 and not any("FALL" in s[2] for s in seen)


def test_real_time_a_late_replanning_joins_late_or_is_given_up(monkeypatch):
    """A replanning not in at its lift-off: the plan in force goes on and the new one
    joins 2 ticks late (the walk reaches its goal); one later than REPLAN_LATE_S is
    given up each time: the plan in force ends the walk short, on four legs."""
    from lddaemon.daemon.walking import REPLAN_LATE_S

    seen, walker, distance = _real_time_walk(monkeypatch, start_ticks=0, replan_ticks=2, sim_s=22.0)
    assert len(walker.late_joins) >= 20 and walker.given_up == 0
    assert all(0.01 < t <= 0.03 + 1e-9 for t in walker.late_joins)
    assert walker.goal_state == ldlcm.daemon_status_t.GOAL_REACHED
    assert not any("FALL" in s[2] for s in seen)

    late = round(REPLAN_LATE_S / 0.01) + 1
    seen, walker, distance = _real_time_walk(monkeypatch, start_ticks=0, replan_ticks=late, sim_s=9.0)
    assert walker.given_up >= 2 and not walker.late_joins
    assert 0.1 < distance < 0.7  # the first plan's three pairs, then a stop
    assert seen[-1][0] == ldlcm.daemon_status_t.BALANCING and not any("FALL" in s[2] for s in seen)


def test_the_walkers_histories_are_bounded(monkeypatch):
    """A daemon runs for days: the replannings' times and the late joins keep only the
    last HISTORY (lists of every one grew without a bound)."""
    from lddaemon.daemon import walking

    monkeypatch.setattr(walking, "HISTORY", 3)
    seen, walker, distance = _real_time_walk(monkeypatch, start_ticks=0, replan_ticks=2, sim_s=8.0)
    assert distance > 0.3  # a dozen steps, each replanned: more than three
    assert len(walker.replan_times_ms) == 3 and len(walker.late_joins) == 3
    assert all(0.01 < t <= 0.03 + 1e-9 for t in walker.late_joins)  # still the latest ones


def test_real_time_a_first_plan_slower_than_its_bound_ends_the_walk(monkeypatch):
    """A first plan not in within START_LATE_S: no walk (reason "planning timed out"), the
    robot balances where it stands."""
    from lddaemon.daemon.walking import START_LATE_S

    seen, walker, distance = _real_time_walk(monkeypatch, start_ticks=round(START_LATE_S / 0.01) + 20,
                                             replan_ticks=0, sim_s=5.0)
    assert walker.reason == "planning timed out" and walker.plan is None
    assert walker.goal_state == ldlcm.daemon_status_t.GOAL_ABANDONED
    assert seen[-1][0] == ldlcm.daemon_status_t.BALANCING and distance < 0.01


def test_real_time_a_stop_while_the_first_plan_is_made_abandons_the_walk(monkeypatch):
    """A STOP before the walk's first plan is in: the plan is abandoned (its answer, when
    it comes, is dropped), the robot balances where it stood and never takes a step."""
    seen, walker, distance = _real_time_walk(monkeypatch, start_ticks=50, replan_ticks=0, sim_s=5.0,
                                             stop_when_planning=True)
    modes = [s[0] for s in seen]
    assert ldlcm.daemon_status_t.STOPPING in modes
    assert seen[-1][0] == ldlcm.daemon_status_t.BALANCING and not walker.starting
    assert walker.plan is None and distance < 0.01
    assert sum(s[1] == "planning" for s in seen) < 5  # abandoned, not waited out


class _Pending:
    """A plan's future still being made (cancel only)."""

    cancelled = False

    def cancel(self) -> bool:
        self.cancelled = True
        return True


def test_a_landing_gives_up_a_replanning_late_for_its_lift_off():
    """Walker.land (F28): in real time a replanning may be pending past its lift-off; after a
    landing it would join a whole swing late, in the middle of its own swing: given up. A
    replanning for a lift-off still ahead is kept. The landing stops 1 us short of the touch-down."""
    from lddaemon.daemon.config import load_configs
    from lddaemon.daemon.walking import LAND_SHORT_S, Walker
    from lddaemon.planning.references import plan_to_goal, standing_stance

    cfg = load_configs("daemon").planner
    w = Walker(cfg, 0.01, (0.03, 0.05), wait=False)
    p_WB = (0.0, 0.0, cfg.trunk_height)
    w.plan = plan_to_goal(standing_stance(cfg, p_WB), p_WB, 0.0, (0.5, 0.0, 0.0), cfg, 0.08)
    ph = next(p for p in w.plan.cog.phases if p.swing_leg >= 0)
    w.t = 0.5 * (ph.t0 + ph.t1)
    late, ahead = _Pending(), _Pending()
    w._job = (ph.t0, late)  # its lift-off was this swing's: late
    w.land()
    assert w._job is None and late.cancelled and w.given_up == 1
    w._job = (ph.t1, ahead)
    w.land()
    assert w._job == (ph.t1, ahead) and not ahead.cancelled and w.given_up == 1
    while not w.coast():
        pass
    assert abs(w.t - (ph.t1 - LAND_SHORT_S)) < 1e-12


@pytest.mark.parametrize("load_transfer_s", [0.0, 0.04])
def test_each_stance_foot_stands_where_it_was_measured_once_per_stance(load_transfer_s):
    """Issue 13 item 3: at each replanning a foot that stands (and has not been measured
    since its touch-down) is moved in the plan in force to where it is measured, seen
    through the drift; the stance legs then hold the trunk relative to the real feet.
    Later measurements of the same stance do not move it (a stance foot does not follow
    the trunk estimate's wobble); after its next swing it is measured again, not while it is
    still taking up its load (a load transfer, docs/planning.md)."""
    import dataclasses

    import numpy as np

    from lddaemon.daemon.config import load_configs
    from lddaemon.daemon.walk_command import WalkCommand
    from lddaemon.daemon.walking import Walker
    from lddaemon.planning.references import plan_to_goal, standing_stance

    cfg = dataclasses.replace(load_configs("daemon").planner, load_transfer_s=load_transfer_s)
    w = Walker(cfg, 0.01, (0.03, 0.05), wait=True)
    p_WB = (0.0, 0.0, cfg.trunk_height)
    w.set_command(WalkCommand(goal=(0.6, 0.0, 0.0)))
    w.plan = plan_to_goal(standing_stance(cfg, p_WB), p_WB, 0.0, (0.6, 0.0, 0.0), cfg, 0.08)
    # The real feet: the reference's, FR 6 mm ahead and HL 4 mm outward (not a rigid
    # motion: the drift's fit cannot take it), FL 25 mm back (caught on something: farther
    # than stance_measured_max_m, it keeps its foothold); later HR 5 mm to the left as well.
    off = np.zeros((4, 3))
    off[1, 0], off[2, 1], off[0, 0] = 0.006, 0.004, -0.025
    ref0 = w.plan.feet_at(0.0)[:, :2].copy()
    seen = []  # per replanning: feet measured (reference frame), re-based flags, plan's feet
    try:
        while len(seen) < 5:
            ph = w.plan.phase_at(w.t)
            measured = w.plan.feet_at(w.t) + off
            if ph.swing_leg >= 0:
                measured[ph.swing_leg] = np.nan  # in the air: not measured
            job = w._job
            w.advance(measured, 0.08, None, replan=True)
            if w._job is not None and w._job is not job:  # a replanning was submitted
                seen.append(([w.to_reference(m)[:2] for m in measured], w._rebased.copy(),
                             w.plan.feet_at(w.t)[:, :2].copy(), ph.swing_leg))
                off[3, 1] = 0.005
    finally:
        w.close()
    meas0, rebased0, feet0, _ = seen[0]
    lifted = [leg for leg in range(4) if not rebased0[leg]]
    assert len(lifted) == 1  # the foot lifting off at the first replanning's lift-off
    assert lifted != [0]
    np.testing.assert_array_equal(feet0[0], ref0[0])  # FL: too far off, not moved
    for leg in set(range(1, 4)) - set(lifted):  # stand where measured; tolerance: rounding of the maps
        np.testing.assert_allclose(feet0[leg], meas0[leg], atol=1e-12)
    meas1, _, feet1, swinging1 = seen[1]
    kept = [leg for leg in range(4) if rebased0[leg] and leg != swinging1]
    assert 3 in kept
    for leg in kept:
        np.testing.assert_allclose(feet1[leg], feet0[leg], atol=1e-12)  # not moved again
    assert np.hypot(*(meas1[3] - feet1[3])) > 0.002  # measured elsewhere now (2.6 mm after the fit)
    # The next replanning comes while that foot is in the air, or (a transfer) takes up its
    # load, landed 10 ms before: not measured yet, it has not settled.
    assert not seen[1][1][lifted[0]]
    later = next(k for k in range(2, len(seen)) if seen[k][1][lifted[0]])
    np.testing.assert_allclose(seen[later][2][lifted[0]], seen[later][0][lifted[0]], atol=1e-12)
