"""Scenario files of schema version 2: real launchers (engine sets, an event sequence, a pad or a
carrier, a target orbit by its elements).

A version-2 scenario describes the vehicle as *engine sets* and an *event sequence*
(``docs/vehicles.md``, with ``campaigns/delta-iii.toml`` as the worked example)::

    schema_version = 2
    [environment]      mu, radius, g0, Earth rotation and its rate, atmosphere (us1976, exponential, none)
    [vehicle]          payload, other mass, reference area, Cd (a constant or a table over Mach)
    [[vehicle.engine_set]]   name, engines, vacuum thrust and one of mass flow / Isp / burn time
                             (or a thrust table over burn time with the Isp), propellant and dry
                             mass per engine, nozzle exit area
    [[sequence]]       event = ignite | jettison | drop | guidance, at = liftoff | {time_s} |
                       {after, delay_s} | {burnout, delay_s} | {altitude_m} | {dynamic_pressure_below_pa};
                       event = restart (of the last set, with ignitions >= 2 and its restart cost
                       restart_propellant_kg, restart_time_s): min_coast_s, max_coast_s,
                       min_perigee_altitude_m of the coast arc; the guidance chooses when (no at)
    [launch]           a pad: latitude (geocentric or geodetic), longitude, altitude, azimuth or the
                       target's (north or south), vertical rise, pitch-over
    (or [release])     a carrier's: altitude, speed, flight-path angle, drop, latitude, longitude, heading
    [target]           circular (altitude) or elliptic (perigee/apogee, or a and e), inclination,
                       optional RAAN (default: the plane through the site at lift-off) and argument
                       of perigee (default: free, insertion at perigee)
    [guidance]         peg (or open-loop; the IGM laws for a circular target in the launch plane)
    [simulation]       step, time limit, time-history decimation

Validation (:func:`validate`) fills in the defaults and refuses, in one line ``error: FILE: KEY:
problem``, an event naming a missing set or event, a chain of events that loops, a set ignited
twice or jettisoned before it ignites, an event met in flight that would change the thrust, an
empty or negative thrust table or one whose impulse is not its propellant's, an inclination the
site cannot reach, a law whose assumptions the target breaks, a restart with no propellant left or
a coast shorter than its minimum (or its restart).  :class:`LauncherScenario` answers a
campaign's questions about its parameters and builds its run records
(:data:`core.params.RUN_DTYPE` with ``v2 = 1``, :mod:`core.flight.sequence`).  It is registered as
the scenario of schema version 2 (:func:`mc.inputs.scenario.register_schema`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.params import (
    ATMO_EXPONENTIAL, ATMO_NONE, ATMO_US1976, CUTOFFS, EV_DROP, EV_GUIDE, EV_IGNITE, EV_JETTISON, LAWS_V2, MAX_CD,
    MAX_EVENTS, MAX_GROUPS, MAX_TAB, PEG_DOWNRANGES, RUN_DTYPE, TGT_ELEMENTS, TR_AFTER, TR_ALTITUDE, TR_BURNOUT,
    TR_Q, TR_TIME,
)

from ..errors import InputError
from . import limits
from . import navigation
from .scenario import (ANY, AT_LEAST_ONE, EARTH_OMEGA, LATITUDE, NONNEG, POSITIVE, Domain, Parameter, SampleCheck,
                       _check_section, _NUM, column_of, parameter_domain, parameter_problem, register_schema,
                       unit_of)

SCHEMA = 2
WGS84_F = 1.0 / 298.257223563  # the ellipsoid's flattening, for a geodetic latitude
J2_EARTH = 1.08262668e-3  # the second zonal harmonic of WGS 84 (EGM96), referred to environment.earth_radius_m
FPA_RELEASE = Domain(-90.0, 90.0)
INCLINATION = Domain(0.0, 180.0)
ECC = Domain(0.0, 1.0, hi_open=True)

SECTIONS = {
    "environment": {
        "mu_m3_s2": (_NUM, False, 3.986004418e14, POSITIVE),
        "earth_radius_m": (_NUM, False, 6378137.0, POSITIVE),
        "g0_m_s2": (_NUM, False, 9.80665, POSITIVE),
        "earth_rotation": (bool, False, True, lambda v: None),
        "earth_rotation_rad_s": (_NUM, False, EARTH_OMEGA, ANY),
        "atmosphere": (str, False, "us1976",
                       lambda v: None if v in ("us1976", "exponential", "none")
                       else "must be 'us1976', 'exponential' or 'none'"),
        "sea_level_density_kg_m3": (_NUM, False, None, POSITIVE),
        "scale_height_m": (_NUM, False, None, POSITIVE),
        "density_scale": (_NUM, False, 1.0, NONNEG),
        "j2": (_NUM, False, J2_EARTH, NONNEG),
    },
    "vehicle": {
        "payload_mass_kg": (_NUM, True, None, NONNEG),
        "other_mass_kg": (_NUM, False, 0.0, NONNEG),
        "reference_area_m2": (_NUM, False, None, POSITIVE),
        "diameter_m": (_NUM, False, None, POSITIVE),
        "cd": ((int, float, list), True, None, None),
        "cd_mach": (list, False, None, None),
        "cd_scale": (_NUM, False, 1.0, NONNEG),
        "engine_set": (list, True, None, None),
    },
    "engine_set": {
        "name": (str, True, None, lambda v: None if v else "must not be empty"),
        "engines": (int, False, 1, AT_LEAST_ONE),
        "thrust_vac_n": (_NUM, False, None, POSITIVE),
        "mass_flow_kg_s": (_NUM, False, None, POSITIVE),
        "isp_s": (_NUM, False, None, POSITIVE),
        "burn_time_s": (_NUM, False, None, POSITIVE),
        "propellant_kg": (_NUM, True, None, POSITIVE),
        "dry_mass_kg": (_NUM, False, 0.0, NONNEG),
        "exit_area_m2": (_NUM, False, 0.0, NONNEG),
        "thrust_table": (dict, False, None, None),
        "ignitions": (int, False, 1, AT_LEAST_ONE),
        "restart_propellant_kg": (_NUM, False, 0.0, NONNEG),
        "restart_time_s": (_NUM, False, 0.0, NONNEG),
    },
    "event": {
        "event": (str, True, None, lambda v: None if v in EVENT_KINDS else f"must be one of {sorted(EVENT_KINDS)}"),
        "name": (str, False, None, lambda v: None if v else "must not be empty"),
        "set": (str, False, None, None),
        "mass_kg": (_NUM, False, None, POSITIVE),
        "at": ((str, dict), False, None, None),
        "min_coast_s": (_NUM, False, None, NONNEG),
        "max_coast_s": (_NUM, False, None, POSITIVE),
        "min_perigee_altitude_m": (_NUM, False, None, ANY),
    },
    "launch": {
        "latitude_deg": (_NUM, True, None, LATITUDE),
        "latitude_kind": (str, False, "geocentric",
                          lambda v: None if v in ("geocentric", "geodetic") else "must be 'geocentric' or 'geodetic'"),
        "longitude_deg": (_NUM, False, 0.0, ANY),
        "altitude_m": (_NUM, False, 0.0, NONNEG),
        "azimuth_deg": (_NUM, False, None, ANY),
        "direction": (str, False, "north", lambda v: None if v in ("north", "south") else "must be 'north' or 'south'"),
        "vertical_rise_s": (_NUM, False, 10.0, NONNEG),
        "pitch_over_deg": (_NUM, False, 5.0, Domain(0.0, 90.0)),
        "pitch_over_time_s": (_NUM, False, 5.0, NONNEG),
        "pitch_table": (dict, False, None, None),
    },
    "release": {
        "altitude_m": (_NUM, True, None, NONNEG),
        "speed_m_s": (_NUM, True, None, NONNEG),
        "flight_path_angle_deg": (_NUM, False, 0.0, FPA_RELEASE),
        "drop_s": (_NUM, False, 0.0, NONNEG),
        "latitude_deg": (_NUM, False, 0.0, LATITUDE),
        "longitude_deg": (_NUM, False, 0.0, ANY),
        "azimuth_deg": (_NUM, False, None, ANY),
        "direction": (str, False, "north", lambda v: None if v in ("north", "south") else "must be 'north' or 'south'"),
        "pitch_table": (dict, False, None, None),
    },
    "target": {
        "altitude_m": (_NUM, False, None, POSITIVE),
        "perigee_altitude_m": (_NUM, False, None, POSITIVE),
        "apogee_altitude_m": (_NUM, False, None, POSITIVE),
        "semi_major_axis_m": (_NUM, False, None, POSITIVE),
        "eccentricity": (_NUM, False, None, ECC),
        "inclination_deg": (_NUM, False, None, INCLINATION),
        "sun_synchronous": (bool, False, False, lambda v: None),
        "raan_deg": (_NUM, False, None, ANY),
        "argument_of_perigee_deg": (_NUM, False, None, ANY),
        "min_perigee_altitude_m": (_NUM, False, 100000.0, ANY),
    },
    "guidance": {
        "law": (str, False, "peg", lambda v: None if v in LAWS_V2 and v != "e-guidance"
                else f"must be one of {sorted(k for k in LAWS_V2 if k != 'e-guidance')}"),
        "update_period_s": (_NUM, False, 2.0, POSITIVE),
        "hold_time_to_go_s": (_NUM, False, 10.0, NONNEG),
        "cutoff_arm_time_to_go_s": (_NUM, False, 20.0, POSITIVE),
        "max_iterations": (int, False, 60, AT_LEAST_ONE),
        "tolerance_s": (_NUM, False, 1e-4, POSITIVE),
        "cutoff": (str, False, "minimum", lambda v: None if v in CUTOFFS else f"must be one of {sorted(CUTOFFS)}"),
        "peg": (dict, False, None, None),
    },
    "peg": {
        "sensed_tau": (bool, False, False, lambda v: None),
        "downrange": (str, False, "shuttle",
                      lambda v: None if v in PEG_DOWNRANGES else f"must be one of {sorted(PEG_DOWNRANGES)}"),
    },
    "simulation": {
        "step_s": (_NUM, False, 0.5, POSITIVE),
        "max_time_s": (_NUM, False, 2000.0, POSITIVE),
        "record_every": (int, False, 1, AT_LEAST_ONE),
    },
}
EVENT_KINDS = {"ignite": EV_IGNITE, "jettison": EV_JETTISON, "drop": EV_DROP, "guidance": EV_GUIDE, "restart": None}
#: the keys only a restart event has
RESTART_KEYS = ("min_coast_s", "max_coast_s", "min_perigee_altitude_m")
TOP = {"schema_version", "name", "description", "environment", "vehicle", "sequence", "launch", "release",
       "target", "guidance", "simulation", "navigation"}
#: a set's dispersible fields (truth), and those the guidance knows
SET_FIELDS = ("thrust_vac_n", "mass_flow_kg_s", "propellant_kg", "dry_mass_kg", "exit_area_m2")
SET_KNOWLEDGE = ("thrust_vac_n", "mass_flow_kg_s", "propellant_kg", "dry_mass_kg")
DOMAINS = {"thrust_vac_n": POSITIVE, "mass_flow_kg_s": POSITIVE, "propellant_kg": POSITIVE, "dry_mass_kg": NONNEG,
           "exit_area_m2": NONNEG, "payload_mass_kg": NONNEG, "other_mass_kg": NONNEG, "cd_scale": NONNEG,
           "density_scale": NONNEG, "vertical_rise_s": NONNEG, "pitch_over_deg": Domain(0.0, 90.0),
           "pitch_over_time_s": NONNEG, "altitude_m": NONNEG, "speed_m_s": NONNEG,
           "flight_path_angle_deg": FPA_RELEASE, "drop_s": NONNEG}


def _number_list(file, key, v, n_min=1):
    if not isinstance(v, list) or len(v) < n_min or not all(isinstance(x, _NUM) and not isinstance(x, bool)
                                                            and math.isfinite(float(x)) for x in v):
        raise InputError(file, key, f"must be an array of at least {n_min} finite numbers")
    return [float(x) for x in v]


def _engine_set(file, k, st, g0):
    """One ``[[vehicle.engine_set]]``, its derived mass flow and burn time filled in."""
    key = f"vehicle.engine_set[{k}]"
    s = _check_section(file, key, st, SECTIONS["engine_set"])
    if s["thrust_table"] is not None:
        tab = s["thrust_table"]
        for extra in set(tab) - {"time_s", "thrust_n"}:
            raise InputError(file, f"{key}.thrust_table.{extra}", "unknown key (allowed: thrust_n, time_s)")
        for req in ("time_s", "thrust_n"):
            if req not in tab:
                raise InputError(file, f"{key}.thrust_table.{req}", "missing required key")
        t = _number_list(file, f"{key}.thrust_table.time_s", tab["time_s"], 2)
        f = _number_list(file, f"{key}.thrust_table.thrust_n", tab["thrust_n"], 2)
        if len(t) != len(f):
            raise InputError(file, f"{key}.thrust_table.thrust_n", f"has {len(f)} values, time_s {len(t)}")
        if len(t) > MAX_TAB:
            raise InputError(file, f"{key}.thrust_table", f"at most {MAX_TAB} points")
        if t[0] != 0.0 or any(b <= a for a, b in zip(t, t[1:])):
            raise InputError(file, f"{key}.thrust_table.time_s", "must start at 0 and increase strictly")
        if any(x < 0.0 for x in f) or not any(x > 0.0 for x in f):
            raise InputError(file, f"{key}.thrust_table.thrust_n", "must be >= 0 everywhere and > 0 somewhere")
        for other in ("thrust_vac_n", "mass_flow_kg_s", "burn_time_s"):
            if s[other] is not None:
                raise InputError(file, f"{key}.{other}", "give the thrust table or the constant thrust, not both")
        if s["isp_s"] is None:
            raise InputError(file, f"{key}.isp_s", "missing required key (a thrust table's mass flow is T / (Isp g0))")
        impulse = float(np.trapezoid(f, t))
        need = s["propellant_kg"] * s["isp_s"] * g0
        if abs(impulse - need) > 1e-6 * need:
            raise InputError(file, f"{key}.thrust_table.thrust_n",
                             f"integrates to {impulse:.6g} N s, but propellant_kg x isp_s x g0 is {need:.6g} N s "
                             "(the motor must end empty: scale the table or the propellant)")
        s["thrust_table"] = {"time_s": t, "thrust_n": f}
        s["burn_time_s"] = t[-1]
        s["mass_flow_kg_s"] = s["propellant_kg"] / t[-1]  # the mean, for the parameters' record
        s["thrust_vac_n"] = impulse / t[-1]
        return s
    if s["thrust_vac_n"] is None:
        raise InputError(file, f"{key}.thrust_vac_n", "missing required key (or give a thrust_table)")
    given = [x for x in ("mass_flow_kg_s", "isp_s", "burn_time_s") if s[x] is not None]
    if len(given) != 1:
        raise InputError(file, f"{key}.mass_flow_kg_s",
                         "give exactly one of mass_flow_kg_s, isp_s, burn_time_s (with thrust_vac_n and "
                         f"propellant_kg, the others follow), got {', '.join(given) or 'none'}")
    if s["isp_s"] is not None:
        s["mass_flow_kg_s"] = s["thrust_vac_n"] / (s["isp_s"] * g0)
    elif s["burn_time_s"] is not None:
        s["mass_flow_kg_s"] = s["propellant_kg"] / s["burn_time_s"]
    s["burn_time_s"] = s["propellant_kg"] / s["mass_flow_kg_s"]
    s["isp_s"] = s["thrust_vac_n"] / (s["mass_flow_kg_s"] * g0)
    return s


def _trigger(file, key, at, sets, names):
    """``(trigger, reference index or name, value)`` of an event's ``at``."""
    if at == "liftoff":
        return TR_TIME, 0, 0.0
    if not isinstance(at, dict) or len(at) == 0:
        raise InputError(file, key, "must be \"liftoff\" or a table: {time_s}, {after, delay_s}, {burnout, delay_s}, "
                                    "{altitude_m} or {dynamic_pressure_below_pa}")
    allowed = {"time_s": set(), "after": {"delay_s"}, "burnout": {"delay_s"}, "altitude_m": set(),
               "dynamic_pressure_below_pa": set()}
    head = [k for k in at if k in allowed]
    if len(head) != 1:
        raise InputError(file, key, "must hold exactly one of time_s, after, burnout, altitude_m, "
                                    f"dynamic_pressure_below_pa, got {sorted(at)}")
    h = head[0]
    for extra in set(at) - {h} - allowed[h]:
        raise InputError(file, f"{key}.{extra}", f"unknown key with {h} (allowed: {', '.join(sorted(allowed[h])) or 'none'})")
    delay = at.get("delay_s", 0.0)
    if isinstance(delay, bool) or not isinstance(delay, _NUM) or not (math.isfinite(delay) and delay >= 0.0):
        raise InputError(file, f"{key}.delay_s", f"must be a finite number >= 0, got {delay!r}")
    v = at[h]
    if h in ("after", "burnout"):
        pool = names if h == "after" else sets
        if not isinstance(v, str) or v not in pool:
            what = "event name" if h == "after" else "engine set"
            raise InputError(file, f"{key}.{h}", f"{v!r} is not an {what} of this scenario "
                                                 f"(known: {', '.join(pool) or 'none'})")
        return (TR_AFTER if h == "after" else TR_BURNOUT), v, float(delay)
    if isinstance(v, bool) or not isinstance(v, _NUM) or not math.isfinite(v) or v < 0.0:
        raise InputError(file, f"{key}.{h}", f"must be a finite number >= 0, got {v!r}")
    return {"time_s": TR_TIME, "altitude_m": TR_ALTITUDE, "dynamic_pressure_below_pa": TR_Q}[h], 0, float(v)


