"""Run a paper's reproduction: every run in parallel over local processes, then the figures,
the findings and the report.

Layout of the output directory ``DIR``::

    DIR/report.md, DIR/report.html   the report
    DIR/results.json                 findings, per-run summaries, timing (machine-readable)
    DIR/figures/<fig>.png, .svg      the figures
    DIR/runs/<case>.s<seed>/         one run: config.toml, summary.json, profiles.nc,
                                     series.npz, frame.npz (granflow.reproduce.running)

A run whose ``summary.json`` exists and whose ``config.toml`` is the one asked for is reused,
so an interrupted reproduction continues where it stopped. The runs are independent
processes (spawned, each importing granflow after ``NUMBA_CACHE_DIR`` is set, so numba
compiles at most once per worker), the longest first.

The parallel execution uses :mod:`concurrent.futures` directly rather than
:mod:`granflow.sweep`: a sweep is a product of axes over one base config, run by
``runner.execute``, while the reproduction is a list of unrelated configs, each run with the
reproduction's own warm-up/averaging protocol.
"""

from __future__ import annotations

import concurrent.futures as cf
import datetime as _dt
import json
import multiprocessing
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..config import Config
from ..io import rundir as RD
from ..io.files import check_writable, write_json_atomic, write_text_atomic

__all__ = ["reproduce", "PAPERS", "QUICK_SCALE"]

PAPERS = ("campbell1985",)
QUICK_SCALE = 0.02  #: --quick: the fraction of the full run's collisions
QUICK_SEEDS = 2  #: --quick: seeds per case


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def _git() -> str:
    try:
        here = Path(__file__).resolve().parent
        r = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        return r.stdout.strip() or "unknown commit"
    except (OSError, subprocess.SubprocessError):
        return "unknown commit"


def _cost(cfg) -> float:
    """Relative cost, for running the longest runs first (fast dilute flows cost more
    events per collision)."""
    c = float(cfg.run.collisions or 0)
    return c * (8.0 if cfg.system.angle >= 40 else 1.0)


def _has_rheology() -> bool:
    try:
        from ..measure.rheology import fig4_chi_points  # noqa: F401
    except ImportError:
        return False
    return True


def _measurer() -> str:
    try:
        from ..measure import attach_standard  # noqa: F401
    except ImportError:
        return (
            "granflow.reproduce.profiles, a stop-gap implementing the profile contract of "
            "issue 3 (granflow.measure could not be imported)"
        )
    return (
        "granflow.measure (attach_standard: depth profiles with area-weighted strip "
        "means, Flyvbjerg-Petersen/Jonsson errors, its MSER + trend steady-state "
        "detector), after the reproduction's minimum warm-up"
    )


