"""Record layouts of one run's inputs and outputs.

A run is described by one record of :data:`RUN_DTYPE` (a numpy structured
dtype, which numba compiles against and caches).  It holds three separate
groups of inputs:

* the *true* vehicle and environment that the simulation integrates;
* the guidance's *knowledge* of the vehicle (``g_*`` fields), which the
  guidance law uses to predict thrust and which a campaign may disperse
  independently of the truth;
* guidance and integrator settings.

All values are SI: metres, seconds, kilograms, radians, m/s, m^3/s^2.
Stage arrays have :data:`MAX_STAGES` slots; only the first ``n_stages`` are
used.  An open-ended burn (the last stage, cut off by guidance) has
``burn_time = inf``.

The outputs of one run are one record of :data:`OUT_DTYPE`.  Status codes are
in :data:`STATUS`.  This module holds layouts only: no I/O, no validation (the
validating layer is :mod:`mc.scenario`).
"""
import numpy as np

MAX_STAGES = 4
MAX_CD = 32
#: sizes of the vehicle description of engine sets and events (``v2``; core.flight.phases)
MAX_GROUPS = 6  # engine sets: a stage's engines, a set of boosters
MAX_TAB = 16  # points of a set's thrust table over burn time
MAX_EVENTS = 16
#: sizes of the navigation fields (their layout is core.nav's)
NAV_NSIG = 10
NAV_NFIX = 24

#: guidance law identifiers (field ``law``)
LAW_IGM_THESIS = 0
LAW_IGM_FLIGHT = 1
LAW_E_GUIDANCE = 2  # varying-thrust E guidance (thesis Section 3.2; core.guidance.eguidance, flown by core.flight.loop)
LAW_PEG = 3  # Powered Explicit Guidance, the Shuttle's UPFG (core.guidance.peg)
LAW_OPEN_LOOP = 4  # no closed-loop guidance: the open-loop steering (ol_*) to burnout (vehicle description 2)
LAWS = {"igm-thesis": LAW_IGM_THESIS, "igm-flight": LAW_IGM_FLIGHT, "e-guidance": LAW_E_GUIDANCE,
        "peg": LAW_PEG}
#: the laws of a vehicle of description 2: the closed-loop ones, and the open-loop steering alone
LAWS_V2 = {**LAWS, "open-loop": LAW_OPEN_LOOP}
#: events of the vehicle description ``v2`` (fields ``ev_*``; core.flight.phases)
EV_IGNITE = 0  # engine set ``ev_group`` ignites
EV_JETTISON = 1  # engine set ``ev_group`` is dropped (its dry mass and any propellant left)
EV_DROP = 2  # a mass ``ev_mass`` is dropped (a fairing, an interstage)
EV_GUIDE = 3  # closed-loop guidance starts (before it: the open-loop steering, fields ``ol_*``)
EVENTS = {"ignite": EV_IGNITE, "jettison": EV_JETTISON, "drop": EV_DROP, "guidance": EV_GUIDE}
#: what triggers an event (field ``ev_trig``)
TR_TIME = 0  # at ``ev_value`` s from lift-off (first ignition)
TR_AFTER = 1  # ``ev_value`` s after event ``ev_ref``
TR_BURNOUT = 2  # ``ev_value`` s after engine set ``ev_ref`` burns out
TR_ALTITUDE = 3  # when the altitude first reaches ``ev_value`` m (located in flight)
TR_Q = 4  # when the dynamic pressure falls below ``ev_value`` Pa after its maximum (located in flight)
TRIGGERS = {"time": TR_TIME, "after": TR_AFTER, "burnout": TR_BURNOUT, "altitude": TR_ALTITUDE,
            "dynamic_pressure": TR_Q}
#: atmosphere models (field ``atmo_on``)
ATMO_NONE = 0
ATMO_US1976 = 1
ATMO_EXPONENTIAL = 2  # rho0 exp(-h / h_scale); pressure p0 rho / rho0 (isothermal)
P0_EXPONENTIAL = 101325.0  # Pa: the exponential atmosphere's sea-level pressure
#: target kinds (field ``tgt_kind``)
TGT_CIRCULAR_XY = 0  # radius, speed, flight-path angle in the xy plane (tgt_r, tgt_v, tgt_fpa)
TGT_ELEMENTS = 1  # an orbit by its elements: tgt_a, tgt_e, plane normal tgt_h, periapsis direction tgt_p

