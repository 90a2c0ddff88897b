"""The cut-off: the minimum of the velocity error located inside a step (thesis eq 4.4), or predicted.

* :func:`brent_cutoff`: when ``|eps_v|^2`` grows, its minimum is bracketed by
  the last three step ends and found by Brent's method on the length of a
  single RK4 step from the first of them;
* :func:`predict_cutoff`: the time until the velocity error reaches zero from
  the sensed acceleration (flight IGM's minor loop, ``cut_mode = "predicted"``).
"""
import math

from .._jit import jit, jit_noalloc
from ..dynamics import NS, step
from ..models.frames import from_klm, target_state, to_klm
from ..models.gravity import gravity
from ..models.propulsion import PH_T1
from ..params import TGT_ELEMENTS


@jit_noalloc
def velocity_error(rec, s):
    """klm velocity error (eq 4.2, with eq 4.2c corrected) at the state's own insertion frame.

    The klm frame is placed at the current position (Gamma = range angle of
    ``r``), so ``l`` is radial and ``k`` horizontal in the target plane.

    Returns
    -------
    evk, evl, evm : float
        Velocity error components, m/s.
    """
    gam = math.atan2(s[0], s[1])
    vk, vl, vm = to_klm(gam, s[3], s[4], s[5])
    return (vk - rec.tgt_v * math.cos(rec.tgt_fpa),
            vl - rec.tgt_v * math.sin(rec.tgt_fpa),
            vm)


@jit_noalloc
def _ev2(rec, s):
    """``|eps_v|^2`` (m^2/s^2): against the circular target (:func:`velocity_error`) or, for a target
    by its elements, against its velocity on the radius of ``s``
    (:func:`core.models.frames.target_state`)."""
    if rec.tgt_kind == TGT_ELEMENTS:
        ts = target_state(rec.tgt_a, rec.tgt_e, rec.tgt_h[0], rec.tgt_h[1], rec.tgt_h[2], rec.tgt_p[0],
                          rec.tgt_p[1], rec.tgt_p[2], rec.tgt_argp_free != 0, rec.tgt_nu, rec.mu, s[0], s[1], s[2])
        a = s[3] - ts[3]
        b = s[4] - ts[4]
        c = s[5] - ts[5]
        return a * a + b * b + c * c
    a, b, c = velocity_error(rec, s)
    return a * a + b * b + c * c


@jit_noalloc
def _ev2o(rec, s, o):
    """:func:`_ev2` of the state held from ``s[o]`` (``o = 0``: the truth; ``NS``: the INS's view)."""
    if o == 0:
        return _ev2(rec, s)
    return _ev2(rec, s[o:])


@jit
def brent_cutoff(rec, t0, s0, hmax, thr, law, out, ins, W, t_ign):
    """Minimise ``|eps_v|^2`` over a single RK4 step of length ``h`` in ``[0, hmax]``.

    Brent's method (golden section with parabolic steps; Press et al.,
    *Numerical Recipes*, 10.3).  Leaves the state at the minimum in ``out``.
    With an INS (``ins[I_ON]`` set; states of :data:`core.dynamics.NSI` entries) the
    step is the truth's and the INS's together and the velocity error is the
    one the guidance sees, the INS's (its noise included).  The step is the
    held-thrust one (:func:`core.dynamics.step`).

    Returns
    -------
    h : float
        Step length to the minimum, s.
    iterations : int
    """
    cg = 0.3819660112501051
    o = out.shape[0] - NS  # where the guidance's view of the state starts
    atmo = rec.atmo_on != 0
    a = 0.0
    b = hmax
    xx = a + cg * (b - a)
    w = xx
    v = xx
    step(rec, rec.law, t0, s0, xx, thr, law, out, atmo, ins, W, t_ign)
    fx = _ev2o(rec, out, o)
    fw = fx
    fv = fx
    d = 0.0
    e = 0.0
    it = 0
    for it in range(1, 101):
        xm = 0.5 * (a + b)
        tol1 = 1e-10 + 1e-9 * abs(xx)
        tol2 = 2.0 * tol1
        if abs(xx - xm) <= tol2 - 0.5 * (b - a):
            break
        if abs(e) > tol1:
            r = (xx - w) * (fx - fv)
            q = (xx - v) * (fx - fw)
            p = (xx - v) * q - (xx - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            etemp = e
            e = d
            if abs(p) >= abs(0.5 * q * etemp) or p <= q * (a - xx) or p >= q * (b - xx):
                e = (a - xx) if xx >= xm else (b - xx)
                d = cg * e
            else:
                d = p / q
                u = xx + d
                if u - a < tol2 or b - u < tol2:
                    d = tol1 if xm - xx >= 0.0 else -tol1
        else:
            e = (a - xx) if xx >= xm else (b - xx)
            d = cg * e
        if abs(d) >= tol1:
            u = xx + d
        else:
            u = xx + (tol1 if d >= 0.0 else -tol1)
        step(rec, rec.law, t0, s0, u, thr, law, out, atmo, ins, W, t_ign)
        fu = _ev2o(rec, out, o)
        if fu <= fx:
            if u >= xx:
                a = xx
            else:
                b = xx
            v = w
            w = xx
            xx = u
            fv = fw
            fw = fx
            fx = fu
        else:
            if u < xx:
                a = u
            else:
                b = u
            if fu <= fw or w == xx:
                v = w
                w = u
                fv = fw
                fw = fu
            elif fu <= fv or v == xx or v == w:
                v = u
                fv = fu
    step(rec, rec.law, t0, s0, xx, thr, law, out, atmo, ins, W, t_ign)
    return xx, it


@jit_noalloc
def predict_cutoff(rec, s, o, tau, vex):
    """Time (s) until the velocity error reaches zero, from the state held from ``s[o]``.

    Velocity to be gained ``dV = v_f(r_c) - v - g dt`` where ``v_f`` is the
    target velocity at the predicted insertion point ``r_c = r + v dt``; the
    burn gains ``vex ln(tau / (tau - dt))``, so ``dt = tau (1 - exp(-|dV| / vex))``
    (fixed point, three passes).
    """
    x = s[o]
    y = s[o + 1]
    z = s[o + 2]
    vx = s[o + 3]
    vy = s[o + 4]
    vz = s[o + 5]
    gx, gy, gz = gravity(x, y, z, rec.mu)
    vfk = rec.tgt_v * math.cos(rec.tgt_fpa)
    vfl = rec.tgt_v * math.sin(rec.tgt_fpa)
    dtc = 0.0
    for _ in range(3):
        gam = math.atan2(x + vx * dtc, y + vy * dtc)
        fx, fy, fz = from_klm(gam, vfk, vfl, 0.0)
        dx = fx - vx - gx * dtc
        dy = fy - vy - gy * dtc
        dz = fz - vz - gz * dtc
        dv = math.sqrt(dx * dx + dy * dy + dz * dz)
        dtc = tau * (1.0 - math.exp(-dv / vex))
    return dtc


@jit_noalloc
def guidance_phase(gph, gnph, t):
    """Index of the guidance's phase (of ``gph``) that holds ``t`` (the last one after its end)."""
    for k in range(gnph):
        if t < gph[k, PH_T1] - 1e-9:
            return k
    return gnph - 1
