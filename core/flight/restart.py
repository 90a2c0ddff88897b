"""A guided coast and restart of the upper engine set: two-burn ascent (vehicle description 2).

A scenario whose sequence holds a ``restart`` event of its last engine set (fields ``rs_*`` of
:data:`core.params.RUN_DTYPE`, ``docs/vehicles.md``) flies that set in two burns with a conic coast
between them, all in the one run loop (:func:`core.flight.loop._loop`):

* **burn 1** (``L.leg = 1``) is guided (PEG) to the *transfer orbit*: in the target's plane, its
  perigee at the coast arc's floor ``rs_floor`` (the scenario's minimum perigee of the coast arc)
  and its apoapsis at the target's apoapsis radius, entered at its perigee (true anomaly 0, the
  argument of perigee free): ``rs_a``, ``rs_e``.  Its cut-off is the run loop's (the minimum of
  the velocity error against that orbit, :func:`core.flight.cutoff._ev2` with ``leg = 1``);
* at that cut-off :func:`coast_start` sets the coast's length (the guidance's choice, from the
  state the guidance knows and its knowledge of the set) and lays the coast and burn 2 into the
  phase tables, the truth's and the guidance's: the burn's row ends at the cut-off, a coast row
  follows to the restart, then burn 2 with the propellant left less the restart's
  (``rs_prop``: ullage and start, burned without thrust at the restart).  No guidance cycle runs
  in the coast; the vehicle flies its conic (the same RK4 step, zero thrust);
* **burn 2** (``L.leg = 0``): PEG starts afresh (:func:`core.guidance.restart_law`) at the restart
  for the scenario's own target and the run ends at its cut-off, as a single-burn run does.

The coast's length: the time to the transfer orbit's apoapsis less half of burn 2's predicted
duration (the burn centred on the apoapsis, where an impulse would be given), clipped to the
scenario's ``[rs_min, rs_max]``.  Burn 2's duration is predicted from the speed it must add at
the apoapsis (the target orbit's speed at that radius less the coast's) by the rocket equation
at the guidance's mass and exhaust velocity.

Nothing here raises: a restart with no propellant left to burn (the truth's) ends the run with
``propellant_depleted`` at the cut-off.
"""
import math

from .._jit import jit_noalloc
from ..guidance import restart_law
from ..guidance.igm import guidance_mass
from ..models.frames import rv2coe
from ..models.propulsion import NPH, PH_DEPLETE, PH_F, PH_MASK, PH_MDOT, PH_MODEL, PH_AE, PH_T0, PH_T1, PH_VEX
from ..params import STATUS_DEPLETED
from .cutoff import guidance_phase


@jit_noalloc
def time_to_apoapsis(mu, x, y, z, vx, vy, vz):
    """Time (s) from the state to the next apoapsis of its conic (0 for a hyperbola or a circle).

    Kepler's equation: ``cos E = (1 - r / a) / e``, the sign of ``sin E`` that of ``r . v``,
    ``M = E - e sin E``, the apoapsis at ``M = pi`` (mod 2 pi), ``n = sqrt(mu / a^3)``.
    """
    r = math.sqrt(x * x + y * y + z * z)
    v2 = vx * vx + vy * vy + vz * vz
    rv = x * vx + y * vy + z * vz
    inv_a = 2.0 / r - v2 / mu
    if inv_a <= 0.0:
        return 0.0
    a = 1.0 / inv_a
    esin = rv / math.sqrt(mu * a)
    ecos = 1.0 - r / a
    e = math.sqrt(esin * esin + ecos * ecos)
    if e < 1e-9:
        return 0.0
    E = math.atan2(esin / e, ecos / e)
    M = E - esin
    if M < 0.0:
        M += 2.0 * math.pi
    dM = math.pi - M
    if dM < 0.0:
        dM += 2.0 * math.pi
    return dM / math.sqrt(mu * inv_a * inv_a * inv_a)


