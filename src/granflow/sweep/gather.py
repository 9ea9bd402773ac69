"""Gather a sweep's runs into one xarray Dataset, ``DIR/sweep.nc``.

Dimensions: the sweep axes, in the order of the sweep file (``seed`` too if it is swept),
with the resolved values as coordinates (attribute ``field``: the dotted config field).
Variables:

- ``run`` (the run's key, i.e. its directory), ``status`` (done / failed / pending) and
  ``error`` (a failed run's error line, ``""`` otherwise);
- every scalar of the runs' ``summary.json`` (nested tables flattened with ``_``; numbers as
  float64, or int64 when every run has them; strings as strings, ``""`` when missing;
  missing numbers are NaN);
- when the runs wrote ``profiles.nc``: its variables, on the sweep axes plus their own
  dimensions, all runs on a common grid (the union of their ``y`` values; NaN where a run
  has no strip). A profile variable whose name is taken by a summary scalar gets the
  prefix ``profile_``.

Attributes: the sweep's name, its base config (TOML) and axes (JSON).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..io import rundir as RD
from ..io.rundir import PROFILES_NC
from .layout import SWEEP_JSON, SWEEP_NC, last_line, run_status

PROFILES_FILE = PROFILES_NC


def load_meta(out: str | Path) -> dict[str, Any]:
    p = Path(out) / SWEEP_JSON
    if not p.is_file():
        raise FileNotFoundError(
            f"{str(p)!r} does not exist: {str(out)!r} is not a sweep "
            "directory (run 'granflow sweep' first)"
        )
    return json.loads(p.read_text())


def gather(out: str | Path, write: bool = True, profiles: bool = True):
    """The sweep in ``out`` as an :class:`xarray.Dataset` (see the module doc); ``write``
    also saves it to ``out/sweep.nc`` (h5netcdf engine, atomically)."""
    import xarray as xr

    out = Path(out)
    meta = load_meta(out)
    axes = meta["axes"]
    dims = [a["name"] for a in axes]
    shape = tuple(len(a["values"]) for a in axes)
    coords = {
        a["name"]: xr.Variable(a["name"], _coord_values(a["values"]), {"field": a["field"]})
        for a in axes
    }
    points = meta["points"]

    keys = np.full(shape, "", dtype=object)
    stat = np.full(shape, "pending", dtype=object)
    errs = np.full(shape, "", dtype=object)
    summaries: list[tuple[tuple[int, ...], dict[str, Any]]] = []
    prof: list[tuple[tuple[int, ...], Any]] = []
    for pt in points:
        idx = tuple(pt["index"])
        d = out / pt["key"]
        keys[idx] = pt["key"]
        stat[idx] = run_status(d)
        if stat[idx] == "failed":
            errs[idx] = last_line(d / RD.ERROR)
        if stat[idx] == "done":
            try:
                summaries.append((idx, _flatten(json.loads((d / RD.SUMMARY).read_text()))))
            except (OSError, ValueError):
                stat[idx] = "failed"
                continue
            if profiles and (d / PROFILES_FILE).is_file():
                prof.append((idx, _open_profiles(d / PROFILES_FILE)))

    data_vars: dict[str, Any] = {
        "run": (dims, keys.astype(str), {"long_name": "run directory (hash of its config)"}),
        "status": (dims, stat.astype(str), {"long_name": "done / failed / pending"}),
        "error": (
            dims,
            errs.astype(str),
            {"long_name": "a failed run's error (last line of its error.txt)"},
        ),
    }
    for name, arr in _summary_arrays(summaries, shape).items():
        if name in dims:  # e.g. seed: drop it if it is the coordinate, else keep it aside
            coord = np.broadcast_to(
                coords[name].values.reshape([-1 if d == name else 1 for d in dims]), shape
            )
            done = stat == "done"
            a, c = arr[done], coord[done]
            if a.dtype.kind in "iuf" and c.dtype.kind in "iuf":
                a, c = a.astype(float), c.astype(float)
            if a.dtype.kind == c.dtype.kind and np.array_equal(a, c):
                continue
            name = f"summary_{name}"
        data_vars[name] = (dims, arr)
    ds = xr.Dataset(data_vars, coords=coords)
    if prof:
        ds = _add_profiles(ds, dims, shape, prof)
    ds.attrs.update(
        {
            "title": f"granflow sweep {meta.get('name') or ''}".strip(),
            "sweep_name": meta.get("name") or "",
            "sweep_axes": json.dumps(axes),
            "base_config": _toml(meta.get("base", {})),
            "n_runs": len(points),
            "n_done": int(np.sum(stat == "done")),
            "n_failed": int(np.sum(stat == "failed")),
        }
    )
    if meta.get("description"):
        ds.attrs["description"] = meta["description"]
    if write:
        _write_nc(ds, out / SWEEP_NC)
    return ds


def open_sweep(path: str | Path):
    """A sweep's dataset: gathered from a sweep directory, or read from a ``sweep.nc``."""
    import xarray as xr

    p = Path(path)
    if p.is_dir() and (p / SWEEP_JSON).is_file():
        return gather(p, write=False)
    nc = p / SWEEP_NC if p.is_dir() else p
    if nc.is_file():
        return xr.load_dataset(nc, engine="h5netcdf")
    raise FileNotFoundError(f"{str(p)!r} has neither {SWEEP_JSON} nor {SWEEP_NC}")


