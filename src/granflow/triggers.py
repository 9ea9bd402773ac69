"""When an observer fires: triggers, and how to combine them.

An event-driven run has no time step, so a trigger is a *schedule*: the instants (of
simulated time, or of the collision count) at which the run stops for its observer. The run
stops exactly there, so where a run is interrupted and resumed cannot move a firing.

* Schedules: :class:`Periodic` (every ``interval`` of simulated time), :class:`EveryCollisions`
  (every ``n`` collisions), and :class:`Or` of schedules (every instant of any of them). A
  user-defined schedule subclasses :class:`Trigger` and says when it is next due
  (:meth:`~Trigger.next_time` and/or :meth:`~Trigger.next_count`).
* Conditions: :class:`Before`, :class:`After`, :class:`Not` of a condition, or a subclass of
  :class:`Condition` with ``__call__(sim) -> bool``. A condition never stops the run by
  itself; ``And(schedule, condition, ...)`` fires at the schedule's instants where every
  condition holds.

Why not every combination (as ``hoomd.trigger`` allows on time steps): two schedules of
continuous time almost never share an instant, so ``And(Periodic(1), EveryCollisions(10))``
would almost never fire, and ``Not(Periodic(1))`` has no instants to fire at. Such
combinations are refused with a message saying how to write what was meant.

>>> from granflow import Config, Simulation
>>> from granflow.triggers import And, Before, EveryCollisions, Or, Periodic
>>> class Count:
...     n = 0
...     wants_log = False
...     def fire(self, sim):
...         self.n += 1
>>> sim = Simulation(Config())
>>> early = sim.attach(Count(), And(Periodic(0.5), Before(time=2.0)))
>>> both = sim.attach(Count(), Or(Periodic(1.0), EveryCollisions(500)))
>>> sim.run(time=4.0)
>>> early.n   # t = 0.5, 1.0, 1.5
3
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = [
    "NEVER",
    "After",
    "And",
    "Before",
    "Condition",
    "EveryCollisions",
    "Not",
    "Or",
    "Periodic",
    "Trigger",
]

#: ``next_count`` of a trigger that never fires on a collision count.
NEVER = 2**62


class Trigger:
    """A schedule: the instants at which an observer fires.

    Subclass it and override :meth:`next_time` (simulated time) and/or :meth:`next_count`
    (collisions); the run stops at the earliest instant any attached trigger names, fires
    the observers that are due, and asks their triggers again. Both must be deterministic
    functions of their argument (a resumed run asks them again from its checkpoint)."""

    def next_time(self, t: float) -> float:
        """The first firing time after ``t`` (sqrt(R/g)); ``inf``: none."""
        return math.inf

    def next_count(self, c: int) -> int:
        """The first firing collision count after ``c``; :data:`NEVER`: none."""
        return NEVER

    def __call__(self, sim: Any) -> bool:
        """Whether to fire at an instant of the schedule (a schedule always does)."""
        return True


@dataclass(frozen=True)
class Periodic(Trigger):
    """Fires every ``interval`` of simulated time (sqrt(R/g)), at ``phase + k interval``."""

    interval: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        if not (self.interval > 0 and math.isfinite(self.interval)):
            raise ValueError(f"Periodic.interval = {self.interval}: must be finite and > 0")

    def next_time(self, t: float) -> float:
        """The first firing time after ``t`` (by more than a rounding error: a trigger
        that just fired at ``t`` is not due again at ``t`` plus one ulp)."""
        k = math.floor((t - self.phase) / self.interval) + 1
        nt = self.phase + k * self.interval
        while nt <= t + 1e-9 * self.interval:
            k += 1
            nt = self.phase + k * self.interval
        return nt


@dataclass(frozen=True)
class EveryCollisions(Trigger):
    """Fires after every ``n`` collisions (particle/particle + wall)."""

    n: int

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ValueError(f"EveryCollisions.n = {self.n}: must be >= 1")

    def next_count(self, c: int) -> int:
        return (c // self.n + 1) * self.n


class Condition(Trigger):
    """A condition on the run's state, checked at the instants of a schedule it is combined
    with (``And(schedule, condition)``); it never stops the run itself. Subclass it and
    define ``__call__(sim) -> bool``."""

    def __call__(self, sim: Any) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__}: define __call__(sim) -> bool")


def _is_schedule(t: Trigger) -> bool:
    return not isinstance(t, Condition | And)


def _check(parts: tuple[Any, ...], who: str) -> None:
    if not parts:
        raise ValueError(f"{who}(): give at least one trigger")
    bad = [p for p in parts if not isinstance(p, Trigger)]
    if bad:
        raise TypeError(
            f"{who}: {bad[0]!r} is not a trigger (Periodic, EveryCollisions, "
            "Or, And, Before, After, Not, or a subclass of Trigger)"
        )


class Or(Trigger):
    """Every instant of any of the schedules ``parts``."""

    def __init__(self, *parts: Trigger) -> None:
        _check(parts, "Or")
        cond = [p for p in parts if not _is_schedule(p)]
        if cond:
            raise TypeError(
                f"Or: {cond[0]!r} is a condition (or an And with one), which has no instants "
                "of its own; Or combines schedules. Write And(Or(schedules...), condition) to "
                "fire at the schedules' instants where the condition holds"
            )
        self.parts = parts

    def next_time(self, t: float) -> float:
        return min(p.next_time(t) for p in self.parts)

    def next_count(self, c: int) -> int:
        return min(p.next_count(c) for p in self.parts)

    def __repr__(self) -> str:
        return f"Or({', '.join(map(repr, self.parts))})"

    def __eq__(self, other: object) -> bool:
        return type(other) is Or and other.parts == self.parts

    def __hash__(self) -> int:
        return hash(("Or", self.parts))


class And(Trigger):
    """The instants of one schedule at which every condition holds:
    ``And(Periodic(0.1), After(time=50.0))`` fires every 0.1 from t = 50 on."""

    def __init__(self, *parts: Trigger) -> None:
        _check(parts, "And")
        sched = [p for p in parts if _is_schedule(p)]
        if len(sched) != 1:
            raise TypeError(
                f"And: needs exactly one schedule (Periodic, EveryCollisions, Or, ...) and "
                f"conditions (Before, After, Not, ...); got {len(sched)} schedules in "
                f"{parts!r}. Two schedules almost never share an instant: for the instants "
                "of either, use Or"
            )
        self.schedule = sched[0]
        self.conditions = tuple(p for p in parts if p is not self.schedule)
        self.parts = parts

    def next_time(self, t: float) -> float:
        return self.schedule.next_time(t)

    def next_count(self, c: int) -> int:
        return self.schedule.next_count(c)

    def __call__(self, sim: Any) -> bool:
        return self.schedule(sim) and all(c(sim) for c in self.conditions)

    def __repr__(self) -> str:
        return f"And({', '.join(map(repr, self.parts))})"

    def __eq__(self, other: object) -> bool:
        return type(other) is And and other.parts == self.parts

    def __hash__(self) -> int:
        return hash(("And", self.parts))


@dataclass(frozen=True)
class Before(Condition):
    """Holds while the simulated time is below ``time`` and the collision count below
    ``collisions`` (either may be omitted)."""

    time: float | None = None
    collisions: int | None = None

    def __call__(self, sim: Any) -> bool:
        return (self.time is None or sim.state.time < self.time) and (
            self.collisions is None or sim.collisions < self.collisions
        )


@dataclass(frozen=True)
class After(Condition):
    """Holds once the simulated time has reached ``time`` and the collision count
    ``collisions`` (either may be omitted)."""

    time: float | None = None
    collisions: int | None = None

    def __call__(self, sim: Any) -> bool:
        return (self.time is None or sim.state.time >= self.time) and (
            self.collisions is None or sim.collisions >= self.collisions
        )


class Not(Condition):
    """Holds where the condition ``cond`` does not."""

    def __init__(self, cond: Trigger) -> None:
        if not isinstance(cond, Condition):
            raise TypeError(
                f"Not: {cond!r} is a schedule; the instants it does not name are every other "
                "instant, at which nothing can fire. Not takes a condition (Before, After, "
                "...), e.g. And(Periodic(1.0), Not(Before(time=10.0)))"
            )
        self.cond = cond

    def __call__(self, sim: Any) -> bool:
        return not self.cond(sim)

    def __repr__(self) -> str:
        return f"Not({self.cond!r})"

    def __eq__(self, other: object) -> bool:
        return type(other) is Not and other.cond == self.cond

    def __hash__(self) -> int:
        return hash(("Not", self.cond))
