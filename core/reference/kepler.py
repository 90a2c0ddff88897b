"""Two-body coast arcs by the universal variable (numpy and CasADi): the exact vacuum coast of
:mod:`core.reference.ascent`.

A coast in vacuum under inverse-square gravity is a conic.  With ``alpha = 2/r0 - v0^2/mu``
(``1/a``), ``sigma0 = r0 . v0 / sqrt(mu)`` and the universal anomaly ``chi`` (sqrt(m)),
``z = alpha chi^2``, Kepler's equation in universal form (Vallado, *Fundamentals of
Astrodynamics and Applications*, Algorithm 8; Bate, Mueller, White, ch. 4) is::

    sqrt(mu) dt = sigma0 chi^2 C(z) + (1 - alpha r0) chi^3 S(z) + r0 chi
    r  = chi^2 C + sigma0 chi (1 - z S) + r0 (1 - z C)

and the state after ``dt`` follows from the Lagrange coefficients::

    f = 1 - chi^2 C / r0,         g = dt - chi^3 S / sqrt(mu),
    fdot = sqrt(mu) chi (z S - 1) / (r r0),   gdot = 1 - chi^2 C / r
    r1 = f r0 + g v0,             v1 = fdot r0 + gdot v0

with the Stumpff functions ``C(z) = (1 - cos sqrt z) / z``, ``S(z) = (sqrt z - sin sqrt z) /
z^(3/2)`` (their hyperbolic forms for ``z < 0``).  For any ``chi`` the state ``(r1, v1)`` lies on
the conic of ``(r0, v0)``: its angular momentum and energy are those of the start to rounding
(``f gdot - fdot g = 1`` identically), whatever ``chi`` -- so a coast of the NLP conserves them
exactly, and only the time equation ties ``chi`` to ``dt``.  In the transcription ``chi`` is a
variable of each coast interval and the time equation a constraint (no Newton iteration inside
the NLP); :func:`solve_chi` solves it in numpy for the guess and for :func:`propagate`.

Units inside: ``DU`` = the Earth's radius, ``TU = sqrt(DU^3 / mu)`` (mu = 1); ``chi`` in
``sqrt(DU)`` (about pi for half an orbit of a low orbit, 9 for half the transfer to 100 000 km).

The Stumpff functions are their series for ``|z| <= 0.1`` (truncated after ``z^5``: the first term
left out is below 1e-17 there) and the closed forms beyond, each evaluated with its argument
clamped into its own range, so that the branch not selected stays finite for CasADi's
``if_else`` (which evaluates both, and their derivatives).
"""
from __future__ import annotations

import math

import numpy as np

#: |z| below which the Stumpff functions are their series
Z_SERIES = 0.1
#: hyperbolic z is clamped here in the closed form (cosh 20 = 2.4e8: no overflow on a wild iterate)
Z_HYPER_MIN = -400.0

_C_SERIES = [1.0 / math.factorial(2 * k + 2) * (-1) ** k for k in range(6)]
_S_SERIES = [1.0 / math.factorial(2 * k + 3) * (-1) ** k for k in range(6)]


def units(mu, re):
    """``(DU, TU, VU)``: m, s, m/s of the canonical units (``DU = re``, ``TU = sqrt(re^3 / mu)``)."""
    du = float(re)
    tu = math.sqrt(du ** 3 / float(mu))
    return du, tu, du / tu


# ---------------------------------------------------------------------------------------------
# numpy
# ---------------------------------------------------------------------------------------------
def stumpff(z):
    """``C(z), S(z)`` (numpy scalars; the series near 0)."""
    z = float(z)
    if abs(z) <= Z_SERIES:
        c = sum(a * z ** k for k, a in enumerate(_C_SERIES))
        s = sum(a * z ** k for k, a in enumerate(_S_SERIES))
        return c, s
    if z > 0.0:
        q = math.sqrt(z)
        return (1.0 - math.cos(q)) / z, (q - math.sin(q)) / (z * q)
    q = math.sqrt(-z)
    return (math.cosh(q) - 1.0) / (-z), (math.sinh(q) - q) / (-z * q)


