"""Vectorised Dubins lengths (runtime.dubins) against the scalar reference.

Tolerances: the float64 per-word kernels agree with the reference to 1e-9
relative (observed ~1e-14); the public float32 results to 1e-6 relative (they
are float64 results rounded to float32, i.e. within 6e-8).
"""

import math

import numpy as np
import pytest

from runtime import dubins
from runtime import dubins_reference as ref

WORD_RTOL = 1e-9
F32_RTOL = 1e-6


def random_problem(seed, n=400):
    """A random start pose, radius, float32 targets within ~6 rho and headings."""
    rng = np.random.default_rng(seed)
    rho = rng.uniform(5.0, 80.0)
    start = (rng.uniform(-1e4, 1e4), rng.uniform(-1e4, 1e4), rng.uniform(-7.0, 7.0))
    x = (start[0] + rng.uniform(-6, 6, n) * rho).astype(np.float32)
    y = (start[1] + rng.uniform(-6, 6, n) * rho).astype(np.float32)
    heading = rng.uniform(-7.0, 7.0, n)
    return start, x, y, rho, heading


def reference(start, x, y, rho, heading, fn):
    heading = np.broadcast_to(heading, x.shape)
    return np.array([fn(start, (float(a), float(b), float(h)), rho) for a, b, h in zip(x, y, heading)])


@pytest.mark.parametrize("word", ref.ALL_WORDS)
@pytest.mark.parametrize("seed", range(4))
def test_each_word_matches_reference(word, seed):
    start, x, y, rho, heading = random_problem(seed)
    got = dubins.word_lengths(start, x, y, rho, heading, word)
    want = reference(start, x, y, rho, heading, lambda s, e, r: ref.word_length(s, e, r, word))
    assert np.array_equal(np.isfinite(got), np.isfinite(want)), "feasibility differs"
    fin = np.isfinite(want)
    assert fin.any()
    np.testing.assert_allclose(got[fin], want[fin], rtol=WORD_RTOL)


@pytest.mark.parametrize("words, ref_words", [("csc", ref.CSC_WORDS), ("all", ref.ALL_WORDS)])
@pytest.mark.parametrize("seed", range(3))
def test_shortest_length_per_target_heading(words, ref_words, seed):
    start, x, y, rho, heading = random_problem(seed + 10)
    got = dubins.dubins_lengths(start, x, y, rho, heading, words=words)
    assert got.dtype == np.float32
    want = reference(start, x, y, rho, heading, lambda s, e, r: ref.shortest_length(s, e, r, ref_words))
    np.testing.assert_allclose(got, want, rtol=F32_RTOL)


def test_fixed_heading_and_bidirectional():
    start, x, y, rho, _ = random_problem(20)
    h = 0.4
    fixed = dubins.dubins_lengths(start, x, y, rho, h)
    want = reference(start, x, y, rho, h, lambda s, e, r: ref.shortest_length(s, e, r, ref.CSC_WORDS))
    np.testing.assert_allclose(fixed, want, rtol=F32_RTOL)
    back = dubins.dubins_lengths(start, x, y, rho, h + math.pi)
    both = dubins.dubins_lengths(start, x, y, rho, h, bidirectional=True)
    np.testing.assert_array_equal(both, np.minimum(fixed, back))


def test_far_from_origin_keeps_precision():
    # 150 km from the ENU origin: a float32 start pose would be off by ~8 mm
    start, x, y, rho, heading = random_problem(30)
    shift = 150_000.0
    start = (start[0] + shift, start[1] - shift, start[2])
    x = (x.astype(np.float64) + shift).astype(np.float32)
    y = (y.astype(np.float64) - shift).astype(np.float32)
    got = dubins.dubins_lengths(start, x, y, rho, heading)
    want = reference(start, x, y, rho, heading, lambda s, e, r: ref.shortest_length(s, e, r, ref.CSC_WORDS))
    np.testing.assert_allclose(got, want, rtol=F32_RTOL)


