"""The observers of granflow.measure.statistics and granflow.measure.rheology survive a
checkpoint: a run saved mid-way and resumed from the file (fresh observers,
``restore_observers``) ends with exactly the results of the run that went on (and of a run
that was never interrupted)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from granflow import Config, Simulation
from granflow import runner as R
from granflow.io.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from granflow.measure.rheology import (
    EnergyBalance,
    ShearProfile,
    SimpleShear,
    couette_config,
    shear_state,
    simple_shear_config,
)
from granflow.measure.statistics import Blocks, CollisionStatistics, NotComputedError
from tests.conftest import Bomb

TRANSIENT, MIDDLE, END = 2_000, 6_000, 12_000


def _shear() -> Config:
    return simple_shear_config(0.5, n_side=8)  # Lees-Edwards, 64 disks


def _couette() -> Config:
    return couette_config("A")  # walls at -U/2 and +U/2, 64 disks


GEOMETRIES = {"shear": _shear, "couette": _couette}


def _start(cfg: Config) -> Simulation:
    state = shear_state(cfg) if cfg.system.kind == "shear" else None
    return Simulation(cfg, state)


# --------------------------------------------------------------------------- results
def _collision_statistics(o: CollisionStatistics) -> dict:
    names = [
        "n_collisions",
        "collision_rate",
        "angle_pdf",
        "angle_pdf_error",
        "angle_moments",
        "angle_moments_error",
        "gn_edges",
        "gn_pdf",
        "gn_pdf_error",
        "gn_mean",
        "gn_mean_error",
        "gn_rms",
        "gt_edges",
        "gt_pdf",
        "gt_pdf_error",
        "gt_moments",
        "n_samples",
        "mean_velocity",
        "temperature",
        "temperature_error",
        "velocity_variance",
        "velocity_variance_error",
        "excess_kurtosis",
        "excess_kurtosis_error",
        "velocity_pdf",
        "velocity_pdf_error",
        "truncated",
    ]
    out = {}
    for n in names:
        try:
            out[n] = getattr(o, n)
        except NotComputedError:
            out[n] = "not computed"
    return out


def _stress_profile(o: ShearProfile) -> dict:
    names = [
        "y",
        "edges",
        "n_samples",
        "duration",
        "nu",
        "nu_error",
        "u",
        "u_error",
        "v",
        "temperature",
        "temperature_error",
        "spin",
        "stress",
        "stress_error",
        "kinetic_stress",
        "collisional_stress",
        "shear_stress",
        "shear_stress_error",
        "normal_stress",
        "normal_stress_error",
        "dissipation",
        "dissipation_rate",
        "dissipation_rate_error",
        "collision_rate",
        "mean_shear_stress",
        "mean_normal_stress",
        "shear_stress_deviation",
        "normal_stress_deviation",
    ]
    out = {n: getattr(o, n) for n in names}
    if o._geo["walls"]:
        for n in (
            "wall_impulse_rate",
            "wall_impulse_rate_error",
            "wall_work_rate",
            "wall_work_rate_error",
            "wall_impulse_sum",
            "wall_shear_mismatch",
        ):
            out[n] = getattr(o, n)
        out["chi"] = o.chi()
    out["deviation_xy"] = o.deviation("xy", "collisional")
    return out


def _simple_shear(o: SimpleShear) -> dict:
    return o.result().as_dict()


def _energy_balance(o: EnergyBalance) -> dict:
    d = dataclasses.asdict(o.terms())
    d.update(d.pop("extra"))
    return d


RESULTS = {
    CollisionStatistics: _collision_statistics,
    ShearProfile: _stress_profile,
    SimpleShear: _simple_shear,
    EnergyBalance: _energy_balance,
}


def _results(o) -> dict:
    return RESULTS[type(o)](o)


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        va, vb = a[k], b[k]
        if isinstance(va, tuple):  # (value, error) pairs, chi's tuple
            assert len(va) == len(vb)
            for x, y in zip(va, vb, strict=True):
                np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            np.testing.assert_array_equal(va, vb, err_msg=k)


def _differs(a: dict, b: dict) -> bool:
    for k in a:
        va, vb = a[k], b[k]
        pairs = zip(va, vb, strict=True) if isinstance(va, tuple) else [(va, vb)]
        for x, y in pairs:
            x, y = np.asarray(x), np.asarray(y)
            if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
                return True
    return False


def _same_sim(a: Simulation, b: Simulation) -> None:
    for name in ("pos", "vel", "spin", "tref", "wrap", "clock"):
        np.testing.assert_array_equal(getattr(a.state, name), getattr(b.state, name))
    for name, arr in a.engine.as_dict().items():
        np.testing.assert_array_equal(arr, getattr(b.engine, name), err_msg=name)


# --------------------------------------------------------------------------- the runs
def _checkpointed(
    tmp_path, cfg: Config, make: list, middle: int = MIDDLE, end: int = END, restore: bool = True
):
    """Run A: the observers ``make()`` attached after a transient, a checkpoint at
    ``middle`` collisions, on to ``end``. Run B: from the checkpoint file, fresh observers
    (same triggers), restored, on to ``end``. Returns (A's observers, B's, the path)."""
    sim = _start(cfg)
    R.run_to(sim, collisions=TRANSIENT)
    obs_a = [sim.attach(m()) for m in make]
    R.run_to(sim, collisions=middle)
    path = save_checkpoint(tmp_path / "checkpoint.h5", sim, target_collisions=end)
    R.run_to(sim, collisions=end)

    ck = read_checkpoint(path)
    assert ck.collisions == middle
    sim_b = ck.simulation(cfg)
    obs_b = [sim_b.attach(m()) for m in make]
    if restore:
        assert ck.restore_observers(sim_b) == []
    R.run_to(sim_b, collisions=ck.target_collisions)
    _same_sim(sim, sim_b)
    return obs_a, obs_b, path


CASES = {
    "statistics-shear": (
        _shear,
        lambda: CollisionStatistics(strips=4, sample_interval=0.05, max_blocks=4),
    ),
    "statistics-couette": (
        _couette,
        lambda: CollisionStatistics(strips=5, sample_interval=0.1, include="all", max_blocks=4),
    ),
    "statistics-couette-no-samples": (
        _couette,
        lambda: CollisionStatistics(sample_interval=None, include="walls"),
    ),
    "simple-shear": (_shear, lambda: SimpleShear(sample_interval=0.05, max_blocks=4)),
    "stress-profile-couette": (
        _couette,
        lambda: ShearProfile(strip_width=2.0, sample_interval=0.1, max_blocks=4),
    ),
    "stress-profile-shear": (
        _shear,
        lambda: ShearProfile(strip_width=2.0, sample_interval=0.05, max_blocks=4),
    ),
    "energy-balance-shear": (_shear, EnergyBalance),
    "energy-balance-couette": (_couette, EnergyBalance),
}


@pytest.mark.parametrize("case", list(CASES))
def test_resumed_observer_equals_the_one_that_went_on(tmp_path, case):
    geometry, make = CASES[case]
    (a,), (b,), _ = _checkpointed(tmp_path, geometry(), [make])
    ra = _results(a)
    _assert_same(ra, _results(b))
    if hasattr(a, "n_samples") and getattr(a, "trigger", None) is not None:
        assert a.n_samples > 100  # many samples: the blocks were merged, before and after
    # the data of the first half counts: an observer that starts afresh at the checkpoint
    # gives other results
    (_,), (c,), _ = _checkpointed(tmp_path, geometry(), [make], restore=False)
    assert _differs(ra, _results(c))


def test_state_goes_through_the_file_exactly(tmp_path):
    """Every observer together in one checkpoint: what is read back from the HDF5 file is
    what state_dict() gave (dtypes, shapes, values), and the resumed observers (matched by
    class and occurrence) end equal to the originals."""
    make = [
        lambda: CollisionStatistics(strips=4, sample_interval=0.05, max_blocks=4),
        lambda: SimpleShear(sample_interval=0.05, max_blocks=4),
        lambda: ShearProfile(strip_width=2.0, sample_interval=0.07),
        lambda: ShearProfile(strip_width=4.0, sample_interval=0.05, max_blocks=4),
        EnergyBalance,
    ]
    sim = _start(_shear())
    R.run_to(sim, collisions=TRANSIENT)
    obs = [sim.attach(m()) for m in make]
    R.run_to(sim, collisions=MIDDLE)
    saved = [o.state_dict() for o in obs]
    path = save_checkpoint(tmp_path / "c.h5", sim, target_collisions=END)
    ck = read_checkpoint(path)
    assert [r.key.split("#")[1] for r in ck.observers] == ["0", "0", "0", "1", "0"]
    for o, d, r in zip(obs, saved, ck.observers, strict=True):
        assert r.name.endswith(type(o).__qualname__)
        assert r.state is not None and r.state.keys() == d.keys()
        for k, v in d.items():
            got = r.state[k]
            if isinstance(v, np.ndarray):
                assert isinstance(got, np.ndarray) and got.dtype == v.dtype, k
                np.testing.assert_array_equal(got, v, err_msg=k)
            else:
                assert got == v or (isinstance(v, float) and math.isnan(v) and math.isnan(got)), k
    # the records of CollisionStatistics stay float32 (no widening in the file)
    assert ck.observers[0].state["records"].dtype == np.float32
    R.run_to(sim, collisions=END)
    sim_b = load_checkpoint(path, observers=[m() for m in make])
    R.run_to(sim_b, collisions=END)
    for a, b in zip(obs, sim_b.observers, strict=True):
        _assert_same(_results(a), _results(b))


@pytest.mark.parametrize("geometry", ["shear", "couette"])
def test_crash_and_resume_equals_the_uninterrupted_run(tmp_path, geometry):
    """Through granflow.runner: a run that crashes and is resumed from its last checkpoint
    (written every 2.0 of simulated time, a multiple of the sample intervals) ends with the
    observers' results of the run that never stopped."""
    cfg = GEOMETRIES[geometry]().updated(run={"collisions": 8_000}, output={"checkpoint_time": 2.0})

    def observers():
        out = [
            CollisionStatistics(strips=4, sample_interval=0.1, max_blocks=4),
            ShearProfile(strip_width=2.0, sample_interval=0.1, max_blocks=4),
            EnergyBalance(),
        ]
        if geometry == "shear":
            out.append(SimpleShear(sample_interval=0.1, max_blocks=4))
        return out

    ref = observers()
    R.execute(cfg, tmp_path / "ref", observers=[*ref, Bomb()], measure=False)
    crash = 0.6 * read_checkpoint(tmp_path / "ref").time
    with pytest.raises(RuntimeError, match="boom"):
        R.execute(cfg, tmp_path / "a", observers=[*observers(), Bomb(at=crash)], measure=False)
    ck = read_checkpoint(tmp_path / "a")
    assert not ck.complete and 0 < ck.time <= crash
    got = observers()
    R.resume(tmp_path / "a", observers=[*got, Bomb()], measure=False)
    for a, b in zip(ref, got, strict=True):
        _assert_same(_results(a), _results(b))