def _sequence(file, seq, sets):
    """The validated ``[[sequence]]``: each event with its kind, set, trigger; checked for missing
    names, loops, double ignitions, jettisons before ignition, conditions that change the thrust."""
    if not isinstance(seq, list) or not seq:
        raise InputError(file, "sequence", "needs [[sequence]] tables (at least the ignitions)")
    if len(seq) > MAX_EVENTS:
        raise InputError(file, "sequence", f"at most {MAX_EVENTS} events, got {len(seq)}")
    names = [e.get("name") for e in seq if isinstance(e, dict) and isinstance(e.get("name"), str)]
    if len(set(names)) != len(names):
        raise InputError(file, "sequence", "event names must be unique")
    out = []
    restarts = []
    for k, e in enumerate(seq, start=1):
        key = f"sequence[{k}]"
        ev = _check_section(file, key, e, SECTIONS["event"])
        kind = ev["event"]
        if kind == "restart":
            restarts.append(_restart_event(file, key, ev, sets, k))
            continue
        for extra in RESTART_KEYS:
            if ev[extra] is not None:
                raise InputError(file, f"{key}.{extra}", f"only a 'restart' event has a coast (this one is {kind!r})")
        if ev["at"] is None:
            raise InputError(file, f"{key}.at", "missing required key")
        if kind in ("ignite", "jettison"):
            if ev["set"] not in sets:
                raise InputError(file, f"{key}.set", f"{ev['set']!r} is not an engine set of this scenario "
                                                     f"(known: {', '.join(sets)})" if ev["set"] else
                                 "missing required key (the engine set it " + ("ignites)" if kind == "ignite" else "drops)"))
        elif ev["set"] is not None:
            raise InputError(file, f"{key}.set", f"a {kind!r} event names no engine set")
        if kind == "drop" and ev["mass_kg"] is None:
            raise InputError(file, f"{key}.mass_kg", "missing required key (the mass dropped)")
        if kind != "drop" and ev["mass_kg"] is not None:
            raise InputError(file, f"{key}.mass_kg", f"only a 'drop' event drops a mass (this one is {kind!r})")
        if isinstance(ev["at"], dict) and ev["at"].get("after") in {
                x.get("name") for x in seq if isinstance(x, dict) and x.get("event") == "restart"} - {None}:
            raise InputError(file, f"{key}.at.after", "a restart's time is the guidance's: no event follows it")
        trig, ref, val = _trigger(file, f"{key}.at", ev["at"], sets, names)
        ev.update(kind=kind, trig=trig, ref=ref, value=val)
        out.append(ev)
    ign = {}
    for k, ev in enumerate(out, start=1):
        if ev["kind"] == "ignite":
            if ev["set"] in ign:
                raise InputError(file, f"sequence[{k}].set", f"{ev['set']!r} is ignited twice (sequence[{ign[ev['set']]}])")
            ign[ev["set"]] = k
    for s in sets:
        if s not in ign:
            raise InputError(file, "sequence", f"engine set {s!r} is never ignited")
    if sum(ev["kind"] == "guidance" for ev in out) > 1:
        raise InputError(file, "sequence", "closed-loop guidance starts once: one 'guidance' event at most")
    if len(restarts) > 1:
        raise InputError(file, f"sequence[{restarts[1]['index']}]", "one restart is flown (two burns): more are "
                                                                     "not supported yet")
    # resolve the times that follow from the data (a loop leaves some unresolved)
    by_name = {ev["name"]: k for k, ev in enumerate(out) if ev["name"]}
    return out, by_name, restarts


