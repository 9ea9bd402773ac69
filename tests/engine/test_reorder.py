"""Re-ordering the particles in memory (``engine.sort_interval``; engine.core.reorder,
Simulation._reorder): a relabelling that changes no physics, fixed in collision count,
invisible to the files a run writes."""

from __future__ import annotations

import gsd.hoomd
import numpy as np
import pytest

from granflow import Config, ConfigError, EveryCollisions, Periodic, Simulation
from granflow.engine import core
from granflow.engine import loop as L
from granflow.io.checkpoint import load_checkpoint, save_checkpoint
from granflow.io.trajectory import GSDTrajectory
from granflow.measure.rheology import EnergyBalance
from tests.conftest import box_config, chute_config

SORT_OFTEN = {"sort_interval": 2.0, "sort_min_particles": 0}


def _events_by_id(sim: Simulation) -> dict[str, np.ndarray]:
    """Each particle's predicted next event, in id order, partners as ids."""
    st, eng = sim.state, sim.engine
    o = st.by_tag
    n = st.n
    partner = eng.ev_partner.astype(np.int64)
    pair = eng.ev_kind == L.EV_PAIR
    partner[pair] = st.tag[partner[pair]]
    best = eng.pr_partner.astype(np.int64)
    best[best >= 0] = st.tag[best[best >= 0]]
    return {
        "time": eng.ev_time[:n][o],
        "kind": eng.ev_kind[o],
        "partner": partner[o],
        "best": best[o],
        "best_time": eng.pr_time[o],
        "image": eng.pr_img[o],
        "count": eng.count[o],
        "cell": eng.cell[o],
    }


def _interleave(cx: int, cy: int) -> int:
    bx, by = f"{cx:020b}", f"{cy:020b}"
    return int("".join(y + x for x, y in zip(bx, by, strict=True)), 2)


def test_interleave_is_z_order():
    # the 4 x 4 block: Z within each 2 x 2 quadrant, quadrants in Z too
    keys = [[_interleave(cx, cy) for cx in range(4)] for cy in range(4)]
    assert keys == [[0, 1, 4, 5], [2, 3, 6, 7], [8, 9, 12, 13], [10, 11, 14, 15]]
    assert core.z_order(np.array([3, 2]), np.array([1, 3])).tolist() == [7, 14]


