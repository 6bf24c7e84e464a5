"""The spatial order (runtime.spatial): exactly the offers of a full sort, far fewer lengths."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.dubins import dubins_lengths
from runtime.iterator import Iterator
from runtime.sorters import DistanceSorter, EuclideanSorter
from runtime.spatial import BucketGrid, upper_bound_term


def grid_positions(rows, cols, cell, heading=0.0, jitter=0.0, rng=None):
    r, c = np.divmod(np.arange(rows * cols), cols)
    u, v = c * cell + cell / 2, r * cell + cell / 2
    ch, sh = math.cos(heading), math.sin(heading)
    x, y = u * ch - v * sh, u * sh + v * ch
    if jitter:
        x = x + rng.uniform(-jitter, jitter, len(x))
        y = y + rng.uniform(-jitter, jitter, len(y))
    return x.astype(np.float32), y.astype(np.float32)


def make_sorter(kind, x, y, rho, rng):
    n = len(x)
    if kind == "euclidean":
        return EuclideanSorter(x, y)
    if kind == "free":
        return DistanceSorter(x, y, rho, None)
    if kind == "fixed":
        return DistanceSorter(x, y, rho, float(rng.uniform(0, 2 * math.pi)))
    if kind == "axis":
        return DistanceSorter(x, y, rho, math.pi / 2, bidirectional=True)
    if kind == "six":
        return DistanceSorter(x, y, rho, 0.0, bidirectional=True, words="all")
    if kind == "per-location":
        return DistanceSorter(x, y, rho, rng.uniform(0, 2 * math.pi, n))
    raise ValueError(kind)


def arrival_pose(sorter, x, y, i, rng):
    """The pose on arrival at i: the fixed heading when there is one, else a random one."""
    h = getattr(sorter, "arrival_heading", None)
    if h is None or np.ndim(h) > 0:
        h = float(rng.uniform(-math.pi, math.pi))
    elif getattr(sorter, "bidirectional", False) and rng.random() < 0.5:
        h = float(h) + math.pi
    return (float(x[i]), float(y[i]), float(h))


def mission(it, sorter, x, y, seed, ops):
    """A whole mission: the sequence of offered locations, resorting on each arrival pose."""
    rng = np.random.default_rng(seed)
    offered = []
    for op in ops:
        if not it.has_next():
            break
        offered.append(it.next)
        if op == "go":  # go_next: resort on the arrival pose, then remove on arrival
            it.resort(arrival_pose(sorter, x, y, it.next, rng))
            it.remove_next()
        elif op == "remove":  # not interesting: removed at the same pose
            it.remove_next()
        elif op == "skip":
            mask = rng.random(len(x)) < 0.9
            offered.append(("skip",) + it.skip_run(mask))
    while it.has_next():  # the rest, one go_next each
        offered.append(it.next)
        it.resort(arrival_pose(sorter, x, y, it.next, rng))
        it.remove_next()
    return offered


KINDS = ["euclidean", "free", "fixed", "axis", "six", "per-location"]


@settings(max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    seed=st.integers(0, 2**32 - 1),
    layout=st.sampled_from(["grid", "rotated", "jittered", "random", "clustered"]),
    ops=st.lists(st.sampled_from(["go", "go", "go", "remove", "skip"]), min_size=0, max_size=30),
)
def test_spatial_offers_exactly_what_a_full_sort_offers(kind, seed, layout, ops):
    rng = np.random.default_rng(seed)
    rows, cols = int(rng.integers(1, 25)), int(rng.integers(1, 25))
    cell = float(rng.choice([3.0, 30.0, 50.0]))
    if layout == "grid":
        x, y = grid_positions(rows, cols, cell)
    elif layout == "rotated":
        x, y = grid_positions(rows, cols, cell, heading=float(rng.uniform(0, math.pi)))
    elif layout == "jittered":
        x, y = grid_positions(rows, cols, cell, jitter=cell / 3, rng=rng)
    elif layout == "random":
        n = rows * cols
        x, y = (rng.uniform(-1, 1, (2, n)) * cell * 20).astype(np.float32)
    else:  # a few tight clusters far apart
        n = rows * cols
        centres = rng.uniform(-5000, 5000, (3, 2))
        k = rng.integers(0, 3, n)
        x, y = (centres[k].T + rng.normal(0, cell, (2, n))).astype(np.float32)
    rho = float(rng.choice([20.0, 50.0, 120.0]))
    pose = (float(rng.uniform(-300, 300)), float(rng.uniform(-300, 300)), float(rng.uniform(-4, 4)))
    sa, sb = make_sorter(kind, x, y, rho, np.random.default_rng(seed)), make_sorter(kind, x, y, rho, np.random.default_rng(seed))
    full = Iterator(len(x), sa, pose, lazy=False)
    spatial = Iterator(len(x), sb, pose)
    assert spatial._spatial is not None and full._spatial is None
    assert mission(spatial, sb, x, y, seed, ops) == mission(full, sa, x, y, seed, ops)


@pytest.mark.parametrize("kind", KINDS)
def test_ties_on_a_symmetric_grid_go_by_id(kind):
    # every neighbour of the centre cell is equally far: the order must still be by id
    x, y = grid_positions(21, 21, 50.0)
    rng = np.random.default_rng(3)
    sa, sb = make_sorter(kind, x, y, 50.0, rng), make_sorter(kind, x, y, 50.0, np.random.default_rng(3))
    centre = (float(x[220]), float(y[220]), 0.0)
    full, spatial = Iterator(len(x), sa, centre, lazy=False), Iterator(len(x), sb, centre)
    assert mission(spatial, sb, x, y, 1, ["go"] * 50) == mission(full, sa, x, y, 1, ["go"] * 50)


def test_a_cover_evaluates_a_neighbourhood_not_everything():
    x, y = grid_positions(200, 200, 50.0)
    s = DistanceSorter(x, y, 50.0, math.pi / 2, bidirectional=True)
    it = Iterator(len(x), s, (-100.0, 0.0, math.pi / 2))
    total = 0
    for _ in range(300):
        it.resort((float(x[it.next]), float(y[it.next]), math.pi / 2))
        it.remove_next()
        total += it._spatial.evaluated
    assert total < 300 * 200  # a full sort evaluates 40 000 per visit
    assert it._spatial._fallback is None


def test_restore_and_reset_keep_the_order_exact():
    x, y = grid_positions(30, 30, 50.0)
    rng = np.random.default_rng(5)
    done = rng.random(len(x)) < 0.6
    pose = (700.0, 300.0, 1.0)
    sa, sb = DistanceSorter(x, y, 60.0, None), DistanceSorter(x, y, 60.0, None)
    full, spatial = Iterator(len(x), sa, pose, lazy=False), Iterator(len(x), sb, pose)
    nxt = int(np.flatnonzero(~done)[0])
    for it in (full, spatial):
        it.restore(done, nxt, pose)
    assert mission(spatial, sb, x, y, 2, ["go"] * 20) == mission(full, sa, x, y, 2, ["go"] * 20)
    for it in (full, spatial):
        it.reset(pose)
    assert mission(spatial, sb, x, y, 2, ["remove"] * 20) == mission(full, sa, x, y, 2, ["remove"] * 20)


@pytest.mark.parametrize("arrival", [None, 0.7])
@pytest.mark.parametrize("words", ["csc", "all"])
def test_dubins_length_bounds(arrival, words):
    # d <= Dubins length <= d + C rho, the two bounds the search rests on
    rng = np.random.default_rng(11)
    rho = 50.0
    x, y = rng.uniform(-400, 400, (2, 20000))
    for pose in [(0.0, 0.0, 0.0), (13.0, -7.0, 2.0), (-50.0, 50.0, -2.9)]:
        length = dubins_lengths(pose, x, y, rho, arrival, words=words, dtype=np.float64)
        d = np.hypot(x - pose[0], y - pose[1])
        assert np.all(length >= d * (1 - 1e-12))
        assert np.all(length <= d + upper_bound_term(rho, arrival, words))
        # and the bound is not loose by orders of magnitude: some targets come within 2 rho of it
        assert np.max(length - d) > upper_bound_term(rho, arrival, words) / 4


def test_buckets_hold_every_location_once():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-1000, 3000, (2, 5000)).astype(np.float32)
    g = BucketGrid(x, y)
    ids = g.ids_in(np.arange(g.nx * g.ny))
    assert sorted(ids) == list(range(5000))
    assert np.all(g.bucket_of(x[ids], y[ids])[:-1] <= g.bucket_of(x[ids], y[ids])[1:])


def test_bucket_of_one_agrees_with_bucket_of():
    rng = np.random.default_rng(4)
    x, y = rng.uniform(-1000, 3000, (2, 20000)).astype(np.float32)
    g = BucketGrid(x, y)
    many = g.bucket_of(x, y)
    assert all(g.bucket_of_one(x[i], y[i]) == many[i] for i in range(0, 20000, 7))


def _layout(name, rng):
    if name == "grid":
        return grid_positions(30, 30, 50.0)
    if name == "jittered":
        return grid_positions(30, 30, 50.0, jitter=15.0, rng=rng)
    # one dense cluster far from a sparse field: a bucket of the field's size holds hundreds
    x = np.concatenate([rng.uniform(0, 3000, 200), rng.normal(1500, 2.0, 700)])
    y = np.concatenate([rng.uniform(0, 3000, 200), rng.normal(1500, 2.0, 700)])
    return x.astype(np.float32), y.astype(np.float32)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("layout", ["grid", "jittered", "cluster"])
def test_small_steps_are_the_numpy_steps(kind, layout, monkeypatch):
    # the plain-Python steps and the memo change how keys are found, never which: the same offers
    # and the same number of keys evaluated as with every step in numpy
    import runtime.spatial as spatial

    def run(small_buckets):
        monkeypatch.setattr(spatial, "SMALL_BUCKETS", small_buckets)
        x, y = _layout(layout, np.random.default_rng(8))
        s = make_sorter(kind, x, y, 50.0, np.random.default_rng(8))
        it = Iterator(len(x), s, (-100.0, 40.0, 1.0))
        rng, offers = np.random.default_rng(8), []
        for op in ["go"] * 60 + ["skip"] + ["go"] * 60 + ["remove"] * 5 + ["go"] * 60:
            offers.append(it.next)
            if op == "skip":
                offers.append(it.skip_run(rng.random(len(x)) < 0.9))
                continue
            if op == "go":
                it.resort(arrival_pose(s, x, y, it.next, rng))
            it.remove_next()
        return offers, it.lengths_evaluated

    assert run(spatial.SMALL_BUCKETS) == run(0)


def test_a_cover_takes_most_keys_from_the_memo():
    x, y = grid_positions(30, 30, 50.0)
    s = DistanceSorter(x, y, 50.0, math.pi / 2, bidirectional=True)
    ranked = []
    rank = s.rank
    s.rank = lambda ids, pose: (ranked.append(len(ids)), rank(ids, pose))[1]
    it = Iterator(len(x), s, (-100.0, 0.0, math.pi / 2))
    full = Iterator(len(x), DistanceSorter(x, y, 50.0, math.pi / 2, bidirectional=True),
                    (-100.0, 0.0, math.pi / 2), lazy=False)
    assert mission(it, s, x, y, 4, []) == mission(full, full.sorter, x, y, 4, [])
    assert sum(ranked) < it.lengths_evaluated / 20  # the rest came from the memo, offset by offset


def test_the_memo_when_full_and_with_signed_zeros(monkeypatch):
    import runtime.spatial as spatial

    monkeypatch.setattr(spatial, "MEMO_SIZE", 7)
    x, y = grid_positions(12, 12, 50.0)
    x, y = x - x[0], y - y[0]  # a row and a column at 0.0; the pose at -0.0 makes them -0.0 - (-0.0)
    x[5], y[17] = np.float32(-0.0), np.float32(-0.0)
    for kind in ("free", "axis", "euclidean"):
        sa, sb = make_sorter(kind, x, y, 50.0, np.random.default_rng(1)), make_sorter(kind, x, y, 50.0, None)
        pose = (-0.0, -0.0, 0.0)
        full, it = Iterator(len(x), sa, pose, lazy=False), Iterator(len(x), sb, pose)
        assert mission(it, sb, x, y, 6, ["go"] * 30) == mission(full, sa, x, y, 6, ["go"] * 30)
        assert len(it._spatial._memo) <= 7
