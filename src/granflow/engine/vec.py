"""Small vectors for the compiled kernels: one code for disks (d = 2) and spheres (d = 3).

Inside the kernels a position, a velocity, a normal or an image offset is a tuple of
``d`` numbers, and the dimension is the *type* of those tuples: numba compiles every
kernel once per dimension it is called with, and each function here picks its 2D or 3D
body when that kernel is compiled (``numba.extending.overload``), so the 2D code has no
branch, load or multiplication for a third axis. LLVM inlines these small functions.

The dimension enters a kernel through its arrays: the spin is a scalar per particle in 2D
(``spin.shape == (N,)``) and a vector in 3D (``(N, 3)``); :func:`origin` turns that into
the zero vector every other function here takes its dimension from. Python-side arrays
are ``(N, d)`` (``granflow.state.State``).

The 2D bodies do their arithmetic in the order the 2D loop always did (``dx*dx + dy*dy``,
``x + (v + 0.5 g tau) tau``), so that 2D trajectories are bit-identical to those of the
loop before it was made dimension-generic.
"""

from __future__ import annotations

from numba import types
from numba.extending import overload

_NO_NRT = {"_nrt": False}  # the kernels that call these are compiled without NRT too


def origin(spin):
    """The zero vector of the dimension whose spins ``spin`` holds: ``(0.0, 0.0)`` for a
    ``(N,)`` array (disks), ``(0.0, 0.0, 0.0)`` for ``(N, 3)`` (spheres)."""


@overload(origin, jit_options=_NO_NRT)
def _origin(spin):
    if spin.ndim == 1:
        return lambda spin: (0.0, 0.0)
    return lambda spin: (0.0, 0.0, 0.0)


def pick(a, ix, iy, iz, like):
    """``(a[ix], a[iy])`` or ``(a[ix], a[iy], a[iz])``, as long as ``like`` (``iz`` is not
    read in 2D, so it may be past the end of a 2D parameter array)."""


@overload(pick, jit_options=_NO_NRT)
def _pick(a, ix, iy, iz, like):
    if like.count == 2:
        return lambda a, ix, iy, iz, like: (a[ix], a[iy])
    return lambda a, ix, iy, iz, like: (a[ix], a[iy], a[iz])


def vec(x, y, z, like):
    """``(x, y)`` or ``(x, y, z)``, as long as ``like`` (``z`` is dropped in 2D)."""


@overload(vec, jit_options=_NO_NRT)
def _vec(x, y, z, like):
    if like.count == 2:
        return lambda x, y, z, like: (x, y)
    return lambda x, y, z, like: (x, y, z)


def row(a, i, like):
    """Row ``i`` of an ``(N, d)`` array as a tuple as long as ``like``."""


@overload(row, jit_options=_NO_NRT)
def _row(a, i, like):
    if like.count == 2:
        return lambda a, i, like: (a[i, 0], a[i, 1])
    return lambda a, i, like: (a[i, 0], a[i, 1], a[i, 2])


def set_row(a, i, v):
    """``a[i, :] = v`` for a tuple ``v`` of length d."""


@overload(set_row, jit_options=_NO_NRT)
def _set_row(a, i, v):
    if v.count == 2:

        def set2(a, i, v):
            a[i, 0] = v[0]
            a[i, 1] = v[1]

        return set2

    def set3(a, i, v):
        a[i, 0] = v[0]
        a[i, 1] = v[1]
        a[i, 2] = v[2]

    return set3


def spin_of(spin, i):
    """Particle ``i``'s spin: a float (disks) or a 3-tuple (spheres)."""


@overload(spin_of, jit_options=_NO_NRT)
def _spin_of(spin, i):
    if spin.ndim == 1:
        return lambda spin, i: spin[i]
    return lambda spin, i: (spin[i, 0], spin[i, 1], spin[i, 2])


def set_spin(spin, i, w):
    """Store particle ``i``'s spin (a float or a 3-tuple)."""


@overload(set_spin, jit_options=_NO_NRT)
def _set_spin(spin, i, w):
    if spin.ndim == 1:

        def set1(spin, i, w):
            spin[i] = w

        return set1

    def set3(spin, i, w):
        spin[i, 0] = w[0]
        spin[i, 1] = w[1]
        spin[i, 2] = w[2]

    return set3


