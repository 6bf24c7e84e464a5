"""The built-in ArduPlane simulator over real MAVLink/UDP on loopback: identity, params, missions."""

from __future__ import annotations

import pytest

from iterplan.simulators.arduplane import ArduPlaneSimulator
from iterplan.simulators.arduplane.testing import GroundStation, mavlink

SPEEDUP = 50
HOME = (-35.363262, 149.165237, 584.0, 353.0)



def test_heartbeat_identifies_an_arduplane_in_manual(make):
    sim, gcs = make()
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    assert hb.type == mavlink.MAV_TYPE_FIXED_WING
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == 0  # MANUAL
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert gcs.set_mode(12).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait_mode(12)
    # SET_MODE message too
    gcs.send("set_mode_send", 1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
    gcs.wait_mode(5)
    assert gcs.set_mode(17).result != mavlink.MAV_RESULT_ACCEPTED  # no quadplane
    for name in ("SYS_STATUS", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "BATTERY_STATUS"):
        gcs.wait(name, timeout=5)
    # as ArduPlane: lat/lon 0, 0 until the EKF has an origin (here: the first fix), then the position
    pos = gcs.wait("GLOBAL_POSITION_INT", lambda m: m.lat != 0, timeout=30)
    assert abs(pos.lat / 1e7 - HOME[0]) < 1e-5 and abs(pos.alt / 1000 - HOME[2]) < 1
    # time_boot_ms is vehicle time: it runs ahead of the wall clock at a speed-up
    assert abs(pos.time_boot_ms / 1000 - sim.time) < 5


def test_gps_fix_after_warmup_and_sys_status_reports_it(make):
    sim, gcs = make(gps_warmup=5.0)
    raw = gcs.wait("GPS_RAW_INT", lambda m: m.fix_type >= 3, timeout=10)
    assert raw.satellites_visible >= 6
    st = gcs.wait("SYS_STATUS")
    assert st.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_GPS
    assert st.voltage_battery > 12000 and 0 < st.battery_remaining <= 100


def test_params_list_read_set(make):
    sim, gcs = make()
    gcs.send("param_request_list_send", 1, 1)
    first = gcs.wait("PARAM_VALUE")
    values = {first.param_id: first}
    while len(values) < first.param_count:
        m = gcs.wait("PARAM_VALUE", timeout=5)
        values[m.param_id] = m
    for name in ("FS_LONG_ACTN", "FS_LONG_TIMEOUT", "FS_SHORT_ACTN", "BATT_FS_LOW_ACT", "BATT_LOW_VOLT",
                 "BATT_CAPACITY", "AIRSPEED_CRUISE", "AIRSPEED_MIN", "AIRSPEED_MAX", "WP_LOITER_RAD",
                 "WP_RADIUS", "FENCE_ENABLE", "FENCE_TYPE", "FENCE_ACTION", "RTL_ALTITUDE", "TKOFF_ALT",
                 "CAM1_TYPE", "SYSID_THISMAV"):
        assert name in values, name
    assert "TRIM_ARSPD_CM" not in values
    assert values["AIRSPEED_CRUISE"].param_value == 22.0
    assert values["SYSID_THISMAV"].param_value == 1
    assert sorted(m.param_index for m in values.values()) == list(range(first.param_count))

    gcs.send("param_request_read_send", 1, 1, b"WP_LOITER_RAD", -1)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "WP_LOITER_RAD").param_value == 80
    idx = values["TKOFF_ALT"].param_index
    gcs.send("param_request_read_send", 1, 1, b"", idx)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_index == idx).param_id == "TKOFF_ALT"

    echo = gcs.param_set("WP_LOITER_RAD", 120.4)
    assert echo.param_value == 120  # an INT16 parameter: rounded
    assert echo.param_type == mavlink.MAV_PARAM_TYPE_INT16
    gcs.send("param_request_read_send", 1, 1, b"WP_LOITER_RAD", -1)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "WP_LOITER_RAD").param_value == 120
    with pytest.raises(TimeoutError):  # ArduPilot ignores unknown names
        gcs.param_set("NO_SUCH_PARAM", 1, timeout=0.5)


