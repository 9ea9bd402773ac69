"""Tests of granflow.theory.hard_disks against independent facts (limits, exact virial
coefficients, published simulation data, sampling)."""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from granflow.theory import hard_disks as hd

EOS = [
    (hd.henderson_Z, hd.henderson_g2),
    (hd.kolafa_rottner_Z, hd.kolafa_rottner_g2),
    (hd.liu_Z, hd.liu_g2),
    (hd.virial_Z, hd.virial_g2),
]

# Exact reduced virial coefficients of hard disks (B_n / B_2^(n-1)), known in closed form.
B3_EXACT = 4.0 / 3.0 - math.sqrt(3.0) / math.pi
B4_EXACT = 2.0 - 9.0 * math.sqrt(3.0) / (2.0 * math.pi) + 10.0 / math.pi**2

# Li, Nishikawa, Hoellmer, Carillo, Maggs & Krauth, J. Chem. Phys. 157, 234111 (2022):
# event-chain MC, N = 870 disks, periodic box with aspect ratio 29 : 30 sqrt(3)/2
# (data file DigitizedData/ThisWork.csv of github.com/jellyfysh/HistoricDisks).
# Columns: packing fraction, beta P (2 sigma)^2 where sigma is the disk RADIUS.
LI_2022_N870 = [(0.670, 7.986735), (0.680, 8.513233), (0.690, 8.969476)]


def li_2022_Z(eta, beta_p_d2):
    # Z = beta P / n with n d^2 = 4 eta / pi
    return beta_p_d2 / (4.0 * eta / math.pi)


@pytest.mark.parametrize("Z, g2", EOS)
def test_ideal_gas_limit_and_second_virial(Z, g2):
    assert float(Z(0.0)) == pytest.approx(1.0, abs=1e-15)
    h = 1e-6
    # dZ/dnu at 0 is rho B2 / nu = 2 for disks (B2 = pi sigma^2 / 2)
    assert (float(Z(h)) - 1.0) / h == pytest.approx(2.0, abs=1e-4)
    assert float(g2(0.0)) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
    "Z, tol",
    [(hd.kolafa_rottner_Z, 2e-5), (hd.virial_Z, 2e-5), (hd.henderson_Z, 5e-3), (hd.liu_Z, 5e-3)],
)
def test_third_virial_coefficient(Z, tol):
    # Z = 1 + 2 nu + b3 nu^2 + ..., b3 = 4 B3/B2^2; Richardson-extrapolated finite difference
    def c2(h):
        return (float(Z(h)) - 1.0 - 2.0 * h) / h**2

    h = 2e-3
    b3 = 2.0 * c2(h / 2) - c2(h)
    assert b3 == pytest.approx(4.0 * B3_EXACT, abs=tol * 4.0 + 1e-5)


def test_virial_table_matches_exact_values():
    table = hd.HARD_DISK_REDUCED_VIRIAL_COEFFICIENTS
    assert table[3] == pytest.approx(B3_EXACT, abs=1e-6)
    assert table[4] == pytest.approx(B4_EXACT, abs=1e-8)
    # all positive and strictly decreasing (as tabulated by Clisby & McCoy for D = 2)
    values = [table[n] for n in range(2, 11)]
    assert all(a > b > 0 for a, b in zip(values, values[1:], strict=False))


def _kr_taylor_coefficients(n_max):
    """Taylor coefficients in nu of sum_k C_k (nu/(1-nu))^k, by exact binomial expansion."""
    coeff = np.zeros(n_max + 1)
    for k, c in hd.KOLAFA_ROTTNER_2006_COEFFICIENTS.items():
        if k == 0:
            coeff[0] += c
            continue
        for j in range(0, n_max + 1 - k):
            coeff[k + j] += c * math.comb(k + j - 1, j)
    return coeff


def test_kolafa_rottner_coefficients_reproduce_clisby_mccoy_virials():
    # Clisby & McCoy (2006) uncertainties of B5..B10 in units of the last digit
    sigma_last = {5: 1e-8, 6: 42e-7, 7: 43e-7, 8: 34e-7, 9: 35e-7, 10: 80e-7}
    coeff = _kr_taylor_coefficients(9)
    for n in range(2, 11):
        expected = hd.HARD_DISK_REDUCED_VIRIAL_COEFFICIENTS[n] * 2 ** (n - 1)
        tol = 2.0 * sigma_last.get(n, 1e-6) * 2 ** (n - 1) + 1e-6
        assert coeff[n - 1] == pytest.approx(expected, abs=tol), n


