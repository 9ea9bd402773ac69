"""Atomic file writes: write to a temporary file in the same directory, flush, fsync, then
rename over the target, so a reader (or a crash) never sees a half-written file."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: depth of the :func:`uninterruptible` sections the (main) thread is in, and the
#: interrupt deferred to the end of the outermost one
_CRITICAL = [0]
_DEFERRED: list[BaseException] = []


@contextmanager
def uninterruptible() -> Iterator[None]:
    """A section a signal handler must not raise into (HDF5 writing through a Python file
    object, as xarray's in-memory netCDF does: an exception inside its callbacks leaves
    the library in a mess). :func:`interrupt` raises there at the end of the section."""
    _CRITICAL[0] += 1
    try:
        yield
    except BaseException:
        _CRITICAL[0] -= 1
        if not _CRITICAL[0]:
            _DEFERRED.clear()  # the section's own error goes on; no stale interrupt stays
        raise
    _CRITICAL[0] -= 1
    if not _CRITICAL[0] and _DEFERRED:
        err = _DEFERRED[0]
        _DEFERRED.clear()
        raise err


def interrupt(err: BaseException) -> None:
    """Raise ``err`` (from a signal handler) now, or at the end of the
    :func:`uninterruptible` section the program is in."""
    if _CRITICAL[0]:
        if not _DEFERRED:
            _DEFERRED.append(err)
        return
    raise err


def _write_all(fd: int, data: bytes | memoryview) -> None:
    """Write all of ``data`` to the file descriptor ``fd`` (``os.write`` may write less)."""
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _fsync_dir(directory: Path) -> None:
    """Make a rename in ``directory`` durable (best effort: not every system can)."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path.

    A write that fails (a full disk: ``ENOSPC``) removes its temporary file and raises
    ``OSError`` naming ``path``, with the errno kept; the file that was at ``path`` is left
    as it was."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
    except BaseException as err:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(err, OSError) and err.filename is None and err.errno is not None:
            raise OSError(err.errno, f"cannot write {p}: {err.strerror}") from err
        raise
    _fsync_dir(p.parent)
    return p


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_text_atomic(d / "a.txt", "hello").read_text()
    'hello'
    """
    return write_bytes_atomic(path, text.encode())


def jsonable(x: Any) -> Any:
    """``x`` with numpy scalars as Python numbers, tuples as lists and NaN/inf as None:
    what ``json.dumps`` writes as standard JSON.

    >>> import numpy as np
    >>> jsonable({"a": np.float64(1.5), "b": (1, float("nan"))})
    {'a': 1.5, 'b': [1, None]}
    """
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if hasattr(x, "item"):  # numpy scalar
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_json_atomic(path: str | Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as indented JSON atomically (numpy scalars converted, NaN/inf as null)."""
    return write_text_atomic(path, json.dumps(jsonable(data), indent=2) + "\n")


def check_writable(directory: str | Path) -> Path:
    """Create ``directory`` if needed and check a file can be written there, before any
    work starts. Raises ``OSError`` with the path in the message."""
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".granflow-write-test.", dir=d)
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        raise OSError(f"output directory {str(d)!r} is not writable: {err.strerror}") from None
    return d
