"""A run's output record: errors, orbit, extrema and counters (:func:`finish`), and its thrust outputs.

:func:`finish` fills every field of :data:`core.params.OUT_DTYPE` that the
state at the run's end and the loop's counters give.  The thrust outputs
follow from the thrust model: with held thrust (the rated thrust of the stage
sequence) from the phases themselves (:func:`thrust_outputs_held`), with
commanded thrust (E guidance) from what the loop sampled
(:func:`thrust_outputs_commanded`).
"""
import math

import numpy as np

from .._jit import jit
from ..dynamics import I_DVT, NS
from ..models.frames import from_klm, rv2coe, site_axes, target_state, to_klm
from ..models.propulsion import NPH, PH_F, PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX, stage_phases
from ..params import MAX_STAGES, STATUS_MISSED, STATUS_OK, TGT_ELEMENTS

RANGE_TOL = 1e-9  # relative: a commanded thrust within this of a limit is in range


@jit
def finish(rec, out, i, status, t, s, m_ign, jettisoned, impulse, maxq, maxa,
           nupd, itmax, itlast, gam_law, tgo_law, tau_law, cut_it, nsteps, tcut, tau_true):
    """Fill the output record ``out[i]`` of a run that ended at ``(t, s)`` with ``status``.

    Errors in the klm frame at the final state's own insertion frame (eq 4.2,
    with eq 4.2c corrected), osculating orbital elements, the run's extrema and
    counters.  ``gam_law``, ``tgo_law``, ``tau_law``: the range angle Gamma of
    the guidance's insertion point (rad), its time to go (s) and the tau it
    used (s) at its last solution (:func:`core.guidance.law_outputs`).  A cut-off
    (``STATUS_OK``) below ``rec.min_perigee`` becomes ``STATUS_MISSED``.
    """
    out[i].status = status
    out[i].t_event = t
    out[i].time_of_flight = tcut
    out[i].propellant_used = m_ign - s[6] - jettisoned
    out[i].total_impulse = impulse
    out[i].final_mass = s[6]
    gam = math.atan2(s[0], s[1])
    rk, rl, rm = to_klm(gam, s[0], s[1], s[2])
    vk, vl, vm = to_klm(gam, s[3], s[4], s[5])
    out[i].eps_rl = rl - rec.tgt_r
    out[i].eps_rm = rm
    out[i].eps_vk = vk - rec.tgt_v * math.cos(rec.tgt_fpa)
    out[i].eps_vl = vl - rec.tgt_v * math.sin(rec.tgt_fpa)
    out[i].eps_vm = vm
    gk, gl, gm = to_klm(gam_law, s[0], s[1], s[2])
    out[i].eps_rk_guidance = gk
    a, e, inc_t, raan_t, argp_t, nu_t = rv2coe(s[0], s[1], s[2], s[3], s[4], s[5], rec.mu)
    ax = np.empty((3, 3))
    site_axes(rec.lat, rec.lon, rec.azimuth, ax)
    re_ = np.empty(3)
    ve_ = np.empty(3)
    for j in range(3):
        re_[j] = ax[0, j] * s[0] + ax[1, j] * s[1] + ax[2, j] * s[2]
        ve_[j] = ax[0, j] * s[3] + ax[1, j] * s[4] + ax[2, j] * s[5]
    a2, e2, inc, raan, argp, nu = rv2coe(re_[0], re_[1], re_[2], ve_[0], ve_[1], ve_[2], rec.mu)
    out[i].sma = a
    out[i].ecc = e
    out[i].inc = inc
    out[i].inc_target = min(inc_t, math.pi - inc_t)
    out[i].raan = raan
    out[i].argp = argp
    out[i].true_anomaly = nu
    if a > 0.0:
        out[i].perigee_alt = a * (1.0 - e) - rec.re
        out[i].apogee_alt = a * (1.0 + e) - rec.re
    else:
        hx = s[1] * s[5] - s[2] * s[4]
        hy = s[2] * s[3] - s[0] * s[5]
        hz = s[0] * s[4] - s[1] * s[3]
        h2 = hx * hx + hy * hy + hz * hz
        out[i].perigee_alt = h2 / (rec.mu * (1.0 + e)) - rec.re
        out[i].apogee_alt = math.inf
    if status == STATUS_OK and out[i].perigee_alt < rec.min_perigee:
        out[i].status = STATUS_MISSED
    out[i].max_q = maxq
    out[i].max_accel = maxa
    out[i].n_updates = nupd
    out[i].iter_max = itmax
    out[i].iter_last = itlast
    out[i].gamma = gam_law
    out[i].tgo_last = tgo_law
    out[i].cutoff_iter = cut_it
    out[i].n_steps = nsteps
    out[i].rx = s[0]
    out[i].ry = s[1]
    out[i].rz = s[2]
    out[i].vx = s[3]
    out[i].vy = s[4]
    out[i].vz = s[5]
    r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    out[i].altitude = r - rec.re
    out[i].tau_guidance = tau_law
    out[i].tau_true = tau_true
    _plane_errors(out, i, ax, inc, raan, rec)
    if rec.tgt_kind == TGT_ELEMENTS:
        _element_errors(rec, out, i, s)
    else:
        out[i].sma_error = a - rec.tgt_r
        out[i].ecc_error = e
        out[i].argp_error = math.nan
    if s.shape[0] > NS:
        _nav_errors(out, i, s, s.shape[0] - NS)