def test_kolafa_rottner_function_is_its_virial_series_at_low_density():
    nu = np.linspace(0.0, 0.2, 21)
    np.testing.assert_allclose(hd.kolafa_rottner_Z(nu), hd.virial_Z(nu), rtol=3e-5)


@pytest.mark.parametrize("eta, bp", LI_2022_N870)
def test_eos_against_li_2022_monte_carlo(eta, bp):
    z_mc = li_2022_Z(eta, bp)
    assert float(hd.kolafa_rottner_Z(eta)) == pytest.approx(z_mc, rel=3e-3)
    # Henderson is known to overestimate the dense-fluid pressure, by a few per cent here
    z_h = float(hd.henderson_Z(eta))
    assert z_mc < z_h < 1.1 * z_mc


def test_liu_fluid_branch_against_li_2022_and_its_limit():
    eta, bp = LI_2022_N870[0]
    z_mc = li_2022_Z(eta, bp)
    assert float(hd.liu_Z(eta)) == pytest.approx(z_mc, rel=2e-2)
    # above ~0.68 the fluid branch alone overshoots (Liu adds a liquid-hexatic term there)
    eta, bp = LI_2022_N870[2]
    assert float(hd.liu_Z(eta)) > 1.03 * li_2022_Z(eta, bp)


def test_published_eos_agree_at_moderate_density():
    nu = np.linspace(0.05, 0.6, 56)
    kr = hd.kolafa_rottner_Z(nu)
    np.testing.assert_allclose(hd.henderson_Z(nu), kr, rtol=1.5e-2)
    np.testing.assert_allclose(hd.liu_Z(nu), kr, rtol=5e-3)
    np.testing.assert_allclose(hd.virial_Z(nu[nu <= 0.3]), kr[nu <= 0.3], rtol=1e-4)


@pytest.mark.parametrize("Z, g2", EOS)
def test_g2_consistent_with_eos(Z, g2):
    nu = np.linspace(0.01, 0.69, 50)
    np.testing.assert_allclose(1.0 + 2.0 * nu * g2(nu), Z(nu), rtol=1e-12)
    np.testing.assert_allclose(hd.g2_from_Z(Z(nu), nu), g2(nu), rtol=1e-10)
    np.testing.assert_allclose(hd.Z_from_g2(g2(nu), nu), Z(nu), rtol=1e-12)


def test_henderson_g2_formula():
    nu = np.linspace(0.0, 0.8, 9)
    np.testing.assert_allclose(hd.henderson_g2(nu), (1 - 7 * nu / 16) / (1 - nu) ** 2)


def test_invalid_area_fraction_rejected():
    for f in (hd.henderson_Z, hd.kolafa_rottner_Z, hd.liu_g2, hd.virial_Z):
        with pytest.raises(ValueError):
            f(1.0)
        with pytest.raises(ValueError):
            f(-0.1)


def test_vectorised_shapes():
    nu = np.full((3, 4), 0.3)
    assert hd.kolafa_rottner_Z(nu).shape == (3, 4)
    assert np.ndim(hd.henderson_Z(0.3)) == 0


def test_number_density_round_trip():
    nu = np.array([0.1, 0.5, 0.8])
    n = hd.number_density_from_nu(nu, 2.0)
    # paper units: R = 1, area per disk pi -> n = nu / pi
    np.testing.assert_allclose(n, nu / math.pi)
    np.testing.assert_allclose(hd.nu_from_number_density(n, 2.0), nu)


def test_temperature_conventions_from_samples():
    rng = np.random.default_rng(1)
    kT = 0.37
    u, v = rng.normal(0.0, math.sqrt(kT), size=(2, 200_000))
    t_paper = np.mean(u**2 + v**2)
    assert t_paper == pytest.approx(float(hd.t_paper_from_kT_over_m(kT)), rel=1e-2)
    assert float(hd.kT_over_m_from_t_paper(t_paper)) == pytest.approx(kT, rel=1e-2)
    assert float(hd.kT_over_m_from_t_paper(hd.t_paper_from_kT_over_m(kT))) == pytest.approx(kT)


