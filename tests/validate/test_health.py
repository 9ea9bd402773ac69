"""Numerical health: overlap, energy conservation, determinism, observer invariance."""

from __future__ import annotations

import numpy as np
import pytest

from granflow import Simulation
from granflow.validate import health as H


def test_no_overlap():
    r = H.check_no_overlap()
    assert r.passed, r


@pytest.mark.parametrize("b", [-1.0, 1.0])
def test_energy_conservation(b):
    r = H.check_energy_conservation(b=b)
    assert r.passed, r


def test_determinism():
    r = H.check_determinism(collisions=50_000)
    assert r.passed, r


def test_determinism_check_can_fail():
    a = Simulation(H.base_config().updated(seed=1))
    b = Simulation(H.base_config().updated(seed=2))
    a.run(collisions=1000)
    b.run(collisions=1000)
    assert H._differences(a, b)
    r = H._identical(a, b, 0.0, name="n", quantity="q", source="s", basis="b", note="two seeds")
    assert not r.passed and r.value == len(H._differences(a, b))
    assert r.note.startswith("two seeds; differ: [") and "'pos'" in r.note


def test_observer_invariance():
    """Was failing until engine commit 1f9dbff (stale events were re-predicted from the
    stop time of a time-triggered observer, not from their own time)."""
    r = H.check_observer_invariance()
    assert r.passed, r


def test_energy_check_sees_dissipation():
    from granflow.validate._runs import box_config

    sim = Simulation(box_config(10, 0.3, e=0.99, b=-1.0))
    e0 = sum(sim.state.kinetic_energy())
    sim.run(collisions=2000)
    assert abs(sum(sim.state.kinetic_energy()) - e0) / e0 > 1e-3
    assert np.isfinite(e0)
