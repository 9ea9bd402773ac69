"""Checkpoints in-process: exact round trips, observer state, bad files, failed writes."""

from __future__ import annotations

import math
import os

import h5py
import numpy as np
import pytest

from granflow import Config, EveryCollisions, Periodic, Simulation
from granflow.io import checkpoint as C
from granflow.io.checkpoint import (
    Checkpointer,
    CheckpointError,
    checkpoint_info,
    config_hash,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)

CFG = Config(run={"collisions": 20_000})


class Tally:
    """A stateful observer: counts firings, sums the collision log's dissipated energy and
    keeps the times it fired at."""

    wants_log = True

    def __init__(self) -> None:
        self.fired = 0
        self.energy = 0.0
        self.times = np.zeros(0)
        self.label = "tally"

    def fire(self, sim) -> None:
        self.fired += 1
        self.times = np.append(self.times, sim.state.time)

    def consume(self, sim, records) -> None:
        self.energy += float(records[:, 9].sum())

    def state_dict(self):
        return {"fired": self.fired, "energy": self.energy, "times": self.times,
                "label": self.label, "nothing": None, "flag": True}

    def load_state_dict(self, d) -> None:
        assert d["nothing"] is None and d["flag"] is True and d["label"] == "tally"
        self.fired = d["fired"]
        self.energy = d["energy"]
        self.times = d["times"]


def _same_sim(a: Simulation, b: Simulation) -> None:
    for name in C.STATE_FIELDS:
        np.testing.assert_array_equal(getattr(a.state, name), getattr(b.state, name),
                                      err_msg=name)
    for name, arr in a.engine.as_dict().items():
        np.testing.assert_array_equal(arr, getattr(b.engine, name), err_msg=name)


def test_round_trip_is_bit_identical(tmp_path):
    a = Simulation(CFG)
    ta = a.attach(Tally(), Periodic(0.37))
    tb_ = a.attach(Tally(), EveryCollisions(777))
    a.run(collisions=5_000)
    p = save_checkpoint(tmp_path / "c.h5", a, target_collisions=20_000)
    b = load_checkpoint(p, observers=[(Tally(), Periodic(0.37)),
                                      (Tally(), EveryCollisions(777))])
    assert b.wall_seconds == a.wall_seconds
    _same_sim(a, b)
    a.run(collisions=6_000)
    b.run(collisions=6_000)
    _same_sim(a, b)
    ra, rb = [x.observer for x in b._attached]
    assert (ra.fired, ra.energy) == (ta.fired, ta.energy)
    np.testing.assert_array_equal(ra.times, ta.times)
    assert (rb.fired, rb.energy) == (tb_.fired, tb_.energy)
    assert [x.next_time for x in a._attached] == [x.next_time for x in b._attached]
    assert [x.next_count for x in a._attached] == [x.next_count for x in b._attached]


def test_checkpoint_with_int64_index_arrays_resumes(tmp_path):
    """Checkpoints written before the engine's index arrays became int32 hold them as
    int64: they are taken (the values fit) and the run goes on bit for bit; an index that
    does not fit is refused with the field's name."""
    a = Simulation(CFG)
    a.run(collisions=3_000)
    ck = read_checkpoint(save_checkpoint(tmp_path / "c.h5", a))
    assert ck.engine["cell"].dtype == np.int32  # as written now
    for k in ("cell", "nxt", "prv", "queue_i", "pr_img", "pr_partner"):
        ck.engine[k] = ck.engine[k].astype(np.int64)  # as an older granflow wrote them
    b = ck.simulation(CFG)
    assert b.engine.cell.dtype == np.int32
    _same_sim(a, b)
    a.run(collisions=4_000)
    b.run(collisions=4_000)
    _same_sim(a, b)
    ck.engine["cell"] = ck.engine["cell"] + 2**40
    with pytest.raises(CheckpointError, match="engine.cell"):
        ck.simulation(CFG)


