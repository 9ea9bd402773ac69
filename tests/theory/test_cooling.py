"""Tests of granflow.theory.cooling: Haff's law, rough-disk two-temperature cooling (2D)."""

import math

import numpy as np
import pytest

from granflow.theory import cooling as co


# --------------------------------------------------------------------------- Haff (smooth)
@pytest.mark.parametrize("e", [0.3, 0.6, 0.95])
def test_haff_asymptote_is_t_to_minus_two(e):
    T0, omega0 = 2.0, 1.7
    t0 = float(co.haff_time_constant(e, omega0))
    t = np.array([1e4, 1e5, 1e6]) * t0
    T = co.haff_temperature(t, T0, e, omega0)
    np.testing.assert_allclose(T * t**2, T0 * t0**2, rtol=2.1e-4)
    slope = np.diff(np.log(T)) / np.diff(np.log(t))
    np.testing.assert_allclose(slope, -2.0, atol=1e-3)


@pytest.mark.parametrize("e", [0.0, 0.6, 0.9])
def test_haff_solves_2d_energy_balance(e):
    # dT/dt = -(1 - e^2)/2 * omega_E(T) * T with omega_E = omega0 sqrt(T/T0)
    T0, omega0 = 1.3, 0.7
    t = np.linspace(0.0, 50.0, 11)
    h = 1e-5
    dTdt = (co.haff_temperature(t + h, T0, e, omega0) - co.haff_temperature(t, T0, e, omega0)) / h
    T = co.haff_temperature(t + h / 2, T0, e, omega0)
    rhs = -(1 - e**2) / 2 * omega0 * np.sqrt(T / T0) * T
    np.testing.assert_allclose(dTdt, rhs, rtol=1e-5)
    assert float(co.haff_temperature(0.0, T0, e, omega0)) == T0


def test_haff_collision_count_rate_is_enskog_frequency():
    e, T0, omega0 = 0.7, 1.0, 2.5
    t = np.linspace(0.1, 30.0, 7)
    h = 1e-6
    dsdt = (
        co.haff_collisions_per_particle(t + h, e, omega0)
        - co.haff_collisions_per_particle(t - h, e, omega0)
    ) / (2 * h)
    omega_t = omega0 * np.sqrt(co.haff_temperature(t, T0, e, omega0) / T0)
    np.testing.assert_allclose(dsdt, omega_t, rtol=1e-6)


def test_elastic_smooth_gas_does_not_cool():
    assert math.isinf(float(co.haff_time_constant(1.0, 1.0)))
    assert float(co.haff_temperature(1e3, 1.0, 1.0, 1.0)) == 1.0


# ------------------------------------------------------- rough disks: collision rule, MC
def _collision_rule_rates(e, beta, q, T_tr, T_rot, n_samples=1_000_000, seed=0):
    """Monte Carlo average of the collision rule of docs/model.md over Maxwellian pre-collision
    states, weighted by the collision rate; returns (dE_tr/dt, dE_rot/dt) per particle divided
    by the Enskog frequency, with standard errors.  m = 1, R = 1 (I = q)."""
    rng = np.random.default_rng(seed)
    m, R = 1.0, 1.0
    inertia = q * m * R**2
    v1 = rng.normal(0.0, math.sqrt(T_tr / m), size=(n_samples, 2))
    v2 = rng.normal(0.0, math.sqrt(T_tr / m), size=(n_samples, 2))
    w1 = rng.normal(0.0, math.sqrt(T_rot / inertia), size=n_samples)
    w2 = rng.normal(0.0, math.sqrt(T_rot / inertia), size=n_samples)
    th = rng.uniform(0.0, 2 * math.pi, size=n_samples)
    nx, ny = np.cos(th), np.sin(th)  # unit normal from 1 to 2
    tx, ty = -ny, nx
    gx = v1[:, 0] - v2[:, 0] + R * (w1 + w2) * tx
    gy = v1[:, 1] - v2[:, 1] + R * (w1 + w2) * ty
    gn = gx * nx + gy * ny
    gt = gx * tx + gy * ty
    mstar = 1.0 / (1.0 / m + 1.0 / m)
    mt = 1.0 / (2.0 / m + 2.0 * R**2 / inertia)
    Pn = (1.0 + e) * mstar * gn
    Pt = (1.0 + beta) * mt * gt
    Px, Py = Pn * nx + Pt * tx, Pn * ny + Pt * ty
    v1n = v1 - np.column_stack([Px, Py]) / m
    v2n = v2 + np.column_stack([Px, Py]) / m
    w1n = w1 - R * Pt / inertia
    w2n = w2 - R * Pt / inertia
    dE_tr = 0.5 * m * (np.sum(v1n**2, 1) + np.sum(v2n**2, 1) - np.sum(v1**2, 1) - np.sum(v2**2, 1))
    dE_rot = 0.5 * inertia * (w1n**2 + w2n**2 - w1**2 - w2**2)
    wgt = np.maximum(gn, 0.0)
    # per particle: (n g2 sigma / 2) * 2 pi * E[w dE];  omega_E = 2 n sigma g2 sqrt(pi T_tr/m)
    fac = math.sqrt(math.pi) / (2.0 * math.sqrt(T_tr / m))
    out = []
    for dE in (dE_tr, dE_rot):
        x = fac * wgt * dE
        out.append((x.mean(), x.std() / math.sqrt(n_samples)))
    # post-collision checks of the rule itself
    gx2 = v1n[:, 0] - v2n[:, 0] + R * (w1n + w2n) * tx
    gy2 = v1n[:, 1] - v2n[:, 1] + R * (w1n + w2n) * ty
    np.testing.assert_allclose(gx2 * nx + gy2 * ny, -e * gn, atol=1e-9)
    np.testing.assert_allclose(gx2 * tx + gy2 * ty, -beta * gt, atol=1e-9)
    return out


