"""Flying the built-in ArduPlane simulator over MAVLink/UDP.

Takeoff, GUIDED circling, speed changes, failsafes, landing.

Assertions are on vehicle-time behaviour (positions, modes, messages), never on wall-clock speed.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys

import pytest

from iterplan.simulators.arduplane.testing import GroundStation, mavlink

SPEEDUP = 100
HOME = (-35.363262, 149.165237, 584.0, 353.0)
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
K = math.radians(1.0) * 6_371_000.0


def local(lat, lon):
    """East/north metres from home."""
    return (lon - HOME[1]) * K * math.cos(math.radians(HOME[0])), (lat - HOME[0]) * K



def takeoff_mission(extra=(), alt=60):
    lat, lon = HOME[0], HOME[1]
    return [(mavlink.MAV_FRAME_GLOBAL_INT, 16, 0, 0, 0, 0, lat, lon, HOME[2]),
            (REL, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt), *extra]


def fly_up(gcs, items, alt=60):
    """Upload, wait for GPS, arm, AUTO; return once the takeoff item is reached."""
    assert gcs.upload(items).type == mavlink.MAV_MISSION_ACCEPTED
    gcs.wait_gps_fix(timeout=10)
    assert gcs.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.set_mode(10).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 1, timeout=20)


def loiter_far():
    return (REL, mavlink.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, 0, HOME[0] + 0.01, HOME[1], 80)


def test_auto_takeoff_climbs_along_the_runway_then_flies_the_mission(make):
    sim, gcs = make()
    wp = (REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, HOME[0] + 0.006, HOME[1] + 0.002, 90)
    assert gcs.upload(takeoff_mission([wp, loiter_far()], alt=60)).type == mavlink.MAV_MISSION_ACCEPTED
    gcs.wait_gps_fix()
    gcs.arm()
    gcs.set_mode(10)
    climb = gcs.wait("GLOBAL_POSITION_INT", lambda m: 20_000 < m.relative_alt < 40_000, timeout=20)
    assert abs(climb.hdg / 100 - HOME[3]) < 2  # along the runway heading
    assert climb.vz < 0  # NED: climbing
    gcs.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 1, timeout=20)
    top = gcs.wait("GLOBAL_POSITION_INT")
    assert top.relative_alt == pytest.approx(60_000, abs=2_000)
    gcs.wait("MISSION_CURRENT", lambda m: m.seq == 2, timeout=10)
    gcs.wait("GLOBAL_POSITION_INT", lambda m: abs(m.relative_alt - 90_000) < 1_000, timeout=20)  # wp 2's
    gcs.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 2, timeout=30)
    gcs.wait_text("Reached waypoint #2")
    gcs.wait("GLOBAL_POSITION_INT", lambda m: abs(m.relative_alt - 80_000) < 1_000, timeout=20)  # item 3's
    assert gcs.wait("VFR_HUD").airspeed == pytest.approx(22, abs=0.5)


def test_takeoff_mode_climbs_to_tkoff_alt(make):
    sim, gcs = make(params={"TKOFF_ALT": 40})
    gcs.wait_gps_fix()
    gcs.set_mode(13)
    gcs.arm()
    gcs.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > 39_000, timeout=20)
    gcs.wait_text("Takeoff complete")


def circle_stats(gcs, centre, seconds_vehicle):
    """(min, max, mean distance to centre, swept angle) over a stretch of flight."""
    xs = []
    t_end = None
    while True:
        m = gcs.wait("GLOBAL_POSITION_INT", timeout=10)
        if t_end is None:
            t_end = m.time_boot_ms + seconds_vehicle * 1000
        e, n = local(m.lat / 1e7, m.lon / 1e7)
        xs.append((e - centre[0], n - centre[1]))
        if m.time_boot_ms >= t_end:
            break
    d = [math.hypot(x, y) for x, y in xs]
    angles = [math.atan2(y, x) for x, y in xs]
    steps = zip(angles, angles[1:], strict=False)
    swept = sum(abs((b - a + math.pi) % (2 * math.pi) - math.pi) for a, b in steps)
    return min(d), max(d), sum(d) / len(d), swept


def test_reposition_switches_to_guided_and_circles_the_target(make):
    sim, gcs = make()
    fly_up(gcs, takeoff_mission([loiter_far()]))
    gcs.wait("MISSION_CURRENT", lambda m: m.seq == 2)
    gcs.reached.clear()
    tlat, tlon = HOME[0] + 0.004, HOME[1] + 0.004
    ack = gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, REL,
                          (-1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 100, 0),
                          int(tlat * 1e7), int(tlon * 1e7), 70)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait_mode(15)
    centre = local(tlat, tlon)

    def dist(pos):
        e, n = local(pos.lat / 1e7, pos.lon / 1e7)
        return math.hypot(e - centre[0], n - centre[1])

    (stale, pos0), (real, pos1) = gcs.wait_reached(2, timeout=20)[:2]
    # the stale REACHED comes at once, far from the target; the real one on the circle
    assert stale == 0 and dist(pos0) > 300
    assert real == 0 and abs(dist(pos1) - 100) < 15
    lo, hi, mean, swept = circle_stats(gcs, centre, 90)  # ~3 laps of a 100 m circle at 22 m/s
    # as ArduPlane SITL: a GUIDED circle flown about L1 / 4 wider than asked (97 m for 80 m at 22 m/s,
    # docs/flying.md "Turns"; L1 = 79 m there)
    assert mean == pytest.approx(100 + 79 / 4, rel=0.08)
    assert 95 < lo and hi < 135
    assert swept > 2 * 2 * math.pi
    alt = gcs.wait("GLOBAL_POSITION_INT", lambda m: abs(m.relative_alt - 70_000) < 1_000, timeout=20)
    assert alt


def signed_sweep(gcs, centre, seconds_vehicle):
    """The angle swept around ``centre`` (radians, > 0 counter-clockwise) over a stretch of flight."""
    angles, t_end = [], None
    while True:
        m = gcs.wait("GLOBAL_POSITION_INT", timeout=10)
        t_end = t_end or m.time_boot_ms + seconds_vehicle * 1000
        e, n = local(m.lat / 1e7, m.lon / 1e7)
        angles.append(math.atan2(n - centre[1], e - centre[0]))
        if m.time_boot_ms >= t_end:
            return sum((b - a + math.pi) % (2 * math.pi) - math.pi for a, b in zip(angles, angles[1:]))


def test_reposition_radius_and_direction_as_arduplane_reads_them(make):
    # ArduPlane (GCS_MAVLINK_Plane::handle_command_int_do_reposition): param3 > 0 is the radius,
    # param4 0 clockwise, any other number counter-clockwise; param3 <= 0 keeps radius and direction
    sim, gcs = make()
    fly_up(gcs, takeoff_mission([loiter_far()]))
    tlat, tlon = HOME[0] + 0.003, HOME[1] + 0.003
    centre = local(tlat, tlon)
    here = (int(tlat * 1e7), int(tlon * 1e7))
    flags = mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    assert gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, REL, (-1, flags, 80, 1), *here, 60).result == 0
    gcs.wait_mode(15)
    signed_sweep(gcs, centre, 40)                       # reach the circle
    assert signed_sweep(gcs, centre, 30) > math.pi / 2  # counter-clockwise
    # a negative radius is not a direction: it is ignored, the circle stays counter-clockwise
    assert gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, REL, (-1, 0, -80, 0), *here, 60).result == 0
    assert signed_sweep(gcs, centre, 30) > math.pi / 2
    assert gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, REL, (-1, 0, 80, 0), *here, 60).result == 0
    signed_sweep(gcs, centre, 40)
    assert signed_sweep(gcs, centre, 30) < -math.pi / 2  # clockwise


def test_guided_circle_radius_is_at_least_the_minimum_turn_radius(make):
    sim, gcs = make(params={"WP_LOITER_RAD": 20})
    fly_up(gcs, takeoff_mission([loiter_far()]))
    tlat, tlon = HOME[0] + 0.003, HOME[1]
    gcs.reached.clear()
    gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, REL, (-1, 1, 0, 0), int(tlat * 1e7), int(tlon * 1e7), 60)
    gcs.wait_mode(15)
    assert [seq for seq, _ in gcs.wait_reached(2, timeout=20)] == [0, 0]  # stale, then on the circle
    lo, hi, mean, swept = circle_stats(gcs, local(tlat, tlon), 40)
    assert mean == pytest.approx(50, abs=6)  # 22 m/s can't turn tighter than ~50 m


def test_reposition_without_change_mode_flag_is_refused_outside_guided(make):
    sim, gcs = make()
    fly_up(gcs, takeoff_mission([loiter_far()]))
    ack = gcs.command_int(mavlink.MAV_CMD_DO_REPOSITION, REL, (-1, 0, 0, 0), int((HOME[0] + 0.003) * 1e7),
                          int(HOME[1] * 1e7), 60)
    assert ack.result != mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1).custom_mode == 10


def test_change_speed_in_guided_then_reset_by_a_mode_change(make):
    sim, gcs = make()
    fly_up(gcs, takeoff_mission([loiter_far()]))
    gcs.set_mode(15)
    gcs.wait_mode(15)
    ack = gcs.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 27, -1)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("VFR_HUD", lambda m: abs(m.airspeed - 27) < 0.3, timeout=5)
    gcs.set_mode(12)
    gcs.wait_mode(12)
    assert gcs.wait("VFR_HUD", lambda m: abs(m.airspeed - 22) < 0.3, timeout=5)
    gcs.set_mode(15)
    gcs.wait_mode(15)
    assert gcs.wait("VFR_HUD").airspeed == pytest.approx(22, abs=0.3)  # not restored by going back
    # also accepted in AUTO
    gcs.set_mode(10)
    gcs.wait_mode(10)
    assert gcs.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, 0, 18, -1).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("VFR_HUD", lambda m: abs(m.airspeed - 18) < 0.3, timeout=5)


def test_set_position_target_moves_only_the_altitude(make):
    sim, gcs = make()
    fly_up(gcs, takeoff_mission([loiter_far()]))
    gcs.reached.clear()
    gcs.set_mode(15)
    gcs.wait_mode(15)
    assert gcs.wait_reached(1, timeout=5)[0][0] == 0  # the stale REACHED of entering GUIDED
    before = sim.autopilot._nav["centre"]
    mask = 0b0000_1111_1111_1000  # position only
    gcs.send("set_position_target_global_int_send", 0, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask,
             int((HOME[0] + 0.02) * 1e7), int(HOME[1] * 1e7), 110, 0, 0, 0, 0, 0, 0, 0, 0)
    gcs.wait("GLOBAL_POSITION_INT", lambda m: abs(m.relative_alt - 110_000) < 1_000, timeout=20)
    assert sim.autopilot._nav["centre"] == before


def test_link_loss_failsafe_rtl(make):
    sim, gcs = make(params={"FS_GCS_ENABL": 1, "FS_LONG_ACTN": 1, "FS_LONG_TIMEOUT": 20})
    gcs.start_heartbeats(0.02)  # 2 vehicle seconds at 100x: well inside the timeout
    fly_up(gcs, takeoff_mission([loiter_far()]))
    gcs.set_mode(15)
    gcs.wait_mode(15)
    gcs.stop_heartbeats()
    gcs.wait_text("Failsafe. Long event on", timeout=10)
    gcs.wait_mode(11, timeout=5)
    ap = sim.autopilot
    assert ap.failsafe_at - ap.gcs_seen_at >= 20 - 1e-6  # not before FS_LONG_TIMEOUT of vehicle time
    # RTL heads home and circles it at RTL_ALTITUDE
    gcs.wait("GLOBAL_POSITION_INT", lambda m: abs(m.relative_alt - 100_000) < 1_000, timeout=20)


def test_link_loss_with_continue_action_keeps_auto(make):
    sim, gcs = make(params={"FS_GCS_ENABL": 1, "FS_LONG_ACTN": 0, "FS_LONG_TIMEOUT": 5})
    fly_up(gcs, takeoff_mission([loiter_far()]))
    gcs.wait_text("Failsafe. Long event on", timeout=10)
    for hb in gcs.collect("HEARTBEAT", 0.3):
        assert hb.custom_mode == 10


def test_low_battery_failsafe_rtl_with_statustext(make):
    sim, gcs = make(params={"BATT_LOW_VOLT": 10.5, "BATT_FS_LOW_ACT": 1})
    fly_up(gcs, takeoff_mission([loiter_far()]))
    sim.force_low_battery()
    text = gcs.wait_text("Battery 1 is low", timeout=10)
    assert "V used" in text
    gcs.wait_mode(11, timeout=5)
    assert gcs.wait("SYS_STATUS").voltage_battery < 10500


def test_low_battery_via_sim_param(make):
    sim, gcs = make(params={"BATT_LOW_VOLT": 10.5, "BATT_FS_LOW_ACT": 1, "BATT_LOW_TIMER": 2})
    fly_up(gcs, takeoff_mission([loiter_far()]))
    gcs.param_set("SIM_BATT_VOLTAGE", 10.2)
    gcs.wait_text("Battery 1 is low", timeout=10)
    gcs.wait_mode(11, timeout=5)


def test_landing_sequence_lands_and_disarms(make):
    sim, gcs = make()
    lat, lon = HOME[0], HOME[1]
    items = takeoff_mission([
        (REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, lat + 0.005, lon, 60),
        (REL, mavlink.MAV_CMD_DO_LAND_START, 0, 0, 0, 0, 0, 0, 0),
        (REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, lat + 0.003, lon + 0.001, 40),
        (REL, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, lat - 0.002, lon + 0.0005, 0),
    ])
    fly_up(gcs, items)
    for seq in (2, 3, 4):
        gcs.wait("MISSION_ITEM_REACHED", lambda m, s=seq: m.seq == s, timeout=30)
    gcs.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 5, timeout=30)
    down = gcs.wait("GLOBAL_POSITION_INT")
    assert down.relative_alt < 1_000
    gcs.wait("HEARTBEAT", lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, timeout=10)
    gcs.wait_text("Throttle disarmed")
    assert gcs.wait("VFR_HUD").groundspeed == 0


def test_cli_listens_and_stops_on_ctrl_c():
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-m", "iterplan.simulators.arduplane", "--listen", "udp:127.0.0.1:0",
                             "--speedup", "50", "--home", "-35.36,149.16,584,90"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert line.startswith("iterplan sim-vehicle: ArduPlane simulator listening on udp:127.0.0.1:")
        assert "speed-up 50" in line
        port = int(line.split("udp:127.0.0.1:")[1].split(",")[0])
        gcs = GroundStation(f"udpout:127.0.0.1:{port}")
        hb = gcs.connect(timeout=10)
        assert hb.type == mavlink.MAV_TYPE_FIXED_WING
        gcs.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
