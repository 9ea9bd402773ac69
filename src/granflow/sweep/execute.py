"""Running a sweep on an executor: local processes (default) or Dask distributed.

Layout of the output directory ``DIR``::

    DIR/sweep.json        the sweep (axes, base) and every point's key, values and status
    DIR/sweep.log         one line per event (session start, run, done, failed), appended
    DIR/sweep.nc          the gathered results (see granflow.sweep.gather)
    DIR/<key>/            one run: config.toml, summary.json (written last: "done"),
                          profiles.nc, ..., or error.txt (the traceback of a failure)
    DIR/.numba_cache/     the workers' shared Numba cache, unless NUMBA_CACHE_DIR is set

A run's key is the sha256 of its whole resolved config as canonical TOML (every field,
defaults and ``output`` settings included), truncated to 16 hex digits: change anything, or
use a granflow whose config gained a field, and it is a different run.

A run's status is read from its files: ``done`` if ``summary.json`` exists, ``failed`` if
``error.txt`` does, ``pending`` otherwise. So a sweep killed at any moment and started again
skips what is done and runs the rest; failures are rerun only with ``retry_failed``.

Numba compiles once per sweep, not per task: the workers get ``NUMBA_CACHE_DIR`` (the
user's, or ``DIR/.numba_cache``) in their environment before they import granflow, and one
warm-up task fills the cache before the points are dispatched. Workers of an existing Dask
cluster (``tcp://...``) were started by their deployment: give them ``NUMBA_CACHE_DIR`` on
a shared file system there (each worker still compiles at most once, not once per task).
With a remote cluster, ``DIR`` must be on a file system the workers share.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import datetime as _dt
import logging
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import SweepTerminated
from ..io import rundir as RD
from ..io.files import check_writable, write_json_atomic, write_text_atomic
from . import worker as W
from .layout import (
    CACHE_SUBDIR,
    LOCK_FILE,
    SWEEP_JSON,
    SWEEP_LOG,
    SWEEP_NC,
    last_line,
    run_status,
)

if TYPE_CHECKING:  # the sweep's description, which runs a sweep through this module
    from .spec import Sweep, SweepPoint

log = logging.getLogger("granflow.sweep")


@dataclass
class SweepProgress:
    """What a progress callback receives: counts over the whole sweep (``done`` includes
    runs done before this session, ``skipped`` of them), and the event that triggered the
    call (``"start"``, ``"submit"``, ``"done"``, ``"failed"``, ``"tick"``, ``"end"``) with its
    point and a message."""

    total: int
    done: int
    running: int
    failed: int
    pending: int
    skipped: int
    elapsed: float
    event: str = "tick"
    point: SweepPoint | None = None
    message: str = ""
    executor: str = ""


@dataclass
class SweepResult:
    """What :meth:`Sweep.run` returns."""

    out: Path
    total: int
    done: int
    failed: int
    pending: int
    ran: int
    skipped: int
    wall_seconds: float
    executor: str
    failures: dict[str, str] = field(default_factory=dict)  # key -> error line
    dataset_path: Path | None = None

    @property
    def ok(self) -> bool:
        return self.failed == 0 and self.pending == 0


# --------------------------------------------------------------------------- backends
class _Backend:
    description = ""

    def window(self, queued: int) -> int:
        raise NotImplementedError

    def submit(self, fn: Callable[..., Any], *args: Any, key: str = "") -> Any:
        raise NotImplementedError

    def wait(self, futures: list[Any], timeout: float) -> list[Any]:
        raise NotImplementedError

    def running(self, inflight: dict[Any, SweepPoint]) -> int:
        return len(inflight)

    def close(self, cancel: bool = False) -> None:
        pass


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class _LocalBackend(_Backend):
    """A ProcessPoolExecutor of ``workers`` fresh (spawned) processes; at most ``workers``
    runs are in flight, so "running" is exact and an interrupt loses little."""

    def __init__(self, workers: int | None, pool: cf.Executor | None = None) -> None:
        self.workers = workers or _cpu_count()
        self._own = pool is None
        self.pool: cf.Executor = pool if pool is not None else self._new_pool()
        kind = "local processes" if self._own else type(self.pool).__name__
        self.description = f"{kind} ({self.workers} workers)"

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        # spawn: a fresh interpreter that imports granflow after NUMBA_CACHE_DIR is set
        return cf.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=W.watch_parent,
            initargs=(os.getpid(),),
        )

    def window(self, queued: int) -> int:
        return self.workers

    def submit(self, fn, *args, key=""):
        try:
            return self.pool.submit(fn, *args)
        except cf.BrokenExecutor:
            if not self._own:
                raise
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = self._new_pool()
            return self.pool.submit(fn, *args)

    def wait(self, futures, timeout):
        done, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return list(done)

    def prestart(self) -> None:
        """Start every worker now (the pool spawns them on demand), so they import granflow
        while the first one warms the cache."""
        if self._own:
            self._probes = [self.pool.submit(W.cache_info) for _ in range(self.workers - 1)]

    #: on an interrupt, seconds a worker gets after SIGTERM to write its last checkpoint
    #: (the runner's clean stop) before it is killed
    grace = 10.0

    def close(self, cancel=False):
        if not self._own:
            return
        procs = list(getattr(self.pool, "_processes", {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        # every result is in (or, on an interrupt, not wanted): don't wait long for idle
        # workers to wind down; runs cut short get SIGTERM (a last checkpoint), then SIGKILL
        _join_all(procs, 2.0 if cancel else 0.3)
        for p in procs:
            with contextlib.suppress(Exception):
                if p.is_alive():
                    p.terminate()
        _join_all(procs, self.grace if cancel else 2.0)
        for p in procs:
            with contextlib.suppress(Exception):
                if p.is_alive():
                    p.kill()
                    p.join(timeout=2.0)


def _join_all(procs: list[Any], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=max(0.0, deadline - time.monotonic()))


class _DaskBackend(_Backend):
    """A ``distributed.Client``: every pending run is submitted at once (so an adaptive
    cluster sees the whole queue); "running" is what the scheduler has on its workers."""

    def __init__(self, target: Any, workers: int | None) -> None:
        try:
            import distributed
        except ImportError as err:
            raise RuntimeError(
                "the Dask executor needs dask[distributed]: pip install 'granflow[dask]'"
            ) from err
        self._distributed = distributed
        self.cluster = None
        self._own_client = True
        if isinstance(target, distributed.Client):
            self.client = target
            self._own_client = False
            self.description = f"dask ({target.scheduler.address})"
        elif target in ("dask", "local", "dask-local"):
            n = workers or _cpu_count()
            self.cluster = distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self.client = distributed.Client(self.cluster)
            self.description = f"dask LocalCluster ({n} worker processes)"
        elif isinstance(target, str | os.PathLike) and str(target).endswith(".json"):
            self.client = distributed.Client(scheduler_file=str(target))
            self.description = f"dask ({self.client.scheduler.address})"
        else:
            self.client = distributed.Client(str(target))
            self.description = f"dask ({target})"
        self._proc_time = 0.0
        self._proc_count = 0

    def window(self, queued: int) -> int:
        return 1 << 60

    def submit(self, fn, *args, key=""):
        return self.client.submit(
            fn,
            *args,
            pure=False,
            retries=0,
            key=f"{getattr(fn, '__name__', 'task')}-{key}-{time.monotonic_ns()}",
        )

    def wait(self, futures, timeout):
        try:
            res = self._distributed.wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return [f for f in futures if f.done()]
        return list(res.done)

    def running(self, inflight):
        now = time.monotonic()
        if now - self._proc_time >= 1.0:
            self._proc_time = now
            try:
                keys = {f.key for f in inflight}
                proc = self.client.processing()
                self._proc_count = sum(1 for ks in proc.values() for k in ks if k in keys)
            except Exception:  # noqa: BLE001 - a display number only
                self._proc_count = min(len(inflight), sum(self.client.nthreads().values()))
        return min(self._proc_count, len(inflight))

    def worker_cache_dirs(self) -> dict[str, str]:
        try:
            info = self.client.run(W.cache_info)
        except Exception:  # noqa: BLE001
            return {}
        return {w: i.get("cache_dir", "") for w, i in info.items()}

    def close(self, cancel=False):
        if self._own_client:
            with contextlib.suppress(Exception):
                self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def _backend(executor: Any, workers: int | None) -> _Backend:
    if executor is None or executor == "local":
        return _LocalBackend(workers)
    if isinstance(executor, cf.ThreadPoolExecutor):
        raise ValueError(
            "a ThreadPoolExecutor cannot run a sweep (runs hold the GIL); use processes"
        )
    if isinstance(executor, cf.Executor):
        n = workers or getattr(executor, "_max_workers", None) or _cpu_count()
        return _LocalBackend(n, pool=executor)
    if isinstance(executor, str) and not (
        executor in ("dask", "local", "dask-local")
        or "://" in executor
        or executor.endswith(".json")
    ):
        raise ValueError(
            f"executor = {executor!r}: use 'local', 'dask', a scheduler address "
            "'tcp://HOST:PORT' or a scheduler file '*.json'"
        )
    return _DaskBackend(executor, workers)


# --------------------------------------------------------------------------- helpers
@contextlib.contextmanager
def _environ(**env: str) -> Iterator[None]:
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM/SIGHUP raise :class:`SweepTerminated` while the sweep runs, where they have
    their default action (an ignored SIGHUP, as under ``nohup``, stays ignored)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise SweepTerminated(signal.Signals(signum).name)

    old = {}
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is None:
            continue
        with contextlib.suppress(ValueError, OSError):
            if signal.getsignal(sig) is signal.SIG_DFL:
                old[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


@contextlib.contextmanager
def _lock(out: Path) -> Iterator[None]:
    """One sweep at a time in a directory (released by the OS if the process dies)."""
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    with open(out / LOCK_FILE, "w") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise RuntimeError(f"another sweep is running in {str(out)!r}") from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class _Log:
    def __init__(self, path: Path) -> None:
        self.f = open(path, "a", buffering=1)

    def __call__(self, event: str, text: str = "") -> None:
        stamp = _dt.datetime.now().isoformat(timespec="milliseconds")
        self.f.write(f"{stamp} {event} {text}".rstrip() + "\n")
        self.f.flush()

    def close(self) -> None:
        self.f.close()


def _write_sweep_json(
    out: Path,
    sweep: Sweep,
    points: list[SweepPoint],
    status: dict[str, str],
    errors: dict[str, str],
    executor: str,
) -> None:
    write_json_atomic(
        out / SWEEP_JSON,
        {
            "format": "granflow-sweep-1",
            **sweep.describe(),
            "executor": executor,
            "updated": _dt.datetime.now().isoformat(timespec="seconds"),
            "counts": dict(collections.Counter(status.values())),
            "points": [
                {
                    "key": p.key,
                    "index": list(p.index),
                    "params": p.params,
                    "status": status[p.key],
                    **({"error": errors[p.key]} if p.key in errors else {}),
                }
                for p in points
            ],
        },
    )


def _prepare_dirs(out: Path, points: list[SweepPoint]) -> None:
    """Every run's directory with its config.toml, so a sweep can be read before it has
    run (best effort: a run whose directory cannot be written fails when it runs)."""
    for p in points:
        d = out / p.key
        cfg = d / RD.CONFIG
        text = p.toml
        with contextlib.suppress(OSError):
            if not cfg.is_file() or cfg.read_text() != text:
                write_text_atomic(cfg, text)


# --------------------------------------------------------------------------- the loop
def run_sweep(
    sweep: Sweep,
    out: str | Path,
    executor: Any = "local",
    workers: int | None = None,
    retry_failed: bool = False,
    progress: Callable[[SweepProgress], None] | None = None,
    gather: bool = True,
    cache_dir: str | Path | None = None,
) -> SweepResult:
    """Run every point of ``sweep`` that is not done into ``out``; see the module doc.

    A failed run is recorded (``<key>/error.txt``, ``sweep.json``) and the sweep goes on; a
    worker process that dies takes only the runs it had in flight with it. ``gather``
    writes ``out/sweep.nc`` at the end. Ctrl-C stops the workers and re-raises
    ``KeyboardInterrupt``; the runs it cut short are pending, not failed.
    """
    t0 = time.perf_counter()
    out = check_writable(out)
    points = sweep.points()
    with _lock(out):
        status = {p.key: run_status(out / p.key) for p in points}
        errors: dict[str, str] = {}
        for p in points:
            if status[p.key] == "failed":
                errors[p.key] = last_line(out / p.key / RD.ERROR)
        _prepare_dirs(out, points)
        todo = [
            p
            for p in points
            if status[p.key] == "pending" or (retry_failed and status[p.key] == "failed")
        ]
        skipped = sum(1 for v in status.values() if v == "done")
        logf = _Log(out / SWEEP_LOG)
        desc = "local processes" if executor in (None, "local") else str(executor)

        def report(
            event: str, point: SweepPoint | None = None, message: str = "", running: int = 0
        ) -> None:
            if progress is None:
                return
            c = collections.Counter(status.values())
            progress(
                SweepProgress(
                    len(points),
                    c["done"],
                    running,
                    c["failed"],
                    c["pending"] + c["running"] - running,
                    skipped,
                    time.perf_counter() - t0,
                    event,
                    point,
                    message,
                    desc,
                )
            )

        logf(
            "session",
            f"{len(points)} points: {skipped} done, {len(todo)} to run, "
            f"{sum(1 for v in status.values() if v == 'failed')} failed"
            f"{' (retrying them)' if retry_failed else ''}",
        )
        _write_sweep_json(out, sweep, points, status, errors, desc)
        ran = 0
        try:
            if todo:
                cache = str(cache_dir or os.environ.get("NUMBA_CACHE_DIR") or (out / CACHE_SUBDIR))
                Path(cache).mkdir(parents=True, exist_ok=True)
                with _environ(NUMBA_CACHE_DIR=cache), _sigterm_as_interrupt():
                    backend = _backend(executor, workers)
                    desc = backend.description
                    logf("executor", f"{desc}; NUMBA_CACHE_DIR={cache}")
                    report("start", message=desc)
                    try:
                        ran = _dispatch(
                            backend, out, sweep, points, todo, status, errors, logf, report, desc
                        )
                    except BaseException:
                        backend.close(cancel=True)
                        raise
                    else:
                        backend.close()
        except KeyboardInterrupt:
            for k, v in status.items():
                if v == "running":
                    status[k] = "pending"
            logf("interrupted")
            _write_sweep_json(out, sweep, points, status, errors, desc)
            logf.close()
            raise
        _write_sweep_json(out, sweep, points, status, errors, desc)
        c = collections.Counter(status.values())
        logf(
            "end",
            f"{c['done']} done, {c['failed']} failed, {c['pending']} pending "
            f"({time.perf_counter() - t0:.1f} s)",
        )
        logf.close()
    ds_path = None
    if gather:
        from .gather import gather as _gather

        try:
            _gather(out, write=True)
        except Exception as err:  # noqa: BLE001 - the runs are safe; gather() can be redone
            with contextlib.suppress(OSError), open(out / SWEEP_LOG, "a") as f:
                f.write(
                    f"{_dt.datetime.now().isoformat(timespec='milliseconds')} "
                    f"gather-failed {type(err).__name__}: {err}\n"
                )
            report("end", message=f"gathering {SWEEP_NC} failed: {type(err).__name__}: {err}")
        else:
            ds_path = out / SWEEP_NC
            report("end")
    else:
        report("end")
    return SweepResult(
        out,
        len(points),
        c["done"],
        c["failed"],
        c["pending"],
        ran,
        skipped,
        time.perf_counter() - t0,
        desc,
        {k: errors.get(k, "") for k, v in status.items() if v == "failed"},
        ds_path,
    )


def _dispatch(
    backend: _Backend,
    out: Path,
    sweep: Sweep,
    points: list[SweepPoint],
    todo: list[SweepPoint],
    status: dict[str, str],
    errors: dict[str, str],
    logf: _Log,
    report: Callable[..., None],
    desc: str,
) -> int:
    # warm the shared cache once, on one worker, for each kind of system in the sweep
    kinds: dict[str, SweepPoint] = {}
    for p in todo:
        kinds.setdefault(p.config.system.kind, p)
    for n, p in enumerate(kinds.values()):
        try:
            fut = backend.submit(W.warm, p.toml, key="warm")
            if n == 0 and isinstance(backend, _LocalBackend):
                backend.prestart()
            info = fut.result()
            logf(
                "warm",
                f"{p.config.system.kind}: {info['seconds']:.1f} s on "
                f"{info['host']}:{info['pid']} (cache {info['cache_dir'] or 'default'})",
            )
        except cf.BrokenExecutor as err:
            logf("warm-failed", f"{type(err).__name__}: {err}")
            raise RuntimeError(
                "the sweep's first worker process died before running anything. If Sweep.run "
                'is called from a script, put the call under `if __name__ == "__main__":` '
                "(worker processes are spawned and import the main module)"
            ) from err
        except Exception as err:  # noqa: BLE001 - the runs themselves will report it
            logf("warm-failed", f"{type(err).__name__}: {err}")
    if isinstance(backend, _DaskBackend):
        dirs = set(backend.worker_cache_dirs().values())
        if len(dirs) > 1 or "" in dirs:
            logf(
                "warning",
                f"the Dask workers' NUMBA_CACHE_DIR differ or are unset ({dirs}); "
                "each worker compiles once",
            )
    retrying = {p.key for p in todo if status[p.key] == "failed"}
    queue = collections.deque(todo)
    inflight: dict[Any, SweepPoint] = {}
    last_json = time.monotonic()
    ran = 0
    while queue or inflight:
        while queue and len(inflight) < backend.window(len(queue)):
            p = queue.popleft()
            status[p.key] = "running"
            errors.pop(p.key, None)
            fresh = p.key in retrying
            retrying.discard(p.key)
            inflight[backend.submit(W.run_point, p.toml, str(out / p.key), fresh, key=p.key)] = p
            logf("run", f"{p.key} {p.label}{' (fresh)' if fresh else ''}")
            report("submit", p, running=backend.running(inflight))
        finished = backend.wait(list(inflight), timeout=0.5)
        for fut in finished:
            p = inflight.pop(fut)
            rec = _result(fut)
            ran += 1
            if rec["status"] == "done":
                status[p.key] = "done"
                how = " resumed from its checkpoint" if rec.get("resumed") else ""
                if rec.get("resume_error"):
                    how = f" from the start (checkpoint unusable: {rec['resume_error']})"
                logf(
                    "done",
                    f"{p.key} {rec.get('seconds', 0):.2f} s "
                    f"{rec.get('host', '')}:{rec.get('pid', '')}{how}",
                )
                report(
                    "done", p, f"{rec.get('seconds', 0):.1f} s", running=backend.running(inflight)
                )
            elif rec["status"] == "interrupted":  # a signal to that worker: go on later
                status[p.key] = "pending"
                logf("interrupted", f"{p.key} {rec.get('error') or ''}")
                queue.append(p)
                ran -= 1
            else:
                status[p.key] = "failed"
                errors[p.key] = rec.get("error") or "unknown error"
                if rec.get("traceback") and run_status(out / p.key) != "failed":
                    write_text_atomic(out / p.key / RD.ERROR, rec["traceback"])
                logf("failed", f"{p.key} {errors[p.key]}")
                report("failed", p, errors[p.key], running=backend.running(inflight))
            del fut
        if not finished:
            report("tick", running=backend.running(inflight))
        if time.monotonic() - last_json >= 2.0:
            _write_sweep_json(out, sweep, points, status, errors, desc)
            last_json = time.monotonic()
    return ran


def _result(fut: Any) -> dict[str, Any]:
    """The worker's record, or a failure record for an exception of the executor (a worker
    process that died, a Dask ``KilledWorker``, ...)."""
    try:
        rec = fut.result()
    except KeyboardInterrupt:
        return {"status": "interrupted"}
    except BaseException as err:  # noqa: BLE001
        import traceback

        tb = "".join(traceback.format_exception(err))
        msg = f"{type(err).__name__}: {err}".strip()
        if isinstance(err, cf.BrokenExecutor):
            msg = (
                "the worker process died while this run was in flight (killed, out of "
                f"memory, or crashed): {msg}"
            )
        return {"status": "failed", "error": msg, "traceback": tb}
    if not isinstance(rec, dict) or "status" not in rec:
        return {"status": "failed", "error": f"unexpected worker result {rec!r}"}
    return rec


def find_point(sweep: Sweep, key: str) -> SweepPoint | None:
    for p in sweep.points():
        if p.key == key:
            return p
    return None


__all__ = ["SweepProgress", "SweepResult", "find_point", "run_sweep"]
