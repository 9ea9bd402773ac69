"""Tests of granflow.theory.equations_of_state and granflow.theory.packings."""

import math

import numpy as np
import pytest

from granflow.theory import equations_of_state as eos
from granflow.theory import hard_disks as hd
from granflow.theory import packings as pk


# ------------------------------------------------------------------ chi(nu), paper eq. (1)
@pytest.mark.parametrize("f", [eos.chi_jenkins_savage, eos.chi_kanatani, eos.chi_ogawa])
def test_unverified_theories_refuse(f):
    with pytest.raises(NotImplementedError, match="could not be verified"):
        f(0.5)


@pytest.mark.parametrize("nu", [0.1, 0.4, 0.65])
def test_chi_elastic_disks_from_explicit_units(nu):
    # Paper units: R = 1, m = 1, rho_p = m / (pi R^2); pressure P = n kT Z (2D hard disks)
    R, m, t_paper = 1.0, 1.0, 0.8
    n = nu / (math.pi * R**2)
    kT = m * t_paper / 2.0
    P = n * kT * float(hd.kolafa_rottner_Z(nu))
    rho_p = m / (math.pi * R**2)
    chi = P / (rho_p * t_paper)
    assert float(eos.chi_enskog_disks(nu, e=1.0)) == pytest.approx(chi, rel=1e-12)
    assert float(eos.chi_from_pressure(P / rho_p, t_paper)) == pytest.approx(chi, rel=1e-12)


def test_chi_dilute_limit_and_inelastic_scaling():
    for e in (0.0, 0.6, 1.0):
        assert float(eos.chi_enskog_disks(1e-7, e=e)) / 1e-7 == pytest.approx(0.5, rel=1e-6)
    nu = np.linspace(0.05, 0.65, 13)
    coll_e = eos.chi_enskog_disks(nu, e=0.6) - nu / 2
    coll_1 = eos.chi_enskog_disks(nu, e=1.0) - nu / 2
    np.testing.assert_allclose(coll_e / coll_1, 1.6 / 2.0, rtol=1e-12)
    chi_h = eos.chi_enskog_disks(nu, e=1.0, g2=hd.henderson_g2)
    np.testing.assert_allclose(chi_h, nu * hd.henderson_Z(nu) / 2, rtol=1e-12)
    with pytest.raises(ValueError):
        eos.chi_enskog_disks(0.3, e=1.5)


def test_plot_asymptote_is_close_packing():
    assert eos.NU_PLOT_ASYMPTOTE == pytest.approx(pk.NU_HEX, abs=5e-3)


# ------------------------------------------------------------------ reference packings
def test_square_and_hexagonal_packing_from_unit_cells():
    d = 2.0  # diameter, R = 1
    disk = math.pi * (d / 2) ** 2
    assert pk.NU_SQUARE == pytest.approx(disk / d**2)
    assert pk.NU_HEX == pytest.approx(disk / (math.sqrt(3) / 2 * d**2))
    assert pk.NU_HEX == pytest.approx(0.9069, abs=5e-5)
    assert hd.NU_CLOSE_PACKED == pytest.approx(pk.NU_HEX)


def test_sliding_block_packings():
    k = np.arange(1, 50)
    nu = pk.nu_sliding_blocks(k)
    assert float(nu[0]) == pytest.approx(pk.NU_SQUARE)
    assert float(nu[1]) == pytest.approx(pk.NU_M_DERIVED)
    assert np.all(np.diff(nu) > 0) and np.all(nu < pk.NU_HEX)
    assert float(pk.nu_sliding_blocks(1e7)) == pytest.approx(pk.NU_HEX, rel=1e-6)
    assert pk.NU_SQUARE < pk.NU_M_DERIVED < pk.NU_HEX
    with pytest.raises(ValueError):
        pk.nu_sliding_blocks(0)


def _min_distance_double_rows(s, dy, H, shift, d=1.0, n=7):
    """Minimum centre distance in a periodic stack of double-row blocks (in-row spacing s,
    block rows dy apart and staggered by s/2, blocks H apart), upper block shifted by shift."""
    xs = np.arange(-n, n + 1) * s
    pts = []
    for b in range(2):
        off = b * shift
        pts.append(np.column_stack([xs + off, np.full_like(xs, b * H)]))
        pts.append(np.column_stack([xs + off + s / 2, np.full_like(xs, b * H + dy)]))
    pts = np.vstack(pts)
    diff = pts[:, None, :] - pts[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    return dist[dist > 1e-12].min()


def test_double_row_sliding_geometry_by_brute_force():
    d = 1.0
    best = 0.0
    for s in np.linspace(d, 2 * d, 201):  # in-row spacing of a block
        dy = math.sqrt(max(d * d - s * s / 4, 0.0))  # tightest staggered second row
        H = dy + d  # slip line: next block's first row one diameter above
        shifts = np.linspace(0.0, s, 41)
        assert min(_min_distance_double_rows(s, dy, H, sh) for sh in shifts) >= d - 1e-12
        # squeeze the slip gap by 1 %: some sliding offset now overlaps
        squeezed = min(_min_distance_double_rows(s, dy, dy + 0.99 * d, sh) for sh in shifts)
        assert squeezed < d
        best = max(best, 2 * math.pi * (d / 2) ** 2 / (s * H))
    assert best == pytest.approx(pk.NU_M_DERIVED, rel=1e-12)


# ------------------------------------------------------------------ 3D conversions
def test_nu3d_equalises_interparticle_spacing():
    R = 1.0
    nu = np.linspace(0.05, 0.9, 18)
    nu3 = pk.nu3d_from_nu(nu)
    spacing_2d = R * np.sqrt(math.pi / nu)  # n2^(-1/2), n2 = nu / (pi R^2)
    spacing_3d = R * (4 * math.pi / (3 * nu3)) ** (1 / 3)  # n3^(-1/3), n3 = nu3 / (4/3 pi R^3)
    np.testing.assert_allclose(spacing_2d, spacing_3d, rtol=1e-12)
    np.testing.assert_allclose(pk.nu_from_nu3d(nu3), nu, rtol=1e-12)


def test_printed_fig11_abscissa_is_not_the_inverse():
    nu = np.linspace(0.1, 0.9, 9)
    printed = pk.nu_from_nu3d_as_printed(pk.nu3d_from_nu(nu))
    np.testing.assert_allclose(printed, nu ** (9 / 4) * math.pi ** (-1 / 4), rtol=1e-12)
    assert np.all(np.abs(printed - nu) > 0.05)


def test_mass_flow_rate_3d():
    nu = np.array([0.2, 0.7])
    u = np.array([3.0, 1.5])
    np.testing.assert_allclose(pk.mass_flow_rate_3d(nu, u), pk.nu3d_from_nu(nu) * u)


def test_t_paper_from_isotropic_3d_fluctuations():
    rng = np.random.default_rng(4)
    c = rng.normal(0.0, 0.9, size=(300_000, 3))
    c2_3d = np.mean(np.sum(c**2, axis=1))
    t2d = np.mean(c[:, 0] ** 2 + c[:, 1] ** 2)
    assert float(pk.t_paper_from_3d_theory(c2_3d)) == pytest.approx(t2d, rel=1e-2)
