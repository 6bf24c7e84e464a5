"""Sorters: orders, ties by id, and the lazy order's equality with a full sort."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime import sorters
from runtime.dubins import dubins_lengths
from runtime.sorters import (
    DistanceSorter,
    EuclideanSorter,
    GivenSorter,
    IdSorter,
    LastSorter,
    LazyOrder,
    RandomSorter,
    full_order,
    make_sorter,
    pack_keys,
)


def order_of(sorter, ids, pose=None, chunk=None):
    """Offer order of ``ids`` through a LazyOrder (full sort when chunk is None)."""
    order = LazyOrder(pack_keys(sorter.rank(ids, pose), ids), chunk)
    out = []
    while (i := order.pop()) is not None:
        out.append(i)
    return np.array(out)


def grid(rows, cols, cell=50.0):
    r, c = np.divmod(np.arange(rows * cols), cols)
    return (c * cell + cell / 2).astype(np.float32), (r * cell + cell / 2).astype(np.float32)


def test_pack_keys_orders_by_rank_then_id():
    rank = np.array([3, 1, 3, 0, 1], dtype=np.uint32)
    ids = np.arange(5)
    assert list(full_order(pack_keys(rank, ids))) == [3, 1, 4, 0, 2]


def test_distance_sorter_is_exact_dubins_order():
    x, y = grid(40, 50)
    ids = np.arange(len(x))
    pose = (1000.0, 800.0, 0.3)
    s = DistanceSorter(x, y, rho=60.0, arrival_heading=0.0)
    lengths = dubins_lengths(pose, x, y, 60.0, 0.0)
    np.testing.assert_array_equal(order_of(s, ids, pose), np.lexsort((ids, lengths)))


def test_distance_sorter_on_a_subset_and_per_location_heading():
    x, y = grid(20, 20)
    heading = np.linspace(0, 6, len(x))
    ids = np.arange(0, len(x), 3)
    pose = (100.0, 400.0, 2.0)
    s = DistanceSorter(x, y, rho=40.0, arrival_heading=heading, words="all")
    lengths = dubins_lengths(pose, x[ids], y[ids], 40.0, heading[ids], words="all")
    np.testing.assert_array_equal(order_of(s, ids, pose), ids[np.lexsort((ids, lengths))])


def test_ties_broken_by_id():
    # a 3x3 grid seen from its centre: the 4 edge neighbours tie, so do the corners
    x, y = grid(3, 3)
    got = order_of(EuclideanSorter(x, y), np.arange(9), (75.0, 75.0, 0.0))
    assert list(got) == [4, 1, 3, 5, 7, 0, 2, 6, 8]
    # and the Dubins sorter orders equal lengths by id as well
    x4 = np.array([10.0, 0.0, 10.0, 5.0], dtype=np.float32)
    y4 = np.array([0.0, 0.0, 0.0, 0.0], dtype=np.float32)
    got = order_of(DistanceSorter(x4, y4, 5.0), np.arange(4), (-5.0, 0.0, 0.0))
    assert list(got) == [1, 3, 0, 2]


def test_last_puts_yes_locations_last():
    x, y = grid(10, 10)
    rng = np.random.default_rng(0)
    yes = rng.random(100) < 0.3
    pose = (200.0, 200.0, 1.0)
    base = DistanceSorter(x, y, 30.0)
    got = order_of(LastSorter(yes, base=base), np.arange(100), pose)
    n_no = int((~yes).sum())
    assert not yes[got[:n_no]].any() and yes[got[n_no:]].all()
    # within each group, the base order
    base_order = order_of(base, np.arange(100), pose)
    np.testing.assert_array_equal(got[:n_no], base_order[~yes[base_order]])
    np.testing.assert_array_equal(got[n_no:], base_order[yes[base_order]])
    # without a base: by id within each group
    plain = order_of(LastSorter(yes), np.arange(100))
    np.testing.assert_array_equal(plain, np.concatenate([np.flatnonzero(~yes), np.flatnonzero(yes)]))


def test_random_is_reproducible_with_a_seed():
    ids = np.arange(1000)
    a = order_of(RandomSorter(seed=7), ids)
    b = order_of(RandomSorter(seed=7), ids)
    c = order_of(RandomSorter(seed=8), ids)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(np.sort(a), ids)
    # one sorter gives a new order at each sort, the same sequence for the same seed
    s1, s2 = RandomSorter(seed=3), RandomSorter(seed=3)
    first, second = order_of(s1, ids), order_of(s1, ids)
    assert not np.array_equal(first, second)
    order_of(s2, ids)
    np.testing.assert_array_equal(order_of(s2, ids), second)


def test_given_order():
    s = GivenSorter([5, 2, 7], n_locations=8)
    assert list(order_of(s, np.arange(8))) == [5, 2, 7, 0, 1, 3, 4, 6]
    assert list(order_of(s, np.array([0, 2, 6, 7]))) == [2, 7, 0, 6]
    with pytest.raises(ValueError):
        GivenSorter([1, 1], n_locations=3)


def test_make_sorter_by_name():
    x, y = grid(2, 2)
    assert isinstance(make_sorter("distance", x=x, y=y, rho=10.0), DistanceSorter)
    assert isinstance(make_sorter("euclidean", x=x, y=y), EuclideanSorter)
    assert isinstance(make_sorter("random", seed=1), RandomSorter)
    assert isinstance(make_sorter("last", yes_mask=[True, False, False, True]), LastSorter)
    assert isinstance(make_sorter("given", order=[1, 0], n_locations=4), GivenSorter)
    assert isinstance(make_sorter("id"), IdSorter)
    with pytest.raises(ValueError):
        make_sorter("nearest")


@settings(max_examples=60, deadline=None)
@given(
    ranks=st.lists(st.integers(0, 20), min_size=0, max_size=400),  # few ranks: many ties
    chunk=st.integers(1, 64),
    seed=st.integers(0, 2**32 - 1),
)
def test_lazy_order_equals_full_sort(ranks, chunk, seed):
    rng = np.random.default_rng(seed)
    ids = np.sort(rng.choice(10_000, size=len(ranks), replace=False))
    rank = np.array(ranks, dtype=np.uint32)
    keys = pack_keys(rank, ids)
    want = ids[np.lexsort((ids, rank))]
    lazy = LazyOrder(keys.copy(), chunk)
    got = []
    while (i := lazy.pop()) is not None:
        got.append(i)
    np.testing.assert_array_equal(np.array(got, dtype=np.int64), want)
    np.testing.assert_array_equal(full_order(keys), want)


def test_lengths_rank_order_matches_float_order():
    v = np.array([0.0, 1e-30, 0.5, 1.0, 3.0e8, np.inf], dtype=np.float32)
    r = sorters.length_rank(v)
    assert np.all(np.diff(r.astype(np.int64)) > 0) and r.max() <= sorters.MAX_RANK


def test_distance_sorters_need_a_pose():
    x, y = grid(2, 2)
    with pytest.raises(ValueError):
        DistanceSorter(x, y, 10.0).rank(np.arange(4), None)
    with pytest.raises(ValueError):
        EuclideanSorter(x, y).rank(np.arange(4), None)
