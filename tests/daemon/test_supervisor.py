"""The daemon's state machine: transitions, latched faults, fault edges."""

from __future__ import annotations

from lddaemon.daemon.supervisor import LOW_POWER_AFTER_S, Fault, Faults, Mode, Requests, Supervisor

DT = 0.01
NO_FAULT = Fault(0)


def make(**kw) -> Supervisor:
    args = dict(auto_stand=True, auto_walk=True, sit_after_walk=True, balance_s=0.5, limp_after_s=1.0)
    args.update(kw)
    return Supervisor(**args)


def step(sv: Supervisor, observed=NO_FAULT, req: Requests | None = None, **progress) -> Mode:
    flags = dict(robot_seen=True, standup_done=False, walk_done=False, stop_point_reached=False,
                 sit_done=False)
    flags.update(progress)
    return sv.step(DT, observed, req or Requests(), **flags)


def test_full_course_sequence():
    sv = make()
    assert step(sv, robot_seen=False) == Mode.WAITING
    assert step(sv) == Mode.STANDING_UP and sv.entered
    assert step(sv) == Mode.STANDING_UP and not sv.entered
    assert step(sv, standup_done=True) == Mode.BALANCING
    modes = [step(sv) for _ in range(60)]
    assert Mode.WALKING in modes, "auto_walk starts the course after balance_s"
    assert step(sv, walk_done=True) == Mode.SITTING
    assert step(sv, sit_done=True) == Mode.LIMP
    # The automatic course runs once: standing again does not re-walk by itself.
    assert step(sv, req=Requests(stand=True)) == Mode.STANDING_UP
    step(sv, standup_done=True)
    assert all(step(sv) == Mode.BALANCING for _ in range(100))


def test_stop_while_walking_waits_for_the_stop_point():
    sv = make(auto_walk=False)
    step(sv)
    step(sv, standup_done=True)
    assert step(sv, req=Requests(start=True)) == Mode.WALKING
    assert step(sv, req=Requests(stop=True)) == Mode.STOPPING
    assert step(sv) == Mode.STOPPING
    assert step(sv, stop_point_reached=True) == Mode.BALANCING


def test_stale_state_goes_safe_and_is_not_latched():
    sv = make(auto_walk=False)
    step(sv)
    step(sv, standup_done=True)
    assert step(sv, Fault.STALE_STATE) == Mode.SAFE
    assert sv.faults.started == Fault.STALE_STATE
    assert step(sv) == Mode.BALANCING
    assert sv.faults.cleared == Fault.STALE_STATE


def test_fall_is_latched_then_limp_until_reset():
    sv = make(auto_walk=False)
    step(sv)
    step(sv, standup_done=True)
    assert step(sv, Fault.FALL) == Mode.SAFE
    for _ in range(int(1.0 / DT) + 1):
        mode = step(sv)  # the tilt is gone but FALL stays latched
    assert mode == Mode.LIMP and sv.faults.active & Fault.FALL
    assert step(sv, req=Requests(stand=True)) == Mode.LIMP, "no stand-up while a fall is latched"
    assert step(sv, req=Requests(reset=True)) == Mode.WAITING
    assert not sv.faults.active


def test_estop_latches_from_any_mode():
    sv = make()
    step(sv)
    assert step(sv, req=Requests(estop=True)) == Mode.SAFE
    assert sv.faults.active & Fault.ESTOP
    assert step(sv) == Mode.SAFE


def test_fault_edges_are_reported_once():
    f = Faults()
    f.update(Fault.BAD_INPUT)
    assert f.started == Fault.BAD_INPUT and not f.cleared
    f.update(Fault.BAD_INPUT)
    assert not f.started and not f.cleared
    f.update(Fault(0))
    assert f.cleared == Fault.BAD_INPUT and not f.started


def test_short_stall_resumes_the_interrupted_mode():
    sv = make(auto_walk=False, resume_s=0.5)
    step(sv)
    step(sv, standup_done=True)
    step(sv, req=Requests(start=True))
    assert step(sv, Fault.STALE_STATE) == Mode.SAFE
    for _ in range(10):  # 100 ms stall
        step(sv, Fault.STALE_STATE)
    assert step(sv) == Mode.WALKING and not sv.entered, "the walk carries on, plan kept"


def test_a_stop_during_a_stall_stops_the_resumed_walk():
    """make test, session 11: the machine stalled the simulator while walking (SAFE), the
    operator's STOP came during the stall and was dropped, and the walk resumed and went on.
    A STOP in the stall, or in the tick that resumes, ends the resumed walk at its next
    four-leg stance; after a stall without one the walk goes on."""
    for stop_at in range(3):  # in the first stall tick, in the stall, in the tick that resumes
        sv = make(auto_walk=False, resume_s=0.5)
        step(sv)
        step(sv, standup_done=True)
        step(sv, req=Requests(start=True))
        ticks = [Fault.STALE_STATE] * 5 + [NO_FAULT]
        stop_tick = (0, 2, 5)[stop_at]
        for k, observed in enumerate(ticks):
            mode = step(sv, observed, Requests(stop=k == stop_tick))
        assert mode == Mode.STOPPING and not sv.entered, stop_at
        assert step(sv, stop_point_reached=True) == Mode.BALANCING