@pytest.mark.parametrize(
    "e, beta, q, T_tr, T_rot",
    [
        (0.6, 0.0, 0.5, 1.0, 0.3),  # the paper's Type A particle collisions
        (0.9, 0.5, 0.4, 0.7, 2.0),
        (0.8, -1.0, 0.5, 1.0, 1.0),  # smooth
        (1.0, 1.0, 0.5, 1.0, 1.0),  # elastic, perfectly rough, equipartition
        (0.5, -0.4, 0.25, 1.5, 0.5),
    ],
)
def test_rough_disk_coefficients_against_collision_rule(e, beta, q, T_tr, T_rot):
    (etr, s_tr), (erot, s_rot) = _collision_rule_rates(e, beta, q, T_tr, T_rot)
    _, A, B, C = co.rough_disk_coefficients(e, beta, q)
    # theory: dE_tr/dt / omega_E = 2(-A T_tr + B T_rot); dE_rot/dt / omega_E = 2(B T_tr - C T_rot)
    assert etr == pytest.approx(2 * (-A * T_tr + B * T_rot), abs=5 * s_tr + 1e-12)
    assert erot == pytest.approx(2 * (B * T_tr - C * T_rot), abs=5 * s_rot + 1e-12)
    # and rough_disk_rates is that, with E_tr = T_tr and E_rot = T_rot / 2 (2 + 1 dof)
    dtr, drot = co.rough_disk_rates(T_tr, T_rot, e, beta, q, 1.0, T_tr)
    assert float(dtr) == pytest.approx(2 * (-A * T_tr + B * T_rot), rel=1e-12, abs=1e-15)
    assert 0.5 * float(drot) == pytest.approx(2 * (B * T_tr - C * T_rot), rel=1e-12, abs=1e-15)


def test_smooth_limit_decouples_rotation():
    eta, A, B, C = co.rough_disk_coefficients(0.7, -1.0, 0.5)
    assert (float(eta), float(B), float(C)) == (0.0, 0.0, 0.0)
    assert float(A) == pytest.approx((1 - 0.49) / 4)
    t = np.linspace(0.0, 100.0, 9)
    T_tr, T_rot = co.rough_disk_cooling(t, 1.2, 0.8, 0.7, -1.0, 0.5, omega0=0.9)
    np.testing.assert_allclose(T_rot, 0.8, rtol=1e-12)
    np.testing.assert_allclose(T_tr, co.haff_temperature(t, 1.2, 0.7, 0.9), rtol=1e-8)