# --------------------------------------------------------------------------- pieces
def test_blocks_state_is_flat_and_exact():
    b = Blocks(max_blocks=2)
    for k in range(11):
        b.add(x=np.array([k, 2.0 * k]), n=1.0)
        if k % 3 == 0:
            b.add(extra=0.5 * k)  # a key that only some blocks have
        b.tick()
    b.add(x=np.array([0.1, 0.2]))
    d = b.state_dict("p_")
    assert all(k.startswith("p_") for k in d)
    assert all(isinstance(v, np.ndarray | int) for v in d.values())
    c = Blocks()
    c.load_state_dict(d, "p_")
    assert (c.max_blocks, c.per_block, c.units) == (b.max_blocks, b.per_block, b.units)
    assert len(c.closed) == len(b.closed)
    for x, y in zip(b.closed + [b.open], c.closed + [c.open], strict=True):
        assert x.keys() == y.keys()
        for k in x:
            np.testing.assert_array_equal(x[k], y[k])
    for _ in range(5):
        for blk in (b, c):
            blk.add(x=np.array([1.0, 1.0]), n=1.0, extra=1.0)
            blk.tick()
    ba, bc = b.blocks(), c.blocks()
    assert len(ba) == len(bc)
    for x, y in zip(ba, bc, strict=True):
        for k in x:
            np.testing.assert_array_equal(x[k], y[k])


