"""The port of NumPy's classic introsort argsort against NumPy itself with its SIMD sorts switched off.

One subprocess sorts every array below with ``np.argsort`` (default kind) under ``NPY_DISABLE_CPU_FEATURES``; the
port must return the very same permutations. The arrays are tie-heavy (few distinct values, rounded values, all
equal), sorted and reversed, with NaN and signed zeros, of sizes from 1 to a few thousand (the port partitions parts
of 512 elements or more with NumPy and smaller ones in Python, so both paths and the switch between them are
covered), and built against the median-of-three pivot so that the depth limit hands parts to heapsort.
"""

import numpy as np
import pytest

from drive.evaluation.protocols.introsort import _sort_list, classic_argsort
from tests.evaluation.classic_numpy import load_arrays, run_with_classic_numpy, save_arrays


def median_of_three_killer(n):
    """Values on which the classic quicksort keeps making lopsided partitions (McIlroy's adversary, 1999).

    The port's Python loop sorts n items whose values are fixed only when compared: when two unfixed items meet,
    one of them is fixed to the next smallest value, chosen so that the pivot candidate stays unfixed (large). Once
    the depth limit hands a part to heapsort, nothing more is fixed: unfixed items compare equal, so many ties are
    left in the heapsorted part. The values so fixed, with the unfixed ones largest and tied, answer every
    comparison as the adversary did, so a sort with the same steps takes the same path on them."""
    gas = n  # larger than every fixed value
    value = [gas] * n
    state = {"next": 0, "candidate": -1}
    stats = {}

    def freeze(i):
        value[i] = state["next"]
        state["next"] += 1

    class Item:
        __slots__ = ("i",)

        def __init__(self, i):
            self.i = i

        def __lt__(self, other):
            x, y = self.i, other.i
            if value[x] == gas and value[y] == gas and not stats:  # not yet in a heapsort
                freeze(x if x == state["candidate"] else y)
            if value[x] == gas:
                state["candidate"] = x
            elif value[y] == gas:
                state["candidate"] = y
            return value[x] < value[y]

    items = [Item(i) for i in range(n)]
    _sort_list(list(range(n)), items, 0, n - 1, 2 * (n.bit_length() - 1), False, stats)
    assert stats, "the adversary did not reach the depth limit"
    return np.array(value, dtype=np.float64)


def tie_heavy_arrays():
    rng = np.random.default_rng(2024)
    sizes = [*range(1, 41), 63, 64, 65, 100, 255, 256, 257, 511, 512, 513, 514, 700, 1000, 1023, 1024, 1025, 2047,
             3000]
    arrays = []
    for n in sizes:
        arrays.append(rng.integers(0, 2, n).astype(np.float64))  # two values
        arrays.append(rng.integers(0, 5, n) / 4.0)  # a handful of recall-like values
        arrays.append(np.round(rng.random(n), 2))  # rounded scores
        arrays.append(np.full(n, 0.5))  # all equal
        arrays.append(np.sort(rng.integers(0, 7, n)).astype(np.float64))  # sorted with ties
        arrays.append(np.sort(rng.integers(0, 7, n))[::-1].astype(np.float64))  # reversed with ties
        with_nan = np.round(rng.random(n), 1)
        with_nan[rng.random(n) < 0.15] = np.nan
        with_nan[rng.random(n) < 0.15] = -0.0
        arrays.append(with_nan)  # NaN (sorted last, tied among themselves), -0.0 tied with 0.0
        if n >= 20:
            arrays.append(rng.random(n))  # distinct values
            half = n // 2
            arrays.append(np.concatenate([np.arange(half), np.arange(n - half)[::-1]]).astype(np.float64))  # organ pipe
    for n in (36_000, 101_700):  # DSA-RNN's row counts on 400 clips x 90 steps, and on DAD's 1,130 test clips
        arrays.append(rng.integers(0, 80, n) / 79.0)
    return arrays


ADVERSARIAL_SIZES = (100, 600, 3000)


@pytest.fixture(scope="module")
def classic_orders(tmp_path_factory):
    """(arrays, np.argsort of each under NumPy without SIMD sorts), the adversarial arrays last."""
    work = tmp_path_factory.mktemp("introsort")
    arrays = tie_heavy_arrays() + [median_of_three_killer(n) for n in ADVERSARIAL_SIZES]
    save_arrays(work / "in.npz", arrays)
    run_with_classic_numpy(
        "from tests.evaluation.classic_numpy import load_arrays, save_arrays\n"
        "save_arrays(f'{work}/out.npz', [np.argsort(a) for a in load_arrays(f'{work}/in.npz')])\n",
        work,
    )
    return arrays, load_arrays(work / "out.npz")


def test_port_equals_numpy_without_simd(classic_orders):
    arrays, expected = classic_orders
    assert len(arrays) == len(expected)
    for a, order in zip(arrays, expected, strict=True):
        got = classic_argsort(a)
        assert got.dtype == np.int64
        assert np.array_equal(got, order), f"size {a.size}, {np.unique(a).size} distinct values"


def test_depth_limit_reaches_heapsort_and_matches_numpy(classic_orders):
    arrays, expected = classic_orders
    adversarial = list(zip(arrays[-len(ADVERSARIAL_SIZES) :], expected[-len(ADVERSARIAL_SIZES) :], strict=True))
    for a, order in adversarial:
        stats = {}
        assert np.array_equal(classic_argsort(a, stats=stats), order)
        assert stats.get("heapsort", 0) > 0, f"size {a.size}: the depth limit was not reached"
        assert np.unique(a).size < a.size / 2  # the part left to heapsort is full of ties
        # Without the depth limit the quicksort alone would order the ties otherwise: NumPy took the heapsort too.
        unlimited = list(range(a.size))
        _sort_list(unlimited, a.tolist(), 0, a.size - 1, 10**9, False, None)
        assert not np.array_equal(unlimited, order)
    # An organ pipe (0, 1, ..., n/2 - 1, then down again: every value twice) reaches it too, from n = 255 on here.
    organ_pipe = np.concatenate([np.arange(500), np.arange(500)[::-1]]).astype(np.float64)
    stats = {}
    order = classic_argsort(organ_pipe, stats=stats)
    assert stats["heapsort"] > 0
    assert any(np.array_equal(order, o) for a, o in zip(arrays, expected, strict=True) if a.size == 1000
               and np.array_equal(a, organ_pipe))


def test_small_arrays_are_insertion_sorted_stably():
    rng = np.random.default_rng(0)
    for n in range(1, 17):  # at most 16 elements: no partition, insertion sort only
        a = rng.integers(0, 3, n).astype(np.float64)
        assert np.array_equal(classic_argsort(a), np.argsort(a, kind="stable"))


def test_result_is_a_sorting_permutation_with_nan_last():
    a = np.array([0.3, np.nan, -0.0, 0.0, 0.1, np.nan, 0.3] * 5)
    order = classic_argsort(a)
    assert sorted(order.tolist()) == list(range(a.size))
    assert np.isnan(a[order][-10:]).all() and np.all(np.diff(a[order][:-10]) >= 0)


def test_input_checks():
    assert classic_argsort([]).tolist() == [] and classic_argsort([2.0]).tolist() == [0]
    assert classic_argsort([3, 1, 2]).tolist() == [1, 2, 0]  # integers are sorted as float64
    with pytest.raises(ValueError, match="1-D"):
        classic_argsort(np.zeros((2, 2)))
