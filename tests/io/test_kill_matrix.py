"""The kill matrix: a checkpointing run with every phase (the auto-sampling probe, transient
chunks, the end of the transient, the averaging window, the files) is killed with SIGKILL,
SIGINT and SIGTERM at every phase boundary and at seeded random moments, resumed, and its
files must equal those of the same run left alone, bit for bit.

Each kill is a real signal to a real ``granflow run`` process. Where it lands is chosen
inside the child (``GRANFLOW_KILL``), so that it is exact and repeatable:

* SIGINT / SIGTERM are sent by the process to itself when the event loop reports its
  progress at the chosen point (a boundary: where a ``run_to`` of the uninterrupted run
  ended, same collision count, same time), so the runner's hook, which comes next, writes
  its last checkpoint exactly there -- as when a signal arrives in the last stretch before
  a boundary;
* SIGKILL: the run writes a checkpoint there (as its wall-clock checkpoints do, from the
  same hook), then kills itself;
* ``post``: the signal comes while the files are being written (after profiles.nc,
  before profiles.csv); ``setup``: while a resume is rebuilding the simulation.

What the matrix caught: a checkpoint at the end of the last transient chunk (or in it)
resumed with another auto sample interval (measured from the checkpoint, not the chunk's
start); a resume in the averaging window wrote the summary's transient keys in another
order; the probe never reached the runner's hook (a kill there did not land: no
checkpoint, no signal handled); SIGINT/SIGTERM while the files were written were ignored
(the run ended complete), and SIGTERM while a resume set up killed it with no record.

The non-slow cases (about 40 s) are the ones that caught the worst of these; the whole
matrix is ``slow``, with ``scaled(8)`` random moments (GRANFLOW_SLOW_SCALE); below full scale
every boundary is killed once, by each signal in turn.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from granflow.io.checkpoint import checkpoint_info, read_checkpoint
from granflow.io.rundir import read_status
from tests.conftest import SLOW_SCALE, scaled
from tests.io.test_kill_resume import _compare_dirs

#: small and fast, with every phase: a probe (1,000 collisions), transient chunks (the
#: first of 50,000 collisions, the last cut at max_transient_collisions), an averaging
#: window of 20,000 collisions, the files; checkpoints on the simulated clock too
CONFIG = """
[run]
collisions = 20000
[measure]
until_steady = true
sample_interval = "auto"
max_transient_collisions = 100000
[output]
checkpoint_time = 2.0
trajectory_interval = 2.0
"""

SIGNALS = ("SIGKILL", "SIGINT", "SIGTERM")

#: the child: granflow's CLI, with the figures skipped (seconds each; their data files are
#: compared), the boundaries of the run recorded (GRANFLOW_RECORD) and a kill point armed
#: (GRANFLOW_KILL)
CHILD = r"""
import json, os, signal, sys
import granflow.plots.profiles as _p
_p.write_figures = lambda ds, out: []
from granflow import simulation as S
from granflow.io import checkpoint as C
from granflow.measure import standard as M

def _ckpt(sim):
    return next(a.observer for a in sim._attached if isinstance(a.observer, C.Checkpointer))

record = os.environ.get("GRANFLOW_RECORD")
if record:  # where each of the measurement's run_to calls ends
    _run_to = M.run_to
    def run_to(sim, collisions=None, time=None, progress=None):
        _run_to(sim, collisions, time, progress)
        with open(record, "a") as f:
            f.write(json.dumps({"phase": _ckpt(sim).measure.phase, "c": sim.collisions,
                                "t": sim.state.time}) + "\n")
    M.run_to = run_to

