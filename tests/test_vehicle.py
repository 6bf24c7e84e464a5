"""The simulated fixed-wing (runtime.vehicle): kinematics, L1 tracking, loiter.

Tolerances, and why:

* Kinematics are exact by construction (constant speed, turn rate clipped to
  V / rho, exact arc per step), so speed and curvature are checked to rounding
  (1e-8 relative; the arc formula divides a ~1e-16 rounding error by the step's
  heading change, which is >= 1e-6 there, see ``FixedWingModel.step``).
* Straight lines and circles are tracked with no steady-state error by the
  L1 law (the chord argument in the module docstring): checked to 1e-3 rho
  after convergence.
* Dubins paths of radius exactly rho cannot be tracked exactly: where a
  straight meets an arc the law starts turning early (it looks L1 ahead) and
  on an arc it already needs the full turn rate, so a lag cannot be corrected
  before the next straight. Measured on 100 random CSC paths (17 m/s,
  rho = 50 m, L1 = 32.5 m): worst cross-track error 0.10 rho, median 0.05 rho;
  planned with 1.1 rho (a margin of turn rate): worst 0.058 rho. The bounds
  below, 0.15 rho and 0.08 rho, leave room for other seeds without hiding a
  regression (a period of 12 s instead of 8 s already gives 0.20 rho).
"""

import math

import numpy as np
import pytest

from iterplan.simulators.fixedwing import FixedWingModel
from runtime import dubins_reference as ref
from runtime.vehicle import Pose, wrap_pi

RHO = 50.0
SPEED = 17.0
DT = 0.1


def record(model, duration, dt=DT):
    """Fly ``duration`` seconds (rounded up to whole steps); poses after every step, the initial one first."""
    out = [(model.pose.x, model.pose.y, model.pose.heading)]
    duration = math.ceil(duration / dt - 1e-9) * dt
    model.advance(duration, dt, lambda m: out.append((m.pose.x, m.pose.y, m.pose.heading)) and False)
    return np.array(out)


