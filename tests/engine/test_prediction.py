"""Event-time prediction (granflow.engine.prediction) against closed-form roots evaluated in
60-digit decimal arithmetic from the same (exact) float inputs."""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from granflow.engine.prediction import exit_lower, exit_upper
from granflow.engine.prediction import pair_time as pair_time_d


def pair_time(dx, dy, dvx, dvy, sigma) -> float:
    """The kernel for disks: relative position and velocity as 2-tuples."""
    return pair_time_d((dx, dy), (dvx, dvy), sigma)


INF = math.inf
EPS = np.finfo(float).eps
SETTINGS = settings(max_examples=400, deadline=None)


# --------------------------------------------------------------------------- references
def ref_pair_time(dx, dy, dvx, dvy, sigma) -> float:
    """Smallest t >= 0 with |d + dv t| = sigma for an approaching pair, by the textbook
    quadratic formula in 60-digit arithmetic; inf if the pair misses or separates."""
    with localcontext() as ctx:
        ctx.prec = 60
        dx, dy, dvx, dvy, s = (Decimal(float(x)) for x in (dx, dy, dvx, dvy, sigma))
        a = dvx * dvx + dvy * dvy
        b = dx * dvx + dy * dvy
        c = dx * dx + dy * dy - s * s
        if b >= 0:
            return INF
        disc = b * b - a * c
        if disc < 0:
            return INF
        return float((-b - disc.sqrt()) / a)


def ref_exit_upper(d, v, a) -> float:
    """First t >= 0 at which x(t) = v t + a t^2/2 crosses the level d upwards (x' > 0),
    from the roots of a t^2/2 + v t - d = 0 in 60-digit arithmetic. A point at or beyond
    the level (d <= 0) that moves, or is pushed, outwards has crossed it now (t = 0)."""
    with localcontext() as ctx:
        ctx.prec = 60
        d, v, a = Decimal(float(d)), Decimal(float(v)), Decimal(float(a))
        if d <= 0 and (v > 0 or (v == 0 and a > 0)):
            return 0.0
        if a == 0:
            return float(d / v) if v > 0 else INF
        disc = v * v + 2 * a * d
        if disc < 0:
            return INF
        s = disc.sqrt()
        roots = sorted([(-v - s) / a, (-v + s) / a])
        up = [t for t in roots if t >= 0 and v + a * t > 0]
        return float(up[0]) if up else INF


def ref_exit_lower(d, v, a) -> float:
    """First t >= 0 at which x(t) = v t + a t^2/2 crosses -d downwards: by the mirror
    image x -> -x of the upward crossing."""
    return ref_exit_upper(d, -v, -a)


def parabola(t, v, a) -> float:
    return v * t + 0.5 * a * t * t


# --------------------------------------------------------------------------- pair_time
@st.composite
def approaching_hits(draw, gap_min=1e-3):
    """A pair that approaches and hits: distance sigma (1 + gap), velocity at angle phi
    from the line of centres, impact parameter below 0.99 sigma."""
    sigma = draw(st.floats(0.2, 6.0))
    gap = draw(st.floats(gap_min, 20.0))
    dist = sigma * (1 + gap)
    th = draw(st.floats(0.0, 2 * math.pi))
    smax = 0.99 * min(1.0, sigma / dist)
    phi = math.asin(draw(st.floats(-1.0, 1.0)) * smax)
    speed = draw(st.floats(1e-3, 1e3))
    dx, dy = dist * math.cos(th), dist * math.sin(th)
    # velocity of j relative to i points from j back towards i, rotated by phi
    ang = th + math.pi + phi
    return dx, dy, speed * math.cos(ang), speed * math.sin(ang), sigma


@SETTINGS
@given(approaching_hits())
def test_pair_time_matches_closed_form(args):
    t = pair_time(*args)
    ref = ref_pair_time(*args)
    assert math.isfinite(ref) and ref > 0
    assert t == pytest.approx(ref, rel=1e-12, abs=0)


@SETTINGS
@given(approaching_hits(gap_min=1e-12))
def test_pair_time_near_contact_limited_only_by_input_rounding(args):
    # very close to contact c = |d|^2 - sigma^2 is known only to ~ eps |d|^2 from the float
    # inputs; the root must be right to that (t ~ c / (2|b|)) plus 1e-12 relative
    dx, dy, dvx, dvy, sigma = args
    t = pair_time(*args)
    ref = ref_pair_time(*args)
    b = abs(dx * dvx + dy * dvy)
    assert t == pytest.approx(ref, rel=1e-12, abs=4 * EPS * (dx * dx + dy * dy) / b)


@SETTINGS
@given(approaching_hits())
def test_pair_time_is_a_contact(args):
    # at the predicted time the distance is sigma
    dx, dy, dvx, dvy, sigma = args
    t = pair_time(*args)
    dist = math.hypot(dx + dvx * t, dy + dvy * t)
    assert dist == pytest.approx(sigma, rel=1e-12)


