"""The simulated ArduPlane's logic in-process (no sockets, no sleeping): missions, failsafes, fence, link."""

from __future__ import annotations

import math
import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from iterplan.simulators.arduplane import Autopilot, Params
from iterplan.simulators.arduplane.link import Link, parse_endpoint
from iterplan.simulators.arduplane.mission import MissionItem
from iterplan.simulators.arduplane.sim import parse_home

HOME = (-35.363262, 149.165237, 584.0, 353.0)
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


class Harness:
    """An Autopilot with a pretend GCS: messages go through a real pack/parse round trip."""

    def __init__(self, **params):
        self.out = []
        self.ap = Autopilot(HOME, self.out.append, params=Params(overrides=params), gps_warmup=1.0)
        self.gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def send(self, msg):
        self.ap.handle(self.parser.parse_buffer(msg.pack(self.gcs))[0])

    def run(self, seconds, until=None, heartbeat=False):
        """Step up to ``seconds`` of vehicle time, stopping once until(ap) holds; True if it did."""
        for i in range(int(round(seconds / 0.05))):
            if heartbeat and i % 10 == 0:
                self.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
            self.ap.step(0.05)
            if until is not None and until(self.ap):
                return True
        return until is None

    def of(self, kind):
        return [m for m in self.out if m.get_type() == kind]

    def texts(self):
        return [m.text if isinstance(m.text, str) else m.text.decode() for m in self.of("STATUSTEXT")]

    def load(self, items):
        home = MissionItem(0, 0, 16, 0, 1, 0, 0, 0, 0, int(HOME[0] * 1e7), int(HOME[1] * 1e7), HOME[2])
        self.ap.mission.lists[0] = [home] + [
            MissionItem(i + 1, REL, cmd, 0, 1, p1, p2, p3, 0, int(lat * 1e7), int(lon * 1e7), z)
            for i, (cmd, p1, p2, p3, lat, lon, z) in enumerate(items)]
        self.ap._mission_changed(0)

    def takeoff(self, items, alt=50):
        self.load([(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, alt), *items])
        self.run(2)
        assert self.ap.arm()[0]
        self.ap.set_mode(10)
        assert self.run(60, lambda ap: ap.mission_current >= 2)


def far_loiter():
    return (mavlink.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, HOME[0] + 0.01, HOME[1], 80)


def test_loiter_turns_then_next_item():
    h = Harness()
    h.takeoff([(mavlink.MAV_CMD_NAV_LOITER_TURNS, 2, 0, 0, HOME[0] + 0.003, HOME[1], 60), far_loiter()])
    t0 = h.ap.t
    assert h.run(400, lambda ap: ap.mission_current == 3)
    # two laps of an 80 m circle at 22 m/s, plus getting there: about 2 * 23 s + 15 s
    assert 2 * 2 * math.pi * 80 / 22 < h.ap.t - t0 < 2 * 2 * math.pi * 80 / 22 + 40
    assert 2 in [m.seq for m in h.of("MISSION_ITEM_REACHED")]


def test_do_jump_repeats_and_do_change_speed_applies():
    h = Harness()
    wp = (mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, HOME[0] + 0.003, HOME[1], 60)
    wp2 = (mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, HOME[0] + 0.003, HOME[1] + 0.004, 60)
    h.takeoff([wp, wp2, (mavlink.MAV_CMD_DO_JUMP, 2, 1, 0, 0, 0, 0),
               (mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 25, -1, 0, 0, 0), far_loiter()])
    assert h.run(600, lambda ap: ap.mission_current == 6)
    reached = [m.seq for m in h.of("MISSION_ITEM_REACHED")]
    assert reached.count(2) == 2 and reached.count(3) == 2  # jumped back once
    assert h.ap.airspeed == pytest.approx(25)


def test_end_of_mission_returns_home_in_auto():
    h = Harness()
    h.takeoff([(mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, HOME[0] + 0.002, HOME[1], 60)])
    assert h.run(120, lambda ap: "Returning to HOME" in h.texts())
    assert h.ap.mode == 10
    h.run(200)
    x, y = h.ap.east_north
    assert math.hypot(x, y) < 100 and abs(h.ap.rel_alt - 100) < 1  # loitering over home at RTL_ALTITUDE


def test_battery_land_action_jumps_to_do_land_start():
    h = Harness(BATT_LOW_VOLT=10.5, BATT_FS_LOW_ACT=2, BATT_LOW_TIMER=1)
    h.takeoff([far_loiter(), (mavlink.MAV_CMD_DO_LAND_START, 0, 0, 0, 0, 0, 0),
               (mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, HOME[0] - 0.001, HOME[1], 0)])
    h.ap.force_low_battery()
    assert h.run(10, lambda ap: ap.mission_current == 4)
    assert any(t.startswith("Battery 1 is low") for t in h.texts())
    assert h.run(400, lambda ap: not ap.armed)
    assert h.ap.on_ground and "Auto disarmed" in h.texts()


