"""The event queue: a tournament tree (a complete binary tree of winners) over groups of
:data:`GROUP` consecutive particles.

Each particle has one key, the time of its next predicted event (``key[i]``, the loop's
``ev_time``). A leaf holds the earliest key of its group; every inner node holds the
earlier of its two children, as a (time, particle) pair stored in the node itself. A
re-prediction rewrites the particle's key, its group's leaf and the winners on the path up
to the root, stopping where nothing changes: ``O(GROUP + log N)``, nothing is ever pushed
twice, and stale events are detected on pop by the collision counters (see
:mod:`granflow.engine.loop`). The root (node 1) is the next event.

Why not a binary heap: at 10^5 particles an event waits on memory, and a heap's sift
reads the keys of its children through their particle indices (``key[heap[c]]``, a random
access per child per level) and writes a particle-indexed position map at every level.
Here each level reads two adjacent nodes, and the levels near the root, which every update
visits, stay in the cache. Why groups: a group's keys share one cache line, which the
re-prediction has just written, and the tree is eight times smaller (at 10^5 particles
about 400 KB instead of 3 MB, so it stays in the core's own cache): +3 % on the 10^5 box,
paired runs; groups of 4 and 16 were no better. The tree is a function of the keys alone
(ties go to the lower particle index, within a group and between groups), so where a run
was stopped and resumed cannot change the order of simultaneous events.

Layout: ``qt`` (float64) and ``qi`` (int32, the winning particle) of length ``2 M``, ``M``
the smallest power of two ``>= ceil(number of keys / GROUP)``; group ``g``'s leaf is node
``M + g``; leaves past the last group hold ``inf``.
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


#: Keys per leaf: each leaf holds the earliest of a group of this many consecutive keys.
GROUP = 8


def queue_size(n_keys: int) -> int:
    """Length of ``qt`` and ``qi`` for ``n_keys`` keys: ``2 M``, ``M`` the smallest power of
    two ``>= ceil(n_keys / GROUP)`` (the number of leaves)."""
    groups = -(-n_keys // GROUP)
    m = 1
    while m < groups:
        m *= 2
    return 2 * m


@njit(cache=True, inline="always")
def _group_min(key, g):
    """``(time, index)`` of the earliest key of group ``g`` (the lowest index on ties)."""
    b = g * GROUP
    e = min(b + GROUP, key.shape[0])
    t = key[b]
    j = b
    for k in range(b + 1, e):
        if key[k] < t:
            t = key[k]
            j = k
    return t, j


@njit(**KERNEL)
def queue_build(key, qt, qi):
    """Fill the tree from ``key`` (leaves past the last group hold ``inf``)."""
    m = qt.shape[0] // 2
    groups = (key.shape[0] + GROUP - 1) // GROUP
    for g in range(m):
        if g < groups:
            t, j = _group_min(key, g)
        else:
            t = INF
            j = g * GROUP
        qt[m + g] = t
        qi[m + g] = j
    for k in range(m - 1, 0, -1):
        qt[k], qi[k] = _play(qt, qi, k)


@njit(cache=True, inline="always")
def _play(qt, qi, k):
    """The winner ``(time, particle)`` of node ``k``'s two children (the left on ties)."""
    lft = 2 * k
    rgt = lft + 1
    if qt[rgt] < qt[lft]:
        return qt[rgt], qi[rgt]
    return qt[lft], qi[lft]


@njit(cache=True, inline="always")
def queue_update(key, qt, qi, i):
    """Restore the tree after ``key[i]`` changed: the earliest of ``i``'s group, then the
    winners on the path up to the root, stopping where nothing changes."""
    m = qt.shape[0] // 2
    t, j = _group_min(key, i // GROUP)
    k = m + i // GROUP
    if t == qt[k] and j == qi[k]:
        return  # the group's earliest is unchanged, and so is everything above it
    qt[k] = t
    qi[k] = j
    k >>= 1
    while k >= 1:
        t, j = _play(qt, qi, k)
        if t == qt[k] and j == qi[k]:
            break  # this subtree's winner is unchanged, and so is everything above it
        qt[k] = t
        qi[k] = j
        k >>= 1
