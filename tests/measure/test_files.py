"""The files of a measured run (the contract other tools rely on) and ``granflow plot``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from granflow import Config, Simulation
from granflow import runner as R
from granflow.cli import app
from granflow.measure import DATASET_FIELDS, attach_standard
from granflow.simulation import SimulationError

REQUIRED = [
    "nu",
    "u",
    "v",
    "omega",
    "T",
    "Tuu",
    "Tvv",
    "Tuv",
    "Trot",
    "n",
    "P",
    "chi",
    "nu3d",
    "m3d",
    "dissipation",
] + [f"sigma_{c}{p}" for c in ("xx", "xy", "yy") for p in ("", "_kin", "_col")]


def _cfg(**measure) -> Config:
    return Config(
        system={"length": 10.5, "angle": 25.0},
        run={"collisions": 150_000},
        measure={"max_transient_collisions": 150_000, **measure},
        output={"checkpoint": False},
    )


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    summary = R.execute(_cfg(), out)
    return out, summary


def test_summary_has_the_headline_numbers(run_dir):
    out, s = run_dir
    disk = json.loads((out / "summary.json").read_text())
    for key in (
        "mean_velocity",
        "mass_holdup",
        "wall_normal_impulse_rate",
        "wall_tangential_impulse_rate",
        "dissipation_rate",
        "collision_rate",
        "slip_ratio",
        "max_solid_fraction",
        "steady_state",
        "steady_trend",
        "steady_trend_err",
        "transient_detected",
    ):
        assert key in disk, key
    assert disk["steady_state"] in ("steady", "accelerating", "decelerating", "undetermined")
    assert disk["mass_holdup"] == pytest.approx(40 / 10.5)


def test_profiles_nc_is_the_documented_dataset(run_dir):
    out, _ = run_dir
    with xr.open_dataset(out / "profiles.nc", engine="h5netcdf") as ds:
        assert ds["y"].attrs["units"] == "R"
        assert np.all(np.diff(ds["y"].values) == pytest.approx(0.25))
        for name in REQUIRED + list(DATASET_FIELDS):
            assert name in ds, name
            assert name + "_err" in ds, name
            for v in (name, name + "_err"):
                assert ds[v].attrs["units"] and ds[v].attrs["long_name"], v
        cfg = Config.from_toml(ds.attrs["config"])
        assert cfg.system.angle == 25.0
        assert json.loads(ds.attrs["summary"])["steady_state"] == ds.attrs["steady_state"]
        # nu integrates to the disks' area per unit length
        assert float(ds["nu"].sum()) * 0.25 == pytest.approx(40 * np.pi / 10.5)
        table = np.loadtxt(out / "profiles.csv", delimiter=",", skiprows=1)
        header = (out / "profiles.csv").read_text().splitlines()[0].split(",")
        assert header[0] == "y" and set(REQUIRED) <= set(header)
        np.testing.assert_allclose(table[:, header.index("nu")], ds["nu"].values, rtol=1e-9)
    for stem in ("profiles", "stress"):
        for ext in ("png", "svg"):
            assert (out / f"{stem}.{ext}").stat().st_size > 1000


def test_granflow_plot_command(run_dir, tmp_path):
    out, _ = run_dir
    res = CliRunner().invoke(app, ["plot", str(out), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "profiles.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "profiles.svg").read_bytes()[:2000]
    bad = CliRunner().invoke(app, ["plot", str(tmp_path / "nowhere")])
    assert bad.exit_code != 0 and "profiles.nc" in bad.output


def test_state_dict_round_trip_restores_every_result():
    cfg = _cfg(until_steady=False)
    sim = Simulation(cfg)
    meas = attach_standard(sim, cfg)
    meas.run()
    sim2 = Simulation(cfg)
    meas2 = attach_standard(sim2, cfg)
    meas2.sampler.load_state_dict(meas.sampler.state_dict())
    meas2.load_state_dict(meas.state_dict())
    a, b = meas.profiles(), meas2.profiles()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    sa, sb = meas.stress.scalars(), meas2.stress.scalars()
    assert sa == sb


def test_minimum_averaging_time_is_bounded_in_collisions():
    """However few collisions were asked for, the averaging covers four sample intervals,
    but not at any cost (in a jammed flow time barely moves): here the four intervals
    would take ~10^6 collisions; the run stops after 11 x the 2000 asked for, with an
    error that says why."""
    cfg = Config(
        run={"collisions": 2_000},
        output={"checkpoint": False},
        measure={"until_steady": False, "sample_interval": 1000.0},
    )
    sim = Simulation(cfg)
    meas = attach_standard(sim, cfg)
    with pytest.raises(SimulationError, match="jammed, or the sample interval is too long"):
        meas.run()
    assert sim.collisions == 11 * 2_000
    assert sim.state.time < 4 * 1000.0