@pytest.mark.parametrize("q", [0.25, 0.5, 2.0 / 3.0])
def test_elastic_perfectly_rough_conserves_energy_and_equipartitions(q):
    _, A, B, C = co.rough_disk_coefficients(1.0, 1.0, q)
    assert float(A) == pytest.approx(float(B)) and float(B) == pytest.approx(float(C))
    # any state: dE/dt = dT_tr/dt + dT_rot/dt / 2 = 0 (2 translational + 1 rotational dof)
    dtr, drot = co.rough_disk_rates(1.0, 3.0, 1.0, 1.0, q, 1.0, 1.0)
    assert float(dtr) + 0.5 * float(drot) == pytest.approx(0.0, abs=1e-14)
    assert float(dtr) > 0.0  # energy flows from the hotter rotation into translation
    t = np.linspace(0.0, 60.0, 7)
    T_tr, T_rot = co.rough_disk_cooling(t, 1.0, 3.0, 1.0, 1.0, q, omega0=1.0)
    np.testing.assert_allclose(T_tr + T_rot / 2, 2.5, rtol=1e-9)
    # equipartition of the final state: per-dof temperatures equal, T_tr = T_rot = 5/3
    assert T_tr[-1] == pytest.approx(5.0 / 3.0, rel=1e-6)
    assert float(co.rough_disk_hcs_ratio(1.0, 1.0, q)) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
    "e, beta, q", [(0.6, 0.0, 0.5), (0.9, 0.8, 0.5), (0.95, -0.5, 0.4), (0.3, 1.0, 0.5)]
)
def test_hcs_ratio_is_reached_and_both_decay_as_t_minus_two(e, beta, q):
    R = float(co.rough_disk_hcs_ratio(e, beta, q))
    _, A, B, C = co.rough_disk_coefficients(e, beta, q)
    assert float(B) * R**2 + (2 * float(C) - float(A)) * R - 2 * float(B) == pytest.approx(
        0.0, abs=1e-12
    )
    omega0 = 1.0
    t = np.array([1e3, 1e4, 1e5, 1e6])
    T_tr, T_rot = co.rough_disk_cooling(t, 1.0, 1.0, e, beta, q, omega0=omega0)
    assert T_rot[-1] / T_tr[-1] == pytest.approx(R, rel=1e-4)
    slope_tr = np.diff(np.log(T_tr)) / np.diff(np.log(t))
    slope_rot = np.diff(np.log(T_rot)) / np.diff(np.log(t))
    assert slope_tr[-1] == pytest.approx(-2.0, abs=2e-3)
    assert slope_rot[-1] == pytest.approx(-2.0, abs=2e-3)


def test_hcs_time_constant():
    e, beta, q, omega0 = 0.8, 0.2, 0.5, 1.3
    R = float(co.rough_disk_hcs_ratio(e, beta, q))
    tau = float(co.rough_disk_hcs_time_constant(e, beta, q, omega0))
    t = np.linspace(0.0, 40.0, 9)
    T_tr, T_rot = co.rough_disk_cooling(t, 1.0, R, e, beta, q, omega0=omega0)  # start in HCS
    np.testing.assert_allclose(T_tr, 1.0 / (1 + t / tau) ** 2, rtol=1e-8)
    np.testing.assert_allclose(T_rot / T_tr, R, rtol=1e-8)
    assert float(co.rough_disk_hcs_time_constant(0.6, -1.0, 0.5, 2.0)) == pytest.approx(
        float(co.haff_time_constant(0.6, 2.0))
    )


def test_hcs_ratio_smooth_limit():
    e = 0.8
    betas = np.array([-0.9, -0.99, -0.999])
    R = co.rough_disk_hcs_ratio(e, betas, 0.5)
    assert np.all(np.diff(R) > 0) and R[-1] > 1e3  # rotation decouples: R -> infinity
    assert math.isinf(float(co.rough_disk_hcs_ratio(e, -1.0, 0.5)))
    assert math.isnan(float(co.rough_disk_hcs_ratio(1.0, -1.0, 0.5)))


def test_time_and_collision_closed_form_agree():
    # s(t) = int omega_E dt; the closed form in s must match the ODE solution in t
    e, beta, q, omega0, T_tr0, T_rot0 = 0.7, 0.3, 0.5, 1.1, 1.0, 0.2
    t = np.linspace(0.0, 20.0, 2001)
    T_tr, T_rot = co.rough_disk_cooling(t, T_tr0, T_rot0, e, beta, q, omega0=omega0)
    omega = omega0 * np.sqrt(T_tr / T_tr0)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))])
    idx = [250, 1000, 2000]
    Ttr_s, Trot_s = co.rough_disk_temperatures_vs_collisions(s[idx], T_tr0, T_rot0, e, beta, q)
    np.testing.assert_allclose(Ttr_s, T_tr[idx], rtol=2e-5)
    np.testing.assert_allclose(Trot_s, T_rot[idx], rtol=2e-5)


