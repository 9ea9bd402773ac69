"""Elastic hard-disk fluid in two dimensions: equations of state, contact value of the pair
correlation, Enskog collision frequency and the 2D Maxwell-Boltzmann distribution.

Conventions used throughout this module
---------------------------------------
* ``nu`` is the area (solid) fraction, ``nu = n * pi * sigma**2 / 4`` with ``n`` the number of
  disks per unit area and ``sigma`` the disk *diameter* (``sigma = 2 R``; in the paper's units
  ``R = 1`` so ``sigma = 2``).
* ``Z = P A / (N k T)`` is the compressibility factor of the elastic hard-disk fluid.
* ``g2`` is the pair correlation function at contact, g(sigma+).  For hard disks the virial
  theorem gives exactly ``Z = 1 + 2 nu g2`` (see :func:`enskog_collision_frequency` for the
  derivation), which is how every ``*_g2`` function below is made consistent with its EOS.
* Temperatures: ``kT_over_m`` is ``k T / m``, the mean square velocity *per translational degree
  of freedom*, ``<u'^2> = <v'^2> = kT/m``.  The paper's "translational temperature"
  ``T_paper = <u'^2> + <v'^2>`` is twice that: ``T_paper = 2 kT/m`` (see
  :func:`kT_over_m_from_t_paper`).

All functions are vectorised over numpy arrays; scalar input gives a numpy scalar.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "NU_CLOSE_PACKED",
    "HARD_DISK_REDUCED_VIRIAL_COEFFICIENTS",
    "KOLAFA_ROTTNER_2006_COEFFICIENTS",
    "number_density_from_nu",
    "nu_from_number_density",
    "henderson_Z",
    "henderson_g2",
    "kolafa_rottner_Z",
    "kolafa_rottner_g2",
    "liu_Z",
    "liu_g2",
    "virial_Z",
    "virial_g2",
    "g2_from_Z",
    "Z_from_g2",
    "kT_over_m_from_t_paper",
    "t_paper_from_kT_over_m",
    "enskog_collision_frequency",
    "enskog_collision_frequency_from_nu",
    "maxwell_component_pdf",
    "maxwell_speed_pdf",
    "maxwell_mean_speed",
]

#: Close-packed (hexagonal) area fraction of equal disks, pi / (2 sqrt 3) = 0.9069...
NU_CLOSE_PACKED = math.pi / (2.0 * math.sqrt(3.0))

#: Reduced virial coefficients of hard disks, ``B_n / B_2**(n-1)`` for n = 2..10, with
#: ``B_2 = pi sigma^2 / 2``.  Source: N. Clisby and B. M. McCoy, "Ninth and tenth order virial
#: coefficients for hard spheres in D dimensions", J. Stat. Phys. 122, 15-57 (2006), Table 1,
#: column D = 2 (transcribed from the copy of that table on SklogWiki, "Hard sphere: virial
#: coefficients").  B_3 and B_4 are known exactly: B_3/B_2^2 = 4/3 - sqrt(3)/pi and
#: B_4/B_2^3 = 2 - 9 sqrt(3)/(2 pi) + 10/pi^2 (the tests check the table against these).
#: Statistical uncertainties in the last digits (B_5..B_10): (1), (42), (43), (34), (35), (80).
HARD_DISK_REDUCED_VIRIAL_COEFFICIENTS: dict[int, float] = {
    2: 1.0,
    3: 0.782004,
    4: 0.53223180,
    5: 0.33355604,
    6: 0.1988425,
    7: 0.1148728,
    8: 0.0649930,
    9: 0.0362193,
    10: 0.0199537,
}

#: Coefficients ``C_k`` of the Kolafa & Rottner (2006) hard-disk EOS,
#: ``Z = sum_k C_k x**k`` with ``x = nu / (1 - nu)`` (their fit to the known virial
#: coefficients plus their MD data up to reduced density n sigma^2 = 0.90, i.e. nu = 0.707).
#: See :func:`kolafa_rottner_Z` for provenance and the checks performed.
KOLAFA_ROTTNER_2006_COEFFICIENTS: dict[int, float] = {
    0: 1.0,
    1: 2.0,
    2: 1.12801775,
    3: 0.00181895291,
    4: -0.0526134737,
    5: 0.0504960168,
    6: -0.0325537792,
    7: 0.0134578632,
    8: 0.00140888182,
    9: -0.00834273601,
    10: 0.00694127367,
    11: -0.00262254723,
    12: 0.000355746352,
    22: -5.24672938e-9,
    57: 5.88054639e-23,
}


def _scalar_or_array(x: np.ndarray):
    """Return a numpy scalar for 0-d arrays, the array otherwise."""
    return x[()] if x.ndim == 0 else x


def _area_fraction(nu) -> np.ndarray:
    nu = np.asarray(nu, dtype=float)
    if np.any(nu < 0.0) or np.any(nu >= 1.0):
        raise ValueError("area fraction nu must satisfy 0 <= nu < 1")
    return nu


def number_density_from_nu(nu, sigma):
    """Number of disks per unit area, ``n = 4 nu / (pi sigma^2)``.

    ``sigma`` is the disk diameter (2 in the paper's units, where R = 1).

    >>> round(float(number_density_from_nu(np.pi / 4, 1.0)), 12)
    1.0
    """
    nu = np.asarray(nu, dtype=float)
    return _scalar_or_array(4.0 * nu / (math.pi * np.asarray(sigma, dtype=float) ** 2))


def nu_from_number_density(n, sigma):
    """Area fraction ``nu = n pi sigma^2 / 4`` of disks of diameter ``sigma``.

    >>> round(float(nu_from_number_density(1.0, 1.0)), 6)
    0.785398
    """
    n = np.asarray(n, dtype=float)
    return _scalar_or_array(n * math.pi * np.asarray(sigma, dtype=float) ** 2 / 4.0)


def henderson_Z(nu):
    """Henderson's compressibility factor of the hard-disk fluid.

    ``Z = (1 + nu^2/8) / (1 - nu)^2``

    Source: D. Henderson, "A simple equation of state for hard discs", Mol. Phys. 30, 971-972
    (1975), Eq. (5).  Low-density expansion ``Z = 1 + 2 nu + 3.125 nu^2 + 4.25 nu^3 + ...``
    (exact: 2, 3.12802, 4.25785), i.e. B_2 and B_4 to 0.2 %; accurate to about 1 % for
    nu <= 0.6 and increasingly too high in the dense fluid (about +3.6 % at nu = 0.67 against
    the event-chain Monte Carlo data of Li et al., J. Chem. Phys. 157, 234111 (2022)).

    Parameters
    ----------
    nu : array_like
        Area fraction, 0 <= nu < 1.

    Returns
    -------
    Z : ndarray or numpy scalar, dimensionless.

    >>> round(float(henderson_Z(0.5)), 4)   # (1 + 0.25/8) / 0.25
    4.125
    """
    nu = _area_fraction(nu)
    return _scalar_or_array((1.0 + nu**2 / 8.0) / (1.0 - nu) ** 2)


def henderson_g2(nu):
    """Contact value of the pair correlation consistent with :func:`henderson_Z`.

    ``g2 = (1 - 7 nu/16) / (1 - nu)^2``, which is ``(Z - 1) / (2 nu)`` for Henderson's Z
    (Henderson 1975, Mol. Phys. 30, 971).

    >>> round(float(henderson_g2(0.5)), 4)   # (1 - 7/32) / 0.25
    3.125
    """
    nu = _area_fraction(nu)
    return _scalar_or_array((1.0 - 7.0 * nu / 16.0) / (1.0 - nu) ** 2)


def kolafa_rottner_Z(nu):
    """Kolafa & Rottner (2006) simulation-based compressibility factor of the hard-disk fluid.

    ``Z = sum_k C_k x^k``,  ``x = nu / (1 - nu)``,  coefficients
    :data:`KOLAFA_ROTTNER_2006_COEFFICIENTS` (powers 0-12, 22 and 57).

    Source: J. Kolafa and M. Rottner, "Simulation-based equation of state of the hard disk
    fluid and prediction of higher-order virial coefficients", Mol. Phys. 104, 3435-3441 (2006)
    (arXiv:cond-mat/0608356); the fit with maximum reduced density n sigma^2 = 0.90
    (nu = 0.707).  Valid for the stable fluid, nu <~ 0.70; do not use it in the
    fluid-hexatic coexistence region (0.700 < nu < 0.716) or beyond.

    Provenance, honestly: the original paper was not accessible here; the coefficients were
    transcribed from a secondary implementation that attributes them to that paper.  They were
    then checked independently: their expansion in nu reproduces the exact B_2..B_4 and the
    Clisby-McCoy B_5..B_10 (:data:`HARD_DISK_REDUCED_VIRIAL_COEFFICIENTS`) to within the latter's
    uncertainties, and Z agrees to better than 0.1 % with the event-chain Monte Carlo pressures
    of Li, Nishikawa, Hoellmer, Carillo, Maggs & Krauth, J. Chem. Phys. 157, 234111 (2022), at
    nu = 0.670-0.690 (see tests/theory).  Equation number in the original: not verified.

    >>> round(float(kolafa_rottner_Z(0.5)), 4)   # x = 1: the sum of the coefficients
    4.1064
    """
    nu = _area_fraction(nu)
    x = nu / (1.0 - nu)
    z = np.zeros_like(x)
    for k, c in KOLAFA_ROTTNER_2006_COEFFICIENTS.items():
        z = z + c * x**k
    return _scalar_or_array(z)


def kolafa_rottner_g2(nu):
    """Contact value ``g2 = (Z - 1) / (2 nu)`` consistent with :func:`kolafa_rottner_Z`.

    Evaluated without the 0/0 at nu = 0:
    ``(Z - 1)/(2 nu) = sum_{k>=1} C_k x^(k-1) / (2 (1 - nu))``, which tends to 1 as nu -> 0.

    >>> round(float(kolafa_rottner_g2(0.0)), 12)
    1.0
    >>> round(float(kolafa_rottner_g2(0.5)), 4)   # (4.10636 - 1) / 1
    3.1064
    """
    nu = _area_fraction(nu)
    x = nu / (1.0 - nu)
    s = np.zeros_like(x)
    for k, c in KOLAFA_ROTTNER_2006_COEFFICIENTS.items():
        if k >= 1:
            s = s + c * x ** (k - 1)
    return _scalar_or_array(s / (2.0 * (1.0 - nu)))


def liu_Z(nu):
    """Liu's compressibility factor for the stable hard-disk fluid.

    ``Z = (1 + nu^2/8 + nu^3/18 - 4 nu^4/21) / (1 - nu)^2``

    Source: H. Liu, "Global equation of state and phase transitions of the hard disc systems",
    arXiv:2010.10624 (2020), Eq. (1) (fluid branch; the formula as entered by the author on the
    SklogWiki page "Liu hard disk equation of state"; a journal version in Mol. Phys. (2021) is
    reported but was not checked here).  This is only Liu's fluid branch: it agrees with
    Kolafa-Rottner to 0.1 % for nu <= 0.6 and 0.4 % at 0.65, but overshoots the Li et al.
    (2022) Monte Carlo data by 1.5 % at nu = 0.67, 2.7 % at 0.68 and 5 % at 0.69, where Liu's
    global EOS adds a separate liquid-hexatic term (not implemented here).  Use it for
    nu <~ 0.65, as an independent check of :func:`kolafa_rottner_Z`.

    >>> round(float(liu_Z(0.5)), 4)   # (1 + 1/32 + 1/144 - 4/336) / 0.25
    4.1052
    """
    nu = _area_fraction(nu)
    num = 1.0 + nu**2 / 8.0 + nu**3 / 18.0 - 4.0 * nu**4 / 21.0
    return _scalar_or_array(num / (1.0 - nu) ** 2)


def liu_g2(nu):
    """Contact value ``(Z - 1)/(2 nu)`` consistent with :func:`liu_Z`.

    ``g2 = (1 - 7 nu/16 + nu^2/36 - 2 nu^3/21) / (1 - nu)^2``  (algebra from liu_Z).

    >>> round(float(liu_g2(0.0)), 12)
    1.0
    """
    nu = _area_fraction(nu)
    num = 1.0 - 7.0 * nu / 16.0 + nu**2 / 36.0 - 2.0 * nu**3 / 21.0
    return _scalar_or_array(num / (1.0 - nu) ** 2)


def _virial_sum(nu, n_max: int, first: float, drop: int) -> np.ndarray:
    """``first + sum_{n=2}^{n_max} (B_n / B_2^(n-1)) (2 nu)^(n - drop)``: the virial
    series of Z (``first = 1``, ``drop = 1``) or of its contact value (0, 2)."""
    if not 2 <= n_max <= 10:
        raise ValueError("n_max must be between 2 and 10")
    nu = _area_fraction(nu)
    y = 2.0 * nu
    s = np.full_like(nu, first)
    for n in range(2, n_max + 1):
        s = s + HARD_DISK_REDUCED_VIRIAL_COEFFICIENTS[n] * y ** (n - drop)
    return s


def virial_Z(nu, n_max: int = 10):
    """Truncated virial series of the hard-disk fluid.

    ``Z = 1 + sum_{n=2}^{n_max} (B_n / B_2^(n-1)) (2 nu)^(n-1)``, since ``rho B_2 = 2 nu``.
    Coefficients: Clisby & McCoy (2006), J. Stat. Phys. 122, 15, Table 1
    (:data:`HARD_DISK_REDUCED_VIRIAL_COEFFICIENTS`).  The truncation error at n_max = 10 is
    about 1e-4 relative at nu = 0.3 and grows quickly above nu ~ 0.5; use it as a low-density
    reference, not as an EOS for the dense fluid.

    >>> round(float(virial_Z(0.1, n_max=3)), 6)   # 1 + 0.2 + 0.782004 * 0.04
    1.23128
    """
    return _scalar_or_array(_virial_sum(nu, n_max, 1.0, 1))


def virial_g2(nu, n_max: int = 10):
    """Contact value ``(Z - 1)/(2 nu)`` of the truncated virial series :func:`virial_Z`.

    >>> round(float(virial_g2(0.0)), 12)
    1.0
    """
    return _scalar_or_array(_virial_sum(nu, n_max, 0.0, 2))


def g2_from_Z(Z, nu):
    """Contact value of g(r) from a hard-disk compressibility factor: ``g2 = (Z - 1)/(2 nu)``.

    This is the exact virial-theorem relation for hard disks (derivation in
    :func:`enskog_collision_frequency`).  Undefined at nu = 0 (where g2 -> 1).

    >>> round(float(g2_from_Z(4.125, 0.5)), 4)
    3.125
    """
    Z = np.asarray(Z, dtype=float)
    nu = np.asarray(nu, dtype=float)
    return _scalar_or_array((Z - 1.0) / (2.0 * nu))


def Z_from_g2(g2, nu):
    """Hard-disk compressibility factor from the contact value: ``Z = 1 + 2 nu g2``.

    >>> round(float(Z_from_g2(3.125, 0.5)), 4)
    4.125
    """
    g2 = np.asarray(g2, dtype=float)
    nu = np.asarray(nu, dtype=float)
    return _scalar_or_array(1.0 + 2.0 * nu * g2)


def kT_over_m_from_t_paper(t_paper):
    """Convert the paper's temperature to ``kT/m`` (per translational degree of freedom).

    Campbell & Brennen (1985) define the translational temperature as
    ``T_paper = <u'^2> + <v'^2>`` (in units of gR), the sum over the two translational degrees of
    freedom; with equipartition ``<u'^2> = <v'^2> = kT/m``, so ``kT/m = T_paper / 2``.

    >>> float(kT_over_m_from_t_paper(3.0))
    1.5
    """
    return _scalar_or_array(np.asarray(t_paper, dtype=float) / 2.0)


def t_paper_from_kT_over_m(kT_over_m):
    """Inverse of :func:`kT_over_m_from_t_paper`: ``T_paper = <u'^2> + <v'^2> = 2 kT/m``.

    >>> float(t_paper_from_kT_over_m(1.5))
    3.0
    """
    return _scalar_or_array(2.0 * np.asarray(kT_over_m, dtype=float))


def enskog_collision_frequency(n, sigma, kT_over_m, g2):
    """Enskog collision frequency per particle of a 2D gas of disks.

    ``omega_E = 2 n sigma g2 sqrt(pi kT/m)``

    ``n``: number density (per unit area); ``sigma``: diameter; ``kT_over_m``: kT/m per
    translational degree of freedom (= T_paper / 2, see :func:`kT_over_m_from_t_paper`);
    ``g2``: pair correlation at contact (e.g. :func:`kolafa_rottner_g2`).  Units: 1/time in
    whatever units n, sigma, kT/m carry (paper units: sqrt(g/R)).

    Derivation (molecular chaos with Enskog's factor g2, Maxwellian velocities).  Partner disks
    sit at contact on a circle of radius sigma around a test disk.  Through the arc element
    ``sigma dtheta`` the rate of arrivals with relative velocity v12 is
    ``n g2 (v12.nhat) Theta(v12.nhat) sigma dtheta``.  With ``v12.nhat = |v12| cos theta`` and
    ``int_{-pi/2}^{pi/2} cos theta dtheta = 2`` the rate per particle is
    ``omega_E = 2 n g2 sigma <|v12|>``.  The relative velocity of two independent 2D
    Maxwellians is Gaussian with variance ``2 kT/m`` per component, so its mean modulus
    (Rayleigh distribution) is ``sqrt(2 kT/m) sqrt(pi/2) = sqrt(pi kT/m)``, giving the formula.
    In terms of the area fraction: ``omega_E = (8/sqrt(pi)) nu g2 sqrt(kT/m) / sigma``
    (the 2D "Enskog time" t_E^-1 used by Luding and co-workers, e.g. Luding, Huthmann,
    McNamara & Zippelius, Phys. Rev. E 58, 3416 (1998)).

    Check against the virial theorem: each elastic collision transfers normal momentum
    ``m g_n`` at separation sigma; the collision-weighted mean of g_n is
    ``<g_n^2>/<g_n> = sqrt(pi kT/m)``; the collisional pressure is
    ``(1/(2A)) (N omega_E / 2) sigma m sqrt(pi kT/m)``, i.e.
    ``Z - 1 = omega_E sigma sqrt(pi m/(kT)) / 4 = 2 nu g2``.  So this prefactor and
    ``Z = 1 + 2 nu g2`` are the same statement (tested in tests/theory).

    >>> round(float(enskog_collision_frequency(1.0, 1.0, 1.0 / np.pi, 1.0)), 12)
    2.0
    """
    n = np.asarray(n, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    kT = np.asarray(kT_over_m, dtype=float)
    g2 = np.asarray(g2, dtype=float)
    return _scalar_or_array(2.0 * n * sigma * g2 * np.sqrt(math.pi * kT))


def enskog_collision_frequency_from_nu(nu, sigma, kT_over_m, g2):
    """Enskog collision frequency in terms of the area fraction.

    ``omega_E = (8 / sqrt(pi)) nu g2 sqrt(kT/m) / sigma`` (same as
    :func:`enskog_collision_frequency` with ``n = 4 nu / (pi sigma^2)``).

    >>> round(float(enskog_collision_frequency_from_nu(np.pi / 4, 1.0, 1.0 / np.pi, 1.0)), 12)
    2.0
    """
    n = number_density_from_nu(nu, sigma)
    return enskog_collision_frequency(n, sigma, kT_over_m, g2)


def maxwell_component_pdf(u, kT_over_m):
    """Maxwell-Boltzmann pdf of one velocity component (any dimension).

    ``f(u) = exp(-u^2 / (2 kT/m)) / sqrt(2 pi kT/m)``; variance kT/m = T_paper / 2.

    >>> round(float(maxwell_component_pdf(0.0, 1.0 / (2 * np.pi))), 12)
    1.0
    """
    u = np.asarray(u, dtype=float)
    s2 = np.asarray(kT_over_m, dtype=float)
    return _scalar_or_array(np.exp(-(u**2) / (2.0 * s2)) / np.sqrt(2.0 * math.pi * s2))


def maxwell_speed_pdf(c, kT_over_m):
    """Maxwell-Boltzmann pdf of the speed ``c = |v|`` in two dimensions (Rayleigh).

    ``f(c) = (c / (kT/m)) exp(-c^2 / (2 kT/m))`` for c >= 0 (0 for c < 0); ``<c^2> = 2 kT/m``
    (= T_paper), ``<c> = sqrt(pi kT / (2 m))``.  In terms of the paper's temperature:
    ``f(c) = (2 c / T_paper) exp(-c^2 / T_paper)``.

    >>> round(float(maxwell_speed_pdf(1.0, 1.0)), 6)   # exp(-1/2)
    0.606531
    """
    c = np.asarray(c, dtype=float)
    s2 = np.asarray(kT_over_m, dtype=float)
    f = np.where(c >= 0.0, (c / s2) * np.exp(-(c**2) / (2.0 * s2)), 0.0)
    return _scalar_or_array(f)


def maxwell_mean_speed(kT_over_m):
    """Mean speed of the 2D Maxwell-Boltzmann distribution, ``<c> = sqrt(pi kT / (2 m))``.

    >>> round(float(maxwell_mean_speed(2.0 / np.pi)), 12)
    1.0
    """
    return _scalar_or_array(np.sqrt(math.pi * np.asarray(kT_over_m, dtype=float) / 2.0))
