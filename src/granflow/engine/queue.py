"""The event queue: an indexed binary min-heap with one entry per particle.

Each particle owns exactly one slot holding the time of its next predicted event, so a
re-prediction is a key update (sift up or down) in ``O(log N)``; nothing is ever pushed
twice and stale events are detected on pop by the collision counters (see
:mod:`granflow.engine.loop`). ``heap[k]`` is the particle at heap position ``k`` and
``where[i]`` the heap position of particle ``i``.
"""

from __future__ import annotations

from numba import njit

#: Options of the engine's compiled kernels (the ones that are not inlined): cached, and
#: without numba's reference counting (NRT). The kernels allocate nothing, and with NRT
#: every inlined helper that takes an array incremented and then decremented its
#: reference count (atomic operations): ~40 of them per prediction, about 40 % of the
#: run time of a small chute. A kernel compiled this way must not allocate arrays.
KERNEL = {"cache": True, "_nrt": False}


@njit(**KERNEL)
def heap_build(key, heap, where):
    """Arrange ``heap`` (a permutation of particle indices) as a min-heap on ``key``."""
    n = heap.shape[0]
    for k in range(n):
        heap[k] = k
        where[k] = k
    for k in range(n // 2 - 1, -1, -1):
        _sift_down(key, heap, where, k)


@njit(cache=True, inline="always")
def _sift_up(key, heap, where, k):
    item = heap[k]
    kt = key[item]
    while k > 0:
        parent = (k - 1) >> 1
        p = heap[parent]
        if key[p] <= kt:
            break
        heap[k] = p
        where[p] = k
        k = parent
    heap[k] = item
    where[item] = k


@njit(cache=True, inline="always")
def _sift_down(key, heap, where, k):
    n = heap.shape[0]
    item = heap[k]
    kt = key[item]
    while True:
        child = 2 * k + 1
        if child >= n:
            break
        c = heap[child]
        ck = key[c]
        right = child + 1
        if right < n:
            r = heap[right]
            if key[r] < ck:
                child = right
                c = r
                ck = key[r]
        if ck >= kt:
            break
        heap[k] = c
        where[c] = k
        k = child
    heap[k] = item
    where[item] = k


@njit(cache=True, inline="always")
def heap_update(key, heap, where, i):
    """Restore the heap after ``key[i]`` changed."""
    k = where[i]
    if k > 0 and key[heap[(k - 1) >> 1]] > key[i]:
        _sift_up(key, heap, where, k)
    else:
        _sift_down(key, heap, where, k)
