"""The reproduction's runs read back and reduced, case by case: the state the seeds ended in,
the combined profile, and the handful of numbers the paper's findings are about.

Definitions used throughout (all on profiles coarsened to 2 R bins, ``[0, 2R)``, ``[2R, 4R)``
..., so that bin 0 holds the centres of the first layer of disks, those within a radius of
touching the floor; see :func:`granflow.reproduce.data.coarsen`):

* slip velocity ``u_slip`` = <u> of bin 0; maximum velocity ``u_max`` = the largest <u> of a
  bin with nu >= 0.05; ``slip_ratio = u_slip / u_max``;
* ``nu_max`` = the largest bin solid fraction, ``y_numax`` its bin centre; ``nu_wall`` = nu of
  bin 0; ``T_wall`` = T of bin 0;
* mean velocity ``u_mean`` = sum(n u) / sum(n) over the bins (particle-weighted);
  ``y_mass`` = the height of the centre of mass, sum(nu y) / sum(nu);
* ``bluntness`` = (u(y_90) - u(y_10)) / u_mean, with y_q the height below which a fraction q
  of the disks' area lies (smaller = blunter, more plug-like).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...io.rundir import SUMMARY
from ..data import FLOWING, Profile, Run, coarsen, combine, group_runs, load_run
from .cases import CASES, Case, run_name

__all__ = ["CaseResult", "Analysis", "metrics"]


def metrics(p2: Profile) -> dict[str, tuple[float, float]]:
    """The scalar measures of the module docstring, each ``(value, standard error)``, from a
    profile coarsened to 2 R bins."""
    nan = (math.nan, math.nan)
    out: dict[str, tuple[float, float]] = {}
    if p2 is None or not len(p2.y):
        return out
    nu, u, n, T = p2["nu"], p2["u"], p2["n"], p2["T"]
    enu, eu, eT = p2.err["nu"], p2.err["u"], p2.err["T"]
    out["u_slip"] = (float(u[0]), float(eu[0])) if np.isfinite(u[0]) else nan
    dense = (nu >= 0.05) & np.isfinite(u)
    if dense.any():
        i = int(np.nanargmax(np.where(dense, u, -np.inf)))
        out["u_max"] = (float(u[i]), float(eu[i]))
    else:
        out["u_max"] = nan
    us, um = out["u_slip"], out["u_max"]
    if np.isfinite(us[0]) and np.isfinite(um[0]) and um[0] != 0:
        r = us[0] / um[0]
        out["slip_ratio"] = (r, abs(r) * math.hypot(_rel(us), _rel(um)))
    else:
        out["slip_ratio"] = nan
    j = int(np.nanargmax(nu))
    out["nu_max"] = (float(nu[j]), float(enu[j]))
    out["y_numax"] = (float(p2.y[j]), p2.width / 2)
    out["nu_wall"] = (float(nu[0]), float(enu[0]))
    out["T_wall"] = (float(T[0]), float(eT[0])) if np.isfinite(T[0]) else nan
    out["T_second"] = (float(T[1]), float(eT[1])) if len(T) > 1 and np.isfinite(T[1]) else nan
    om, eom = p2["omega"], p2.err["omega"]
    out["omega_wall"] = (float(om[0]), float(eom[0])) if np.isfinite(om[0]) else nan
    if len(u) > 1 and np.isfinite(u[1]):
        g = (u[1] - u[0]) / p2.width
        out["shear_wall"] = (float(g), float(math.hypot(eu[0], eu[1]) / p2.width))
    else:
        out["shear_wall"] = nan
    w = np.where(np.isfinite(u) & (n > 0), n, 0.0)
    if w.sum() > 0:
        out["u_mean"] = (
            float((w @ np.nan_to_num(u)) / w.sum()),
            float(math.sqrt(((w / w.sum()) ** 2) @ np.nan_to_num(eu) ** 2)),
        )
    else:
        out["u_mean"] = nan
    out["y_mass"] = (float((nu @ p2.y) / nu.sum()), 0.0) if nu.sum() > 0 else nan
    cum = np.cumsum(nu) / nu.sum() if nu.sum() > 0 else None
    if cum is not None:
        edges = (np.arange(len(nu)) + 1.0) * p2.width
        y10, y90 = np.interp([0.1, 0.9], cum, edges)
        ok = np.isfinite(u)
        u10, u90 = np.interp([y10, y90], p2.y[ok], u[ok])
        um_ = out["u_mean"][0]
        out["bluntness"] = ((u90 - u10) / um_ if um_ else math.nan, 0.0)
        out["y_10"], out["y_90"] = (float(y10), 0.0), (float(y90), 0.0)
        out["depth95"] = (float(np.interp(0.95, cum, edges)), 0.0)
    # shear rates between neighbouring bins, for the plug
    return out


def _load_chi(d: Path) -> dict[str, Any]:
    """A shear/Couette chi(nu) run of :func:`granflow.reproduce.running.run_chi`."""
    import json

    out: dict[str, Any] = {"name": d.name, "state": "missing"}
    if (d / SUMMARY).is_file():
        out.update(json.loads((d / SUMMARY).read_text()))
    if (d / "chi.npz").is_file():
        z = np.load(d / "chi.npz")
        out["points"] = {k: z[k] for k in z.files}
    return out


def _rel(x: tuple[float, float]) -> float:
    return abs(x[1] / x[0]) if x[0] else math.inf


@dataclass
class CaseResult:
    case: Case
    runs: list[Run]
    state: str  # the state of the runs whose profiles were combined
    used: list[Run]
    profile: Profile | None  # fine (strip width of the measurement)
    p1: Profile | None  # 1 R bins (figures)
    p2: Profile | None  # 2 R bins (findings)
    m: dict[str, tuple[float, float]]
    seed_m: list[dict[str, tuple[float, float]]] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.case.name

    @property
    def ok(self) -> bool:
        return self.p2 is not None

    def states(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.runs:
            out[r.state] = out.get(r.state, 0) + 1
        return out

    def mixed(self) -> bool:
        return len(self.states()) > 1

    def value(self, key: str) -> float:
        return self.m.get(key, (math.nan, math.nan))[0]

    def error(self, key: str) -> float:
        return self.m.get(key, (math.nan, math.nan))[1]

    def seed_range(self, key: str) -> tuple[float, float]:
        v = [s[key][0] for s in self.seed_m if key in s and np.isfinite(s[key][0])]
        return (min(v), max(v)) if v else (math.nan, math.nan)

    def fmt(self, key: str, digits: int = 3) -> str:
        v, e = self.m.get(key, (math.nan, math.nan))
        if not np.isfinite(v):
            return "n/a"
        s = f"{v:.{digits}g}"
        if np.isfinite(e) and e > 0:
            s += f" ± {e:.2g}"
        lo, hi = self.seed_range(key)
        if len(self.seed_m) > 1 and np.isfinite(lo):
            s += f" (seeds {lo:.{digits}g}..{hi:.{digits}g})"
        return s


#: a flowing seed whose mean velocity is below this fraction of another seed's of the same
#: case ended in a different state (see :func:`_mark_arrested`)
ARRESTED_FRACTION = 1.0 / 3.0


def _mark_arrested(runs: list[Run], run_m: dict[int, dict[str, tuple[float, float]]]) -> None:
    """Seeds of one case can end in different states: at eps_w = 1 two of three 30 deg
    seeds crystallize into a dense block that hardly moves (u_mean ~3 against ~69, 10^4
    collisions per disk per unit time), which the jam watchdog does not catch (an elastic
    floor needs no velocity floor) and the trend test calls "steady". Averaging them with
    the seed that flows would describe neither. A run that counts as flowing but whose
    u_mean is below ``ARRESTED_FRACTION`` of the fastest seed's is relabelled
    ``arrested`` (in memory; its files are untouched), with a note saying why; an
    accelerating run never is (runs from different starts accelerate at different paces).
    ``run_m``: each run's :func:`metrics` (2 R bins), by ``id(run)``."""
    um: dict[int, float] = {}
    for r in runs:
        if r.state in FLOWING and id(r) in run_m:
            v = run_m[id(r)].get("u_mean", (math.nan, math.nan))[0]
            if np.isfinite(v):
                um[id(r)] = abs(v)
    if len(um) < 2:
        return
    top = max(um.values())
    for r in runs:
        v = um.get(id(r))
        # an accelerating run is not arrested, only slower (it started slower)
        if v is not None and v < ARRESTED_FRACTION * top and r.state != "accelerating":
            r.summary["state_before_comparison"] = r.state
            r.summary["state"] = "arrested"
            r.summary["error"] = (
                f"u_mean {v:.3g} vs {top:.3g} in another seed: a dense, almost static state"
            )


