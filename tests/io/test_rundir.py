"""Run directories: a directory that holds a run is refused (or replaced with --overwrite),
status.json and error.txt say how a run ended, one process at a time, foreign checkpoints
refused; and what users are told: the compile time apart from the rate, the phase of a
measured run, file modes."""

from __future__ import annotations

import ast
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

import granflow
from granflow import Config, Periodic, SimulationError
from granflow import runner as R
from granflow.cli import app
from granflow.cli.files import _format_info, run_info
from granflow.io import rundir as RD
from granflow.io.checkpoint import CheckpointError, read_checkpoint
from granflow.plots.snapshot import load_frame
from granflow.sweep.execute import run_status
from tests.conftest import Bomb

CLI = CliRunner()


def _invoke(*args):
    return CLI.invoke(app, [str(a) for a in args])


def _plain(collisions: int = 5000, **sections) -> Config:
    """A short run for ``measure=False``."""
    return Config(run={"collisions": collisions}, **sections)


def _measured(collisions: int = 20_000, seed: int = 1, **output) -> Config:
    """A short measured run (until steady, then averaging ``collisions``), no figures."""
    return Config(seed=seed, run={"collisions": collisions}, output={"figures": False, **output})


def _toml(tmp_path: Path, cfg: Config) -> Path:
    p = tmp_path / "case.toml"
    p.write_text(cfg.to_toml())
    return p


def _files(d: Path) -> dict[str, bytes]:
    """The directory's files but the lock (which says who ran into it last)."""
    return {p.name: p.read_bytes() for p in d.iterdir() if p.is_file() and p.name != RD.LOCK}


# --------------------------------------------------------------------------- refusing
def test_a_second_run_into_a_finished_run_is_refused(tmp_path):
    R.execute(_plain(), tmp_path, measure=False)
    before = _files(tmp_path)
    with pytest.raises(RD.RunDirError, match="already holds a complete run") as e:
        R.execute(_plain(seed=2), tmp_path, measure=False)
    msg = str(e.value)
    assert str(tmp_path) in msg and "summary.json" in msg and "checkpoint.h5" in msg
    assert "overwrite=True" in msg
    assert _files(tmp_path) == before  # nothing was touched
    r = _invoke("run", _toml(tmp_path.parent, _measured()), "--out", tmp_path, "-q")
    assert r.exit_code == 2, r.output
    assert "already holds" in r.output and "--overwrite" in r.output
    assert "Traceback" not in r.output
    assert _files(tmp_path) == before


def test_a_directory_holding_only_its_own_config_takes_the_run(tmp_path):
    """``granflow run DIR/config.toml --out DIR``: the config alone is no run."""
    d = tmp_path / "case"
    d.mkdir()
    (d / "config.toml").write_text(_measured().to_toml())
    r = _invoke("run", d / "config.toml", "--out", d, "-q")
    assert r.exit_code == 0, r.output
    assert RD.read_status(d)["state"] == "complete"
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.toml").write_text(_plain(seed=5).to_toml())
    with pytest.raises(RD.RunDirError, match="holds a config.toml of another configuration"):
        R.execute(_plain(), other, measure=False)
    assert Config.load(other / "config.toml").seed == 5


def test_overwrite_clears_only_granflows_run_files(tmp_path):
    d = tmp_path / "run"
    R.execute(_plain(output={"trajectory_interval": 0.25}), d, measure=False)
    (d / "notes.txt").write_text("mine")
    (d / "sub").mkdir()
    (d / "sub" / "summary.json").write_text("{}")
    (d / "snapshot.png").write_bytes(b"a picture of the old run")
    (d / ".checkpoint.h5.x1y2.tmp").write_bytes(b"a write the old run did not finish")
    r = _invoke("run", _toml(tmp_path, _measured(seed=7)), "--out", d, "-q", "--overwrite")
    assert r.exit_code == 0, r.output
    assert (d / "notes.txt").read_text() == "mine"
    assert (d / "sub" / "summary.json").read_text() == "{}"
    for stale in ("trajectory.gsd", "snapshot.png", ".checkpoint.h5.x1y2.tmp"):
        assert not (d / stale).exists(), stale
    assert json.loads((d / "summary.json").read_text())["seed"] == 7
    assert RD.read_status(d)["state"] == "complete"


def test_a_stale_trajectory_is_not_picked_up(tmp_path):
    """The old run's trajectory goes with it: info, snapshot and movie see the new run."""
    R.execute(_plain(output={"trajectory_interval": 0.25}), tmp_path, measure=False)
    s = R.execute(_plain(3000, seed=2), tmp_path, measure=False, overwrite=True)
    assert "trajectory" not in run_info(tmp_path)
    frame = load_frame(tmp_path)
    assert frame.collisions == s["collisions"] == 3000
    r = _invoke("movie", tmp_path)
    assert r.exit_code == 1 and "trajectory" in r.output


