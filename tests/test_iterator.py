"""The Iterator <Done, next, Remaining> (paper III-B.1), resort and skip_run."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.iterator import Iterator
from runtime.sorters import DistanceSorter, GivenSorter, LastSorter, RandomSorter


def drain(it):
    """Offer order from the current state: next, then R, consuming the iterator."""
    out = []
    while it.has_next():
        out.append(it.next)
        it.remove_next()
    return out


def grid_sorter(rows=12, cols=15, rho=40.0):
    r, c = np.divmod(np.arange(rows * cols), cols)
    x = (c * 50.0 + 25.0).astype(np.float32)
    y = (r * 50.0 + 25.0).astype(np.float32)
    return DistanceSorter(x, y, rho), x, y


# ------------------------------------------------------------- paper semantics


@pytest.mark.parametrize("lazy", [True, False])
def test_initial_state(lazy):
    it = Iterator(10, lazy=lazy)
    assert it.has_next() and it.next in range(10)
    assert it.done_count == 0  # D = {}
    assert it.remaining_count == 9  # R = L \ {n}
    assert set(it.remaining_ids()) == set(range(10)) - {it.next}


@pytest.mark.parametrize("lazy", [True, False])
def test_remove_next_visits_every_location_once_then_null(lazy):
    it = Iterator(50, lazy=lazy, chunk=4)
    seen = []
    for k in range(50):
        assert it.has_next()
        seen.append(it.next)
        it.remove_next()
        assert it.done_count == k + 1 and it.done[seen[-1]]
        assert it.remaining_count == max(0, 50 - k - 2)
    assert sorted(seen) == list(range(50)) and seen == list(range(50))  # default: by id
    assert not it.has_next() and it.next is None
    with pytest.raises(RuntimeError):
        it.remove_next()


def test_reset_reinitialises():
    s, _, _ = grid_sorter()
    pose = (300.0, 200.0, 1.0)
    it = Iterator(len(s.x), s, pose)
    first = drain(Iterator(len(s.x), s, pose))
    for _ in range(37):
        it.remove_next()
    it.reset()
    assert it.done_count == 0 and it.remaining_count == len(s.x) - 1
    assert drain(it) == first
    it.reset()
    assert it.next == first[0]


def test_single_location():
    it = Iterator(1)
    assert it.next == 0 and it.remaining_count == 0
    it.remove_next()
    assert not it.has_next()
    it.reset()
    assert it.next == 0


def test_initial_order_is_the_sorters():
    s, _, _ = grid_sorter()
    pose = (100.0, 500.0, -0.5)
    ids = np.arange(len(s.x))
    want = list(ids[np.lexsort((ids, s.lengths(ids, pose)))])
    assert drain(Iterator(len(ids), s, pose)) == want
    assert drain(Iterator(len(ids), s, pose, lazy=False)) == want


@pytest.mark.parametrize("lazy", [True, False])
def test_resort_keeps_next_and_orders_remaining_from_new_pose(lazy):
    s, _, _ = grid_sorter()
    it = Iterator(len(s.x), s, (0.0, 0.0, 0.0), lazy=lazy, chunk=8)
    for _ in range(20):
        it.remove_next()
    n = it.next
    new_pose = (600.0, 400.0, 2.5)
    it.resort(new_pose)
    assert it.next == n
    rest = it.remaining_ids()
    want = [n] + list(rest[np.lexsort((rest, s.lengths(rest, new_pose)))])
    assert drain(it) == want


def test_resort_after_exhaustion_is_harmless():
    it = Iterator(3)
    drain(it)
    it.resort((0.0, 0.0, 0.0))
    assert not it.has_next() and it.remaining_count == 0


# --------------------------------------------------------------------- skip_run


def one_by_one(it, mask):
    removed = []
    while it.has_next() and mask[it.next]:
        removed.append(it.next)
        it.remove_next()
    return removed


def assert_same_state(a, b):
    assert a.next == b.next
    np.testing.assert_array_equal(a.done, b.done)
    assert a.remaining_count == b.remaining_count


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(1, 300),
    seed=st.integers(0, 2**32 - 1),
    lazy=st.booleans(),
    chunk=st.integers(1, 40),
    ops=st.lists(st.sampled_from(["skip", "remove", "resort", "reset"]), min_size=1, max_size=25),
    p_true=st.sampled_from([0.0, 0.5, 0.9, 0.99, 1.0]),
)
def test_skip_run_equals_remove_next_one_by_one(n, seed, lazy, chunk, ops, p_true):
    rng = np.random.default_rng(seed)
    given_order = rng.permutation(n)  # a random offer order; resorts draw new ones
    sorter = RandomSorter(seed) if seed % 2 else GivenSorter(given_order, n)
    twin = RandomSorter(seed) if seed % 2 else GivenSorter(given_order, n)
    a = Iterator(n, sorter, lazy=lazy, chunk=chunk)  # the reference, one by one
    b = Iterator(n, twin, lazy=lazy, chunk=chunk)  # the vectorised one
    for op in ops:
        if op == "skip":
            mask = rng.random(n) < p_true
            removed = one_by_one(a, mask)
            count, first, last = b.skip_run(mask)
            assert count == len(removed)
            assert (first, last) == ((removed[0], removed[-1]) if removed else (-1, -1))
        elif op == "remove" and a.has_next():
            a.remove_next()
            b.remove_next()
        elif op == "resort":
            a.resort(None)
            b.resort(None)
        elif op == "reset":
            a.reset()
            b.reset()
        assert_same_state(a, b)
    assert drain(a) == drain(b)


def test_skip_run_with_distance_order_and_patrol_region():
    s, x, y = grid_sorter(30, 40)
    n = len(x)
    in_region = (x > 1200) & (y > 900)  # the patrol region; skip what is not in it
    pose = (100.0, 100.0, 0.0)
    a, b = Iterator(n, s, pose, chunk=16), Iterator(n, s, pose, chunk=16)
    while a.has_next():
        removed = one_by_one(a, ~in_region)
        count, first, last = b.skip_run(~in_region)
        assert count == len(removed) and (count == 0 or (first, last) == (removed[0], removed[-1]))
        assert_same_state(a, b)
        if a.has_next():  # "go.next" to a patrol cell, resort on the arrival pose
            assert in_region[a.next]
            arrival = (float(x[a.next]), float(y[a.next]), 0.0)
            for it in (a, b):
                it.resort(arrival)
                it.remove_next()


def test_skip_run_edge_cases():
    it = Iterator(5)
    assert it.skip_run(np.zeros(5, dtype=bool)) == (0, -1, -1)
    assert it.next == 0
    assert it.skip_run(np.ones(5, dtype=bool)) == (5, 0, 4)
    assert not it.has_next() and it.done.all()
    assert it.skip_run(np.ones(5, dtype=bool)) == (0, -1, -1)
    with pytest.raises(ValueError):
        it.skip_run(np.ones(4, dtype=bool))


def test_skip_run_stops_at_first_false_in_offer_order():
    it = Iterator(6, GivenSorter([5, 4, 3, 2, 1, 0], 6))
    mask = np.array([True, True, False, True, True, True])
    assert it.skip_run(mask) == (3, 5, 3)
    assert it.next == 2 and list(np.flatnonzero(it.done)) == [3, 4, 5]


def test_last_sorter_offers_yes_locations_after_the_rest():
    yes = np.zeros(20, dtype=bool)
    yes[[3, 7, 11]] = True
    it = Iterator(20, LastSorter(yes))
    order = drain(it)
    assert order[-3:] == [3, 7, 11]


# ------------------------------------------------------------------------ memory


def test_memory_per_location_is_small():
    n = 1_000_000
    r, c = np.divmod(np.arange(n), 1000)
    x, y = (c * 50.0).astype(np.float32), (r * 50.0).astype(np.float32)
    it = Iterator(n, DistanceSorter(x, y, 60.0), (0.0, 0.0, 0.0))
    positions = x.nbytes + y.nbytes
    per_location = (it.nbytes + positions) / n
    assert per_location <= 100
    # spatial order: Done and alive masks, an int32 id in bucket order, ~1/4 bucket of int64 start
    # and two int32 counts; no key per location until a search materialises
    assert it._spatial is not None and it.nbytes / n <= 12
    it.skip_run(np.ones(n, dtype=bool))
    assert not it.has_next()
    keys = Iterator(n, DistanceSorter(x, y, 60.0), (0.0, 0.0, 0.0), spatial=False)
    assert keys.nbytes / n <= 9  # 1 byte of Done mask + 8 bytes of key
    keys.skip_run(np.ones(n, dtype=bool))
    assert not keys.has_next()
