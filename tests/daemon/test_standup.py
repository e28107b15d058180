"""Stand-up and sit-down: rest-to-rest joint moves to the stance and the sitting posture."""

from __future__ import annotations

import numpy as np

from lddaemon.control.controllers import ControllerSpec
from lddaemon.control.whole_body import WholeBodyReference
from lddaemon.core import robot
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.standup import PostureMove

CFGS = load_configs()
PERIOD = CFGS.daemon.period_s


def run_move(move: PostureMove) -> list[WholeBodyReference]:
    """Sample the move period by period until done; the references, copied."""
    refs = []
    while not move.done:
        ref = WholeBodyReference.zeros()
        move.reference(ref)
        refs.append(ref)
    return refs


def test_standing_up_goes_from_the_measured_joints_to_the_stance_in_standup_s():
    b = CFGS.daemon.behaviour
    move = PostureMove(CFGS.planner, b, ControllerSpec.parse(CFGS.daemon.standup_controller), PERIOD)
    assert move.spec.name == CFGS.daemon.standup_controller and not move.done
    q0 = move.sit_q + 0.1
    move.stand_up(q0)
    refs = run_move(move)
    assert len(refs) == round(b.standup_s / PERIOD)
    np.testing.assert_allclose(refs[-1].q_d, move.stand_q, atol=1e-12)
    np.testing.assert_allclose(refs[-1].qd_d, 0.0, atol=1e-12)  # at rest at the end
    first_step = np.abs(refs[0].q_d - q0).max()
    assert 0 < first_step < 1e-3  # starts at rest from where the joints are
    for ref in refs:
        assert ref.stance.all() and not ref.vdot_d[:robot.NV_BASE].any()  # four feet, quasi-static


def test_sitting_down_starts_from_the_set_points_commanded_and_ends_at_the_sitting_posture():
    b = CFGS.daemon.behaviour
    move = PostureMove(CFGS.planner, b, ControllerSpec.parse(CFGS.daemon.standup_controller), PERIOD)
    move.sit_down(move.stand_q)
    refs = run_move(move)
    assert len(refs) == round(b.sit_s / PERIOD)
    np.testing.assert_allclose(refs[-1].q_d, move.sit_q, atol=1e-12)