#: cut-off modes (field ``cut_mode``)
CUT_MINIMUM = 0
CUT_PREDICTED = 1
CUTOFFS = {"minimum": CUT_MINIMUM, "predicted": CUT_PREDICTED}
CUT_NONE = 3  # no cut-off: the engines burn to the end of the last phase (law "open-loop")
#: IGM steering forms (field ``steering``; core.guidance.igm): angles or their tangents linear in time
STEER_LINEAR_ANGLE = 0
STEER_LINEAR_TANGENT = 1
STEERINGS = {"linear-angle": STEER_LINEAR_ANGLE, "linear-tangent": STEER_LINEAR_TANGENT}
#: PEG's use of the free downrange position (field ``peg_downrange``; core.guidance.peg)
PEG_DOWNRANGE_TRANSVERSALITY = 0  # lambda_dot has no downrange component (the optimum's transversality)
PEG_DOWNRANGE_SHUTTLE = 1  # lambda . lambda_dot = 0 (the Shuttle's UPFG, Jaggers 1977)
PEG_DOWNRANGES = {"transversality": PEG_DOWNRANGE_TRANSVERSALITY, "shuttle": PEG_DOWNRANGE_SHUTTLE}

RUN_DTYPE = np.dtype(
    [
        # --- true vehicle -------------------------------------------------
        ("m0", "f8"),  # mass at release, kg (payload included)
        ("n_stages", "i8"),
        ("st_isp", "f8", (MAX_STAGES,)),  # specific impulse, s
        ("st_mdot", "f8", (MAX_STAGES,)),  # propellant mass flow, kg/s
        ("st_burn", "f8", (MAX_STAGES,)),  # planned burn time, s (inf: until cut-off)
        ("st_prop", "f8", (MAX_STAGES,)),  # loaded propellant, kg
        ("st_jett", "f8", (MAX_STAGES,)),  # mass dropped at this stage's burnout, kg
        ("st_coast", "f8", (MAX_STAGES,)),  # coast after this stage's burnout, s
        ("area", "f8"),  # aerodynamic reference area, m^2
        ("n_cd", "i8"),
        ("cd_mach", "f8", (MAX_CD,)),  # Mach breakpoints (increasing)
        ("cd_val", "f8", (MAX_CD,)),  # drag coefficient at the breakpoints
        ("cd_scale", "f8"),  # multiplier on the Cd table (dispersible)
        # --- environment ----------------------------------------------------
        ("mu", "f8"),  # gravitational parameter, m^3/s^2
        ("re", "f8"),  # Earth radius, m
        ("g0", "f8"),  # standard gravity for Isp -> exhaust velocity, m/s^2
        ("atmo_on", "i8"),  # 1: US 1976 atmosphere, 0: vacuum
        ("rho_scale", "f8"),  # multiplier on density (dispersible)
        ("rot_on", "i8"),  # 1: rotating Earth (air-relative drag)
        ("omega", "f8", (3,)),  # Earth rotation vector in xyz, rad/s
        ("lat", "f8"),  # ignition-point latitude, rad
        ("lon", "f8"),  # ignition-point longitude, rad
        ("azimuth", "f8"),  # azimuth of the x axis (downrange) from north, rad
        # --- release / initial state (xyz frame) ------------------------------
        ("r0", "f8", (3,)),  # position at release, m (y = Re + altitude)
        ("v0", "f8", (3,)),  # inertial velocity at release, m/s
        ("drop", "f8"),  # unpowered free fall before ignition, s
        # --- target -----------------------------------------------------------
        ("tgt_r", "f8"),  # target radius, m
        ("tgt_v", "f8"),  # target speed, m/s
        ("tgt_fpa", "f8"),  # target flight-path angle, rad
        ("min_perigee", "f8"),  # a cut-off below this perigee altitude missed the orbit, m
        # --- guidance knowledge of the vehicle -------------------------------
        ("g_m0", "f8"),  # mass at ignition assumed by guidance, kg
        ("g_n_stages", "i8"),
        ("g_isp", "f8", (MAX_STAGES,)),
        ("g_mdot", "f8", (MAX_STAGES,)),
        ("g_burn", "f8", (MAX_STAGES,)),
        ("g_jett", "f8", (MAX_STAGES,)),
        ("g_coast", "f8", (MAX_STAGES,)),
        # --- guidance settings -------------------------------------------------
        ("law", "i8"),
        ("upd", "f8"),  # guidance cycle period, s
        ("hold", "f8"),  # stop re-solving when time to go < hold, s
        ("arm", "f8"),  # arm the cut-off test when time to go < arm, s
        ("maxit", "i8"),  # iteration limit of the Tgo/Gamma loop
        ("tol", "f8"),  # convergence tolerance on Tgo, s
        ("cut_mode", "i8"),  # 0: minimum of |eps_v| located in the step (eq 4.4); 1: predicted from sensed acceleration
        # flight-style IGM (law 1)
        ("blend", "f8"),  # blend nominal tau into sensed tau over this time after ignition, s
        ("kdrop", "f8"),  # drop position constraints when Tgo < kdrop, s
        ("acc_bias", "f8", (3,)),  # accelerometer bias (body = xyz), m/s^2
        ("acc_scale", "f8"),  # accelerometer scale-factor error (fraction)
        ("acc_noise", "f8"),  # accelerometer white noise, m/s^2 per sample (1 sigma)
        ("seed", "i8"),  # per-run seed of the sensor noise
        # --- integrator ----------------------------------------------------------
        ("dt", "f8"),  # RK4 step, s
        ("tmax", "f8"),  # give up after this time from ignition, s
        ("rec_every", "i8"),  # record every n-th step in the time history
        # --- engine throttle range (every law) and E guidance (law 2) ---------------
        ("st_thr_min", "f8", (MAX_STAGES,)),  # lowest thrust the engine delivers, fraction of mdot g0 Isp
        ("st_thr_max", "f8", (MAX_STAGES,)),  # highest thrust, fraction of mdot g0 Isp (0: not given, no limit)
        ("eg_coef", "f8", (3,)),  # a0 (m/s^2), a1 (m/s^3), a2 (m/s^4) of y1 (eq 4.5); only their ratios matter
        ("eg_tf", "f8"),  # final (cut-off) time from ignition, s
        ("eg_gamma", "f8"),  # range angle of the target insertion point (klm Gamma, eq 3.57), rad
        ("eg_clip", "i8"),  # 1: the engine clips the commanded thrust to its range; 0: flies it as commanded
        # --- navigation (core.nav): the INS the guidance flies on ---------------------------------------
        ("nav_on", "i8"),  # 1: an INS (guidance on the navigated state); 0: perfect navigation
        ("nav_draw", "i8"),  # mask: bit k draws the INS's errors of source k (core.nav SIG_*) from the seed; 0: none
        ("nav_sigma", "f8", (NAV_NSIG,)),  # 1-sigma of the INS's random errors, SI (core.nav SIG_*)
        ("nav_fixed", "f8", (NAV_NFIX,)),  # fixed INS errors, SI (core.nav FX_*), added to the draws
        ("nav_mu", "f8"),  # the INS's gravity model: gravitational parameter, m^3/s^2
        # --- IGM steering form (both IGM laws) ---------------------------------------
        ("steering", "i8"),  # STEER_LINEAR_ANGLE (eq 3.52) or STEER_LINEAR_TANGENT (eqs 3.63, 3.64)
        # --- PEG (law 3, core.guidance.peg) ----------------------------------------------------------
        ("peg_sense_tau", "i8"),  # 1: tau of the burning stage from the sensed acceleration (as igm-flight)
        ("peg_downrange", "i8"),  # PEG_DOWNRANGE_TRANSVERSALITY or PEG_DOWNRANGE_SHUTTLE
        # --- vehicle description 2: engine sets and an event sequence (core.flight.phases) ----------
        ("v2", "i8"),  # 1: the vehicle is the gr_* sets and the ev_* events; 0: the st_* stages
        ("gr_count", "i8"),  # engine sets in use
        ("gr_n", "f8", (MAX_GROUPS,)),  # engines in the set
        ("gr_tvac", "f8", (MAX_GROUPS,)),  # vacuum thrust per engine, N (constant thrust)
        ("gr_mdot", "f8", (MAX_GROUPS,)),  # mass flow per engine, kg/s (constant thrust)
        ("gr_isp", "f8", (MAX_GROUPS,)),  # vacuum Isp, s (a thrust table's mass flow is T / (Isp g0))
        ("gr_ae", "f8", (MAX_GROUPS,)),  # nozzle exit area per engine, m^2: thrust T_vac - p A_e
        ("gr_prop", "f8", (MAX_GROUPS,)),  # propellant of the whole set, kg
        ("gr_dry", "f8", (MAX_GROUPS,)),  # mass the set drops when jettisoned, kg
        ("gr_ntab", "i8", (MAX_GROUPS,)),  # points of its thrust table (0: constant thrust)
        ("gr_tab_t", "f8", (MAX_GROUPS, MAX_TAB)),  # table times from the set's ignition, s
        ("gr_tab_f", "f8", (MAX_GROUPS, MAX_TAB)),  # vacuum thrust per engine at those times, N
        ("g_gr_tvac", "f8", (MAX_GROUPS,)),  # the guidance's knowledge of each set's vacuum thrust, N
        ("g_gr_mdot", "f8", (MAX_GROUPS,)),  # ... mass flow per engine, kg/s
        ("g_gr_prop", "f8", (MAX_GROUPS,)),  # ... propellant, kg
        ("g_gr_dry", "f8", (MAX_GROUPS,)),  # ... jettisoned mass, kg
        ("ev_count", "i8"),  # events in use
        ("ev_kind", "i8", (MAX_EVENTS,)),  # EV_IGNITE, EV_JETTISON, EV_DROP, EV_GUIDE
        ("ev_group", "i8", (MAX_EVENTS,)),  # the engine set of an ignition or a jettison
        ("ev_mass", "f8", (MAX_EVENTS,)),  # the mass of an EV_DROP, kg
        ("ev_trig", "i8", (MAX_EVENTS,)),  # TR_TIME, TR_AFTER, TR_BURNOUT, TR_ALTITUDE, TR_Q
        ("ev_ref", "i8", (MAX_EVENTS,)),  # the event (TR_AFTER) or engine set (TR_BURNOUT) it follows
        ("ev_value", "f8", (MAX_EVENTS,)),  # s (TR_TIME, TR_AFTER, TR_BURNOUT), m (TR_ALTITUDE), Pa (TR_Q)
        # --- open-loop steering before closed-loop guidance starts (a pad launch) --------------------
        ("ol_rise", "f8"),  # vertical rise, s from lift-off
        ("ol_kick", "f8"),  # pitch-over angle from the vertical, towards the x axis's azimuth, rad
        ("ol_kick_time", "f8"),  # time to pitch over, s; then a gravity turn (thrust along the air-relative velocity)
        # --- exponential atmosphere (atmo_on == ATMO_EXPONENTIAL) -------------------------------------
        ("rho0", "f8"),  # density at zero altitude, kg/m^3
        ("h_scale", "f8"),  # scale height, m
        # --- target by elements (tgt_kind == TGT_ELEMENTS) ---------------------------------------------
        ("tgt_kind", "i8"),  # TGT_CIRCULAR_XY or TGT_ELEMENTS
        ("tgt_a", "f8"),  # semi-major axis, m
        ("tgt_e", "f8"),  # eccentricity
        ("tgt_h", "f8", (3,)),  # unit normal of the target plane (along the angular momentum), xyz
        ("tgt_p", "f8", (3,)),  # unit vector to the periapsis, xyz (argp fixed; any in-plane unit if e = 0)
        ("tgt_argp_free", "i8"),  # 1: the periapsis is where the insertion puts it (insertion at true anomaly tgt_nu)
        ("tgt_nu", "f8"),  # insertion true anomaly when tgt_argp_free, rad
    ]
)

