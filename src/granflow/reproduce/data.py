"""Reading the runs of a reproduction back: one :class:`Run` per run directory (its summary,
profiles, mean-velocity series and last frame), seeds combined into one :class:`Profile`
per case, and profiles coarsened to wider strips.

Only the file contract of the measurement issue is used (``profiles.nc`` with coordinate ``y``
and ``<name>`` / ``<name>_err`` variables, ``summary.json``), so profiles written by
:mod:`granflow.measure` and by the stop-gap :mod:`granflow.reproduce.profiles` read the same.

Combining seeds: runs that ended in the same state (steady / accelerating / decelerating /
jammed / arrested / failed) form groups; the case's profile is the mean over the runs of the
largest flowing group that has profiles (if none flowed: the largest group with profiles).
Its standard error per strip is the larger of the propagated per-run errors,
``sqrt(sum err_i^2) / n``, and the seed-to-seed scatter, ``std / sqrt(n)`` (n >= 2).

Coarsening (:func:`coarsen`): strips merged into bins of ``width`` (default one diameter,
2 R, which averages over the layering of the disks): ``nu`` and ``n`` are means; the
particle-weighted means (u, v, omega) are weighted by ``n``; the temperatures combine by the
law of total variance; ``P`` is the mean, ``chi = P / T``; errors are propagated as if the
strips were independent.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io import rundir as RD

__all__ = ["Run", "Profile", "load_run", "combine", "coarsen", "FLOWING"]

FLOWING = ("steady", "accelerating", "decelerating", "undetermined", "unknown")
_MEANS = ("u", "v", "omega")
_TEMPS = ("Tuu", "Tvv", "Trot")


@dataclass
class Profile:
    """Depth profiles: ``y`` (strip centres, R) and arrays ``data[name]``, ``err[name]``."""

    y: np.ndarray
    data: dict[str, np.ndarray]
    err: dict[str, np.ndarray]
    width: float
    n_runs: int = 1
    seed_values: dict[str, np.ndarray] = field(default_factory=dict)
    weighting: str = "centre"  #: how the strip means weight the disks: "centre" or "area"

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def has(self, name: str) -> bool:
        return name in self.data

    def at(self, name: str, y0: float, y1: float) -> tuple[float, float]:
        """The n-weighted (nu and n: plain) mean of ``name`` over centres in [y0, y1) with
        its propagated error."""
        sel = (self.y >= y0) & (self.y < y1)
        x, e = self.data[name][sel], self.err[name][sel]
        if name in ("nu", "n", "P", "nu3d", "m3d", "chi"):
            w = np.ones_like(x)
        else:
            w = self.data["nu" if self.weighting == "area" else "n"][sel]
        good = np.isfinite(x) & (w > 0)
        if not good.any():
            return math.nan, math.nan
        w = w[good] / w[good].sum()
        ee = np.where(np.isfinite(e[good]), e[good], 0.0)
        return float(w @ x[good]), float(math.sqrt(float((w * w) @ (ee * ee))))


@dataclass
class Run:
    case: str
    seed: int
    path: Path
    summary: dict[str, Any]
    profile: Profile | None
    series: dict[str, np.ndarray] | None

    @property
    def state(self) -> str:
        return str(self.summary.get("state", "failed"))

    @property
    def verdict(self) -> str:
        v = self.summary.get("steady_state")
        if isinstance(v, dict):
            v = v.get("verdict")
        return str(v) if v is not None else "-"

    def frame(self):
        """The last state as a :class:`granflow.io.trajectory.Frame` (None if not saved)."""
        from ..io.trajectory import Frame

        p = self.path / "frame.npz"
        if p.is_file():
            z = np.load(p)
            n = len(z["radius"])
            return Frame(
                float(z["time"]),
                int(z["collisions"]),
                z["pos"],
                z["vel"],
                z["spin"],
                z["radius"],
                np.zeros(n, dtype=np.int64),
                float(z["lx"]),
                math.inf,
                (0.0, math.inf),
            )
        if (self.path / RD.CHECKPOINT).is_file():
            from ..plots.snapshot import load_frame

            return load_frame(self.path)
        return None


def _read_profile(path: Path) -> Profile | None:
    """Read ``profiles.nc``: with h5py directly (a netCDF-4 file is HDF5; ten times faster
    than xarray for these small files), else with xarray."""
    if not path.is_file():
        return None
    try:
        import h5py

        with h5py.File(path, "r") as f:
            y = np.asarray(f["y"][()], dtype=float)
            arrays = {
                k: np.asarray(f[k][()], dtype=float)
                for k in f.keys()
                if k != "y" and isinstance(f[k], h5py.Dataset) and f[k].shape == y.shape
            }
            width = f.attrs.get("strip_width")
            wt = f.attrs.get("weighting", "")
    except (OSError, KeyError, TypeError, ValueError):
        import xarray as xr

        with xr.open_dataset(path, engine="h5netcdf") as ds:
            y = np.asarray(ds["y"].values, dtype=float)
            arrays = {
                k: np.asarray(ds[k].values, dtype=float)
                for k in ds.data_vars
                if ds[k].dims == ("y",)
            }
            width = ds.attrs.get("strip_width")
            wt = ds.attrs.get("weighting", "")
    if isinstance(wt, bytes):
        wt = wt.decode()
    weighting = "area" if "area" in str(wt) else "centre"
    width = (
        float(np.ravel(width)[0])
        if width is not None
        else (float(y[1] - y[0]) if len(y) > 1 else 1.0)
    )
    data = {k: v for k, v in arrays.items() if not k.endswith("_err")}
    err = {k: arrays.get(f"{k}_err", np.full_like(v, np.nan)) for k, v in data.items()}
    return Profile(y, data, err, width, weighting=weighting)


def load_run(path: str | Path, case: str, seed: int) -> Run:
    p = Path(path)
    sp = p / RD.SUMMARY
    summary = json.loads(sp.read_text()) if sp.is_file() else {"state": "missing"}
    series = None
    if (p / "series.npz").is_file():
        z = np.load(p / "series.npz")
        series = {k: z[k] for k in z.files}
    _fill_verdict(summary, series)
    return Run(case, seed, p, summary, _read_profile(p / RD.PROFILES_NC), series)


def _fill_verdict(summary: dict[str, Any], series: dict[str, np.ndarray] | None) -> None:
    """Where the measurement's verdict is ``undetermined`` (its trend test needs more
    samples than a short window has), use the batch-means trend of the run's mean-velocity
    series over the averaging window (:func:`granflow.reproduce.steady.trend_verdict`),
    marked ``verdict_source = "series"``."""
    if summary.get("state") != "undetermined" or series is None:
        return
    from .steady import trend_verdict

    start = (summary.get("transient") or {}).get("collisions")
    if start is None:
        return
    w = series["collisions"] >= start
    tv = trend_verdict(series["time"][w], series["u"][w])
    if tv["verdict"] in ("steady", "accelerating", "decelerating"):
        summary["state"] = summary["steady_state"] = tv["verdict"]
        summary["verdict_source"] = "series"
        summary["series_trend"] = tv
        d = summary.setdefault("steady_state_detail", {})
        d["drift"] = tv["drift"]


def _pad(a: np.ndarray, n: int, fill: float) -> np.ndarray:
    return np.concatenate([a, np.full(n - len(a), fill)]) if len(a) < n else a[:n]


def group_runs(runs: list[Run]) -> tuple[str, list[Run]]:
    """The state and the runs whose profiles make the case's profile (see module doc)."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.state, []).append(r)
    with_prof = {k: [r for r in v if r.profile is not None] for k, v in groups.items()}
    # a flowing group first (the paper's findings are about flows; the report lists every
    # seed's state), then the largest
    cands = [(k in FLOWING, len(v), k) for k, v in with_prof.items() if v]
    if not cands:
        best = max(groups, key=lambda k: (len(groups[k]), k in FLOWING)) if groups else "missing"
        return best, []
    _, _, k = max(cands)
    return k, with_prof[k]


