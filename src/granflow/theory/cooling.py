"""Free (homogeneous) cooling of inelastic disks in two dimensions (and, at the end, of
rough spheres in three: :func:`rough_sphere_coefficients`).

Smooth disks: Haff's law.  Rough disks with constant normal restitution ``e`` and constant
tangential restitution ``beta`` (our ``b`` in ``docs/model.md``: ``g_t' = -beta g_t``, -1 smooth,
0 the paper's "Type A", +1 perfectly rough) and reduced moment of inertia ``q = I/(m R^2)``
(our ``k``; 1/2 for uniform disks): the two-temperature mean-field theory of Huthmann &
Zippelius (1997) and Luding, Huthmann, McNamara & Zippelius (1998), written out here for
D = 2 (two translational degrees of freedom, one rotational).

Temperature conventions (all "per degree of freedom", energy units):

* ``T_tr = m <v^2> / 2 = m <u'^2> = m <v'^2>``: translational temperature; the translational
  kinetic energy per particle is ``T_tr`` (2 dof x T_tr/2).  With m = 1 (paper units),
  ``T_tr = kT/m = T_paper / 2``.
* ``T_rot = I <omega^2>``: rotational temperature; rotational energy per particle ``T_rot/2``
  (1 dof).  Equipartition means ``T_rot = T_tr``.

``omega0`` is always the Enskog collision frequency per particle
(:func:`granflow.theory.hard_disks.enskog_collision_frequency`) evaluated at the *initial*
translational temperature ``T_tr0``; the frequency at other times scales as
``omega_E(T_tr) = omega0 sqrt(T_tr / T_tr0)`` (density and g2 are constant in homogeneous
cooling).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

__all__ = [
    "haff_time_constant",
    "haff_temperature",
    "haff_collisions_per_particle",
    "RoughDiskCoefficients",
    "rough_disk_coefficients",
    "rough_disk_rates",
    "rough_disk_cooling",
    "rough_disk_temperatures_vs_collisions",
    "rough_disk_hcs_ratio",
    "rough_disk_hcs_time_constant",
    "rough_sphere_coefficients",
    "rough_sphere_hcs_ratio",
    "rough_sphere_temperatures_vs_collisions",
]


def _out(x):
    x = np.asarray(x, dtype=float)
    return x[()] if x.ndim == 0 else x


def _check_e(e):
    e = np.asarray(e, dtype=float)
    if np.any(e < 0.0) or np.any(e > 1.0):
        raise ValueError("normal restitution e must be in [0, 1]")
    return e


def haff_time_constant(e, omega0):
    """Haff time ``t0 = 4 / ((1 - e^2) omega0)`` of a freely cooling gas of smooth disks (2D).

    Energy balance (derivation, 2D, Maxwellian, molecular chaos): a collision of smooth equal
    disks destroys ``m (1 - e^2) g_n^2 / 4`` of kinetic energy.  Averaging over collisions
    (rate weight ``g_n``; ``int cos^3 = 4/3`` over the half circle; ``<|g|^3> = 3 (2T/m)^(3/2)
    sqrt(pi/2)`` for the 2D Gaussian relative velocity) gives, per particle,
    ``dE/dt = -(1 - e^2)/2 * omega_E(T) * T`` with ``E = T`` (two translational dof) and
    ``omega_E`` the 2D Enskog frequency.  So

        ``dT/dt = -((1 - e^2)/2) omega_E(T) T``,  ``omega_E(T) = omega0 sqrt(T/T0)``,

    whose solution is Haff's law ``T(t) = T0 / (1 + t/t0)^2`` with the t0 above.  This is the
    2D case of the general ``dT/dt = -((1 - e^2)/D) omega_E T`` (Haff, J. Fluid Mech. 134, 401
    (1983) for the t^-2 law; 2D prefactor as in Luding, Huthmann, McNamara & Zippelius, Phys.
    Rev. E 58, 3416 (1998), whose D = 2 normal-dissipation coefficient (1 - e^2)/4 multiplies
    G = 2 omega_E / sqrt(T); the paper itself could not be consulted here, the prefactor is
    derived above and checked numerically in tests/theory).

    ``omega0``: Enskog frequency at the initial temperature T0.  Returns inf for e = 1.

    >>> round(float(haff_time_constant(0.6, 1.0)), 6)   # 4 / 0.64
    6.25
    """
    e = _check_e(e)
    omega0 = np.asarray(omega0, dtype=float)
    with np.errstate(divide="ignore"):
        return _out(4.0 / ((1.0 - e**2) * omega0))


def haff_temperature(t, T0, e, omega0):
    """Haff's law for smooth inelastic disks: ``T(t) = T0 / (1 + t/t0)^2``.

    ``t0 = 4 / ((1 - e^2) omega0)`` (:func:`haff_time_constant`); ``T`` may be any temperature
    measure proportional to the translational kinetic energy (kT/m, T_paper, ...), ``omega0`` is
    the Enskog frequency at T0.  Asymptotically ``T ~ T0 t0^2 / t^2``.

    >>> round(float(haff_temperature(6.25, 1.0, 0.6, 1.0)), 6)   # t = t0: T0 / 4
    0.25
    """
    t = np.asarray(t, dtype=float)
    t0 = np.asarray(haff_time_constant(e, omega0), dtype=float)
    T0 = np.asarray(T0, dtype=float)
    return _out(T0 / (1.0 + t / t0) ** 2)


def haff_collisions_per_particle(t, e, omega0):
    """Mean number of collisions suffered per particle up to time t under Haff's law.

    ``s(t) = int_0^t omega_E dt' = omega0 t0 ln(1 + t/t0) = (4/(1 - e^2)) ln(1 + t/t0)``
    (each binary collision counts once for each of its two partners, so the number of
    collision events in a system of N disks is N s / 2).

    >>> round(float(haff_collisions_per_particle(6.25, 0.6, 1.0)), 5)   # 6.25 ln 2
    4.33217
    """
    t = np.asarray(t, dtype=float)
    omega0 = np.asarray(omega0, dtype=float)
    t0 = np.asarray(haff_time_constant(e, omega0), dtype=float)
    return _out(omega0 * t0 * np.log1p(t / t0))


class RoughDiskCoefficients(NamedTuple):
    """Dimensionless coefficients of the 2D rough-disk cooling equations (see
    :func:`rough_disk_coefficients`)."""

    eta: float
    A: float
    B: float
    C: float


def _rough_closure(e, beta, q):
    """``(e, eta, q)`` checked: ``eta = q (1 + beta) / (2 (1 + q))``, the tangential
    closure's share of the slip, the same for disks and spheres."""
    e = _check_e(e)
    beta = np.asarray(beta, dtype=float)
    q = np.asarray(q, dtype=float)
    if np.any(beta < -1.0) or np.any(beta > 1.0):
        raise ValueError("tangential restitution beta must be in [-1, 1]")
    if np.any(q <= 0.0):
        raise ValueError("reduced moment of inertia q must be positive")
    return e, q * (1.0 + beta) / (2.0 * (1.0 + q)), q