def time_of_chi(r0, v0, chi):
    """``(dt, r)`` in canonical units (mu = 1): the time equation and the radius at ``chi``."""
    r0 = np.asarray(r0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    rn = math.sqrt(r0 @ r0)
    sig = float(r0 @ v0)
    alpha = 2.0 / rn - float(v0 @ v0)
    z = alpha * chi * chi
    c, s = stumpff(z)
    t = sig * chi * chi * c + (1.0 - alpha * rn) * chi ** 3 * s + rn * chi
    r = chi * chi * c + sig * chi * (1.0 - z * s) + rn * (1.0 - z * c)
    return t, r


def solve_chi(r0, v0, dt, tol=1e-14, max_iter=60):
    """The universal anomaly of a coast of ``dt`` (canonical units), by Newton (``dt/dchi = r``),
    from Vallado's starting value (``sqrt(mu) dt alpha`` for an ellipse), bisection-safeguarded."""
    r0 = np.asarray(r0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    dt = float(dt)
    if dt == 0.0:
        return 0.0
    rn = math.sqrt(r0 @ r0)
    alpha = 2.0 / rn - float(v0 @ v0)
    chi = dt * alpha if alpha > 1e-6 else dt / rn
    lo, hi = 0.0, None
    for _ in range(max_iter):
        t, r = time_of_chi(r0, v0, chi)
        if t < dt:
            lo = max(lo, chi)
        else:
            hi = chi if hi is None else min(hi, chi)
        step = (t - dt) / r
        new = chi - step
        if not (new > lo and (hi is None or new < hi)):
            new = 0.5 * (lo + hi) if hi is not None else 2.0 * chi + 1e-3
        if abs(new - chi) <= tol * max(1.0, abs(chi)):
            return new
        chi = new
    return chi


def propagate_canonical(r0, v0, dt, chi=None):
    """State after a coast of ``dt`` (canonical units): ``(r1, v1, chi)``."""
    r0 = np.asarray(r0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    chi = solve_chi(r0, v0, dt) if chi is None else float(chi)
    rn = math.sqrt(r0 @ r0)
    alpha = 2.0 / rn - float(v0 @ v0)
    z = alpha * chi * chi
    c, s = stumpff(z)
    t, r = time_of_chi(r0, v0, chi)
    f = 1.0 - chi * chi * c / rn
    g = t - chi ** 3 * s
    fd = chi * (z * s - 1.0) / (r * rn)
    gd = 1.0 - chi * chi * c / r
    return f * r0 + g * v0, fd * r0 + gd * v0, chi


def propagate(r0, v0, dt, mu, re=6_378_137.0):
    """Position (m) and velocity (m/s) after a vacuum coast of ``dt`` seconds (any conic)."""
    du, tu, vu = units(mu, re)
    r1, v1, _ = propagate_canonical(np.asarray(r0, dtype=float) / du, np.asarray(v0, dtype=float) / vu, dt / tu)
    return r1 * du, v1 * vu


def time_to_apoapsis(r, v, mu):
    """Time (s) from the state to the next apoapsis of its ellipse (inf if not an ellipse)."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    rn = math.sqrt(r @ r)
    en = 0.5 * float(v @ v) - mu / rn
    if en >= 0.0:
        return math.inf
    a = -mu / (2.0 * en)
    h = np.cross(r, v)
    ev = np.cross(v, h) / mu - r / rn
    e = float(np.linalg.norm(ev))
    n = math.sqrt(mu / a ** 3)
    if e < 1e-10:
        return math.pi / n
    cosE = (1.0 - rn / a) / e
    sinE = float(r @ v) / (e * math.sqrt(mu * a))
    E = math.atan2(sinE, cosE) % (2.0 * math.pi)
    M = E - e * math.sin(E)
    return ((math.pi - M) % (2.0 * math.pi)) / n


# ---------------------------------------------------------------------------------------------
# CasADi
# ---------------------------------------------------------------------------------------------
def stumpff_casadi(z):
    """``C(z), S(z)`` CasADi-symbolic: the series for ``|z| <= Z_SERIES``, the closed forms beyond,
    each branch's argument clamped into its range (finite values and derivatives everywhere)."""
    from .optimal import _ca

    ca = _ca()
    zs = ca.fmin(ca.fmax(z, -Z_SERIES), Z_SERIES)
    c_ser = sum(a * zs ** k for k, a in enumerate(_C_SERIES))
    s_ser = sum(a * zs ** k for k, a in enumerate(_S_SERIES))
    ze = ca.fmax(z, Z_SERIES)
    qe = ca.sqrt(ze)
    c_ell = (1.0 - ca.cos(qe)) / ze
    s_ell = (qe - ca.sin(qe)) / (ze * qe)
    zh = ca.fmin(ca.fmax(z, Z_HYPER_MIN), -Z_SERIES)
    qh = ca.sqrt(-zh)
    c_hyp = (ca.cosh(qh) - 1.0) / (-zh)
    s_hyp = (ca.sinh(qh) - qh) / (-zh * qh)
    c = ca.if_else(z > Z_SERIES, c_ell, ca.if_else(z < -Z_SERIES, c_hyp, c_ser))
    s = ca.if_else(z > Z_SERIES, s_ell, ca.if_else(z < -Z_SERIES, s_hyp, s_ser))
    return c, s


def coast_function(nsamples, name="kepler_coast"):
    """CasADi function of one coast interval in canonical units.

    Inputs ``r0`` (3), ``v0`` (3), ``chi`` (1), ``dt`` (1); outputs ``r1`` (3), ``v1`` (3), the
    time equation's residual ``t(chi) - dt`` (1) and the radius at ``chi j / nsamples``,
    ``j = 1..nsamples`` (the points where a floor is imposed: evenly spread in the universal
    anomaly, i.e. in eccentric anomaly on an ellipse -- densest in time near periapsis)."""
    from .optimal import _ca

    ca = _ca()
    r0 = ca.SX.sym("r0", 3)
    v0 = ca.SX.sym("v0", 3)
    chi = ca.SX.sym("chi")
    dt = ca.SX.sym("dt")
    rn = ca.sqrt(ca.sumsqr(r0))
    sig = ca.dot(r0, v0)
    alpha = 2.0 / rn - ca.sumsqr(v0)

    def at(x):
        z = alpha * x * x
        c, s = stumpff_casadi(z)
        t = sig * x * x * c + (1.0 - alpha * rn) * x ** 3 * s + rn * x
        r = x * x * c + sig * x * (1.0 - z * s) + rn * (1.0 - z * c)
        return z, c, s, t, r

    z, c, s, t, r = at(chi)
    f = 1.0 - chi * chi * c / rn
    g = t - chi ** 3 * s
    fd = chi * (z * s - 1.0) / (r * rn)
    gd = 1.0 - chi * chi * c / r
    radii = [at(chi * (j + 1.0) / nsamples)[4] for j in range(int(nsamples))]
    return ca.Function(name, [r0, v0, chi, dt], [f * r0 + g * v0, fd * r0 + gd * v0, t - dt, ca.vertcat(*radii)])


__all__ = ["Z_SERIES", "coast_function", "propagate", "propagate_canonical", "solve_chi", "stumpff",
           "stumpff_casadi", "time_of_chi", "time_to_apoapsis", "units"]