@SETTINGS
@given(approaching_hits(), st.floats(1.01, 10.0))
def test_pair_time_inf_for_misses(args, f):
    # same geometry with the impact parameter pushed beyond sigma: a miss
    dx, dy, dvx, dvy, sigma = args
    dist = math.hypot(dx, dy)
    n = np.array([dx, dy]) / dist
    t = np.array([-n[1], n[0]])
    speed = math.hypot(dvx, dvy)
    assume(dist > 1.02 * sigma * f)
    s = f * sigma / dist  # sin(phi) beyond the hit cone
    assume(s < 1.0)
    v = speed * (-math.sqrt(1 - s * s) * n + s * t)
    assert pair_time(dx, dy, v[0], v[1], sigma) == INF
    assert ref_pair_time(dx, dy, v[0], v[1], sigma) == INF


@SETTINGS
@given(approaching_hits(gap_min=-0.5))
def test_pair_time_inf_for_separating_pairs(args):
    # reversing the relative velocity gives a separating pair, also when overlapping
    dx, dy, dvx, dvy, sigma = args
    assert pair_time(dx, dy, -dvx, -dvy, sigma) == INF


@SETTINGS
@given(
    st.floats(0.2, 6.0),
    st.floats(0.0, 2 * math.pi),
    st.floats(-math.pi / 2, math.pi / 2),
    st.floats(1e-6, 1e3),
    st.integers(-4, 4),
)
def test_pair_time_touching_pairs(sigma, th, phi, speed, ulps):
    # a pair in contact within a few ulps: scheduled now if it approaches, never if it
    # separates (or slides tangentially)
    dist = sigma
    for _ in range(abs(ulps)):
        dist = np.nextafter(dist, INF if ulps > 0 else 0.0)
    dx, dy = dist * math.cos(th), dist * math.sin(th)
    n = np.array([dx, dy]) / dist
    t = np.array([-n[1], n[0]])
    assume(abs(math.cos(phi)) > 1e-3)
    v_in = speed * (-math.cos(phi) * n + math.sin(phi) * t)
    assume(dx * v_in[0] + dy * v_in[1] < 0)
    t_in = pair_time(dx, dy, v_in[0], v_in[1], sigma)
    c = dx * dx + dy * dy - sigma * sigma
    if c <= 0:
        assert t_in == 0.0
    else:
        assert 0.0 <= t_in <= 8 * EPS * sigma / (speed * abs(math.cos(phi)))
    assert pair_time(dx, dy, -v_in[0], -v_in[1], sigma) == INF
    # purely tangential relative motion at contact: b = 0, never scheduled
    assert pair_time(sigma, 0.0, 0.0, speed, sigma) == INF


def test_pair_time_examples():
    assert pair_time(4.0, 0.0, -1.0, 0.0, 2.0) == 2.0
    assert pair_time(2.0, 0.0, -1.0, 0.0, 2.0) == 0.0
    assert pair_time(1.5, 0.0, -1.0, 0.0, 2.0) == 0.0  # overlapping and approaching
    assert pair_time(2.0, 0.0, 1.0, 0.0, 2.0) == INF
    assert pair_time(4.0, 0.0, 0.0, 0.0, 2.0) == INF  # at rest
    assert pair_time(4.0, 3.0, -1.0, 0.0, 2.0) == INF  # passes at distance 3
    # oblique: d = (4, 1), dv = (-1, 0): contact when (4 - t)^2 + 1 = 4, t = 4 - sqrt(3)
    assert pair_time(4.0, 1.0, -1.0, 0.0, 2.0) == pytest.approx(4 - math.sqrt(3), rel=1e-15)


# --------------------------------------------------------------------------- exits
finite_v = st.floats(-1e2, 1e2)
# |a| >= 1e-6 (or 0) keeps the textbook root formula of the reference well inside its
# 60 digits
finite_a = st.one_of(st.just(0.0), st.floats(-10.0, -1e-6), st.floats(1e-6, 10.0))


@SETTINGS
@given(st.floats(1e-6, 1e2), finite_v, finite_a)
def test_exit_upper_matches_parabola_roots(d, v, a):
    # the root of a tangent (grazing) crossing is ill-conditioned in v: stay off it
    disc = v * v + 2 * a * d
    assume(abs(disc) > 1e-4 * v * v)
    ref = ref_exit_upper(d, v, a)
    t = exit_upper(d, v, a)
    if ref == INF:
        assert t == INF
        return
    assert t == pytest.approx(ref, rel=1e-12)
    assert parabola(t, v, a) == pytest.approx(
        d, rel=1e-12, abs=1e-13 * (abs(v * t) + abs(a) * t * t)
    )
    assert v + a * t > 0  # it crosses upwards


@SETTINGS
@given(st.floats(1e-6, 1e2), finite_v, finite_a)
def test_exit_lower_matches_parabola_roots(d, v, a):
    disc = v * v - 2 * a * d
    assume(abs(disc) > 1e-4 * v * v)
    ref = ref_exit_lower(d, v, a)
    t = exit_lower(d, v, a)
    if ref == INF:
        assert t == INF
        return
    assert t == pytest.approx(ref, rel=1e-12)
    assert parabola(t, v, a) == pytest.approx(
        -d, rel=1e-12, abs=1e-13 * (abs(v * t) + abs(a) * t * t)
    )
    assert v + a * t < 0  # it crosses downwards