# --------------------------------------------------------------------------- helpers
def _coord_values(values: list[Any]) -> np.ndarray:
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=str)
    if all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    return np.array(values, dtype=float)


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "_"))
        else:
            out[name] = v
    return out


def _summary_arrays(
    summaries: list[tuple[tuple[int, ...], dict[str, Any]]], shape: tuple[int, ...]
) -> dict[str, np.ndarray]:
    order: dict[str, None] = {}
    for _, s in summaries:
        for k in s:
            order.setdefault(k, None)
    arrays: dict[str, np.ndarray] = {}
    n = len(summaries)
    for k in order:
        vals = [(idx, s.get(k)) for idx, s in summaries]
        present = [v for _, v in vals if v is not None]
        if not present:
            arrays[k] = np.full(shape, np.nan)
        elif all(isinstance(v, str) for v in present):
            a = np.full(shape, "", dtype=object)
            for idx, v in vals:
                if v is not None:
                    a[idx] = v
            arrays[k] = a.astype(str)
        elif all(isinstance(v, int | float) for v in present):
            ints = all(isinstance(v, int) and not isinstance(v, bool) for v in present)
            if ints and len(present) == n == math.prod(shape):
                a = np.zeros(shape, dtype=np.int64)
            else:
                a = np.full(shape, np.nan)
            for idx, v in vals:
                if v is not None:
                    a[idx] = v
            arrays[k] = a
        # lists and mixed types are not scalars: left to the run's own files
    return arrays


_HIDDEN_ATTRS = {
    "DIMENSION_LIST",
    "REFERENCE_LIST",
    "CLASS",
    "NAME",
    "_Netcdf4Dimid",
    "_Netcdf4Coordinates",
    "_FillValue",
    "_nc3_strict",
}
_PHONY = b"This is a netCDF dimension but not a netCDF variable"


def read_netcdf_fast(path: Path):
    """A flat netCDF4 file of numeric variables, read with h5py directly (several times
    faster than xarray + h5netcdf for files of ~100 small variables); ``None`` if the file
    uses anything else (groups, packing, strings), for the caller to read it with xarray."""
    import h5py
    import xarray as xr

    variables: dict[str, Any] = {}
    with h5py.File(path, "r") as h:
        for name, obj in h.items():
            if not isinstance(obj, h5py.Dataset):
                return None
            a = obj.attrs
            if "scale_factor" in a or "add_offset" in a or obj.dtype.kind not in "iuf":
                return None
            if bytes(np.asarray(a.get("NAME", b"")).tobytes()).startswith(_PHONY):
                continue  # a dimension without a variable
            if "DIMENSION_LIST" in a:
                dims = tuple(h[refs[0]].name.lstrip("/") for refs in a["DIMENSION_LIST"])
            elif a.get("CLASS") == b"DIMENSION_SCALE":
                dims = (name,)
            elif obj.ndim == 0:
                dims = ()
            else:
                return None
            data = obj[()]
            fill = a.get("_FillValue")
            if fill is not None and data.dtype.kind == "f":
                fv = np.asarray(fill).ravel()[0]
                if not np.isnan(fv):
                    data = np.where(data == fv, np.nan, data)
            attrs = {
                k: (v.decode() if isinstance(v, bytes) else v)
                for k, v in a.items()
                if k not in _HIDDEN_ATTRS
            }
            variables[name] = (dims, data, attrs)
    coords = {n: v for n, v in variables.items() if v[0] == (n,)}
    return xr.Dataset({n: v for n, v in variables.items() if n not in coords}, coords=coords)