@jit
def _element_errors(rec, out, i, s):
    """The errors against a target by its elements (``tgt_kind == TGT_ELEMENTS``).

    Position and velocity errors against the target orbit's state on the radius of the final
    position (:func:`core.models.frames.target_state`), resolved on its radial ``l``, downrange
    ``k`` and normal ``m`` axes (the klm errors of a circular target, generalised): ``eps_rl`` the
    radius less the target's there, ``eps_rm`` the height above the target plane, ``eps_vk``,
    ``eps_vl``, ``eps_vm`` the velocity less the target's; semi-major axis and eccentricity less the
    target's; the argument of periapsis error, the angle from the target's periapsis to the final
    orbit's about the target plane's normal (nan with the periapsis free, or ``e`` = 0).
    """
    hx, hy, hz = rec.tgt_h[0], rec.tgt_h[1], rec.tgt_h[2]
    ts = target_state(rec.tgt_a, rec.tgt_e, hx, hy, hz, rec.tgt_p[0], rec.tgt_p[1], rec.tgt_p[2],
                      rec.tgt_argp_free != 0, rec.tgt_nu, rec.mu, s[0], s[1], s[2])
    irx, iry, irz, idx, idy, idz = ts[6], ts[7], ts[8], ts[9], ts[10], ts[11]
    r = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
    rt = math.sqrt(ts[0] * ts[0] + ts[1] * ts[1] + ts[2] * ts[2])
    dvx = s[3] - ts[3]
    dvy = s[4] - ts[4]
    dvz = s[5] - ts[5]
    out[i].eps_rl = (s[0] * irx + s[1] * iry + s[2] * irz) - rt if r > 0.0 else math.nan
    out[i].eps_rm = s[0] * hx + s[1] * hy + s[2] * hz
    out[i].eps_vk = dvx * idx + dvy * idy + dvz * idz
    out[i].eps_vl = dvx * irx + dvy * iry + dvz * irz
    out[i].eps_vm = dvx * hx + dvy * hy + dvz * hz
    a, e, _, _, _, _ = rv2coe(s[0], s[1], s[2], s[3], s[4], s[5], rec.mu)
    out[i].sma_error = a - rec.tgt_a
    out[i].ecc_error = e - rec.tgt_e
    out[i].argp_error = math.nan
    if rec.tgt_argp_free == 0 and rec.tgt_e > 0.0 and e > 0.0:
        # the final orbit's eccentricity vector ((v^2 - mu/r) r - (r.v) v) / mu, its direction
        v2 = s[3] * s[3] + s[4] * s[4] + s[5] * s[5]
        rv = s[0] * s[3] + s[1] * s[4] + s[2] * s[5]
        ex = (v2 - rec.mu / r) * s[0] - rv * s[3]
        ey = (v2 - rec.mu / r) * s[1] - rv * s[4]
        ez = (v2 - rec.mu / r) * s[2] - rv * s[5]
        px, py, pz = rec.tgt_p[0], rec.tgt_p[1], rec.tgt_p[2]
        cx = py * ez - pz * ey
        cy = pz * ex - px * ez
        cz = px * ey - py * ex
        out[i].argp_error = math.atan2(cx * hx + cy * hy + cz * hz, px * ex + py * ey + pz * ez)