def test_rotation_and_translation_invariance():
    start, x, y, rho, heading = random_problem(40)
    a = dubins.dubins_lengths(start, x, y, rho, heading, dtype=np.float64)
    # rotate the whole problem by 1 rad about the start position
    c, s = math.cos(1.0), math.sin(1.0)
    dx, dy = x.astype(np.float64) - start[0], y.astype(np.float64) - start[1]
    x2, y2 = start[0] + c * dx - s * dy, start[1] + s * dx + c * dy
    b = dubins.dubins_lengths((start[0], start[1], start[2] + 1.0), x2, y2, rho, heading + 1.0,
                              dtype=np.float64)
    np.testing.assert_allclose(a, b, rtol=1e-9)


# ----------------------------------------------------------- hand-computed cases

RHO = 20.0
ORIGIN = (0.0, 0.0, 0.0)


def one(x, y, heading, **kw):
    return float(dubins.dubins_lengths(ORIGIN, np.array([x]), np.array([y]), RHO, heading,
                                       dtype=np.float64, **kw)[0])


@pytest.mark.parametrize("words", ["csc", "all"])
def test_straight_ahead(words):
    assert one(100.0, 0.0, 0.0, words=words) == pytest.approx(100.0, rel=1e-12)
    assert one(100.0, 0.0, None) == pytest.approx(100.0, rel=1e-12)


@pytest.mark.parametrize("d", [0.0, 30.0])
def test_u_turn(d):
    # half a left circle ends at (0, 2 rho) heading west; then d metres straight
    assert one(-d, 2 * RHO, math.pi) == pytest.approx(math.pi * RHO + d, rel=1e-12)
    assert one(-d, -2 * RHO, math.pi) == pytest.approx(math.pi * RHO + d, rel=1e-12)  # right


@pytest.mark.parametrize("d", [RHO, 3 * RHO])
def test_point_directly_behind_free_heading(d):
    # tangent from (-d, 0) to the left circle: straight d, arc pi + 2 atan(rho/d)
    want = d + RHO * (math.pi + 2 * math.atan(RHO / d))
    assert one(-d, 0.0, None) == pytest.approx(want, rel=1e-12)


def test_point_directly_behind_same_heading():
    # (-d, 0) heading east: reference only, it is a loop (LSL/RSR with a 2 pi turn)
    want = ref.shortest_length(ORIGIN, (-50.0, 0.0, 0.0), RHO, ref.CSC_WORDS)
    assert one(-50.0, 0.0, 0.0) == pytest.approx(want, rel=1e-12)
    assert want == pytest.approx(50.0 + 2 * math.pi * RHO, rel=1e-12)


# ------------------------------------------------------------ free arrival heading


def brute_force_free(start, x, y, rho, n_headings=720):
    headings = np.linspace(0.0, 2 * math.pi, n_headings, endpoint=False)
    return min(ref.shortest_length(start, (x, y, h), rho) for h in headings)


def test_free_heading_is_minimum_over_headings():
    rng = np.random.default_rng(5)
    rho, start = 15.0, (3.0, -2.0, 0.7)
    # half of the points within the start circles (where the answer is CC or the
    # far-side tangent), half around them
    c = np.array([[start[0] - rho * math.sin(start[2]), start[1] + rho * math.cos(start[2])],
                  [start[0] + rho * math.sin(start[2]), start[1] - rho * math.cos(start[2])]])
    inside = c[rng.integers(0, 2, 12)] + rng.uniform(-0.7, 0.7, (12, 2)) * rho
    around = np.array(start[:2]) + rng.uniform(-4, 4, (12, 2)) * rho
    pts = np.vstack([inside, around])
    got = dubins.dubins_lengths(start, pts[:, 0], pts[:, 1], rho, None, dtype=np.float64)
    for (px, py), g in zip(pts, got):
        brute = brute_force_free(start, px, py, rho)
        assert g <= brute * (1 + 1e-9)  # a real path exists no longer than any heading's
        assert brute - g <= 0.01 * rho  # and the heading grid gets close to it


