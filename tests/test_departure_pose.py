"""After an arrival the next path starts on the path just flown (``HybridLayer._start_pose``), not at
the aircraft's measured pose: on a grid whose rows are 2 rho apart the turn-back to the next row is
a half circle from the path, a 400 m loop from a pose 4 m inside it (issue 10, item 6: SITL and the
built-in simulator, a few metres apart, flew different missions)."""

from __future__ import annotations

import math

from runtime.layer import HybridLayer
from runtime.motion import plan_path
from runtime.vehicle import Pose

from conftest import TASKS
from runtime_helpers import prepared

RHO = 50.0
NORTH_SOUTH = (math.pi / 2, -math.pi / 2)   # cover's "arrival: rows"


class StandingVehicle:
    """A vehicle that is where the test puts it."""

    def __init__(self, pose: Pose):
        self.at = pose

    def pose(self) -> Pose:
        return self.at


def test_nearest_pose_is_on_the_path_and_its_extension():
    path = plan_path((0.0, 0.0, 0.0), (200.0, 0.0), RHO, 0.0)
    on, off = path.nearest_pose(180.0, 3.0, back=75.0, ahead=150.0)
    assert (round(on.x, 6), round(on.y, 6), round(on.heading, 9), round(off, 6)) == (180.0, 0.0, 0.0, 3.0)
    on, off = path.nearest_pose(230.0, -2.0, back=75.0, ahead=150.0)   # past the target, on the extension
    assert (round(on.x, 6), round(on.y, 6), round(off, 6)) == (230.0, 0.0, 2.0)


def test_the_turn_back_after_an_arrival_is_planned_from_the_path_flown(tmp_path):
    plan, _ = prepared(TASKS / "cover.yaml", tmp_path / "w")
    a, b = (775.0, 625.0), (875.0, 625.0)         # two cells 2 rho apart across the rows
    flown = plan_path((775.0, 300.0, math.pi / 2), a, RHO, NORTH_SOUTH)
    # declared on entering the acceptance circle: 22 m short, 4 m towards b, 1.5 degrees off
    measured = Pose(a[0] + 4.0, a[1] - 22.0, math.pi / 2 - math.radians(1.5))
    assert plan_path(measured, b, RHO, NORTH_SOUTH).length > 400.0   # the loop, from where it is
    layer = HybridLayer(plan, StandingVehicle(measured))
    layer._path, layer._departure = flown, flown                      # arrived along `flown`
    start = layer._start_pose(b)
    assert (round(start.x, 6), round(start.y, 6), round(start.heading, 9)) == (775.0, 603.0, round(math.pi / 2, 9))
    assert plan_path(start, b, RHO, NORTH_SOUTH).length < 200.0      # the half circle


def test_off_the_path_or_back_to_the_same_location_it_plans_from_where_the_aircraft_is(tmp_path):
    plan, _ = prepared(TASKS / "cover.yaml", tmp_path / "w")
    a = (775.0, 625.0)
    flown = plan_path((775.0, 300.0, math.pi / 2), a, RHO, NORTH_SOUTH)
    vehicle = StandingVehicle(Pose(a[0], a[1] - 10.0, math.pi / 2))
    layer = HybridLayer(plan, vehicle)
    layer._path, layer._departure = flown, flown
    assert layer._start_pose(a) is vehicle.at                        # sent back to the location reached
    vehicle.at = Pose(a[0] + 60.0, a[1], 0.0)                         # circling away from the path
    assert layer._start_pose((875.0, 625.0)) is vehicle.at
    assert layer._departure is None
