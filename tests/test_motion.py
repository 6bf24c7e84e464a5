"""The motion planner (runtime.motion): plan_path, arrival_headings, ArrivalDetector.

Tolerances, and why:

* Lengths are the reference's own sums (or, for a free arrival, the same
  geometry as ``runtime.dubins``): equal to 1e-9 relative.
* The waypoints are chords of the path: on an arc of radius rho a chord of
  length s is shorter than its arc by s^3 / (24 rho^2), so the polyline is
  shorter than the path by at most step^2 / (24 rho^2) of its length (1/384
  for the default step rho/4), and never longer.
* Flying a planned path: the aircraft passes within 0.1 rho (5 m) of the
  target at worst (see tests/test_vehicle.py for the tracking error); the
  test asks for the acceptance radius, half a 50 m cell.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from iterplan.simulators.fixedwing import FixedWingModel
from runtime import dubins
from runtime import dubins_reference as ref
from runtime.motion import ArrivalDetector, arrival_headings, plan_path
from runtime.vehicle import Pose

RHO = 50.0
SPEED = 17.0
CELL = 50.0
ACCEPTANCE = CELL / 2

coords = st.floats(-2000.0, 2000.0, allow_nan=False)
angles = st.floats(-7.0, 7.0, allow_nan=False)
radii = st.floats(5.0, 200.0, allow_nan=False)


def angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def reference_length(start, end, rho, words=ref.CSC_WORDS):
    """The reference's shortest length; its angle slack (1e-10) can make "stay put" -1e-9 m."""
    return max(0.0, ref.shortest_length(start, end, rho, words))


def polyline_length(points):
    return float(np.hypot(*np.diff(points, axis=0).T).sum())


def check_waypoints(path, start, target, rho, step):
    w = path.waypoints
    assert w.shape[1] == 2 and w.dtype == np.float64
    assert tuple(w[0]) == pytest.approx(start[:2], abs=1e-9)
    assert tuple(w[-1]) == (float(target[0]), float(target[1]))  # exactly
    gaps = np.hypot(*np.diff(w, axis=0).T)
    if len(gaps):  # the last point is the target itself, the sampled end within ~1e-8 m of it
        assert gaps.max() <= step + 1e-6
    poly = polyline_length(w)
    # + 1e-7 rho: the reference's resolution for targets ~1e-8 rho away (it rounds them to 0)
    assert poly <= path.length * (1 + 1e-9) + 1e-7 * rho
    assert poly >= path.length * (1 - step**2 / (24 * rho**2)) - 1e-6


# ------------------------------------------------------------------ fixed arrival


@settings(max_examples=200, deadline=None)
@given(coords, coords, angles, coords, coords, angles, radii, st.sampled_from(["csc", "all"]))
def test_fixed_arrival_is_the_shortest_dubins_path(x0, y0, h0, x1, y1, h1, rho, words):
    start, target = (x0, y0, h0), (x1, y1)
    path = plan_path(start, target, rho, h1, words=words)
    word_set = ref.CSC_WORDS if words == "csc" else ref.ALL_WORDS
    expected = reference_length(start, (x1, y1, h1), rho, word_set)
    assert path.length == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert path.end_pose.x == x1 and path.end_pose.y == y1
    assert angle_diff(path.end_pose.heading, h1) < 1e-12
    assert 0.0 <= path.end_pose.heading < 2 * math.pi
    assert path.start_pose == Pose(x0, y0, h0)
    check_waypoints(path, start, target, rho, rho / 4)


@settings(max_examples=200, deadline=None)
@given(coords, coords, angles, coords, coords, angles, radii)
def test_axis_arrival_takes_the_shorter_direction(x0, y0, h0, x1, y1, h, rho):
    start, target = (x0, y0, h0), (x1, y1)
    path = plan_path(start, target, rho, (h, h + math.pi))
    either = [reference_length(start, (x1, y1, a), rho) for a in (h, h + math.pi)]
    assert path.length == pytest.approx(min(either), rel=1e-9, abs=1e-9)
    chosen = h if either[0] <= either[1] else h + math.pi
    assert angle_diff(path.end_pose.heading, chosen) < 1e-12


