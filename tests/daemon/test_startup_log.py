"""The daemon's start-up line says what it will do by itself (issue 18: it said "waiting for
START" and then stood the robot up on its own)."""

from __future__ import annotations

import logging

import pytest

from lddaemon.daemon import app


@pytest.mark.parametrize("overrides,says", [
    ({"behaviour.auto_walk": True}, "stands up and walks by itself (behaviour.auto_walk)"),
    ({"behaviour.auto_walk": False, "behaviour.auto_stand": True},
     "stands up by itself, then waits for START or GOTO (behaviour.auto_stand)"),
    ({"behaviour.auto_walk": False, "behaviour.auto_stand": False}, "waits for STAND, START or GOTO"),
])
def test_startup_line_tells_the_behaviour(overrides, says, caplog):
    cfgs = app.load_configs("daemon", overrides)
    with caplog.at_level(logging.INFO, logger="lddaemon"):
        assert app.run(cfgs, url="memq://", duration_s=0.02) == 0
    (line,) = [r.getMessage() for r in caplog.records if r.getMessage().startswith("lddaemon running")]
    assert line.endswith(says), line
    assert "waiting for START" not in line

