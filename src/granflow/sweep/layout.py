"""A sweep directory: its file names, and the state of each run in it.

``OUT/sweep.json`` (the sweep and its points), ``OUT/sweep.log`` (one line per event),
``OUT/sweep.nc`` (the gathered results), ``OUT/.sweep.lock`` (held while a sweep runs into
OUT), ``OUT/.numba_cache`` (the workers' compiled kernels) and one run directory per point,
``OUT/<key>/``, laid out as :mod:`granflow.io.rundir` says. Both the runner
(:mod:`.execute`) and the gatherer (:mod:`.gather`) read this module, not each other.
"""

from __future__ import annotations

from pathlib import Path

from ..io import rundir as RD

__all__ = [
    "CACHE_SUBDIR",
    "LOCK_FILE",
    "SWEEP_JSON",
    "SWEEP_LOG",
    "SWEEP_NC",
    "last_line",
    "run_status",
]

SWEEP_JSON = "sweep.json"
SWEEP_LOG = "sweep.log"
SWEEP_NC = "sweep.nc"
CACHE_SUBDIR = ".numba_cache"
LOCK_FILE = ".sweep.lock"


def run_status(run_dir: str | Path) -> str:
    """``done``, ``failed`` or ``pending``, from the files in a run's directory (a run
    whose ``status.json`` says interrupted is pending, whatever its ``error.txt`` says)."""
    d = Path(run_dir)
    if (d / RD.SUMMARY).is_file():
        return "done"
    if (d / RD.ERROR).is_file() and RD.read_status(d).get("state") != "interrupted":
        return "failed"
    return "pending"


def last_line(path: Path) -> str:
    """The last non-blank line of a text file (``""`` if none or unreadable)."""
    try:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    except OSError:
        return ""
    return lines[-1].strip() if lines else ""
