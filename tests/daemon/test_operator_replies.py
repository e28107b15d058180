"""`lddaemon ctl` against the real daemon and simulator over udpm (issue 18, item 1): every
command is answered, a request the daemon does not act on exits 1 with its reason, and
`ctl get` lists the parameters with the daemon's values. Also the verdict rules
(:func:`lddaemon.daemon.operator.request_verdict`) case by case.

Runs inside tools/netns (the rig's processes talk udpm).
"""

from __future__ import annotations

import pytest

from lddaemon.daemon import ctl
from lddaemon.daemon.operator import request_verdict
from lddaemon.daemon.supervisor import Fault, Mode

from .harness import Rig

CTL_TIMEOUT_S = 5.0  # [s] the loaded 2-core machine can stall the daemon for a moment
RETRIES = 3  # an expected "ok" refused because a stall put the daemon in SAFE is sent again


@pytest.fixture
def rig(tmp_path, udpm_url):
    r = Rig(udpm_url, tmp_path).start()
    try:
        yield r
    finally:
        r.close()


def run_ctl(rig: Rig, capsys, *argv: str) -> tuple[int, str, str]:
    code = ctl.main(["--url", rig.url, "--timeout", str(CTL_TIMEOUT_S), *argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def ok(rig: Rig, capsys, *argv: str) -> str:
    """Run a command that must succeed (again if a stall's SAFE refused it); its output."""
    for _ in range(RETRIES):
        code, out, err = run_ctl(rig, capsys, *argv)
        if code == 0:
            return out
        # A stall's SAFE: still stale at the answer, or stale when the request arrived and
        # cleared by the tick that answered it ("SAFE (-)", seen once in CI).
        assert code == 1 and ("SAFE (STALE_STATE" in err or "SAFE (-)" in err), (code, out, err, rig.logs())
    raise AssertionError(f"ctl {' '.join(argv)} refused {RETRIES} times: {err}")


def refused(rig: Rig, capsys, *argv: str) -> str:
    code, out, err = run_ctl(rig, capsys, *argv)
    assert (code, out) == (1, ""), (code, out, err)
    return err


def test_ctl_against_the_daemon(rig, capsys):
    # Out of bounds: the daemon's reason, exit 1 (was: "sent speed 0.5 m/s", exit 0).
    assert refused(rig, capsys, "speed", "0.5") == \
        "refused: speed (speed must be in (0, 0.3] m/s, got 0.5)\n"
    assert ok(rig, capsys, "speed", "0.1") == "ok: speed = 0.1 (m/s)\n"
    assert ok(rig, capsys, "stand") == "ok: stand: already standing (BALANCING)\n"
    assert refused(rig, capsys, "set", "k_F", "9") == "refused: k_F (k_F must be in [0, 5], got 9)\n"
    table = ok(rig, capsys, "get").splitlines()
    assert table[1].split()[:5] == ["speed", "0.1", "m/s", "(0,", "0.3]"]
    assert table[3].split()[:2] == ["k_F", "0.1"]  # config/controller.yaml's
    assert ok(rig, capsys, "start") == "ok: start: walking (BALANCING -> WALKING)\n"
    # Ignored while walking (was: "sent stand", exit 0).
    assert refused(rig, capsys, "stand").startswith("refused: stand: WALKING: `ctl stop` first")
    assert ok(rig, capsys, "start") == "ok: start: already walking\n"
    assert ok(rig, capsys, "estop").startswith("ok: estop: e-stop latched (WALKING -> SAFE)")
    # In SAFE (was: "sent start", exit 0, and a warning only in the daemon's log).
    assert refused(rig, capsys, "start").startswith("refused: start: SAFE (ESTOP")
    assert ok(rig, capsys, "reset").startswith("ok: reset: cleared ESTOP")


W, SU, B, WK, ST, SI, L, SAFE = (Mode.WAITING, Mode.STANDING_UP, Mode.BALANCING, Mode.WALKING,
                                 Mode.STOPPING, Mode.SITTING, Mode.LIMP, Mode.SAFE)
C = ctl.Cmd
NONE = Fault(0)


@pytest.mark.parametrize("command,was,now,faults_was,faults_now,expect_ok,text", [
    (C.START, B, WK, NONE, NONE, True, "walking (BALANCING -> WALKING)"),
    (C.START, WK, WK, NONE, NONE, True, "already walking"),
    (C.START, W, SU, NONE, NONE, True, "standing up (WAITING -> STANDING_UP); not walking yet"),
    (C.START, W, W, NONE, NONE, False, "no fresh robot state and trunk pose yet"),
    (C.START, B, B, NONE, NONE, False, "no walk started: blocked: leg FL"),
    (C.START, SU, SU, NONE, NONE, False, "STANDING_UP: `ctl start` once BALANCING"),
    (C.START, ST, ST, NONE, NONE, False, "STOPPING: `ctl start` once BALANCING"),
    (C.START, SAFE, SAFE, Fault.FALL, Fault.FALL, False, "SAFE (FALL): not acted on"),
    (C.START, B, SAFE, NONE, Fault.STALE_STATE, False, "SAFE (STALE_STATE)"),
    (C.STAND, W, SU, NONE, NONE, True, "standing up (WAITING -> STANDING_UP)"),
    (C.STAND, L, SU, NONE, NONE, True, "standing up (LIMP -> STANDING_UP)"),
    (C.STAND, B, B, NONE, NONE, True, "already standing (BALANCING)"),
    (C.STAND, WK, WK, NONE, NONE, False, "WALKING: `ctl stop` first"),
    (C.STAND, SI, SI, NONE, NONE, False, "SITTING: `ctl stand` once it is down (LIMP)"),
    (C.STOP, WK, ST, NONE, NONE, True, "stopping at the next four-leg stance (WALKING -> STOPPING)"),
    (C.STOP, B, SI, NONE, NONE, True, "sitting down, then limp (BALANCING -> SITTING)"),
    (C.STOP, ST, ST, NONE, NONE, True, "already stopping"),
    (C.STOP, SU, SU, NONE, NONE, False, "STANDING_UP: `ctl stop` once BALANCING"),
    (C.STOP, L, L, NONE, NONE, False, "nothing to stop (LIMP)"),
    (C.STOP, SAFE, ST, NONE, NONE, True, "stopping at the next four-leg stance (SAFE -> STOPPING: the walk"),
    (C.STOP, SAFE, SAFE, Fault.STALE_STATE, Fault.STALE_STATE, False, "SAFE (STALE_STATE): not acted on"),
    (C.RESET, L, W, Fault.FALL, NONE, True, "cleared FALL (LIMP -> WAITING)"),
    (C.RESET, B, B, NONE, NONE, True, "nothing was latched (BALANCING)"),
    (C.RESET, SAFE, SAFE, Fault.FALL, Fault.FALL, False, "FALL observed again: latched again"),
    (C.ESTOP, WK, SAFE, NONE, Fault.ESTOP, True, "e-stop latched (WALKING -> SAFE)"),
])
def test_request_verdicts(command, was, now, faults_was, faults_now, expect_ok, text):
    got_ok, got_text = request_verdict(command, was, now, faults_was, faults_now,
                                       "blocked: leg FL: no foothold")
    assert got_ok == expect_ok and got_text.startswith(text), got_text


@pytest.mark.parametrize("was", [WK, SAFE])
def test_a_stop_during_a_stall_of_a_walk_is_kept(was):
    ok, text = request_verdict(C.STOP, was, SAFE, NONE, Fault.STALE_STATE, resume=ST)
    assert ok and text.startswith("kept: SAFE (a stall)"), text
