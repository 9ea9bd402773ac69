"""Triggers: schedules fire at exactly their instants, conditions filter them, the
combinations that cannot mean anything are refused, and a user's own schedule works."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granflow import Config, Simulation
from granflow.triggers import (
    After,
    And,
    Before,
    Condition,
    EveryCollisions,
    Not,
    Or,
    Periodic,
    Trigger,
)


class Log:
    wants_log = False

    def __init__(self) -> None:
        self.at: list[tuple[float, int]] = []

    def fire(self, sim) -> None:
        self.at.append((sim.state.time, sim.collisions))


def _run(trigger, time=6.0):
    sim = Simulation(Config())
    log = sim.attach(Log(), trigger)
    sim.run(time=time)
    return sim, np.array(log.at, dtype=float).reshape(-1, 2)


def test_or_fires_at_every_instant_of_either_schedule():
    _, at = _run(Or(Periodic(1.0), EveryCollisions(2000)))
    _, per = _run(Periodic(1.0))
    _, cnt = _run(EveryCollisions(2000))
    on_time = np.isclose(at[:, 0] % 1.0, 0.0, atol=1e-9) | np.isclose(at[:, 0] % 1.0, 1.0)
    on_count = at[:, 1] % 2000 == 0
    assert np.all(on_time | on_count)
    assert len(at) == len(per) + len(cnt) - int(np.sum(on_time & on_count))
    assert len(per) == 6 and len(cnt) > 2


def test_and_fires_at_the_schedule_instants_where_the_conditions_hold():
    _, at = _run(And(Periodic(0.25), After(time=1.0), Not(After(time=2.0))))
    np.testing.assert_allclose(at[:, 0], [1.0, 1.25, 1.5, 1.75], atol=1e-12)
    _, at = _run(And(EveryCollisions(1000), Before(collisions=3500)))
    assert list(at[:, 1]) == [1000, 2000, 3000]


def test_conditions_change_no_trajectory():
    a, _ = _run(And(Periodic(0.1), Before(time=3.0)))
    b = Simulation(Config())
    b.run(time=6.0)
    assert np.array_equal(a.state.positions, b.state.positions)
    assert a.collisions == b.collisions


def test_a_user_schedule_fires_at_its_own_instants():
    class Doubling(Trigger):
        """t = 0.5, 1, 2, 4, ...: a logarithmic schedule."""

        def next_time(self, t: float) -> float:
            return 0.5 * 2.0 ** (math.floor(math.log2(max(t, 0.25) / 0.5)) + 1)

    _, at = _run(Doubling(), time=5.0)
    np.testing.assert_allclose(at[:, 0], [0.5, 1.0, 2.0, 4.0])


def test_a_user_condition_filters_a_schedule():
    class DenseBed(Condition):
        def __call__(self, sim) -> bool:
            return sim.collisions > 5000

    _, at = _run(And(Periodic(0.5), DenseBed()))
    assert len(at) > 0 and np.all(at[:, 1] > 5000)


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: And(Periodic(1.0), EveryCollisions(10)), "exactly one schedule"),
        (lambda: Not(Periodic(1.0)), "is a schedule"),
        (lambda: Or(Periodic(1.0), Before(time=1.0)), "is a condition"),
        (lambda: Or(), "at least one"),
        (lambda: And(Periodic(1.0), 3), "is not a trigger"),
    ],
)
def test_combinations_that_cannot_mean_anything_are_refused(make, words):
    with pytest.raises((TypeError, ValueError), match=words):
        make()


def test_a_combined_trigger_resumes_from_a_checkpoint_on_its_schedule(tmp_path):
    """A checkpoint saves a combination by its repr and its next instants: the resumed
    run fires at the same instants as the run that went on."""
    from granflow.io.checkpoint import read_checkpoint, save_checkpoint

    trig = And(Or(Periodic(0.3), EveryCollisions(1500)), Before(time=5.0))
    sim = Simulation(Config())
    a = sim.attach(Log(), trig)
    sim.run(time=2.0)
    path = save_checkpoint(tmp_path / "c.h5", sim)
    sim.run(time=3.0)
    ck = read_checkpoint(path)
    sim_b = ck.simulation()
    b = sim_b.attach(Log(), And(Or(Periodic(0.3), EveryCollisions(1500)), Before(time=5.0)))
    assert ck.restore_observers(sim_b) == []
    sim_b.run(time=3.0)
    after = [x for x in a.at if x[0] > 2.0]
    assert b.at == after and len(after) > 5