#: status codes (field ``status`` of :data:`OUT_DTYPE`)
STATUS_OK = 0
STATUS_NOT_CONVERGED = 1
STATUS_DEPLETED = 2
STATUS_GROUND = 3
STATUS_NONFINITE = 4
STATUS_TIMEOUT = 5
STATUS_ERROR = 6  # set by the Python layer (exception around the kernel)
STATUS_MISSED = 7  # cut off, but the perigee is below the floor: no orbit
STATUS_SINGULAR = 8  # E guidance: its matrix F (eqs 3.27-3.30) is singular or non-finite
STATUS_INVALID = 9  # set by the Python layer: a sampled input outside the scenario's domain; not flown
STATUS = {
    STATUS_OK: "ok",
    STATUS_NOT_CONVERGED: "guidance_not_converged",
    STATUS_DEPLETED: "propellant_depleted",
    STATUS_GROUND: "ground_impact",
    STATUS_NONFINITE: "non_finite_state",
    STATUS_TIMEOUT: "time_limit",
    STATUS_ERROR: "exception",
    STATUS_MISSED: "missed_orbit",
    STATUS_SINGULAR: "guidance_singular",
    STATUS_INVALID: "invalid_input",
}

#: (name, unit, description) of every per-run output, in record order.
OUTPUTS = [
    ("status", "-", "termination status code (see STATUS)"),
    ("t_event", "s", "time from ignition of the terminating event (cut-off or failure)"),
    ("time_of_flight", "s", "time from ignition to cut-off"),
    ("propellant_used", "kg", "propellant burned from ignition to the end of the run"),
    ("total_impulse", "N s", "integral of thrust over the run"),
    ("final_mass", "kg", "vehicle mass at the end of the run"),
    ("eps_rl", "m", "radial position error in the klm frame at insertion"),
    ("eps_rm", "m", "out-of-plane position error in the klm frame"),
    ("eps_vk", "m/s", "horizontal (downrange) velocity error in the klm frame"),
    ("eps_vl", "m/s", "radial velocity error in the klm frame"),
    ("eps_vm", "m/s", "out-of-plane velocity error in the klm frame"),
    ("eps_rk_guidance", "m", "downrange miss of the guidance's predicted insertion point"),
    ("sma", "m", "semi-major axis of the osculating orbit at the end"),
    ("ecc", "-", "eccentricity"),
    ("inc", "rad", "inclination to the equator (from launch latitude and azimuth)"),
    ("inc_target", "rad", "angle between the orbit plane and the target (xy) plane"),
    ("raan", "rad", "right ascension of the ascending node (ECI at ignition)"),
    ("argp", "rad", "argument of perigee"),
    ("true_anomaly", "rad", "true anomaly at the end"),
    ("perigee_alt", "m", "perigee altitude above the spherical Earth"),
    ("apogee_alt", "m", "apogee altitude (inf if hyperbolic)"),
    ("max_q", "Pa", "maximum dynamic pressure"),
    ("max_accel", "m/s^2", "maximum non-gravitational (sensed) acceleration"),
    ("n_updates", "-", "number of guidance solutions"),
    ("iter_max", "-", "largest iteration count of any guidance solution"),
    ("iter_last", "-", "iteration count of the last guidance solution"),
    ("gamma", "rad", "range angle Gamma of the last guidance solution"),
    ("tgo_last", "s", "time to go predicted by the last guidance solution"),
    ("cutoff_iter", "-", "iterations used to locate the cut-off inside its step"),
    ("n_steps", "-", "integrator steps taken"),
    ("rx", "m", "final position x (xyz frame)"),
    ("ry", "m", "final position y"),
    ("rz", "m", "final position z"),
    ("vx", "m/s", "final velocity x"),
    ("vy", "m/s", "final velocity y"),
    ("vz", "m/s", "final velocity z"),
    ("altitude", "m", "final altitude"),
    ("tau_guidance", "s", "tau (m / mdot) of the burning stage used by the last guidance solution"),
    ("tau_true", "s", "true m / mdot of the vehicle at the last guidance solution"),
    ("eps_rx", "m", "final position minus the guidance's target insertion point, x (xyz frame, thesis Table 4.4; "
                    "IGM: the point at the last solution's Gamma)"),
    ("eps_ry", "m", "final position minus the target insertion point, y (xyz)"),
    ("eps_rz", "m", "final position minus the target insertion point, z (xyz)"),
    ("eps_vx", "m/s", "final velocity minus the target insertion velocity, x (xyz)"),
    ("eps_vy", "m/s", "final velocity minus the target insertion velocity, y (xyz)"),
    ("eps_vz", "m/s", "final velocity minus the target insertion velocity, z (xyz)"),
    ("thrust_dv", "m/s", "integral of the thrust acceleration |a_T| over the flight (thesis eq 3.17)"),
    ("thrust_cmd_min", "N", "lowest thrust commanded while an engine burns (IGM: the burning stages' rated thrust)"),
    ("thrust_cmd_max", "N", "highest thrust commanded while an engine burns"),
    ("throttle_cmd_min", "-", "lowest commanded thrust as a fraction of the burning stage's rated mdot g0 Isp"),
    ("throttle_cmd_max", "-", "highest commanded thrust as a fraction of the burning stage's rated thrust"),
    ("throttle_out_of_range", "-", "1 if the commanded thrust left the engine's range (min/max_throttle) at any time, else 0"),
    ("time_out_of_range", "s", "time the commanded thrust spent outside the engine's range"),
    ("propellant_margin", "kg", "propellant left in the stage burning at the end of the run (at cut-off: what "
                                "the last stage could still burn; 0 if it ran dry; nan if the run ended "
                                "outside a burn)"),
    ("dv_margin", "m/s", "delta-v of propellant_margin: Vex ln(m_end / (m_end - propellant_margin)) at the "
                         "burning stage's exhaust velocity g0 Isp"),
    ("nav_err_rk", "m", "navigation error at the end: navigated minus true position, downrange (klm at the true "
                        "position; 0 with perfect navigation)"),
    ("nav_err_rl", "m", "navigated minus true position, radial (klm)"),
    ("nav_err_rm", "m", "navigated minus true position, out of plane (klm)"),
    ("nav_err_vk", "m/s", "navigated minus true velocity, downrange (klm)"),
    ("nav_err_vl", "m/s", "navigated minus true velocity, radial (klm)"),
    ("nav_err_vm", "m/s", "navigated minus true velocity, out of plane (klm)"),
    ("inc_error", "rad", "inclination (ECI) of the final orbit minus the target plane's"),
    ("node_error", "rad", "right ascension of the ascending node minus the target plane's, in (-pi, pi] "
                          "(nan for an equatorial target)"),
    ("sma_error", "m", "semi-major axis minus the target's (circular target: its radius)"),
    ("ecc_error", "-", "eccentricity minus the target's"),
    ("argp_error", "rad", "argument of periapsis minus the target's, in (-pi, pi] (nan when the target's is "
                          "free or undefined, e = 0)"),
]

OUT_DTYPE = np.dtype(
    [(n, "i4" if n == "status" else "f8") for n, _, _ in OUTPUTS]
)

#: columns of a recorded time history (kernel output array, one row per sample)
TRAJ_COLUMNS = [
    ("t", "s"), ("x", "m"), ("y", "m"), ("z", "m"),
    ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"), ("mass", "kg"),
    ("pitch", "rad"), ("yaw", "rad"), ("altitude", "m"), ("mach", "-"),
    ("q", "Pa"), ("thrust", "N"), ("stage", "-"),
]
NTRAJ = len(TRAJ_COLUMNS)


def empty_runs(n):
    """Return ``n`` zeroed run records (the caller fills every field)."""
    return np.zeros(n, dtype=RUN_DTYPE)