def _restart_event(file, key, ev, sets, k):
    """A ``restart`` event: the set it restarts, its coast's bounds (s) and floor (m); the guidance
    chooses when (no ``at``)."""
    if ev["set"] not in sets:
        raise InputError(file, f"{key}.set", f"{ev['set']!r} is not an engine set of this scenario "
                                             f"(known: {', '.join(sets)})" if ev["set"] else
                         "missing required key (the engine set it restarts)")
    if ev["at"] is not None:
        raise InputError(file, f"{key}.at", "a restart's time is the guidance's (burn 1's cut-off on the transfer "
                                            "orbit, then the coast it chooses): give min_coast_s, max_coast_s")
    if ev["mass_kg"] is not None:
        raise InputError(file, f"{key}.mass_kg", "only a 'drop' event drops a mass (this one is 'restart')")
    if ev["max_coast_s"] is None:
        raise InputError(file, f"{key}.max_coast_s", "missing required key (the longest coast, s)")
    return {"index": k, "key": key, "name": ev["name"], "set": ev["set"], "min_coast_s": ev["min_coast_s"],
            "max_coast_s": float(ev["max_coast_s"]), "min_perigee_altitude_m": ev["min_perigee_altitude_m"]}


def _check_restart(file, out, restarts, sets_data, t_ign, t_bo):
    """The restart (one at most): of the set that burns last, with ignitions to spare, propellant
    left after its restart's, a coast no shorter than its restart and its minimum, PEG to cut off
    burn 1 and a floor below the target's apoapsis.  Returns its validated dict, or None."""
    if not restarts:
        return None
    r = restarts[0]
    key = r["key"]
    name = r["set"]
    s = sets_data[name]
    if s["ignitions"] < 2:
        raise InputError(file, f"{key}.set", f"{name!r} has ignitions = {s['ignitions']}: a restart needs "
                                             "vehicle.engine_set.ignitions >= 2")
    if any(t_bo[o] > t_ign[name] + 1e-9 for o in t_bo if o != name) or s["thrust_table"] is not None:
        raise InputError(file, f"{key}.set", f"{name!r} must be the last set to burn, alone and at constant thrust "
                                             "(the upper stage): only it can coast and restart")
    if any(ev["kind"] == "jettison" and ev["set"] == name for ev in out["sequence"]):
        raise InputError(file, f"{key}.set", f"{name!r} is restarted: it cannot be jettisoned")
    k = next(j for j, x in enumerate(out["vehicle"]["engine_set"], start=1) if x["name"] == name)
    if s["restart_propellant_kg"] >= s["propellant_kg"]:
        raise InputError(file, f"vehicle.engine_set[{k}].restart_propellant_kg",
                         f"{s['restart_propellant_kg']:g} kg, but the set holds {s['propellant_kg']:g} kg: a restart "
                         "with no propellant left")
    if r["min_coast_s"] is None:
        r["min_coast_s"] = s["restart_time_s"]
    if r["min_coast_s"] < s["restart_time_s"]:
        raise InputError(file, f"{key}.min_coast_s", f"{r['min_coast_s']:g} s is shorter than the restart itself "
                                                     f"(restart_time_s = {s['restart_time_s']:g} s)")
    if r["max_coast_s"] < r["min_coast_s"]:
        raise InputError(file, f"{key}.max_coast_s", f"{r['max_coast_s']:g} s is shorter than the coast's minimum "
                                                     f"(min_coast_s = {r['min_coast_s']:g} s)")
    g = out["guidance"]
    if g["law"] != "peg" or g["cutoff"] != "minimum":
        raise InputError(file, "guidance.law", "a restart is flown by PEG (law = \"peg\", cutoff = \"minimum\"): "
                                               "two burns with a coast between")
    tgt = out["target"]
    if r["min_perigee_altitude_m"] is None:
        r["min_perigee_altitude_m"] = tgt["min_perigee_altitude_m"]
    re_ = out["environment"]["earth_radius_m"]
    ra = tgt["a"] * (1.0 + tgt["e"])
    if re_ + r["min_perigee_altitude_m"] >= ra:
        raise InputError(file, f"{key}.min_perigee_altitude_m",
                         f"{r['min_perigee_altitude_m']:g} m is not below the target's apoapsis "
                         f"({ra - re_:g} m): the transfer orbit needs its perigee below it")
    r["set_index"] = k - 1
    return r


