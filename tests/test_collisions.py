"""Collision rules (granflow.collisions) against conservation laws and closed forms.

Every impulse is applied here by an independent numpy helper that follows the conventions
of collisions.py (impulse ``P = P_n n + P_t t`` on ``j``, ``-P`` on ``i``, both acting at the
contact point); the checks are physics (momentum, angular momentum about the contact point,
energy, the restitution laws), not the code's own earlier output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from granflow.collisions import (
    apply_pair_collision,
    energy_loss,
    pair_impulse,
    pair_impulse_sep,
    type_b_impulse,
)

INF = math.inf
SETTINGS = settings(max_examples=300, deadline=None)


# --------------------------------------------------------------------------- helpers
def cross(a, b) -> float:
    """z component of a x b in 2D."""
    return float(a[0] * b[1] - a[1] * b[0])


def tangent(n) -> np.ndarray:
    return np.array([-n[1], n[0]])


def apply_impulse(pn, pt, n, vi, vj, wi, wj, ri, rj, mi, mj, ii, ij):
    """Apply ``P = pn n + pt t`` to j and ``-P`` to i (at the contact point)."""
    n = np.asarray(n, float)
    p = pn * n + pt * tangent(n)
    vi2 = np.asarray(vi, float) - p / mi
    vj2 = np.asarray(vj, float) + p / mj  # mj = inf: a wall does not move
    wi2 = wi - ri * pt / ii
    wj2 = wj - rj * pt / ij if math.isfinite(ij) else wj
    return vi2, vj2, wi2, wj2


def contact_velocity(n, vi, vj, wi, wj, ri, rj):
    """(g_n, g_t) of the contact points, g = v_i - v_j + (R_i w_i + R_j w_j) t."""
    n = np.asarray(n, float)
    g = np.asarray(vi, float) - np.asarray(vj, float) + (ri * wi + rj * wj) * tangent(n)
    return float(g @ n), float(g @ tangent(n))


def kinetic(m, v, inertia, w) -> float:
    return 0.5 * m * float(np.dot(v, v)) + 0.5 * inertia * w * w


@dataclass
class Pair:
    n: np.ndarray
    ri: float
    rj: float
    mi: float
    mj: float
    ii: float
    ij: float
    vi: np.ndarray
    vj: np.ndarray
    wi: float
    wj: float
    pos_i: np.ndarray

    @property
    def pos_j(self) -> np.ndarray:
        return self.pos_i + (self.ri + self.rj) * self.n

    @property
    def contact(self) -> np.ndarray:
        return self.pos_i + self.ri * self.n

    @property
    def inv_mstar(self) -> float:
        return 1.0 / self.mi + 1.0 / self.mj

    @property
    def inv_mt(self) -> float:
        return self.inv_mstar + self.ri**2 / self.ii + self.rj**2 / self.ij

    def g(self):
        return contact_velocity(self.n, self.vi, self.vj, self.wi, self.wj, self.ri, self.rj)

    def impulse(self, e, b, mu=INF):
        gv = self.vi - self.vj
        return pair_impulse(
            self.n[0],
            self.n[1],
            gv[0],
            gv[1],
            self.wi,
            self.wj,
            self.ri,
            self.rj,
            self.mi,
            self.mj,
            self.ii,
            self.ij,
            e,
            b,
            mu,
        )

    def after(self, pn, pt):
        return apply_impulse(
            pn,
            pt,
            self.n,
            self.vi,
            self.vj,
            self.wi,
            self.wj,
            self.ri,
            self.rj,
            self.mi,
            self.mj,
            self.ii,
            self.ij,
        )

    def energy(self, vi, vj, wi, wj) -> float:
        return kinetic(self.mi, vi, self.ii, wi) + kinetic(self.mj, vj, self.ij, wj)

    def scale_energy(self) -> float:
        gn, gt = self.g()
        return (
            self.energy(self.vi, self.vj, self.wi, self.wj)
            + gn * gn / self.inv_mstar
            + gt * gt / self.inv_mt
        )


speed = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
spin = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
radius = st.floats(0.1, 3.0)
mass = st.floats(0.05, 20.0)
kfac = st.floats(0.05, 1.0)
coord = st.floats(-50.0, 50.0)


@st.composite
def pairs(draw, equal: bool = False) -> Pair:
    """A random approaching pair in contact (polydisperse unless ``equal``)."""
    th = draw(st.floats(0.0, 2.0 * math.pi))
    n = np.array([math.cos(th), math.sin(th)])
    ri = draw(radius)
    mi = draw(mass)
    ki = draw(kfac)
    if equal:
        rj, mj, kj = ri, mi, ki
    else:
        rj, mj, kj = draw(radius), draw(mass), draw(kfac)
    vi = np.array([draw(speed), draw(speed)])
    vj = np.array([draw(speed), draw(speed)])
    if float((vi - vj) @ n) < 0.0:  # make it approach: reverse both velocities
        vi, vj = -vi, -vj
    assume(float((vi - vj) @ n) > 1e-3)
    return Pair(
        n,
        ri,
        rj,
        mi,
        mj,
        ki * mi * ri * ri,
        kj * mj * rj * rj,
        vi,
        vj,
        draw(spin),
        draw(spin),
        np.array([draw(coord), draw(coord)]),
    )


closure_e = st.floats(0.0, 1.0)
closure_b = st.floats(-1.0, 1.0)
closure_mu = st.one_of(st.just(INF), st.floats(0.0, 2.0))


# --------------------------------------------------------------------------- conservation
@SETTINGS
@given(pairs(), closure_e, closure_b, closure_mu)
def test_linear_momentum_conserved(p, e, b, mu):
    pn, pt = p.impulse(e, b, mu)
    vi, vj, _, _ = p.after(pn, pt)
    before = p.mi * p.vi + p.mj * p.vj
    after = p.mi * vi + p.mj * vj
    scale = p.mi * np.abs(p.vi).sum() + p.mj * np.abs(p.vj).sum()
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-13 * scale)


@SETTINGS
@given(pairs(), closure_e, closure_b, closure_mu)
def test_angular_momentum_about_contact_point_conserved_for_each_disk(p, e, b, mu):
    # The impulse acts at the contact point r_c, so it exerts no torque about r_c:
    # I_k w_k + m_k (r_k - r_c) x v_k is conserved separately for k = i and k = j.
    pn, pt = p.impulse(e, b, mu)
    vi, vj, wi, wj = p.after(pn, pt)
    rc = p.contact

    def ang(m, inertia, r, v, w):
        return inertia * w + m * cross(r - rc, v)

    for m, inertia, r, v0, w0, v1, w1 in (
        (p.mi, p.ii, p.pos_i, p.vi, p.wi, vi, wi),
        (p.mj, p.ij, p.pos_j, p.vj, p.wj, vj, wj),
    ):
        scale = inertia * abs(w0) + m * (p.ri + p.rj) * np.abs(v0).sum() + abs(pn) + abs(pt)
        scale *= p.ri + p.rj
        assert ang(m, inertia, r, v1, w1) == pytest.approx(
            ang(m, inertia, r, v0, w0), rel=0, abs=1e-13 * scale
        )


@SETTINGS
@given(pairs(), closure_e, closure_b, closure_mu)
def test_total_angular_momentum_about_origin_conserved(p, e, b, mu):
    pn, pt = p.impulse(e, b, mu)
    vi, vj, wi, wj = p.after(pn, pt)

    def total(vi, vj, wi, wj):
        return p.ii * wi + p.mi * cross(p.pos_i, vi) + p.ij * wj + p.mj * cross(p.pos_j, vj)

    ref = total(p.vi, p.vj, p.wi, p.wj)
    r_max = float(np.abs(p.pos_i).sum() + np.abs(p.pos_j).sum())
    scale = (
        p.ii * abs(p.wi)
        + p.ij * abs(p.wj)
        + r_max * (p.mi * np.abs(p.vi).sum() + p.mj * np.abs(p.vj).sum() + 2 * (abs(pn) + abs(pt)))
    )
    assert total(vi, vj, wi, wj) == pytest.approx(ref, rel=0, abs=1e-13 * scale)


@SETTINGS
@given(pairs(), st.sampled_from([-1.0, 1.0]))
def test_elastic_collision_conserves_energy(p, b):
    # e = 1 with a smooth (b = -1) or perfectly rough (b = +1) tangential closure
    pn, pt = p.impulse(1.0, b)
    after = p.energy(*p.after(pn, pt))
    before = p.energy(p.vi, p.vj, p.wi, p.wj)
    assert after == pytest.approx(before, rel=0, abs=1e-13 * p.scale_energy())


@SETTINGS
@given(pairs(), closure_e, closure_b)
def test_energy_lost_matches_closed_form_without_cap(p, e, b):
    gn, gt = p.g()
    pn, pt = p.impulse(e, b)
    lost = p.energy(p.vi, p.vj, p.wi, p.wj) - p.energy(*p.after(pn, pt))
    closed = 0.5 * (1 - e * e) / p.inv_mstar * gn**2 + 0.5 * (1 - b * b) / p.inv_mt * gt**2
    tol = 1e-12 * p.scale_energy()
    assert lost == pytest.approx(closed, rel=0, abs=tol)
    assert energy_loss(pn, pt, gn, gt, p.inv_mstar, p.inv_mt) == pytest.approx(
        closed, rel=0, abs=tol
    )
    assert lost >= -tol


@SETTINGS
@given(pairs(), closure_e, closure_b, st.floats(0.0, 2.0))
def test_energy_lost_with_coulomb_cap_matches_energy_loss(p, e, b, mu):
    gn, gt = p.g()
    pn, pt = p.impulse(e, b, mu)
    lost = p.energy(p.vi, p.vj, p.wi, p.wj) - p.energy(*p.after(pn, pt))
    tol = 1e-12 * p.scale_energy()
    assert energy_loss(pn, pt, gn, gt, p.inv_mstar, p.inv_mt) == pytest.approx(lost, rel=0, abs=tol)
    assert lost >= -tol  # friction never creates energy


# --------------------------------------------------------------------------- closures
@SETTINGS
@given(pairs(), closure_e, closure_b)
def test_restitution_laws_without_cap(p, e, b):
    gn, gt = p.g()
    pn, pt = p.impulse(e, b)
    vi, vj, wi, wj = p.after(pn, pt)
    gn2, gt2 = contact_velocity(p.n, vi, vj, wi, wj, p.ri, p.rj)
    tol = 1e-12 * (np.abs(p.vi).sum() + np.abs(p.vj).sum() + p.ri * abs(p.wi) + p.rj * abs(p.wj))
    assert gn2 == pytest.approx(-e * gn, rel=0, abs=tol)
    assert gt2 == pytest.approx(-b * gt, rel=0, abs=tol)


@SETTINGS
@given(pairs(), closure_e)
def test_type_a_leaves_no_slip(p, e):
    pn, pt = p.impulse(e, 0.0)
    vi, vj, wi, wj = p.after(pn, pt)
    _, gt2 = contact_velocity(p.n, vi, vj, wi, wj, p.ri, p.rj)
    tol = 1e-12 * (np.abs(p.vi).sum() + np.abs(p.vj).sum() + p.ri * abs(p.wi) + p.rj * abs(p.wj))
    assert gt2 == pytest.approx(0.0, abs=tol)


@SETTINGS
@given(pairs(equal=True), closure_e, closure_b)
def test_equal_disks_tangential_mass(p, e, b):
    # equal disks with I = k m R^2: m_t = m* k / (1 + k), m* = m/2
    k = p.ii / (p.mi * p.ri**2)
    gn, gt = p.g()
    pn, pt = p.impulse(e, b)
    mstar = p.mi / 2
    # round-off: gn is a difference of velocities of size `scale`, so its error is a few
    # ulps of `scale`, not of gn (a near-grazing pair has gn << scale; hypothesis found
    # gn = 0.0024 with scale 11, relative error 2e-13)
    scale = np.abs(p.vi).sum() + np.abs(p.vj).sum() + p.ri * abs(p.wi) + p.rj * abs(p.wj)
    assert pn == pytest.approx((1 + e) * mstar * gn, rel=1e-13, abs=1e-14 * (1 + e) * mstar * scale)
    assert pt == pytest.approx((1 + b) * mstar * k / (1 + k) * gt, rel=1e-12, abs=1e-14)


@SETTINGS
@given(pairs(), closure_e, closure_b, st.floats(0.0, 2.0))
def test_coulomb_cap(p, e, b, mu):
    gn, gt = p.g()
    pn, pt = p.impulse(e, b, mu)
    pn_free, pt_free = p.impulse(e, b)
    assert pn == pn_free  # the cap acts on the tangential impulse only
    assert abs(pt) <= mu * pn * (1 + 1e-15)
    if abs(pt_free) > mu * pn:  # sliding
        assert abs(pt) == pytest.approx(mu * pn, rel=1e-15)
        assert np.sign(pt) == np.sign(gt) or pt == 0.0
    else:  # sticking: the cap does not act
        assert pt == pt_free


def test_coulomb_cap_sliding_example():
    # an equal pair with a large slip: |P_t| = mu P_n, in the direction of the slip
    n = (1.0, 0.0)
    pn, pt = pair_impulse(
        n[0], n[1], 1.0, 0.0, 3.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.0, 0.2
    )
    assert pn == pytest.approx(0.75)
    assert pt == pytest.approx(0.2 * 0.75)
    pn, pt = pair_impulse(
        n[0], n[1], 1.0, 0.0, -3.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.0, 0.2
    )
    assert pt == pytest.approx(-0.2 * 0.75)


@SETTINGS
@given(pairs(), st.floats(0.0, 5.0), closure_b)
def test_pair_impulse_sep_sets_separation_speed(p, sep, b):
    gv = p.vi - p.vj
    pn, pt = pair_impulse_sep(
        p.n[0], p.n[1], gv[0], gv[1], p.wi, p.wj, p.ri, p.rj, p.mi, p.mj, p.ii, p.ij, sep, b, INF
    )
    vi, vj, wi, wj = p.after(pn, pt)
    gn2, _ = contact_velocity(p.n, vi, vj, wi, wj, p.ri, p.rj)
    assert gn2 == pytest.approx(-sep, rel=0, abs=1e-12 * (np.abs(gv).sum() + sep))
    gn, _ = p.g()
    e = 0.37
    assert pair_impulse(
        p.n[0], p.n[1], gv[0], gv[1], p.wi, p.wj, p.ri, p.rj, p.mi, p.mj, p.ii, p.ij, e, b, INF
    ) == pytest.approx(
        pair_impulse_sep(
            p.n[0],
            p.n[1],
            gv[0],
            gv[1],
            p.wi,
            p.wj,
            p.ri,
            p.rj,
            p.mi,
            p.mj,
            p.ii,
            p.ij,
            e * gn,
            b,
            INF,
        ),
        rel=1e-14,
        abs=1e-14,
    )


@pytest.mark.parametrize("e", [0.0, 0.6, 1.0])
@pytest.mark.parametrize("m1,m2", [(1.0, 1.0), (1.0, 3.0), (7.0, 0.5)])
def test_head_on_smooth_matches_one_dimensional_collision(e, m1, m2):
    # textbook 1D collision: v1' = ((m1 - e m2) v1 + (1 + e) m2 v2) / (m1 + m2)
    v1, v2 = 1.3, -0.4
    vi, vj, wi, wj = apply_pair_collision(
        [0, 0], [2.5, 0], [v1, 0], [v2, 0], 0.2, -0.1, 1.0, 1.5, m1, m2, 0.5, 0.5, e=e, b=-1.0
    )
    assert vi[0] == pytest.approx(((m1 - e * m2) * v1 + (1 + e) * m2 * v2) / (m1 + m2))
    assert vj[0] == pytest.approx(((m2 - e * m1) * v2 + (1 + e) * m1 * v1) / (m1 + m2))
    assert vi[1] == 0.0 and vj[1] == 0.0
    assert (wi, wj) == (0.2, -0.1)  # smooth: spins untouched


@SETTINGS
@given(pairs(), closure_e, closure_b, closure_mu)
def test_apply_pair_collision_front_end(p, e, b, mu):
    ki = p.ii / (p.mi * p.ri**2)
    kj = p.ij / (p.mj * p.rj**2)
    vi, vj, wi, wj = apply_pair_collision(
        p.pos_i, p.pos_j, p.vi, p.vj, p.wi, p.wj, p.ri, p.rj, p.mi, p.mj, ki, kj, e, b, mu
    )
    gn, gt = p.g()
    gn2, gt2 = contact_velocity(p.n, vi, vj, wi, wj, p.ri, p.rj)
    tol = 1e-11 * (np.abs(p.vi).sum() + np.abs(p.vj).sum() + p.ri * abs(p.wi) + p.rj * abs(p.wj))
    assert gn2 == pytest.approx(-e * gn, rel=0, abs=tol)
    if not math.isfinite(mu):
        assert gt2 == pytest.approx(-b * gt, rel=0, abs=tol)
    scale = p.mi * np.abs(p.vi).sum() + p.mj * np.abs(p.vj).sum()
    np.testing.assert_allclose(
        p.mi * vi + p.mj * vj, p.mi * p.vi + p.mj * p.vj, rtol=0, atol=1e-13 * scale
    )
    lost = p.energy(p.vi, p.vj, p.wi, p.wj) - p.energy(vi, vj, wi, wj)
    assert lost >= -1e-12 * p.scale_energy()


# --------------------------------------------------------------------------- walls
@st.composite
def wall_hits(draw):
    """A disk hitting a floor (side = +1, normal to the wall (0, -1)) or a ceiling
    (side = -1, normal (0, +1)) that moves along x at U_w."""
    side = draw(st.sampled_from([1, -1]))
    r = draw(radius)
    m = draw(mass)
    inertia = draw(kfac) * m * r * r
    u = draw(speed)
    v = draw(st.floats(0.01, 5.0)) * (-side)  # towards the wall
    w = draw(spin)
    uw = draw(speed)
    return side, r, m, inertia, u, v, w, uw


def wall_pair_impulse(side, r, m, inertia, u, v, w, uw, e, b, mu=INF):
    ny = -float(side)  # unit normal from the particle to the wall
    return pair_impulse(0.0, ny, u - uw, v, w, 0.0, r, 0.0, m, INF, inertia, INF, e, b, mu)


@SETTINGS
@given(wall_hits(), closure_e)
def test_wall_type_a_contact_point_leaves_with_wall_velocity(hit, e):
    side, r, m, inertia, u, v, w, uw = hit
    n = np.array([0.0, -float(side)])
    pn, pt = wall_pair_impulse(side, r, m, inertia, u, v, w, uw, e, 0.0)
    vel, _, w2, _ = apply_impulse(
        pn, pt, n, [u, v], [uw, 0.0], w, 0.0, r, 0.0, m, INF, inertia, INF
    )
    # contact point at r + R n moves at v + w z x (R n): x component u - side R w
    # (floor: u + R w; ceiling: u - R w)
    scale = abs(u) + abs(v) + r * abs(w) + abs(uw)
    assert vel[0] + side * r * w2 == pytest.approx(uw, rel=0, abs=1e-12 * scale)
    assert vel[1] == pytest.approx(-e * v, rel=0, abs=1e-12 * scale)
    # angular momentum about the contact point: I w + m (r - r_c) x v, r - r_c = -R n
    lz0 = inertia * w + m * cross(-r * n, [u, v])
    lz1 = inertia * w2 + m * cross(-r * n, vel)
    assert lz1 == pytest.approx(lz0, rel=0, abs=1e-12 * (inertia * abs(w) + m * r * scale))


@SETTINGS
@given(wall_hits(), closure_e)
def test_wall_type_a_floor_closed_form(hit, e):
    # floor, Type A: angular momentum about the contact point, I w - m R u_rel, is conserved
    # and u_rel' + R w' = 0, so in the wall frame u_rel' = (u_rel - k R w) / (1 + k)
    _, r, m, inertia, u, v, w, uw = hit
    k = inertia / (m * r * r)
    pn, pt = wall_pair_impulse(1, r, m, inertia, u, -abs(v), w, uw, e, 0.0)
    vel, _, w2, _ = apply_impulse(
        pn, pt, [0.0, -1.0], [u, -abs(v)], [uw, 0.0], w, 0.0, r, 0.0, m, INF, inertia, INF
    )
    scale = abs(u) + abs(v) + r * abs(w) + abs(uw)
    assert vel[0] - uw == pytest.approx(((u - uw) - k * r * w) / (1 + k), rel=0, abs=1e-12 * scale)
    assert r * w2 == pytest.approx(-(vel[0] - uw), rel=0, abs=1e-12 * scale)


@SETTINGS
@given(wall_hits(), closure_e, st.sampled_from([-1.0, 1.0]))
def test_wall_elastic_conserves_energy_in_wall_frame(hit, e, b):
    side, r, m, inertia, u, v, w, uw = hit
    pn, pt = wall_pair_impulse(side, r, m, inertia, u, v, w, uw, 1.0, b)
    vel, _, w2, _ = apply_impulse(
        pn, pt, [0.0, -float(side)], [u, v], [uw, 0.0], w, 0.0, r, 0.0, m, INF, inertia, INF
    )
    e0 = kinetic(m, [u - uw, v], inertia, w)
    e1 = kinetic(m, [vel[0] - uw, vel[1]], inertia, w2)
    assert e1 == pytest.approx(e0, rel=1e-12, abs=1e-14)


@SETTINGS
@given(wall_hits(), closure_e)
def test_wall_type_b_centre_leaves_with_wall_velocity_spin_unchanged(hit, e):
    side, r, m, inertia, u, v, w, uw = hit
    ny = -float(side)
    gn = v * ny
    pn, pt = type_b_impulse(0.0, ny, u - uw, v, m, e * gn)
    # the impulse is the one on the wall; the particle receives -P; spin is left unchanged
    p = pn * np.array([0.0, ny]) + pt * tangent([0.0, ny])
    vel = np.array([u, v]) - p / m
    scale = abs(u) + abs(v) + abs(uw)
    assert vel[0] == pytest.approx(uw, rel=0, abs=1e-13 * scale)
    assert vel[1] == pytest.approx(-e * v, rel=0, abs=1e-13 * scale)


def test_wall_impulse_signs_bottom_floor_example():
    # a disk falling onto a floor with backspin-free forward motion u = 1, w = 0, Type A:
    # k = 1/2, u' = u / (1 + k) = 2/3, w' = -u'/R (rolls forward: clockwise, negative)
    pn, pt = pair_impulse(
        0.0, -1.0, 1.0, -2.0, 0.0, 0.0, 1.0, 0.0, 1.0, INF, 0.5, INF, 0.5, 0.0, INF
    )
    vel, _, w2, _ = apply_impulse(
        pn, pt, [0.0, -1.0], [1.0, -2.0], [0.0, 0.0], 0.0, 0.0, 1.0, 0.0, 1.0, INF, 0.5, INF
    )
    assert vel == pytest.approx([2.0 / 3.0, 1.0])
    assert w2 == pytest.approx(-2.0 / 3.0)