@jit_noalloc
def coast_length(rec, s, o, m, vex, mdot):
    """The coast (s) the guidance chooses from the state it knows (held from ``s[o]``) at burn 1's
    cut-off: to the apoapsis less half of burn 2's predicted duration, clipped to
    ``[rs_min, rs_max]``; ``m`` (kg), ``vex`` (m/s), ``mdot`` (kg/s): its mass after the restart,
    exhaust velocity and mass flow."""
    mu = rec.mu
    x, y, z, vx, vy, vz = s[o], s[o + 1], s[o + 2], s[o + 3], s[o + 4], s[o + 5]
    t_apo = time_to_apoapsis(mu, x, y, z, vx, vy, vz)
    r = math.sqrt(x * x + y * y + z * z)
    v2 = vx * vx + vy * vy + vz * vz
    inv_a = 2.0 / r - v2 / mu
    tb = 0.0
    if inv_a > 0.0 and vex > 0.0 and mdot > 0.0 and m > 0.0:
        h2 = (y * vz - z * vy) ** 2 + (z * vx - x * vz) ** 2 + (x * vy - y * vx) ** 2
        # apoapsis radius and speed of the coast's conic, the target orbit's speed at that radius
        p = h2 / mu
        e = math.sqrt(max(0.0, 1.0 - p * inv_a))
        ra = p / (1.0 - e)
        va = math.sqrt(h2) / ra
        vt = math.sqrt(mu * max(0.0, 2.0 / ra - 1.0 / rec.tgt_a))
        tb = (m / mdot) * (1.0 - math.exp(-abs(vt - va) / vex))
    c = t_apo - 0.5 * tb
    return min(rec.rs_max, max(rec.rs_min, c))


@jit_noalloc
def _lay_rows(tab, jt, k, tc, tr, t_end, jett_coast):
    """Rows ``k`` (the burn, cut at ``tc``), ``k + 1`` (the coast to ``tr``) and ``k + 2`` (burn 2,
    ``[tr, t_end]``, the burn's columns, its jettison and the last row's depletion) of a phase
    table ``tab`` with its jettison masses ``jt``; ``jett_coast`` is dropped at the coast's end."""
    for c in range(NPH):
        tab[k + 2, c] = tab[k, c]
        tab[k + 1, c] = tab[k, c]
    tab[k, PH_T1] = tc
    tab[k, PH_DEPLETE] = 0.0
    tab[k + 1, PH_T0] = tc
    tab[k + 1, PH_T1] = tr
    tab[k + 1, PH_MDOT] = 0.0
    tab[k + 1, PH_VEX] = 0.0
    tab[k + 1, PH_F] = 0.0
    tab[k + 1, PH_AE] = 0.0
    tab[k + 1, PH_MASK] = 0.0
    tab[k + 1, PH_MODEL] = 0.0
    tab[k + 1, PH_DEPLETE] = 0.0
    tab[k + 2, PH_T0] = tr
    tab[k + 2, PH_T1] = t_end
    tab[k + 2, PH_DEPLETE] = 1.0
    jt[k + 2] = jt[k]
    jt[k + 1] = jett_coast
    jt[k] = 0.0


@jit_noalloc
def coast_start(rec, lid, t, s, o, ph, jett, nph, gph, gjett, gnph, law, L):
    """Burn 1 cut off at ``t`` (state ``s``): the coast's length chosen, the coast and burn 2 laid
    into the truth's phase table ``ph`` (row ``L.kph``) and the guidance's ``gph``, the loop state
    set for the coast (``L.leg = 0``, the next guidance cycle at the restart, a fresh solution of
    law ``lid`` from its state ``law`` reset: :func:`core.guidance.restart_law`).  Returns the new
    ``(nph, gnph)``; a restart with no propellant left sets ``L.status``."""
    k = L.kph
    L.t_cut1 = t
    L.tof = math.nan
    L.m_cut1 = L.m_ign - s[6] - L.jettisoned
    a, e, _, _, _, _ = rv2coe(s[0], s[1], s[2], s[3], s[4], s[5], rec.mu)
    L.tp_alt = a * (1.0 - e) - rec.re
    L.ta_alt = a * (1.0 + e) - rec.re if e < 1.0 else math.inf
    # the truth: the propellant left after the restart's
    mdot = ph[k, PH_MDOT]
    rem = ph[k, PH_T1] - t - rec.rs_prop / mdot
    if not (rem > 0.0):
        L.status = STATUS_DEPLETED
        return nph, gnph
    # the guidance's knowledge: its burn, its mass, the coast it chooses
    gk = guidance_phase(gph, gnph, t)
    gmdot = gph[gk, PH_MDOT]
    grem = max(0.0, gph[gk, PH_T1] - t - rec.g_rs_prop / gmdot) if gmdot > 0.0 else 0.0
    gm = guidance_mass(t, rec.g_m0, gph, gnph, gjett) - rec.g_rs_prop
    coast = coast_length(rec, s, o, gm, gph[gk, PH_VEX], gmdot)
    tr = t + coast
    _lay_rows(ph, jett, k, t, tr, tr + rem, 0.0)
    _lay_rows(gph, gjett, gk, t, tr, tr + grem, rec.g_rs_prop)
    L.rs_row = k + 1
    L.coast = coast
    L.leg = 0
    L.fresh = True
    L.next_guid = tr
    L.nph = k + 3
    restart_law(rec, lid, law)
    return k + 3, gk + 3