class Analysis:
    """All cases of a reproduction directory ``out`` (runs under ``out/runs``)."""

    def __init__(
        self,
        out: str | Path,
        runs: list[tuple[Case, int]] | None = None,
        chi: list[str] | None = None,
    ) -> None:
        self.out = Path(out)
        self.chi_runs = [_load_chi(self.out / "runs" / n) for n in (chi or [])]
        wanted = runs if runs is not None else [(c, s) for c in CASES for s in c.seeds]
        by_case: dict[str, list[Run]] = {}
        for c, s in wanted:
            d = self.out / "runs" / run_name(c, s)
            by_case.setdefault(c.name, []).append(load_run(d, c.name, s))
        self.cases: dict[str, CaseResult] = {}
        for c in CASES:
            if c.name not in by_case:
                continue
            rs = by_case[c.name]
            k = float(c.config(1).particles.inertia_factor)
            # each seed's measures (2 R bins), once: for telling outcomes apart and for
            # the seed ranges
            run_m = {
                id(r): metrics(coarsen(r.profile, 2.0, k)) for r in rs if r.profile is not None
            }
            _mark_arrested(rs, run_m)
            state, used = group_runs(rs)
            prof = combine(used)
            p1 = coarsen(prof, 1.0, k) if prof is not None else None
            p2 = coarsen(prof, 2.0, k) if prof is not None else None
            seed_m = [run_m[id(r)] for r in used]
            self.cases[c.name] = CaseResult(
                c, rs, state, used, prof, p1, p2, metrics(p2) if p2 is not None else {}, seed_m
            )

    def __getitem__(self, name: str) -> CaseResult:
        return self.cases[name]

    def get(self, name: str) -> CaseResult | None:
        return self.cases.get(name)

    def flowing(self, *names: str) -> CaseResult | None:
        """The first of ``names`` whose combined runs flowed (have profiles)."""
        for n in names:
            r = self.cases.get(n)
            if r is not None and r.ok and r.state in FLOWING:
                return r
        return None

    def all_runs(self) -> list[Run]:
        return [r for c in self.cases.values() for r in c.runs]

    def summary_rows(self) -> list[dict[str, Any]]:
        rows = []
        for c in self.cases.values():
            for r in c.runs:
                s = r.summary
                tr = s.get("transient", {}) or {}
                rows.append(
                    {
                        "run": run_name(c.case, r.seed),
                        "state": r.state,
                        "verdict": r.verdict,
                        "collisions": s.get("collisions"),
                        "averaged": s.get("averaged_collisions"),
                        "time": s.get("time"),
                        "averaged_time": s.get("averaged_time"),
                        "warmup_end": tr.get("collisions"),
                        "steady_at_start": tr.get("steady_at_start"),
                        "slip_ratio": s.get("slip_ratio"),
                        "max_nu": s.get("max_solid_fraction"),
                        "wall_seconds": s.get("wall_seconds"),
                        "error": s.get("error", ""),
                        "drift": (s.get("steady_state_detail") or {}).get("drift"),
                        "verdict_source": s.get("verdict_source", "measure"),
                    }
                )
        return rows
