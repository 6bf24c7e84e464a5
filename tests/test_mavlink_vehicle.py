"""The MAVLink vehicle's own operations on the built-in ArduPlane simulator (real MAVLink on 127.0.0.1).

``circle`` and ``wait`` are what the hybrid layer asks while a sensor is asked
again at one location (Find Nemo's stay, search and map's second look).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from iterplan.commands.fly import SIM_PARAMS
from iterplan.simulators.arduplane import ArduPlaneSimulator
from iterplan_compiler.compile import compile_task_file
from runtime.mavlink import MavlinkVehicle
from runtime.mavlink.modes import GUIDED
from runtime.mavlink.phases import Phase
from runtime.plan import Plan

TASKS = Path(__file__).resolve().parent.parent / "tasks"
RHO = 50.0
CENTRE = (175.0, 175.0)   # the centre of cell (3, 3) of the fire patrol's 7 x 7 grid of 50 m cells


@pytest.fixture
def airborne(tmp_path):
    """A MAVLink vehicle connected to a fresh simulator, taken off and at its cruise altitude."""
    _, plan_path = compile_task_file(TASKS / "fire_patrol.yaml").write(tmp_path)
    plan = Plan.load(plan_path)
    sim = ArduPlaneSimulator(listen="udp:127.0.0.1:0", speedup=25.0, home=(-35.365, 149.163, 584.0, 90.0),
                             params=dict(SIM_PARAMS)).start()
    vehicle = MavlinkVehicle(f"udpout:127.0.0.1:{sim.port}", plan, rundir=tmp_path)
    try:
        vehicle.connect()
        vehicle.prepare_mission()
        vehicle.start_clock()
        vehicle.takeoff()
        vehicle.wait_event(deadline=300.0)
        assert list(vehicle.events) == ["airborne"]
        vehicle.events.clear()
        yield sim, vehicle
    finally:
        vehicle.close()
        sim.stop()


def test_the_constructor_does_no_io(tmp_path):
    _, plan_path = compile_task_file(TASKS / "fire_patrol.yaml").write(tmp_path)
    v = MavlinkVehicle("udpout:127.0.0.1:9", Plan.load(plan_path), rundir=tmp_path / "run")
    assert v.conn is None and not (tmp_path / "run").exists()
    v.close()


def test_circle_stays_over_the_location_in_guided_and_wait_is_vehicle_time(airborne):
    sim, v = airborne
    v.circle(CENTRE)
    assert v.phase is Phase.STAY
    t0, sim0 = v.now(), sim.time
    v.wait(60.0)   # time to get there and settle on the circle
    assert v.now() - t0 >= 60.0 - 1e-9   # (float subtraction of the two clock readings)
    assert sim.time - sim0 >= 59.0   # the autopilot's clock, less one position report in flight
    distances, bearings = [], []
    for _ in range(12):
        v.wait(3.0)
        p = v.pose()
        distances.append(math.hypot(p.x - CENTRE[0], p.y - CENTRE[1]))
        bearings.append(math.degrees(p.heading))
    assert sim.autopilot.mode == GUIDED
    assert max(distances) < 2.0 * RHO, distances                # circling the location, at its turn radius
    turned = sum(abs((b - a + 180.0) % 360.0 - 180.0) for a, b in zip(bearings, bearings[1:]))
    assert turned > 270.0, bearings                             # round and round, not flying on
    assert not v.events                                         # a stay raises no vehicle event
    snap = v.snapshot()
    assert snap["phase"] == "stay" and snap["centre"] == list(CENTRE)


def test_a_go_after_a_stay_arrives(airborne):
    from runtime.motion import plan_path

    _sim, v = airborne
    v.circle(CENTRE)
    v.wait(10.0)
    target = (325.0, 75.0)
    v.go(plan_path(v.pose(), target, RHO, None), target, 25.0)
    assert v.phase is Phase.GO
    v.wait_event(deadline=v.now() + 300.0)
    assert list(v.events) == ["arrived"]