def test_input_validation():
    with pytest.raises(ValueError):
        co.rough_disk_coefficients(1.2, 0.0)
    with pytest.raises(ValueError):
        co.rough_disk_coefficients(0.5, 1.5)
    with pytest.raises(ValueError):
        co.rough_disk_coefficients(0.5, 0.0, q=0.0)
    with pytest.raises(ValueError):
        co.rough_disk_cooling([1.0], 0.0, 1.0, 0.5, 0.0)


def _sphere_rule_rates(e, beta, q, T_tr, T_rot, n_samples=400_000, seed=3):
    """As :func:`_collision_rule_rates`, for rough spheres (docs/model.md, "Spheres (3D)"):
    Maxwellian velocities and spin vectors, normals uniform on the sphere, weight g_n."""
    rng = np.random.default_rng(seed)
    inertia = q
    v1, v2 = (rng.normal(0.0, math.sqrt(T_tr), size=(n_samples, 3)) for _ in range(2))
    w1, w2 = (rng.normal(0.0, math.sqrt(T_rot / inertia), size=(n_samples, 3)) for _ in range(2))
    n = rng.normal(size=(n_samples, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    g = v1 - v2 + np.cross(w1 + w2, n)
    gn = np.sum(g * n, axis=1)
    gt = g - gn[:, None] * n
    mt = 1.0 / (2.0 + 2.0 / inertia)
    P = ((1.0 + e) * 0.5 * gn)[:, None] * n + (1.0 + beta) * mt * gt
    torque = np.cross(n, P)
    v1n, v2n, w1n, w2n = v1 - P, v2 + P, w1 - torque / inertia, w2 - torque / inertia
    dE_tr = 0.5 * np.sum(v1n**2 + v2n**2 - v1**2 - v2**2, axis=1)
    dE_rot = 0.5 * inertia * np.sum(w1n**2 + w2n**2 - w1**2 - w2**2, axis=1)
    # per particle: 2 pi n chi sigma^2 E[g_n dE]; omega_E = 4 n chi sigma^2 sqrt(pi T_tr)
    fac = math.sqrt(math.pi) / (2.0 * math.sqrt(T_tr))
    wgt = np.maximum(gn, 0.0)
    out = []
    for dE in (dE_tr, dE_rot):
        x = fac * wgt * dE
        out.append((x.mean(), x.std() / math.sqrt(n_samples)))
    g2 = v1n - v2n + np.cross(w1n + w2n, n)
    gn2 = np.sum(g2 * n, axis=1)
    np.testing.assert_allclose(gn2, -e * gn, atol=1e-9)
    np.testing.assert_allclose(g2 - gn2[:, None] * n, -beta * gt, atol=1e-9)
    return out


@pytest.mark.parametrize(
    "e, beta, q, T_tr, T_rot",
    [
        (0.6, 0.0, 0.4, 1.0, 0.3),
        (0.9, 0.5, 0.4, 0.7, 2.0),
        (0.8, -1.0, 0.4, 1.0, 1.0),
        (0.5, -0.4, 2 / 3, 1.5, 0.5),
    ],
)
def test_rough_sphere_coefficients_against_collision_rule(e, beta, q, T_tr, T_rot):
    (etr, s_tr), (erot, s_rot) = _sphere_rule_rates(e, beta, q, T_tr, T_rot)
    _, A, B, C = co.rough_sphere_coefficients(e, beta, q)
    assert etr == pytest.approx(2 * (-A * T_tr + B * T_rot), abs=5 * s_tr + 1e-12)
    assert erot == pytest.approx(2 * (B * T_tr - C * T_rot), abs=5 * s_rot + 1e-12)


@pytest.mark.parametrize("e, beta, q", [(0.8, 0.0, 0.4), (0.6, 0.5, 2 / 3), (0.95, -0.5, 0.4)])
def test_rough_sphere_hcs_ratio_is_where_the_collision_evolution_ends(e, beta, q):
    ttr, trot = co.rough_sphere_temperatures_vs_collisions(400.0, 1.0, 1.0, e, beta, q)
    assert float(trot / ttr) == pytest.approx(
        float(co.rough_sphere_hcs_ratio(e, beta, q)), rel=1e-9
    )
