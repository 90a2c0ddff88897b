"""The time history of a run: one row per recorded step (columns :data:`core.params.TRAJ_COLUMNS`)."""
import math

from .._jit import jit
from ..dynamics import aero_force
from ..guidance import record_angles


@jit
def traj_row(traj, n, t, s, gp, gy, F, stage, rec):
    """Write time-history row ``n`` (columns :data:`core.params.TRAJ_COLUMNS`); return ``n + 1``.

    ``gp``, ``gy``: the thrust's pitch and yaw (rad; ``nan`` unpowered), ``F``
    its thrust (N), ``stage`` the stage index (-1 before ignition).  Altitude,
    Mach and dynamic pressure are evaluated from the state.  A full array is
    left as it is (the row is dropped).
    """
    if n >= traj.shape[0]:
        return n
    traj[n, 0] = t
    for j in range(7):
        traj[n, 1 + j] = s[j]
    traj[n, 8] = gp
    traj[n, 9] = gy
    r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    traj[n, 10] = r - rec.re
    _, _, _, q, mach = aero_force(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    traj[n, 11] = mach
    traj[n, 12] = q
    traj[n, 13] = F
    traj[n, 14] = stage
    return n + 1


@jit
def record(rec, lid, traj, n, t, s, law, on, F, stage):
    """:func:`traj_row` at ``t`` with the law's thrust angles (:func:`core.guidance.record_angles`)
    while an engine burns (``on``: thrust ``F``, N), none otherwise; returns the rows written."""
    if on:
        gp, gy = record_angles(rec, lid, t, s, law)
        return traj_row(traj, n, t, s, gp, gy, F, stage, rec)
    return traj_row(traj, n, t, s, math.nan, math.nan, 0.0, stage, rec)
