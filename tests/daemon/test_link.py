"""The link's quality (lddaemon/daemon/link.py) against a seeded model of the robot and its radio."""

from __future__ import annotations

import numpy as np
import pytest

from lddaemon.core import config as configlib
from lddaemon.daemon.config import DaemonConfig
from lddaemon.daemon.link import LinkLevel, LinkQuality

PERIOD_S = 0.01
CFG = configlib.load(DaemonConfig, "daemon").link
# The running mean over window_s of Bernoulli(p) periods has a standard deviation of about
# sqrt(p (1 - p) period / (2 window)) (0.033 at p = 0.2 over 0.75 s); its mean over 20 s of
# such periods is within 0.03 of p for these seeds (about 4 sigma of the mean of ~13 windows).
MEAN_TOL = 0.03


def walk_link(q: LinkQuality, seconds: float, state_loss: float, command_loss: float, rng,
              delay_periods: int = 1, seq0: int = 0) -> tuple[list[float], list[float], list[LinkLevel]]:
    """``seconds`` of a robot over a lossy link, from state ``seq0``: each period the robot
    samples a state (lost with ``state_loss``); the daemon answers each state it gets with a
    command (lost with ``command_loss``) that reaches the robot ``delay_periods`` later, which
    counts it in ``commands_received`` and applies it. Returns the state loss, command loss
    and level after each state taken."""
    in_flight: dict[int, int] = {}  # period of arrival -> command seq
    command_seq, commands, states, cmd = -1, 0, 0, 0
    s_loss, c_loss, levels = [], [], []
    for k in range(seq0, seq0 + round(seconds / PERIOD_S)):
        if k in in_flight:
            command_seq = in_flight.pop(k)
            commands += 1
        if rng.random() < state_loss:
            continue
        states += 1
        levels.append(q.on_state(k, k * 10_000, command_seq, commands, states))
        s_loss.append(q.state_loss)
        c_loss.append(q.command_loss)
        cmd += 1
        q.on_command(cmd, k * 10_000)
        if rng.random() >= command_loss:
            in_flight[k + delay_periods] = cmd
    return s_loss, c_loss, levels


def test_bunched_arrivals_are_no_loss():
    """Real time: the host ticks at the robot's rate but at its own phase, so a period may see
    two commands and the next none, and a tick may find two states and take the newer. Counted
    over the window that is no loss (per period it would read as 50 %)."""
    q = LinkQuality(CFG, PERIOD_S)
    for k in range(0, 1000, 2):  # every other state taken, both received; two commands per two periods
        q.on_state(k, k * 10_000, k - 1, commands_received=k, states_received=k + 1)
    assert q.state_loss == pytest.approx(0.0, abs=1e-9) and q.command_loss == pytest.approx(0.0, abs=1e-9)
    assert q.level == LinkLevel.GOOD


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("state_loss, command_loss", [(0.2, 0.0), (0.0, 0.2), (0.6, 0.0), (0.0, 0.6)])
def test_loss_rates_follow_the_link(seed, state_loss, command_loss):
    q = LinkQuality(CFG, PERIOD_S)
    s, c, _ = walk_link(q, 25.0, state_loss, command_loss, np.random.default_rng(seed))
    settled = slice(len(s) // 5, None)  # after the first 5 s (ten windows)
    assert np.mean(s[settled]) == pytest.approx(state_loss, abs=MEAN_TOL)
    # a lost state is also a command the robot never gets (it was never sent)
    expected_cmd = 1.0 - (1.0 - state_loss) * (1.0 - command_loss)
    assert np.mean(c[settled]) == pytest.approx(expected_cmd, abs=MEAN_TOL)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_twenty_percent_stays_good_sixty_percent_is_degraded_within_two_seconds(seed):
    """From a good link: the running mean of 60 % loss reaches degraded_loss (0.4) after
    window_s ln 3 = 0.8 s and lost_loss (0.5) after window_s ln 6 = 1.3 s on average; the
    bounds here (2 s, 3 s) leave room for the randomness of the loss."""
    rng = np.random.default_rng(seed)
    for state_loss, command_loss in ((0.2, 0.0), (0.0, 0.2)):
        _, _, levels = walk_link(LinkQuality(CFG, PERIOD_S), 60.0, state_loss, command_loss, rng)
        assert set(levels) == {LinkLevel.GOOD}
    for state_loss, command_loss in ((0.6, 0.0), (0.0, 0.6)):
        q = LinkQuality(CFG, PERIOD_S)
        _, _, levels = walk_link(q, 2.0, state_loss, command_loss, rng)
        assert levels[-1] >= LinkLevel.DEGRADED
        _, _, levels = walk_link(q, 1.0, state_loss, command_loss, rng, seq0=200)
        assert levels[-1] == LinkLevel.LOST


def test_a_robot_frozen_in_bursts_is_a_degraded_link():
    """Few commands lost, but late in bunches: the robot's watchdog freezes it for 5 of every
    20 periods (a quarter of the time); the link is DEGRADED, and GOOD again once the robot
    has not been frozen for long enough."""
    q = LinkQuality(CFG, PERIOD_S)
    for k in range(200):
        q.on_state(k, k * 10_000, k - 1, k, k + 1, frozen=k % 20 < 5)
    assert q.command_loss == pytest.approx(0.0, abs=1e-9) and q.level == LinkLevel.DEGRADED
    levels = [q.on_state(k, k * 10_000, k - 1, k, k + 1) for k in range(200, 600)]
    assert levels[-1] == LinkLevel.GOOD


def test_round_trip_and_recovery():
    """The round trip is the robot's periods from a state to the state showing its answer
    applied; a slow link is DEGRADED, and a lost one good again only after recover_s."""
    rng = np.random.default_rng(0)
    q = LinkQuality(CFG, PERIOD_S)
    walk_link(q, 2.0, 0.0, 0.0, rng, delay_periods=5)
    assert q.rtt_ms == pytest.approx(50.0, abs=1e-9) and q.level == LinkLevel.GOOD
    q = LinkQuality(CFG, PERIOD_S)
    _, _, levels = walk_link(q, 2.0, 0.0, 0.0, rng, delay_periods=11)
    assert q.rtt_ms == pytest.approx(110.0, abs=1e-9) and levels[-1] == LinkLevel.DEGRADED
    q = LinkQuality(CFG, PERIOD_S)
    walk_link(q, 3.0, 0.0, 0.6, rng)
    assert q.level == LinkLevel.LOST
    _, c, levels = walk_link(q, 5.0, 0.0, 0.0, rng, seq0=300)
    first_clear = next(i for i, x in enumerate(c) if x < CFG.clear_loss)
    first_good = levels.index(LinkLevel.GOOD)
    assert first_good - first_clear == round(CFG.recover_s / PERIOD_S) - 1
    q.reset()
    assert (q.state_loss, q.command_loss, q.rtt_ms, q.level) == (0.0, 0.0, 0.0, LinkLevel.GOOD)


@pytest.mark.parametrize("key, value", [("degraded_loss", 0.7), ("clear_loss", 0.0), ("window_s", 0.0),
                                        ("clear_frozen", 0.5), ("clear_rtt_ms", 200.0), ("recover_s", -1.0)])
def test_bad_thresholds_name_the_file_and_the_key(key, value):
    with pytest.raises(configlib.ConfigError, match=r"daemon\.yaml.*link"):
        configlib.load(DaemonConfig, "daemon", {f"link.{key}": value})