def test_long_outage_stands_up_again():
    sv = make(auto_walk=False, resume_s=0.5)
    step(sv)
    step(sv, standup_done=True)
    step(sv, req=Requests(start=True))
    for _ in range(100):  # 1 s
        step(sv, Fault.STALE_STATE)
    assert step(sv) == Mode.STANDING_UP


def test_undervoltage_finishes_the_step_sits_and_goes_limp():
    """issue 17 item 7: a low battery ends the walk at its next stop point (the step in
    flight is finished), the robot sits down and goes limp, and it is not stood up again
    while the robot reports UNDERVOLTAGE (for LOW_POWER_AFTER_S: a sag under peak torque is
    not a low battery)."""
    low = Fault.ROBOT_UNDERVOLTAGE
    n_low = round(LOW_POWER_AFTER_S / DT)
    sv = make(auto_walk=False, sit_after_walk=False)
    step(sv)
    assert step(sv, low) == Mode.STANDING_UP  # a sag: stands up on
    step(sv, standup_done=True)
    assert step(sv, req=Requests(start=True)) == Mode.WALKING
    for _ in range(3):  # sags with breaks between them
        assert all(step(sv, low) == Mode.WALKING for _ in range(n_low - 1))
        assert step(sv) == Mode.WALKING
    assert all(step(sv, low) == Mode.WALKING for _ in range(n_low - 1))
    assert step(sv, low) == Mode.STOPPING
    assert all(step(sv, low) == Mode.STOPPING for _ in range(10))  # the step goes on
    assert step(sv, low, stop_point_reached=True) == Mode.BALANCING
    assert step(sv, low) == Mode.SITTING
    assert step(sv, low, sit_done=True) == Mode.LIMP
    assert step(sv, low, req=Requests(stand=True)) == Mode.LIMP  # refused while the battery is low
    assert step(sv, req=Requests(stand=True)) == Mode.STANDING_UP  # charged (or replaced)
    assert all(step(sv, low) == Mode.STANDING_UP for _ in range(n_low - 1))
    assert step(sv, low) == Mode.SITTING  # not while standing up either
    # a walk that reaches its goal as the battery runs low sits down too
    sv = make(auto_walk=False, sit_after_walk=False)
    step(sv)
    step(sv, standup_done=True)
    step(sv, req=Requests(start=True))
    for _ in range(n_low - 1):
        step(sv, low)
    assert step(sv, low, walk_done=True) == Mode.SITTING


def test_degraded_link_stops_the_walk_and_it_goes_on_when_the_link_is_good():
    """issue 17 item 4: LINK_DEGRADED ends a walk at its next stop point (the step in flight
    is finished) and stands; no walk starts while it lasts; when it clears the walk the link
    stopped goes on (resuming_walk on that first WALKING tick), and an operator STOP forgets it."""
    bad = Fault.LINK_DEGRADED
    sv = make(auto_walk=False, sit_after_walk=False)
    step(sv)
    step(sv, standup_done=True)
    assert step(sv, bad, req=Requests(start=True)) == Mode.BALANCING  # not on a degraded link
    assert step(sv, req=Requests(start=True)) == Mode.WALKING and not sv.resuming_walk
    assert step(sv, bad) == Mode.STOPPING
    assert all(step(sv, bad) == Mode.STOPPING for _ in range(10))  # the step goes on
    assert step(sv, bad, stop_point_reached=True) == Mode.BALANCING
    assert all(step(sv, bad) == Mode.BALANCING for _ in range(100))
    assert step(sv) == Mode.WALKING and sv.resuming_walk and sv.entered
    assert step(sv) == Mode.WALKING and not sv.resuming_walk
    # the link back before the stop point: the walk goes on at it
    assert step(sv, bad) == Mode.STOPPING
    assert step(sv, stop_point_reached=True) == Mode.WALKING and sv.resuming_walk
    # STOP while the link holds the walk: it does not go on
    step(sv, bad)
    step(sv, bad, stop_point_reached=True)
    assert step(sv, bad, req=Requests(stop=True)) == Mode.SITTING
    sv = make(auto_walk=False, sit_after_walk=False)
    step(sv)
    step(sv, standup_done=True)
    step(sv, req=Requests(start=True))
    step(sv, bad, req=Requests(stop=True))
    step(sv, bad, stop_point_reached=True)
    assert all(step(sv) == Mode.BALANCING for _ in range(10))