def test_free_heading_bounds():
    start, x, y, rho, heading = random_problem(50)
    free = dubins.dubins_lengths(start, x, y, rho, None, dtype=np.float64)
    fixed = dubins.dubins_lengths(start, x, y, rho, heading, dtype=np.float64)
    euclid = np.hypot(x - start[0], y - start[1])
    assert np.all(free <= fixed * (1 + 1e-12))
    assert np.all(free >= euclid * (1 - 1e-12))


# ------------------------------------------------------------- reference sampler


@pytest.mark.parametrize("seed", range(5))
def test_sample_path_reaches_goal(seed):
    rng = np.random.default_rng(seed)
    start = (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-4, 4))
    end = (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-4, 4))
    step = 2.0
    pts = ref.sample_path(start, end, 12.0, step)
    assert pts.shape[1] == 3
    np.testing.assert_allclose(pts[0], [start[0], start[1], start[2] % (2 * math.pi)], atol=1e-9)
    np.testing.assert_allclose(pts[-1, :2], end[:2], atol=1e-9)
    dh = (pts[-1, 2] - end[2] + math.pi) % (2 * math.pi) - math.pi
    assert abs(dh) < 1e-9
    gaps = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
    assert gaps.max() <= step + 1e-9  # chords are never longer than the arc step
    length, _, _ = ref.shortest_path(start, end, 12.0)
    assert gaps.sum() <= length + 1e-9
    assert gaps.sum() >= length * 0.99


def test_shortest_path_reports_word_and_parameters():
    length, word, (t, p, q) = ref.shortest_path(ORIGIN, (100.0, 0.0, 0.0), RHO)
    assert word in ("LSL", "RSR") and length == pytest.approx(100.0)
    assert (t, p * RHO, q) == pytest.approx((0.0, 100.0, 0.0), abs=1e-9)
    with pytest.raises(ValueError):
        ref.sample_path(ORIGIN, (500.0, 0.0, 0.0), RHO, 1.0, words=ref.CCC_WORDS)


def test_tangent_circles_on_grid_geometry():
    # rho = 60, target (72, 24) heading east: the left start circle (0, 60) and the
    # goal's right circle (72, -36) are exactly 2 rho apart (a 3-4-5 triangle), so
    # the best path is LR with no straight: two arcs of atan(3/4) each
    want = 2 * 60.0 * math.atan(0.75)
    got = dubins.dubins_lengths(ORIGIN, np.array([72.0]), np.array([24.0]), 60.0, 0.0,
                                dtype=np.float64)
    assert got[0] == pytest.approx(want, rel=1e-12)
    assert ref.shortest_length(ORIGIN, (72.0, 24.0, 0.0), 60.0) == pytest.approx(want, rel=1e-12)
    assert ref.shortest_path(ORIGIN, (72.0, 24.0, 0.0), 60.0)[1] == "LSR"


def test_grid_of_targets_against_reference():
    # exact grid coordinates hit the boundary cases random poses miss
    rho = 60.0
    g = np.arange(-240.0, 241.0, 12.0)
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    keep = (x != 0) | (y != 0)  # the start itself: length 0 (or a full loop), skipped
    x, y = x[keep], y[keep]
    for h in (0.0, 0.5 * math.pi, math.pi, 2.0):
        for words, ref_words in (("csc", ref.CSC_WORDS), ("all", ref.ALL_WORDS)):
            got = dubins.dubins_lengths(ORIGIN, x, y, rho, h, words=words, dtype=np.float64)
            want = reference(ORIGIN, x, y, rho, h,
                             lambda s, e, r: ref.shortest_length(s, e, r, ref_words))
            np.testing.assert_allclose(got, want, rtol=1e-9)
