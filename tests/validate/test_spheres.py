"""Elastic hard spheres in the periodic cube (quick size: N = 1000): Z(phi) by the
collision virial and by the collision rate, against Carnahan-Starling."""

from __future__ import annotations

import pytest

from granflow.validate import spheres as S


@pytest.mark.parametrize("phi", S.PHI_EOS)
def test_sphere_compressibility(phi):
    r = S.check_sphere_compressibility(phi)
    assert r.passed, r


@pytest.mark.parametrize("phi", S.PHI_EOS)
def test_sphere_collision_rate(phi):
    r = S.check_sphere_collision_rate(phi)
    assert r.passed, r


def test_the_check_fails_against_the_wrong_density():
    """The rule can fail: the phi = 0.3 run is far from the phi = 0.2 reference."""
    r = S.check_sphere_compressibility(0.3)
    wrong = S.carnahan_starling_Z(0.2)
    assert abs(r.value - wrong) > 10 * max(r.allowance, 3 * r.stderr)
