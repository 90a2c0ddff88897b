"""Propulsion and stage sequence (thesis eqs 2.29, 2.35, 2.36).

Thrust ``F = mdot g0 Isp`` (eqs 2.35, 2.36); ``dm/dt = -mdot`` while a stage
burns (eq 2.29).  A stage burns from its ignition until its planned burn time
or until its loaded propellant is gone, whichever is first; then it drops its
jettison mass and the vehicle coasts for the stage's coast time before the next
ignition.  The last stage burns until guidance cut-off.

The sequence is laid out in advance as *phases* on the time axis from ignition,
so that every staging event falls on an integration step boundary.
"""
import math

from .._jit import jit

# phase table columns
PH_T0 = 0  # start time from ignition, s
PH_T1 = 1  # end time, s (inf for the open last burn)
PH_MDOT = 2  # mass flow, kg/s (0 in a coast)
PH_VEX = 3  # exhaust velocity, m/s
PH_STAGE = 4  # stage index (0-based)
PH_DEPLETE = 5  # 1 if the phase ends by propellant depletion of the last stage
PH_F = 6  # thrust, N (vacuum; held over the phase unless PH_MODEL says otherwise): mdot vex for the stages
PH_AE = 7  # nozzle exit area of the engines burning, m^2 (thrust falls by p A_e)
PH_MASK = 8  # engine sets burning, a bit each (vehicle description 2; 0 for the stages)
PH_MODEL = 9  # 1: thrust from the engine model at each RK4 stage (exit area, a thrust table); 0: held
NPH = 10


@jit
def stage_phases(n_stages, isp, mdot, burn, prop, coast, g0, out):
    """Fill ``out`` (rows: phases) with the burn/coast sequence from ignition.

    Parameters
    ----------
    n_stages : int
        Number of stages.
    isp, mdot, burn, prop, coast : ndarray
        Per stage: specific impulse (s), mass flow (kg/s), planned burn time
        (s, inf = until cut-off), loaded propellant (kg, inf = unlimited),
        coast after burnout (s).
    g0 : float
        Standard gravity used to turn Isp into exhaust velocity, m/s^2.
    out : ndarray, shape (>= 2 n_stages, NPH)
        Filled in place.

    Returns
    -------
    int
        Number of phases written.
    """
    t = 0.0
    k = 0
    for s in range(n_stages):
        tb = burn[s]
        dep = 0.0
        if mdot[s] > 0.0:
            td = prop[s] / mdot[s]
            if td <= tb and math.isfinite(td):
                tb = td
                dep = 1.0 if s == n_stages - 1 else 0.0
        out[k, PH_T0] = t
        out[k, PH_T1] = t + tb
        out[k, PH_MDOT] = mdot[s]
        out[k, PH_VEX] = isp[s] * g0
        out[k, PH_STAGE] = s
        out[k, PH_DEPLETE] = dep
        out[k, PH_F] = mdot[s] * out[k, PH_VEX]
        k += 1
        t = t + tb
        if s < n_stages - 1 and coast[s] > 0.0:
            out[k, PH_T0] = t
            out[k, PH_T1] = t + coast[s]
            out[k, PH_MDOT] = 0.0
            out[k, PH_VEX] = 0.0
            out[k, PH_STAGE] = s
            out[k, PH_DEPLETE] = 0.0
            k += 1
            t = t + coast[s]
    return k


@jit
def thrust_integrals(vex, tau, d, s0):
    """Thrust integrals of one burn of constant mass flow (thesis Table 3.1, corrected).

    With the thrust acceleration ``a(u) = vex / (tau - u)`` for local time
    ``u`` in ``[0, d]`` and the burn starting at time ``s0`` from now:

    * ``L = int a du = vex ln(tau / (tau - d))`` (velocity gained);
    * ``J = int a u du = tau L - vex d``;
    * ``P = int a u^2 du = tau J - vex d^2 / 2``.

    Parameters
    ----------
    vex : float
        Exhaust velocity, m/s.
    tau : float
        Time to burn the whole current mass at the current mass flow,
        ``m / mdot``, s (must exceed ``d``).
    d : float
        Burn duration, s.
    s0 : float
        Start of the burn measured from now, s.

    Returns
    -------
    L, J, P : float
        The burn's contributions to ``int a ds``, ``int a s ds`` and
        ``int a s^2 ds`` over global time ``s`` (m/s, m, m s).

    Notes
    -----
    Over a sequence of burns and coasts ending at ``T``, the double integrals
    follow by integrating by parts: ``S = T L - J`` (thesis's S, position
    gained) and ``Q = T J - P`` (thesis's Q).  For a single burn from now
    these reduce to ``S = T L - J`` and ``Q = tau S - vex T^2 / 2``.
    """
    if d <= 0.0:
        return 0.0, 0.0, 0.0
    return thrust_integrals_from_l(vex, tau, d, s0, vex * math.log(tau / (tau - d)))


@jit
def thrust_integrals_from_l(vex, tau, d, s0, l):
    """:func:`thrust_integrals` with ``L = vex ln(tau / (tau - d))`` already known (m/s).

    The time-to-go solution knows ``ln(tau / (tau - d))`` of the segment it
    ends in exactly (:func:`core.guidance.igm._tgo_x`), so the integrals there need no
    logarithm.
    """
    j = tau * l - vex * d
    p = tau * j - 0.5 * vex * d * d
    return l, s0 * l + j, s0 * s0 * l + 2.0 * s0 * j + p


@jit
def set_thrust(rec, g, tau, p):
    """Thrust (N) and mass flow (kg/s) of engine set ``g`` of a run record (vehicle description 2,
    fields ``gr_*``) ``tau`` s after its ignition at ambient pressure ``p`` (Pa).

    ``F = n (T_vac(tau) - p A_e)`` (never below zero: an overexpanded nozzle at sea level gives
    no negative thrust), ``mdot = n mdot_1`` at a constant vacuum thrust, or ``n T_vac(tau) /
    (Isp g0)`` with a thrust table (linear between its points, clamped at its ends): the mass
    flow follows the vacuum thrust at the vacuum Isp, so the table integrates to the propellant
    (``int T_vac dtau = m_p Isp g0 / n``, checked at load).
    """
    n = rec.gr_n[g]
    nt = rec.gr_ntab[g]
    if nt > 0:
        tt = rec.gr_tab_t[g]
        ff = rec.gr_tab_f[g]
        if tau <= tt[0]:
            tv = ff[0]
        elif tau >= tt[nt - 1]:
            tv = ff[nt - 1]
        else:
            lo = 0
            while tt[lo + 1] < tau:
                lo += 1
            tv = ff[lo] + (tau - tt[lo]) * (ff[lo + 1] - ff[lo]) / (tt[lo + 1] - tt[lo])
        md = n * tv / (rec.gr_isp[g] * rec.g0)
    else:
        tv = rec.gr_tvac[g]
        md = n * rec.gr_mdot[g]
    F = n * (tv - p * rec.gr_ae[g])
    return (F if F > 0.0 else 0.0), md
