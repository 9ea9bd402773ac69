"""The event queue: a tournament tree (a complete binary tree of winners) over one leaf per
particle.

Each particle owns exactly one leaf, holding the time of its next predicted event; every
inner node holds the earlier of its two children, as a (time, particle) pair stored in the
node itself. A re-prediction rewrites the particle's leaf and the winners on the path up
to the root, stopping where nothing changes: ``O(log N)``, nothing is ever pushed twice,
and stale events are detected on pop by the collision counters (see
:mod:`granflow.engine.loop`). The root (node 1) is the next event.

Why not a binary heap: at 10^5 particles an event waits on memory, and a heap's sift
reads the keys of its children through their particle indices (``key[heap[c]]``, a random
access per child per level) and writes a particle-indexed position map at every level.
Here each level reads two adjacent nodes, and the levels near the root, which every update
visits, stay in the cache. The tree is a function of its leaves alone (ties go to the
lower particle index), so where a run was stopped and resumed cannot change the order of
simultaneous events.

Layout: ``qt`` (float64) and ``qi`` (int32) of length ``2 M``, ``M`` the smallest power of
two ``>= number of keys``; leaf ``k`` is node ``M + k``; unused leaves hold ``inf``.
"""

from __future__ import annotations

import math

from numba import njit

#: Options of the engine's compiled kernels (the ones that are not inlined): cached, and
#: without numba's reference counting (NRT). The kernels allocate nothing, and with NRT
#: every inlined helper that takes an array incremented and then decremented its
#: reference count (atomic operations): ~40 of them per prediction, about 40 % of the
#: run time of a small chute. A kernel compiled this way must not allocate arrays.
KERNEL = {"cache": True, "_nrt": False}

INF = math.inf


def queue_size(n_keys: int) -> int:
    """Length of ``qt`` and ``qi`` for ``n_keys`` leaves: ``2 M``, ``M = 2^ceil(log2 n)``."""
    m = 1
    while m < n_keys:
        m *= 2
    return 2 * m


@njit(**KERNEL)
def queue_build(key, qt, qi):
    """Fill the tree from ``key`` (one key per leaf; leaves past ``len(key)`` are ``inf``)."""
    m = qt.shape[0] // 2
    n = key.shape[0]
    for k in range(m):
        qi[m + k] = k
        qt[m + k] = key[k] if k < n else INF
    for k in range(m - 1, 0, -1):
        lft = 2 * k
        rgt = lft + 1
        if qt[rgt] < qt[lft]:
            qt[k] = qt[rgt]
            qi[k] = qi[rgt]
        else:
            qt[k] = qt[lft]
            qi[k] = qi[lft]


@njit(cache=True, inline="always")
def queue_update(key, qt, qi, i):
    """Restore the tree after ``key[i]`` changed."""
    m = qt.shape[0] // 2
    k = m + i
    qt[k] = key[i]
    k >>= 1
    while k >= 1:
        lft = 2 * k
        rgt = lft + 1
        if qt[rgt] < qt[lft]:
            t = qt[rgt]
            j = qi[rgt]
        else:
            t = qt[lft]
            j = qi[lft]
        if t == qt[k] and j == qi[k]:
            break  # this subtree's winner is unchanged, and so is everything above it
        qt[k] = t
        qi[k] = j
        k >>= 1
