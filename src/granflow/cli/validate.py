"""``granflow validate [--quick]``: run the validation suite and print measured against
reference, with standard errors; exit code 1 if any check fails."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import typer

from . import app


def _fmt(x: float, digits: int = 5) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if x == 0:
        return "0"
    a = abs(x)
    if a >= 1e5 or a < 1e-3:
        return f"{x:.{min(digits, 4) - 1}e}"
    return f"{x:.{digits}g}"


def _digits(r) -> int:
    """Enough significant digits to resolve the error bar or the tolerance."""
    scale = max(
        [s for s in (r.stderr, r.allowance) if s is not None and math.isfinite(s) and s > 0]
        or [0.0]
    )
    mag = max(
        abs(r.reference) if math.isfinite(r.reference) else 0.0,
        abs(r.value) if math.isfinite(r.value) else 0.0,
    )
    if scale <= 0 or mag <= 0:
        return 5
    return int(min(12, max(4, math.ceil(math.log10(mag / scale)) + 2)))


def _value(r) -> str:
    v = _fmt(r.value, _digits(r))
    if r.stderr is not None and math.isfinite(r.stderr) and r.stderr > 0:
        v += f" ± {_fmt(r.stderr, 2)}"
    return v


_STYLE = {"pass": "green", "fail": "bold red", "skip": "yellow"}


@app.command()
def validate(
    quick: bool = typer.Option(False, "--quick", help="the bounded suite CI runs (< ~2 min)"),
    only: list[str] = typer.Option(
        [],
        "--only",
        "-k",
        help="run only checks whose key or group contains this (repeatable), e.g. -k Z -k wall",
    ),
    list_checks: bool = typer.Option(False, "--list", help="list the checks and exit"),
    json_out: Path | None = typer.Option(None, "--json", help="also write the results here"),
    notes: bool = typer.Option(True, "--notes/--no-notes", help="print each check's note"),
) -> None:
    """Check granflow's physics against published references: hard-disk equation of state
    and Enskog collision frequency, Maxwell distribution, equipartition, Haff's law and the
    rough-disk cooling theory, a disk dropped on the floor, steady chute balances, and
    numerical health (overlap, energy, determinism). Prints measured +- standard error
    against reference; exits 1 if any check fails."""
    from rich.console import Console
    from rich.table import Table

    from ..validate import run_checks, select

    console = Console(width=max(132, Console().width))
    if list_checks:
        for c in select(only):
            typer.echo(f"{c.key:20s} {c.group}")
        return
    mode = "quick" if quick else "full"
    n_sel = len(select(only))
    if n_sel == 0:
        typer.echo(f"error: no check matches {only}", err=True)
        raise typer.Exit(2)
    console.print(f"[bold]granflow validate[/bold] ({mode} suite, {n_sel} checks)")
    t0 = time.perf_counter()

    def progress(r) -> None:
        console.print(
            f"  [{_STYLE[r.status]}]{r.status:4s}[/] {r.name}  ({r.seconds:.1f} s)", highlight=False
        )

    results = run_checks(quick=quick, only=only, on_result=progress)
    elapsed = time.perf_counter() - t0

    table = Table(title=f"granflow validate: {mode} suite", show_lines=False, header_style="bold")
    for col, kw in (
        ("check", {}),
        ("reference", {"justify": "right"}),
        ("source", {}),
        ("granflow ± s.e.", {"justify": "right"}),
        ("tolerance", {}),
        ("result", {"justify": "center"}),
        ("N", {"justify": "right"}),
        ("size-sens.", {"justify": "center"}),
    ):
        table.add_column(col, **kw)
    group = None
    for r in results:
        if r.group != group:
            group = r.group
            table.add_section()
        table.add_row(
            r.name,
            _fmt(r.reference, _digits(r)),
            r.source,
            _value(r),
            r.tolerance,
            f"[{_STYLE[r.status]}]{r.status.upper()}[/]",
            str(r.n_particles),
            "yes" if r.size_sensitive else "",
        )
    console.print(table)
    if notes:
        console.print("[bold]notes[/bold]")
        for r in results:
            parts = ([f"allowance: {r.basis}"] if r.basis else []) + ([r.note] if r.note else [])
            if parts:
                console.print(f"  {r.name}: " + "; ".join(parts), highlight=False)
    sens = sorted({f"{r.name} (N={r.n_particles})" for r in results if r.size_sensitive})
    if sens:
        console.print("[bold]system-size sensitive[/bold]: " + "; ".join(sens), highlight=False)
    n_fail = sum(r.status == "fail" for r in results)
    n_skip = sum(r.status == "skip" for r in results)
    n_pass = sum(r.status == "pass" for r in results)
    console.print(
        f"[bold]{n_pass} passed, {n_fail} failed, {n_skip} skipped[/bold] in {elapsed:.1f} s"
    )
    if json_out is not None:
        json_out.write_text(json.dumps([r.to_dict() for r in results], indent=1, default=str))
    if n_fail:
        raise typer.Exit(1)