def test_word_sets_and_step():
    start, target = (0.0, 0.0, 0.0), (30.0, 10.0)  # close: a CCC word is shorter than any CSC
    csc = plan_path(start, target, RHO, math.pi, words="csc")
    every = plan_path(start, target, RHO, math.pi, words="dubins")
    assert every.word in ("LRL", "RLR") and every.length < csc.length
    only = plan_path(start, target, RHO, math.pi, words=("RSR",))
    assert set(only.word) <= {"R", "S"}
    assert only.length == pytest.approx(ref.word_length(start, (30.0, 10.0, math.pi), RHO, "RSR"))
    fine = plan_path(start, (400.0, 300.0), RHO, 1.0, step=2.0)
    check_waypoints(fine, start, (400.0, 300.0), RHO, 2.0)
    with pytest.raises(ValueError):
        plan_path(start, target, RHO, 0.0, words="bogus")


def test_path_can_be_extended_on_the_arrival_heading():
    path = plan_path((0.0, 0.0, 0.0), (300.0, 300.0), RHO, math.pi / 2)
    extended = path.extended(100.0)
    assert np.array_equal(extended[:-1], path.waypoints)
    assert tuple(extended[-1]) == pytest.approx((300.0, 400.0))


# ------------------------------------------------------------------ free arrival


@settings(max_examples=300, deadline=None)
@given(coords, coords, angles, st.floats(-5, 5), st.floats(-5, 5), radii)
def test_free_arrival_is_the_shortest_turn_and_straight(x0, y0, h0, fx, fy, rho):
    # within 5 rho, so inside the turning circles too; not within a micrometre of
    # the start, where "0" and "a loop" are both right up to rounding
    assume(math.hypot(fx, fy) > 1e-6)
    start, target = (x0, y0, h0), (x0 + fx * rho, y0 + fy * rho)
    path = plan_path(start, target, rho, None)
    tx, ty = np.array([target[0]]), np.array([target[1]])
    sorter = dubins.point_lengths(start, tx, ty, rho, dtype=np.float64)[0]
    assert path.length == pytest.approx(sorter, rel=1e-9, abs=1e-9)
    # it is the Dubins path to its own end pose, and no fixed heading does better
    end = (target[0], target[1], path.end_pose.heading)
    assert path.length == pytest.approx(reference_length(start, end, rho), rel=1e-9, abs=1e-9)
    for h in np.linspace(0, 2 * math.pi, 13):
        assert path.length <= ref.shortest_length(start, (target[0], target[1], h), rho) * (1 + 1e-9) + 1e-9
    assert path.word in ("LS", "RS", "LR", "RL", "L", "R", "S", "")
    check_waypoints(path, start, target, rho, rho / 4)


def test_free_arrival_matches_the_sorter_on_grid_cells():
    # grid cells around a cell centre: with rho = one cell some lie exactly on a
    # turning circle (a straight of length 0) or at 3-4-5 offsets
    for rho in (CELL, 1.25 * CELL, 2.5 * CELL):
        for heading in np.arange(8) * (math.pi / 4):
            start = (1000.0, 2000.0, heading)
            offsets = [(i, j) for i in range(-6, 7) for j in range(-6, 7) if i or j]
            cells = [(1000.0 + i * CELL, 2000.0 + j * CELL) for i, j in offsets]
            xs, ys = np.array(cells).T
            sorter = dubins.point_lengths(start, xs, ys, rho, dtype=np.float64)
            mine = [plan_path(start, c, rho, None).length for c in cells]
            np.testing.assert_allclose(mine, sorter, rtol=1e-9, atol=1e-9)


def test_free_arrival_words():
    start = (0.0, 0.0, 0.0)
    assert plan_path(start, (500.0, 0.0), RHO, None).word == "S"
    assert plan_path(start, (300.0, 300.0), RHO, None).word == "LS"
    assert plan_path(start, (300.0, -300.0), RHO, None).word == "RS"
    inside_left = plan_path(start, (10.0, 30.0), RHO, None)  # inside the left turning circle
    assert inside_left.word in ("RS", "RL")
    same = plan_path(start, (0.0, 0.0), RHO, None)
    assert same.length == 0.0 and same.waypoints.shape == (1, 2)


def test_free_arrival_end_heading_is_the_final_direction():
    path = plan_path((0.0, 0.0, 0.0), (200.0, 400.0), RHO, None)
    assert path.word == "LS"
    last = path.waypoints[-1] - path.waypoints[-2]
    assert angle_diff(math.atan2(last[1], last[0]), path.end_pose.heading) < 1e-9


# ------------------------------------------------------------------ arrival settings