def test_lost_link_sits_down_and_stands_up_again_when_the_link_is_good():
    """LINK_LOST: the walk stops at its next stop point, the robot sits and stays seated (not
    limp: a limp robot rests on its knees) while it lasts; when the link is good again it
    stands up and the walk goes on."""
    lost = Fault.LINK_LOST
    sv = make(auto_walk=False, sit_after_walk=False)
    step(sv)
    step(sv, standup_done=True)
    step(sv, req=Requests(start=True))
    assert step(sv, lost) == Mode.STOPPING
    assert step(sv, lost, stop_point_reached=True) == Mode.BALANCING
    assert step(sv, lost) == Mode.SITTING
    assert all(step(sv, lost, sit_done=True) == Mode.SITTING for _ in range(100))
    assert step(sv, lost, req=Requests(stand=True)) == Mode.SITTING  # refused while the link is lost
    assert step(sv, Fault.LINK_DEGRADED, sit_done=True) == Mode.SITTING  # not yet good
    assert step(sv, sit_done=True) == Mode.STANDING_UP
    assert step(sv, standup_done=True) == Mode.BALANCING
    assert step(sv) == Mode.WALKING and sv.resuming_walk
    # lost while standing up: sits down; a robot the link did not sit down stays limp
    sv = make(auto_walk=False)
    step(sv)
    assert step(sv, lost) == Mode.SITTING
    assert step(sv, lost) == Mode.SITTING
    assert step(sv) == Mode.STANDING_UP  # good again before it sat: up again at once
    # a low battery while seated for the link: limp after all
    assert step(sv, lost) == Mode.SITTING
    step(sv, lost | Fault.ROBOT_UNDERVOLTAGE, sit_done=True)
    assert all(step(sv, lost | Fault.ROBOT_UNDERVOLTAGE, sit_done=True) == Mode.SITTING
               for _ in range(round(LOW_POWER_AFTER_S / DT) - 2))
    assert step(sv, lost | Fault.ROBOT_UNDERVOLTAGE, sit_done=True) == Mode.LIMP
    sv = make(auto_walk=False)
    step(sv)
    step(sv, standup_done=True)
    step(sv, req=Requests(stop=True))
    step(sv, sit_done=True)
    assert all(step(sv) == Mode.LIMP for _ in range(10))
    assert step(sv, lost) == Mode.LIMP
    assert all(step(sv) == Mode.LIMP for _ in range(10))


def _walking() -> Supervisor:
    sv = make(resume_s=0.5)
    step(sv)
    step(sv, standup_done=True)
    while step(sv) != Mode.WALKING:
        pass
    return sv


def test_safe_from_a_walk_lands_first_for_a_stale_input_or_an_estop_only():
    """Supervisor.landing (F28): the swing foot set down on the plan before SAFE's hold."""
    for fault in (Fault.STALE_STATE, Fault.STALE_MOCAP, Fault.ESTOP):
        sv = _walking()
        assert step(sv, fault) == Mode.SAFE and sv.safe_from == Mode.WALKING and sv.landing(), fault
        for _ in range(round(0.5 / DT) - 1):
            step(sv, fault)
        assert sv.landing(), fault  # for resume_s ...
        step(sv, fault)
        assert not sv.landing(), fault  # ... then the hold
    for fault in (Fault.FALL, Fault.CONTROL_ERROR, Fault.ROBOT_KILLSWITCH,
                  Fault.STALE_STATE | Fault.FALL):
        sv = _walking()
        assert step(sv, fault) == Mode.SAFE and not sv.landing(), fault
    sv = _walking()
    step(sv, Fault.STALE_STATE)
    assert sv.landing()
    step(sv, Fault.STALE_STATE | Fault.FALL)  # a fall during the landing ends it
    assert not sv.landing()
    sv = make()  # not from a walk: balancing
    step(sv)
    step(sv, standup_done=True)
    assert step(sv, Fault.STALE_STATE) == Mode.SAFE and sv.safe_from == Mode.BALANCING
    assert not sv.landing()


def test_a_landing_is_decided_when_safe_starts_and_revoked_for_good():
    # A failed controller first (not a landing fault), then a stale state alone: no landing,
    # though only landing faults are left (the landing never started: Walker.land unarmed).
    sv = _walking()
    step(sv, Fault.CONTROL_ERROR)
    assert not sv.landing()
    assert step(sv, Fault.STALE_STATE) == Mode.SAFE and not sv.landing()
    # The shell's forced SAFE (an exception in the tick) never lands, whatever follows.
    sv = _walking()
    sv.force(Mode.SAFE)
    assert step(sv, Fault.STALE_STATE) == Mode.SAFE and not sv.landing()
    # A new SAFE from a walk is decided anew.
    sv = _walking()
    step(sv, Fault.ESTOP | Fault.ROBOT_KILLSWITCH)
    assert not sv.landing()
    assert step(sv, Fault.ESTOP) == Mode.SAFE and not sv.landing()  # latched e-stop, kill switch gone
