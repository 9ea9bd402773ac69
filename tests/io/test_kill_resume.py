"""A real run in a real process, killed with SIGKILL, resumed, interrupted with SIGINT,
resumed again: its files equal those of the same run left alone, bit for bit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from granflow import Config, Simulation
from granflow.io.checkpoint import CheckpointError, checkpoint_info, read_checkpoint
from tests.conftest import assert_same_checkpoint

T_END = 30.0
CONFIG = f"""
[run]
collisions = 100000000
time = {T_END}
[measure]
until_steady = false
sample_interval = 0.1
[output]
checkpoint_interval = 0.5
checkpoint_time = {T_END / 40}
trajectory_interval = {T_END / 15}
"""

# The measurement's figures take seconds to draw and are not what this test is about: skip
# them in the child processes (their data files are compared below).
CHILD = """
import sys
try:
    import granflow.plots.profiles as _p
    _p.write_figures = lambda ds, out: []
except ImportError:
    pass
from granflow.cli import main
sys.argv[0] = "granflow"
main()
"""

WALL_KEYS = (
    "wall_seconds",
    "collisions_per_second",
    "events_per_second",
    "startup_seconds",
    "compile_seconds",
    "loop_seconds",
)


def _granflow(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def _wait_for(pred, proc: subprocess.Popen, what: str, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while not pred():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the run ended (rc {proc.returncode}) before {what}:\n{err[-2000:]}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def _ckpt_time(d: Path) -> float:
    try:
        return float(checkpoint_info(d)["time"])
    except CheckpointError:
        return -1.0


def _compare_dirs(a: Path, b: Path) -> None:
    names = sorted(p.name for p in b.iterdir() if not p.name.startswith("."))
    assert sorted(p.name for p in a.iterdir() if not p.name.startswith(".")) == names
    for name in names:
        pa, pb = a / name, b / name
        if name == "checkpoint.h5":
            ca, cb = read_checkpoint(pa), read_checkpoint(pb)
            assert_same_checkpoint(ca, cb)
            for ra, rb in zip(ca.observers, cb.observers, strict=True):
                if rb.state is not None:
                    assert ra.state.keys() == rb.state.keys()
                    for k, v in rb.state.items():
                        if k in ("interval",):
                            continue
                        np.testing.assert_array_equal(ra.state[k], v, err_msg=f"{ra.key} {k}")
            assert (ca.measure is None) == (cb.measure is None)
            for k, v in (cb.measure or {}).items():
                np.testing.assert_array_equal(ca.measure[k], v, err_msg=f"measure {k}")
        elif name == "status.json":  # which process ran it, when: only the state is the run's
            assert json.loads(pa.read_text())["state"] == json.loads(pb.read_text())["state"]
        elif name.endswith(".json"):
            ja, jb = json.loads(pa.read_text()), json.loads(pb.read_text())
            for k in WALL_KEYS:
                ja.pop(k, None)
                jb.pop(k, None)
            assert ja == jb, name
            assert list(ja) == list(jb), f"{name}: the keys in another order"
        elif name.endswith(".nc"):
            import xarray as xr

            with xr.open_dataset(pa) as xa, xr.open_dataset(pb) as xb:
                xr.testing.assert_identical(xa.load(), xb.load())
        elif name.endswith(".gsd"):
            import gsd.fl

            with gsd.fl.open(str(pa), "r") as fa, gsd.fl.open(str(pb), "r") as fb:
                assert fa.nframes == fb.nframes
                chunks = fb.find_matching_chunk_names("")
                for i in range(fb.nframes):
                    for c in chunks:
                        assert fa.chunk_exists(i, c) == fb.chunk_exists(i, c)
                        if fb.chunk_exists(i, c):
                            np.testing.assert_array_equal(
                                fa.read_chunk(i, c), fb.read_chunk(i, c), err_msg=c
                            )
        else:
            assert pa.read_bytes() == pb.read_bytes(), name


def test_sigkill_and_sigint_then_resume_is_bit_identical(tmp_path):
    Simulation(Config()).run(collisions=100)  # the compiled engine is in the shared cache
    cfg = tmp_path / "case.toml"
    cfg.write_text(CONFIG)
    ref, run = tmp_path / "ref", tmp_path / "run"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p_ref = _granflow("run", cfg, "-o", ref, "-q", env=env)
    p1 = _granflow("run", cfg, "-o", run, "-q", env=env)
    # 1. SIGKILL as soon as there is a checkpoint
    _wait_for(lambda: (run / "checkpoint.h5").exists(), p1, "a first checkpoint")
    p1.send_signal(signal.SIGKILL)
    p1.communicate()
    assert p1.returncode == -signal.SIGKILL
    t_kill = _ckpt_time(run)
    assert 0 < t_kill < T_END and not checkpoint_info(run)["complete"]
    # 2. resume; SIGINT once it has written a checkpoint of its own
    p2 = _granflow("resume", run, env=env)
    _wait_for(lambda: _ckpt_time(run) > t_kill, p2, "a checkpoint of the resumed run")
    p2.send_signal(signal.SIGINT)
    out, err = p2.communicate(timeout=120)
    assert p2.returncode == 130, err[-2000:]
    assert "Traceback" not in err
    assert "interrupted by SIGINT" in err and "granflow resume" in err
    info = checkpoint_info(run)
    assert info["interrupted"] == "SIGINT" and not info["complete"]
    assert t_kill < info["time"] < T_END
    # 3. resume to the end; the progress lines show (plain: not a terminal)
    p3 = _granflow("resume", run, env=env)
    out, err = p3.communicate(timeout=180)
    assert p3.returncode == 0, err[-2000:]
    assert "resume:" in err and "100.0%" in err
    out_ref, err_ref = p_ref.communicate(timeout=180)
    assert p_ref.returncode == 0, err_ref[-2000:]
    assert read_checkpoint(ref).time == T_END or read_checkpoint(ref).complete
    _compare_dirs(run, ref)