def _event_times(file, events, by_name, sets_data):
    """Fire times of the events (None: met in flight, or after one that is); refuses a loop,
    a jettison before its ignition, a burnout of a set that never ignites."""
    t_ev = [None] * len(events)
    cond = [ev["trig"] in (TR_ALTITUDE, TR_Q) for ev in events]
    t_ign = {}
    t_bo = {}
    for _ in range(len(events) + 1):
        changed = False
        for k, ev in enumerate(events):
            if t_ev[k] is not None or cond[k]:
                continue
            if ev["trig"] == TR_TIME:
                t = ev["value"]
            elif ev["trig"] == TR_AFTER:
                j = by_name[ev["ref"]]
                if cond[j]:
                    cond[k] = True  # after an event met in flight: itself in flight
                    continue
                t = None if t_ev[j] is None else t_ev[j] + ev["value"]
            else:
                t = None if ev["ref"] not in t_bo else t_bo[ev["ref"]] + ev["value"]
            if t is None:
                continue
            t_ev[k] = t
            changed = True
            if ev["kind"] == "ignite":
                t_ign[ev["set"]] = t
                t_bo[ev["set"]] = t + sets_data[ev["set"]]["burn_time_s"]
        if not changed:
            break
    for k, ev in enumerate(events, start=1):
        if t_ev[k - 1] is None and not cond[k - 1]:
            raise InputError(file, f"sequence[{k}].at", "its time never follows: a loop of events, or after a set "
                                                        "that never burns out")
        if cond[k - 1] and ev["kind"] in ("ignite", "jettison"):
            raise InputError(file, f"sequence[{k}].at", f"an {ev['kind']!r} must follow from times and burnouts: "
                                                        "only a 'drop' or the 'guidance' may be met in flight")
        if ev["trig"] == TR_AFTER and cond[k - 1]:
            j = by_name[ev["ref"]]
            if events[j]["trig"] in (TR_ALTITUDE, TR_Q):
                raise InputError(file, f"sequence[{k}].at.after", "an event after an event met in flight is not "
                                                                  "supported: give its own condition")
        if ev["kind"] == "jettison" and t_ev[k - 1] is not None and t_ev[k - 1] < t_ign[ev["set"]]:
            raise InputError(file, f"sequence[{k}].at", f"jettisons {ev['set']!r} at {t_ev[k - 1]:g} s, before it "
                                                        f"ignites at {t_ign[ev['set']]:g} s")
    return t_ev, t_ign, t_bo