def rough_disk_coefficients(e, beta, q=0.5):
    """Coefficients of the two-temperature cooling equations of rough disks in 2D.

    ``eta = q (1 + beta) / (2 (1 + q))``
    ``A = (1 - e^2)/4 + eta (1 - eta)/2``
    ``B = eta^2 / (2 q)``
    ``C = (eta / (2 q)) (1 - eta / q)``

    entering (:func:`rough_disk_rates`)

        ``dT_tr/dt  = 2 omega_E(T_tr) (-A T_tr + B T_rot)``
        ``dT_rot/dt = 4 omega_E(T_tr) ( B T_tr - C T_rot)``

    This is the D = 2 form of Huthmann & Zippelius, Phys. Rev. E 56, R6275 (1997) and Luding,
    Huthmann, McNamara & Zippelius, Phys. Rev. E 58, 3416 (1998), written with
    ``G = 2 omega_E / sqrt(T_tr)``: ``dT_tr/dt = G(-A T_tr^(3/2) + B T_tr^(1/2) T_rot)``,
    ``dT_rot/dt = 2 G (B T_tr^(3/2) - C T_tr^(1/2) T_rot)``; the extra factor 2 in the rotational
    equation is the 2D count of one rotational against two translational degrees of freedom
    (in 3D, 3 and 3, it is absent and the eta-terms lose their factors 1/2).  The original
    papers could not be consulted here, so the coefficients were derived from scratch:

    Derivation.  Collision rule of ``docs/model.md``: impulse ``P = m (1+e)/2 g_n n +
    m eta g_t t`` on one partner (``m_t = m q / (2(1+q))``), spin kicks
    ``-eta g_t / (q R)`` on both, with ``g_t = v12.t + S``, ``S = R (w_1 + w_2)``.  Per
    collision ``dE_tr = m[-(1-e^2)/4 g_n^2 - eta(1-eta) g_t^2 + eta g_t S]`` and
    ``dE_rot = m[-eta g_t S + eta^2 g_t^2 / q]``.  Averaging with Maxwellians at T_tr and
    T_rot (``<S^2> = 2 T_rot/(q m)``), collision weight ``g_n``, and the half-circle integrals
    ``int cos^3 = 4/3``, ``int cos sin^2 = 2/3``, ``int cos = 2``, gives per particle
    ``dE_tr/dt = 2 omega_E (-A T_tr + B T_rot)`` and ``dE_rot/dt = 2 omega_E (B T_tr - C T_rot)``;
    with ``E_tr = T_tr`` and ``E_rot = T_rot/2`` these are the equations above.  Checks:
    beta = -1 gives eta = B = C = 0 (rotation decouples, Haff's law); e = 1, beta = 1 gives
    A = B = C (equipartition conserved, total energy ``T_tr + T_rot/2`` conserved); the
    coefficients are verified against a Monte Carlo average of the collision rule in
    tests/theory.

    >>> c = rough_disk_coefficients(0.6, 0.0, 0.5)   # the paper's Type A, e_p = 0.6
    >>> [round(float(v), 6) for v in c]
    [0.166667, 0.229444, 0.027778, 0.111111]
    """
    e, eta, q = _rough_closure(e, beta, q)
    A = (1.0 - e**2) / 4.0 + eta * (1.0 - eta) / 2.0
    B = eta**2 / (2.0 * q)
    C = eta / (2.0 * q) * (1.0 - eta / q)
    return RoughDiskCoefficients(_out(eta), _out(A), _out(B), _out(C))


