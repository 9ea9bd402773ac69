"""Helpers shared by the commands: config loading with clean errors, progress display."""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from pathlib import Path

import typer

from ..config import Config, ConfigError
from ..simulation import Progress

#: The highest resolution (dots per inch) and frame rate the picture commands accept: a
#: 6-inch figure at 2400 dpi is already 14,400 pixels across; a GIF counts its frame
#: delays in hundredths of a second.
MAX_DPI = 2400
MAX_FPS = 100.0


def fail(message: str, code: int = 2) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def run_failed(err: BaseException, error_file: Path, since: float) -> None:
    """End ``granflow run``/``resume`` whose run raised ``err``: a signal exits 130 with
    where the checkpoint is, anything else 1 with the message, what to do, and the file
    holding the details (``error.txt``, with the traceback, if the run wrote one after
    ``since``, a ``time.time()``; a refusal writes none). Never a traceback here."""
    from ..io.rundir import read_status

    if isinstance(err, typer.Exit | SystemExit):
        raise err
    try:
        fresh = error_file.stat().st_mtime >= since - 1.0
    except OSError:
        fresh = False
    hint = read_status(error_file.parent).get("hint") if fresh else None
    more = f"\n  {hint}" if hint else ""
    if fresh:
        more += f"\n  (details in {error_file})"
    if isinstance(err, KeyboardInterrupt):
        typer.echo((str(err) or "interrupted") + more, err=True)
        raise typer.Exit(130) from None
    from ..simulation import SimulationError

    known = isinstance(err, SimulationError | OSError | ValueError)
    fail((str(err) if known else f"{type(err).__name__}: {err}") + more, code=1)


def load_config(path: Path | None) -> Config:
    """The config at ``path`` or the built-in defaults; exits with a clean message on error."""
    try:
        return Config.load(path) if path is not None else Config()
    except ConfigError as err:
        fail(str(err))
        raise  # unreachable


@contextmanager
def progress_display(label: str, quiet: bool = False):
    """Yield a progress callback: a rich bar on a terminal, plain lines otherwise."""
    if quiet:
        yield None
        return
    if sys.stderr.isatty():
        from rich.progress import BarColumn, TextColumn, TimeRemainingColumn
        from rich.progress import Progress as RichProgress

        with RichProgress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.fields[detail]}", markup=False),
            TextColumn("t={task.fields[t]:.1f}"),
            TextColumn("{task.fields[rate]:.3g} coll/s"),
            TimeRemainingColumn(),
            transient=False,
        ) as bar:
            task = bar.add_task(label, total=1.0, t=0.0, detail="", rate=0.0)

            def cb(p: Progress) -> None:
                # a phase's own progress; the transient (no known end) pulses
                f = p.phase_fraction if p.phase else p.fraction
                bar.update(
                    task,
                    description=f"{label} {p.phase}".strip(),
                    total=None if f is None else 1.0,
                    completed=f or 0.0,
                    t=p.time,
                    detail=progress_text(p),
                    rate=p.collisions_per_second,
                )

            yield cb
    else:
        last = [0.0, ""]

        def cb(p: Progress) -> None:
            now = time.monotonic()
            if now - last[0] >= 5.0 or p.phase != last[1] or p.fraction >= 1.0:
                last[0], last[1] = now, p.phase
                rate = f"  {p.collisions_per_second:.3g} coll/s" if p.phase != "writing" else ""
                typer.echo(
                    f"{label}: {progress_text(p)}  t={p.time:.2f}  "
                    f"collisions={p.collisions:,d}{rate}",
                    err=True,
                )

        yield cb


def progress_text(p: Progress) -> str:
    """The progress of ``p`` for people: the phase's own (``"averaging: 40.0% of 2,000,000
    collisions"``) when a measurement drives the run, else the share done."""
    return p.detail if p.phase and p.detail else f"{100 * p.fraction:5.1f}%"