def test_exit_upper_examples():
    assert exit_upper(1.0, 1.0, 0.0) == 1.0
    assert exit_upper(1.0, -1.0, 0.0) == INF
    assert exit_upper(2.0, 0.0, 1.0) == 2.0  # sqrt(2 d / a)
    assert exit_upper(0.5, 1.0, -1.0) == 1.0  # apex exactly at the level: tangent
    assert exit_upper(1.0, 1.0, -1.0) == INF  # apex at 0.5: turns back below the level
    # a ball thrown up at 3 from 0 under -1 reaches 4 first at t = 2 (not at 4)
    assert exit_upper(4.0, 3.0, -1.0) == pytest.approx(2.0, rel=1e-15)
    # the floor: a disk 1 above contact falling from rest under g = 1 hits at sqrt(2)
    assert exit_lower(1.0, 0.0, -1.0) == pytest.approx(math.sqrt(2.0), rel=1e-15)


# --- the round-off cases: the point is (a round-off) beyond the level, d slightly < 0
tiny_d = st.floats(-1e-13, -1e-18)


@SETTINGS
@given(tiny_d, st.floats(1e-10, 1e2), st.floats(1e-3, 10.0))
def test_exit_upper_beyond_moving_away_gravity_brings_it_back(d, speed, a):
    # beyond the level by round-off, moving back inside (v < 0), gravity pushing outwards:
    # the next upward crossing is when gravity brings it back, t = (|v| + sqrt(v^2+2ad))/a
    # (~ 2|v|/a), not now
    assume(speed * speed > -4 * a * d)
    t = exit_upper(d, -speed, a)
    ref = ref_exit_upper(d, -speed, a)
    assert t == pytest.approx(ref, rel=1e-12)
    if -a * d < 1e-7 * speed * speed:
        assert t == pytest.approx(2 * speed / a, rel=1e-6)
    # mirrored: a round-off below the lower level, moving up, gravity pulling it down
    tl = exit_lower(d, speed, -a)
    assert tl == pytest.approx(ref_exit_lower(d, speed, -a), rel=1e-12)


@SETTINGS
@given(tiny_d, st.floats(1e-10, 1e2), st.floats(-10.0, 0.0))
def test_exit_upper_beyond_moving_away_without_return_is_never(d, speed, a):
    # beyond by round-off, moving inside, gravity inward (or none): never crosses outwards.
    # This is the disk that has just bounced off a wall: it must not be scheduled again.
    assert exit_upper(d, -speed, a) == INF
    assert exit_lower(d, speed, -a) == INF
    assert exit_upper(d, 0.0, a) == INF


@SETTINGS
@given(tiny_d, st.floats(1e-3, 1e2), st.floats(-10.0, 10.0))
def test_exit_upper_beyond_moving_out_is_now(d, speed, a):
    assert exit_upper(d, speed, a) == 0.0
    assert exit_lower(d, -speed, -a) == 0.0


@SETTINGS
@given(tiny_d, st.floats(1e-12, 1e-3), st.floats(1e-3, 10.0))
def test_exit_upper_beyond_moving_out_slowly_pushed_out_is_now(d, speed, a):
    # beyond by round-off, moving outwards slowly, gravity pushing outwards (a disk a
    # round-off into the floor, moving into it slowly under gravity): it has crossed, t = 0.
    # With v^2 < 2 a |d| the discriminant v^2 + 2 a d is negative, which must not be read
    # as "turns back before reaching the level": it is already there.
    assert ref_exit_upper(d, speed, a) == 0.0
    assert exit_upper(d, speed, a) == 0.0
    assert exit_lower(d, -speed, -a) == 0.0


def test_exit_lower_floor_round_off_penetration_example():
    # a disk 1e-15 R into the floor, moving down at 1e-9 sqrt(gR), g = 1 down: the wall
    # event is now (d = y - R = -1e-15, v = -1e-9, a = -1)
    assert exit_lower(-1e-15, -1e-9, -1.0) == 0.0


@pytest.mark.parametrize("seed", range(20))
def test_pair_time_of_spheres_is_a_contact_and_in_the_plane_is_the_disks(seed):
    rng = np.random.default_rng(seed)
    dr = rng.normal(size=3) * 3.0
    dv = -dr / np.linalg.norm(dr) * 2.0 + rng.normal(size=3) * 0.3
    sigma = 1.5
    t = pair_time_d(tuple(dr), tuple(dv), sigma)
    if math.isfinite(t) and t > 0:
        d = dr + dv * t
        assert float(np.linalg.norm(d)) == pytest.approx(sigma, rel=1e-12)
        assert float(d @ dv) < 0  # met while approaching
    flat = (dr[0], dr[1], 0.0), (dv[0], dv[1], 0.0)
    assert pair_time_d(*flat, sigma) == pair_time(dr[0], dr[1], dv[0], dv[1], sigma)