def dot(a, b):
    """``a . b``."""


@overload(dot, jit_options=_NO_NRT)
def _dot(a, b):
    if a.count == 2:
        return lambda a, b: a[0] * b[0] + a[1] * b[1]
    return lambda a, b: a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def add(a, b):
    """``a + b``."""


@overload(add, jit_options=_NO_NRT)
def _add(a, b):
    if a.count == 2:
        return lambda a, b: (a[0] + b[0], a[1] + b[1])
    return lambda a, b: (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    """``a - b``."""


@overload(sub, jit_options=_NO_NRT)
def _sub(a, b):
    if a.count == 2:
        return lambda a, b: (a[0] - b[0], a[1] - b[1])
    return lambda a, b: (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a, s):
    """``a * s`` for a scalar ``s``."""


@overload(scale, jit_options=_NO_NRT)
def _scale(a, s):
    if a.count == 2:
        return lambda a, s: (a[0] * s, a[1] * s)
    return lambda a, s: (a[0] * s, a[1] * s, a[2] * s)


def divide(a, s):
    """``a / s`` for a scalar ``s`` (a true division, not a product with ``1/s``)."""


@overload(divide, jit_options=_NO_NRT)
def _divide(a, s):
    if a.count == 2:
        return lambda a, s: (a[0] / s, a[1] / s)
    return lambda a, s: (a[0] / s, a[1] / s, a[2] / s)


def shift_x(a, s):
    """``a`` with ``s`` added to its x component only."""


@overload(shift_x, jit_options=_NO_NRT)
def _shift_x(a, s):
    if a.count == 2:
        return lambda a, s: (a[0] + s, a[1])
    return lambda a, s: (a[0] + s, a[1], a[2])


def cross(a, b):
    """``a x b`` of two 3-vectors."""


@overload(cross, jit_options=_NO_NRT)
def _cross(a, b):
    return lambda a, b: (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def free_flight(x, v, g, tau):
    """Position and velocity ``tau`` after ``(x, v)`` under the acceleration ``g``:
    ``(x + (v + g tau / 2) tau, v + g tau)``."""


@overload(free_flight, jit_options=_NO_NRT)
def _free_flight(x, v, g, tau):
    if x.count == 2:
        return lambda x, v, g, tau: (
            (
                x[0] + (v[0] + 0.5 * g[0] * tau) * tau,
                x[1] + (v[1] + 0.5 * g[1] * tau) * tau,
            ),
            (v[0] + g[0] * tau, v[1] + g[1] * tau),
        )
    return lambda x, v, g, tau: (
        (
            x[0] + (v[0] + 0.5 * g[0] * tau) * tau,
            x[1] + (v[1] + 0.5 * g[1] * tau) * tau,
            x[2] + (v[2] + 0.5 * g[2] * tau) * tau,
        ),
        (v[0] + g[0] * tau, v[1] + g[1] * tau, v[2] + g[2] * tau),
    )


def cell_coords(c, nx, ny, like):
    """Cell ``c``'s coordinates ``(cx, cy, cz)`` in a grid of ``nx x ny (x nz)`` cells
    numbered ``(cz ny + cy) nx + cx``; ``cz`` is 0 in 2D (a constant the compiler folds)."""


@overload(cell_coords, jit_options=_NO_NRT)
def _cell_coords(c, nx, ny, like):
    if like.count == 2:
        return lambda c, nx, ny, like: (c % nx, c // nx, 0)

    def coords3(c, nx, ny, like):
        cyz = c // nx
        cz = cyz // ny
        return c - cyz * nx, cyz - cz * ny, cz

    return coords3


def z_of(a):
    """``a``'s z component in 3D; the constant 0 in 2D (so that code for the third axis
    types in 2D too, where a branch on ``len(g) == 3`` leaves it out)."""


@overload(z_of, jit_options=_NO_NRT)
def _z_of(a):
    if a.count == 2:
        if isinstance(a.dtype, types.Integer):
            return lambda a: 0
        return lambda a: 0.0
    return lambda a: a[2]
