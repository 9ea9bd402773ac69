"""Steady chute balances (quick: 30 deg, L = 10.5 R, N = 40, Type A and Type B walls,
3000 sqrt(R/g) averaged)."""

from __future__ import annotations

import math

import pytest

from granflow.validate import chute as CH
from granflow.validate._core import compare


@pytest.mark.parametrize("closure", CH.CLOSURES)
@pytest.mark.parametrize(
    "check",
    [CH.check_steady, CH.check_wall_impulse_ratio, CH.check_wall_normal_rate, CH.check_dissipation],
)
def test_balances(check, closure):
    r = check(closure=closure)
    assert r.passed, r


@pytest.mark.parametrize("closure", CH.CLOSURES)
@pytest.mark.parametrize("check", [CH.check_overburden, CH.check_stress_ratio])
def test_stress_balances(check, closure):
    r = check(closure=closure)
    if r.status == "skip":
        pytest.skip(r.note)
    assert r.passed, r


def test_impulse_ratio_resolves_the_angle():
    """The measured ratio excludes tan(27 deg)."""
    r = CH.check_wall_impulse_ratio()
    wrong = math.tan(math.radians(27.0))
    assert not compare("w", "q", r.value, r.stderr, wrong, "", 0.0, r.n_particles).passed
