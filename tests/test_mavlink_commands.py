"""Commands to the autopilot: each COMMAND_ACK answers the oldest outstanding send of its command id."""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from runtime.mavlink.commands import Commands
from runtime.mavlink.errors import CommandNotAcknowledged

ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
PHOTO = mavlink.MAV_CMD_DO_DIGICAM_CONTROL
GOTO = mavlink.MAV_CMD_DO_REPOSITION


class Bench:
    """Commands on a vehicle clock the test moves, recording what goes out and what goes wrong."""

    def __init__(self, retries: int = 3):
        self.vt = 0.0
        self.sent: list[str] = []
        self.faults: list[Exception] = []
        self.said: list[str] = []
        self.commands = Commands(lambda: self.vt, ack_timeout=3.0, ack_wall_min=0.0, retries=retries,
                                 on_fault=self.faults.append, say=self.said.append)

    def send(self, command: int, tag: str, **kw):
        return self.commands.send(command, lambda: self.sent.append(tag), **kw)

    def ack(self, command: int, result: int):
        # a real COMMAND_ACK, as the link hands it over
        msg = mavlink.MAVLink_command_ack_message(command, result)
        return self.commands.acknowledge(msg.command, msg.result)


def test_a_second_send_does_not_make_an_accepted_first_one_look_unacknowledged():
    b = Bench()
    first = b.send(PHOTO, "photo 1")
    second = b.send(PHOTO, "photo 2")
    assert b.ack(PHOTO, ACCEPTED) is first
    assert first.result == ACCEPTED and not b.commands.outstanding(first)
    assert second.result is None and b.commands.outstanding(second)
    assert b.ack(PHOTO, ACCEPTED) is second
    assert not b.commands and b.faults == []


def test_a_refusal_is_the_refused_sends_own():
    b = Bench()
    first = b.send(PHOTO, "photo 1")
    second = b.send(PHOTO, "photo 2")
    b.ack(PHOTO, ACCEPTED)
    b.ack(PHOTO, DENIED)
    assert first.result == ACCEPTED and second.result == DENIED
    assert len(b.faults) == 1 and isinstance(b.faults[0], CommandNotAcknowledged)


def test_unanswered_sends_are_retried_then_a_fault():
    b = Bench(retries=3)
    b.send(PHOTO, "photo")
    for _ in range(3):
        b.vt += 3.0
        b.commands.check(time.monotonic())
    assert b.sent == ["photo"] * 3
    assert [type(f) for f in b.faults] == [CommandNotAcknowledged] and not b.commands


def test_a_superseded_guided_target_is_never_retried_but_keeps_its_ack():
    b = Bench()
    old = b.send(GOTO, "target 1", supersede=True)
    new = b.send(GOTO, "target 2", supersede=True)
    refused = []
    assert b.ack(GOTO, ACCEPTED) is old and b.commands.outstanding(new)
    b.vt += 3.0
    b.commands.check(time.monotonic())
    assert b.sent == ["target 1", "target 2", "target 2"]   # only the newest is retried
    newest = b.send(GOTO, "target 3", supersede=True, on_refused=refused.append)
    b.vt += 3.0
    b.commands.check(time.monotonic())   # the stale one expires quietly
    assert b.faults == [] and b.commands.outstanding(newest) and not b.commands.outstanding(new)
    b.ack(GOTO, DENIED)
    assert refused == [DENIED]
