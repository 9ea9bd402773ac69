"""The state of a run: a struct of numpy arrays, one row per particle.

The event loop updates particles lazily: ``pos[i]`` and ``vel[i]`` are particle ``i``'s
position and velocity at its own reference time ``tref[i]``, not at the current time.
The synchronized views (:attr:`State.positions`, :attr:`State.velocities`) extrapolate
every particle along its free-flight parabola to :attr:`State.time`; they are copies, so
reading them never perturbs the run.

Units: R, m, sqrt(gR), sqrt(R/g); spin in sqrt(g/R). Disks (``dim = 2``) have a scalar
spin, counter-clockwise positive; spheres (``dim = 3``) a spin vector.
x (and z in 3D) is wrapped into the primary period ``[0, Lx)``; ``wrap[i]`` counts the
periods particle ``i`` has been wrapped by, so :attr:`State.unwrapped_positions` is
continuous in time.

Rows are in storage order, not in particle order: a large system's particles are
re-ordered in memory by cell when its run starts and now and then afterwards
(``engine.sort_interval``), so that neighbours sit side by side. ``tag[i]`` is the id of
the particle in row ``i`` (its row in the initial state); ``a[state.by_tag]`` puts any
per-row array ``a`` in id order. Everything a row holds moves with it, so per-row
quantities stay consistent with each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .engine.loop import synchronized


@dataclass
class State:
    """Per-particle arrays (``N`` rows; ``dim`` = 2 or 3 columns for vectors) and the
    clock.

    The dimension is the length of ``box`` (``(Lx, Ly)`` or ``(Lx, Ly, Lz)``); ``pos``,
    ``vel`` are ``(N, dim)``, ``spin`` is ``(N,)`` for disks and ``(N, 3)`` for spheres,
    ``gravity`` has ``dim`` components. ``inertia`` is the moment of inertia
    ``I = k m R^2`` of each particle; ``species`` indexes the pair-closure table (all 0
    for a one-species system); ``tag`` is each row's particle id (default ``0 .. N-1``).
    """

    pos: np.ndarray
    vel: np.ndarray
    spin: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    box: tuple[float, ...]
    gravity: tuple[float, ...] = (0.0, 0.0)
    species: np.ndarray = field(default=None)  # type: ignore[arg-type]  # filled in __post_init__
    tref: np.ndarray = field(default=None)  # type: ignore[arg-type]  # filled in __post_init__
    wrap: np.ndarray = field(default=None)  # type: ignore[arg-type]  # filled in __post_init__
    clock: np.ndarray = field(default_factory=lambda: np.zeros(1))
    tag: np.ndarray = field(default=None)  # type: ignore[arg-type]  # filled in __post_init__

    def __post_init__(self) -> None:
        n = len(self.radius)
        d = len(self.box)
        if d not in (2, 3):
            raise ValueError(f"State.box: {self.box!r} has {d} lengths; 2 (disks) or 3 (spheres)")
        self.box = tuple(float(b) for b in self.box)
        self.pos = np.ascontiguousarray(self.pos, dtype=np.float64).reshape(n, -1)
        self.vel = np.ascontiguousarray(self.vel, dtype=np.float64).reshape(n, -1)
        spin_shape = (n,) if d == 2 else (n, 3)
        self.spin = np.ascontiguousarray(self.spin, dtype=np.float64).reshape(spin_shape)
        self.radius = np.ascontiguousarray(self.radius, dtype=np.float64)
        self.mass = np.ascontiguousarray(self.mass, dtype=np.float64).reshape(n)
        self.inertia = np.ascontiguousarray(self.inertia, dtype=np.float64).reshape(n)
        if self.species is None:
            self.species = np.zeros(n, dtype=np.int64)
        if self.tref is None:
            self.tref = np.full(n, float(self.clock[0]))
        if self.tag is None:
            self.tag = np.arange(n, dtype=np.int64)
        else:
            self.tag = np.ascontiguousarray(self.tag, dtype=np.int64).reshape(n)
            if not np.array_equal(np.sort(self.tag), np.arange(n)):
                raise ValueError(f"State.tag: must be a permutation of 0 .. {n - 1}")
        if self.wrap is None:
            self.wrap = np.zeros((n, self.pos.shape[1]), dtype=np.int64)
        g = tuple(float(x) for x in self.gravity)
        if len(g) == 2 and d == 3:
            g = (*g, 0.0)
        if len(g) != d:
            raise ValueError(f"State.gravity: {self.gravity!r} must have {d} components")
        self.gravity = g
        for name in ("radius", "mass", "inertia"):
            a = getattr(self, name)
            if not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ValueError(f"State.{name}: every value must be finite and > 0")
        if self.pos.shape != (n, d) or self.vel.shape != (n, d):
            raise ValueError(
                f"State.pos/vel: expected shape ({n}, {d}), got {self.pos.shape}, {self.vel.shape}"
            )

    @property
    def n(self) -> int:
        """Number of particles."""
        return len(self.radius)

    @property
    def by_tag(self) -> np.ndarray:
        """Row of each particle id: ``a[state.by_tag]`` is a per-row array in id order.

        >>> s = State(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3), np.ones(3),
        ...           np.ones(3), np.ones(3), (10.0, 10.0), tag=[2, 0, 1])
        >>> s.by_tag, s.tag[s.by_tag]
        (array([1, 2, 0]), array([0, 1, 2]))
        """
        return np.argsort(self.tag, kind="stable")

    @property
    def dim(self) -> int:
        return self.pos.shape[1]

    @property
    def time(self) -> float:
        """Simulated time, in sqrt(R/g)."""
        return float(self.clock[0])

    def _sync(self) -> tuple[np.ndarray, np.ndarray]:
        return synchronized(self.time, self.pos, self.vel, self.tref, self.gravity)

    @property
    def positions(self) -> np.ndarray:
        """Positions at :attr:`time` (copy), x (and z) in the primary period ``[0, L)``."""
        p = self._sync()[0]
        p[:, 0] %= self.box[0]
        if self.dim == 3:
            p[:, 2] %= self.box[2]
        return p

    @property
    def velocities(self) -> np.ndarray:
        """Velocities at :attr:`time` (copy)."""
        return self._sync()[1]

    @property
    def unwrapped_positions(self) -> np.ndarray:
        """Positions at :attr:`time` with the periodic wraps undone."""
        p = self._sync()[0]
        lx, ly = self.box[:2]
        p[:, 0] += self.wrap[:, 0] * lx
        if np.isfinite(ly):
            p[:, 1] += self.wrap[:, 1] * ly
        if self.dim == 3:
            p[:, 2] += self.wrap[:, 2] * self.box[2]
        return p

    def kinetic_energy(self) -> tuple[float, float]:
        """``(translational, rotational)`` kinetic energy at :attr:`time`, in m g R."""
        v = self.velocities
        w2 = self.spin**2 if self.spin.ndim == 1 else np.sum(self.spin**2, axis=1)
        return (
            0.5 * float(np.sum(self.mass * np.sum(v * v, axis=1))),
            0.5 * float(np.sum(self.inertia * w2)),
        )

    def potential_energy(self) -> float:
        """Gravitational potential energy ``-sum m g.r`` (unwrapped), in m g R."""
        p = self.unwrapped_positions
        g = np.asarray(self.gravity)
        return -float(np.sum(self.mass * (p @ g)))

    def momentum(self) -> np.ndarray:
        """Total linear momentum at :attr:`time`, in m sqrt(gR)."""
        return (self.mass[:, None] * self.velocities).sum(axis=0)

    def copy(self) -> State:
        return State(
            self.pos.copy(),
            self.vel.copy(),
            self.spin.copy(),
            self.radius.copy(),
            self.mass.copy(),
            self.inertia.copy(),
            self.box,
            self.gravity,
            self.species.copy(),
            self.tref.copy(),
            self.wrap.copy(),
            self.clock.copy(),
            self.tag.copy(),
        )
