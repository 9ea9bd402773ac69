"""Granular "equations of state" chi(nu) for the paper's Fig. 4.

Campbell & Brennen (1985), eq. (1): ``P = chi(nu) (<u'^2> + <v'^2>)``, with P the (2D)
pressure in units of ``rho_p g R`` (``rho_p = m / (pi R^2)``, the areal density of the disk
material, ``docs/model.md``) and the temperature ``T_paper = <u'^2> + <v'^2>`` in units of ``gR``.
So

    ``chi = P / (rho_p T_paper)``   (dimensionless).

The paper compares its measured chi with the theories of Jenkins & Savage (1983), Kanatani
(1979) and Ogawa, Umemura & Oshima (1980).  Their formulas could NOT be verified from the
sources available to the developers (none of the three papers, nor a secondary source quoting
their pressure expressions, was accessible); the corresponding functions raise
``NotImplementedError`` with what is needed, rather than implement a guess.

What *is* provided is the 2D dense-gas (Enskog) kinetic-theory pressure of inelastic disks,
:func:`chi_enskog_disks`, derived below, which is the 2D analogue of the structure of the
Jenkins-Savage-type theories, and the elastic hard-disk limit of it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .hard_disks import kolafa_rottner_g2

__all__ = [
    "NU_PLOT_ASYMPTOTE",
    "chi_from_pressure",
    "chi_enskog_disks",
    "chi_jenkins_savage",
    "chi_kanatani",
    "chi_ogawa",
]

#: Close-packing value used by Campbell & Brennen (1985) to plot the Kanatani and Ogawa et al.
#: equations of state, whose asymptote those theories leave unspecified ("nu = 0.91 is used in
#: plotting data from both these theories", Section 4).
NU_PLOT_ASYMPTOTE = 0.91


def _out(x):
    x = np.asarray(x, dtype=float)
    return x[()] if x.ndim == 0 else x


def chi_from_pressure(P, t_paper):
    """Measured equation-of-state value ``chi = P / T_paper`` (paper eq. 1).

    ``P`` in units of ``rho_p g R`` (e.g. the overburden ``cos(alpha) int_y^top nu dy``),
    ``t_paper = <u'^2> + <v'^2>`` in units of gR.

    >>> float(chi_from_pressure(2.0, 0.5))
    4.0
    """
    return _out(np.asarray(P, dtype=float) / np.asarray(t_paper, dtype=float))


def chi_enskog_disks(nu, e=1.0, g2: Callable = kolafa_rottner_g2):
    """chi(nu) of the 2D Enskog (dense-gas kinetic theory) pressure of inelastic disks.

    ``chi = (nu / 2) [1 + (1 + e) nu g2(nu)]``

    Derivation (labelled: derived here, not quoted).  Streaming part: ``P_k = n m kT/m`` with
    ``n = nu / (pi R^2)``, so ``P_k / rho_p = nu kT/m = nu T_paper / 2``.  Collisional part: for
    elastic disks the virial theorem gives ``P_c = n kT 2 nu g2`` (``Z = 1 + 2 nu g2``, see
    :func:`granflow.theory.hard_disks.enskog_collision_frequency`); an inelastic collision
    transfers normal momentum ``(1+e) m g_n / 2`` instead of ``m g_n``, so under molecular chaos
    with Maxwellian velocities ``P_c = n kT (1+e) nu g2``.  Dividing by ``rho_p T_paper`` gives
    the formula; at e = 1 it is ``nu Z(nu) / 2`` for the elastic hard-disk fluid.  The same
    structure (kinetic + (1+e)-weighted collisional term) is that of the dense-gas theories of
    inelastic particles the paper cites (Jenkins & Savage 1983 for spheres); the 2D disk
    version appears in the kinetic theory of inelastic disks of Jenkins & Richman, Phys.
    Fluids 28, 3485 (1985) -- not checked against that paper here.

    Parameters
    ----------
    nu : array_like
        Area fraction.
    e : float
        Normal coefficient of restitution (paper: e_p = 0.6).
    g2 : callable
        Contact value g2(nu); default Kolafa & Rottner (2006), valid for nu <~ 0.70.  Any
        hard-disk g2 of :mod:`granflow.theory.hard_disks` can be passed (e.g. henderson_g2,
        which diverges at nu = 1 rather than near close packing).

    >>> round(float(chi_enskog_disks(0.5, e=1.0)), 4)   # nu Z / 2 with Z_KR(0.5) = 4.10636
    1.0266
    """
    nu = np.asarray(nu, dtype=float)
    e = float(e)
    if not 0.0 <= e <= 1.0:
        raise ValueError("e must be in [0, 1]")
    return _out(0.5 * nu * (1.0 + (1.0 + e) * nu * np.asarray(g2(nu), dtype=float)))


_NEEDED = (
    "To implement it, the paper's pressure (normal stress) expression as a function of solid "
    "fraction and granular temperature is needed, including its radial-distribution / "
    "solid-fraction function, its definition of the temperature, and whether it is written for "
    "spheres (3D) or disks; then convert to chi = P / (rho_p (<u'^2> + <v'^2>)) as in "
    "Campbell & Brennen (1985), eq. (1) and Fig. 4."
)


def chi_jenkins_savage(nu, **params):
    """Jenkins & Savage (1983) equation of state -- NOT IMPLEMENTED (formula not verified).

    Source that would be needed: J. T. Jenkins and S. B. Savage, "A theory for the rapid flow of
    identical, smooth, nearly elastic, spherical particles", J. Fluid Mech. 130, 187-202 (1983).
    Campbell & Brennen (1985) note that its asymptote is at nu = 1.  Neither the paper nor a
    secondary source quoting its pressure expression was available, so no formula is given.

    Raises
    ------
    NotImplementedError
        Always.
    """
    raise NotImplementedError(
        "chi_jenkins_savage: the Jenkins & Savage (1983, J. Fluid Mech. 130, 187) pressure "
        "formula could not be verified from the sources available. " + _NEEDED
    )


def chi_kanatani(nu, **params):
    """Kanatani (1979) equation of state -- NOT IMPLEMENTED (formula not verified).

    Source that would be needed: K. Kanatani, "A micropolar continuum theory for the flow of
    granular materials", Int. J. Eng. Sci. 17, 419 (1979).  Campbell & Brennen (1985) note the
    theory leaves its close-packing asymptote unspecified and plot it with nu = 0.91
    (:data:`NU_PLOT_ASYMPTOTE`).

    Raises
    ------
    NotImplementedError
        Always.
    """
    raise NotImplementedError(
        "chi_kanatani: the Kanatani (1979, Int. J. Eng. Sci. 17, 419) pressure formula could "
        "not be verified from the sources available. " + _NEEDED + " Campbell & Brennen plot it "
        "with its (unspecified) asymptote set to nu = 0.91."
    )


def chi_ogawa(nu, **params):
    """Ogawa, Umemura & Oshima (1980) equation of state -- NOT IMPLEMENTED (not verified).

    Source that would be needed: S. Ogawa, A. Umemura and N. Oshima, "On the equations of fully
    fluidized granular materials", ZAMP 31, 483 (1980).  Campbell & Brennen (1985) note the
    theory leaves its close-packing asymptote unspecified and plot it with nu = 0.91
    (:data:`NU_PLOT_ASYMPTOTE`).  (The paper's text cites it once as "[15]", a misprint for
    reference [14].)

    Raises
    ------
    NotImplementedError
        Always.
    """
    raise NotImplementedError(
        "chi_ogawa: the Ogawa, Umemura & Oshima (1980, ZAMP 31, 483) pressure formula could "
        "not be verified from the sources available. " + _NEEDED + " Campbell & Brennen plot it "
        "with its (unspecified) asymptote set to nu = 0.91."
    )
