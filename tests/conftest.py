"""Shared factories for the tests."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import settings

from granflow import Config, Periodic, Simulation
from granflow.validate import _runs

#: Property-based tests explore new random examples on every run by default (a developer's
#: run keeps finding edge cases); CI sets HYPOTHESIS_PROFILE=ci for a fixed, derandomized set,
#: so that a submission lands or not on its own code, not on the draw.
settings.register_profile("ci", derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: Scale factor for long physics runs marked ``slow``: bounded by default (0.25, as CI runs
#: them, a few minutes on 2 cores); ``GRANFLOW_SLOW_SCALE=1`` runs them at full scale (about
#: a quarter of an hour more), > 1 for tighter statistics.
SLOW_SCALE = float(os.environ.get("GRANFLOW_SLOW_SCALE", "0.25"))


class Bomb:
    """An observer that fails at simulated time ``at`` (a crash in the middle of a run,
    for the crash-and-resume tests)."""

    wants_log = False

    def __init__(self, at: float = math.inf) -> None:
        self.at = at
        self.trigger = Periodic(0.3)

    def fire(self, sim) -> None:
        if sim.state.time >= self.at:
            raise RuntimeError("boom")


def chute_config(**sections) -> Config:
    """The paper's base case with some sections updated, e.g.
    ``chute_config(system={"angle": 20})``."""
    return Config().updated(**sections) if sections else Config()


def box_config(
    n_side: int = 10, nu: float = 0.3, e: float = 1.0, b: float = -1.0, seed: int = 1, **sections
) -> Config:
    """A fully periodic square box of ``n_side**2`` disks at area fraction ``nu``,
    no gravity, closure (e, b); lattice start with random velocities: the checks' box
    (:func:`granflow.validate._runs.box_config`) with small defaults."""
    return _runs.box_config(n_side, nu, e, b, seed, **sections)


@pytest.fixture
def base_sim() -> Simulation:
    """A fresh simulation of the paper's base case (10x4, 30 deg, Type A)."""
    return Simulation(chute_config())


@pytest.fixture
def elastic_box_sim() -> Simulation:
    return Simulation(box_config())


def scaled(n: int) -> int:
    """``n`` scaled by ``GRANFLOW_SLOW_SCALE`` (at least 1)."""
    return max(1, math.ceil(n * SLOW_SCALE))


def assert_same_checkpoint(ca, cb) -> None:
    """Two complete checkpoints (:func:`granflow.io.checkpoint.read_checkpoint`) hold the
    same state and engine arrays, bit for bit, and the same observers on the same
    schedule."""
    assert ca.complete and cb.complete
    for k in cb.state:
        np.testing.assert_array_equal(ca.state[k], cb.state[k], err_msg=k)
    for k in cb.engine:
        np.testing.assert_array_equal(ca.engine[k], cb.engine[k], err_msg=k)
    assert [(r.key, r.next_time, r.next_count) for r in ca.observers] == [
        (r.key, r.next_time, r.next_count) for r in cb.observers
    ]
