"""The MAVLink vehicle's guidance as pure functions: when to send a guided target, and which one."""

from __future__ import annotations

import math

import pytest

from runtime.geofence import Geofence
from runtime.geometry import Grid
from runtime.mavlink import guidance
from runtime.mavlink.guidance import Carrot
from runtime.motion import plan_path

GRID = Grid(-35.365, 149.163, 50.0, 10, 10)
# a square fence of 0..1000 m
FENCE = Geofence(GRID, [(0.0, 0.0), (1000.0, 0.0), (1000.0, 1000.0), (0.0, 1000.0)])
STRAIGHT = ("S", 0.0, 500.0, 100.0, 500.0, 1.0, 0.0, 0.0)   # east along y = 500 from x = 100


@pytest.mark.parametrize("segment, new, force, moved, since, expect", [
    (STRAIGHT, False, False, 1.0, 0.5, False),     # nothing changed
    (STRAIGHT, False, False, 10.0, 0.5, True),     # a carrot step of progress
    (STRAIGHT, False, False, 1.0, 2.0, True),      # 2 s since the last
    (STRAIGHT, True, False, 0.0, 0.0, True),       # a new segment
    (STRAIGHT, False, True, 0.0, 0.0, True),       # forced
    (("L", 0.0, 100.0, 0.0, 0.0), False, False, 100.0, 4.0, False),   # an arc's centre does not move
    (("L", 0.0, 100.0, 0.0, 0.0), False, False, 0.0, 5.0, True),      # ... but is re-sent every 5 s
])
def test_due(segment, new, force, moved, since, expect):
    assert guidance.due(segment, new, force, moved, since, step=10.0) is expect


def test_line_carrot_runs_lead_ahead_on_the_line():
    assert guidance.line_carrot(STRAIGHT, 200.0, 125.0, None, 100.0) == pytest.approx((425.0, 500.0))
    assert guidance.line_carrot(STRAIGHT, 200.0, 125.0, FENCE, 100.0) == pytest.approx((425.0, 500.0))


def test_line_carrot_shortens_its_lead_to_stay_inside_the_fence():
    # 800 m along: 925 m east, its 100 m circle would cross x = 1000: the lead halves to 62.5 m
    assert guidance.line_carrot(STRAIGHT, 700.0, 125.0, FENCE, 100.0) == pytest.approx((862.5, 500.0))
    # from x = 990 no carrot ahead keeps its circle inside
    assert guidance.line_carrot(STRAIGHT, 890.0, 125.0, FENCE, 100.0) is None


def test_path_carrot_inside_and_leaving_the_fence():
    c = Carrot([(x, 500.0) for x in range(100, 1201, 10)], 125.0)
    c.project(300.0, 500.0)
    x, y, leaves = guidance.path_carrot(c, FENCE, 100.0, (300.0, 500.0))
    assert (x, y, leaves) == (pytest.approx(425.0), pytest.approx(500.0), False)
    for x in range(400, 1051, 50):   # the projection moves forward as the aircraft does
        c.project(float(x), 500.0)
    assert c.along == pytest.approx(950.0)   # the path itself is outside now, the aircraft inside: a fault
    assert guidance.path_carrot(c, FENCE, 100.0, (950.0, 500.0))[2] is True
    # an aircraft already outside is let back in along its path: no fault
    assert guidance.path_carrot(c, FENCE, 100.0, (1050.0, 500.0))[2] is False


def test_arc_target_is_the_centre_with_the_arc_direction():
    assert guidance.arc_target(("R", 0.0, 100.0, 500.0, 500.0), 50.0, FENCE) == guidance.Target(500.0, 500.0, 50.0)
    assert guidance.arc_target(("L", 0.0, 100.0, 500.0, 500.0), 50.0, None) == guidance.Target(500.0, 500.0, -50.0)
    assert guidance.arc_target(("L", 0.0, 100.0, 980.0, 500.0), 50.0, FENCE) is None   # too close to the fence


def test_missed_only_past_the_target_and_outside_the_radius():
    p = plan_path((0.0, 0.0, 0.0), (400.0, 0.0), 50.0, None)
    c = Carrot(p.extended(250.0), 125.0, 50.0)
    assert not guidance.missed(100.0, c.length, 125.0, (100.0, 40.0), (400.0, 0.0), 25.0)
    assert guidance.missed(c.length - 100.0, c.length, 125.0, (550.0, 40.0), (400.0, 0.0), 25.0)
    assert not guidance.missed(c.length - 100.0, c.length, 125.0, (410.0, 0.0), (400.0, 0.0), 25.0)
    assert math.isfinite(c.length)


SITL_PARAMS = {"NAVL1_PERIOD": 15.0, "NAVL1_DAMPING": 0.75}   # ArduPlane SITL's plane.parm


def test_tuning_asks_arcs_a_quarter_l1_tighter_and_circles_the_carrot_small():
    # L1 = 15 x 0.75 x 17 / pi = 60.9 m: a 50 m arc is asked at 34.8 m (SITL then flies 50-54 m)
    t = guidance.tuning(50.0, 17.0, SITL_PARAMS)
    assert t.arc_radius == pytest.approx(50.0 - 60.87 / 4, abs=0.05)
    # the carrot stays more than L1 outside its own circle: the loiter law flies straight at it
    assert t.lead - t.carrot_radius > guidance.l1_distance(SITL_PARAMS, 17.0)
    assert guidance.tuning(30.0, 17.0, SITL_PARAMS).arc_radius == pytest.approx(60.87 / 2, abs=0.05)  # floor L1/2
    assert guidance.tuning(50.0, 17.0, {}).arc_radius == 50.0   # no L1 controller known: as planned
    assert guidance.tuning(50.0, 17.0, {}, lead=90.0).lead == 90.0


def test_arc_target_takes_the_commanded_radius_and_keeps_the_direction():
    left = guidance.arc_target(("L", 0.0, 100.0, 500.0, 500.0), 50.0, FENCE, radius=35.0)
    right = guidance.arc_target(("R", 0.0, 100.0, 500.0, 500.0), 50.0, FENCE, radius=35.0)
    assert (left.radius, right.radius) == (-35.0, 35.0)
