"""Physics checks of the measurements (not self-comparison): momentum and energy balances
of a steady chute flow, the momentum balance of a Couette flow, and the equation of state
and velocity distribution of an elastic hard-disk gas.

The chute case is the paper's 10x4 Type A flow at alpha = 25 deg with L = 10.5 R: it is
dense and steady within ~50 sqrt(R/g) (mean velocity ~3.5 sqrt(gR)) and costs ~7000
collisions per unit time. (At 30 deg this engine's flow runs away over ~1200 sqrt(R/g) to a
dilute saltating state at ~65 sqrt(gR); L = 10 R can jam: a row of five disks spans the
period.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from granflow import Config, Periodic, Simulation
from granflow.measure import attach_standard
from granflow.theory import kolafa_rottner_Z, maxwell_component_pdf
from tests.conftest import box_config

ALPHA = 25.0
TAN = math.tan(math.radians(ALPHA))


def _chute(kernel: str, collisions: int) -> tuple:
    cfg = Config(
        system={"length": 10.5, "angle": ALPHA},
        run={"collisions": collisions},
        measure={"stress_kernel": kernel},
    )
    sim = Simulation(cfg)
    meas = attach_standard(sim, cfg)
    meas.run()
    return sim, meas, meas.summary(), meas.profiles()


@pytest.fixture(scope="module")
def chute_disk():
    return _chute("disk", 1_000_000)


@pytest.fixture(scope="module")
def chute_line():
    return _chute("line", 600_000)


def _close(a, b, err, n_sigma=3.0, rel=0.0):
    """|a - b| within n_sigma standard errors (plus a relative slack)."""
    return abs(a - b) <= n_sigma * err + rel * abs(b)


def test_chute_reaches_steady_state(chute_disk):
    sim, meas, s, _ = chute_disk
    assert s["transient_detected"]
    # ~5 correlation times of averaging: the verdict may see a fluctuation as a trend, but
    # never a runaway (the 30 deg flow drifts by > 100 % over such a window)
    assert s["steady_state"] in ("steady", "accelerating", "decelerating")
    assert abs(s["steady_drift"]) < 0.3
    assert 0 < s["steady_correlation_time"] < 100
    assert 2.0 < s["mean_velocity"] < 6.0
    assert s["mean_velocity_exact"] == pytest.approx(
        s["mean_velocity"], abs=3 * s["mean_velocity_err"]
    )
    assert s["averaging_collisions"] == 1_000_000


def test_wall_impulses_balance_gravity(chute_disk):
    sim, meas, s, _ = chute_disk
    n, lx = sim.state.n, 10.5
    normal = n * math.cos(math.radians(ALPHA)) / lx
    assert s["wall_normal_impulse_rate_expected"] == pytest.approx(normal)
    assert _close(s["wall_normal_impulse_rate"], normal, s["wall_normal_impulse_rate_err"])
    assert _close(
        -s["wall_tangential_impulse_rate"],
        n * math.sin(math.radians(ALPHA)) / lx,
        s["wall_tangential_impulse_rate_err"],
    )
    assert _close(s["wall_impulse_ratio"], TAN, s["wall_impulse_ratio_err"])
    assert s["wall_impulse_ratio_err"] < 0.03 * TAN  # a real test, not a wide error bar


def test_dissipation_equals_power_of_gravity(chute_disk):
    sim, meas, s, _ = chute_disk
    n = sim.state.n
    a = math.radians(ALPHA)
    power = n * (math.sin(a) * s["mean_velocity_exact"] - math.cos(a) * s["mean_velocity_y_exact"])
    assert s["gravity_power"] == pytest.approx(power, rel=1e-9)
    err = max(s["dissipation_rate_err"], s["gravity_power_err"])
    assert _close(s["dissipation_rate"], s["gravity_power"], err)
    assert s["dissipation_rate_err"] < 0.05 * s["dissipation_rate"]
    # the books balance exactly: input - dissipation = d(kinetic energy)/dt
    assert abs(s["energy_balance_residual"]) < 1e-9 * s["dissipation_rate"]
    # the collapse guard's injected energy is negligible
    assert 0 <= s["guard_energy_rate"] < 1e-4 * s["dissipation_rate"]
    # the dissipation profile integrates to the whole-cell rate
    w = meas.profile.grid.width
    tot = np.sum(meas.stress.dissipation) * w * 10.5 * meas.stress.rho_p
    assert tot == pytest.approx(s["dissipation_rate"], rel=1e-9)


def test_sigma_yy_equals_overburden_of_nu_everywhere(chute_disk):
    """The 'disk' kernel: the mass distribution of nu; sigma_yy(y) = cos(alpha) int nu."""
    sim, meas, s, p = chute_disk
    ok = p["nu"] > 0.01
    assert ok.sum() > 40
    syy, P, err = p["sigma_yy"][ok], p["P"][ok], p["sigma_yy_err"][ok]
    assert np.all(np.abs(syy - P) <= 3 * err + 0.005 * P.max()), np.max(np.abs(syy - P) / err)
    # at the floor: the weight of the whole layer
    assert P[0] == pytest.approx(
        sim.state.n * math.pi * math.cos(math.radians(ALPHA)) / 10.5, rel=0.03
    )
    # the kinetic part matters in the dilute layers and is rho_p nu Tvv there
    assert np.allclose(p["sigma_yy_kin"][ok], (p["nu"] * p["Tvv"])[ok], rtol=1e-9)


def test_shear_to_normal_stress_is_tan_alpha_in_the_bulk(chute_disk):
    sim, meas, s, p = chute_disk
    y = p["y"]
    top = y[p["nu"] > 0.3].max()
    bulk = (y > 2.0) & (y < top - 2.0)
    assert bulk.sum() > 20
    r, e = p["stress_ratio"][bulk], p["stress_ratio_err"][bulk]
    assert np.all(np.abs(r - TAN) <= 3 * e + 0.01 * TAN)
    # sign convention: x momentum flows down to the wall (see granflow.measure.stress)
    assert np.all(p["sigma_xy"][bulk] < 0)


def test_line_kernel_balances_the_overburden_of_the_centres(chute_line):
    """The 'line' kernel (lines of centres, kinetic part by centre) is the momentum balance
    of point masses: sigma_yy equals the overburden of the centres at every height, and
    the overburden of nu wherever the two mass distributions agree (away from the wall
    layers and the free surface)."""
    sim, meas, s, p = chute_line
    ok = p["nu"] > 0.01
    syy, Pb, err = p["sigma_yy"][ok], p["P_balance"][ok], p["sigma_yy_err"][ok]
    assert np.all(np.abs(syy - Pb) <= 3 * err + 0.005 * Pb.max())
    y = p["y"][ok]
    top = p["y"][p["nu"] > 0.3].max()
    bulk = (y > 4.0) & (y < top - 3.0)
    # averaged over a diameter the two overburdens agree in the bulk
    win = 8
    d = np.convolve((syy - p["P"][ok])[bulk], np.ones(win) / win, "valid")
    e = np.convolve(err[bulk], np.ones(win) / win, "valid")
    assert np.all(np.abs(d) <= 3 * e + 0.005 * Pb.max())
    assert _close(s["wall_impulse_ratio"], TAN, s["wall_impulse_ratio_err"])


def test_couette_momentum_and_energy_balance():
    """Plane Couette flow, no gravity: uniform sigma_xy and sigma_yy equal to the walls'
    impulse rates, and wall work = dissipation."""
    cfg = Config(
        system={"kind": "couette", "length": 10.5, "height": 16.0, "wall_speed": 20.0},
        initial={"rows": 6, "columns": 4},
        run={"collisions": 300_000},
        measure={"sample_interval": 0.2},
    )
    sim = Simulation(cfg)
    meas = attach_standard(sim, cfg)
    meas.run()
    s, p = meas.summary(), meas.profiles()
    assert s["steady_state"] == "steady" and s["P_source"] == "sigma_yy"
    rho = meas.stress.rho_p
    tw = s["wall_tangential_impulse_rate"] / rho  # bottom wall on the particles, rho_p g R
    nw = s["wall_normal_impulse_rate"] / rho
    assert _close(
        s["wall1_tangential_impulse_rate"],
        -s["wall_tangential_impulse_rate"],
        3 * s["wall_tangential_impulse_rate_err"],
    )
    inner = (p["y"] > 1) & (p["y"] < 15)
    for name, ref in (("sigma_xy", tw), ("sigma_yy", nw)):
        v, e = p[name][inner], p[name + "_err"][inner]
        assert np.all(np.abs(v - ref) <= 3 * e + 0.01 * abs(ref)), name
    np.testing.assert_allclose(p["P"], p["sigma_yy"])
    assert _close(
        s["dissipation_rate"],
        s["wall_power_total"],
        max(s["dissipation_rate_err"], s["wall_power_total_err"]),
    )
    assert abs(s["energy_balance_residual"]) < 1e-9 * s["dissipation_rate"]
    assert s["gravity_power"] == 0.0


@pytest.mark.parametrize("nu", [0.3, 0.5])
def test_elastic_box_pressure_matches_hard_disk_eos(nu):
    """Smooth elastic disks in a periodic box: Z = p / (n kT) against Kolafa & Rottner
    (2006); p = (sigma_xx + sigma_yy)/2, n kT = rho_p nu T/2."""
    cfg = box_config(n_side=10, nu=nu).updated(
        run={"collisions": 200_000}, measure={"sample_interval": 0.2}
    )
    sim = Simulation(cfg)
    meas = attach_standard(sim, cfg)
    meas.run()
    p = meas.profiles()
    s = meas.summary()
    assert s["steady_state"] == "steady"
    assert s["dissipation_rate"] == pytest.approx(0.0, abs=1e-9)
    press = np.mean(0.5 * (p["sigma_xx"] + p["sigma_yy"]))
    nu_mean = p["nu"].mean()
    t_mean = np.sum(p["nu"] * p["T"]) / p["nu"].sum()
    assert nu_mean == pytest.approx(nu, rel=1e-9)
    z = 2 * press / (nu_mean * t_mean)
    # strips are correlated: take the error of one strip, not of their mean
    zerr = 2 * np.mean(0.5 * (p["sigma_xx_err"] + p["sigma_yy_err"])) / (nu_mean * t_mean)
    print(f"nu = {nu}: Z = {z:.4f} +- {zerr:.4f}, Kolafa-Rottner {float(kolafa_rottner_Z(nu)):.4f}")
    assert z == pytest.approx(float(kolafa_rottner_Z(nu)), abs=3 * zerr + 0.02 * z)


def test_elastic_box_velocities_are_maxwellian():
    cfg = box_config(n_side=10, nu=0.3)
    sim = Simulation(cfg)
    sim.run(collisions=20_000)

    class Sampler:
        wants_log = False

        def __init__(self):
            self.v = []

        def fire(self, sim):
            v = sim.state.velocities
            self.v.append(v - v.mean(axis=0))

    smp = sim.attach(Sampler(), Periodic(0.5))
    sim.run(collisions=300_000)
    v = np.concatenate(smp.v)
    kt = float(np.mean(v**2))  # kT/m per component
    for c in range(2):
        x = v[:, c]
        kurt = np.mean(x**4) / np.mean(x**2) ** 2
        assert kurt == pytest.approx(3.0, abs=0.08)
        hist, edges = np.histogram(
            x, bins=40, range=(-4 * math.sqrt(kt), 4 * math.sqrt(kt)), density=True
        )
        mid = 0.5 * (edges[1:] + edges[:-1])
        ref = maxwell_component_pdf(mid, kt)
        assert np.max(np.abs(hist - ref)) < 0.04 * ref.max()


@pytest.mark.slow
def test_chute_verdicts_steady_at_25_and_accelerating_at_30_degrees():
    """The verdicts on real flows. 25 deg averaged over ~20 correlation times is steady:
    6 million collisions, ~850 sqrt(R/g), not scaled down (the mean velocity's integrated
    correlation time is ~45 sqrt(R/g); a window of 5 of them, what GRANFLOW_SLOW_SCALE =
    0.25 gave, cannot estimate its own error: 10-15 % of such windows of the steady flow
    show a "trend" of 3 errors). 30 deg caught in its ~1200 sqrt(R/g) run-away (see the
    module docstring) accelerates, for each of three seeds: the window 200-500 sqrt(R/g)
    sees the mean velocity grow by half its scale or more (drift 0.48-1.02 over 20 seeds
    of each event queue) and the trend is significant (3 errors: the verdict), though not
    by a fixed large margin (4.6-26 errors over those seeds; the residuals of a linear fit
    to a curving run-away count as noise)."""
    cfg = Config(system={"length": 10.5, "angle": 25.0}, run={"collisions": 6_000_000})
    sim = Simulation(cfg)
    meas = attach_standard(sim, cfg)
    meas.run()
    s = meas.summary()
    assert s["transient_detected"]
    assert s["averaging_time"] > 10 * s["steady_correlation_time"]
    assert s["steady_state"] == "steady", (
        s["steady_drift"],
        s["steady_trend"],
        s["steady_trend_err"],
    )
    for seed in (1, 2, 3):
        cfg = Config(
            seed=seed,
            system={"length": 10.5, "angle": 30.0},
            run={"collisions": None, "time": 300.0},
            measure={"max_transient_time": 200.0},
        )
        sim = Simulation(cfg)
        meas = attach_standard(sim, cfg)
        meas.run()
        s = meas.summary()
        assert not s["transient_detected"], seed
        assert s["steady_state"] == "accelerating", seed
        assert s["steady_drift"] > 0.3, (seed, s["steady_drift"])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_developing_flow_averaged_from_the_start_is_not_called_steady(seed):
    """The tutorial's window: the base case from 200,000 collisions on, 600,000 more with
    until_steady = false. The flow is still developing (it becomes steady near <u> = 68
    sqrt(gR)); its mean velocity grows by half or more over the window, and the verdict must
    say so: MSER finds no end of the transient, so the whole window is judged."""
    cfg = Config(seed=seed, run={"collisions": 600_000}, measure={"until_steady": False})
    sim = Simulation(cfg)
    sim.run(collisions=200_000)
    meas = attach_standard(sim, cfg).run()
    u = meas.series.u
    k = len(u) // 10
    assert u[-k:].mean() > 1.5 * u[:k].mean()  # what the data show, independent of the test
    s = meas.summary()
    assert s["steady_state"] == "accelerating", (s["steady_trend"], s["steady_trend_err"])