def test_no_battery_failsafe_by_default():
    h = Harness()  # BATT_LOW_VOLT 0: disabled, as ArduPlane ships
    h.takeoff([far_loiter()])
    h.ap.force_low_battery()
    h.run(30)
    assert h.ap.mode == 10 and not any("Battery" in t for t in h.texts())


def test_gcs_failsafe_needs_fs_gcs_enabl_and_a_seen_gcs():
    h = Harness(FS_LONG_ACTN=1)
    h.takeoff([far_loiter()])
    h.run(1, heartbeat=True)
    h.run(30)
    assert h.ap.mode == 10  # FS_GCS_ENABL=0: ArduPlane's default, no GCS failsafe
    h2 = Harness(FS_LONG_ACTN=1, FS_GCS_ENABL=1)
    h2.takeoff([far_loiter()])  # no GCS heartbeat ever: nothing to lose
    h2.run(30)
    assert h2.ap.mode == 10


def test_gcs_failsafe_glide_action():
    h = Harness(FS_LONG_ACTN=2, FS_GCS_ENABL=1)
    h.takeoff([far_loiter()])
    h.run(2, heartbeat=True)
    assert h.run(10, lambda ap: ap.mode == 5)  # FBWA, throttle off
    assert h.run(200, lambda ap: ap.on_ground)


def test_disarm_in_flight_refused_unless_forced():
    h = Harness()
    h.takeoff([far_loiter()])
    h.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0))
    assert h.of("COMMAND_ACK")[-1].result == mavlink.MAV_RESULT_FAILED and h.ap.armed
    h.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0))
    assert h.of("COMMAND_ACK")[-1].result == mavlink.MAV_RESULT_ACCEPTED and not h.ap.armed


def test_fence_breach_triggers_rtl():
    h = Harness(FENCE_ENABLE=1, FENCE_TYPE=4)
    inc = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    d = 0.004
    corners = [(-d, -d), (d, -d), (d, d), (-d, d)]
    h.ap.mission.lists[1] = [MissionItem(i, 5, inc, 0, 1, 4, 0, 0, 0, int((HOME[0] + a) * 1e7),
                                         int((HOME[1] + b) * 1e7), 0, 1) for i, (a, b) in enumerate(corners)]
    h.ap._mission_changed(1)
    h.takeoff([far_loiter()])
    assert h.ap.mode == 10
    assert h.run(120, lambda ap: ap.mode == 11)
    assert any(t.startswith("Polygon fence breached") for t in h.texts())
    x, y = h.ap.east_north
    assert y > 0.004 * 111_000 * 0.9  # it had just left the polygon northwards


def test_mission_start_and_rtl_commands():
    h = Harness()
    h.takeoff([far_loiter()])
    h.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0,
                                                0, 0, 0, 0, 0, 0, 0))
    assert h.ap.mode == 11 and h.of("COMMAND_ACK")[-1].result == 0
    h.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0))
    assert h.ap.mode == 10 and h.ap.mission_current == 1


def test_messages_for_another_system_are_ignored():
    h = Harness()
    h.run(2)
    h.send(mavlink.MAVLink_command_long_message(9, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert not h.of("COMMAND_ACK") and not h.ap.armed


def test_params_types_and_legacy_names():
    p = Params()
    assert p.type_of("AIRSPEED_CRUISE") == mavlink.MAV_PARAM_TYPE_REAL32
    assert p.set("FS_LONG_ACTN", 1.7) and p["FS_LONG_ACTN"] == 2
    assert not p.set("NOPE", 1)
    old = Params(legacy_firmware=True)
    assert "AIRSPEED_CRUISE" not in old and old["TRIM_ARSPD_CM"] == 2200 and old.cruise_speed() == 22
    with pytest.raises(KeyError):
        Params(overrides={"NOPE": 1})


def test_parse_helpers():
    assert parse_endpoint("udp:127.0.0.1:14550") == ("udpin", "127.0.0.1", 14550)
    assert parse_endpoint("tcp:127.0.0.1:5760") == ("tcpin", "127.0.0.1", 5760)
    assert parse_endpoint("udpout:127.0.0.1:1") == ("udpout", "127.0.0.1", 1)
    with pytest.raises(ValueError):
        parse_endpoint("serial:/dev/ttyS0")
    assert parse_home("1,2,3,4") == (1, 2, 3, 4) and parse_home("1,2") == (1, 2, 0, 0)
    with pytest.raises(ValueError):
        parse_home("100,0")


def _roundtrip(link, gcs_sock, gcs_send, recv):
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    gcs_send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(gcs))
    got = []
    for _ in range(50):
        got += link.poll(0.05)
        if got:
            break
    assert got and got[0].get_type() == "HEARTBEAT" and got[0].get_srcSystem() == 255
    link.send(mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 0, 3))
    data = recv()
    parsed = mavlink.MAVLink(None).parse_buffer(data)
    assert parsed[0].get_type() == "HEARTBEAT" and parsed[0].type == 1