def _site(file, sec, site, target, env, law):
    """Geocentric latitude, longitude (rad) of the site, the heading flown from it and the inertial
    azimuth of the target plane there (rad from north).

    Without ``azimuth_deg`` the plane's azimuth follows from the target's inclination (north or
    south: ``sin az = cos i / cos lat``), the inclination from the latitude when not given, or from
    J2 when ``sun_synchronous``; the heading is that azimuth corrected for the Earth's rotation
    (:func:`core.models.frames.launch_heading`, at the target's perigee speed) for the laws that
    steer out of the launch plane (not the IGM laws, which fly in it).  Refuses an inclination the
    site cannot reach, and a sun-synchronous target above J2's reach.
    """
    from core.models.frames import launch_heading, sun_synchronous_inclination

    lat = math.radians(site["latitude_deg"])
    if site.get("latitude_kind") == "geodetic":
        lat = math.atan((1.0 - WGS84_F) ** 2 * math.tan(lat))
    lon = math.radians(site["longitude_deg"])
    inc = target["inclination_deg"]
    if target["sun_synchronous"]:
        if inc is not None:
            raise InputError(file, "target.sun_synchronous", "give inclination_deg or sun_synchronous = true, not both")
        i_ss = sun_synchronous_inclination(target["a"], target["e"], env["mu_m3_s2"], env["earth_radius_m"], env["j2"])
        if math.isnan(i_ss):
            raise InputError(file, "target.sun_synchronous",
                             f"no inclination makes this orbit sun-synchronous (a = {target['a']:.6g} m, e = "
                             f"{target['e']:.4g}, J2 = {env['j2']:.6g}): J2 turns its node too slowly")
        inc = target["inclination_deg"] = math.degrees(i_ss)
    if inc is None:
        inc = abs(math.degrees(lat))
        target["inclination_deg"] = inc
    ci = math.cos(math.radians(inc))
    cl = math.cos(lat)
    if abs(ci) > cl * (1.0 + 1e-12) and site["azimuth_deg"] is None:
        raise InputError(file, "target.inclination_deg",
                         f"{inc:.6g} deg cannot be reached from latitude {math.degrees(lat):.4g} deg "
                         f"(a direct launch reaches {abs(math.degrees(lat)):.4g} to {180 - abs(math.degrees(lat)):.4g} deg)")
    if site["azimuth_deg"] is not None:
        az = math.radians(site["azimuth_deg"])
        return lat, lon, az, az
    az = math.asin(max(-1.0, min(1.0, ci / cl)))
    if site["direction"] == "south":
        az = math.pi - az
    heading = az
    if env["earth_rotation"] and not law.startswith("igm"):
        a, e, mu = target["a"], target["e"], env["mu_m3_s2"]
        v_ins = math.sqrt(mu * (2.0 / (a * (1.0 - e)) - 1.0 / a))
        v_site = env["earth_rotation_rad_s"] * (env["earth_radius_m"] + site["altitude_m"]) * cl
        heading = launch_heading(az, v_ins, v_site)
    return lat, lon, heading, az


def _pitch_table(file, where, raw, sec):
    """The open-loop pitch program ``(times s, pitch rad)`` of ``[launch]`` or ``[release]``, or None."""
    tab = sec["pitch_table"]
    if tab is None:
        return None
    key = f"{where}.pitch_table"
    if where == "launch":
        for k in ("vertical_rise_s", "pitch_over_deg", "pitch_over_time_s"):
            if k in raw:
                raise InputError(file, f"launch.{k}", "a pitch_table replaces the vertical rise and pitch-over: give one of them")
    for k in tab:
        if k not in ("time_s", "pitch_deg"):
            raise InputError(file, f"{key}.{k}", "unknown key (allowed: pitch_deg, time_s)")
    for k in ("time_s", "pitch_deg"):
        if k not in tab:
            raise InputError(file, f"{key}.{k}", "missing required key")
    t = _number_list(file, f"{key}.time_s", tab["time_s"])
    p = _number_list(file, f"{key}.pitch_deg", tab["pitch_deg"])
    if len(t) != len(p) or len(t) > MAX_TAB:
        raise InputError(file, f"{key}.pitch_deg", f"needs as many values as time_s ({len(t)}), at most {MAX_TAB}")
    if t[0] < 0.0 or any(b <= a for a, b in zip(t, t[1:])):
        raise InputError(file, f"{key}.time_s", "must start at 0 s or later and increase strictly")
    if any(not -90.0 <= v <= 90.0 for v in p):
        raise InputError(file, f"{key}.pitch_deg", "every pitch must be within -90 .. 90 deg (above the local horizontal)")
    return t, [math.radians(v) for v in p]


def _target(file, t, env):
    """The target's semi-major axis (m), eccentricity, inclination (deg); refuses a target given
    twice, none, or a perigee above its apogee."""
    re_ = env["earth_radius_m"]
    forms = [("altitude_m",), ("perigee_altitude_m", "apogee_altitude_m"), ("semi_major_axis_m", "eccentricity")]
    given = [f for f in forms if any(t[k] is not None for k in f)]
    if len(given) != 1:
        raise InputError(file, "target", "give the orbit once: altitude_m (circular), perigee_altitude_m with "
                                         "apogee_altitude_m, or semi_major_axis_m with eccentricity")
    f = given[0]
    for k in f:
        if t[k] is None:
            raise InputError(file, f"target.{k}", f"missing required key (with {', '.join(x for x in f if x != k)})")
    if f[0] == "altitude_m":
        return re_ + t["altitude_m"], 0.0
    if f[0] == "perigee_altitude_m":
        rp, ra = re_ + t["perigee_altitude_m"], re_ + t["apogee_altitude_m"]
        if rp > ra:
            raise InputError(file, "target.perigee_altitude_m", "must not exceed apogee_altitude_m")
        return 0.5 * (rp + ra), (ra - rp) / (ra + rp)
    a, e = t["semi_major_axis_m"], t["eccentricity"]
    if a * (1.0 - e) <= re_:
        raise InputError(file, "target.semi_major_axis_m", f"its perigee radius {a * (1 - e):.6g} m is inside the Earth")
    return a, e