def test_clear_run_leaves_everything_else(tmp_path):
    for name in (
        "config.toml",
        "profiles.nc",
        "stress.svg",
        "error.txt",
        "mine.toml",
        ".profiles.nc.abc.tmp",
        ".mine.tmp",
        RD.LOCK,
        "checkpoint.h5.unusable",
    ):
        (tmp_path / name).write_text("x")
    (tmp_path / "checkpoint.h5").mkdir()  # a directory of that name is not a run file
    assert RD.holds_run(tmp_path) == ["config.toml", "profiles.nc", "stress.svg", "error.txt"]
    RD.clear_run(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [".mine.tmp", RD.LOCK, "checkpoint.h5", "checkpoint.h5.unusable", "mine.toml"]
    )
    assert RD.holds_run(tmp_path) == []


def test_run_file_names_are_spelled_only_in_rundir():
    names = set(RD.RUN_FILES) | set(RD.DERIVED_FILES)
    src = Path(granflow.__file__).parent
    found = []
    for py in sorted(src.rglob("*.py")):
        if py == src / "io" / "rundir.py":
            continue
        for node in ast.walk(ast.parse(py.read_text())):
            if isinstance(node, ast.Constant) and node.value in names:
                found.append(f"{py.relative_to(src)}:{node.lineno} {node.value!r}")
    assert not found, "use the names of granflow.io.rundir: " + ", ".join(found)


# --------------------------------------------------------------------------- how it ended
def test_a_run_that_raises_leaves_error_txt_and_info_says_failed(tmp_path):
    cfg = Config(run={"collisions": 30_000}, output={"checkpoint_time": 0.5})
    with pytest.raises(RuntimeError, match="boom"):
        R.execute(cfg, tmp_path, measure=False, observers=[Bomb(at=1.7)])
    st = RD.read_status(tmp_path)
    assert st["state"] == "failed" and st["error"] == "RuntimeError: boom"
    assert st["collisions"] > 0 and st["time"] >= 1.7
    text = (tmp_path / "error.txt").read_text()
    assert text.startswith("granflow run failed: RuntimeError: boom")
    assert f"t = {st['time']:.6g} sqrt(R/g), {st['collisions']:,d} collisions" in text
    assert "checkpoint checkpoint.h5: t = 1.5" in text
    assert f"`granflow resume {tmp_path}`" in text  # what to do
    assert text.rstrip().splitlines()[-1] == "RuntimeError: boom"  # the traceback, last
    info = run_info(tmp_path)
    assert info["status"].startswith("failed") and "RuntimeError: boom" in info["status"]
    r = _invoke("info", tmp_path)
    assert "status      failed" in r.output and "error.txt" in r.output
    # resumed to the end: the report goes, the status says complete
    R.resume(tmp_path, observers=[Bomb()], measure=False)
    assert not (tmp_path / "error.txt").exists()
    assert RD.read_status(tmp_path)["state"] == "complete"
    assert run_info(tmp_path)["status"] == "complete"


class _Jams:
    """Stands in for the measurement: runs a little, then the flow 'jams'."""

    def __init__(self, sim, config) -> None:
        self.sim = sim

    def run(self, progress=None):
        R.run_to(self.sim, collisions=2000, progress=progress)
        raise SimulationError("the flow jammed at t = 1: change system.length")

    def state_dict(self):
        return {}

    def load_state_dict(self, d):
        pass


def test_cli_reports_a_failed_run_with_what_to_do_and_no_traceback(tmp_path, monkeypatch):
    monkeypatch.setattr(R, "_attach_measurements", lambda sim, cfg: _Jams(sim, cfg))
    d = tmp_path / "out"
    r = _invoke("run", "--collisions", 5000, "--out", d, "-q")
    assert r.exit_code == 1, r.output
    assert "the flow jammed at t = 1: change system.length" in r.output
    assert "change what the error says" in r.output and f"{d / 'error.txt'}" in r.output
    assert "Traceback" not in r.output
    assert RD.read_status(d)["state"] == "failed"
    assert "SimulationError: the flow jammed" in (d / "error.txt").read_text()
    assert run_info(d)["status"].startswith("failed")