def test_mean_relative_speed_sets_enskog_prefactor():
    # omega_E = n g2 sigma * int dtheta <(v12.n) Theta(v12.n)>, estimated by sampling
    rng = np.random.default_rng(2)
    kT = 0.8
    m = 200_000
    v1 = rng.normal(0.0, math.sqrt(kT), size=(m, 2))
    v2 = rng.normal(0.0, math.sqrt(kT), size=(m, 2))
    theta = rng.uniform(0.0, 2 * math.pi, size=m)
    nhat = np.column_stack([np.cos(theta), np.sin(theta)])
    gn = np.einsum("ij,ij->i", v1 - v2, nhat)
    flux = 2 * math.pi * np.mean(np.maximum(gn, 0.0))  # int dtheta <g_n Theta(g_n)>
    n, sigma, g2 = 0.3, 2.0, 1.7
    omega_mc = n * g2 * sigma * flux
    omega = float(hd.enskog_collision_frequency(n, sigma, kT, g2))
    assert omega == pytest.approx(omega_mc, rel=1e-2)
    nu = float(hd.nu_from_number_density(n, sigma))
    assert float(hd.enskog_collision_frequency_from_nu(nu, sigma, kT, g2)) == pytest.approx(omega)


@pytest.mark.parametrize("nu", [0.05, 0.3, 0.6])
def test_enskog_frequency_and_eos_obey_virial_theorem(nu):
    # Collisional pressure from collision statistics: each collision transfers m g_n across
    # distance sigma; collision-weighted <g_n> = <g_n^2>/<g_n> (half Gaussian, variance 2kT/m).
    sigma, kT, m = 2.0, 1.3, 1.0
    s2 = 2.0 * kT
    gn_weighted = integrate.quad(lambda c: c**2 * np.exp(-c * c / (2 * s2)), 0, np.inf)[0]
    gn_weighted /= integrate.quad(lambda c: c * np.exp(-c * c / (2 * s2)), 0, np.inf)[0]
    g2 = float(hd.kolafa_rottner_g2(nu))
    n = float(hd.number_density_from_nu(nu, sigma))
    omega = float(hd.enskog_collision_frequency(n, sigma, kT, g2))
    # P_c * A * D = sum over collisions per unit time of sigma * m g_n  (D = 2), per area:
    p_coll = (n * omega / 2.0) * sigma * m * gn_weighted / 2.0
    z = 1.0 + p_coll / (n * m * kT)
    assert z == pytest.approx(float(hd.kolafa_rottner_Z(nu)), rel=1e-8)


@pytest.mark.parametrize("kT", [0.2, 1.0, 3.5])
def test_maxwell_distributions(kT):
    norm_u = integrate.quad(lambda u: hd.maxwell_component_pdf(u, kT), -np.inf, np.inf)[0]
    var_u = integrate.quad(lambda u: u * u * hd.maxwell_component_pdf(u, kT), -np.inf, np.inf)[0]
    norm_c = integrate.quad(lambda c: hd.maxwell_speed_pdf(c, kT), 0, np.inf)[0]
    mean_c = integrate.quad(lambda c: c * hd.maxwell_speed_pdf(c, kT), 0, np.inf)[0]
    msq_c = integrate.quad(lambda c: c * c * hd.maxwell_speed_pdf(c, kT), 0, np.inf)[0]
    assert norm_u == pytest.approx(1.0, rel=1e-9)
    assert var_u == pytest.approx(kT, rel=1e-9)
    assert norm_c == pytest.approx(1.0, rel=1e-9)
    assert mean_c == pytest.approx(float(hd.maxwell_mean_speed(kT)), rel=1e-9)
    assert msq_c == pytest.approx(2.0 * kT, rel=1e-9)  # = T_paper
    assert float(hd.maxwell_speed_pdf(-1.0, kT)) == 0.0


def test_speed_pdf_matches_sampled_speeds():
    rng = np.random.default_rng(3)
    kT = 0.6
    c = np.hypot(*rng.normal(0.0, math.sqrt(kT), size=(2, 20_000)))

    def cdf(x):
        return np.array([integrate.quad(hd.maxwell_speed_pdf, 0, xi, args=(kT,))[0] for xi in x])

    grid = np.quantile(c, np.linspace(0.05, 0.95, 19))
    emp = np.searchsorted(np.sort(c), grid) / c.size
    np.testing.assert_allclose(cdf(grid), emp, atol=0.015)
    assert stats.kstest(c, lambda x: 1 - np.exp(-(x**2) / (2 * kT))).pvalue > 1e-3
