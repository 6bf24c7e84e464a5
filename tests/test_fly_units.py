"""Unit tests of the flight modules that need no vehicle: geofence, pre-flight checks, carrot, links."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from runtime.geofence import CMD_EXCLUSION, CMD_INCLUSION, Geofence, buffer_ring
from runtime.mavlink import Carrot, ConnectError, parse_connection
from runtime.preflight import PreflightError, check_or_raise, flyable_turn_radius, min_turn_radius, run_checks

from plan_helpers import make_plan


def _plan(**over):
    """A plan over a 4 x 6 grid with three regions (built by tests/plan_helpers.make_plan)."""
    plan = {
        "name": "t", "spec_sha256": "x",
        "workspace": {"kind": "grid", "origin": {"lat": -35.365, "lon": 149.163}, "cell_size": 50.0,
                      "rows": 4, "cols": 6, "heading": 90.0},
        "regions": {"hole": {"kind": "rect", "rows": [1, 2], "cols": [2, 3]},
                    "spots": {"kind": "cells", "cells": [[0, 0], [0, 1], [0, 3], [3, 5]]},
                    "tri": {"kind": "polygon", "ring": [[-35.3648, 149.1632], [-35.3648, 149.1634],
                                                       [-35.3646, 149.1633], [-35.3648, 149.1632]]}},
        "no_fly": [],
        "vehicle": {"speed": 17, "min_turn_radius": 50, "altitude": 100,
                    "home": {"lat": -35.365, "lon": 149.163, "heading": 90}},
        "actions": {"take_photo": {"camera": "mavlink"}},
    }
    plan.update(over)
    return make_plan(**plan)


GOOD = {"FS_LONG_ACTN": 1, "FS_GCS_ENABL": 1, "SYSID_MYGCS": 255, "BATT_FS_LOW_ACT": 1, "BATT_LOW_VOLT": 10.5,
        "RTL_AUTOLAND": 1,
        "FENCE_ENABLE": 0, "FENCE_TYPE": 4, "FENCE_ACTION": 1, "FENCE_ALT_MAX": 120, "FENCE_RADIUS": 300,
        "AIRSPEED_CRUISE": 22, "AIRSPEED_MIN": 10, "AIRSPEED_MAX": 30, "WP_LOITER_RAD": 80}


# ---- geofence ---------------------------------------------------------------------------------


def test_fence_grid_outline_with_margin_and_exclusions():
    plan = _plan(no_fly=["hole", "spots", "tri"])
    fence = Geofence.from_plan(plan, margin=100.0)
    xs = [p[0] for p in fence.inclusion]
    ys = [p[1] for p in fence.inclusion]
    assert min(xs) == pytest.approx(-100) and max(xs) == pytest.approx(400)
    assert min(ys) == pytest.approx(-100) and max(ys) == pytest.approx(300)
    # rect -> one outline; cells -> one rectangle per run in a row ([0,0]-[0,1], [0,3], [3,5]); polygon -> ring
    assert len(fence.exclusions) == 1 + 3 + 1
    assert not fence.contains_xy(125, 75)        # in the rect (rows 1-2, cols 2-3)
    assert not fence.contains_xy(60, 20)         # cell (0, 1)
    assert fence.contains_xy(125, 25)            # cell (0, 2): between the runs
    assert fence.contains_xy(-90, -90)           # in the margin
    assert not fence.contains_xy(-110, 0)        # outside
    items = fence.mission_items()
    assert items[0]["command"] == CMD_INCLUSION and items[0]["param1"] == 4
    assert sum(1 for i in items if i["command"] == CMD_EXCLUSION) == 4 + 3 * 4 + 3


def test_fence_keeps_home_and_landing_inside():
    plan = _plan()
    far = (-700.0, 0.0)
    fence = Geofence.from_plan(plan, margin=100.0, keep_inside=[far])
    assert fence.contains_disc(*far, 150.0)
    assert fence.contains_xy(300, 200)


def test_fence_polygon_workspace_and_buffer():
    ring = [(0, 0), (100, 0), (100, 100), (0, 100)]
    out = buffer_ring(ring, 10)
    assert sorted(out) == sorted([(-10, -10), (110, -10), (110, 110), (-10, 110)])
    assert sorted(buffer_ring(list(reversed(ring)), 10)) == sorted(out)


def test_qgc_plan_format(tmp_path):
    fence = Geofence.from_plan(_plan(no_fly=["hole"]))
    path = fence.write_qgc(tmp_path / "fence.plan", home=(-35.365, 149.163, 0.0), cruise_speed=17)
    doc = json.loads(path.read_text())
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    assert doc["mission"]["version"] == 2 and doc["mission"]["items"] == []
    assert doc["mission"]["plannedHomePosition"] == [-35.365, 149.163, 0.0]
    assert doc["rallyPoints"] == {"version": 2, "points": []}
    polys = doc["geoFence"]["polygons"]
    assert doc["geoFence"]["version"] == 2 and doc["geoFence"]["circles"] == []
    assert [p["inclusion"] for p in polys] == [True, False]
    assert all(p["version"] == 1 and len(p["polygon"]) == 4 for p in polys)
    lat, lon = polys[0]["polygon"][0]
    assert -36 < lat < -35 and 149 < lon < 150


# ---- pre-flight checks ------------------------------------------------------------------------------


def test_preflight_passes_on_a_good_plane():
    checks = run_checks(GOOD, _plan(), fence=Geofence.from_plan(_plan()))
    assert all(c.ok for c in checks), [str(c) for c in checks if not c.ok]


@pytest.mark.parametrize("change, name, fix", [
    ({"FS_LONG_ACTN": 0}, "link-loss failsafe", "FS_LONG_ACTN = 1"),
    ({"FS_GCS_ENABL": 0}, "GCS failsafe", "FS_GCS_ENABL = 1"),
    ({"SYSID_MYGCS": 254}, "GCS failsafe", "SYSID_MYGCS = 255"),
    ({"BATT_FS_LOW_ACT": 0}, "battery failsafe", "BATT_FS_LOW_ACT"),
    ({"RTL_AUTOLAND": 0}, "automatic landing", "RTL_AUTOLAND = 1"),
    ({"BATT_LOW_VOLT": 0}, "battery failsafe", "BATT_LOW_VOLT"),
    ({"AIRSPEED_MIN": 18}, "speed", "vehicle.speed"),
    ({"FENCE_TYPE": 6}, "fence circle", "FENCE_RADIUS"),
    ({"FENCE_TYPE": 2}, "fence type", "FENCE_TYPE = 6"),
    ({"FENCE_TYPE": 5, "FENCE_ALT_MAX": 90}, "fence ceiling", "FENCE_ALT_MAX"),
    ({"ROLL_LIMIT_DEG": 10}, "turn radius", "min_turn_radius"),
])
def test_preflight_names_the_problem_and_the_fix(change, name, fix):
    params = {**GOOD, **change}
    with pytest.raises(PreflightError) as err:
        check_or_raise(params, _plan(), fence=Geofence.from_plan(_plan()))
    failed = [c for c in err.value.failed if c.name == name]
    assert failed and fix in failed[0].fix
    assert check_or_raise(params, _plan(), force=True)  # --force flies anyway


def test_preflight_reads_the_gcs_id_under_either_name_and_never_passes_on_neither():
    renamed = {k: v for k, v in GOOD.items() if k != "SYSID_MYGCS"}
    checks = {c.name: c for c in run_checks({**renamed, "MAV_GCS_SYSID": 255}, _plan())}
    assert checks["GCS failsafe"].ok and "MAV_GCS_SYSID = 255" in checks["GCS failsafe"].message
    checks = {c.name: c for c in run_checks({**renamed, "MAV_GCS_SYSID": 7}, _plan())}
    assert not checks["GCS failsafe"].ok and "set MAV_GCS_SYSID = 255" in checks["GCS failsafe"].fix
    checks = {c.name: c for c in run_checks(renamed, _plan())}
    assert not checks["GCS failsafe"].ok and "neither MAV_GCS_SYSID nor SYSID_MYGCS" in checks["GCS failsafe"].message


def test_preflight_rtl_autoland_only_for_an_automatic_landing():
    plan = _plan()
    manual = replace(plan, vehicle=replace(plan.vehicle, landing=type(plan.vehicle.landing)("manual")))
    assert all(c.name != "automatic landing" for c in run_checks({**GOOD, "RTL_AUTOLAND": 0}, manual))


def test_preflight_missing_fence_and_legacy_speed_names():
    params = {k: v for k, v in GOOD.items() if not k.startswith(("FENCE_", "AIRSPEED_"))}
    params.update({"TRIM_ARSPD_CM": 2200, "ARSPD_FBW_MIN": 9, "ARSPD_FBW_MAX": 25})
    checks = {c.name: c for c in run_checks(params, _plan())}
    assert not checks["geofence"].ok
    assert checks["speed"].ok and "cruise 22" in checks["speed"].message


def test_preflight_altitude_band():
    plan = _plan()
    plan = replace(plan, vehicle=replace(plan.vehicle, altitude=500))
    checks = {c.name: c for c in run_checks(GOOD, plan)}
    assert not checks["altitude"].ok


def test_turn_radius_tighter_than_the_l1_controller_flies_is_a_warning_and_planned_wider():
    # SITL stock: NAVL1_PERIOD 15, damping 0.75: at 17 m/s L1 = 61 m; arcs are asked L1/4 tighter than
    # planned but no tighter than L1/2, so the tightest that comes out as planned is 3/4 L1 = 46 m
    params = {**GOOD, "NAVL1_PERIOD": 15, "NAVL1_DAMPING": 0.75, "ROLL_LIMIT_DEG": 65}
    tight = _plan()
    tight = replace(tight, vehicle=replace(tight.vehicle, speed=17.0, min_turn_radius=35))
    checks = {c.name: c for c in run_checks(params, tight)}
    warn = checks["turn radius (L1)"]
    assert warn.ok and warn.warning and "L1 61 m" in warn.message and "planning with 46 m" in warn.message
    assert checks["turn radius"].ok
    assert flyable_turn_radius(params, 17.0, 35.0) == pytest.approx(0.75 * 15 * 0.75 * 17 / math.pi)
    wide = replace(tight, vehicle=replace(tight.vehicle, min_turn_radius=50))
    assert "turn radius (L1)" not in {c.name for c in run_checks(params, wide)}
    assert flyable_turn_radius(params, 17.0, 50.0) == 50.0
    assert flyable_turn_radius({**GOOD, "ROLL_LIMIT_DEG": 20}, 17.0, 50.0) == pytest.approx(min_turn_radius(17, 20))


def test_turn_radius_formula():
    assert min_turn_radius(22.0, 45.0) == pytest.approx(22 * 22 / 9.80665)


# ---- carrot and connection strings ---------------------------------------------------------------------


def test_carrot_runs_ahead_along_the_path():
    pts = np.array([(x, 0.0) for x in range(0, 201, 10)] + [(200.0, y) for y in range(10, 201, 10)])
    c = Carrot(pts, 50.0)
    assert c.length == pytest.approx(400.0)
    assert c.project(30.0, 5.0) == pytest.approx(30.0)
    assert c.point(c.along + c.lead) == pytest.approx((80.0, 0.0))
    c.project(205.0, 60.0)
    assert c.along == pytest.approx(260.0)
    assert c.point(c.along + c.lead) == pytest.approx((200.0, 110.0))
    # never backwards: a point near the start does not pull the projection back
    c.project(0.0, 0.0)
    assert c.along == pytest.approx(260.0)
    assert c.point(1e9) == (200.0, 200.0)


@pytest.mark.parametrize("url, device, baud", [
    ("udp:127.0.0.1:14550", "udp:127.0.0.1:14550", 57600),
    ("udpin:0.0.0.0:14550", "udpin:0.0.0.0:14550", 57600),
    ("udpout:localhost:14550", "udpout:localhost:14550", 57600),
    ("tcp:127.0.0.1:5760", "tcp:127.0.0.1:5760", 57600),
    ("/dev/ttyUSB0,115200", "/dev/ttyUSB0", 115200),
    ("/dev/ttyACM0", "/dev/ttyACM0", 57600),
])
def test_connection_strings(url, device, baud):
    assert parse_connection(url) == (device, baud)


@pytest.mark.parametrize("url", ["", "udp:127.0.0.1", "http://x", "udp:127.0.0.1:99999", "tcp::5760", "foo"])
def test_bad_connection_strings(url):
    with pytest.raises(ConnectError, match="connection string"):
        parse_connection(url)


def test_math_sanity():
    assert math.isclose(min_turn_radius(17, 45), 29.47, rel_tol=1e-3)


def test_path_decomposed_into_dubins_segments():
    from runtime.motion import plan_path

    p = plan_path((0.0, 0.0, 1.0), (-100.0, 300.0), 50.0, (0.0, math.pi))   # LSL, arriving heading west
    c = Carrot(p.extended(250.0), 125.0, 50.0)
    kinds = [seg[0] for seg in c.segments]
    assert kinds == ["L", "S", "L", "S"]
    first, last_arc = c.segments[0], c.segments[2]
    assert (first[3], first[4]) == pytest.approx((-50 * math.sin(1.0), 50 * math.cos(1.0)), abs=1.0)
    assert (last_arc[3], last_arc[4]) == pytest.approx((-100.0, 250.0), abs=1.0)
    assert c.segments[-1][2] == pytest.approx(c.length)
    # monotone lookup
    assert c.segment(10.0)[0] == "L" and c.segment(c.length)[0] == "S" and c.segment(0.0)[0] == "S"
