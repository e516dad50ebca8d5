"""NumPy's classic (pre-SIMD) introsort ``argsort`` for float64, written out so that its tie order is reproducible.

The reference evaluations (DSA-RNN's and UString's ``evaluation``) sort their precision / recall / time rows with
``np.argsort(Recall)``, the default kind. That kind is not stable, and the last unique-recall group takes the values
of the tied point the sort puts first, so the tie order changes the published numbers. NumPy 2.x on an x86 CPU with
AVX2 or AVX-512 hands ``argsort`` to a SIMD sort (x86-simd-sort), whose tie order is not the classic one; the NumPy
of the published numbers (1.16) had no SIMD sort and always ran the classic introsort. :func:`classic_argsort`
gives that classic order on any machine.

The algorithm (``aquicksort`` and ``aheapsort`` in NumPy's ``npysort``):

* The part to sort starts as the whole array with depth budget ``2 * floor(log2(n))``.
* While a part has more than 16 elements (``pr - pl > SMALL_QUICKSORT = 15``): median of three of its first,
  middle (``pl + (pr - pl) // 2``) and last elements, by three compare-and-swaps; the median is swapped to
  ``pr - 1`` and is the pivot; a Hoare partition from both ends over ``pl + 1 .. pr - 2`` (each scan stops at an
  element equal to the pivot, so ties are swapped across); the pivot is swapped into place. The larger side is
  pushed on a stack with the decremented budget, the smaller side is partitioned on at once (its budget is not
  checked).
* A part of at most 16 elements is insertion-sorted (stable within the part).
* A part taken from the stack whose budget is negative is heapsorted instead (``aheapsort``: a 1-based max-heap
  built by sift-down from ``n // 2`` to 1, then the root swapped with the last element ``n - 1`` times).
* ``less(a, b) = a < b or (b != b and a == a)``: NaN sorts after every number and ties with NaN; -0.0 ties with 0.0.

Versions: the C of this path is the same in NumPy 1.16.6 (``numpy/core/src/npysort/quicksort.c.src``,
``heapsort.c.src``) and 2.4.0 (``numpy/_core/src/npysort/quicksort.cpp``, ``npysort_heapsort.h``), compared
line by line: same constants, pivot rule, partition, stack order, depth budget and comparison. In 2.x the only
change is that ``aquicksort_double`` first tries the SIMD dispatch and runs this code when there is none. The
tests check this port against NumPy 2.4 run with its SIMD features disabled (``NPY_DISABLE_CPU_FEATURES``); it was
not run against an installed NumPy 1.16.

The port is exact because the algorithm only compares values: they are replaced by integer ranks with the same
order (NaN last, one rank for all NaNs) and the same steps are taken. Large partitions are done with NumPy (a Hoare
partition's swaps pair the k-th stop from the left with the k-th stop from the right, which can be found at once),
small parts and the heapsort with a Python loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["classic_argsort"]

_SMALL_QUICKSORT = 15  # a part with pr - pl > 15 (17 or more elements) is partitioned
_VECTOR_PARTITION = 512  # parts at least this long are partitioned with NumPy, shorter ones in Python


def _ranks(values: np.ndarray) -> np.ndarray:
    """Integer keys with the order of ``less``: ties stay ties, every NaN gets one rank above every number."""
    nan = np.isnan(values)
    keys = np.empty(values.size, dtype=np.int64)
    finite = values[~nan]
    uniq, inverse = np.unique(finite, return_inverse=True)  # -0.0 and 0.0 are one value
    keys[~nan] = inverse.reshape(-1)
    keys[nan] = uniq.size
    return keys


def _sift_down(a: list[int], key: list[int], base: int, i: int, n: int, tmp: int) -> None:
    """``aheapsort``'s sift-down: the element ``tmp`` sinks from heap node ``i`` of an ``n``-node heap
    (``a[base + k]`` is node k), larger children rising into the gap."""
    j = i << 1
    while j <= n:
        if j < n and key[a[base + j]] < key[a[base + j + 1]]:
            j += 1
        if key[tmp] < key[a[base + j]]:
            a[base + i] = a[base + j]
            i = j
            j += j
        else:
            break
    a[base + i] = tmp


def _heapsort(a: list[int], key: list[int], lo: int, n: int) -> None:
    """``aheapsort`` on ``a[lo : lo + n]``, with its 1-based indexing (``a[lo + i - 1]`` is heap node i)."""
    base = lo - 1
    for start in range(n >> 1, 0, -1):  # build the max-heap
        _sift_down(a, key, base, start, n, a[base + start])
    while n > 1:  # move the root to the end, sift the last element down the shrunk heap
        tmp = a[base + n]
        a[base + n] = a[base + 1]
        n -= 1
        _sift_down(a, key, base, 1, n, tmp)


def _median_of_three(a, key, pl: int, pr: int) -> int:
    """The three compare-and-swaps on ``a`` (a list or an array of indices); returns the middle position."""
    pm = pl + ((pr - pl) >> 1)
    if key[a[pm]] < key[a[pl]]:
        a[pm], a[pl] = a[pl], a[pm]
    if key[a[pr]] < key[a[pm]]:
        a[pr], a[pm] = a[pm], a[pr]
    if key[a[pm]] < key[a[pl]]:
        a[pm], a[pl] = a[pl], a[pm]
    return pm


def _partition_list(a: list[int], key: list[int], pl: int, pr: int) -> int:
    """One quicksort partition of ``a[pl : pr + 1]`` (a Python list), as NumPy does it; returns the pivot's place."""
    pm = _median_of_three(a, key, pl, pr)
    vp = key[a[pm]]
    pi, pj = pl, pr - 1
    a[pm], a[pj] = a[pj], a[pm]
    while True:
        pi += 1
        while key[a[pi]] < vp:
            pi += 1
        pj -= 1
        while vp < key[a[pj]]:
            pj -= 1
        if pi >= pj:
            break
        a[pi], a[pj] = a[pj], a[pi]
    a[pi], a[pr - 1] = a[pr - 1], a[pi]
    return pi


