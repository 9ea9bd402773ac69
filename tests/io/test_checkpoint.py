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
        return {
            "fired": self.fired,
            "energy": self.energy,
            "times": self.times,
            "label": self.label,
            "nothing": None,
            "flag": True,
        }

    def load_state_dict(self, d) -> None:
        assert d["nothing"] is None and d["flag"] is True and d["label"] == "tally"
        self.fired = d["fired"]
        self.energy = d["energy"]
        self.times = d["times"]


def _same_sim(a: Simulation, b: Simulation) -> None:
    for name in C.STATE_FIELDS:
        np.testing.assert_array_equal(getattr(a.state, name), getattr(b.state, name), err_msg=name)
    for name, arr in a.engine.as_dict().items():
        np.testing.assert_array_equal(arr, getattr(b.engine, name), err_msg=name)


def test_round_trip_is_bit_identical(tmp_path):
    a = Simulation(CFG)
    ta = a.attach(Tally(), Periodic(0.37))
    tb_ = a.attach(Tally(), EveryCollisions(777))
    a.run(collisions=5_000)
    p = save_checkpoint(tmp_path / "c.h5", a, target_collisions=20_000)
    b = load_checkpoint(p, observers=[(Tally(), Periodic(0.37)), (Tally(), EveryCollisions(777))])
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


def test_a_checkpoint_from_before_a_config_field_existed_resumes(tmp_path, monkeypatch):
    """A checkpoint written by a granflow whose config lacked a field (here
    ``engine.jam_window``, at its default) is not "damaged": its stored hash is checked
    against the config as stored, and the run resumes bit for bit under today's config,
    where the field takes its default. (Adding any field made every older checkpoint look
    damaged.)"""
    import json

    from granflow.config import trajectory_hash_of

    def older(cfg: Config) -> dict:
        d = cfg.model_dump(mode="python")
        del d["engine"]["jam_window"]
        return d

    a = Simulation(CFG)
    a.run(collisions=3_000)
    with monkeypatch.context() as m:  # write as that older granflow did
        m.setattr(C, "_config_json", lambda cfg: json.dumps(older(cfg), sort_keys=True))
        m.setattr(Config, "trajectory_hash", lambda self: trajectory_hash_of(older(self)))
        p = save_checkpoint(tmp_path / "c.h5", a)
    with h5py.File(p) as f:
        assert "jam_window" not in json.loads(f.attrs["config_json"])["engine"]
    ck = read_checkpoint(p)
    assert ck.config_hash == CFG.trajectory_hash()
    b = ck.simulation(CFG)  # the same run: not refused as another config's
    _same_sim(a, b)
    a.run(collisions=4_000)
    b.run(collisions=4_000)
    _same_sim(a, b)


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
        f.attrs["format_version"] = 2  # what such files were: no digest
        del f.attrs[C.DIGEST]
    b = read_checkpoint(p).simulation(CFG)
    np.testing.assert_array_equal(b.state.tag, np.arange(b.state.n))
    assert b.engine.count.dtype == np.int32
    a.run(collisions=4_000)
    b.run(collisions=4_000)
    _same_sim(a, b)


def test_checkpoint_written_before_neighbour_lists_resumes(tmp_path):
    """Files written before the 3D neighbour lists have no engine/center, nb, nb_n; a 2D
    run has none to restore (its arrays are empty) and goes on bit for bit."""
    a = Simulation(CFG)
    a.run(collisions=3_000)
    p = save_checkpoint(tmp_path / "c.h5", a)
    with h5py.File(p, "a") as f:
        for k in ("center", "nb", "nb_n"):
            del f[f"engine/{k}"]
        f.attrs[C.DIGEST] = C._digest(f)  # what such a file's digest was
    b = read_checkpoint(p).simulation(CFG)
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
    p = save_checkpoint(
        tmp_path / C.CHECKPOINT_NAME, sim, target_collisions=20_000, target_time=None
    )
    ck = read_checkpoint(tmp_path)  # a directory works too
    assert ck.format_version == C.FORMAT_VERSION
    assert ck.collisions == 1000 and ck.time == sim.state.time
    assert ck.target_collisions == 20_000 and ck.target_time is None
    assert ck.config_hash == CFG.trajectory_hash() and not ck.complete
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
    other = CFG.updated(output={"checkpoint_interval": 5.0})
    assert CFG.trajectory_hash() == other.trajectory_hash()
    assert CFG.trajectory_hash() != CFG.updated(collisions={"restitution": 0.7}).trajectory_hash()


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


class Plan:
    """Stands in for the measurement object: a state_dict of scalars and strings."""

    def __init__(self) -> None:
        self.d = {
            "phase": "transient",
            "plan_interval": 0.0123,
            "plan_check_c": 51_000,
            "plan_max_t": None,
            "plan_flag": True,
        }

    def state_dict(self):
        return dict(self.d)