def test_checkpoint_without_particle_ids_resumes(tmp_path):
    """Files written before particles could be re-ordered in memory have no state/tag, and
    int64 collision counts: rows are the ids, the counts are taken, the run goes on bit
    for bit."""
    a = Simulation(CFG)
    a.run(collisions=3_000)
    p = save_checkpoint(tmp_path / "c.h5", a)
    with h5py.File(p, "a") as f:
        del f["state/tag"]
        for k in ("count", "pr_pcount"):
            v = f[f"engine/{k}"][...].astype(np.int64)
            del f[f"engine/{k}"]
            f[f"engine/{k}"] = v
    b = read_checkpoint(p).simulation(CFG)
    np.testing.assert_array_equal(b.state.tag, np.arange(b.state.n))
    assert b.engine.count.dtype == np.int32
    a.run(collisions=4_000)
    b.run(collisions=4_000)
    _same_sim(a, b)


def test_version_1_checkpoint_with_a_heap_resumes(tmp_path):
    """A version-1 file held the event queue as a heap (engine/heap, engine/where); it is
    read, its tournament tree rebuilt from engine/ev_time, and the run goes on exactly as
    the uninterrupted one (the tree is a function of its leaves)."""
    a = Simulation(CFG)
    a.run(collisions=3_000)
    p = save_checkpoint(tmp_path / "c.h5", a)
    with h5py.File(p, "a") as f:
        n1 = a.state.n + 1
        del f["engine/queue_t"], f["engine/queue_i"]
        f["engine/heap"] = np.arange(n1)
        f["engine/where"] = np.arange(n1)
        f.attrs["format_version"] = 1
    b = read_checkpoint(p).simulation(CFG)
    np.testing.assert_array_equal(b.engine.queue_t, a.engine.queue_t)
    np.testing.assert_array_equal(b.engine.queue_i, a.engine.queue_i)
    a.run(collisions=4_000)
    b.run(collisions=4_000)
    _same_sim(a, b)


def test_checkpoint_contents_and_info(tmp_path):
    sim = Simulation(CFG)
    sim.run(collisions=1000)
    p = save_checkpoint(tmp_path / C.CHECKPOINT_NAME, sim, target_collisions=20_000,
                        target_time=None)
    ck = read_checkpoint(tmp_path)  # a directory works too
    assert ck.format_version == C.FORMAT_VERSION
    assert ck.collisions == 1000 and ck.time == sim.state.time
    assert ck.target_collisions == 20_000 and ck.target_time is None
    assert ck.config_hash == config_hash(CFG) and not ck.complete
    assert set(ck.engine) == set(sim.engine.as_dict())
    info = checkpoint_info(p)
    assert info["n_particles"] == 40 and info["collisions"] == 1000
    with h5py.File(p) as f:
        assert f.attrs["format"] == C.FORMAT
        assert f["state/pos"].fletcher32


def test_time_limited_config_survives(tmp_path):
    # run.collisions = None does not survive a TOML round trip (it comes back as the
    # default); the checkpoint keeps it
    cfg = Config(run={"collisions": None, "time": 3.0})
    sim = Simulation(cfg)
    save_checkpoint(tmp_path / "c.h5", sim)
    assert read_checkpoint(tmp_path / "c.h5").config.run.collisions is None


def test_output_section_does_not_change_the_hash():
    assert config_hash(CFG) == config_hash(CFG.updated(output={"checkpoint_interval": 5.0}))
    assert config_hash(CFG) != config_hash(CFG.updated(collisions={"restitution": 0.7}))


def test_other_config_refused_unless_forced(tmp_path):
    sim = Simulation(CFG)
    sim.run(collisions=2000)
    p = save_checkpoint(tmp_path / "c.h5", sim)
    other = CFG.updated(collisions={"restitution": 0.7})
    with pytest.raises(CheckpointError, match="different configuration"):
        load_checkpoint(p, other)
    forced = load_checkpoint(p, other, force=True)
    np.testing.assert_allclose(forced.state.positions, sim.state.positions, atol=1e-12)
    assert forced.collisions == 2000
    forced.run(collisions=1000)  # predictions were rebuilt: it runs
    bigger = CFG.updated(initial={"rows": 12})
    with pytest.raises(CheckpointError, match="shape"):
        load_checkpoint(p, bigger, force=True)


