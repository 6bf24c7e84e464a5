"""Commands to the autopilot: send, match each COMMAND_ACK to its send, retry the unanswered.

ArduPilot's COMMAND_ACK names only the command id, so sends are kept per id in
the order they went out, and an ACK answers the oldest outstanding send of its
id: two sends of one command (two photos, a mode change after another) each get
their own answer. A send that ``supersedes`` (a new guided target) makes the
older outstanding sends of its id stale: they are never retried, raise no
fault of their own, and expire quietly after one ACK timeout; their ACKs, when
they come, are still theirs.

How long to wait for an ACK is vehicle time (``ack_timeout``) and at least a wall
time learned from the link: the retransmission timeout of RFC 6298 (Paxson et al.,
"Computing TCP's Retransmission Timer"), a smoothed round trip plus four times its
variation, measured only on sends that were not retried (Karn's rule). Unlike TCP
it does not double for each retry: an unanswered command must end in the safe state
within seconds of the aircraft's time, not after a growing wait. A ground station between us and the aircraft (MAVProxy on a busy
machine) adds round trips of a second; a direct SITL link, milliseconds.
"""

from __future__ import annotations

import time
from collections import deque

from .errors import CommandNotAcknowledged
from .modes import command_name, mavlink, result_name

OK_RESULTS = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS)


class Pending:
    """A command sent and not yet acknowledged."""

    __slots__ = ("attempts", "command", "critical", "name", "on_refused", "result", "send", "stale", "vt", "wall")

    def __init__(self, command: int, send, vt: float, wall: float, critical: bool, on_refused=None):
        self.command, self.name, self.send, self.vt, self.wall = command, command_name(command), send, vt, wall
        self.attempts, self.critical, self.result, self.on_refused = 1, critical, None, on_refused
        self.stale = False


def command_sender(mav, target: tuple[int, int], command: int, params, *, use_int: bool = False, frame: int = 0,
                   x: int = 0, y: int = 0, z: float = 0.0):
    """A function that sends ``command`` (COMMAND_INT or COMMAND_LONG) to ``target`` (system, component)."""
    p = list(params) + [0.0] * (7 - len(params))
    ts, tc = target
    if use_int:
        def send():
            mav.command_int_send(ts, tc, frame, command, 0, 0, p[0], p[1], p[2], p[3], x, y, z)
    else:
        def send():
            mav.command_long_send(ts, tc, command, 0, *p)
    return send


class RetransmitTimer:
    """RFC 6298's retransmission timeout over wall-clock round trips, never below ``floor``."""

    def __init__(self, floor: float):
        self.floor = floor
        self.srtt: float | None = None
        self.rttvar = 0.0

    def sample(self, rtt: float) -> None:
        """One measured round trip (wall s) of a send that was not retried."""
        if self.srtt is None:
            self.srtt, self.rttvar = rtt, rtt / 2.0
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt

    @property
    def rto(self) -> float:
        """The wall time to wait for an answer before a retry."""
        return self.floor if self.srtt is None else max(self.floor, self.srtt + 4.0 * self.rttvar)


class Commands:
    """The outstanding commands. ``clock()`` is vehicle time; ``on_fault(err)`` hears critical failures;
    ``say(text)`` the retries."""

    def __init__(self, clock, *, ack_timeout: float, ack_wall_min: float, retries: int, on_fault, say):
        self.clock = clock
        self.ack_timeout, self.ack_wall_min, self.retries = ack_timeout, ack_wall_min, int(retries)
        self.timer = RetransmitTimer(ack_wall_min)
        self.on_fault, self.say = on_fault, say
        self._by_id: dict[int, deque[Pending]] = {}

    def __bool__(self) -> bool:
        return any(self._by_id.values())

    def send(self, command: int, send, *, critical: bool = True, on_refused=None, supersede: bool = False) -> Pending:
        """Send (``send()``) and keep the command until its ACK."""
        queue = self._by_id.setdefault(command, deque())
        if supersede:
            for old in queue:
                old.stale = True
        pend = Pending(command, send, self.clock(), time.monotonic(), critical, on_refused)
        queue.append(pend)
        send()
        return pend

    def outstanding(self, pend: Pending) -> bool:
        """Whether ``pend`` still waits for its ACK."""
        return pend in self._by_id.get(pend.command, ())

    def acknowledge(self, command: int, result: int) -> Pending | None:
        """A COMMAND_ACK: it answers the oldest outstanding send of ``command``; a refusal goes to its
        ``on_refused``, or is a fault if it was critical."""
        queue = self._by_id.get(command)
        if not queue:
            return None
        pend = queue.popleft()
        pend.result = result
        if pend.attempts == 1 and not pend.stale:
            self.timer.sample(time.monotonic() - pend.wall)
        if result in OK_RESULTS:
            return pend
        if pend.on_refused is not None:
            pend.on_refused(result)
        elif pend.critical and not pend.stale:
            self.on_fault(CommandNotAcknowledged(f"the autopilot refused {pend.name} ({result_name(result)}): "
                                                 "returning home"))
        return pend

    def drop(self, command: int) -> None:
        """Forget every outstanding send of ``command`` (they went unheard; they are re-issued, not retried)."""
        self._by_id.pop(command, None)

    def refresh(self) -> None:
        """Send the outstanding commands again, with fresh timers (the link just came back)."""
        wall, vt = time.monotonic(), self.clock()
        for queue in self._by_id.values():
            for p in queue:
                if not p.stale:
                    p.vt, p.wall = vt, wall
                    p.send()

    def check(self, wall: float) -> None:
        """Retry the sends whose ACK is late; give up after ``retries`` tries (a fault if critical)."""
        vt = self.clock()
        for queue in self._by_id.values():
            for p in list(queue):
                wall_min = self.timer.rto
                late = (vt - p.vt >= self.ack_timeout and wall - p.wall >= wall_min) \
                    or wall - p.wall >= max(self.ack_timeout, wall_min) * 5
                if not late:
                    continue
                if p.stale:
                    queue.remove(p)
                elif p.attempts < self.retries:
                    p.attempts += 1
                    p.vt, p.wall = vt, wall
                    self.say(f"no acknowledgement of {p.name}: retry {p.attempts}/{self.retries}")
                    p.send()
                else:
                    queue.remove(p)
                    if p.critical:
                        self.on_fault(CommandNotAcknowledged(
                            f"the autopilot did not acknowledge {p.name} after {self.retries} tries: "
                            "putting the aircraft in its safe state (RTL)"))
