"""A sweep directory with made-up results (no simulation), for gather and flowmap tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from granflow.io.files import write_json_atomic
from granflow.sweep import Sweep
from granflow.sweep.execute import _prepare_dirs, _write_sweep_json


def fake_result(angle: float, eps: float, seed: int, rows: int = 10, velocity_key: bool = False):
    """A plausible summary and profile for a chute at ``angle`` with restitution ``eps``:
    low angles arrest, high angles accelerate, more so when eps is high."""
    drive = (angle - 22.0) / 10.0 - (0.7 - eps)
    u = max(0.0, 3.0 * drive) + 0.02 * seed
    if drive < 0:
        verdict, u = ("arrested" if seed == 1 else "decelerating"), 0.001 * seed
    elif drive < 0.8:
        verdict = "steady"
    else:
        verdict = "accelerating"
    ny = 4 * rows + seed  # ragged depths: the gather pads with NaN
    y = 0.25 * (np.arange(ny) + 0.5)
    nu = np.clip(0.7 - 0.012 * y * (1 + drive), 0, None)
    prof = {"y": y, "nu": nu, "u": u * (0.5 + y / y[-1])}
    summary = {
        "collisions": 1000 * seed,
        "time": angle * 0.1 + eps,
        "steady_state": verdict,
        "wall_seconds": 1.0,
        "seed": seed,
        "n_particles": 4 * rows,
        "nested": {"a": 1.5},
    }
    if velocity_key:
        summary["mean_velocity"] = u
    return summary, prof


def make_fake_sweep(
    out: Path,
    angles=(20, 25, 30, 35),
    eps=(0.5, 0.7, 0.9),
    seeds=(1, 2),
    profiles: bool = True,
    skip: int | None = None,
    velocity_key: bool = False,
    jam: int | None = None,
) -> Sweep:
    import xarray as xr

    sweep = Sweep(
        {"run": {"collisions": 1000}},
        {"system.angle": list(angles), "collisions.restitution": list(eps), "seed": list(seeds)},
        name="fake",
    )
    pts = sweep.points()
    _prepare_dirs(out, pts)
    status = {}
    for k, p in enumerate(pts):
        if skip is not None and k == skip:
            status[p.key] = "pending"
            continue
        if jam is not None and k == jam:
            (out / p.key / "error.txt").write_text(
                "Traceback (most recent call last):\n  ...\ngranflow.simulation."
                "SimulationError: the flow jammed at t = 34.2: 100.00% of the last 1000000 "
                "collisions were slower than engine.v_min\n"
            )
            status[p.key] = "failed"
            continue
        a, e, s = (p.params[f] for f in ("system.angle", "collisions.restitution", "seed"))
        summ, prof = fake_result(a, e, s, velocity_key=velocity_key)
        if profiles:
            ds = xr.Dataset(
                {
                    "nu": ("y", prof["nu"], {"units": "1"}),
                    "u": ("y", prof["u"], {"units": "sqrt(gR)"}),
                },
                coords={"y": prof["y"]},
            )
            ds.to_netcdf(out / p.key / "profiles.nc", engine="h5netcdf")
        write_json_atomic(out / p.key / "summary.json", summ)
        status[p.key] = "done"
    _write_sweep_json(out, sweep, pts, status, {}, "fake")
    return sweep
