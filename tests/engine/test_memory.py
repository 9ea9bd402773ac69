"""granflow.engine.memory: the huge-page pool changes where the arrays live, never a
result."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from granflow import Simulation
from granflow.engine import core, memory
from granflow.io.checkpoint import load_checkpoint, save_checkpoint
from tests.conftest import box_config, chute_config


def _pool_everything(monkeypatch) -> None:
    monkeypatch.setattr(memory, "MIN_POOL_BYTES", 0)


def _in_one_block(sim: Simulation) -> bool:
    """Every state and engine array is a view of one buffer (the pool)."""

    def root(a):
        while isinstance(getattr(a, "base", None), np.ndarray):
            a = a.base
        return a.base

    arrays = [getattr(sim.state, k) for k in core.STATE_ARRAYS]
    arrays += list(sim.engine.as_dict().values())
    roots = {id(root(a)) for a in arrays}
    return len(roots) == 1 and root(arrays[0]) is not None


def test_pooled_arrays_are_contiguous_aligned_copies():
    rng = np.random.default_rng(0)
    src = {"a": rng.random((7, 2)), "b": np.arange(5, dtype=np.int32), "c": np.full(3, np.inf)}
    out = memory.pooled(src, min_bytes=0)
    assert list(out) == list(src)
    for k, v in out.items():
        assert v.dtype == src[k].dtype and v.shape == src[k].shape
        assert v.flags.c_contiguous and v.flags.writeable
        np.testing.assert_array_equal(v, src[k])
        assert not np.shares_memory(v, src[k])
        assert v.ctypes.data % 64 == 0
    out["a"][:] = -1.0  # separate arrays: writing one leaves the others alone
    np.testing.assert_array_equal(out["b"], src["b"])
    np.testing.assert_array_equal(out["c"], src["c"])
    assert memory.pooled(src) is src  # small: left as they are


@pytest.mark.parametrize(
    "make",
    [
        lambda: chute_config(),
        lambda: box_config(n_side=16, nu=0.5, e=0.9, b=0.4),
    ],
    ids=["chute", "box"],
)
def test_pooled_simulation_is_bit_identical(monkeypatch, make):
    plain = Simulation(make())
    _pool_everything(monkeypatch)
    pooled = Simulation(make())
    assert _in_one_block(pooled) and not _in_one_block(plain)
    for _ in range(3):
        plain.run(collisions=7_000)
        pooled.run(collisions=7_000)
        for k in core.STATE_ARRAYS:
            np.testing.assert_array_equal(
                getattr(plain.state, k), getattr(pooled.state, k), err_msg=k
            )
        assert plain.counters == pooled.counters and plain.state.time == pooled.state.time


def test_pooled_checkpoint_round_trip(monkeypatch, tmp_path):
    _pool_everything(monkeypatch)
    a = Simulation(chute_config())
    a.run(collisions=5_000)
    b = load_checkpoint(save_checkpoint(tmp_path / "c.h5", a, target_collisions=10_000))
    assert _in_one_block(b)
    a.run(collisions=5_000)
    b.run(collisions=5_000)
    for k in core.STATE_ARRAYS:
        np.testing.assert_array_equal(getattr(a.state, k), getattr(b.state, k), err_msg=k)
    for k, v in a.engine.as_dict().items():
        np.testing.assert_array_equal(v, getattr(b.engine, k), err_msg=k)


@njit(cache=False)  # compiled here, so that its machine code can be inspected
def _sum_with_prefetch(a, b, idx):
    s = 0.0
    for k in range(idx.shape[0]):
        if k + 4 < idx.shape[0]:
            memory.prefetch(a, idx[k + 4])
            memory.prefetch(b, idx[k + 4])
        s += a[idx[k]] + b[idx[k], 1]
    return s


def test_prefetch_is_a_real_prefetch_that_changes_nothing():
    rng = np.random.default_rng(0)
    a = rng.random(1000)
    b = rng.random((1000, 2))
    idx = rng.integers(0, 1000, 5000)
    before = (a.copy(), b.copy())
    assert _sum_with_prefetch(a, b, idx) == sum(a[k] + b[k, 1] for k in idx)
    np.testing.assert_array_equal(a, before[0])
    np.testing.assert_array_equal(b, before[1])
    asm = _sum_with_prefetch.inspect_asm(_sum_with_prefetch.signatures[0])
    assert "prefetcht0" in asm  # the hint reached the machine code


def test_prefetching_changes_no_trajectory(monkeypatch):
    """The engine prefetches from PREFETCH_MIN particles on (core.advance reads the
    threshold at each call); with it on and off, the same run is bit-identical."""
    from granflow.engine import loop as L

    cfg = box_config(n_side=12, nu=0.5, e=0.9, b=0.3)
    runs = []
    for threshold in (0, 10**9):
        monkeypatch.setattr(L, "PREFETCH_MIN", threshold)
        sim = Simulation(cfg)
        sim.run(collisions=20_000)
        runs.append(sim)
    a, b = runs
    for k in ("pos", "vel", "spin", "tref"):
        np.testing.assert_array_equal(getattr(a.state, k), getattr(b.state, k))
    assert a.counters == b.counters
    assert a.state.time == b.state.time