def rough_disk_rates(T_tr, T_rot, e, beta, q, omega0, T_tr0):
    """Right-hand side ``(dT_tr/dt, dT_rot/dt)`` of the 2D rough-disk cooling equations.

    ``omega_E(T_tr) = omega0 sqrt(T_tr / T_tr0)``; equations and conventions in
    :func:`rough_disk_coefficients` and the module docstring.

    >>> [round(float(r), 6) for r in rough_disk_rates(1.0, 0.0, 0.6, -1.0, 0.5, 1.0, 1.0)]
    [-0.32, 0.0]
    """
    _, A, B, C = rough_disk_coefficients(e, beta, q)
    T_tr = np.asarray(T_tr, dtype=float)
    T_rot = np.asarray(T_rot, dtype=float)
    omega = np.asarray(omega0, dtype=float) * np.sqrt(np.maximum(T_tr, 0.0) / T_tr0)
    return _out(2.0 * omega * (-A * T_tr + B * T_rot)), _out(4.0 * omega * (B * T_tr - C * T_rot))


def rough_disk_cooling(t, T_tr0, T_rot0, e, beta, q=0.5, omega0=1.0, rtol=1e-10):
    """Integrate the 2D rough-disk cooling equations from ``(T_tr0, T_rot0)`` at t = 0.

    ``t``: array of output times (>= 0, any order); ``omega0``: Enskog frequency at T_tr0.
    Returns ``(T_tr(t), T_rot(t))``.  Integrated with scipy's ``solve_ivp`` (DOP853) in the
    well-scaled variables ``a = T_tr^(-1/2)`` and ``R = T_rot/T_tr``, which obey

        ``da/dt = (omega0/sqrt(T_tr0)) (A - B R)``
        ``dR/dt = (omega0/(sqrt(T_tr0) a)) (4B - (4C - 2A) R - 2B R^2)``

    (exactly equivalent to :func:`rough_disk_rates`; ``a`` grows linearly and R relaxes to
    :func:`rough_disk_hcs_ratio` in the homogeneous cooling state, so long times are cheap and
    accurate).  Requires T_tr0 > 0.

    >>> Ttr, Trot = rough_disk_cooling([0.0, 10.0], 1.0, 1.0, 1.0, 1.0)   # elastic, rough
    >>> [round(float(x), 8) for x in (Ttr[1], Trot[1])]
    [1.0, 1.0]
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if np.any(t < 0.0):
        raise ValueError("times must be >= 0")
    if T_tr0 <= 0.0 or T_rot0 < 0.0:
        raise ValueError("need T_tr0 > 0 and T_rot0 >= 0")
    _, A, B, C = (float(v) for v in rough_disk_coefficients(e, beta, q))
    k = float(omega0) / np.sqrt(T_tr0)

    def rhs(_t, y):
        a, R = y
        return [k * (A - B * R), (k / a) * (4.0 * B - (4.0 * C - 2.0 * A) * R - 2.0 * B * R**2)]

    y0 = [1.0 / np.sqrt(T_tr0), T_rot0 / T_tr0]
    t_end = float(t.max())
    if t_end == 0.0:
        return np.full_like(t, float(T_tr0)), np.full_like(t, float(T_rot0))
    sol = solve_ivp(
        rhs, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=1e-14, dense_output=True
    )
    if not sol.success:  # pragma: no cover - defensive
        raise RuntimeError(f"integration failed: {sol.message}")
    a, R = sol.sol(t)
    T_tr = 1.0 / a**2
    return T_tr, R * T_tr


def rough_disk_temperatures_vs_collisions(s, T_tr0, T_rot0, e, beta, q=0.5):
    """Closed-form ``(T_tr, T_rot)`` as functions of the collisions per particle s.

    With ``ds = omega_E(T_tr) dt`` (s = mean number of collisions suffered per particle; a
    system of N disks has performed N s / 2 collision events) the cooling equations become
    linear with constant coefficients,

        ``d/ds (T_tr, T_rot) = M (T_tr, T_rot)``,  ``M = [[-2A, 2B], [4B, -4C]]``,

    so ``(T_tr, T_rot)(s) = expm(M s) (T_tr0, T_rot0)``, independent of density and g2.  This is
    the natural comparison for an event-driven simulation that counts collisions.

    >>> Ttr, Trot = rough_disk_temperatures_vs_collisions(5.0, 1.0, 0.0, 0.6, -1.0)
    >>> round(float(Ttr), 6), float(Trot)   # smooth: exp(-2 * 0.16 * 5)
    (0.201897, 0.0)
    """
    s_arr = np.asarray(s, dtype=float)
    if np.any(s_arr < 0.0):
        raise ValueError("s must be >= 0")
    _, A, B, C = (float(v) for v in rough_disk_coefficients(e, beta, q))
    M = np.array([[-2.0 * A, 2.0 * B], [4.0 * B, -4.0 * C]])
    return _linear_evolution(M, s_arr, T_tr0, T_rot0)


def _linear_evolution(M, s_arr, T_tr0, T_rot0):
    """``(T_tr, T_rot)(s) = expm(M s) (T_tr0, T_rot0)`` at every ``s`` of ``s_arr``."""
    y0 = np.array([T_tr0, T_rot0], dtype=float)
    flat = s_arr.ravel()
    out = np.array([expm(M * si) @ y0 for si in flat]).reshape(flat.shape + (2,))
    return _out(out[..., 0].reshape(s_arr.shape)), _out(out[..., 1].reshape(s_arr.shape))


def rough_disk_hcs_ratio(e, beta, q=0.5):
    """Asymptotic ratio ``R = T_rot / T_tr`` in the homogeneous cooling state of rough disks (2D).

    Temperatures per degree of freedom (``T_tr = m<v^2>/2``, ``T_rot = I<omega^2>``; R = 1 is
    equipartition; the *energy* ratio is E_rot/E_tr = R/2 in 2D).  Setting
    ``d ln T_rot/dt = d ln T_tr/dt`` in the equations of :func:`rough_disk_coefficients` gives
    ``B R^2 + (2C - A) R - 2B = 0``, whose positive root is

        ``R = [(A - 2C) + sqrt((A - 2C)^2 + 8 B^2)] / (2 B)``.

    (For D = 3 the corresponding quadratic is ``B R^2 + (C - A) R - B = 0``; Huthmann &
    Zippelius 1997, Luding et al. 1998.)  Limits: e = 1, beta = 1 gives R = 1; beta -> -1
    (smooth) gives R -> infinity for e < 1, because the rotational energy is then conserved
    while the translational one decays: the function returns ``inf`` at beta = -1 (e < 1) and
    ``nan`` at beta = -1, e = 1 (nothing evolves, no unique ratio).

    >>> round(float(rough_disk_hcs_ratio(1.0, 1.0)), 12)
    1.0
    >>> round(float(rough_disk_hcs_ratio(0.6, 0.0)), 4)   # paper: Type A, e_p = 0.6, k = 1/2
    1.5502
    """
    _, A, B, C = rough_disk_coefficients(e, beta, q)
    A, B, C = (np.asarray(v, dtype=float) for v in (A, B, C))
    D = A - 2.0 * C
    safe_B = np.where(B > 0.0, B, 1.0)
    root = (D + np.sqrt(D**2 + 8.0 * B**2)) / (2.0 * safe_B)
    R = np.where(B > 0.0, root, np.where(A > 0.0, np.inf, np.nan))
    return _out(R)


def rough_disk_hcs_time_constant(e, beta, q=0.5, omega0=1.0):
    """Time constant tau of the homogeneous cooling state: ``T_tr = T_tr0 / (1 + t/tau)^2``.

    In the HCS ``R = T_rot/T_tr`` is constant (:func:`rough_disk_hcs_ratio`) and
    ``dT_tr/dt = -2 omega_E (A - B R) T_tr``, hence ``tau = 1 / (omega0 (A - B R))`` with
    ``omega0`` the Enskog frequency at T_tr0 (both temperatures then follow Haff-like t^-2
    laws).  Smooth limit (beta = -1, B = 0): ``tau = 4 / ((1 - e^2) omega0)``, Haff's t0.

    >>> round(float(rough_disk_hcs_time_constant(0.6, -1.0)), 6)   # = haff_time_constant
    6.25
    """
    _, A, B, _C = rough_disk_coefficients(e, beta, q)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    R = np.asarray(rough_disk_hcs_ratio(e, beta, q), dtype=float)
    rate = A - np.where(B > 0.0, B * np.where(np.isfinite(R), R, 0.0), 0.0)
    with np.errstate(divide="ignore"):
        return _out(1.0 / (np.asarray(omega0, dtype=float) * rate))


# ------------------------------------------------------------------ rough spheres (3D)
def rough_sphere_coefficients(e, beta, q=0.4):
    """Coefficients of the two-temperature cooling equations of rough spheres in 3D.

    ``eta = q (1 + beta) / (2 (1 + q))``
    ``A = (1 - e^2)/4 + eta (1 - eta)``
    ``B = eta^2 / q``
    ``C = (eta / q) (1 - eta / q)``

    entering, with three translational and three rotational degrees of freedom
    (``E_tr = 3 T_tr / 2``, ``E_rot = 3 T_rot / 2`` per particle, ``T_rot = I <w^2> / 3``),

        ``dE_tr/dt  = 2 omega_E(T_tr) (-A T_tr + B T_rot)``
        ``dE_rot/dt = 2 omega_E(T_tr) ( B T_tr - C T_rot)``

    the D = 3 form of Huthmann & Zippelius, Phys. Rev. E 56, R6275 (1997) and Luding et al.,
    Phys. Rev. E 58, 3416 (1998). As for disks (:func:`rough_disk_coefficients`), the
    papers were not at hand: the coefficients follow from averaging the collision rule of
    ``docs/model.md`` ("Spheres (3D)") over Maxwellians at T_tr and T_rot with the collision
    weight ``g_n`` (the slip now has two tangential components, which removes the 2D
    factors 1/2), and ``tests/theory/test_cooling.py`` checks them against a Monte Carlo
    average of that rule. Checks: beta = -1 decouples rotation and gives 3D Haff cooling
    (``dT/dt = -(1 - e^2)/3 omega_E T``); e = 1, beta = 1 gives A = B = C (energy conserved,
    equipartition a fixed point).

    >>> [round(float(v), 6) for v in rough_sphere_coefficients(0.8, 0.0, 0.4)]
    [0.142857, 0.212449, 0.05102, 0.229592]
    """
    e, eta, q = _rough_closure(e, beta, q)
    A = (1.0 - e**2) / 4.0 + eta * (1.0 - eta)
    B = eta**2 / q
    C = eta / q * (1.0 - eta / q)
    return RoughDiskCoefficients(_out(eta), _out(A), _out(B), _out(C))


def rough_sphere_hcs_ratio(e, beta, q=0.4):
    """Asymptotic ratio ``R = T_rot / T_tr`` (per degree of freedom) in the homogeneous
    cooling state of rough spheres (3D): the positive root of ``B R^2 + (C - A) R - B = 0``
    (:func:`rough_sphere_coefficients`),

        ``R = [(A - C) + sqrt((A - C)^2 + 4 B^2)] / (2 B)``.

    ``inf`` for smooth inelastic spheres (beta = -1, e < 1), ``nan`` for smooth elastic ones.

    >>> round(float(rough_sphere_hcs_ratio(1.0, 1.0)), 12)
    1.0
    >>> round(float(rough_sphere_hcs_ratio(0.8, 0.0, 0.4)), 4)
    0.846
    """
    _, A, B, C = rough_sphere_coefficients(e, beta, q)
    A, B, C = (np.asarray(v, dtype=float) for v in (A, B, C))
    D = A - C
    safe_B = np.where(B > 0.0, B, 1.0)
    root = (D + np.sqrt(D**2 + 4.0 * B**2)) / (2.0 * safe_B)
    return _out(np.where(B > 0.0, root, np.where(A > 0.0, np.inf, np.nan)))


def rough_sphere_temperatures_vs_collisions(s, T_tr0, T_rot0, e, beta, q=0.4):
    """``(T_tr, T_rot)`` of rough spheres as functions of the collisions per particle s:
    with ``ds = omega_E dt`` the 3D equations are linear,
    ``d/ds (T_tr, T_rot) = (4/3) [[-A, B], [B, -C]] (T_tr, T_rot)``.

    >>> Ttr, Trot = rough_sphere_temperatures_vs_collisions(3.0, 1.0, 0.0, 0.6, -1.0)
    >>> round(float(Ttr), 6), float(Trot)   # smooth: exp(-(4/3) (1 - e^2)/4 * 3)
    (0.527292, 0.0)
    """
    s_arr = np.asarray(s, dtype=float)
    if np.any(s_arr < 0.0):
        raise ValueError("s must be >= 0")
    _, A, B, C = (float(v) for v in rough_sphere_coefficients(e, beta, q))
    return _linear_evolution((4.0 / 3.0) * np.array([[-A, B], [B, -C]]), s_arr, T_tr0, T_rot0)
