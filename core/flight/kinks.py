"""Steps that cross a kink of the right-hand side, re-taken in parts meeting at the crossing.

RK4 is fourth order only where the right-hand side is smooth.  The model has, inside the
atmosphere, a jump (the density drops to zero at the 86 km top) and kinks (the lapse rate of the
1976 atmosphere changes at each layer base; Cd is interpolated linearly between Mach
breakpoints).  A step straddling one loses its order: at 0.2 s steps these ~17 crossings moved
the insertion point along the track by 0.5-10 mm, against 0.01 mm for the smooth parts
(``bench/convergence.py``).  Each crossing is located inside the step and the step re-taken as
two steps meeting at it (:func:`resolve_kinks`); the run loop calls it when a step leaves the
altitude zone or Cd-slope interval it started in (:func:`kink_bounds`).
"""
import math

import numpy as np

from .._jit import jit, jit_noalloc
from ..dynamics import H_ATMO_TOP, _air_velocity, step
from ..models.atmosphere import _HB, H_TOP, R0_GEOPOT, density_isound
from ..params import ATMO_EXPONENTIAL

KINK_Z = np.array([R0_GEOPOT * hb / (R0_GEOPOT - hb) for hb in _HB[1:]])  # m geometric: layer bases
Z_ATMO_TOP = min(H_ATMO_TOP, R0_GEOPOT * H_TOP / (R0_GEOPOT - H_TOP))  # m geometric: density jump
ATMO_TOP_UNDERSHOOT = 1e-3  # m below the top at which a step crossing it is split
MACH_KINK_TOL = 1e-9  # Mach: a breakpoint reached within this is not crossed again


@jit
def _radius_rate(s):
    """Radius (m) and radial speed (m/s) of a state."""
    r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    return r, (s[0] * s[3] + s[1] * s[4] + s[2] * s[5]) / r


@jit
def mach_at(rec, s):
    """Mach number (-) of a state: air-relative speed over the speed of sound at its altitude
    (defined above the top of the atmosphere too, unlike :func:`_aero`'s)."""
    vx, vy, vz = _air_velocity(rec, s[0], s[1], s[2], s[3], s[4], s[5])
    _, isnd = density_isound(math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) - rec.re)
    return math.sqrt(vx * vx + vy * vy + vz * vz) * isnd


@jit
def _hermite_root(r0, d0, r1, d1, target):
    """Root in (0, 1) of the cubic Hermite interpolant p(0) = r0, p'(0) = d0, p(1) = r1, p'(1) = d1
    equal to ``target`` (Newton from the linear guess, four iterations); 2.0 if none."""
    x = (target - r0) / (r1 - r0)
    for _ in range(4):
        x2 = x * x
        x3 = x2 * x
        p = ((2.0 * x3 - 3.0 * x2 + 1.0) * r0 + (x3 - 2.0 * x2 + x) * d0
             + (-2.0 * x3 + 3.0 * x2) * r1 + (x3 - x2) * d1)
        dp = ((6.0 * x2 - 6.0 * x) * (r0 - r1) + (3.0 * x2 - 4.0 * x + 1.0) * d0
              + (3.0 * x2 - 2.0 * x) * d1)
        if dp == 0.0:
            return 2.0
        x -= (p - target) / dp
    if x > 0.0 and x < 1.0:
        return x
    return 2.0


@jit
def _cd_kink(rec, k):
    """True if the slope of the Cd table (clamped outside it) changes at breakpoint ``k``."""
    n = rec.n_cd
    m = rec.cd_mach
    c = rec.cd_val
    sl = 0.0 if k == 0 else (c[k] - c[k - 1]) / (m[k] - m[k - 1])
    sr = 0.0 if k == n - 1 else (c[k + 1] - c[k]) / (m[k + 1] - m[k])
    return sl != sr


@jit
def _zone_bounds(z):
    """Altitudes (m) of the kinks just below and above geometric altitude ``z`` (m)."""
    lo = -math.inf
    for k in range(KINK_Z.shape[0]):
        if KINK_Z[k] <= z:
            lo = KINK_Z[k]
        else:
            return lo, KINK_Z[k]
    if z < Z_ATMO_TOP:
        return lo, Z_ATMO_TOP
    return Z_ATMO_TOP, math.inf


@jit
def _mach_bounds(rec, m):
    """Mach numbers of the Cd-slope kinks just below and above ``m`` (-)."""
    lo = -math.inf
    for k in range(rec.n_cd):
        if _cd_kink(rec, k):
            if rec.cd_mach[k] <= m:
                lo = rec.cd_mach[k]
            else:
                return lo, rec.cd_mach[k]
    return lo, math.inf