@pytest.mark.parametrize(
    "make",
    [
        lambda: chute_config(system={"length": 40.0}, initial={"columns": 16}),
        lambda: box_config(n_side=20, nu=0.5, e=0.9, b=0.3),
    ],
    ids=["chute", "box"],
)
def test_reorder_is_a_pure_relabelling(make):
    sim = Simulation(make())
    sim.run(collisions=30_000)  # a mixed order
    st = sim.state
    before_state = {k: getattr(st, k)[st.by_tag].copy() for k in core.STATE_ARRAYS}
    before_events = _events_by_id(sim)
    root = (float(sim.engine.queue_t[1]), int(st.tag[sim.engine.queue_i[1]]))
    overlap = sim.max_overlap()
    order = core.reorder(st, sim.engine)
    assert sorted(order) == list(range(st.n))
    # rows now follow the cells in Z-order (the bits of the cell's column and row
    # interleaved, here spelt out digit by digit)
    nx = int(sim.engine.geom_i[L.G_NX])
    key = [_interleave(int(c) % nx, int(c) // nx) for c in sim.engine.cell]
    assert key == sorted(key)
    assert len(set(np.diff(sim.engine.cell))) > 2  # not row-major
    for k, v in before_state.items():
        np.testing.assert_array_equal(getattr(st, k)[st.by_tag], v, err_msg=k)
    for k, v in _events_by_id(sim).items():
        np.testing.assert_array_equal(v, before_events[k], err_msg=k)
    assert (float(sim.engine.queue_t[1]), int(st.tag[sim.engine.queue_i[1]])) == root
    assert sim.max_overlap() == overlap
    # every cell list holds exactly the particles of its cell, in row order
    eng = sim.engine
    seen = np.zeros(st.n, bool)
    for c in np.flatnonzero(eng.head >= 0):
        j, prev = eng.head[c], -1
        while j >= 0:
            assert eng.cell[j] == c and eng.prv[j] == prev and j > prev
            seen[j] = True
            prev, j = j, eng.nxt[j]
    assert seen.all()


def test_sorted_elastic_box_conserves_energy_and_momentum():
    sim = Simulation(box_config(n_side=30, nu=0.5, engine={"v_min": 0.0, **SORT_OFTEN}))
    e0 = sum(sim.state.kinetic_energy())
    p0 = sim.state.momentum()
    sim.run(collisions=300_000)  # 167 re-orderings: one at the start, then 166
    assert sim.collisions // sim._sort_every + 1 == 167 == sim.summary()["reorders"]
    assert not np.array_equal(sim.state.tag, np.arange(sim.state.n))
    assert abs(sum(sim.state.kinetic_energy()) / e0 - 1) < 1e-10
    assert np.all(np.abs(sim.state.momentum() - p0) < 1e-10)
    assert sim.max_overlap() < 1e-9


def test_sorting_is_fixed_in_collision_count():
    """Where a run stops, which observers it has and a checkpoint across a re-ordering
    change nothing: bit-identical to one uninterrupted run."""
    cfg = chute_config(engine=SORT_OFTEN)  # a re-ordering every 80 collisions
    a = Simulation(cfg)
    a.run(collisions=20_000)
    b = Simulation(cfg)
    b.attach(lambda_observer(), Periodic(0.0371))
    b.attach(lambda_observer(), EveryCollisions(333))
    for _ in range(8):
        b.run(collisions=2_500)
    c = Simulation(cfg)
    c.run(collisions=9_960)  # stop just before a re-ordering (every 80)
    c.run(collisions=40)
    c.run(collisions=1)
    c = load_checkpoint(save_checkpoint_tmp(c))
    c.run(collisions=9_999)
    assert not np.array_equal(a.state.tag, np.arange(a.state.n))  # it did re-order
    for s in (b, c):
        assert s.collisions == a.collisions
        for k in core.STATE_ARRAYS:
            np.testing.assert_array_equal(getattr(s.state, k), getattr(a.state, k), err_msg=k)


def test_bad_sort_settings_are_refused_by_name():
    with pytest.raises(ConfigError, match="sort_interval"):
        Config(engine={"sort_interval": -1})
    with pytest.raises(ConfigError, match="sort_min_particles"):
        Config(engine={"sort_min_particles": -5})


def test_small_systems_are_not_reordered_by_default(base_sim):
    assert base_sim._sort_every == 0
    base_sim.run(collisions=50_000)
    np.testing.assert_array_equal(base_sim.state.tag, np.arange(base_sim.state.n))


def test_gsd_frames_keep_particle_ids_across_reorderings(tmp_path):
    cfg = box_config(n_side=12, nu=0.4, engine={"v_min": 0.0, **SORT_OFTEN})
    sim = Simulation(cfg)
    path = tmp_path / "t.gsd"
    sim.attach(GSDTrajectory(path, 0.05))
    sim.run(time=2.0)
    sim.observers[0].close()
    assert not np.array_equal(sim.state.tag, np.arange(sim.state.n))
    with gsd.hoomd.open(path) as f:
        frames = list(f)
    assert len(frames) > 30
    lx = frames[0].configuration.box[0]
    ly = frames[0].configuration.box[1]
    for f0, f1 in zip(frames, frames[1:], strict=False):
        u0 = f0.particles.position[:, :2] + f0.particles.image[:, :2] * [lx, ly]
        u1 = f1.particles.position[:, :2] + f1.particles.image[:, :2] * [lx, ly]
        # the same row is the same disk: it moved less than a diameter in 0.05 sqrt(R/g)
        assert np.abs(u1 - u0).max() < 2.0
    last = frames[-1].particles
    np.testing.assert_allclose(
        last.position[:, 0] + lx / 2, sim.state.positions[sim.state.by_tag, 0] % lx, atol=1e-4
    )  # float32


def test_lees_edwards_energy_balance_follows_reordered_disks():
    cfg = box_config(
        n_side=12,
        nu=0.4,
        e=0.9,
        b=0.2,
        system={"kind": "shear", "solid_fraction": 0.4, "shear_rate": 0.5},
        engine={"v_min": 0.0, **SORT_OFTEN},
    )
    sim = Simulation(cfg)
    bal = sim.attach(EnergyBalance())
    sim.run(collisions=40_000)
    assert sim.collisions // sim._sort_every > 100
    t = bal.terms()
    assert t.extra["residual_lab"] < 1e-11 * t.scale
    assert t.extra["residual_peculiar"] < 1e-11 * t.scale
    assert t.velocity_mismatch < 1e-9  # the reconstructed flights are the engine's


class lambda_observer:  # noqa: N801 - a throwaway observer that reads the state
    wants_log = True

    def fire(self, sim) -> None:
        self.last = sim.state.positions

    def consume(self, sim, records) -> None:
        pass


def save_checkpoint_tmp(sim):
    import tempfile
    from pathlib import Path

    d = Path(tempfile.mkdtemp())
    return save_checkpoint(d / "c.h5", sim, target_collisions=20_000)
