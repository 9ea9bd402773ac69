"""Gathering runs into one dataset, and the flow map drawn from it (made-up results)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from granflow.cli import app
from granflow.plots.flowmap import FlowmapError, flowmap_data, plot_flowmap, run_verdicts
from granflow.sweep import gather

from .fake import fake_result, make_fake_sweep


def test_gather_dims_variables_and_padding(tmp_path):
    sweep = make_fake_sweep(tmp_path, angles=(20, 30), skip=1)
    ds = gather(tmp_path)
    assert ds["status"].dims == ("angle", "restitution", "seed")
    assert ds.sizes["angle"] == 2 and ds.sizes["restitution"] == 3 and ds.sizes["seed"] == 2
    assert ds["angle"].attrs["field"] == "system.angle"
    assert list(ds["seed"].values) == [1, 2]
    # the point that did not run is pending, NaN / "" in the variables
    pending = sweep.points()[1]
    sel = dict(zip(ds["status"].dims, pending.index, strict=True))
    assert ds["status"][sel] == "pending"
    assert np.isnan(ds["collisions"][sel]) and ds["steady_state"][sel] == ""
    # summary scalars; nested tables flattened; the seed is the coordinate, not a variable
    p = sweep.points()[0]
    summ, prof = fake_result(20.0, 0.5, 1)
    first = dict(zip(ds["status"].dims, p.index, strict=True))
    assert ds["collisions"][first] == summ["collisions"]
    assert ds["nested_a"][first] == 1.5 and "seed" not in ds.data_vars
    assert str(ds["run"][first].values) == p.key
    # profiles on a common y grid: seed 2 has one strip more than seed 1, padded with NaN
    assert ds["nu"].dims == ("angle", "restitution", "seed", "y")
    assert ds.sizes["y"] == 42
    np.testing.assert_array_equal(ds["nu"][first].values[:41], prof["nu"])
    assert np.isnan(ds["nu"][first].values[41])
    assert ds["u"].attrs["units"] == "sqrt(gR)"
    # the fast netCDF reader reads a run's file as xarray does
    from granflow.sweep.gather import read_netcdf_fast

    f = tmp_path / p.key / "profiles.nc"
    xr.testing.assert_identical(read_netcdf_fast(f), xr.load_dataset(f, engine="h5netcdf"))
    # written to sweep.nc with h5netcdf, read back the same
    back = xr.load_dataset(tmp_path / "sweep.nc", engine="h5netcdf")
    xr.testing.assert_identical(back.drop_attrs(), ds.drop_attrs())


def test_flowmap_verdicts_and_pooling(tmp_path):
    make_fake_sweep(tmp_path, angles=(20, 30, 40), eps=(0.5, 0.9), seeds=(1, 2, 3))
    ds = gather(tmp_path, write=False)
    v = run_verdicts(ds)
    # at 20 deg, eps 0.5 the made-up runs all but stop: "arrested" whatever the summary says
    assert set(v.sel(angle=20.0, restitution=0.5).values) == {"arrested"}
    data = flowmap_data(ds)
    assert data.attrs["x"] == "angle" and data.attrs["y"] == "restitution"
    assert data["verdict"].dims == ("restitution", "angle")
    assert data["verdict"].sel(angle=40.0, restitution=0.9) == "accelerating"
    assert data["verdict"].sel(angle=30.0, restitution=0.5) == "steady"
    assert (data["n_runs"] == 3).all() and (data["agreement"] == 1).all()
    assert data["mean_velocity"].sel(angle=40.0, restitution=0.9) > 1
    assert np.isfinite(data["holdup"]).all()
    # a run the engine stopped because the flow jammed is arrested too
    make_fake_sweep(tmp_path / "j", angles=(40,), eps=(0.9,), seeds=(1, 2, 3), jam=0)
    dj = gather(tmp_path / "j", write=False)
    assert "flow jammed" in str(dj["error"].values.ravel()[0])
    assert list(run_verdicts(dj).values.ravel()) == ["arrested", "accelerating", "accelerating"]
    # a verdict missing from the summaries is "unknown" (unless the flow is arrested)
    ds2 = ds.drop_vars("steady_state")
    d2 = flowmap_data(ds2)
    assert d2["verdict"].sel(angle=40.0, restitution=0.9) == "unknown"
    assert d2["verdict"].sel(angle=20.0, restitution=0.5) == "arrested"


def test_flowmap_axes_selection(tmp_path):
    make_fake_sweep(tmp_path, angles=(20, 30), eps=(0.5, 0.9), seeds=(1, 2))
    ds = gather(tmp_path, write=False)
    d = flowmap_data(ds, x="restitution", y=None, at={"angle": 30})
    assert d["verdict"].dims == ("angle", "restitution") or d.attrs["x"] == "restitution"
    with pytest.raises(FlowmapError, match="no axis 'depth'"):
        flowmap_data(ds, x="depth")
    with pytest.raises(FlowmapError, match="also varies restitution"):
        flowmap_data(ds, x="angle", y="seed")
    with pytest.raises(FlowmapError, match="not on the axis"):
        flowmap_data(ds, at={"angle": 25})


def test_flowmap_figure_and_cli(tmp_path):
    # velocity from the summaries, holdup from the config (N m / L): no profiles
    make_fake_sweep(
        tmp_path, angles=(20, 40), eps=(0.5, 0.9), seeds=(1,), profiles=False, velocity_key=True
    )
    res = CliRunner().invoke(app, ["flowmap", str(tmp_path), "--out", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "m.png").stat().st_size > 10_000
    assert (tmp_path / "m.svg").read_text().lstrip().startswith("<?xml")
    assert "accelerating" in res.output and "restitution / angle" in res.output
    assert "summary 'mean_velocity'" in res.output and "config: N m / L" in res.output
    _, data = plot_flowmap(gather(tmp_path, write=False))  # no file without out
    np.testing.assert_allclose(data["holdup"], 40 / 10.0)
    res = CliRunner().invoke(app, ["flowmap", str(tmp_path), "--x", "nope"])
    assert res.exit_code == 2 and "no axis 'nope'" in res.output
