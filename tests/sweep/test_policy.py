"""Sweep bookkeeping, in-process (no simulation): the Numba cache the workers get, the
executors accepted, worker deaths, and the CLI's errors."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest
from typer.testing import CliRunner

from granflow.cli import app
from granflow.io.files import write_json_atomic
from granflow.sweep import Sweep
from granflow.sweep import worker as W


class SyncExecutor(cf.Executor):
    """Runs each task at submit, in this process."""

    def submit(self, fn, *args, **kwargs):
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as err:  # noqa: BLE001
            f.set_exception(err)
        return f


@pytest.fixture
def fake_runs(monkeypatch):
    """runner.execute and the warm-up replaced by stubs that record the environment."""
    seen: list[str | None] = []

    def execute(config, out_dir):
        seen.append(os.environ.get("NUMBA_CACHE_DIR"))
        if config.seed == 13:
            raise RuntimeError("unlucky seed")
        write_json_atomic(Path(out_dir) / "summary.json", {"seed": config.seed, "x": 1.0})
        return {}

    monkeypatch.setattr("granflow.runner.execute", execute)
    monkeypatch.setattr(W, "warm", lambda toml, collisions=200: {"seconds": 0.0, **W.cache_info()})
    return seen


def test_default_cache_dir_and_environment_restored(tmp_path, monkeypatch, fake_runs):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    r = Sweep({}, {"seed": [1, 2]}).run(tmp_path, executor=SyncExecutor(), gather=False)
    assert r.ok and r.executor.startswith("SyncExecutor")
    assert fake_runs == [str(tmp_path / ".numba_cache")] * 2
    assert "NUMBA_CACHE_DIR" not in os.environ
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    Sweep({}, {"seed": [3]}).run(tmp_path, executor=SyncExecutor(), gather=False)
    assert fake_runs[-1] == str(tmp_path / "mine")  # the user's setting wins


def test_exceptions_and_dead_workers_are_failures(tmp_path, fake_runs):
    class Dying(SyncExecutor):
        def submit(self, fn, *args, **kwargs):
            if fn is W.run_point and "seed = 2\n" in args[0]:
                f: cf.Future = cf.Future()
                f.set_exception(BrokenProcessPool("a worker died"))
                return f
            return super().submit(fn, *args, **kwargs)

    sw = Sweep({}, {"seed": [1, 2, 13]})
    r = sw.run(tmp_path, executor=Dying(), gather=False)
    assert (r.done, r.failed) == (1, 2)
    k1, k2, k13 = (p.key for p in sw.points())
    assert "worker process died" in r.failures[k2]
    assert "RuntimeError: unlucky seed" in r.failures[k13]
    assert "unlucky seed" in (tmp_path / k13 / "error.txt").read_text()
    assert "BrokenProcessPool" in (tmp_path / k2 / "error.txt").read_text()
    pts = json.loads((tmp_path / "sweep.json").read_text())["points"]
    assert [p["status"] for p in pts] == ["done", "failed", "failed"]


def test_thread_pools_refused(tmp_path):
    with pytest.raises(ValueError, match="ThreadPoolExecutor"):
        Sweep({}, {"seed": [1]}).run(tmp_path, executor=cf.ThreadPoolExecutor(1))
    with pytest.raises(ValueError, match="executor = 'slurm'"):
        Sweep({}, {"seed": [1]}).run(tmp_path, executor="slurm")


def test_cli_sweep_errors_and_dry_run(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[axes]\n"collisions.restitution" = [0.5, 1.7]\n')
    res = CliRunner().invoke(app, ["sweep", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "collisions.restitution = 1.7" in res.output
    assert not (tmp_path / "o").exists()  # nothing started
    good = tmp_path / "good.toml"
    good.write_text(
        "[base]\nrun = {collisions = 100}\n[axes]\nseed = [1, 2]\n"
        '"system.angle" = {start = 20, stop = 30, step = 10}\n'
    )
    res = CliRunner().invoke(app, ["sweep", str(good), "--out", str(tmp_path / "o"), "--dry-run"])
    assert res.exit_code == 0, res.output
    assert res.output.count("pending") == 4 and "seed=2 angle=30" in res.output