def test_tcp_listen_link():
    link = Link("tcp:127.0.0.1:0")
    try:
        s = socket.create_connection(("127.0.0.1", link.port), timeout=5)
        for _ in range(20):  # accept
            link.poll(0.05)
            if link.connected:
                break
        _roundtrip(link, s, s.sendall, lambda: s.recv(4096))
        s.close()
    finally:
        link.close()


def test_udpout_link():
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(5)
    link = Link(f"udpout:127.0.0.1:{gcs.getsockname()[1]}")
    try:
        link.send(mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 0, 3))  # udpout talks first
        data, addr = gcs.recvfrom(4096)
        assert mavlink.MAVLink(None).parse_buffer(data)[0].get_type() == "HEARTBEAT"
        _roundtrip(link, gcs, lambda b: gcs.sendto(b, addr), lambda: gcs.recvfrom(4096)[0])
    finally:
        link.close()
        gcs.close()


def _reposition(h, lat, lon, alt, radius=0.0):
    h.send(mavlink.MAVLink_command_int_message(1, 1, REL, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                                               mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, radius, 0,
                                               int(lat * 1e7), int(lon * 1e7), alt))
    return h.of("COMMAND_ACK")[-1].result


def test_guided_reached_sequence_and_radius_persistence():
    h = Harness()
    h.takeoff([far_loiter()])
    h.out.clear()
    assert _reposition(h, HOME[0] + 0.004, HOME[1], 70, radius=120) == mavlink.MAV_RESULT_ACCEPTED
    assert h.ap.mode == 15
    h.run(0.05)
    assert [m.seq for m in h.of("MISSION_ITEM_REACHED")] == [0]  # the stale one, straight away
    assert h.run(120, lambda ap: len(h.of("MISSION_ITEM_REACHED")) == 2)
    assert h.ap._nav["radius"] == 120
    # a second target in GUIDED: no stale REACHED, the radius is kept, one REACHED on arrival
    h.out.clear()
    assert _reposition(h, HOME[0] + 0.004, HOME[1] + 0.005, 70) == mavlink.MAV_RESULT_ACCEPTED
    h.run(1)
    assert h.of("MISSION_ITEM_REACHED") == [] and h.ap._nav["radius"] == 120
    assert h.run(120, lambda ap: len(h.of("MISSION_ITEM_REACHED")) == 1)
    # leaving and re-entering GUIDED forgets it
    h.ap.set_mode(12)
    h.ap.set_mode(15)
    _reposition(h, HOME[0], HOME[1], 70)
    assert h.ap._nav["radius"] == 80


def test_guided_entry_without_target_reports_only_the_stale_reached():
    h = Harness()
    h.takeoff([far_loiter()])
    h.out.clear()
    h.ap.set_mode(15)
    h.run(120)
    assert [m.seq for m in h.of("MISSION_ITEM_REACHED")] == [0]


def test_same_mode_request_keeps_the_speed():
    h = Harness()
    h.takeoff([far_loiter()])
    h.ap.set_mode(15)
    h.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0,
                                                0, 26, -1, 0, 0, 0, 0))
    h.send(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0))
    assert h.ap.airspeed == pytest.approx(26)
    h.ap.set_mode(11)
    assert h.ap.airspeed == pytest.approx(22)


def test_do_items_before_the_takeoff_run_on_the_ground():
    h = Harness()
    h.load([(mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 25, -1, 0, 0, 0),
            (mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 40),
            far_loiter()])
    h.run(2)
    assert h.ap.arm()[0]
    h.ap.set_mode(10)
    assert h.run(60, lambda ap: ap.mission_current == 3)
    assert h.ap.airspeed == pytest.approx(25) and abs(h.ap.rel_alt - 40) < 1
    assert "Mission: 2 Takeoff" in h.texts()


def test_auto_without_takeoff_stays_on_the_ground():
    h = Harness()
    h.load([far_loiter()])
    h.run(2)
    h.ap.arm()
    h.ap.set_mode(10)
    h.run(20)
    assert h.ap.on_ground and h.ap.rel_alt == 0
