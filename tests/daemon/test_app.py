"""The daemon's tick: operator requests are consumed by the tick they arrive in; its model."""

from __future__ import annotations

import dataclasses

import ldlcm
import numpy as np
import pytest

from lddaemon.core import protocol, robot, transport
from lddaemon.daemon import app
from lddaemon.daemon.config import load_configs
from lddaemon.daemon.supervisor import Fault, Mode
from lddaemon.model.model_error import ModelError


def test_an_operator_request_in_safe_is_not_kept_and_is_logged(alone, caplog):
    """docs/faults.md, bug 9: START while SAFE is not acted on, not kept for later (a walk
    must not start by itself when the fault clears), and the log says so."""
    daemon = alone.daemon
    daemon.supervisor.force(Mode.SAFE)
    daemon.supervisor.faults.update(Fault.STALE_STATE)
    daemon.requests.start = True
    with caplog.at_level("WARNING", logger="lddaemon"):
        daemon.tick(1_000_000)
    assert "operator start ignored: SAFE" in caplog.text
    assert not daemon.requests.start


def test_a_deliberately_wrong_model_reaches_the_controller_and_is_logged(caplog):
    """Configs.model_error (an experiment's; the simulator stays true): the daemon's dynamics
    model and the drive losses it compensates are the drawn wrong robot, and the log says so."""
    cfgs = load_configs("daemon")
    error = ModelError(mass=0.2, com_m=0.003, drive=0.5, seed=4)
    tp = transport.Transport("memq://")
    with caplog.at_level("WARNING", logger="lddaemon"):
        daemon = app.Daemon(dataclasses.replace(cfgs, model_error=error), tp)
    try:
        assert "deliberately wrong" in caplog.text and "seed 4" in caplog.text
        wrong = error.draw(robot.NUM_BODIES)
        assert daemon.model.total_mass != pytest.approx(robot.TOTAL_MASS, rel=1e-3)
        np.testing.assert_allclose(daemon.wbc.joint_damping,
                                   wrong.robot_config(cfgs.robot).per_joint("damping"), rtol=1e-15)
        assert not np.allclose(daemon.wbc.joint_damping, cfgs.robot.per_joint("damping"))
    finally:
        daemon.close()
        tp.close()


def test_a_replayed_operator_command_is_refused_answered_and_not_acted_on(alone):
    """A recorded LD_OPERATOR command played back (the same bytes again) is dropped by the
    operator rule: answered with the reason, counted, and the request it carried is not set."""
    tp, daemon = alone.tp, alone.daemon
    got = []
    tp.subscribe(transport.CH_PARAM_REPLY, ldlcm.param_reply_t, on_message=got.append)
    cmd = ldlcm.operator_command_t()
    cmd.seq, cmd.command, cmd.name = protocol.next_operator_seq(0), cmd.GET_PARAM, "speed"
    data = cmd.encode()
    tp.publish_raw(transport.CH_OPERATOR, data)
    tp.drain(0.0)
    tp.drain(0.0)
    assert [r.ok for r in got] == [1]  # taken and answered
    start = ldlcm.operator_command_t()
    start.seq, start.command = cmd.seq - 1, start.START  # an older seq with another request
    for m in (data, start.encode()):
        tp.publish_raw(transport.CH_OPERATOR, m)
        tp.drain(0.0)
        tp.drain(0.0)
    assert [r.ok for r in got] == [1, 0, 0]
    assert all("refused: seq" in r.message and "replay" in r.message for r in got[1:])
    assert not daemon.requests.start
    assert daemon.operator.guard.dropped[protocol.REPEATED] == 2