def distance_to_polyline(points, poly):
    """Distance from each point (m, 2) to the polyline (n, 2), exact point-to-segment."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    best = np.full(len(points), np.inf)
    for k0 in range(0, len(a), 512):
        A, AB = a[k0:k0 + 512], ab[k0:k0 + 512]
        ap = points[:, None, :] - A[None, :, :]
        u = np.clip((ap * AB[None]).sum(-1) / (AB * AB).sum(-1)[None], 0.0, 1.0)
        d = np.hypot(*(ap - u[..., None] * AB[None]).transpose(2, 0, 1))
        best = np.minimum(best, d.min(1))
    return best


def dense_path(start, end, rho, lead_out):
    """The Dubins path sampled every 0.25 m, plus ``lead_out`` metres straight on."""
    length, word, params = ref.shortest_path(start, end, rho, ref.CSC_WORDS)
    dense = ref.sample_word(start, word, params, rho, 0.25)[:, :2]
    u = np.array([math.cos(end[2]), math.sin(end[2])])
    return length, word, params, np.vstack([dense, dense[-1] + lead_out * u])


def random_problem(rng, rho):
    start = (rng.uniform(-500, 500), rng.uniform(-500, 500), rng.uniform(-math.pi, math.pi))
    r, a = rng.uniform(3, 8) * rho, rng.uniform(-math.pi, math.pi)
    end = (start[0] + r * math.cos(a), start[1] + r * math.sin(a), rng.uniform(-math.pi, math.pi))
    return start, end


# ------------------------------------------------------------------ kinematics


def mixed_flight():
    """A track exercising every mode: Dubins legs, a capture from far off, loiters, headings."""
    rng = np.random.default_rng(7)
    model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
    tracks = []
    for _ in range(12):
        start = (model.pose.x, model.pose.y, model.pose.heading)
        end = (start[0] + rng.uniform(-700, 700), start[1] + rng.uniform(-700, 700), rng.uniform(-3, 3))
        length, word, params = ref.shortest_path(start, end, RHO, ref.CSC_WORDS)
        model.follow(ref.sample_word(start, word, params, RHO, RHO / 4)[:, :2])
        tracks.append(record(model, length / SPEED + 3.0))
    x, y = model.pose.x, model.pose.y
    model.follow(np.array([[x + 800.0, y + 800.0], [x + 1600.0, y]]))  # far off: a capture
    tracks.append(record(model, 150.0))
    model.loiter((model.pose.x + 300.0, model.pose.y), RHO, clockwise=False)
    tracks.append(record(model, 120.0))
    model.loiter((model.pose.x, model.pose.y), 2 * RHO)  # from the centre
    tracks.append(record(model, 120.0))
    for heading in (2.0, -2.5, 0.3):
        model.fly_heading(heading)
        tracks.append(record(model, 20.0))
    return model, np.vstack(tracks)


def test_constant_speed_and_distance():
    model, track = mixed_flight()
    steps = np.hypot(*np.diff(track[:, :2], axis=0).T)
    steps = steps[steps > 0]  # record() repeats the pose between tracks
    chord_of_tightest_arc = 2 * RHO * math.sin(SPEED * DT / (2 * RHO))
    assert steps.max() <= SPEED * DT * (1 + 1e-8)
    assert steps.min() >= chord_of_tightest_arc * (1 - 1e-8)
    assert model.distance == pytest.approx(SPEED * model.t, rel=1e-12)


def test_never_turns_tighter_than_min_radius():
    _, track = mixed_flight()
    dh = np.abs(wrap_pi_array(np.diff(track[:, 2])))
    assert dh.max() <= SPEED * DT / RHO * (1 + 1e-9)
    # geometric curvature: the circle through three consecutive positions
    a, b, c = track[:-2, :2], track[1:-1, :2], track[2:, :2]
    keep = (np.hypot(*(b - a).T) > 1.0) & (np.hypot(*(c - b).T) > 1.0)
    a, b, c = a[keep], b[keep], c[keep]
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    sides = np.hypot(*(b - a).T) * np.hypot(*(c - b).T) * np.hypot(*(a - c).T)
    radius = sides / np.maximum(2 * cross, 1e-300)
    assert radius.min() >= RHO * (1 - 1e-6)
    assert radius.min() <= RHO * (1 + 1e-6)  # and it does use its full turn rate


def wrap_pi_array(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def test_full_rate_turn_is_an_exact_circle():
    model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
    model.fly_heading(math.pi / 2 + 1.0)  # a left turn of more than 90 degrees
    track = record(model, 4.0)
    assert np.hypot(track[:, 0], track[:, 1] - RHO).max() == pytest.approx(RHO, abs=1e-9)
    assert np.hypot(track[:, 0], track[:, 1] - RHO).min() == pytest.approx(RHO, abs=1e-9)


def test_heading_mode_turns_the_short_way_then_holds():
    model = FixedWingModel(Pose(0.0, 0.0, 3.0), SPEED, RHO)
    model.fly_heading(-3.0)  # 0.28 rad to the left across +-pi, not 5.99 to the right
    track = record(model, 10.0)
    assert np.all(wrap_pi_array(np.diff(np.unwrap(track[:, 2]))) >= -1e-12)
    assert model.pose.heading == pytest.approx(-3.0, abs=1e-12)
    assert model.mode == "heading"


def test_advance_steps_time_and_stops_early():
    model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
    model.advance(1.05, 0.1)
    assert model.t == pytest.approx(1.05)
    assert model.pose.x == pytest.approx(SPEED * 1.05)
    calls = []
    model.advance(100.0, 0.1, lambda m: calls.append(m.t) or m.t >= 2.0)
    assert len(calls) == 10 and model.t == pytest.approx(2.05)


def test_altitude_and_speed_commands():
    model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO, altitude=0.0, climb_rate=5.0)
    model.set_altitude(12.0)
    model.advance(2.0)
    assert model.altitude == pytest.approx(10.0)
    model.advance(1.0)
    assert model.altitude == 12.0 and model.target_altitude == 12.0
    model.set_speed(25.0)
    x0 = model.pose.x
    model.advance(1.0)
    assert model.pose.x - x0 == pytest.approx(25.0)
    with pytest.raises(ValueError):
        model.set_speed(0.0)


def test_l1_distance_follows_arduPilot_formula_and_cap():
    model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
    assert model.l1_distance == pytest.approx(0.75 * 8.0 * SPEED / math.pi)
    fast = FixedWingModel(Pose(0.0, 0.0, 0.0), 60.0, RHO)
    assert fast.l1_distance == pytest.approx(1.6 * RHO)


# ------------------------------------------------------------------ tracking


@pytest.mark.parametrize(
    "y0, h0", [(300.0, 0.0), (300.0, math.pi), (-40.0, 0.5), (0.0, math.pi / 2), (1000.0, -2.5)]
)
def test_converges_onto_and_tracks_a_straight_line(y0, h0):
    model = FixedWingModel(Pose(0.0, y0, h0), SPEED, RHO)
    model.follow(np.array([[0.0, 0.0], [100.0, 0.0]]))  # the line y = 0, flown east, extended
    track = record(model, 200.0)
    y = track[:, 1]
    overshoot = max(0.0, (-np.sign(y0 or 1.0) * y).max())
    assert overshoot < 0.05 * RHO  # 45 degree capture: ~1.7 m observed
    assert np.abs(y[-600:]).max() < 1e-3 * RHO  # the last minute: on the line
    assert wrap_pi(model.pose.heading) == pytest.approx(0.0, abs=1e-6)
    assert model.mode == "follow"


@pytest.mark.parametrize("plan_rho, bound", [(RHO, 0.15 * RHO), (1.1 * RHO, 0.08 * RHO)])
def test_tracks_dubins_paths(plan_rho, bound):
    rng = np.random.default_rng(2024)
    worst = []
    for _ in range(25):
        start, end = random_problem(rng, plan_rho)
        length, word, params, dense = dense_path(start, end, plan_rho, lead_out=300.0)
        waypoints = ref.sample_word(start, word, params, plan_rho, plan_rho / 4)[:, :2]
        lead = waypoints[-1] + 300.0 * np.array([math.cos(end[2]), math.sin(end[2])])
        model = FixedWingModel(Pose(*start), SPEED, RHO)
        model.follow(np.vstack([waypoints, lead]))
        track = record(model, length / SPEED + 10.0)
        worst.append(distance_to_polyline(track[:, :2], dense).max())
    assert max(worst) < bound


def test_converges_onto_a_dubins_path_from_off_it():
    start, end = (0.0, 0.0, 0.0), (600.0, 400.0, math.pi / 2)
    length, word, params, dense = dense_path(start, end, RHO, lead_out=1000.0)
    waypoints = np.vstack([ref.sample_word(start, word, params, RHO, RHO / 4)[:, :2], dense[-1]])
    model = FixedWingModel(Pose(-150.0, 2 * RHO, -0.7), SPEED, RHO)  # 2 rho off, heading across
    model.follow(waypoints)
    track = record(model, length / SPEED + 40.0)
    error = distance_to_polyline(track[:, :2], dense)
    settled = np.flatnonzero(error > 0.15 * RHO)
    assert settled[-1] * DT < 30.0  # on the path (within the tracking bound) within 30 s
    assert error[-50:].max() < 1e-2 * RHO  # and on the lead-out line at the end


def test_flies_on_past_the_last_waypoint_on_the_last_heading():
    model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
    model.follow(np.array([[0.0, 0.0], [200.0, 0.0], [400.0, 200.0]]))
    record(model, 120.0)
    assert model.mode == "follow"
    assert model.pose.heading == pytest.approx(math.pi / 4, abs=1e-6)
    assert model.pose.y - model.pose.x == pytest.approx(-200.0, abs=1e-3)  # on the last line, extended
    i, s = model.progress()
    assert i == 1 and s > 200.0 + math.hypot(200.0, 200.0)


def test_progress_moves_forward_along_the_path():
    start, end = (0.0, 0.0, 0.0), (500.0, -300.0, math.pi)
    length, word, params = ref.shortest_path(start, end, RHO, ref.CSC_WORDS)
    model = FixedWingModel(Pose(*start), SPEED, RHO)
    model.follow(ref.sample_word(start, word, params, RHO, RHO / 4)[:, :2])
    seen = []
    model.advance(length / SPEED, DT, lambda m: seen.append(m.progress()) and False)
    segments, along = np.array([p[0] for p in seen]), np.array([p[1] for p in seen])
    assert np.all(np.diff(segments) >= 0) and np.all(np.diff(along) > 0)
    assert segments[-1] >= len(model.waypoints) - 3
    # on the path the along-track distance is the distance flown (up to corner cutting)
    assert along[-1] == pytest.approx(model.distance, rel=0.02)
    x, y = model.path_point(along[-1])
    assert math.hypot(x - model.pose.x, y - model.pose.y) < 0.15 * RHO


def test_follow_a_single_point_flies_to_it():
    model = FixedWingModel(Pose(0.0, 0.0, 1.0), SPEED, RHO)
    model.follow(np.array([[500.0, 0.0]]))
    track = record(model, 60.0)
    assert np.hypot(track[:, 0] - 500.0, track[:, 1]).min() < 0.1 * RHO


# ------------------------------------------------------------------ loiter


@pytest.mark.parametrize("radius", [RHO, 2 * RHO, 4 * RHO])
@pytest.mark.parametrize("clockwise", [True, False])
@pytest.mark.parametrize(
    "start", [(0.0, 0.0, 0.0), (600.0, -100.0, 2.0), (45.0, 20.0, -1.0), (10.0, 21.0, 0.0)]
)
def test_loiter_converges_to_the_circle(radius, clockwise, start):
    centre = (10.0, 20.0)
    model = FixedWingModel(Pose(*start), SPEED, RHO)
    model.loiter(centre, radius, clockwise)
    track = record(model, 240.0)
    last = track[-600:]
    r = np.hypot(last[:, 0] - centre[0], last[:, 1] - centre[1])
    assert np.abs(r - radius).max() < 1e-3 * RHO
    # the sense of rotation: angular momentum about the centre
    rx, ry = last[:, 0] - centre[0], last[:, 1] - centre[1]
    spin = np.sign(rx * np.sin(last[:, 2]) - ry * np.cos(last[:, 2]))
    assert np.all(spin == (-1.0 if clockwise else 1.0))
    assert model.mode == "loiter"


def test_loiter_tighter_than_the_aircraft_can_turn_is_refused():
    model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
    with pytest.raises(ValueError):
        model.loiter((0.0, 0.0), 0.9 * RHO)