kill = json.loads(os.environ.get("GRANFLOW_KILL") or "null")
if kill:
    sig = getattr(signal, kill["signal"])
    done = []

    def due(sim):
        if done:
            return False
        if "c" in kill:  # a boundary: exactly there
            hit = sim.collisions == kill["c"] and sim.state.time == kill["t"]
        else:  # a random moment: the first report from there on
            hit = sim.collisions >= kill["from_c"]
        if hit:
            done.append(1)
        return hit

    if kill["point"] == "post":
        _text = M.write_text_atomic
        def write_text_atomic(path, text):
            if not done:
                done.append(1)
                os.kill(os.getpid(), sig)
            return _text(path, text)
        M.write_text_atomic = write_text_atomic
    elif kill["point"] == "setup":
        _sim = C.Checkpoint.simulation
        def simulation(self, *a, **k):
            os.kill(os.getpid(), sig)
            return _sim(self, *a, **k)
        C.Checkpoint.simulation = simulation
    elif sig == signal.SIGKILL:  # a checkpoint from the hook there, then dead
        _poll = C.Checkpointer.poll
        def poll(self, sim):
            if due(sim):
                self.write(sim)
                os.kill(os.getpid(), signal.SIGKILL)
            return _poll(self, sim)
        C.Checkpointer.poll = poll
    else:  # the signal just before the hook: its checkpoint is there
        _progress = S.Simulation._progress
        def _progress_then_signal(self, *a):
            p = _progress(self, *a)
            if due(self):
                os.kill(os.getpid(), sig)
            return p
        S.Simulation._progress = _progress_then_signal
    if "from_c" in kill:  # report after every pause of the loop, not once a second
        _srun = S.Simulation.run
        def srun(self, collisions=None, time=None, progress=None, progress_interval=1.0,
                 chunk_events=1_000_000):
            return _srun(self, collisions, time, progress, 0.0, chunk_events)
        S.Simulation.run = srun

from granflow.cli import main
sys.argv[0] = "granflow"
main()
"""


def _granflow(*args, env=None, timeout=180) -> subprocess.CompletedProcess:
    e = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    return subprocess.run(
        [sys.executable, "-c", CHILD, *map(str, args)],
        capture_output=True,
        text=True,
        env=e,
        timeout=timeout,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The run left alone, and where each of its ``run_to`` calls ended."""
    d = tmp_path_factory.mktemp("matrix")
    cfg = d / "case.toml"
    cfg.write_text(CONFIG)
    rec = d / "boundaries.jsonl"
    p = _granflow("run", cfg, "-o", d / "ref", "-q", env={"GRANFLOW_RECORD": str(rec)})
    assert p.returncode == 0, p.stderr[-3000:]
    seen = [json.loads(x) for x in rec.read_text().splitlines()]
    marks = []
    for m in seen:  # a run_to that had nothing to do ends where the one before it did
        if not marks or (m["c"], m["t"]) != (marks[-1]["c"], marks[-1]["t"]):
            marks.append(m)
    return d, cfg, marks


def _boundary(marks, point: str) -> dict:
    by = {ph: [m for m in marks if m["phase"] == ph] for ph in ("probe", "transient", "averaging")}
    assert len(by["transient"]) >= 2, "the case must have more than one transient chunk"
    return {
        "probe_end": by["probe"][-1],
        "first_chunk_end": by["transient"][0],
        "last_chunk_end": by["transient"][-1],
        "averaging_end": by["averaging"][-1],
    }[point]


def _stage(
    reference, run: Path, first: bool, point: str, signame: str, from_c: int | None = None
) -> None:
    """``granflow run`` (``first``) or ``granflow resume`` into ``run``, killed at
    ``point`` with ``signame``: check how it ended and what it left."""
    d, cfg, marks = reference
    kill: dict = {"point": point, "signal": signame}
    if point == "random":
        kill["from_c"] = from_c
    elif point not in ("post", "setup"):
        b = _boundary(marks, point)
        kill.update(c=b["c"], t=b["t"])
    before = None if first else (run / "checkpoint.h5").read_bytes()
    cmd = ("run", cfg, "-o", run) if first else ("resume", run)
    p = _granflow(*cmd, "-q", env={"GRANFLOW_KILL": json.dumps(kill)})
    what = f"{cmd[0]} killed at {point} with {signame}"
    if signame == "SIGKILL":
        assert p.returncode == -signal.SIGKILL, f"{what}: rc {p.returncode}: {p.stderr[-3000:]}"
    else:
        assert p.returncode == 130, f"{what}: rc {p.returncode}: {p.stderr[-3000:]}"
        assert "Traceback" not in p.stderr and f"interrupted by {signame}" in p.stderr, what
        assert "granflow resume" in p.stderr, what
        if point != "setup":  # (a resume stopped before it began changes nothing)
            assert read_status(run)["state"] == "interrupted", what
    ck = checkpoint_info(run)
    assert not ck["complete"], what
    if "c" in kill:  # the checkpoint is at the boundary
        assert (ck["collisions"], ck["time"]) == (kill["c"], kill["t"]), what
    if point == "setup":
        assert (run / "checkpoint.h5").read_bytes() == before, what  # untouched
    if point == "post":  # the files already written are whole, none half-written
        assert not list(run.glob(".*.tmp")), what
        if (run / "profiles.nc").exists():
            import xarray as xr

            with xr.open_dataset(run / "profiles.nc") as ds:
                assert ds["nu"].size > 0