class _Interrupts:
    """Stops the run once as a signal does: ``RunInterrupted`` (what the runner raises on
    SIGINT/SIGTERM; a real signal here would reach a test worker's main thread, not the
    run) or a bare ``KeyboardInterrupt`` (a second Ctrl-C)."""

    wants_log = False

    def __init__(self, signal_name: str | None) -> None:
        self.trigger = Periodic(0.7)
        self.signal_name = signal_name
        self.sent = False

    def fire(self, sim) -> None:
        if not self.sent:
            self.sent = True
            if self.signal_name is None:
                raise KeyboardInterrupt
            raise R.RunInterrupted(self.signal_name, None, sim.state.time, sim.collisions)


@pytest.mark.parametrize("signal_name", ["SIGTERM", None])
def test_an_interrupted_run_reads_interrupted_and_resumes(tmp_path, signal_name):
    cfg = Config(run={"collisions": 30_000}, output={"checkpoint_time": 0.5})
    with pytest.raises(KeyboardInterrupt):
        R.execute(cfg, tmp_path, measure=False, observers=[_Interrupts(signal_name)])
    st = RD.read_status(tmp_path)
    assert st["state"] == "interrupted" and st.get("signal") == signal_name
    text = (tmp_path / "error.txt").read_text()
    assert text.startswith("granflow run interrupted: ")
    assert f"continue from the last checkpoint with `granflow resume {tmp_path}`" in text
    info = run_info(tmp_path)
    assert info["status"].startswith(f"interrupted ({signal_name or 'interrupted'}")
    assert "granflow resume" in info["status"]
    assert run_status(tmp_path) == "pending"  # a sweep runs it again; it did not fail
    again = _Interrupts(signal_name)
    again.sent = True  # the same observer, which has done its work
    R.resume(tmp_path, observers=[again], measure=False)
    assert RD.read_status(tmp_path)["state"] == "complete"
    assert not (tmp_path / "error.txt").exists() and run_status(tmp_path) == "done"


CHILD = """
import sys
from granflow import Config
from granflow.runner import execute
execute(Config(run={"collisions": 10**10}, output={"checkpoint_interval": 0.2}), sys.argv[1],
        measure=False)
"""


def test_a_killed_run_reads_killed_and_a_running_one_keeps_others_out(tmp_path):
    d = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-c", CHILD, str(d)], stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not (RD.read_status(d).get("state") == "running" and (d / "checkpoint.h5").is_file()):
            if p.poll() is not None:
                pytest.fail(f"the run ended (rc {p.returncode}): {p.stderr.read()[-2000:]}")
            if time.monotonic() - t0 > 120:
                pytest.fail("no checkpoint after 120 s")
            time.sleep(0.05)
        info = run_info(d)
        assert info["status"].startswith("running") and f"pid {p.pid}" in info["status"]
        with pytest.raises(RD.RunDirError, match="another granflow process") as e:
            R.execute(_plain(), d, measure=False, overwrite=True)
        assert f"pid {p.pid}" in str(e.value)
        r = _invoke("resume", d, "-q")
        assert r.exit_code == 1 and "another granflow process" in r.output
    finally:
        p.kill()
        p.wait()
    assert p.returncode == -signal.SIGKILL
    assert RD.read_status(d)["state"] == "running"  # it could not write anything ...
    info = run_info(d)  # ... but its lock went with it
    assert info["status"].startswith("killed or crashed while running")
    assert f"granflow resume {d}" in info["status"]
    assert "killed" in _format_info(info)
    R.execute(_plain(), d, measure=False, overwrite=True)  # the directory is free again
    assert RD.read_status(d)["state"] == "complete"


