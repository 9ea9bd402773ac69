"""runner.execute / runner.resume in-process: files, crash and resume, refusals."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from granflow import Config, Simulation
from granflow import runner as R
from granflow import simulation as S
from granflow.io.checkpoint import CHECKPOINT_NAME, CheckpointError, read_checkpoint
from granflow.io.trajectory import count_frames
from granflow.triggers import EveryCollisions
from tests.conftest import Bomb, assert_same_checkpoint


def _cfg(**output) -> Config:
    return Config(
        run={"collisions": 30_000},
        measure={"until_steady": False},
        output={"checkpoint_time": 0.5, "trajectory_interval": 0.5, **output},
    )


def _same_checkpoints(a, b) -> None:
    assert_same_checkpoint(read_checkpoint(a), read_checkpoint(b))


def _summary(d) -> dict:
    s = json.loads((d / "summary.json").read_text())
    return {k: v for k, v in s.items() if "second" not in k}


@pytest.fixture
def no_figures(monkeypatch):
    """The measurement's figures take seconds to draw; their data files are compared."""
    try:
        import granflow.plots.profiles as P
    except ImportError:
        return
    monkeypatch.setattr(P, "write_figures", lambda ds, out: [], raising=False)


@pytest.mark.parametrize("fmt,measure", [("gsd", True), ("xyz", False)])
def test_crash_then_resume_equals_uninterrupted(tmp_path, fmt, measure, no_figures):
    cfg = _cfg(trajectory_format=fmt)
    ref = R.execute(cfg, tmp_path / "ref", observers=[Bomb()], measure=measure)
    with pytest.raises(RuntimeError, match="boom"):
        R.execute(cfg, tmp_path / "a", observers=[Bomb(at=1.7)], measure=measure)
    ck = read_checkpoint(tmp_path / "a")
    assert not ck.complete and ck.time == 1.5
    assert count_frames(tmp_path / "a" / f"trajectory.{fmt}") >= 4
    got = R.resume(tmp_path / "a", observers=[Bomb()], measure=measure)
    assert {k: v for k, v in got.items() if "second" not in k} == {
        k: v for k, v in ref.items() if "second" not in k
    }
    assert _summary(tmp_path / "a") == _summary(tmp_path / "ref")
    _same_checkpoints(tmp_path / "a", tmp_path / "ref")
    ta = (tmp_path / "a" / f"trajectory.{fmt}").read_bytes()
    tr = (tmp_path / "ref" / f"trajectory.{fmt}").read_bytes()
    if fmt == "xyz":
        assert ta == tr
    else:
        assert count_frames(tmp_path / "a" / "trajectory.gsd") == count_frames(
            tmp_path / "ref" / "trajectory.gsd"
        )
    # the measurement files (if granflow.measure is there) are the same too
    for name in ("profiles.csv", "series.csv"):
        if (tmp_path / "ref" / name).exists():
            assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes()


def test_execute_writes_a_complete_checkpoint(tmp_path):
    s = R.execute(Config(run={"collisions": 5000}), tmp_path, measure=False)
    ck = read_checkpoint(tmp_path / CHECKPOINT_NAME)
    assert ck.complete and ck.collisions == s["collisions"] == 5000
    assert ck.target_collisions == 5000
    # resuming a finished run just returns its summary
    assert R.resume(tmp_path) == json.loads((tmp_path / "summary.json").read_text())


def test_no_checkpoint_when_disabled(tmp_path):
    R.execute(
        Config(run={"collisions": 2000}, output={"checkpoint": False}), tmp_path, measure=False
    )
    assert not (tmp_path / CHECKPOINT_NAME).exists()
    with pytest.raises(CheckpointError, match="no checkpoint file"):
        R.resume(tmp_path)


