"""Sweeps on real executors: a sweep killed with SIGKILL and resumed, the same sweep on a
Dask LocalCluster (bit-identical), a failed run recorded and retried, a run resumed from its
checkpoint.

All in one file: with ``pytest -n 2 --dist loadfile`` they share one xdist worker, so their
process pools don't compete with each other for the cores."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

from granflow.sweep import Sweep, gather, run_status

from .conftest import QUICK_BASE, deterministic


def _files(out: Path, sweep: Sweep) -> dict[str, dict]:
    return {p.key: json.loads((out / p.key / "summary.json").read_text()) for p in sweep.points()}


def _profiles(run_dir: Path):
    import xarray as xr

    f = run_dir / "profiles.nc"
    return xr.load_dataset(f, engine="h5netcdf") if f.is_file() else None


def _session_runs(out: Path) -> list[str]:
    """The keys the last session of ``out/sweep.log`` ran."""
    lines = (out / "sweep.log").read_text().splitlines()
    last = max(i for i, ln in enumerate(lines) if " session " in ln)
    return [ln.split()[2] for ln in lines[last:] if ln.split()[1] == "run"]


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def test_failed_run_is_recorded_and_retried(tmp_path):
    out = tmp_path / "sw"
    sweep = Sweep(QUICK_BASE, {"seed": [1, 2]})
    bad = sweep.points()[1]
    # a directory where the run's config.toml must go: the run fails at its first write
    (out / bad.key / "config.toml").mkdir(parents=True)
    r = sweep.run(out, workers=1)
    assert (r.done, r.failed) == (1, 1) and bad.key in r.failures
    tb = (out / bad.key / "error.txt").read_text()
    assert "Traceback" in tb and "IsADirectoryError" in tb
    meta = json.loads((out / "sweep.json").read_text())
    st = {p["key"]: p["status"] for p in meta["points"]}
    assert st[bad.key] == "failed" and list(st.values()).count("done") == 1
    assert "IsADirectoryError" in next(p["error"] for p in meta["points"] if p["key"] == bad.key)
    ds = gather(out)
    assert list(ds["status"].values) == ["done", "failed"]
    assert "IsADirectoryError" in str(ds["error"].values[1])
    # not rerun unless asked
    r = sweep.run(out, workers=1, gather=False)
    assert r.ran == 0 and r.failed == 1
    (out / bad.key / "config.toml").rmdir()
    r = sweep.run(out, workers=1, retry_failed=True, gather=False)
    assert r.ran == 1 and r.ok and _session_runs(out) == [bad.key]
    assert run_status(out / bad.key) == "done" and not (out / bad.key / "error.txt").exists()


SWEEP_FILE = """
[base]
run = { collisions = 3000 }
measure = { until_steady = false }
[axes]
"system.angle" = [20, 30]
seed = [1, 2]
"""


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """A 2 angles x 2 seeds sweep run by ``granflow sweep`` in a subprocess (one worker),
    killed with SIGKILL once two runs are done, then resumed (two workers)."""
    tmp = tmp_path_factory.mktemp("killed")
    spec = tmp / "s.toml"
    spec.write_text(SWEEP_FILE)
    out = tmp / "out"
    sweep = Sweep.from_toml(spec)
    keys = [p.key for p in sweep.points()]
    cmd = [
        sys.executable,
        "-c",
        "from granflow.cli import main; main()",
        "sweep",
        str(spec),
        "--out",
        str(out),
        "--workers",
        "1",
        "--quiet",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if sum((out / k / "summary.json").is_file() for k in keys) >= 2:
                break
            time.sleep(0.01)
        assert proc.poll() is None, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)  # the sweep process alone, mid-run
        proc.wait(timeout=30)
        # its worker notices and goes too (no orphan left running or idling)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and _group_alive(proc.pid):
            time.sleep(0.1)
        orphans = _group_alive(proc.pid)
    finally:
        if _group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    done = {k for k in keys if run_status(out / k) == "done"}
    mtimes = {k: (out / k / "summary.json").stat().st_mtime_ns for k in done}
    result = sweep.run(out, workers=1)
    return types.SimpleNamespace(
        sweep=sweep,
        out=out,
        keys=keys,
        done_before=done,
        mtimes=mtimes,
        result=result,
        orphans=orphans,
    )


def test_killed_sweep_resumes_only_the_missing_runs(killed_and_resumed):
    k = killed_and_resumed
    assert not k.orphans, "worker processes outlived the killed sweep"
    assert 2 <= len(k.done_before) < len(k.keys)
    r = k.result
    assert r.ok and r.skipped == len(k.done_before) and r.ran == len(k.keys) - len(k.done_before)
    assert sorted(_session_runs(k.out)) == sorted(set(k.keys) - k.done_before)
    for key in k.done_before:  # the runs done before the kill were not touched
        assert (k.out / key / "summary.json").stat().st_mtime_ns == k.mtimes[key]
    assert all(s["collisions"] == 3000 for s in _files(k.out, k.sweep).values())
    ds = xr_load(k.out / "sweep.nc")
    assert (ds["status"] == "done").all() and ds["status"].dims == ("angle", "seed")


def test_dask_local_cluster_matches_local_processes(killed_and_resumed, tmp_path):
    """The same sweep through a Dask LocalCluster (2 worker processes) gives bit-identical
    results to local processes (here: the killed and resumed sweep above)."""
    pytest.importorskip("distributed")
    k = killed_and_resumed
    r = k.sweep.run(tmp_path / "dask", executor="dask", workers=2, gather=False)
    assert r.ok and r.ran == 4 and "LocalCluster" in r.executor
    a, b = _files(k.out, k.sweep), _files(tmp_path / "dask", k.sweep)
    for key in a:
        assert deterministic(a[key]) == deterministic(b[key])  # exact, floats included
        pa, pb = _profiles(k.out / key), _profiles(tmp_path / "dask" / key)
        assert (pa is None) == (pb is None)
        if pa is not None:
            for v in pa.data_vars:
                np.testing.assert_array_equal(pa[v].values, pb[v].values)
    assert len({a[key]["time"] for key in a}) == 4  # the runs differ: not vacuous
    # each run's directory is named by the hash of the config it holds
    from granflow import Config

    for p in k.sweep.points():
        assert Config.load(tmp_path / "dask" / p.key / "config.toml").run_key() == p.key
    # the cache was warmed once, in the workers' shared NUMBA_CACHE_DIR
    log = (tmp_path / "dask" / "sweep.log").read_text()
    assert log.count(" warm ") == 1
    assert f"NUMBA_CACHE_DIR={os.environ.get('NUMBA_CACHE_DIR', tmp_path / 'dask')}" in log


def xr_load(path):
    import xarray as xr

    return xr.load_dataset(path, engine="h5netcdf")


class _Crash(KeyboardInterrupt):
    """Cuts a run short as a signal would: an interrupted run is pending (an exception is a
    failure, which status.json and error.txt record and a sweep does not retry)."""


class _CrashAt:
    """An observer that cuts the run short (in-process) at a simulated time."""

    wants_log = False

    def __init__(self, t: float) -> None:
        from granflow import Periodic

        self.trigger = Periodic(t)

    def fire(self, sim) -> None:
        raise _Crash

    def consume(self, sim, records) -> None:  # pragma: no cover
        pass


def test_pending_run_resumes_from_its_checkpoint(tmp_path):
    """A run cut short after writing checkpoints (its summary is not there) is continued
    from its last checkpoint, and ends exactly as the uninterrupted run does."""
    pytest.importorskip("granflow.io.checkpoint")
    from granflow.runner import execute

    base = {**QUICK_BASE, "output": {"checkpoint_time": 0.5}}
    sweep = Sweep(base, {"seed": [1]})
    (p,) = sweep.points()
    out = tmp_path / "sw"
    with pytest.raises(_Crash):  # checkpoints at t = 0.5 and 1.0, then the crash
        execute(p.config, out / p.key, observers=[_CrashAt(1.25)])
    assert (out / p.key / "checkpoint.h5").is_file()
    assert run_status(out / p.key) == "pending"
    execute(p.config, tmp_path / "ref")
    ref = json.loads((tmp_path / "ref" / "summary.json").read_text())  # as written
    r = sweep.run(out, workers=1, gather=False)
    assert r.ok and r.ran == 1
    line = next(ln for ln in (out / "sweep.log").read_text().splitlines() if " done " in ln)
    assert "resumed from its checkpoint" in line
    got = json.loads((out / p.key / "summary.json").read_text())
    assert deterministic(got) == deterministic(ref)
    pa, pb = _profiles(tmp_path / "ref"), _profiles(out / p.key)
    if pa is not None:
        for v in pa.data_vars:
            np.testing.assert_array_equal(pa[v].values, pb[v].values)
