"""``granflow reproduce campbell1985 --out DIR [--quick] [--jobs N]``: run every case of a
paper's figures and write the figures and a report comparing its findings."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import typer

from . import app
from .common import fail


@app.command()
def reproduce(
    paper: str = typer.Argument(..., help="the paper: campbell1985"),
    out: Path = typer.Option(
        Path("reproduce-campbell1985"),
        "--out",
        "-o",
        help="output directory (runs, figures, report.md, report.html)",
    ),
    quick: bool = typer.Option(
        False,
        "--quick",
        help="fewer collisions and seeds, same code "
        "path (under a minute); the numbers are not converged",
    ),
    jobs: int | None = typer.Option(
        None, "--jobs", "-j", help="worker processes (default: the number of cores)"
    ),
    scale: float | None = typer.Option(
        None, "--scale", hidden=True, help="fraction of the full run's collisions"
    ),
    seeds: int | None = typer.Option(None, "--seeds", hidden=True, help="seeds per case"),
) -> None:
    """Reproduce a paper: every case of its figures (in parallel), the figures as PNG and SVG,
    and DIR/report.md + report.html with each finding, granflow's number and a verdict."""
    from ..reproduce import PAPERS
    from ..reproduce import reproduce as run

    if paper not in PAPERS:
        fail(f"unknown paper {paper!r}: choose one of {', '.join(PAPERS)}")
    if jobs is not None and jobs < 1:
        fail(f"--jobs {jobs}: must be >= 1")
    env = os.environ.get("GRANFLOW_REPRODUCE_SCALE")
    if scale is None and env:
        try:
            scale = float(env)
        except ValueError:
            fail(f"GRANFLOW_REPRODUCE_SCALE={env!r}: not a number")
    if scale is not None and not 0 < scale <= 1:
        fail(f"--scale {scale}: must be in (0, 1]")
    try:
        run(
            paper,
            out,
            quick=quick,
            jobs=jobs,
            scale=scale,
            seeds=seeds,
            echo=lambda s: typer.echo(s, err=False),
            command="granflow " + " ".join(sys.argv[1:]),
        )
    except OSError as err:
        fail(str(err), code=1)