def combine(runs: list[Run]) -> Profile | None:
    """The mean profile of ``runs`` (all with profiles and the same strip width)."""
    profs = [r.profile for r in runs if r.profile is not None]
    if not profs:
        return None
    if len(profs) == 1:
        p = profs[0]
        return Profile(
            p.y,
            dict(p.data),
            dict(p.err),
            p.width,
            1,
            {k: v[None, :] for k, v in p.data.items()},
            p.weighting,
        )
    w = profs[0].width
    n = max(len(p.y) for p in profs)
    y = (np.arange(n) + 0.5) * w
    data, err, seeds = {}, {}, {}
    names = set.intersection(*(set(p.data) for p in profs))
    for name in names:
        fill = 0.0 if name in ("nu", "n", "P", "nu3d", "m3d") else np.nan
        stack = np.stack([_pad(p.data[name], n, fill) for p in profs])
        estack = np.stack([_pad(p.err[name], n, 0.0 if fill == 0.0 else np.nan) for p in profs])
        with np.errstate(invalid="ignore"), _quiet():
            m = np.nanmean(stack, axis=0)
            k = np.sum(np.isfinite(stack), axis=0)
            prop = np.sqrt(np.nansum(estack**2, axis=0)) / np.maximum(k, 1)
            scat = np.where(
                k >= 2, np.nanstd(stack, axis=0, ddof=1) / np.sqrt(np.maximum(k, 1)), np.nan
            )
        data[name] = m
        err[name] = np.fmax(prop, scat)
        seeds[name] = stack
    return Profile(y, data, err, w, len(profs), seeds, profs[0].weighting)


