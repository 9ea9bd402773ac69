"""What runs on a worker (a local process or a Dask worker): one sweep point, and the
warm-up that fills the shared Numba cache before the points are dispatched.

These functions never raise for a failed run: the traceback goes to ``<run>/error.txt`` and
the returned record says ``"failed"``, so one bad run never takes the sweep down.
"""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..io.rundir import CHECKPOINT as CHECKPOINT_FILE
from ..io.rundir import ERROR as ERROR_FILE


def run_point(config_toml: str, run_dir: str, fresh: bool = False) -> dict[str, Any]:
    """Run one point: ``granflow.runner.execute(config, run_dir)``, or, if the directory
    holds a checkpoint of this config from an interrupted attempt, ``runner.resume`` from it
    (bit-for-bit the same result; a checkpoint that cannot be used is set aside and the run
    starts over). ``fresh`` (a retry of a failed run) always starts over.

    Returns a record ``{"status": "done" | "failed" | "interrupted", "resumed", "seconds",
    "host", "pid", "error"}``: an interrupt (SIGINT/SIGTERM; the runner has written a last
    checkpoint) is not a failure."""
    with _no_distributed_dask():
        return _run_point(config_toml, run_dir, fresh)


@contextlib.contextmanager
def _no_distributed_dask() -> Iterator[None]:
    """On a Dask worker, make code inside the run see dask's synchronous scheduler: the run
    is one process's work, and xarray would otherwise take *distributed* locks to write
    netCDF (failing for in-memory files: "Semaphore or Lock ... not known")."""
    if "distributed" not in sys.modules:
        yield
        return
    import dask

    with dask.config.set(scheduler="synchronous"):
        yield


def _run_point(config_toml: str, run_dir: str, fresh: bool) -> dict[str, Any]:
    t0 = time.perf_counter()
    d = Path(run_dir)
    rec: dict[str, Any] = {"host": socket.gethostname(), "pid": os.getpid(), "resumed": False}
    try:
        d.mkdir(parents=True, exist_ok=True)
        (d / ERROR_FILE).unlink(missing_ok=True)
        from .. import runner
        from ..config import Config

        cfg = Config.from_toml(config_toml)
        ck = d / CHECKPOINT_FILE
        if fresh:
            ck.unlink(missing_ok=True)
        elif ck.is_file() and hasattr(runner, "resume"):
            from ..errors import CheckpointError

            try:
                runner.resume(d, config=cfg)
            except CheckpointError as err:
                rec["resume_error"] = str(err)
                ck.replace(d / f"{CHECKPOINT_FILE}.unusable")
            else:
                rec.update(status="done", error=None, resumed=True)
        if "status" not in rec:
            # starting over: whatever an earlier attempt left goes (the run refuses a
            # directory that holds a run)
            from ..io.rundir import clear_run

            clear_run(d)
            runner.execute(cfg, d)
            rec.update(status="done", error=None)
    except KeyboardInterrupt as err:  # RunInterrupted too: picklable record, not a failure
        rec.update(status="interrupted", error=f"{type(err).__name__}: {err}".strip())
    except Exception as err:  # noqa: BLE001 - recorded, never re-raised
        tb = traceback.format_exc()
        try:
            from ..io.files import write_text_atomic

            if not (d / ERROR_FILE).is_file():  # the runner's report (ends with the traceback)
                write_text_atomic(d / ERROR_FILE, tb)
        except OSError:
            pass
        rec.update(status="failed", error=f"{type(err).__name__}: {err}".strip(), traceback=tb)
    rec["seconds"] = time.perf_counter() - t0
    return rec


def warm(config_toml: str, collisions: int = 200) -> dict[str, Any]:
    """Compile (or load from the cache) everything a run of this config uses: a short
    simulation with the standard measurements attached. Returns where the worker's Numba
    cache is and how long it took."""
    with _no_distributed_dask():
        return _warm(config_toml, collisions)


def _warm(config_toml: str, collisions: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    from ..config import Config
    from ..simulation import Simulation

    cfg = Config.from_toml(config_toml)
    sim = Simulation(cfg)
    try:
        from ..measure import attach_standard
    except ImportError:
        meas = None
    else:
        meas = attach_standard(sim, cfg)
    sim.run(collisions=collisions)
    if meas is not None and hasattr(meas, "summary"):
        try:
            meas.summary()
        except Exception:  # noqa: BLE001 - too short to measure anything; compiled anyway
            pass
    return {"seconds": time.perf_counter() - t0, **cache_info()}


def cache_info() -> dict[str, Any]:
    """This worker's Numba cache directory (``""``: numba's default, next to the sources)."""
    import numba.core.config as nconfig

    return {
        "cache_dir": getattr(nconfig, "CACHE_DIR", ""),
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def watch_parent(parent_pid: int, interval: float = 1.0) -> None:
    """Pool initializer: end this worker within ``interval`` seconds once the sweep process
    that started it is gone (killed with SIGKILL, say), instead of lingering idle forever
    (a spawned worker holds both ends of its task pipe, so it never sees the pipe close)."""

    def loop() -> None:
        while True:
            time.sleep(interval)
            if os.getppid() != parent_pid:
                os._exit(3)

    threading.Thread(target=loop, name="granflow-sweep-parent", daemon=True).start()