def reproduce(
    paper: str,
    out: str | Path,
    quick: bool = False,
    jobs: int | None = None,
    scale: float | None = None,
    seeds: int | None = None,
    echo: Callable[[str], None] = print,
    command: str = "",
) -> dict[str, Any]:
    """Reproduce ``paper`` into ``out`` (see the module docstring). ``quick`` shortens every
    run to :data:`QUICK_SCALE` of its collisions and keeps :data:`QUICK_SEEDS` seeds per case;
    ``scale``/``seeds`` override both. Returns the contents of ``results.json``."""
    if paper not in PAPERS:
        raise ValueError(f"unknown paper {paper!r}: choose one of {', '.join(PAPERS)}")
    from .campbell1985 import cases as C
    from .campbell1985.analysis import Analysis
    from .campbell1985.figures import make_figures
    from .campbell1985.findings import evaluate
    from .campbell1985.report import render
    from .html import page
    from .running import run_chi, run_one

    t0 = time.perf_counter()
    out = check_writable(out)
    if scale is None:
        scale = QUICK_SCALE if quick else 1.0
    if seeds is None and quick:
        seeds = QUICK_SEEDS
    mode = "full" if scale == 1.0 and not seeds else ("quick" if quick else "reduced")
    runs = C.run_configs(scale=scale, seeds=seeds)
    jobs = jobs or _cpus()
    todo: list[tuple[float, str, Callable[..., dict[str, Any]], tuple[Any, ...]]] = []
    reused = 0
    for c, s, text in runs:
        cfg = Config.from_toml(text)
        d = out / "runs" / C.run_name(c, s)
        done = (
            (d / RD.SUMMARY).is_file()
            and (d / RD.CONFIG).is_file()
            and (d / RD.CONFIG).read_text() == text
        )
        if done:
            reused += 1
        else:
            todo.append((_cost(cfg), C.run_name(c, s), run_one, (text, str(d))))
    chi = C.chi_tasks(scale) if _has_rheology() else []
    for name, kind, value, tr, av in chi:
        d = out / "runs" / name
        sp = d / RD.SUMMARY
        if sp.is_file():
            old = json.loads(sp.read_text())
            if (
                old.get("state") == "ok"
                and old.get("transient") == tr
                and old.get("averaged") == av
            ):
                reused += 1
                continue
        todo.append((3.0 * (tr + av), name, run_chi, (kind, value, tr, av, str(d))))
    todo.sort(key=lambda t: -t[0])
    echo(
        f"reproduce {paper}: {len(runs) + len(chi)} runs ({reused} reused), {jobs} workers, "
        f"scale {scale:g} -> {out}"
    )
    cache = os.environ.get("NUMBA_CACHE_DIR") or str(out / ".numba_cache")
    os.environ["NUMBA_CACHE_DIR"] = cache
    Path(cache).mkdir(parents=True, exist_ok=True)
    t_run = time.perf_counter()
    cpu = 0.0
    if todo:
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx) as pool:
            futs = {pool.submit(fn, *args): name for _, name, fn, args in todo}
            k = 0
            try:
                for fut in cf.as_completed(futs):
                    k += 1
                    name = futs[fut]
                    try:
                        res = fut.result()
                    except Exception as err:  # noqa: BLE001 - a dead worker
                        res = {"state": "failed", "error": f"{type(err).__name__}: {err}"}
                    cpu += float(res.get("wall_seconds") or 0.0)
                    echo(
                        f"  [{k}/{len(todo)}] {name}: {res.get('state')} "
                        f"({res.get('collisions', 0):,d} collisions, "
                        f"{float(res.get('wall_seconds') or 0):.1f} s)"
                        + (f" {res.get('error', '')[:100]}" if res.get("error") else "")
                    )
            except KeyboardInterrupt:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    run_seconds = time.perf_counter() - t_run
    all_cpu = 0.0  # worker-seconds of every run of the reproduction, reused ones included
    for sp in (out / "runs").glob(f"*/{RD.SUMMARY}"):
        try:
            all_cpu += float(json.loads(sp.read_text()).get("wall_seconds") or 0.0)
        except (OSError, ValueError):
            pass
    t_post = time.perf_counter()
    wanted = [(c, s) for c, s, _ in runs]
    an = Analysis(out, wanted, chi=[name for name, *_ in chi])
    figs = make_figures(an, out / "figures", jobs=jobs)
    findings = evaluate(an)
    post = time.perf_counter() - t_post
    import granflow

    meta = {
        "command": command
        or f"granflow reproduce {paper} --out {out}" + (" --quick" if quick else ""),
        "mode": mode,
        "scale": scale,
        "n_runs": len(runs),
        "jobs": jobs,
        "cpus": _cpus(),
        "version": granflow.__version__,
        "git": _git(),
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "wall_seconds": time.perf_counter() - t0,
        "run_seconds": run_seconds,
        "cpu_seconds": cpu,
        "all_run_seconds": all_cpu,
        "post_seconds": post,
        "reused": reused,
        "measurer": _measurer(),
        "limitations": _limitations(),
    }
    text = render(an, findings, figs, meta)
    # the report's own rendering time is negligible; keep the total honest anyway
    meta["wall_seconds"] = time.perf_counter() - t0
    text = render(an, findings, figs, meta)
    write_text_atomic(out / "report.md", text)
    write_text_atomic(out / "report.html", page(text, "granflow: Campbell & Brennen (1985)"))
    results = {
        "meta": meta,
        "findings": [f.__dict__ for f in findings],
        "figures": {
            k: {kk: vv for kk, vv in v.items() if kk != "traceback"} for k, v in figs.items()
        },
        "runs": an.summary_rows(),
    }
    write_json_atomic(out / "results.json", results)
    bad = [k for k, v in figs.items() if v.get("error")]
    echo(
        f"report: {out / 'report.md'} ({len(findings)} findings; "
        f"{sum(f.verdict == 'agrees' for f in findings)} agree); "
        f"wall time {meta['wall_seconds']:.0f} s" + (f"; figures failed: {bad}" if bad else "")
    )
    return json.loads(json.dumps(results, default=str))


def _limitations() -> list[str]:
    return [
        "Jenkins & Savage (1983), Kanatani (1979) and Ogawa et al. (1980) equations of state: "
        "not drawn in Fig. 4 (their formulas could not be verified; granflow.theory raises "
        "NotImplementedError).",
        "Fig. 11's theory profiles (Savage 1982, Ogawa et al. 1980): a later issue.",
        "Figs. 9 and 10's experimental data (Augenstein & Hogg 1978; Ridgway & Rupp 1970) are "
        "not in the reference material: granflow's profiles are shown alone.",
        "nu_m is derived (sliding double rows), not Campbell's thesis value.",
        "Errors of the coarsened (1 R, 2 R) profiles are propagated from the strips' as if "
        "the strips were independent; across seeds the larger of the propagated error and "
        "the seed scatter is used.",
    ]