@jit
def _nav_errors(out, i, s, o):
    """Navigation errors at the end: the INS's view (from ``s[o]``) minus the truth, in klm at the true position."""
    gam = math.atan2(s[0], s[1])
    out[i].nav_err_rk, out[i].nav_err_rl, out[i].nav_err_rm = to_klm(gam, s[o] - s[0], s[o + 1] - s[1],
                                                                      s[o + 2] - s[2])
    out[i].nav_err_vk, out[i].nav_err_vl, out[i].nav_err_vm = to_klm(gam, s[o + 3] - s[3], s[o + 4] - s[4],
                                                                      s[o + 5] - s[5])


@jit
def _plane_errors(out, i, ax, inc, raan, rec):
    """Inclination and node errors of the final orbit (ECI ``inc``, ``raan``, rad) against the target plane.

    The circular target orbit lies in the ``xy`` plane and moves from ``y`` towards ``x``: its
    angular momentum is along ``-z``, in ECI ``h_t = -ax[2]`` (an orbit by its elements: its
    normal ``tgt_h`` resolved in ECI; rows of ``ax``: the xyz
    axes in ECI, :func:`core.models.frames.site_axes`); ``i_t = acos(h_tz)``,
    ``Omega_t = atan2(h_tx, -h_ty)`` (the node vector ``z x h_t``, as in
    :func:`core.models.frames.rv2coe`).
    """
    hx = -ax[2, 0]
    hy = -ax[2, 1]
    hz = -ax[2, 2]
    if rec.tgt_kind == TGT_ELEMENTS:  # the target plane's normal, resolved in ECI
        hx = rec.tgt_h[0] * ax[0, 0] + rec.tgt_h[1] * ax[1, 0] + rec.tgt_h[2] * ax[2, 0]
        hy = rec.tgt_h[0] * ax[0, 1] + rec.tgt_h[1] * ax[1, 1] + rec.tgt_h[2] * ax[2, 1]
        hz = rec.tgt_h[0] * ax[0, 2] + rec.tgt_h[1] * ax[1, 2] + rec.tgt_h[2] * ax[2, 2]
    out[i].inc_error = inc - math.acos(min(1.0, max(-1.0, hz)))
    if hx * hx + hy * hy < 1e-18:
        out[i].node_error = math.nan
    else:
        d = raan - math.atan2(hx, -hy)
        d = (d + math.pi) % (2.0 * math.pi) - math.pi
        out[i].node_error = math.pi if d == -math.pi else d



@jit
def out_of_range(fc, fmin, fmax):
    return 1.0 if (fc < fmin * (1.0 - RANGE_TOL) or fc > fmax * (1.0 + RANGE_TOL)) else 0.0


@jit
def target_errors(rec, out, i, gam):
    """Final state minus the target insertion state at range angle ``gam`` (xyz): eps_rx .. eps_vz.

    Target: ``r_f = C^T (0, r_t, 0)``, ``v_f = C^T (v_t cos fpa, v_t sin fpa, 0)`` (eq 3.58b).
    """
    rx, ry, rz = from_klm(gam, 0.0, rec.tgt_r, 0.0)
    vx, vy, vz = from_klm(gam, rec.tgt_v * math.cos(rec.tgt_fpa), rec.tgt_v * math.sin(rec.tgt_fpa), 0.0)
    out[i].eps_rx = out[i].rx - rx
    out[i].eps_ry = out[i].ry - ry
    out[i].eps_rz = out[i].rz - rz
    out[i].eps_vx = out[i].vx - vx
    out[i].eps_vy = out[i].vy - vy
    out[i].eps_vz = out[i].vz - vz


