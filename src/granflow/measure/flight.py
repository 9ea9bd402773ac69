"""A disk's state at a time: free flight under gravity from the state it was last updated to.

The engine updates a disk only at its own events: row ``i`` of ``pos``, ``vel`` holds the
state at time ``tref[i]``. Between events a disk flies freely under gravity ``(gx, gy)``,
so at time ``t`` (``tau = t - tref[i]``)::

    x = x_i + (u_i + gx tau / 2) tau      u = u_i + gx tau
    y = y_i + (v_i + gy tau / 2) tau      v = v_i + gy tau

Every measurement that samples the state between events uses :func:`free_flight`, in this
arithmetic order, so that they all see the same numbers to the last bit.
"""

from __future__ import annotations

from numba import njit

__all__ = ["free_flight"]


@njit(cache=True, inline="always")
def free_flight(i, t, pos, vel, tref, gx, gy):
    """Disk ``i``'s position and velocity ``(x, y, u, v)`` at time ``t``."""
    tau = t - tref[i]
    x = pos[i, 0] + (vel[i, 0] + 0.5 * gx * tau) * tau
    y = pos[i, 1] + (vel[i, 1] + 0.5 * gy * tau) * tau
    u = vel[i, 0] + gx * tau
    v = vel[i, 1] + gy * tau
    return x, y, u, v