@jit_noalloc
def resolve_kinks(rec, lid, t, s, h, thr, law, s_new, s_x, s_y, ins, W, t_ign):
    """Re-take a step ``(t, s) -> s_new`` of length ``h`` that crossed a kink, split at each crossing.

    Crossings: the geometric altitudes of the 1976 layer bases and of the
    top of the atmosphere (the radius's cubic Hermite interpolant from the
    step's end states and radial speeds, Newton; at the top aimed
    :data:`ATMO_TOP_UNDERSHOOT` below it, the part outside flown without drag
    so that no stage of either part samples the far side of the jump), and every Cd breakpoint where the
    table's slope changes (Mach interpolated linearly over the step, a trial
    step there, then the quadratic through the three Mach values; the
    trial-step Mach is within ~1e-4 of the breakpoint, the quadratic's within
    ~1e-9).  The earliest crossing is taken first; the rest of the step is
    checked again.  ``s`` is not modified; ``s_x`` and ``s_y`` are work
    states.  Every part is a step of the phase's thrust model ``thr``
    (:func:`core.dynamics.step`), with an INS (``ins[I_ON]`` set) of the truth and
    the INS together.

    Returns
    -------
    int
        RK4 steps taken besides the first (0 if nothing was crossed).
    """
    extra = 0
    tc = t
    hc = h
    start = s
    m0 = mach_at(rec, s)
    re = rec.re
    ncd = rec.n_cd
    cdm = rec.cd_mach
    for _ in range(64):
        m1 = mach_at(rec, s_new)
        r0 = math.sqrt(start[0] * start[0] + start[1] * start[1] + start[2] * start[2])
        r1 = math.sqrt(s_new[0] * s_new[0] + s_new[1] * s_new[1] + s_new[2] * s_new[2])
        z0 = r0 - re
        z1 = r1 - re
        if hc <= 1e-9 or (z0 >= Z_ATMO_TOP and z1 >= Z_ATMO_TOP):
            return extra
        # earliest altitude crossing
        xa = 2.0
        at_top = False
        lo = min(z0, z1)
        hi = max(z0, z1)
        if rec.atmo_on != ATMO_EXPONENTIAL and (lo < Z_ATMO_TOP <= hi or (lo < KINK_Z[-1] and hi > KINK_Z[0])):
            _, rd0 = _radius_rate(start)
            _, rd1 = _radius_rate(s_new)
            for k in range(KINK_Z.shape[0] + 1):
                zk = KINK_Z[k] if k < KINK_Z.shape[0] else Z_ATMO_TOP
                if lo < zk <= hi and z0 != zk:
                    tgt = zk + re
                    if k == KINK_Z.shape[0]:
                        tgt -= ATMO_TOP_UNDERSHOOT
                    x = _hermite_root(r0, hc * rd0, r1, hc * rd1, tgt)
                    if x < xa:
                        xa = x
                        at_top = k == KINK_Z.shape[0]
        # earliest Cd-breakpoint crossing (below the top only)
        xm = 2.0
        mk_sel = 0.0
        if ncd > 1 and z0 < Z_ATMO_TOP:
            mlo = min(m0, m1)
            mhi = max(m0, m1)
            for k in range(ncd):
                mk = cdm[k]
                if mlo < mk < mhi and abs(m0 - mk) > MACH_KINK_TOL and _cd_kink(rec, k):
                    x = (mk - m0) / (m1 - m0)
                    if x < xm:
                        xm = x
                        mk_sel = mk
        if xa > 1.0 and xm > 1.0:
            return extra
        if xa <= xm:
            h1 = xa * hc
            up = z1 > z0
            # at the top, the part of the step outside the atmosphere is flown without drag
            step(rec, lid, tc, start, h1, thr, law, s_x, not (at_top and not up), ins, W, t_ign)
            extra += 1
            if at_top and up:
                step(rec, lid, tc + h1, s_x, hc - h1, thr, law, s_new, False, ins, W, t_ign)
                return extra + 1
            mx = mach_at(rec, s_x)
        else:
            # trial step at the linear estimate, then the quadratic through (0, m0), (xm, mt), (1, m1)
            step(rec, lid, tc, start, xm * hc, thr, law, s_x, rec.atmo_on != 0, ins, W, t_ign)
            mt = mach_at(rec, s_x)
            x = xm
            # Newton on the quadratic q(x) = m0 + b x + c x^2 through the three points
            c2 = ((m1 - m0) - (mt - m0) / xm) / (1.0 - xm) if xm < 1.0 else 0.0
            b2 = (mt - m0) / xm - c2 * xm
            for _j in range(3):
                dq = b2 + 2.0 * c2 * x
                if dq == 0.0:
                    break
                x -= (m0 + b2 * x + c2 * x * x - mk_sel) / dq
            if not (x > 0.0 and x < 1.0):
                x = xm
            h1 = x * hc
            step(rec, lid, tc, start, h1, thr, law, s_x, rec.atmo_on != 0, ins, W, t_ign)
            extra += 2
            mx = mk_sel  # reached to ~1e-9: counted as on the breakpoint, not crossed again
        for j in range(s_y.shape[0]):
            s_y[j] = s_x[j]
        start = s_y
        tc = tc + h1
        hc = hc - h1
        m0 = mx
        step(rec, lid, tc, start, hc, thr, law, s_new, rec.atmo_on != 0, ins, W, t_ign)
        extra += 1
    return extra


@jit_noalloc
def kink_bounds(rec, s):
    """:func:`_zone_bounds` and :func:`_mach_bounds` at a state (the exponential atmosphere has no
    altitude kinks)."""
    if rec.atmo_on == ATMO_EXPONENTIAL:
        zlo, zhi = -math.inf, math.inf
    else:
        zlo, zhi = _zone_bounds(math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]) - rec.re)
    mlo, mhi = _mach_bounds(rec, mach_at(rec, s))
    return zlo, zhi, mlo, mhi