@jit
def limits(rec, stage, rated):
    """Engine range (N) of a stage: ``[min, max] x rated`` (no upper limit when max is 0: not given)."""
    fmin = rec.st_thr_min[stage] * rated
    fmax = rec.st_thr_max[stage] * rated if rec.st_thr_max[stage] > 0.0 else math.inf
    return fmin, fmax


@jit
def _throttle_fields(out, i, fcmin, fcmax, thmin, thmax, tout, dv):
    if fcmax < fcmin:  # no burn at all
        fcmin = fcmax = thmin = thmax = math.nan
    out[i].thrust_cmd_min = fcmin
    out[i].thrust_cmd_max = fcmax
    out[i].throttle_cmd_min = thmin
    out[i].throttle_cmd_max = thmax
    out[i].throttle_out_of_range = 1.0 if tout > 0.0 else 0.0
    out[i].time_out_of_range = tout
    out[i].thrust_dv = dv


@jit
def thrust_outputs_held(rec, out, i):
    """Thrust outputs of a run under held thrust from its stage sequence (the engine burns at its rated thrust).

    Every burn phase begun before the run's end (``t_event``) contributes its
    rated thrust ``mdot g0 Isp`` and ``int F/m dt = vex ln(m_a / m_b)`` over the
    part flown; the target errors are taken at the last solution's Gamma.  The
    margin (:func:`margin_fields`) is the load of the stage whose burn phase
    holds ``t_event`` less ``mdot (t_event - t_ignition)`` (the mass flow is
    constant and integrated exactly).
    """
    big = 2 * MAX_STAGES + 1
    ph = np.zeros((big, NPH))
    nph = stage_phases(rec.n_stages, rec.st_isp, rec.st_mdot, rec.st_burn, rec.st_prop,
                       rec.st_coast, rec.g0, ph)
    t_end = out[i].t_event
    m = rec.m0
    fcmin = math.inf
    fcmax = -math.inf
    thmin = math.inf
    thmax = -math.inf
    tout = 0.0
    dv = 0.0
    for k in range(nph):
        t0 = ph[k, PH_T0]
        if not (t_end > t0):
            break
        md = ph[k, PH_MDOT]
        t1 = ph[k, PH_T1]
        if md <= 0.0:
            continue
        st = int(ph[k, PH_STAGE])
        F = md * ph[k, PH_VEX]
        dur = (t1 if t1 < t_end else t_end) - t0
        m1 = m - md * dur
        if m1 > 0.0:
            dv += ph[k, PH_VEX] * math.log(m / m1)
        m = m1
        if t_end >= t1:
            m -= rec.st_jett[st]
        fcmin = min(fcmin, F)
        fcmax = max(fcmax, F)
        thmin = min(thmin, 1.0)
        thmax = max(thmax, 1.0)
        fmin, fmax = limits(rec, st, F)
        if out_of_range(F, fmin, fmax) > 0.0:
            tout += dur
    _throttle_fields(out, i, fcmin, fcmax, thmin, thmax, tout, dv)
    target_errors(rec, out, i, out[i].gamma)
    left = math.nan
    vex = math.nan
    for k in range(nph):
        md = ph[k, PH_MDOT]
        if md > 0.0 and ph[k, PH_T0] <= t_end <= ph[k, PH_T1] + 1e-9:
            # the burn phase the run ended in: its stage burned md (t_end - t0) of its load
            left = rec.st_prop[int(ph[k, PH_STAGE])] - md * (min(t_end, ph[k, PH_T1]) - ph[k, PH_T0])
            vex = ph[k, PH_VEX]
            break
    margin_fields(out, i, left, vex)


@jit
def margin_fields(out, i, left, vex):
    """Margin outputs: propellant left in the burning stage (kg) and its delta-v (m/s).

    ``propellant_margin = left`` (``max(0, left)``: a stage run dry has none) and
    ``dv_margin = vex ln(m / (m - left))`` with ``m`` the final mass, i.e. the
    ideal velocity the stage could still add burning the rest of its load from
    the end state (Tsiolkovsky, the stage's exhaust velocity ``vex = g0 Isp``).
    ``nan`` for both when the run did not end in a burn (``left`` is nan).
    """
    if not math.isfinite(left):
        out[i].propellant_margin = math.nan
        out[i].dv_margin = math.nan
        return
    if left < 0.0:
        left = 0.0
    m = out[i].final_mass
    out[i].propellant_margin = left
    out[i].dv_margin = vex * math.log(m / (m - left)) if m > left else math.inf


