"""The mission protocol over a lossy link: uploads and read-backs with dropped and duplicated
messages both ways, against the built-in ArduPlane simulator (real MAVLink on 127.0.0.1).

The same loss pattern against the real ArduPlane SITL is in ``test_sitl.py``.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from iterplan.commands.fly import SIM_PARAMS
from iterplan.simulators.arduplane import ArduPlaneSimulator
from iterplan_compiler.compile import compile_task_file
from runtime.mavlink import MavlinkVehicle
from runtime.mavlink.errors import CommandNotAcknowledged
from runtime.plan import Plan

from conftest import TASKS
from lossy_link import LossyUdpRelay, Mangler

FENCE = mavlink.MAV_MISSION_TYPE_FENCE
VERTEX = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
HOME = (-35.365, 149.163)


def square(n: int = 8) -> list[tuple]:
    """An inclusion polygon of ``n`` vertices around home (items as ``MavlinkVehicle.upload`` takes them)."""
    lat, lon = HOME
    pts = [(lat + 0.004 * ((i // 2) % 2 * 2 - 1), lon + 0.004 * (((i + 1) // 2) % 2 * 2 - 1) + 1e-5 * i)
           for i in range(n)]
    return [(mavlink.MAV_FRAME_GLOBAL, VERTEX, n, 0, 0, 0, a, b, 0.0) for a, b in pts]


@pytest.fixture
def lossy(tmp_path):
    """A MAVLink vehicle connected to a fresh simulator through a relay that drops and duplicates
    a fixed share of the mission-protocol messages both ways."""
    _, plan_path = compile_task_file(TASKS / "fire_patrol.yaml").write(tmp_path)
    sim = ArduPlaneSimulator(listen="udp:127.0.0.1:0", speedup=20.0, home=(*HOME, 584.0, 90.0),
                             params=dict(SIM_PARAMS)).start()
    mangler = Mangler()
    relay = LossyUdpRelay(sim.port, mangler)
    vehicle = MavlinkVehicle(f"udpout:127.0.0.1:{relay.port}", Plan.load(plan_path), rundir=tmp_path / "run")
    try:
        vehicle.connect()
        yield sim, vehicle, mangler
    finally:
        vehicle.close()
        relay.close()
        sim.stop()


def stored(sim, mission_type: int) -> list[tuple[int, int, int]]:
    """(command, lat e7, lon e7) of the list the simulator's autopilot holds."""
    return [(it.command, it.x, it.y) for it in sim.autopilot.mission.items(mission_type)]


def uploaded(items: list[tuple]) -> list[tuple[int, int, int]]:
    return [(it[1], round(it[6] * 1e7), round(it[7] * 1e7)) for it in items]


def test_a_fence_upload_survives_drops_and_duplicates_both_ways(lossy):
    sim, vehicle, mangler = lossy
    items = square(12)
    vehicle.upload(items, FENCE)
    assert stored(sim, FENCE) == uploaded(items)
    # the link really lost and repeated messages each way, and the upload answered the repeats
    for direction in ("up", "down"):
        assert mangler.total(mangler.dropped, direction) > 0, mangler.dropped
        assert mangler.total(mangler.duplicated, direction) > 0, mangler.duplicated
    stats = vehicle.transfer_stats
    assert stats.repeats > 0 or stats.out_of_sequence > 0 or stats.restarts > 0, stats


def test_the_take_off_and_landing_mission_arrives_whole_over_the_lossy_link(lossy):
    sim, vehicle, mangler = lossy
    vehicle.prepare_mission()
    held = sim.autopilot.mission.items(mavlink.MAV_MISSION_TYPE_MISSION)
    assert [it.command for it in held] == [
        mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_DO_CHANGE_SPEED,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LAND]
    assert sum(mangler.dropped.values()) > 0


def test_a_download_reads_back_what_was_uploaded(lossy):
    sim, vehicle, _ = lossy
    items = square(6)
    vehicle.upload(items, FENCE)
    back = vehicle.download(FENCE)
    assert [(it.command, it.x, it.y) for it in back] == uploaded(items)
    assert [it.seq for it in back] == list(range(6))


def test_a_refused_upload_is_an_error_naming_the_reason(lossy):
    sim, vehicle, _ = lossy
    bad = square(6)[:2]   # a polygon of two vertices that claims six
    with pytest.raises(CommandNotAcknowledged, match="refused the fence upload"):
        vehicle.upload(bad, FENCE)
    assert stored(sim, FENCE) == []