def _killed_and_resumed(reference, name: str, stages) -> None:
    """A run killed at each of ``stages`` in turn (``(point, signal[, from_c])``: the
    first kills the run, the others its resumes), then resumed to its end: its files are
    the reference's."""
    d = reference[0]
    run = d / name
    for k, st in enumerate(stages):
        _stage(reference, run, k == 0, *st)
    r = _granflow("resume", run, "-q")
    assert r.returncode == 0, r.stderr[-3000:]
    _compare_dirs(run, d / "ref")


# --------------------------------------------------------------------------- the cases
def test_sigkill_at_the_end_of_the_last_transient_chunk_resumes_bit_identical(reference):
    """The checkpoint at the end of the chunk after which the transient ends: the auto
    interval of the averaging window comes from the chunk's start, not the checkpoint."""
    _killed_and_resumed(reference, "fast-kill", [("last_chunk_end", "SIGKILL")])


def test_sigterm_at_the_chunk_end_in_the_files_and_in_set_up_resumes_bit_identical(reference):
    """SIGTERM is honoured everywhere: at the end of the last transient chunk (the run's
    hook), while the files are written (it was ignored: the run went on and ended
    complete) and while a resume sets up (it killed the process with no record); each
    leaves a resumable run and the end is the uninterrupted run's."""
    _killed_and_resumed(
        reference,
        "fast-term",
        [("last_chunk_end", "SIGTERM"), ("post", "SIGTERM"), ("setup", "SIGTERM")],
    )


BOUNDARIES = ("probe_end", "first_chunk_end", "last_chunk_end", "averaging_end", "post")
MATRIX = [(p, s) for p in BOUNDARIES for s in SIGNALS]
SETUP = [("setup", "SIGINT"), ("setup", "SIGTERM")]
if SLOW_SCALE < 1:  # the bounded form CI runs: every boundary once, the signals in turn
    MATRIX = [(p, SIGNALS[k % 3]) for k, p in enumerate(BOUNDARIES)]
    SETUP = SETUP[:1]


@pytest.mark.slow
@pytest.mark.parametrize("point,signame", MATRIX + SETUP)
def test_killed_at_every_phase_boundary_resumes_bit_identical(reference, point, signame):
    stages = [(point, signame)]
    if point == "setup":  # a resume is what sets up from a checkpoint
        stages.insert(0, ("averaging_end", "SIGKILL"))
    _killed_and_resumed(reference, f"{point}-{signame}", stages)


#: seeded random moments, each killed twice (the run, then its resume), with two signals
RANDOM = [(i, SIGNALS[i % 3], SIGNALS[(i + 1) % 3]) for i in range(scaled(8))]


@pytest.mark.slow
@pytest.mark.parametrize("i,first,second", RANDOM)
def test_killed_at_random_moments_resumes_bit_identical(reference, i, first, second):
    d = reference[0]
    total = read_checkpoint(d / "ref").collisions
    a, b = sorted(np.random.default_rng([15, i]).uniform(0.02, 0.98, 2) * total)
    _killed_and_resumed(
        reference, f"random{i}", [("random", first, int(a)), ("random", second, int(max(b, a + 1)))]
    )
