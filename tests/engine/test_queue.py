"""The event queue (engine/queue.py): after any sequence of key changes its root is the
earliest key, the lowest index among equal keys, checked against a plain scan of the keys;
and the tree is the one built from scratch from the same keys (a function of the keys)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from granflow.engine.queue import GROUP, queue_build, queue_size, queue_update


@njit(cache=True)
def _update(key, qt, qi, i):
    queue_update(key, qt, qi, i)


def _earliest(key: np.ndarray) -> tuple[float, int]:
    i = int(np.flatnonzero(key == key.min())[0])
    return float(key[i]), i


@pytest.mark.parametrize("n", [1, 2, GROUP - 1, GROUP, GROUP + 1, 3 * GROUP + 5, 200])
def test_root_is_the_earliest_key_after_random_updates(n):
    rng = np.random.default_rng(n)
    values = np.array([0.0, 0.5, 1.0, 2.0, np.inf])  # few values: many ties
    key = rng.choice(values, n)
    qt = np.full(queue_size(n), np.nan)
    qi = np.full(queue_size(n), -7, np.int32)
    queue_build(key, qt, qi)
    assert (qt[1], qi[1]) == _earliest(key)
    for _ in range(2000):
        i = int(rng.integers(n))
        key[i] = rng.choice(values) if rng.random() < 0.7 else rng.random()
        _update(key, qt, qi, i)
        assert (qt[1], qi[1]) == _earliest(key)
    fresh_t = np.full_like(qt, np.nan)
    fresh_i = np.full_like(qi, -7)
    queue_build(key, fresh_t, fresh_i)
    np.testing.assert_array_equal(qt[1:], fresh_t[1:])
    np.testing.assert_array_equal(qi[1:], fresh_i[1:])


def test_size_counts_leaves_of_groups():
    # one leaf per GROUP keys, rounded up to a power of two; two slots per leaf
    assert [queue_size(k) for k in (1, GROUP, GROUP + 1, 4 * GROUP, 4 * GROUP + 1)] == [
        2,
        2,
        4,
        8,
        16,
    ]