def test_restoring_into_another_profile_is_refused(tmp_path):
    sim = _start(_couette())
    sim.attach(ShearProfile(strip_width=2.0, sample_interval=0.1))
    R.run_to(sim, collisions=3_000)
    path = save_checkpoint(tmp_path / "c.h5", sim)
    with pytest.raises(ValueError, match="other strips"):
        load_checkpoint(path, observers=[ShearProfile(strip_width=4.0, sample_interval=0.1)])
    sim = _start(_couette())
    sim.attach(CollisionStatistics(strips=5))
    R.run_to(sim, collisions=3_000)
    path = save_checkpoint(tmp_path / "d.h5", sim)
    with pytest.raises(ValueError, match="regions"):
        load_checkpoint(path, observers=[CollisionStatistics(strips=3)])
    with pytest.raises(RuntimeError, match="not attached"):
        SimpleShear().state_dict()  # never attached: nothing to save


@pytest.mark.parametrize(
    "make",
    [
        lambda: ShearProfile(strip_width=2.0, sample_interval=0.1),
        lambda: SimpleShear(sample_interval=0.1),
    ],
    ids=["shear-profile", "simple-shear"],
)
def test_a_checkpoint_of_the_old_transposed_layout_loads_as_sigma(make):
    """granflow 0.1 saved the shear observers' collisional sums as Pi_ab = sum r_a P_b; they
    are now sigma_ab = sum r_b P_a (one convention with granflow.measure). A state without
    the layout key is converted on loading: the same stress tensor comes out."""
    cfg = _shear() if isinstance(make(), SimpleShear) else _couette()
    sim = _start(cfg)
    R.run_to(sim, collisions=TRANSIENT)
    obs = sim.attach(make())
    R.run_to(sim, collisions=MIDDLE)
    new = obs.state_dict()
    old = {k: v for k, v in new.items() if k != "coll_layout"}
    for k, v in new.items():
        if k.endswith("_coll"):
            a = np.array(v)
            old[k] = a[..., [0, 2, 1, 3]]  # the transpose, as 0.1 wrote it
    fresh = make()
    sim.attach(fresh)
    fresh.load_state_dict(old)
    want = obs.stress if isinstance(obs, ShearProfile) else obs.result().stress
    got = fresh.stress if isinstance(fresh, ShearProfile) else fresh.result().stress
    assert np.array_equal(np.asarray(got), np.asarray(want))
    assert not np.allclose(np.asarray(want)[..., 0, 1], np.asarray(want)[..., 1, 0])