def _partition_array(a: np.ndarray, key: np.ndarray, pl: int, pr: int) -> int:
    """The same partition on an index array, with the swaps found at once.

    After the median of three, ``a[pl]`` is <= the pivot and ``a[pr - 1]`` holds it, so the left scan (stopping at
    elements >= pivot) stops at the sorted positions L of such elements in ``pl + 1 .. pr - 1`` and the right scan
    (stopping at elements <= pivot) at the positions R, descending, of such elements in ``pl .. pr - 2``. A swap
    only moves elements behind both scans, so round k pairs L[k] with R[k] while L[k] < R[k] (a condition that holds
    for a prefix of rounds, L rising and R falling); in the round that stops, the left scan ends at
    ``min(L[K], R[K - 1])`` (position R[K - 1] then holds an element >= pivot).
    """
    pm = _median_of_three(a, key, pl, pr)
    vp = key[a[pm]]
    a[pm], a[pr - 1] = a[pr - 1], a[pm]
    seg = key[a[pl:pr]]  # positions pl .. pr - 1
    left = np.flatnonzero(seg[1:] >= vp) + (pl + 1)  # in pl + 1 .. pr - 1, rising
    right = (np.flatnonzero(seg[:-1] <= vp) + pl)[::-1]  # in pl .. pr - 2, falling
    m = min(left.size, right.size)
    k = int(np.count_nonzero(left[:m] < right[:m]))
    if k:
        lk, rk = left[:k], right[:k]
        a[lk], a[rk] = a[rk], a[lk].copy()
        pi = int(min(left[k], right[k - 1]))
    else:
        pi = int(left[0])
    a[pi], a[pr - 1] = a[pr - 1], a[pi]
    return pi


def _sort_list(a: list[int], key: list[int], pl: int, pr: int, depth: int, check: bool, stats: dict | None) -> None:
    """``aquicksort``'s loop on ``a[pl : pr + 1]`` (a list) from a given depth budget; ``check`` as after a pop."""
    stack: list[tuple[int, int, int]] = []
    while True:
        if check and depth < 0:
            if stats is not None:
                stats["heapsort"] = stats.get("heapsort", 0) + 1
            _heapsort(a, key, pl, pr - pl + 1)
        else:
            while pr - pl > _SMALL_QUICKSORT:
                pi = _partition_list(a, key, pl, pr)
                depth -= 1
                if pi - pl < pr - pi:
                    stack.append((pi + 1, pr, depth))
                    pr = pi - 1
                else:
                    stack.append((pl, pi - 1, depth))
                    pl = pi + 1
            for i in range(pl + 1, pr + 1):  # insertion sort
                vi = a[i]
                vk = key[vi]
                j = i
                while j > pl and vk < key[a[j - 1]]:
                    a[j] = a[j - 1]
                    j -= 1
                a[j] = vi
        if not stack:
            return
        pl, pr, depth = stack.pop()
        check = True


def classic_argsort(values: ArrayLike, *, stats: dict | None = None) -> np.ndarray:
    """``np.argsort(values)`` (default kind) as NumPy's classic introsort computes it, whatever the CPU.

    Args:
        values: a 1-D array of real numbers, sorted as float64.
        stats: optional dict; a ``"heapsort"`` count is added for every part the depth limit hands to heapsort.

    Returns:
        The int64 permutation that NumPy 1.16, or NumPy 2.x without its SIMD sort, returns.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"classic_argsort sorts a 1-D array, got shape {v.shape}")
    n = v.size
    order = np.arange(n, dtype=np.int64)
    if n <= 1:
        return order
    key = _ranks(v)
    key_list = key.tolist()
    stack = [(0, n - 1, 2 * (n.bit_length() - 1), False)]  # depth budget 2 * floor(log2 n), not checked at first
    while stack:
        pl, pr, depth, check = stack.pop()
        if pr - pl + 1 < _VECTOR_PARTITION or (check and depth < 0):
            part = order[pl : pr + 1].tolist()  # small parts and heapsorts in Python, on their own list
            _sort_list(part, key_list, 0, pr - pl, depth, check, stats)
            order[pl : pr + 1] = part
            continue
        # A large part: partition with NumPy as long as the side kept is large, as aquicksort's inner loop does.
        while pr - pl + 1 >= _VECTOR_PARTITION:
            pi = _partition_array(order, key, pl, pr)
            depth -= 1
            if pi - pl < pr - pi:
                stack.append((pi + 1, pr, depth, True))
                pr = pi - 1
            else:
                stack.append((pl, pi - 1, depth, True))
                pl = pi + 1
        part = order[pl : pr + 1].tolist()
        _sort_list(part, key_list, 0, pr - pl, depth, False, stats)  # the smaller side goes on without a check
        order[pl : pr + 1] = part
    return order
