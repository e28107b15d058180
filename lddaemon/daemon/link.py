"""The link's quality as the daemon sees it: state loss, command loss, round trip (pure, no I/O).

A :class:`LinkQuality` is fed every robot state the daemon takes (its ``seq``, robot-clock
``utime``, the echoed ``command_seq``, the robot's ``commands_received`` counter and FROZEN flag, and how many
states the daemon's transport has received so far) and every command it sends (its ``seq``
and the robot-clock ``utime`` of the state it answered). From them, in robot time, so that
lockstep and real time measure alike:

* ``state_loss`` [1]: the part of the robot's states (one per host period: gaps in ``seq``)
  that never reached the daemon (counted as received by the transport, taken or not: in real
  time two states can arrive between two ticks, and the older is never taken);
* ``command_loss`` [1]: one less the commands the robot received per period (its
  ``commands_received``): lost on the way, or never sent because the state that would have
  asked for it was lost (lockstep), or because the host ticked slower than the robot;
  counted, not per period, so that a command arriving in the next period is not a loss;
* ``frozen`` [1]: the part of the robot's periods it spent FROZEN (its watchdog: no command
  for its timeout): what commands that come in bursts or too late do to the robot even when
  few are lost (a relay starved under load bunches them);
* ``rtt_ms`` [ms]: round trip from the robot's sample of a state to its first state showing
  the command computed from it applied (echoed ``command_seq``), so it includes the host's
  wait for its tick and the robot's for its next sample: one host period at best.

The rates are running means over the last ``window_s`` of robot time (exponential, per
period; the received counts of a gap spread over its periods). :attr:`level` turns them into
GOOD, DEGRADED (a loss above ``degraded_loss``, the frozen part above ``degraded_frozen``
or the round trip above ``degraded_rtt_ms``)
and LOST (a loss above ``lost_loss``), at once when the link gets worse, and back to GOOD
only after every measure has been below its ``clear_*`` value for ``recover_s`` of robot time.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

# Commands remembered for the round trip: the state they answered, by seq. 64 periods
# (0.64 s at 100 Hz) is far longer than a round trip the link allows (DEGRADED above 100 ms).
COMMAND_HISTORY = 64


class LinkLevel(enum.IntEnum):
    GOOD = 0
    DEGRADED = 1
    LOST = 2


@dataclass(frozen=True)
class LinkConfig:
    """config/daemon.yaml ``link``: the thresholds of :class:`LinkQuality`.

    window_s [s]: time constant of the running means (robot time); degraded_loss,
    lost_loss, clear_loss [1]: state or command loss above which the link is DEGRADED,
    LOST, and below which (both) it counts as good again; degraded_frozen, clear_frozen
    [1]: likewise for the part of the time the robot is frozen; degraded_rtt_ms,
    clear_rtt_ms [ms]: likewise for the round trip; recover_s [s]: good this long
    before the level returns to GOOD.
    """

    window_s: float
    degraded_loss: float
    lost_loss: float
    clear_loss: float
    degraded_frozen: float
    clear_frozen: float
    degraded_rtt_ms: float
    clear_rtt_ms: float
    recover_s: float

    def __post_init__(self):
        if not self.window_s > 0:
            raise ValueError(f"window_s must be > 0, got {self.window_s}")
        if not 0 < self.clear_loss < self.degraded_loss < self.lost_loss < 1:
            raise ValueError("need 0 < clear_loss < degraded_loss < lost_loss < 1, got "
                             f"{self.clear_loss}, {self.degraded_loss}, {self.lost_loss}")
        if not 0 < self.clear_frozen < self.degraded_frozen < 1:
            raise ValueError("need 0 < clear_frozen < degraded_frozen < 1, got "
                             f"{self.clear_frozen}, {self.degraded_frozen}")
        if not 0 < self.clear_rtt_ms < self.degraded_rtt_ms:
            raise ValueError(f"need 0 < clear_rtt_ms < degraded_rtt_ms, got {self.clear_rtt_ms}, "
                             f"{self.degraded_rtt_ms}")
        if self.recover_s < 0:
            raise ValueError(f"recover_s must be >= 0, got {self.recover_s}")


class LinkQuality:
    """Running link measures and their level (see the module docstring). ``period_s``: the
    host period, one robot state each."""

    def __init__(self, cfg: LinkConfig, period_s: float):
        self.cfg, self.period_s = cfg, period_s
        self._decay = math.exp(-period_s / cfg.window_s)  # of a running mean, per period
        self._sent_seq = [-1] * COMMAND_HISTORY
        self._sent_state_utime = [0] * COMMAND_HISTORY
        self.reset()

    def reset(self) -> None:
        """Forget the link (a new robot: another boot id)."""
        self._state_rate = 1.0  # states received per period, running mean
        self._command_rate = 1.0  # commands the robot received per period, running mean
        self.frozen = 0.0  # part of the periods the robot reported FROZEN, running mean
        self.rtt_ms = 0.0
        self.level = LinkLevel.GOOD
        self._good_s = 0.0
        self._last: tuple[int, int, int, int] | None = None  # seq, command_seq, both counts
        self._rtt_seen = False

    @property
    def state_loss(self) -> float:
        return min(max(1.0 - self._state_rate, 0.0), 1.0)

    @property
    def command_loss(self) -> float:
        return min(max(1.0 - self._command_rate, 0.0), 1.0)

    def on_command(self, seq: int, state_utime: int) -> None:
        """A command ``seq`` was sent, computed from the state sampled at ``state_utime``
        [us, robot clock] (-1: from none)."""
        i = seq % COMMAND_HISTORY
        self._sent_seq[i], self._sent_state_utime[i] = seq, state_utime

    def on_state(self, seq: int, utime: int, command_seq: int, commands_received: int,
                 states_received: int, frozen: bool = False) -> LinkLevel:
        """A robot state taken: ``seq``, ``utime`` [us, robot clock], the last command it
        applied (``command_seq``), its ``commands_received`` counter, the states this daemon
        has received so far (``states_received``, this one included) and whether the robot
        is ``frozen`` (counted for every period since the last state). Returns the level."""
        now = (seq, command_seq, commands_received, states_received)
        if self._last is None:
            self._last = now
            return self.level
        last_seq, last_command, last_commands, last_states = self._last
        self._last = now
        periods = seq - last_seq
        if periods < 1:
            return self.level  # not newer (the stream rules drop those before us)
        keep = self._decay ** periods
        states = min(max(states_received - last_states, 0), periods)
        self._state_rate = keep * self._state_rate + (1.0 - keep) * states / periods
        commands = max(commands_received - last_commands, 0)
        self._command_rate = keep * self._command_rate + (1.0 - keep) * commands / periods
        self.frozen = keep * self.frozen + (1.0 - keep) * frozen
        if command_seq != last_command and command_seq >= 0:
            i = command_seq % COMMAND_HISTORY
            if self._sent_seq[i] == command_seq and self._sent_state_utime[i] >= 0:
                rtt = (utime - self._sent_state_utime[i]) / 1e3
                self.rtt_ms = keep * self.rtt_ms + (1.0 - keep) * rtt if self._rtt_seen else rtt
                self._rtt_seen = True
        self._update_level(periods * self.period_s)
        return self.level

    def _update_level(self, dt: float) -> None:
        c = self.cfg
        loss = max(self.state_loss, self.command_loss)
        now = (LinkLevel.LOST if loss > c.lost_loss
               else LinkLevel.DEGRADED if (loss > c.degraded_loss or self.frozen > c.degraded_frozen
                                           or self.rtt_ms > c.degraded_rtt_ms)
               else LinkLevel.GOOD)
        if now > self.level:
            self.level, self._good_s = now, 0.0
        elif self.level != LinkLevel.GOOD:
            good = loss < c.clear_loss and self.frozen < c.clear_frozen and self.rtt_ms < c.clear_rtt_ms
            self._good_s = self._good_s + dt if good else 0.0
            if self._good_s >= c.recover_s:
                self.level = LinkLevel.GOOD