@pytest.fixture
def good(tmp_path):
    sim = Simulation(CFG)
    sim.run(collisions=500)
    return save_checkpoint(tmp_path / "good.h5", sim)


def _bad(tmp_path, name, data: bytes):
    p = tmp_path / name
    p.write_bytes(data)
    return p


def test_bad_files_give_clear_errors(tmp_path, good):
    raw = good.read_bytes()
    cases = {
        "garbage.h5": _bad(tmp_path, "garbage.h5", os.urandom(4096)),
        "empty.h5": _bad(tmp_path, "empty.h5", b""),
        "truncated.h5": _bad(tmp_path, "truncated.h5", raw[: len(raw) // 2]),
    }
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    cases["foreign.h5"] = foreign
    newer = tmp_path / "newer.h5"
    newer.write_bytes(raw)
    with h5py.File(newer, "a") as f:
        f.attrs["format_version"] = C.FORMAT_VERSION + 1
    cases["newer.h5"] = newer
    broken = tmp_path / "broken.h5"
    broken.write_bytes(raw)
    with h5py.File(broken, "a") as f:
        del f["engine/ev_time"]
    cases["broken.h5"] = broken
    for name, p in cases.items():
        with pytest.raises(CheckpointError) as ei:
            read_checkpoint(p)
        msg = str(ei.value)
        assert str(p) in msg, name
        assert not isinstance(ei.value.__cause__, OSError | KeyError)
    with pytest.raises(CheckpointError, match="no checkpoint file"):
        read_checkpoint(tmp_path / "missing.h5")
    with pytest.raises(CheckpointError, match="not a granflow checkpoint"):
        read_checkpoint(foreign)
    with pytest.raises(CheckpointError, match="newer"):
        read_checkpoint(newer)


def test_flipped_bits_are_detected(tmp_path, good):
    with h5py.File(good) as f:
        off = f["state/vel"].id.get_chunk_info(0).byte_offset
    data = bytearray(good.read_bytes())
    data[off + 3] ^= 0xFF
    bad = tmp_path / "flipped.h5"
    bad.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="flipped.h5"):
        read_checkpoint(bad)


def test_failed_write_keeps_last_good_checkpoint(tmp_path, monkeypatch):
    sim = Simulation(CFG)
    sim.run(collisions=500)
    p = save_checkpoint(tmp_path / "c.h5", sim)
    before = p.read_bytes()
    sim.run(collisions=500)
    real = C._write

    def failing(f, *args):
        real(f, *args)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(C, "_write", failing)
    with pytest.raises(CheckpointError, match="No space left"):
        save_checkpoint(p, sim)
    assert p.read_bytes() == before
    assert read_checkpoint(p).collisions == 500
    assert sorted(x.name for x in tmp_path.iterdir()) == ["c.h5"]  # no temp file left


def test_state_dict_must_be_flat(tmp_path):
    class Nested(Tally):
        def state_dict(self):
            return {"a": {"b": 1}}

    sim = Simulation(CFG)
    sim.attach(Nested(), Periodic(1.0))
    with pytest.raises(CheckpointError, match="flat"):
        save_checkpoint(tmp_path / "c.h5", sim)
    assert not (tmp_path / "c.h5").exists()


def test_checkpointer_observer(tmp_path):
    sim = Simulation(CFG)
    ck = sim.attach(Checkpointer(tmp_path / "c.h5", every_time=0.5, target_collisions=9999))
    sim.run(time=1.2)
    assert ck.writes == 2
    c = read_checkpoint(tmp_path / "c.h5")
    assert c.time == 1.0 and c.target_collisions == 9999
    # its own schedule is saved as rescheduled, so a resume does not fire it again at once
    (rec,) = c.observers
    assert rec.next_time == 1.5 and rec.trigger["trigger"] == "periodic"
    assert math.isfinite(c.wall_seconds) and c.wall_seconds > 0