def test_arrival_headings():
    assert arrival_headings("free") is None
    assert arrival_headings(None) is None
    east, west = arrival_headings("cols")  # default grid: the column axis runs east
    assert angle_diff(east, 0.0) < 1e-12 and angle_diff(west, math.pi) < 1e-12
    north, south = arrival_headings("rows")  # the row axis runs north
    assert angle_diff(north, math.pi / 2) < 1e-12 and angle_diff(south, -math.pi / 2) < 1e-12
    # a grid turned to bearing 0: columns run north, rows run west
    assert angle_diff(arrival_headings("cols", 0.0)[0], math.pi / 2) < 1e-12
    assert angle_diff(arrival_headings("rows", 0.0)[0], math.pi) < 1e-12
    assert angle_diff(arrival_headings({"heading": 90.0}), 0.0) < 1e-12  # east
    assert angle_diff(arrival_headings({"heading": 225.0}), -3 * math.pi / 4) < 1e-12  # south-west
    with pytest.raises(ValueError):
        arrival_headings("diagonal")


# ------------------------------------------------------------------ arrival detection


def test_detector_fires_on_a_fly_through_even_in_one_long_step():
    det = ArrivalDetector((100.0, 0.0), radius=ACCEPTANCE)
    assert not det.update(Pose(0.0, 20.0, 0.0), Pose(50.0, 20.0, 0.0))  # not there yet
    assert det.update(Pose(50.0, 20.0, 0.0), Pose(150.0, 20.0, 0.0))  # jumps over it, 20 m abeam
    assert det.arrived


def test_detector_does_not_fire_on_a_miss():
    det = ArrivalDetector((100.0, 0.0), radius=ACCEPTANCE)
    assert not det.update(Pose(0.0, ACCEPTANCE + 1.0, 0.0), Pose(200.0, ACCEPTANCE + 1.0, 0.0))
    assert not det.update(Pose(130.0, 0.0, 0.0), Pose(200.0, 0.0, 0.0))  # already past
    assert not det.arrived


def test_detector_checks_the_heading():
    target = (0.0, 0.0)
    axis = ArrivalDetector(target, ACCEPTANCE, heading=(0.0, math.pi), heading_tolerance=math.radians(20))
    assert not axis.update((-1.0, -10.0, math.pi / 2), (1.0, 10.0, math.pi / 2))  # across the axis
    assert axis.update((10.0, 1.0, math.pi - 0.1), (-10.0, 0.0, math.pi - 0.1))  # along it, westward
    one_way = ArrivalDetector(target, ACCEPTANCE, heading=0.0, heading_tolerance=math.radians(20))
    assert not one_way.update((10.0, 1.0, math.pi), (-10.0, 0.0, math.pi))
    assert one_way.update((-10.0, 1.0, 0.2), (10.0, 0.0, 0.2))


# ------------------------------------------------------------------ flying the plan


def fly(path, start, detector, dt=0.1, max_extra=30.0):
    """Fly ``path`` from ``start``; the closest approach to the target and whether it arrived."""
    model = FixedWingModel(Pose(*start), SPEED, RHO)
    model.follow(path.extended(3 * RHO))
    prev = Pose(*start)
    closest = math.inf

    arrived_at = None

    def on_step(m):
        nonlocal prev, closest, arrived_at
        closest = min(closest, detector.closest_approach(prev, m.pose)[0])
        if arrived_at is None and detector.update(prev, m.pose):
            arrived_at = m.t
        prev = Pose(m.pose.x, m.pose.y, m.pose.heading)
        return arrived_at is not None and m.t > arrived_at + 2 * ACCEPTANCE / SPEED  # past it

    model.advance(path.length / SPEED + max_extra, dt, on_step)
    return closest, arrived_at


@pytest.mark.parametrize("arrival", ["free", "rows", "cols", {"heading": 30.0}])
def test_flying_a_planned_path_arrives(arrival):
    rng = np.random.default_rng(11)
    headings = arrival_headings(arrival)
    for _ in range(30):
        start = (rng.uniform(-500, 500), rng.uniform(-500, 500), rng.uniform(-math.pi, math.pi))
        r, a = rng.uniform(3, 12) * RHO, rng.uniform(-math.pi, math.pi)
        target = (start[0] + r * math.cos(a), start[1] + r * math.sin(a))
        path = plan_path(start, target, RHO, headings)
        detector = ArrivalDetector(target, ACCEPTANCE, heading=headings)
        closest, arrived_at = fly(path, start, detector)
        assert arrived_at is not None, (start, target, closest)
        assert closest < 0.15 * RHO
        # on entering the acceptance circle, i.e. up to its radius before the plan's time
        # (plus a little: corners cut make the flight slightly shorter)
        assert path.length / SPEED - arrived_at == pytest.approx(ACCEPTANCE / SPEED, abs=1.0)
