"""The collision log's record layout: one row per collision, written by the event loop
(:func:`granflow.engine.loop.advance`) and read by the measurements that need every
collision (the collisional stress, the rheology, the collision statistics, validation).

A log is a float64 array of shape ``(capacity, N_LOG)``; row ``k`` is the k-th collision
since the log was last emptied, and the columns are named by the ``L_*`` constants below
(the only place they are defined: import them from here). Units are those of
``docs/model.md``: lengths in R, times in sqrt(R/g), impulses in m sqrt(gR), energies in
m g R. A wall collision has ``L_J = -1 - w`` (``w`` the wall's row in the walls table),
impulse and branch vector taken from the particle's side, and ``L_YJ`` the contact point's
y, so that a wall's rows can be summed with the pairs' into one stress.

>>> from granflow.engine import records as R
>>> R.COLUMNS[R.L_PX], R.N_LOG == len(R.COLUMNS)
('px', True)
"""

from __future__ import annotations

#: numba inlines these constants into the kernels that use them: the cache-key check
#: (``tests/cache_keys.py``) treats this module as compiled code.
_COMPILED_CONSTANTS = True

L_T = 0  # time of the collision
L_I = 1  # particle i (row index at the time of the collision)
L_J = 2  # partner j, or -1 - wall index
L_PX = 3  # impulse on j (on the particle i for a wall), x
L_PY = 4
L_RX = 5  # branch vector r_j - r_i at contact (wall: particle centre - contact point)
L_RY = 6
L_YI = 7  # y of i's centre at contact
L_YJ = 8  # y of j's centre (wall: contact point = wall y)
L_DE = 9  # kinetic energy dissipated (a wall's: in the wall frame; >= 0)
L_GN = 10  # normal approach speed before the collision
L_GT = 11  # tangential slip velocity before the collision
L_TC = 12  # 1.0 if the TC model made the collision elastic
L_XI = 13  # x of i's centre at contact
N_LOG = 14
# 3D (spheres) only: a 3D log has these columns after the 2D ones, and L_GT is the
# magnitude of the tangential slip
L_PZ = 14  # impulse, z
L_RZ = 15  # branch vector, z
L_ZI = 16  # z of i's centre at contact
N_LOG_3D = 17

#: Column names, in column order (for tables and files).
COLUMNS = ("t", "i", "j", "px", "py", "rx", "ry", "yi", "yj", "de", "gn", "gt", "tc", "xi")
#: The columns of a 3D log.
COLUMNS_3D = (*COLUMNS, "pz", "rz", "zi")


def log_width(dim: int) -> int:
    """Columns of a collision log in ``dim`` dimensions."""
    return N_LOG_3D if dim == 3 else N_LOG