def test_old_firmware_names_cruise_trim_arspd_cm(make):
    sim, gcs = make(legacy_firmware=True)
    gcs.send("param_request_read_send", 1, 1, b"TRIM_ARSPD_CM", -1)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "TRIM_ARSPD_CM").param_value == 2200
    gcs.send("param_request_read_send", 1, 1, b"AIRSPEED_CRUISE", -1)
    with pytest.raises(TimeoutError):
        gcs.wait("PARAM_VALUE", lambda m: m.param_id == "AIRSPEED_CRUISE", timeout=0.5)


def _mission():
    lat, lon, alt, _ = HOME
    R = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    return [
        (mavlink.MAV_FRAME_GLOBAL_INT, 16, 0, 0, 0, 0, lat, lon, alt),
        (R, 22, 0, 0, 0, 0, 0, 0, 60),
        (R, 16, 0, 0, 0, 0, lat + 0.004, lon, 80),
        (R, 17, 0, 0, 0, 0, lat + 0.004, lon + 0.004, 80),
    ]


def test_mission_upload_and_download(make):
    sim, gcs = make()
    items = _mission()
    ack = gcs.upload(items)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    got = gcs.download()
    assert len(got) == len(items)
    assert got[0].command == 16 and abs(got[0].x / 1e7 - HOME[0]) < 1e-6  # item 0 is home
    for sent, back in zip(items[1:], got[1:], strict=True):
        assert back.command == sent[1]
        assert back.x == int(round(sent[6] * 1e7)) and back.y == int(round(sent[7] * 1e7))
        assert back.z == pytest.approx(sent[8])
    gcs.send("mission_clear_all_send", 1, 1, 0)
    assert gcs.wait("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
    assert len(gcs.download()) == 1  # only home


def test_fence_upload_download_and_validation(make):
    sim, gcs = make()
    lat, lon = HOME[0], HOME[1]
    inc = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    fence = [(5, inc, 4, 0, 0, 0, lat - 0.01, lon - 0.01, 0), (5, inc, 4, 0, 0, 0, lat + 0.01, lon - 0.01, 0),
             (5, inc, 4, 0, 0, 0, lat + 0.01, lon + 0.01, 0), (5, inc, 4, 0, 0, 0, lat - 0.01, lon + 0.01, 0),
             (5, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 50, 0, 0, 0, lat + 0.002, lon, 0),
             (5, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, 0, 0, 0, 0, lat, lon, 0)]
    F = mavlink.MAV_MISSION_TYPE_FENCE
    ack = gcs.upload(fence, mission_type=F)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and ack.mission_type == F
    got = gcs.download(F)
    assert [m.command for m in got] == [f[1] for f in fence]
    assert got[4].param1 == 50
    # the MISSION list is untouched
    assert len(gcs.download(0)) == 1
    # a polygon whose vertex count disagrees with param1 is refused, and the old fence kept
    bad = [(5, inc, 4, 0, 0, 0, lat, lon, 0)] * 3
    assert gcs.upload(bad, mission_type=F).type != mavlink.MAV_MISSION_ACCEPTED
    assert len(gcs.download(F)) == len(fence)
    # a waypoint is not a fence item
    assert gcs.upload([(5, 16, 0, 0, 0, 0, lat, lon, 0)], mission_type=F).type != mavlink.MAV_MISSION_ACCEPTED
    gcs.send("mission_clear_all_send", 1, 1, F)
    assert gcs.wait("MISSION_ACK").mission_type == F
    assert gcs.download(F) == []


def test_arming_refused_before_gps_fix_then_accepted(make):
    sim, gcs = make(gps_warmup=20.0)
    ack = gcs.arm()
    assert ack.result in (mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
    assert "GPS" in gcs.wait_text("PreArm")
    gcs.wait_gps_fix(timeout=10)
    assert gcs.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    gcs.wait_text("Throttle armed")
    # disarm on the ground
    assert gcs.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def test_refuse_arming_option(make):
    sim, gcs = make(refuse_arming=True)
    gcs.wait_gps_fix()
    assert gcs.arm().result == mavlink.MAV_RESULT_FAILED


def test_command_acks(make):
    sim, gcs = make()
    # NAV_TAKEOFF as a command is quadplane-only
    ack = gcs.command_long(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 50)
    assert ack.result in (mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_DENIED)
    assert gcs.command_long(mavlink.MAV_CMD_DO_SET_SERVO, 5, 1500).result == mavlink.MAV_RESULT_UNSUPPORTED
    ack = gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    home = gcs.wait("HOME_POSITION")
    assert abs(home.latitude / 1e7 - HOME[0]) < 1e-6
    ack = gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, 2_000_000)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert sim.autopilot.telemetry.intervals["VFR_HUD"] == 2.0
    ack = gcs.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ver = gcs.wait("AUTOPILOT_VERSION")
    assert ver.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert ver.flight_sw_version >> 24 == 4


def test_guided_goto_item_only_in_guided(make):
    sim, gcs = make()
    lat, lon = HOME[0] + 0.003, HOME[1]

    def goto():
        gcs.send("mission_item_int_send", 1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                 mavlink.MAV_CMD_NAV_WAYPOINT, 2, 1, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), 70, 0)
        return gcs.wait("MISSION_ACK")

    gcs.set_mode(12)
    gcs.wait_mode(12)
    ack = goto()
    assert ack.type != mavlink.MAV_MISSION_ACCEPTED
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    assert hb.custom_mode == 12  # no mode change
    assert gcs.set_mode(15).result == mavlink.MAV_RESULT_ACCEPTED
    gcs.wait_mode(15)
    assert goto().type == mavlink.MAV_MISSION_ACCEPTED