def test_unwritable_output_fails_before_the_run(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    built = []
    monkeypatch.setattr(R, "Simulation", lambda *a, **k: built.append(1))
    with pytest.raises(OSError, match="not writable"):
        R.execute(Config(), blocker / "out")
    assert built == []


def test_full_disk_fails_before_the_run(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    du = namedtuple("du", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: du(10**6, 10**6 - 100, 100))
    with pytest.raises(OSError, match="bytes free"):
        R.execute(Config(run={"collisions": 100}), tmp_path, measure=False)
    assert not (tmp_path / "summary.json").exists()


def test_run_to_ends_at_the_exact_time():
    sim = Simulation(Config())
    sim.run(time=0.1 + 0.2)  # an awkward start
    target = 1.1 + 2.2
    R.run_to(sim, time=target)
    assert sim.state.time == target
    R.run_to(sim, time=target)  # already there: a no-op
    assert sim.state.time == target
    rng = np.random.default_rng(5)
    for t0, t1 in zip(rng.uniform(0, 1e3, 2000), rng.uniform(1e3, 2e3, 2000), strict=True):
        t = t0 + S._exact_span(t0, t1)
        assert t <= t1 and t + S._exact_span(t, t1) == t1


class FakeMeasure:
    """Stands in for granflow.measure's object: drives the run and accumulates."""

    def __init__(self, sim, config, stateful=True):
        self.sim, self.config, self.samples = sim, config, 0
        if not stateful:
            self.state_dict = self.load_state_dict = None
            del self.state_dict, self.load_state_dict

    def run(self, progress=None):
        R.run_to(self.sim, collisions=self.config.run.collisions, progress=progress)
        self.samples += 1

    def summary(self):
        return {"samples": self.samples}

    def write(self, out):
        (out / "profiles.json").write_text(json.dumps({"samples": self.samples}))


class StatefulMeasure(FakeMeasure):
    def state_dict(self):
        return {"samples": self.samples}

    def load_state_dict(self, d):
        self.samples = d["samples"] + 100  # marks that it was restored


def test_measurement_state_is_saved_and_restored(tmp_path, monkeypatch):
    monkeypatch.setattr(R, "_attach_measurements", lambda sim, cfg: StatefulMeasure(sim, cfg))
    with pytest.raises(RuntimeError):
        R.execute(_cfg(), tmp_path, observers=[Bomb(at=1.0)])
    assert read_checkpoint(tmp_path).measure == {"samples": 0}
    assert R.resume(tmp_path, observers=[Bomb()])["samples"] == 101


def test_measurement_without_state_is_refused(tmp_path, monkeypatch):
    class Plain(FakeMeasure):
        pass

    monkeypatch.setattr(R, "_attach_measurements", lambda sim, cfg: Plain(sim, cfg))
    with pytest.raises(RuntimeError):
        R.execute(_cfg(), tmp_path, observers=[Bomb(at=1.0)])
    with pytest.raises(CheckpointError, match="load_state_dict"):
        R.resume(tmp_path, observers=[Bomb()])
    assert R.resume(tmp_path, observers=[Bomb()], force=True)["samples"] == 1


def test_resume_refuses_another_config(tmp_path):
    with pytest.raises(RuntimeError):
        R.execute(_cfg(), tmp_path, observers=[Bomb(at=1.0)], measure=False)
    other = _cfg().updated(walls={"bottom": {"restitution": 0.5}})
    with pytest.raises(CheckpointError, match="different configuration"):
        R.resume(tmp_path, config=other)
    # output settings may change
    s = R.resume(tmp_path, config=_cfg(checkpoint_interval=1.0), observers=[Bomb()], measure=False)
    assert s["collisions"] == 30_000


def test_progress_fraction_is_of_the_whole_run(tmp_path):
    with pytest.raises(RuntimeError):
        R.execute(_cfg(), tmp_path, observers=[Bomb(at=1.0)], measure=False)
    seen = []
    R.resume(tmp_path, progress=seen.append, observers=[Bomb()], measure=False)
    assert seen and seen[-1].fraction == 1.0
    assert seen[-1].collisions == 30_000


class CollisionBomb(Bomb):
    """Fails once the run has done ``at`` collisions (checked every 500 collisions, so
    that a burst of collisions cannot carry the run past ``at`` unseen)."""

    def __init__(self, at: float = math.inf) -> None:
        self.at = at
        self.trigger = EveryCollisions(500)

    def fire(self, sim) -> None:
        if sim.collisions >= self.at:
            raise RuntimeError("boom")


@pytest.mark.parametrize("phase", ["probe", "transient", "averaging"])
def test_auto_sampling_resumes_bit_for_bit(tmp_path, no_figures, phase):
    """measure.sample_interval = "auto": the interval is chosen from a probe run and chosen
    again when averaging starts; a crash in the probe (at 500 collisions), in the
    transient or in the averaging window (half-way through each, as the uninterrupted
    run found them) and a resume give the uninterrupted run's files."""
    cfg = Config(
        run={"collisions": 20_000},
        measure={"sample_interval": "auto", "max_transient_collisions": 60_000},
        output={"checkpoint_time": 0.5, "checkpoint_interval": None},
    )
    ref = R.execute(cfg, tmp_path / "ref", observers=[CollisionBomb()])
    probe = max(1000, 10 * cfg.initial.rows * cfg.initial.columns)  # the probe's minimum
    transient = ref["transient_collisions"]
    crash_at = {
        "probe": 500,
        "transient": (probe + transient) // 2,
        "averaging": transient + ref["averaging_collisions"] // 2,
    }[phase]
    assert probe < transient, "the transient must outlast the probe for this test"
    with pytest.raises(RuntimeError, match="boom"):
        R.execute(cfg, tmp_path / "a", observers=[CollisionBomb(at=crash_at)])
    got = R.resume(tmp_path / "a", observers=[CollisionBomb()])

    def same(d):  # as JSON, so that a NaN (no transient end detected) equals a NaN
        return json.dumps({k: v for k, v in d.items() if "second" not in k}, sort_keys=True)

    assert same(got) == same(ref)
    _same_checkpoints(tmp_path / "a", tmp_path / "ref")
    for name in ("profiles.csv", "series.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes()
    # the two intervals: the probe's and the averaging window's, both from measured rates
    ds = read_checkpoint(tmp_path / "ref").measure
    assert ds["plan_interval"] > 0 and ds["plan_interval_phase"] > 0


@pytest.mark.parametrize("where", ["middle", "end"])
def test_auto_interval_of_the_averaging_window_survives_a_resume_in_the_last_chunk(
    tmp_path, no_figures, monkeypatch, where
):
    """The auto interval of the averaging window is the rate over the last transient chunk,
    from the chunk's start: a checkpoint in the middle of that chunk, or exactly at its end
    (where the rate from the checkpoint would be 0 collisions in 0 time, and the interval
    the fallback 0.05), resumes to the uninterrupted run's files."""
    from granflow.io.checkpoint import Checkpointer

    cfg = Config(
        run={"collisions": 20_000},
        measure={"sample_interval": "auto", "max_transient_collisions": 60_000},
        output={"checkpoint_time": 0.5, "checkpoint_interval": None},
    )
    ref = R.execute(cfg, tmp_path / "ref", observers=[CollisionBomb()])
    plan = {
        k[5:]: v
        for k, v in read_checkpoint(tmp_path / "ref").measure.items()
        if k.startswith("plan_")
    }
    start, end = plan["last_c"], ref["transient_collisions"]  # the last chunk (c0 = 0)
    assert 0 < start < end
    if where == "middle":  # a checkpoint every 1,000 collisions, a crash half-way
        bomb = CollisionBomb(at=(start + end) // 2)
        init = Checkpointer.__init__

        def every_1000_collisions(self, *a, **k):
            init(self, *a, **k)
            self.trigger = EveryCollisions(1000)

        monkeypatch.setattr(Checkpointer, "__init__", every_1000_collisions)
    else:
        bomb = CollisionBomb()
        poll = Checkpointer.poll

        def poll_at_the_end(self, sim):  # a wall-clock checkpoint that falls at the end
            if sim.collisions == end:
                self.write(sim)
                raise RuntimeError("boom")
            return poll(self, sim)

        monkeypatch.setattr(Checkpointer, "poll", poll_at_the_end)
    with pytest.raises(RuntimeError, match="boom"):
        R.execute(cfg, tmp_path / "a", observers=[bomb])
    monkeypatch.undo()
    ck = read_checkpoint(tmp_path / "a")
    assert ck.measure["phase"] == "transient" and start < ck.collisions <= end
    assert (ck.collisions == end) == (where == "end")
    got = R.resume(tmp_path / "a", observers=[CollisionBomb()])
    assert read_checkpoint(tmp_path / "a").measure["plan_interval"] == plan["interval"]
    assert json.dumps(
        {k: v for k, v in got.items() if "second" not in k}, sort_keys=True
    ) == json.dumps({k: v for k, v in ref.items() if "second" not in k}, sort_keys=True)
    _same_checkpoints(tmp_path / "a", tmp_path / "ref")
    for name in ("profiles.csv", "series.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes()


def test_a_disk_that_fills_up_ends_the_run_clearly_and_keeps_the_last_checkpoint(
    tmp_path, no_figures, monkeypatch
):
    """The disk is full from the third checkpoint on: the run ends with a CheckpointError
    that says so (not a crash in HDF5), the second checkpoint is intact, no temporary
    file is left, and once there is room again the resume gives the uninterrupted run."""
    import errno

    from granflow.io import checkpoint as C
    from granflow.io import files as F

    cfg = _cfg()
    ref = R.execute(cfg, tmp_path / "ref", observers=[Bomb()])
    writes, full = [], []
    real_atomic, real_write = C.write_bytes_atomic, F._write_all

    def atomic(path, data):
        writes.append(1)
        if len(writes) == 3:
            full.append(1)
        return real_atomic(path, data)

    def write_all(fd, data):
        if full:
            real_write(fd, memoryview(data)[: len(data) // 3])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_write(fd, data)

    monkeypatch.setattr(C, "write_bytes_atomic", atomic)
    monkeypatch.setattr(F, "_write_all", write_all)
    with pytest.raises(CheckpointError) as ei:
        R.execute(cfg, tmp_path / "a", observers=[Bomb()])
    msg = str(ei.value)
    assert "No space left on device" in msg and "full" in msg
    assert "checkpoint.h5 is intact" in msg
    monkeypatch.undo()
    ck = read_checkpoint(tmp_path / "a")
    assert ck.time == 1.0 and not ck.complete  # the second one (t = 0.5, 1.0)
    assert not [p.name for p in (tmp_path / "a").iterdir() if p.name.endswith(".tmp")]
    got = R.resume(tmp_path / "a", observers=[Bomb()])
    assert {k: v for k, v in got.items() if "second" not in k} == {
        k: v for k, v in ref.items() if "second" not in k
    }
    _same_checkpoints(tmp_path / "a", tmp_path / "ref")


def _free(monkeypatch, free: int) -> None:
    import shutil
    from collections import namedtuple

    du = namedtuple("du", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: du(10**12, 10**12 - free, free))


def test_the_space_check_counts_the_measurement(tmp_path, monkeypatch):
    """Before the run, the disk must hold two checkpoints with everything in them: the
    measurement's accumulators too, not only the particles and the engine."""
    from granflow.io.checkpoint import checkpoint_size
    from granflow.measure import attach_standard

    cfg = Config(run={"collisions": 2000})
    sim = Simulation(cfg)
    need = 2 * checkpoint_size(sim, attach_standard(sim)) + (1 << 20)
    _free(monkeypatch, need - 1)
    with pytest.raises(
        OSError, match=f"only {need - 1:,d} bytes free, a run needs at least {need:,d}"
    ):
        R.execute(cfg, tmp_path / "a")
    assert not (tmp_path / "a" / "config.toml").exists()
    _free(monkeypatch, need)
    R.execute(cfg, tmp_path / "b", checkpoint=False)


def test_the_space_check_of_a_resume_counts_the_checkpoint_it_resumes(
    tmp_path, no_figures, monkeypatch
):
    cfg = _cfg()
    with pytest.raises(RuntimeError):
        R.execute(cfg, tmp_path, observers=[Bomb(at=1.2)])
    size = (tmp_path / CHECKPOINT_NAME).stat().st_size  # the measurement's series and all
    need = 2 * size + (1 << 20)
    _free(monkeypatch, need - 1)
    before = (tmp_path / CHECKPOINT_NAME).read_bytes()
    with pytest.raises(OSError, match="bytes free"):
        R.resume(tmp_path, observers=[Bomb()])
    assert (tmp_path / CHECKPOINT_NAME).read_bytes() == before


def test_signals_outside_the_event_loop_interrupt_at_once_but_not_inside_hdf5():
    """SIGINT and SIGTERM alike: in the event loop they are noted (the hook stops the run at
    the next clean point); anywhere else (setting up, the files) they raise RunInterrupted
    at once, except inside a section HDF5 writes through Python code, where they raise at
    its end; then a second SIGTERM is ignored and a second SIGINT raises at once. (The
    handler is called directly: a test may run off the main thread; the kill matrix sends
    real signals.)"""
    import signal

    from granflow.io.files import uninterruptible

    def fresh():
        s = R._Signals(False)
        s.where = lambda: (None, 1.5, 123)
        return s

    for signum in (signal.SIGINT, signal.SIGTERM):
        name = signal.Signals(signum).name
        sig = fresh()
        sig.deferred = True
        sig._handler(signum, None)
        assert sig.caught == name
        sig = fresh()
        with pytest.raises(
            R.RunInterrupted,
            match=f"interrupted by {name} at t = 1.5 "
            r"\(123 collisions\)",
        ):
            sig._handler(signum, None)
        sig = fresh()
        reached = []
        with pytest.raises(R.RunInterrupted):
            with uninterruptible():
                sig._handler(signum, None)
                reached.append(1)
        assert reached == [1]
        sig._handler(signal.SIGTERM, None)  # already stopping
        with pytest.raises(KeyboardInterrupt):
            sig._handler(signal.SIGINT, None)


def test_the_auto_sampling_probe_reports_its_progress(tmp_path, no_figures):
    """The probe that measures the collision rate goes through the runner's hook like every
    other phase (it did not: no progress, no wall-clock checkpoint and no signal handled
    until it was over, minutes for a large system)."""
    cfg = Config(
        run={"collisions": 20_000},
        measure={"sample_interval": "auto", "max_transient_collisions": 60_000},
    )
    seen = []
    R.execute(cfg, None, progress=seen.append)
    probe = [p for p in seen if p.phase == "probe"]
    assert probe and probe[-1].detail.startswith("probe: 1,000 collisions")
    assert [p.phase for p in seen].index("probe") < [p.phase for p in seen].index("transient")