# --------------------------------------------------------------------------- foreign checkpoints
def test_a_foreign_checkpoint_is_refused(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    R.execute(_plain(), a, measure=False)
    R.execute(_plain(seed=2), b, measure=False)
    before = _files(a)
    shutil.copy(b / "checkpoint.h5", a / "checkpoint.h5")
    with pytest.raises(CheckpointError, match="does not belong to the run in"):
        R.resume(a)
    r = _invoke("resume", a, "-q")
    assert r.exit_code == 1 and "does not belong" in r.output and "Traceback" not in r.output
    assert {k: v for k, v in _files(a).items() if k != "checkpoint.h5"} == {
        k: v for k, v in before.items() if k != "checkpoint.h5"
    }
    # --force continues the checkpoint's run; its config replaces config.toml
    s = R.resume(a, force=True)
    assert s["seed"] == 2 and json.loads((a / "summary.json").read_text())["seed"] == 2
    assert Config.load(a / "config.toml").trajectory_hash() == read_checkpoint(a).config_hash


def test_a_new_config_over_an_old_runs_files_is_not_already_complete(tmp_path):
    """A run that died before its first checkpoint left its config with the previous run's
    summary and checkpoint: resume must not call that run complete."""
    R.execute(_plain(), tmp_path, measure=False)
    (tmp_path / "config.toml").write_text(_plain(seed=3).to_toml())
    r = _invoke("resume", tmp_path, "-q")
    assert r.exit_code == 1, r.output
    assert "does not belong" in r.output and "already complete" not in r.output


# --------------------------------------------------------------------------- what users are told
class _CompilesOnce:
    """Holds numba's compiler lock for a while at its first firing, as compiling a kernel
    the run meets for the first time does."""

    wants_log = False

    def __init__(self, seconds: float) -> None:
        self.trigger = Periodic(0.5)
        self.seconds = seconds
        self.done = False

    def fire(self, sim) -> None:
        if not self.done:
            from numba.core.compiler_lock import global_compiler_lock

            with global_compiler_lock:
                time.sleep(self.seconds)
            self.done = True


def test_the_rate_leaves_out_numba_compilation(tmp_path):
    seen = []
    s = R.execute(
        _plain(20_000),
        tmp_path,
        measure=False,
        observers=[_CompilesOnce(0.6)],
        progress=seen.append,
    )
    assert s["compile_seconds"] >= 0.6
    assert 0 < s["loop_seconds"] <= s["wall_seconds"] - 0.6
    assert s["collisions_per_second"] == pytest.approx(s["collisions"] / s["loop_seconds"])
    assert s["startup_seconds"] > 0
    assert json.loads((tmp_path / "summary.json").read_text())["compile_seconds"] >= 0.6
    # the progress line's rate too: the last report of the event loop (one run() call)
    p = [q for q in seen if q.phase != "writing"][-1]
    assert p.collisions == 20_000 and p.compile_seconds >= 0.6
    assert p.collisions_per_second >= p.collisions / (p.wall_seconds - 0.6)


def test_progress_says_the_phase_and_its_own_progress(tmp_path):
    seen = []
    R.execute(_measured(), tmp_path, progress=seen.append)
    phases = [p.phase for p in seen]
    assert "transient" in phases and "averaging" in phases and phases[-1] == "writing"
    assert phases.index("averaging") > max(i for i, ph in enumerate(phases) if ph == "transient")
    for p in seen:
        if p.phase == "transient":  # no known end: no share of it, and not yet 100 %
            assert p.phase_fraction is None and p.fraction < 1.0
            assert p.detail.startswith("transient: ") and "not yet steady" in p.detail
    av = [p for p in seen if p.phase == "averaging"]
    assert av[-1].phase_fraction == 1.0
    assert av[-1].detail == "averaging: 100.0% of 20,000 collisions"
    assert seen[-1].detail.startswith("writing")
    # the status a running process keeps says the phase as well
    assert RD.read_status(tmp_path)["state"] == "complete"


def test_cli_progress_lines_show_the_phase(tmp_path):
    r = _invoke("run", _toml(tmp_path, _measured()), "--out", tmp_path / "out")
    assert r.exit_code == 0, r.output
    assert "run: transient: " in r.output and "not yet steady" in r.output
    assert "run: averaging: 100.0% of 20,000 collisions" in r.output
    assert "run: writing" in r.output
    assert "compiling" in r.output and "event loop" in r.output


def test_info_shows_the_phase_of_a_run_stopped_in_its_transient(tmp_path):
    cfg = _measured(checkpoint_time=2.0)
    with pytest.raises(RuntimeError, match="boom"):
        R.execute(cfg, tmp_path, observers=[Bomb(at=12.0)])
    ck = read_checkpoint(tmp_path)
    assert ck.measure["phase"] == "transient"
    info = run_info(tmp_path)
    p = info["progress"]
    assert p["phase"] == "transient" and p["fraction"] is None
    assert p["detail"].startswith("transient: ")
    text = _format_info(info)
    assert "phase       transient: " in text and "not yet steady" in text
    assert "%" not in text.split("progress")[1].splitlines()[0]  # no share of 20,000


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_every_run_file_gets_the_umask_mode(tmp_path, umask):
    cfg = Config(
        run={"collisions": 30_000}, output={"checkpoint_time": 0.5, "trajectory_interval": 0.25}
    )
    old = os.umask(umask)
    try:
        with pytest.raises(RuntimeError, match="boom"):
            R.execute(cfg, tmp_path, measure=False, observers=[Bomb(at=1.7)])
        R.resume(tmp_path, observers=[Bomb()], measure=False)  # cuts the trajectory back
    finally:
        os.umask(old)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in tmp_path.iterdir()}
    assert "trajectory.gsd" in modes and "checkpoint.h5" in modes
    assert modes == dict.fromkeys(modes, 0o666 & ~umask)


def test_the_default_output_directory_is_git_ignored():
    root = Path(__file__).resolve().parents[2]
    assert "/granflow-out/" in (root / ".gitignore").read_text().split()