def validate(data, file="<scenario>"):
    """Validate a parsed scenario of schema version 2 (dict) and return it with defaults filled in."""
    for key in data:
        if key not in TOP:
            raise InputError(file, key, f"unknown key (allowed: {', '.join(sorted(TOP))})")
    for key in ("vehicle", "sequence", "target"):
        if key not in data:
            raise InputError(file, key, "missing required section")
    out = {"schema_version": SCHEMA, "name": data.get("name", str(file).rsplit("/", 1)[-1].removesuffix(".toml")),
           "description": data.get("description", "")}
    for k in ("name", "description"):
        if not isinstance(out[k], str):
            raise InputError(file, k, "must be a string")
    for sec in ("environment", "vehicle", "target", "guidance", "simulation"):
        out[sec] = _check_section(file, sec, data.get(sec, {}), SECTIONS[sec])
    env = out["environment"]
    out["navigation"] = navigation.validate(file, data.get("navigation"), env["mu_m3_s2"])
    if env["atmosphere"] == "exponential":
        for k in ("sea_level_density_kg_m3", "scale_height_m"):
            if env[k] is None:
                raise InputError(file, f"environment.{k}", "missing required key (atmosphere = \"exponential\")")
    veh = out["vehicle"]
    if (veh["reference_area_m2"] is None) == (veh["diameter_m"] is None):
        raise InputError(file, "vehicle.reference_area_m2", "give reference_area_m2 or diameter_m (one of them)")
    if isinstance(veh["cd"], list):
        veh["cd"] = _number_list(file, "vehicle.cd", veh["cd"])
        if veh["cd_mach"] is None:
            raise InputError(file, "vehicle.cd_mach", "missing required key (a Cd table is over Mach)")
        veh["cd_mach"] = _number_list(file, "vehicle.cd_mach", veh["cd_mach"])
        if len(veh["cd"]) != len(veh["cd_mach"]) or len(veh["cd"]) > MAX_CD:
            raise InputError(file, "vehicle.cd", f"needs as many values as cd_mach ({len(veh['cd_mach'])}), at most {MAX_CD}")
        if any(b <= a for a, b in zip(veh["cd_mach"], veh["cd_mach"][1:])) or min(veh["cd"]) < 0.0:
            raise InputError(file, "vehicle.cd_mach", "must increase strictly, with every cd >= 0")
    else:
        if isinstance(veh["cd"], bool) or not (math.isfinite(veh["cd"]) and veh["cd"] >= 0.0):
            raise InputError(file, "vehicle.cd", f"must be a number >= 0 or an array over cd_mach, got {veh['cd']!r}")
        if veh["cd_mach"] is not None:
            raise InputError(file, "vehicle.cd_mach", "goes with a Cd table (cd = [...]), not a constant cd")
        veh["cd"], veh["cd_mach"] = [float(veh["cd"])], [0.0]
    sets = veh["engine_set"]
    if not (1 <= len(sets) <= MAX_GROUPS):
        raise InputError(file, "vehicle.engine_set", f"needs 1 to {MAX_GROUPS} [[vehicle.engine_set]] tables, got {len(sets)}")
    veh["engine_set"] = [_engine_set(file, k, s, env["g0_m_s2"]) for k, s in enumerate(sets, start=1)]
    names = [s["name"] for s in veh["engine_set"]]
    if len(set(names)) != len(names):
        raise InputError(file, "vehicle.engine_set", "engine set names must be unique")
    events, by_name, restarts = _sequence(file, data.get("sequence"), names)
    sets_data = {s["name"]: s for s in veh["engine_set"]}
    _, t_ign, t_bo = _event_times(file, events, by_name, sets_data)
    out["sequence"] = events
    if ("launch" in data) == ("release" in data):
        raise InputError(file, "launch", "give [launch] (a pad) or [release] (a carrier), one of them")
    where = "launch" if "launch" in data else "release"
    out[where] = _check_section(file, where, data[where], SECTIONS[where])
    out[where]["pitch_table"] = _pitch_table(file, where, data[where], out[where])
    tgt = out["target"]
    a, e = _target(file, tgt, env)
    tgt["a"], tgt["e"] = a, e
    g = out["guidance"]
    out["site"] = _site(file, where, out[where], tgt, env, g["law"])
    g["peg"] = _check_section(file, "guidance.peg", g["peg"] or {}, SECTIONS["peg"])
    out["restart"] = _check_restart(file, out, restarts, sets_data, t_ign, t_bo)
    if g["law"].startswith("igm") and (e != 0.0 or tgt["raan_deg"] is not None):
        raise InputError(file, "guidance.law", f"{g['law']} flies a circular target in the launch plane (no raan_deg, "
                                               "an altitude_m): use \"peg\" for this target")
    if where == "launch" and g["law"] != "open-loop" and not any(ev["kind"] == "guidance" for ev in events):
        raise InputError(file, "sequence", "a pad launch needs a 'guidance' event: when closed-loop guidance "
                                           "takes over from the open-loop steering (or guidance.law = \"open-loop\")")
    limits.check_flight(file, out)  # the step and the guidance cycle against the flight, as for version 1
    return out


@dataclass(frozen=True)
class _Frame:
    """The simulation frame of a scenario: its axes in ECI (rows), and the site."""

    lat: float
    lon: float
    az: float
    axes: np.ndarray