@jit
def stage_left(rec, ph, nph, kph, m_stage0, m):
    """(propellant left in the stage of phase ``kph``, kg; its exhaust velocity, m/s) under commanded thrust.

    The stage burned ``m_stage0 - m`` since its ignition (mass ``m_stage0``) at whatever
    throttle it flew; ``nan`` outside a burn phase (the drop, a coast, after the last phase).
    """
    if kph < 0 or kph >= nph or not ph[kph, PH_MDOT] > 0.0:
        return math.nan, math.nan
    return rec.st_prop[int(ph[kph, PH_STAGE])] - (m_stage0 - m), ph[kph, PH_VEX]


@jit
def thrust_outputs_commanded(rec, out, i, s, ph, nph, kph, m_stage0, acc):
    """Thrust outputs of a run under commanded thrust (E guidance) from what the loop sampled.

    ``acc``: (smallest and largest commanded thrust, N; as fractions of the rated thrust;
    time out of the engine's range, s) over the accepted steps' right-hand-side evaluations;
    ``thrust_dv`` is the state's ``int F/m dt``; the target errors at the law's Gamma
    (``out[i].gamma``, set by :func:`finish`); the margin from the stage burning at the end
    (:func:`stage_left`).
    """
    _throttle_fields(out, i, acc[0], acc[1], acc[2], acc[3], acc[4], s[I_DVT])
    target_errors(rec, out, i, out[i].gamma)
    left, vex = stage_left(rec, ph, nph, kph, m_stage0, s[6])
    margin_fields(out, i, left, vex)


@jit
def thrust_outputs_sets(rec, out, i, s, ph, nph, dvt, t_ign):
    """Thrust outputs of a run of a vehicle of description 2 (engine sets and events).

    The thrust extrema are those of the phases begun before the run's end (the sets' vacuum
    thrust; the engines burn at their rated thrust: throttle 1, never out of range);
    ``thrust_dv`` is ``int F/m dt``: the held-thrust steps' exact ``vex ln(m_a / m_b)`` (``dvt``)
    and the engine-model steps' RK4 integral; the target errors in xyz are those of a circular
    target (nan for a target by its elements: the klm errors say it); the margin is the
    propellant left in the main set burning at the end (its constant mass flow since its
    ignition; nan with a thrust table or outside a burn).
    """
    t_end = out[i].t_event
    fcmin = math.inf
    fcmax = -math.inf
    for k in range(1, nph):
        if not (t_end > ph[k, PH_T0]):
            break
        if ph[k, PH_MDOT] > 0.0:
            fcmin = min(fcmin, ph[k, PH_F])
            fcmax = max(fcmax, ph[k, PH_F])
    _throttle_fields(out, i, fcmin, fcmax, 1.0, 1.0, 0.0, dvt + s[I_DVT])
    if rec.tgt_kind == TGT_ELEMENTS:
        out[i].eps_rx = out[i].eps_ry = out[i].eps_rz = math.nan
        out[i].eps_vx = out[i].eps_vy = out[i].eps_vz = math.nan
    else:
        target_errors(rec, out, i, out[i].gamma)
    left = math.nan
    vex = math.nan
    for k in range(1, nph):
        if ph[k, PH_MDOT] > 0.0 and ph[k, PH_T0] <= t_end <= ph[k, PH_T1] + 1e-9:
            g = int(ph[k, PH_STAGE])
            if g >= 0 and rec.gr_ntab[g] == 0:
                left = rec.gr_prop[g] - rec.gr_n[g] * rec.gr_mdot[g] * (min(t_end, ph[k, PH_T1]) - t_ign[g])
                vex = rec.gr_tvac[g] / rec.gr_mdot[g]
            break
    margin_fields(out, i, left, vex)