def _open_profiles(path: Path):
    import xarray as xr

    try:
        ds = read_netcdf_fast(path)
    except (OSError, KeyError, ValueError, TypeError):
        ds = None
    if ds is None:
        with xr.open_dataset(path, engine="h5netcdf") as f:
            ds = f.load()
    ds = ds.reset_coords()  # non-index coordinates become variables
    for name in list(ds.data_vars):
        if not np.issubdtype(ds[name].dtype, np.number) and ds[name].dtype != bool:
            ds = ds.drop_vars(name)
    ds.attrs = {}
    for d in ds.dims:
        if d in ds.indexes and np.issubdtype(ds[d].dtype, np.floating):
            ds = ds.assign_coords({d: np.round(ds[d].values, 9)})
    return ds


def _add_profiles(ds, dims: list[str], shape: tuple[int, ...], prof: list[tuple[Any, Any]]):
    import xarray as xr

    runs = [p for _, p in prof]
    pdims: dict[str, None] = {}
    for r in runs:
        for d in r.dims:
            pdims.setdefault(d, None)
    # a common grid: the union of each dimension's coordinate values, unless that union is
    # much longer than any one run (e.g. run-specific sample times): then by position
    by_position: set[str] = set()
    for d in pdims:
        if not all(d in r.indexes for r in runs):
            by_position.add(d)
            continue
        union = np.unique(np.concatenate([r[d].values for r in runs]))
        if len(union) > 4 * max(r.sizes[d] for r in runs):
            by_position.add(d)
    fixed = []
    for r in runs:
        for d in by_position:
            if d in r.dims:
                if d in r.indexes:  # keep the run's own values as a variable
                    r = r.assign({f"{d}_values": (d, r[d].values)}).drop_vars(d)
                r = r.assign_coords({d: np.arange(r.sizes[d])})
        fixed.append(r)
    aligned = xr.align(*fixed, join="outer", fill_value=np.nan)
    names: dict[str, None] = {}
    for r in aligned:
        for v in r.data_vars:
            names.setdefault(v, None)
    grid = {d: aligned[0][d] for d in pdims if d not in by_position}
    sizes = {d: max(r.sizes.get(d, 0) for r in aligned) for d in pdims}
    new: dict[str, Any] = {}
    rename_dim = {d: (f"profile_{d}" if d in dims or d in ds.data_vars else d) for d in pdims}
    for v in names:
        ref = next(r[v] for r in aligned if v in r.data_vars)
        vshape = tuple(sizes[d] for d in ref.dims)
        arr = np.full(shape + vshape, np.nan)
        for (idx, _), r in zip(prof, aligned, strict=True):
            if v in r.data_vars:
                arr[idx] = r[v].transpose(*ref.dims).values
        name = f"profile_{v}" if (v in ds.variables or v in dims) else v
        new[name] = xr.Variable(
            tuple(dims) + tuple(rename_dim[d] for d in ref.dims), arr, dict(ref.attrs)
        )
    coords = {
        rename_dim[d]: xr.Variable(rename_dim[d], c.values, dict(c.attrs)) for d, c in grid.items()
    }
    return ds.assign_coords(coords).assign(new)


def _toml(d: dict[str, Any]) -> str:
    import tomli_w

    try:
        return tomli_w.dumps(d)
    except Exception:  # noqa: BLE001
        return json.dumps(d)


def _write_nc(ds, path: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="h5netcdf")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