class _quiet:
    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)
        return self

    def __exit__(self, *exc):
        self._w.__exit__(*exc)


def coarsen(p: Profile, width: float = 2.0, inertia_factor: float = 0.5) -> Profile:
    """``p`` merged into bins of ``width`` starting at y = 0 (see the module docstring)."""
    m = max(1, int(round(width / p.width)))
    nb = int(math.ceil(len(p.y) / m))
    tot = nb * m

    def pad(a, fill=0.0):
        return _pad(np.asarray(a, dtype=float), tot, fill).reshape(nb, m)

    # the weight of a strip in a bin: its disk count (centre-weighted means) or its disk
    # area (area-weighted means, as granflow.measure's)
    n = np.nan_to_num(pad(p["nu"] if p.weighting == "area" else p["n"]))
    N = n.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"), _quiet():
        wts = np.where(N[:, None] > 0, n / N[:, None], 0.0)
        data: dict[str, np.ndarray] = {}
        err: dict[str, np.ndarray] = {}
        for name in ("nu", "n", "P", "nu3d", "m3d"):
            if p.has(name):
                data[name] = pad(p[name]).mean(axis=1)
                err[name] = np.sqrt((np.nan_to_num(pad(p.err[name])) ** 2).sum(axis=1)) / m
        for name in _MEANS:
            if p.has(name):
                x = np.nan_to_num(pad(p[name], np.nan))
                data[name] = np.where(N > 0, (wts * x).sum(axis=1), np.nan)
                e = np.nan_to_num(pad(p.err[name], np.nan))
                err[name] = np.where(N > 0, np.sqrt(((wts * e) ** 2).sum(axis=1)), np.nan)
        u = np.nan_to_num(pad(p["u"], np.nan))
        v = np.nan_to_num(pad(p["v"], np.nan)) if p.has("v") else np.zeros_like(u)
        om = np.nan_to_num(pad(p["omega"], np.nan)) if p.has("omega") else np.zeros_like(u)
        for name, mean, cm, k in (
            ("Tuu", u, "u", 1.0),
            ("Tvv", v, "v", 1.0),
            ("Trot", om, "omega", inertia_factor),
        ):
            if p.has(name) and cm in data:
                # law of total variance: within-strip part + spread of the strip means
                x = np.nan_to_num(pad(p[name], np.nan))
                c = np.nan_to_num(data[cm])[:, None]
                data[name] = np.where(N > 0, (wts * (x + k * (mean - c) ** 2)).sum(axis=1), np.nan)
                e = np.nan_to_num(pad(p.err[name], np.nan))
                err[name] = np.where(N > 0, np.sqrt(((wts * e) ** 2).sum(axis=1)), np.nan)
        if "Tuu" in data and "Tvv" in data:
            data["T"] = data["Tuu"] + data["Tvv"]
            e = np.nan_to_num(pad(p.err["T"], np.nan))
            err["T"] = np.where(N > 0, np.sqrt(((wts * e) ** 2).sum(axis=1)), np.nan)
        if "P" in data and "T" in data:
            data["chi"] = np.where(data["T"] > 0, data["P"] / data["T"], np.nan)
            err["chi"] = np.abs(data["chi"]) * np.sqrt(
                np.nan_to_num(err["P"] / data["P"]) ** 2 + np.nan_to_num(err["T"] / data["T"]) ** 2
            )
    y = (np.arange(nb) + 0.5) * m * p.width
    return Profile(y, data, err, m * p.width, p.n_runs, weighting=p.weighting)