@pytest.mark.parametrize("cam_type, expect_feedback", [(0, False), (1, True)])
def test_digicam_control_feedback_follows_cam1_type(make, cam_type, expect_feedback):
    sim, gcs = make(params={"CAM1_TYPE": cam_type})
    ack = gcs.command_long(mavlink.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0, 1)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    if expect_feedback:
        fb = gcs.wait("CAMERA_FEEDBACK", timeout=3)
        assert fb.img_idx == 1 and abs(fb.lat / 1e7 - HOME[0]) < 1e-5
    else:
        with pytest.raises(TimeoutError):
            gcs.wait("CAMERA_FEEDBACK", timeout=0.5)


def test_set_param_changes_sysid(make):
    sim, gcs = make()
    gcs.param_set("SYSID_THISMAV", 7)
    gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 7)


def _free_udp_port():
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("kind", ["tcp", "udpout"])
def test_other_endpoints(kind):
    if kind == "tcp":
        sim = ArduPlaneSimulator("tcp:127.0.0.1:0", speedup=SPEEDUP, home=HOME).start()
        gcs = GroundStation(f"tcp:127.0.0.1:{sim.port}")  # pymavlink's tcp: is a client
    else:
        port = _free_udp_port()
        gcs = GroundStation(f"udpin:127.0.0.1:{port}")  # the GCS listens, SITL --out style
        sim = ArduPlaneSimulator(f"udpout:127.0.0.1:{port}", speedup=SPEEDUP, home=HOME).start()
    try:
        hb = gcs.connect(timeout=10)
        assert hb.type == mavlink.MAV_TYPE_FIXED_WING
        assert gcs.set_mode(11).result == mavlink.MAV_RESULT_ACCEPTED
    finally:
        gcs.close()
        sim.stop()
    assert sim.error is None


def test_ekf_and_nav_controller_streams(make):
    sim, gcs = make()
    gcs.wait_gps_fix()
    ekf = gcs.wait("EKF_STATUS_REPORT", lambda m: m.flags & mavlink.EKF_POS_HORIZ_ABS, timeout=5)
    assert not ekf.flags & mavlink.EKF_CONST_POS_MODE
    gcs.wait("NAV_CONTROLLER_OUTPUT", timeout=5)
    st = gcs.wait("SYSTEM_TIME", timeout=5)
    assert st.time_unix_usec > 1_600_000_000 * 10**6