def _flip(f, name: str) -> None:
    """Change the scalar ``name`` (a dataset, or ``path@attr`` for an attribute) in place,
    by one bit of its value where it is a number."""
    if "@" in name:
        obj, _, attr = name.partition("@")
        o = f[obj] if obj else f
        v = o.attrs[attr]
        o.attrs[attr] = _flipped(v)
    else:
        ds = f[name]
        ds[()] = _flipped(ds[()])


def _flipped(v):
    if isinstance(v, bytes | str):
        s = v.decode() if isinstance(v, bytes) else v
        return s[:-1] + chr(ord(s[-1]) ^ 1)
    a = np.array(v).reshape(-1)
    if a.dtype.kind == "b":
        return ~a[0]
    a.view(np.uint8)[0] ^= 1  # the lowest bit of the (little-endian) value
    return a[0] if np.ndim(v) == 0 else a.reshape(np.shape(v))


@pytest.mark.parametrize(
    "name",
    [
        "measure/plan_interval",
        "measure/plan_check_c",
        "measure/phase",
        "measure/plan_flag",
        "measure/plan_max_t@kind",
        "@time",
        "@collisions",
        "@target_collisions",
        "@complete",
        "@config_json",
        "state@box",
        "observers/000@next_time",
        "observers/000@interval",
        "observers/000/state/fired",
        "observers/000/state/label",
        "runner@measure_driven",
    ],
)
def test_a_flipped_scalar_is_refused(tmp_path, name):
    """Arrays have Fletcher-32 checksums; every scalar, string, None field and attribute
    is covered by the file's digest: one flipped bit in any of them is refused on reading
    (and by checkpoint_info), with the file's name, not resumed with different values."""
    sim = Simulation(CFG)
    sim.attach(Tally(), Periodic(0.37))
    sim.run(collisions=2_000)
    p = save_checkpoint(
        tmp_path / "c.h5",
        sim,
        target_collisions=20_000,
        measure=Plan(),
        runner={"measure": True, "measure_driven": True},
    )
    assert read_checkpoint(p).measure["plan_interval"] == 0.0123  # good as written
    with h5py.File(p, "r+") as f:
        _flip(f, name)
    for reader in (read_checkpoint, checkpoint_info):
        with pytest.raises(CheckpointError, match="damaged checkpoint.*digest") as ei:
            reader(p)
        assert str(p) in str(ei.value)


def test_an_array_renamed_or_reshaped_is_refused(tmp_path, good):
    with h5py.File(good, "r+") as f:
        f.move("engine/diag", "engine/diag2")
    with pytest.raises(CheckpointError, match="digest"):
        read_checkpoint(good)


def test_version_2_checkpoint_without_a_digest_is_read(tmp_path, good):
    """Files written before the digest (format version 2) are read as before; a version-3
    file without its digest is refused."""
    ref = read_checkpoint(good)
    v2, v3 = tmp_path / "v2.h5", tmp_path / "v3.h5"
    for q, version in ((v2, 2), (v3, 3)):
        q.write_bytes(good.read_bytes())
        with h5py.File(q, "r+") as f:
            del f.attrs[C.DIGEST]
            f.attrs["format_version"] = version
    old = read_checkpoint(v2)
    assert old.format_version == 2 and old.collisions == ref.collisions
    for k in ref.engine:
        np.testing.assert_array_equal(old.engine[k], ref.engine[k])
    assert checkpoint_info(v2)["collisions"] == ref.collisions
    with pytest.raises(CheckpointError, match="has none"):
        read_checkpoint(v3)


def test_a_full_disk_fails_the_write_cleanly(tmp_path, monkeypatch):
    """ENOSPC half-way through writing the file: a CheckpointError that says the disk is
    full and that the previous checkpoint is intact; it is, and no temporary file is left."""
    import errno

    from granflow.io import files as F

    sim = Simulation(CFG)
    sim.run(collisions=500)
    p = save_checkpoint(tmp_path / "c.h5", sim)
    before = p.read_bytes()
    sim.run(collisions=500)
    real = F._write_all

    def half_then_full(fd, data):
        real(fd, memoryview(data)[: len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(F, "_write_all", half_then_full)
    with pytest.raises(CheckpointError) as ei:
        save_checkpoint(p, sim)
    msg = str(ei.value)
    assert str(p) in msg and "No space left on device" in msg and "full" in msg
    assert "previous checkpoint c.h5 is intact" in msg
    assert p.read_bytes() == before
    assert read_checkpoint(p).collisions == 500
    assert sorted(x.name for x in tmp_path.iterdir()) == ["c.h5"]


def test_a_checkpoint_that_does_not_fit_is_not_started(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    sim = Simulation(CFG)
    sim.run(collisions=500)
    p = save_checkpoint(tmp_path / "c.h5", sim)
    before = p.read_bytes()
    size = C.checkpoint_size(sim)
    assert abs(size - len(before)) < 4096
    du = namedtuple("du", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda d: du(10**9, 10**9, size + C.ROOM_MARGIN - 1))
    with pytest.raises(
        CheckpointError,
        match=r"the disk is full \(.* bytes free, the "
        r"checkpoint needs .*previous checkpoint c.h5 is intact",
    ):
        save_checkpoint(p, sim)
    assert p.read_bytes() == before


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