class LauncherScenario:
    """A validated scenario of schema version 2: the campaign's questions and the run records.

    The same interface as :class:`mc.inputs.scenario.Scenario` (``paths``, ``parameter``,
    ``parameter_problem``, ``rules``, ``rule_bounds``, ``sample_check``, ``for_flight``,
    ``parameters``, ``knowledge``, ``records``).
    """

    def __init__(self, data, file="<scenario>", text="", **_):
        self.data = data
        self.file = file
        self.text = text

    @classmethod
    def from_data(cls, data, file="<scenario>", text="", overrides=None, overrides_file="<campaign>"):
        from .scenario import apply_overrides

        if overrides:
            data = apply_overrides(data, overrides, overrides_file)
        return cls(validate(data, file), file, text)

    name = property(lambda self: self.data["name"])
    law = property(lambda self: self.data["guidance"]["law"])
    navigation_model = property(lambda self: self.data["navigation"]["model"])

    def ins_groups(self):
        return navigation.ins_groups(self.data["navigation"])

    def paths(self, target="truth"):
        return list(self.parameters() if target == "truth" else self.knowledge())

    def parameter(self, path, target="truth"):
        table = self.parameters() if target == "truth" else self.knowledge()
        if path not in table:
            raise KeyError(f"{path!r} is not a {target} parameter of this scenario")
        dom = parameter_domain(path) if navigation.is_path(path) else DOMAINS[path.rsplit(".", 1)[-1]]
        return Parameter(path, target, table[path], dom, unit_of(path), column_of(path, target))

    def parameter_problem(self, path, applies_to):
        return parameter_problem(self, path, applies_to)

    def rules(self):
        return []

    def rule_bounds(self, paths):
        return []

    def sample_check(self, inputs):
        return SampleCheck(self, inputs)

    def for_flight(self):
        return LauncherScenario(self.data, self.file, "")

    def e_guidance_target(self):  # pragma: no cover - refused at load (guidance.law)
        raise InputError(self.file, "guidance.law", "E guidance does not fly a scenario of schema version 2")

    # ---- parameters -------------------------------------------------------------------
    def parameters(self):
        """Ordered dict of every dispersible truth parameter (path -> nominal value)."""
        d = self.data
        v = d["vehicle"]
        p = {"vehicle.payload_mass_kg": v["payload_mass_kg"], "vehicle.other_mass_kg": v["other_mass_kg"],
             "vehicle.cd_scale": v["cd_scale"], "environment.density_scale": d["environment"]["density_scale"]}
        for k, s in enumerate(v["engine_set"], start=1):
            for f in SET_FIELDS:
                p[f"vehicle.engine_set[{k}].{f}"] = s[f]
        if "launch" in d:
            for f in ("vertical_rise_s", "pitch_over_deg", "pitch_over_time_s"):
                p[f"launch.{f}"] = d["launch"][f]
        else:
            for f in ("altitude_m", "speed_m_s", "flight_path_angle_deg", "drop_s"):
                p[f"release.{f}"] = d["release"][f]
        p.update(navigation.parameters(d["navigation"]))
        return p

    def knowledge(self):
        """Ordered dict of the guidance's knowledge (path -> nominal value): the truth's nominal."""
        v = self.data["vehicle"]
        p = {"vehicle.payload_mass_kg": v["payload_mass_kg"]}
        for k, s in enumerate(v["engine_set"], start=1):
            for f in SET_KNOWLEDGE:
                p[f"vehicle.engine_set[{k}].{f}"] = s[f]
        return p

    def frame(self):
        """The simulation frame: y up through the site at lift-off, x at the launch azimuth."""
        from core.models.frames import axes_eci

        lat, lon, az, _ = self.data["site"]
        return _Frame(lat, lon, az, axes_eci(lat, lon, az))

    def target_vectors(self):
        """The target's unit plane normal and periapsis direction in ECI, and whether its periapsis is
        free: the plane through the site at lift-off (at the plane's inertial azimuth, not the heading
        corrected for the Earth's rotation) unless a RAAN is given."""
        from core.models.frames import axes_eci, elements_to_vectors

        d = self.data
        t = d["target"]
        lat, lon, _, az_plane = d["site"]
        ax = axes_eci(lat, lon, az_plane)
        inc = math.radians(t["inclination_deg"])
        if t["raan_deg"] is None:
            h = np.cross(ax[1], ax[0])  # r_site x downrange: the plane through the site
            h = -h if np.dot(h, [0.0, 0.0, 1.0]) * math.cos(inc) < 0.0 else h
            raan = math.atan2(h[0], -h[1])
        else:
            raan = math.radians(t["raan_deg"])
        argp = t["argument_of_perigee_deg"]
        free = argp is None or t["e"] == 0.0
        _, _, h, p = elements_to_vectors(t["a"], max(t["e"], 0.0), inc, raan, math.radians(argp or 0.0), 0.0,
                                         d["environment"]["mu_m3_s2"])
        return h, p, free

    # ---- records -------------------------------------------------------------------
    def records(self, n=1, truth=None, knowledge=None, seeds=None):
        """Build ``n`` run records (:data:`core.params.RUN_DTYPE`, ``v2 = 1``), the truth and the
        guidance's knowledge at their nominal values but for those given (path -> array (n,))."""
        P = {k: np.full(n, v, dtype=float) for k, v in self.parameters().items()}
        K = {k: np.full(n, v, dtype=float) for k, v in self.knowledge().items()}
        for src, dst, what in ((truth, P, "truth"), (knowledge, K, "guidance knowledge")):
            for k, arr in (src or {}).items():
                if k not in dst:
                    raise KeyError(f"{k!r} is not a {what} parameter of this scenario")
                dst[k] = np.broadcast_to(np.asarray(arr, dtype=float), (n,)).copy()
        d = self.data
        env, veh, sim, g = d["environment"], d["vehicle"], d["simulation"], d["guidance"]
        R = np.zeros(n, dtype=RUN_DTYPE)
        R["v2"] = 1
        sets = veh["engine_set"]
        R["gr_count"] = len(sets)
        m0 = P["vehicle.payload_mass_kg"] + P["vehicle.other_mass_kg"]
        gm0 = K["vehicle.payload_mass_kg"] + P["vehicle.other_mass_kg"]
        for k, s in enumerate(sets):
            pre = f"vehicle.engine_set[{k + 1}]."
            n_e = s["engines"]
            R["gr_n"][:, k] = n_e
            R["gr_tvac"][:, k] = P[pre + "thrust_vac_n"]
            R["gr_mdot"][:, k] = P[pre + "mass_flow_kg_s"]
            R["gr_isp"][:, k] = s["isp_s"]
            R["gr_ae"][:, k] = P[pre + "exit_area_m2"]
            R["gr_prop"][:, k] = n_e * P[pre + "propellant_kg"]
            R["gr_dry"][:, k] = n_e * P[pre + "dry_mass_kg"]
            R["g_gr_tvac"][:, k] = K[pre + "thrust_vac_n"]
            R["g_gr_mdot"][:, k] = K[pre + "mass_flow_kg_s"]
            R["g_gr_prop"][:, k] = n_e * K[pre + "propellant_kg"]
            R["g_gr_dry"][:, k] = n_e * K[pre + "dry_mass_kg"]
            if s["thrust_table"] is not None:
                tt = s["thrust_table"]
                R["gr_ntab"][:, k] = len(tt["time_s"])
                R["gr_tab_t"][:, k, :len(tt["time_s"])] = tt["time_s"]
                scale = P[pre + "propellant_kg"] / s["propellant_kg"]  # a dispersed load scales the table
                R["gr_tab_f"][:, k, :len(tt["time_s"])] = np.outer(scale, tt["thrust_n"])
            m0 = m0 + n_e * (P[pre + "propellant_kg"] + P[pre + "dry_mass_kg"])
            gm0 = gm0 + n_e * (K[pre + "propellant_kg"] + K[pre + "dry_mass_kg"])
        set_index = {s["name"]: k for k, s in enumerate(sets)}
        events = d["sequence"]
        by_name = {ev["name"]: j for j, ev in enumerate(events) if ev["name"]}
        R["ev_count"] = len(events)
        for j, ev in enumerate(events):
            R["ev_kind"][:, j] = EVENT_KINDS[ev["kind"]]
            R["ev_group"][:, j] = set_index.get(ev["set"], 0)
            R["ev_mass"][:, j] = ev["mass_kg"] or 0.0
            R["ev_trig"][:, j] = ev["trig"]
            R["ev_ref"][:, j] = (by_name[ev["ref"]] if ev["trig"] == TR_AFTER else
                                 set_index[ev["ref"]] if ev["trig"] == TR_BURNOUT else 0)
            R["ev_value"][:, j] = ev["value"]
            if ev["kind"] == "drop":
                m0 = m0 + ev["mass_kg"]
                gm0 = gm0 + ev["mass_kg"]
        R["m0"] = m0
        R["g_m0"] = gm0
        # the Earth, the air, the drag
        mu, re_ = env["mu_m3_s2"], env["earth_radius_m"]
        R["mu"], R["re"], R["g0"], R["nav_mu"] = mu, re_, env["g0_m_s2"], mu
        R["atmo_on"] = {"us1976": ATMO_US1976, "exponential": ATMO_EXPONENTIAL, "none": ATMO_NONE}[env["atmosphere"]]
        if env["atmosphere"] == "exponential":
            R["rho0"], R["h_scale"] = env["sea_level_density_kg_m3"], env["scale_height_m"]
        R["rho_scale"] = P["environment.density_scale"]
        R["area"] = veh["reference_area_m2"] or math.pi * 0.25 * veh["diameter_m"] ** 2
        ncd = len(veh["cd"])
        R["n_cd"] = ncd
        R["cd_mach"][:, :ncd] = veh["cd_mach"]
        R["cd_val"][:, :ncd] = veh["cd"]
        R["cd_scale"] = P["vehicle.cd_scale"]
        fr = self.frame()
        R["lat"], R["lon"], R["azimuth"] = fr.lat, fr.lon, fr.az
        rot = bool(env["earth_rotation"])
        w = env["earth_rotation_rad_s"] * fr.axes[:, 2]  # (0, 0, omega) in ECI on the xyz axes
        R["rot_on"] = 1 if rot else 0
        R["omega"] = w if rot else 0.0
        # the start: a pad, or a carrier's release
        if "launch" in d:
            la = d["launch"]
            r0 = np.array([0.0, re_ + la["altitude_m"], 0.0])
            R["r0"] = r0
            R["v0"] = np.cross(w, r0) if rot else 0.0
            R["ol_rise"] = P["launch.vertical_rise_s"]
            R["ol_kick"] = np.radians(P["launch.pitch_over_deg"])
            R["ol_kick_time"] = P["launch.pitch_over_time_s"]
        else:
            la = d["release"]
            R["r0"][:, 1] = re_ + P["release.altitude_m"]
            V = P["release.speed_m_s"]
            fpa = np.radians(P["release.flight_path_angle_deg"])
            vel = np.stack([V * np.cos(fpa), V * np.sin(fpa), np.zeros(n)], axis=1)
            if rot:
                vel = vel + np.cross(np.broadcast_to(w, R["r0"].shape), R["r0"])
            R["v0"] = vel
            R["drop"] = P["release.drop_s"]
            R["ol_rise"] = -1.0  # the open-loop steering of a release: along the air-relative velocity
        if la["pitch_table"] is not None:  # or a pitch program, a pad's or a release's
            tt, pp = la["pitch_table"]
            R["ol_ntab"] = len(tt)
            R["ol_tab_t"][:, :len(tt)] = tt
            R["ol_tab_pitch"][:, :len(tt)] = pp
        # the target: its plane and periapsis resolved on the xyz axes
        t = d["target"]
        h, p, free = self.target_vectors()
        R["tgt_kind"] = TGT_ELEMENTS
        R["tgt_a"], R["tgt_e"] = t["a"], t["e"]
        R["tgt_h"] = fr.axes @ h
        R["tgt_p"] = fr.axes @ p
        R["tgt_argp_free"] = 1 if free else 0
        R["tgt_nu"] = 0.0
        R["tgt_r"] = t["a"] * (1.0 - t["e"])  # the perigee's radius and speed (the IGM laws' circular target)
        R["tgt_v"] = math.sqrt(mu * (2.0 / (t["a"] * (1.0 - t["e"])) - 1.0 / t["a"]))
        R["min_perigee"] = t["min_perigee_altitude_m"]
        rs = d.get("restart")
        if rs is not None:  # a guided coast and restart of the last set (core.flight.restart)
            s = sets[rs["set_index"]]
            rp, ra = re_ + rs["min_perigee_altitude_m"], t["a"] * (1.0 + t["e"])
            R["rs_on"] = 1
            R["rs_group"] = rs["set_index"]
            R["rs_min"], R["rs_max"] = rs["min_coast_s"], rs["max_coast_s"]
            R["rs_time"] = s["restart_time_s"]
            R["rs_prop"] = R["g_rs_prop"] = s["engines"] * s["restart_propellant_kg"]
            R["rs_a"], R["rs_e"] = 0.5 * (rp + ra), (ra - rp) / (ra + rp)
            R["rs_floor"] = rs["min_perigee_altitude_m"]
        if g["law"].startswith("igm"):
            R["tgt_kind"] = 0  # a circular target in the launch plane (validated)
        R["law"] = LAWS_V2[g["law"]]
        R["cut_mode"] = CUTOFFS[g["cutoff"]]
        R["upd"], R["hold"], R["arm"] = g["update_period_s"], g["hold_time_to_go_s"], g["cutoff_arm_time_to_go_s"]
        R["maxit"], R["tol"] = g["max_iterations"], g["tolerance_s"]
        R["peg_sense_tau"] = 1 if g["peg"]["sensed_tau"] else 0
        R["peg_downrange"] = PEG_DOWNRANGES[g["peg"]["downrange"]]
        R["seed"] = 0 if seeds is None else np.asarray(seeds, dtype=np.int64)
        R["dt"], R["tmax"], R["rec_every"] = sim["step_s"], sim["max_time_s"], sim["record_every"]
        navigation.fill_records(R, d["navigation"], P, seeded=seeds is not None)
        return R


register_schema(SCHEMA, validate, LauncherScenario)
