"""Event-time prediction: closed-form roots of the free-flight quadratics.

Between events a disk moves on a parabola ``x(t) = x0 + v t + a t^2 / 2`` (``a`` is the
component of gravity); two disks under the same gravity move on straight lines relative to
each other, so a pair's contact time is a root of a quadratic in ``t``. Every root here is
computed in the cancellation-free form, and the sign of the velocity, not of the distance,
picks the branch, so that a particle that sits a round-off *outside* a boundary it has just
left (a disk that just bounced, a pair that just collided) is never scheduled again at
``t ~ 0`` unless it is really moving outwards.

Times returned are relative (``>= 0``; ``inf`` when there is no event).
"""

from __future__ import annotations

import math

from numba import njit

from .vec import dot

_COMPILED_DEPS = "774b1d0ab959aced"  # numba cache key: tests/cache_keys.py

INF = math.inf


@njit(cache=True)
def exit_upper(d, v, a):
    """First time ``t >= 0`` at which ``x(t) = x0 + v t + a t^2/2`` crosses ``x0 + d``
    upwards (with ``x'(t) > 0``). ``d`` may be slightly negative (round-off)."""
    if v > 0.0:
        if d <= 0.0:
            return 0.0  # already at or past the boundary (round-off) and moving out
        if a == 0.0:
            return d / v  # straight flight (and no v*v that could underflow)
        disc = v * v + 2.0 * a * d
        if disc < 0.0:
            return INF  # decelerates and turns back before reaching the boundary
        t = 2.0 * d / (v + math.sqrt(disc))
        return t if t > 0.0 else 0.0
    # moving away from (or parallel to) the boundary: only gravity can bring it there
    if a <= 0.0:
        return INF
    disc = v * v + 2.0 * a * d
    s = math.sqrt(disc) if disc > 0.0 else 0.0
    return (s - v) / a


@njit(cache=True)
def exit_lower(d, v, a):
    """First time ``t >= 0`` at which ``x(t)`` crosses ``x0 - d`` downwards."""
    return exit_upper(d, -v, -a)


@njit(cache=True)
def pair_time(dr, dv, sigma):
    """Contact time of two particles with relative position ``dr = r_j - r_i``, relative
    velocity ``dv = v_j - v_i`` (d-tuples: disks or spheres) and contact distance
    ``sigma = R_i + R_j``.

    Returns ``inf`` if the pair is separating or misses; ``0`` if it touches (or overlaps by
    round-off) and approaches. A touching pair that separates is never scheduled.

    >>> float(pair_time((3.0, 0.0), (-1.0, 0.0), 2.0))
    1.0
    >>> float(pair_time((0.0, 3.0, 0.0), (0.0, 1.0, 0.0), 2.0))  # spheres, separating
    inf
    """
    b = dot(dr, dv)
    if b >= 0.0:
        return INF
    c = dot(dr, dr) - sigma * sigma
    if c <= 0.0:
        return 0.0
    a = dot(dv, dv)
    disc = b * b - a * c
    if disc < 0.0:
        return INF
    return c / (-b + math.sqrt(disc))
