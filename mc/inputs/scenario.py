"""Scenario files: strict TOML validation and the map to run records.

A scenario describes one nominal ascent: environment, vehicle (true), release
condition, target, guidance (settings and, optionally, knowledge that differs
from the true vehicle) and integrator settings.  Units are in the key names.
Every key is checked: unknown keys, wrong types, missing keys and impossible
values raise :class:`mc.errors.InputError` naming the file and the key.

Parameters (for dispersions) are named by their path in the file:

* ``vehicle.liftoff_mass_kg``, ``vehicle.diameter_m``, ``vehicle.cd_scale``
* ``vehicle.stage[N].isp_s`` / ``.mass_flow_kg_s`` / ``.burn_time_s`` /
  ``.propellant_kg`` / ``.jettison_mass_kg`` / ``.coast_after_s``
  (``N`` counts stages from 1, as the thesis does)
* ``environment.density_scale``
* ``release.altitude_m``, ``release.x_m``, ``release.z_m``, ``release.drop_s``,
  and either ``release.velocity_m_s.x`` / ``.y`` / ``.z`` or
  ``release.speed_m_s`` / ``release.flight_path_angle_deg`` /
  ``release.heading_deg`` -- whichever form the scenario uses
* ``target.altitude_m`` (the circular speed follows unless ``target.speed_m_s``
  is given), ``target.speed_m_s``, ``target.flight_path_angle_deg``
* ``sensor.bias_m_s2.x`` / ``.y`` / ``.z``, ``sensor.scale_factor``,
  ``sensor.noise_m_s2`` (accelerometer, used by the flight-style IGM)
* ``vehicle.stage[N].min_throttle`` / ``.max_throttle``: the engine's thrust
  range as fractions of its rated thrust ``mdot g0 Isp`` (defaults 0 and 1).
  The runs report the thrust their guidance commanded and whether it left this
  range; E guidance can clip to it.

E guidance (``guidance.law = "e-guidance"``, thesis Section 3.2, 4.1.2) takes
its settings from ``[guidance.e_guidance]``: ``coefficients = [a0, a1, a2]`` of
``y1`` (eq 4.5; default the thesis's Table 4.3), ``time_of_flight_s`` (the
final time from ignition, s, or ``"from IGM"``: the time of flight of this
scenario flown with ``igm-thesis``, as the thesis does), ``insertion_range_angle_deg``
(where along the target orbit to insert: the range angle Gamma of the
insertion point, or ``"from IGM"``: IGM's insertion point), ``update_period_s``
(default 1 s, the thesis's 1 Hz), ``hold_time_to_go_s`` (stop re-solving when
less is left, default 1 s) and ``clip_throttle`` (default false: the engine
delivers whatever is commanded).  Every stage but the last needs a burn timer
(``burn_time_s``).  The IGM keys of ``[guidance]`` then only serve the
``"from IGM"`` reference flight.

IGM steering (both IGM laws, and E guidance's ``"from IGM"`` reference
flight): ``guidance.steering = "linear-angle"`` (default: the pitch and yaw
angles linear in time, eq 3.52, the thesis's figures) or ``"linear-tangent"``
(their tangents linear in time, eqs 3.51, 3.63, 3.64: the flat-Earth vacuum
optimum, which keeps the thrust below the vertical whatever the correction;
:mod:`core.igm`).

The guidance knows the vehicle parameters (``vehicle.liftoff_mass_kg`` and the
stage ``isp_s``, ``mass_flow_kg_s``, ``burn_time_s``, ``jettison_mass_kg``,
``coast_after_s``).  It knows the state exactly unless ``[navigation]`` gives it
an INS (``model = "ins"``): then it flies on the INS's navigated state, and the
INS's errors are dispersible by path (``navigation.*``, see :mod:`mc.inputs.navigation`).

A loaded :class:`Scenario` is complete and validated, and answers every question a
campaign asks about its parameters: which paths exist for the truth and for the
guidance's knowledge (:meth:`Scenario.paths`), each one's nominal value, domain,
unit and dataset column (:meth:`Scenario.parameter`), why a path cannot be dispersed
(:meth:`Scenario.parameter_problem`), the rules between parameters
(:meth:`Scenario.rules`, :meth:`Scenario.rule_bounds`), which sampled runs break
them (:meth:`Scenario.sample_check`) and the INS's budget groups.  Inputs are read one
way, the scenario first: this module imports nothing from :mod:`mc.inputs.campaign`,
which asks, and this module answers.  The overrides a campaign sets are scenario
keys: their form is checked, they are applied and their errors are worded here
(:func:`check_overrides`, :func:`campaign_scenario`).
"""
from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.params import CUTOFFS, LAWS, MAX_CD, MAX_STAGES, PEG_DOWNRANGES, RUN_DTYPE, STEERINGS

from . import limits, navigation
from ..errors import InputError

SCHEMA_VERSION = 1
EARTH_OMEGA = 7.2921159e-5  # rad/s
#: thesis Table 4.3: a0, a1, a2 of E guidance's y1 (eq 4.5), found by fminsearch for the Table 4.1 case
EG_THESIS_COEFFICIENTS = (352.56, -4.02, 0.117)
#: value of an E-guidance key taken from the scenario flown with igm-thesis
FROM_IGM = "from IGM"

_NUM = (int, float)

# ---- the domain rules: one table, used by the loader (scalars) and by the campaign engine (sampled values)
class Domain:
    """The values a numeric scenario key accepts: an interval with open or closed ends, finite or not.

    The loader calls it on a value (``domain(v)``: an error text or None); the
    campaign engine checks sampled values with :meth:`outside` (vectorised) and
    the campaign loader asks :meth:`probability_outside` of a dispersion's law.
    """

    __slots__ = ("lo", "hi", "lo_open", "hi_open", "finite")

    def __init__(self, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False, finite=True):
        self.lo, self.hi, self.lo_open, self.hi_open, self.finite = float(lo), float(hi), lo_open, hi_open, finite

    def __reduce__(self):
        return (Domain, (self.lo, self.hi, self.lo_open, self.hi_open, self.finite))

    def __repr__(self):
        return f"Domain({self.rule()!r})"

    def bounds_rule(self):
        """The interval in words (``must be > 0``, ``must be in [-90, 90]``), or "" for any number."""
        lo, hi = self.lo, self.hi
        if lo == -math.inf and hi == math.inf:
            return ""
        if hi == math.inf:
            return f"must be {'>' if self.lo_open else '>='} {lo:g}"
        if lo == -math.inf:
            return f"must be {'<' if self.hi_open else '<='} {hi:g}"
        return f"must be in {'(' if self.lo_open else '['}{lo:g}, {hi:g}{')' if self.hi_open else ']'}"

    def rule(self):
        """The whole rule in words (the bounds, and finiteness)."""
        b = self.bounds_rule()
        if not self.finite:
            return b or "any number"
        return f"{b} (a finite number)" if b else "must be a finite number"

    def __call__(self, v):
        """The loader's check of one value: an error text, or None if ``v`` is in the domain."""
        if self.finite and isinstance(v, float) and not math.isfinite(v):
            return "must be a finite number"
        if self._inside(v):
            return None
        return self.bounds_rule()

    def _inside(self, v):
        above = (v > self.lo) if self.lo_open else (v >= self.lo)
        below = (v < self.hi) if self.hi_open else (v <= self.hi)
        return above & below

    def outside(self, x):
        """Boolean array: which of the values ``x`` break the rule (NaN always does)."""
        x = np.asarray(x, dtype=np.float64)
        bad = ~self._inside(x)  # NaN compares false: outside
        if self.finite:
            bad |= ~np.isfinite(x)
        return bad

    def why(self, v):
        """Why the value ``v`` is outside, in words (for a run's reason)."""
        v = float(v)
        if not math.isfinite(v) and (self.finite or math.isnan(v)):
            return "must be a finite number"
        return self.bounds_rule()

    def probability_outside(self, law):
        """P[X outside the domain] for a continuous law with ``cdf`` and ``sf`` (the ends have no mass)."""
        p = 0.0
        if self.lo > -math.inf:
            p += float(law.cdf(self.lo))
        if self.hi < math.inf:
            p += float(law.sf(self.hi))
        return min(max(p, 0.0), 1.0)


ANY = Domain()                                  # any finite number
POSITIVE = Domain(0.0, lo_open=True)            # > 0
NONNEG = Domain(0.0)                            # >= 0
POSITIVE_OR_INF = Domain(0.0, lo_open=True, finite=False)  # > 0, inf allowed (a burn until cut-off)
LATITUDE = Domain(-90.0, 90.0)
FPA_RELEASE = Domain(-90.0, 90.0)
FPA_TARGET = Domain(-90.0, 90.0, lo_open=True, hi_open=True)
SCALE_FACTOR = Domain(-1.0, lo_open=True)
AT_LEAST_ONE = Domain(1.0)
_any = lambda v: None  # noqa: E731  (non-numeric keys)

# key -> (types, required, default, check); check(value) returns an error text or None.  For numeric
# keys the check is a Domain: the same object checks sampled values (parameter_domain)
SECTIONS = {
    "environment": {
        "mu_m3_s2": (_NUM, False, 3.986004418e14, POSITIVE),
        "earth_radius_m": (_NUM, False, 6378137.0, POSITIVE),
        "g0_m_s2": (_NUM, False, 9.80665, POSITIVE),
        "atmosphere": (str, False, "us1976", lambda v: None if v in ("us1976", "none") else "must be 'us1976' or 'none'"),
        "density_scale": (_NUM, False, 1.0, NONNEG),
        "earth_rotation": (bool, False, False, _any),
        "latitude_deg": (_NUM, False, 42.3, LATITUDE),
        "longitude_deg": (_NUM, False, 29.5, ANY),
        "azimuth_deg": (_NUM, False, 90.0, ANY),
    },
    "vehicle": {
        "liftoff_mass_kg": (_NUM, True, None, POSITIVE),
        "payload_mass_kg": (_NUM, False, 0.0, NONNEG),
        "diameter_m": (_NUM, True, None, POSITIVE),
        "cd_mach": (list, True, None, None),
        "cd": (list, True, None, None),
        "cd_scale": (_NUM, False, 1.0, NONNEG),
        "stage": (list, True, None, None),
    },
    "stage": {
        "isp_s": (_NUM, True, None, POSITIVE),
        "mass_flow_kg_s": (_NUM, True, None, POSITIVE),
        "burn_time_s": (_NUM, False, math.inf, POSITIVE_OR_INF),
        "propellant_kg": (_NUM, True, None, POSITIVE),
        "jettison_mass_kg": (_NUM, False, 0.0, NONNEG),
        "coast_after_s": (_NUM, False, 0.0, NONNEG),
        "min_throttle": (_NUM, False, 0.0, NONNEG),
        "max_throttle": (_NUM, False, 1.0, POSITIVE),
    },
    "release": {
        "altitude_m": (_NUM, True, None, NONNEG),
        "x_m": (_NUM, False, 0.0, ANY),
        "z_m": (_NUM, False, 0.0, ANY),
        "speed_m_s": (_NUM, False, None, NONNEG),
        "flight_path_angle_deg": (_NUM, False, None, FPA_RELEASE),
        "heading_deg": (_NUM, False, None, ANY),
        "velocity_m_s": (dict, False, None, None),
        "drop_s": (_NUM, False, 0.0, NONNEG),
    },
    "target": {
        "altitude_m": (_NUM, True, None, POSITIVE),
        "speed_m_s": (_NUM, False, None, POSITIVE),
        "flight_path_angle_deg": (_NUM, False, 0.0, FPA_TARGET),
        "min_perigee_altitude_m": (_NUM, False, 100000.0, ANY),
    },
    "guidance": {
        "law": (str, False, "igm-thesis", lambda v: None if v in LAWS else f"must be one of {sorted(LAWS)}"),
        "steering": (str, False, "linear-angle",
                     lambda v: None if v in STEERINGS else f"must be one of {sorted(STEERINGS)}"),
        "update_period_s": (_NUM, False, 5.0, POSITIVE),
        "hold_time_to_go_s": (_NUM, False, 3.0, NONNEG),
        "cutoff_arm_time_to_go_s": (_NUM, False, 20.0, POSITIVE),
        "max_iterations": (int, False, 100, AT_LEAST_ONE),
        "tolerance_s": (_NUM, False, 1e-6, POSITIVE),
        "cutoff": (str, False, None, lambda v: None if v in CUTOFFS else f"must be one of {sorted(CUTOFFS)}"),
        "tau_blend_s": (_NUM, False, 10.0, NONNEG),
        "drop_position_constraints_s": (_NUM, False, 0.0, NONNEG),
        "knowledge": (dict, False, None, None),
        "e_guidance": (dict, False, None, None),
        "peg": (dict, False, None, None),
    },
    "peg": {
        "sensed_tau": (bool, False, False, _any),
        "downrange": (str, False, "transversality",
                      lambda v: None if v in PEG_DOWNRANGES else f"must be one of {sorted(PEG_DOWNRANGES)}"),
    },
    "e_guidance": {
        "coefficients": (list, False, list(EG_THESIS_COEFFICIENTS), None),
        "time_of_flight_s": ((str, int, float), False, FROM_IGM, None),
        "insertion_range_angle_deg": ((str, int, float), False, FROM_IGM, None),
        "update_period_s": (_NUM, False, 1.0, POSITIVE),
        "hold_time_to_go_s": (_NUM, False, 1.0, NONNEG),
        "clip_throttle": (bool, False, False, _any),
    },
    "knowledge": {
        "liftoff_mass_kg": (_NUM, False, None, POSITIVE),
        "stage": (list, False, None, None),
    },
    "knowledge_stage": {
        "isp_s": (_NUM, False, None, POSITIVE),
        "mass_flow_kg_s": (_NUM, False, None, POSITIVE),
        "burn_time_s": (_NUM, False, None, POSITIVE_OR_INF),
        "jettison_mass_kg": (_NUM, False, None, NONNEG),
        "coast_after_s": (_NUM, False, None, NONNEG),
    },
    "sensor": {
        "bias_m_s2": (dict, False, None, None),
        "scale_factor": (_NUM, False, 0.0, SCALE_FACTOR),
        "noise_m_s2": (_NUM, False, 0.0, NONNEG),
    },
    "simulation": {
        "step_s": (_NUM, False, 0.2, POSITIVE),
        "max_time_s": (_NUM, False, 1000.0, POSITIVE),
        "record_every": (int, False, 1, AT_LEAST_ONE),
    },
}
_PEG_DEFAULTS = {k: v[2] for k, v in SECTIONS["peg"].items()}  # [guidance.peg] of a scenario built without it
TOP = {"schema_version", "name", "description", "environment", "vehicle", "release", "target",
       "guidance", "sensor", "simulation", "navigation"}
REQUIRED_TOP = {"schema_version", "vehicle", "release", "target"}
XYZ = ("x", "y", "z")

#: parameters the guidance has knowledge of (stage fields appear as stage[N].field)
KNOWLEDGE_FIELDS = ("isp_s", "mass_flow_kg_s", "burn_time_s", "jettison_mass_kg", "coast_after_s")
#: whose parameter: the vehicle flown (``"truth"``) or the guidance's knowledge of it (``"guidance"``)
TARGETS = ("truth", "guidance")
#: a dataset column of the guidance's knowledge is this prefix + the parameter's path
KNOWLEDGE_COLUMN = "knowledge."


def column_of(path, target="truth"):
    """The dataset column of a parameter: its path (truth), or ``knowledge.`` + its path (guidance)."""
    return KNOWLEDGE_COLUMN + path if target == "guidance" else path


def target_of(inp):
    """Whose parameter a sampled input is, ``"truth"`` or ``"guidance"``.

    ``inp`` is an entry of a manifest's ``inputs`` (``column``, ``path``, and
    ``target`` unless the manifest predates it: then the column's prefix says).
    """
    return inp.get("target") or ("guidance" if inp["column"].startswith(KNOWLEDGE_COLUMN) else "truth")


def _type_name(t):
    if t is _NUM:
        return "a number"
    if t == (str, int, float):
        return f"a number or {FROM_IGM!r}"
    return {str: "a string", bool: "true or false", int: "an integer", list: "an array",
            dict: "a table"}[t]


def _check_section(file, prefix, table, spec):
    if not isinstance(table, dict):
        raise InputError(file, prefix, "must be a table")
    out = {}
    for key in table:
        if key not in spec:
            raise InputError(file, f"{prefix}.{key}", f"unknown key (allowed: {', '.join(sorted(spec))})")
    for key, (types, required, default, check) in spec.items():
        full = f"{prefix}.{key}"
        if key not in table:
            if required:
                raise InputError(file, full, "missing required key")
            out[key] = copy.deepcopy(default)
            continue
        v = table[key]
        ok = isinstance(v, types) and not (types is _NUM and isinstance(v, bool)) and not (
            types is int and isinstance(v, bool))
        if not ok:
            raise InputError(file, full, f"must be {_type_name(types)}, got {type(v).__name__} {v!r}")
        if types is _NUM:
            v = float(v)
        if check is not None:
            msg = check(v)
            if msg:
                raise InputError(file, full, f"{msg} (got {v!r})")
        out[key] = v
    return out


def _xyz(file, key, table, default=0.0, required=False):
    if table is None:
        return [default] * 3
    if not isinstance(table, dict):
        raise InputError(file, key, "must be a table {x = ..., y = ..., z = ...}")
    for k in table:
        if k not in XYZ:
            raise InputError(file, f"{key}.{k}", "unknown key (allowed: x, y, z)")
    out = []
    for k in XYZ:
        if k not in table:
            if required:
                raise InputError(file, f"{key}.{k}", "missing required key")
            out.append(default)
            continue
        v = table[k]
        if not isinstance(v, _NUM) or isinstance(v, bool) or ANY(float(v)):
            raise InputError(file, f"{key}.{k}", f"must be a finite number, got {v!r}")
        out.append(float(v))
    return out


class LinearRule:
    """A rule between parameters: ``sum(lhs) > sum(rhs)`` (``>=`` when not ``strict``).

    Checked by :func:`validate` on a scenario's values, by :class:`SampleCheck`
    on every run's sampled values (vectorised), and turned by :meth:`domain_for`
    into the bound it sets on one dispersion's value (the other parameters at
    their nominal) for the campaign loader's warning.
    """

    def __init__(self, key, lhs, rhs, strict, message):
        self.key, self.lhs, self.rhs, self.strict, self.message = key, tuple(lhs), tuple(rhs), strict, message

    def __reduce__(self):
        return (LinearRule, (self.key, self.lhs, self.rhs, self.strict, self.message))

    def sides(self, P):
        return sum(P[p] for p in self.lhs), sum(P[p] for p in self.rhs)

    def broken(self, P):
        a, b = self.sides(P)
        with np.errstate(invalid="ignore"):
            return ~(np.asarray(a) > b) if self.strict else ~(np.asarray(a) >= b)

    def text(self, P, row=0):
        """The rule broken, in words, with the values of ``row`` (sampled arrays) or the scalars."""
        return self.message(*(_pick(v, row) for v in self.sides(P)))

    def reads(self, paths):
        return any(p in self.lhs or p in self.rhs for p in paths)

    def domain_for(self, P, paths):
        """The :class:`Domain` of a value ``x`` given to every path of ``paths`` (the others as in ``P``)."""
        ka = sum(1 for p in self.lhs if p in paths)
        kb = sum(1 for p in self.rhs if p in paths)
        if ka == kb:
            return None
        a0 = sum(P[p] for p in self.lhs if p not in paths)
        b0 = sum(P[p] for p in self.rhs if p not in paths)
        c = (b0 - a0) / (ka - kb)  # a0 + ka x > b0 + kb x  <=>  x > c (ka > kb) or x < c (ka < kb)
        return Domain(c, lo_open=self.strict) if ka > kb else Domain(hi=c, hi_open=self.strict)


def _pick(v, row):
    v = np.asarray(v, dtype=np.float64)
    return float(v if v.ndim == 0 else v[row])


def _msg_liftoff(m0, prop):
    return f"must exceed the loaded propellant plus jettisoned masses ({prop:g} kg)"


def _msg_target(tgt, rel):
    return f"target altitude {tgt:g} m must be above the release altitude {rel:g} m"


def _msg_throttle(hi, lo):
    return f"must not exceed max_throttle ({hi:g}), got {lo:g}"


def cross_rules(n_stages):
    """The rules between parameters of a vehicle of ``n_stages`` stages (the loader's, in its order)."""
    st = range(1, n_stages + 1)
    rules = [LinearRule("vehicle.liftoff_mass_kg", ["vehicle.liftoff_mass_kg"],
                        [f"vehicle.stage[{s}].{k}" for s in st for k in ("propellant_kg", "jettison_mass_kg")],
                        True, _msg_liftoff),
             LinearRule("target.altitude_m", ["target.altitude_m"], ["release.altitude_m"], True, _msg_target)]
    rules += [LinearRule(f"vehicle.stage[{s}].min_throttle", [f"vehicle.stage[{s}].max_throttle"],
                         [f"vehicle.stage[{s}].min_throttle"], False, _msg_throttle) for s in st]
    return rules


def unit_of(path):
    """The unit of a parameter, read from its path's key name (``release.velocity_m_s.x`` -> m/s)."""
    key = path.rsplit(".", 2)
    leaf = path.split(".")[-1]
    if leaf in ("x", "y", "z", "xy", "xz", "yx", "yz", "zx", "zy") and len(key) > 1:
        leaf = path.split(".")[-2]
    for suffix, unit in (("_m_s_rt_h", "m/s/sqrt(h)"), ("_deg_rt_h", "deg/sqrt(h)"), ("_deg_h", "deg/h"),
                         ("_micro_g", "micro-g"), ("_ppm", "ppm"), ("_mrad", "mrad"),
                         ("_m3_s2", "m^3/s^2"), ("_m_s2", "m/s^2"), ("_kg_s", "kg/s"), ("_m_s", "m/s"),
                         ("_kg", "kg"), ("_deg", "deg"), ("_m2", "m^2"), ("_pa", "Pa"), ("_n", "N"), ("_m", "m"),
                         ("_s", "s")):
        if leaf.endswith(suffix):
            return unit
    return "-"


def parameter_problem(scenario, path, applies_to):
    """Why ``path`` cannot be dispersed for ``applies_to`` on ``scenario`` (either schema's), or None:
    the INS's parameters need ``navigation.model = "ins"`` and apply to the truth only; an unknown
    path lists the known ones."""
    model = scenario.navigation_model
    if navigation.is_path(path) and model != "ins":
        return (f"{path!r} is a parameter of the INS, and this scenario's navigation is "
                f"{model!r} (set navigation.model = \"ins\")")
    if navigation.is_path(path) and applies_to != "truth":
        return f"{path!r} is an error of the INS (truth): applies_to must be \"truth\""
    if applies_to in ("truth", "both") and path not in (known := scenario.parameters()):
        return f"unknown parameter path {path!r} for this scenario (known: {', '.join(known)})"
    if applies_to in ("guidance", "both") and path not in (known := scenario.knowledge()):
        return f"the guidance has no knowledge of {path!r} (it knows: {', '.join(known)})"
    return None


def parameter_domain(path, target="truth"):
    """The :class:`Domain` the scenario loader enforces on a dispersible parameter.

    ``target`` is ``"truth"`` or ``"guidance"`` (the guidance's knowledge, checked by
    ``[guidance.knowledge]``'s rules).  The same objects as in :data:`SECTIONS`.
    """
    if navigation.is_path(path):  # the INS's (mc.inputs.navigation): a 1-sigma figure, a fixed error, its gravity
        key = path.split(".")[1]
        return ANY if key == "fixed" else POSITIVE if key == "gravity_mu_m3_s2" else NONNEG
    m = _STAGE_RE.match(path)
    if m:
        sec, key = ("stage" if target != "guidance" else "knowledge_stage"), m.group(2)
    else:
        parts = path.split(".")
        if len(parts) == 3 and parts[2] in XYZ:
            return ANY  # release.velocity_m_s.x, sensor.bias_m_s2.y, ... (see _xyz)
        sec, key = parts[0], parts[1]
        if target == "guidance" and sec == "vehicle":
            sec = "knowledge"
    check = SECTIONS[sec][key][3]
    if not isinstance(check, Domain):  # pragma: no cover - every dispersible key is numeric
        raise KeyError(f"{path!r} has no numeric domain")
    return check


class SampleCheck:
    """Which sampled runs break the loader's rules (their inputs are impossible): they are not flown.

    Built once per campaign from the scenario and the manifest's ``inputs``
    (picklable: shipped to workers with the record builder); ``check(X)``
    returns ``{row: reason}`` for the rows of the ``(n, columns)`` sample
    matrix ``X`` whose values are outside a parameter's :class:`Domain` or break
    a rule between parameters (:func:`cross_rules`) -- the loader's own rules.
    """

    def __init__(self, scenario, inputs):
        self.columns = []  # (j, column, domain)
        truth_cols = {}
        for j, inp in enumerate(inputs):
            target = target_of(inp)
            self.columns.append((j, inp["column"], scenario.parameter(inp["path"], target).domain))
            if target != "guidance":
                truth_cols[inp["path"]] = j
        self.truth_cols = truth_cols
        self.rules = [r for r in scenario.rules() if r.reads(truth_cols)]
        self.nominal = scenario.parameters() if self.rules else {}

    def check(self, X):
        X = np.asarray(X, dtype=np.float64)
        why = {}
        for j, col, dom in self.columns:
            for i in np.flatnonzero(dom.outside(X[:, j])):
                why.setdefault(int(i), []).append(f"{col} = {float(X[i, j])!r} {dom.why(X[i, j])}")
        if self.rules:
            P = dict(self.nominal)
            for path, j in self.truth_cols.items():
                P[path] = X[:, j]
            for rule in self.rules:
                for i in np.flatnonzero(np.broadcast_to(rule.broken(P), (len(X),))):
                    if int(i) in why:
                        continue  # a value already outside its own domain says enough
                    why.setdefault(int(i), []).append(
                        f"{rule.key} = {_pick(P[rule.key], int(i))!r} {rule.text(P, int(i))}")
        return {i: "invalid input, not flown: " + "; ".join(w) for i, w in sorted(why.items())}


#: the scenarios of other schema versions: version -> (validate, scenario class) (register_schema)
_SCHEMAS: dict = {}


def register_schema(version, validate_fn, scenario_cls):
    """Make ``schema_version = version`` scenarios validate with ``validate_fn`` into ``scenario_cls``
    (the vehicle description of :mod:`mc.inputs.launcher`, version 2; version 1 is this module's)."""
    _SCHEMAS[version] = (validate_fn, scenario_cls)


def _schema(data):
    """The (validate, scenario class) of a parsed scenario's schema version (this module's for 1)."""
    sv = data.get("schema_version") if isinstance(data, dict) else None
    if isinstance(sv, int) and not isinstance(sv, bool) and sv in _SCHEMAS:
        return _SCHEMAS[sv]
    return _validate_v1, Scenario


def validate(data, file="<scenario>"):
    """Validate a parsed scenario (dict) of any schema version; return it with defaults filled in."""
    return _schema(data)[0](data, file)


def scenario_of(data, file="<scenario>", text=""):
    """The validated scenario object of a validated scenario (dict): its schema version's class."""
    return _schema(data)[1](data, file, text)


def _validate_v1(data, file="<scenario>"):
    """Validate a parsed scenario of schema version 1 (dict) and return it with defaults filled in."""
    if not isinstance(data, dict):
        raise InputError(file, "", "a scenario must be a TOML table")
    for key in data:
        if key not in TOP:
            raise InputError(file, key, f"unknown key (allowed: {', '.join(sorted(TOP))})")
    for key in sorted(REQUIRED_TOP):
        if key not in data:
            raise InputError(file, key, "missing required section" if key != "schema_version" else "missing required key")
    sv = data["schema_version"]
    if not isinstance(sv, int) or isinstance(sv, bool) or sv != SCHEMA_VERSION:
        versions = " or ".join(str(v) for v in sorted({SCHEMA_VERSION, *_SCHEMAS}))
        raise InputError(file, "schema_version", f"must be {versions}, got {sv!r}")
    out = {"schema_version": sv, "name": data.get("name", Path(str(file)).stem),
           "description": data.get("description", "")}
    for k in ("name", "description"):
        if not isinstance(out[k], str):
            raise InputError(file, k, "must be a string")
    for sec in ("environment", "vehicle", "release", "target", "guidance", "sensor", "simulation"):
        out[sec] = _check_section(file, sec, data.get(sec, {}), SECTIONS[sec])
    veh = out["vehicle"]
    # drag table
    for k in ("cd_mach", "cd"):
        arr = veh[k]
        if not all(isinstance(x, _NUM) and not isinstance(x, bool) for x in arr) or not arr:
            raise InputError(file, f"vehicle.{k}", "must be a non-empty array of numbers")
        veh[k] = [float(x) for x in arr]
    if len(veh["cd_mach"]) != len(veh["cd"]):
        raise InputError(file, "vehicle.cd", f"has {len(veh['cd'])} values but vehicle.cd_mach has {len(veh['cd_mach'])}")
    if len(veh["cd"]) > MAX_CD:
        raise InputError(file, "vehicle.cd", f"at most {MAX_CD} breakpoints")
    if any(b <= a for a, b in zip(veh["cd_mach"], veh["cd_mach"][1:])):
        raise InputError(file, "vehicle.cd_mach", "must be strictly increasing")
    if any(c < 0 for c in veh["cd"]) or veh["cd_mach"][0] < 0:
        raise InputError(file, "vehicle.cd", "values must be >= 0")
    stages = veh["stage"]
    if not (1 <= len(stages) <= MAX_STAGES):
        raise InputError(file, "vehicle.stage", f"needs 1 to {MAX_STAGES} [[vehicle.stage]] tables, got {len(stages)}")
    veh["stage"] = [_check_section(file, f"vehicle.stage[{n + 1}]", st, SECTIONS["stage"])
                    for n, st in enumerate(stages)]
    for n, st in enumerate(veh["stage"][:-1]):
        if not math.isfinite(st["burn_time_s"]) and not math.isfinite(st["propellant_kg"] / st["mass_flow_kg_s"]):
            raise InputError(file, f"vehicle.stage[{n + 1}].burn_time_s", "only the last stage may burn until cut-off")
    # release velocity: exactly one form
    rel = out["release"]
    polar = [rel[k] is not None for k in ("speed_m_s", "flight_path_angle_deg", "heading_deg")]
    if rel["velocity_m_s"] is not None and any(polar):
        raise InputError(file, "release.velocity_m_s", "give either velocity_m_s or speed_m_s/flight_path_angle_deg/heading_deg, not both")
    if rel["velocity_m_s"] is None:
        if not polar[0]:
            raise InputError(file, "release.speed_m_s", "missing required key (or give release.velocity_m_s)")
        rel["flight_path_angle_deg"] = rel["flight_path_angle_deg"] or 0.0
        rel["heading_deg"] = rel["heading_deg"] or 0.0
    else:
        rel["velocity_m_s"] = _xyz(file, "release.velocity_m_s", rel["velocity_m_s"], required=True)
    sen = out["sensor"]
    sen["bias_m_s2"] = _xyz(file, "sensor.bias_m_s2", sen["bias_m_s2"])
    out["navigation"] = navigation.validate(file, data.get("navigation"), out["environment"]["mu_m3_s2"])
    navigation.check_sensor(file, out["navigation"], sen)
    # guidance knowledge overrides
    g = out["guidance"]
    kn = g["knowledge"] or {}
    kn = _check_section(file, "guidance.knowledge", kn, SECTIONS["knowledge"])
    kst = kn["stage"] or []
    if len(kst) > len(veh["stage"]):
        raise InputError(file, "guidance.knowledge.stage", f"has {len(kst)} stages, the vehicle {len(veh['stage'])}")
    kn["stage"] = [_check_section(file, f"guidance.knowledge.stage[{n + 1}]", st, SECTIONS["knowledge_stage"])
                   for n, st in enumerate(kst)]
    g["knowledge"] = kn
    g["e_guidance"] = _e_guidance(file, g["e_guidance"], g["law"], veh["stage"])
    g["peg"] = _check_section(file, "guidance.peg", g["peg"] or {}, SECTIONS["peg"])
    P = Scenario(out).parameters()
    for rule in cross_rules(len(veh["stage"])):
        if rule.broken(P):
            raise InputError(file, rule.key, rule.text(P))
    limits.check_flight(file, out)  # the step and the guidance cycle against the flight (mc.inputs.limits)
    return out


def _e_guidance(file, table, law, stages):
    """Validate ``[guidance.e_guidance]`` (defaults filled in)."""
    eg = _check_section(file, "guidance.e_guidance", table or {}, SECTIONS["e_guidance"])
    key = "guidance.e_guidance.coefficients"
    c = eg["coefficients"]
    if (len(c) != 3 or not all(isinstance(x, _NUM) and not isinstance(x, bool) and math.isfinite(float(x)) for x in c)):
        raise InputError(file, key, f"must be an array of three finite numbers [a0, a1, a2], got {c!r}")
    eg["coefficients"] = [float(x) for x in c]
    if not any(eg["coefficients"]):
        raise InputError(file, key, "must not be all zero (y1 = 0 has no solution)")
    for k, check in (("time_of_flight_s", POSITIVE), ("insertion_range_angle_deg", ANY)):
        v = eg[k]
        if isinstance(v, bool):
            raise InputError(file, f"guidance.e_guidance.{k}", f"must be a number or {FROM_IGM!r}, got {v!r}")
        if isinstance(v, str):
            if v != FROM_IGM:
                raise InputError(file, f"guidance.e_guidance.{k}", f"must be a number or {FROM_IGM!r}, got {v!r}")
            continue
        v = float(v)
        msg = "must be a finite number" if not math.isfinite(v) else check(v)
        if msg:
            raise InputError(file, f"guidance.e_guidance.{k}", f"{msg} (got {v!r})")
        eg[k] = v
    if law == "e-guidance":
        for n, st in enumerate(stages[:-1], start=1):
            if not math.isfinite(st["burn_time_s"]):
                raise InputError(file, f"vehicle.stage[{n}].burn_time_s",
                                 "E guidance needs a burn timer on every stage but the last "
                                 "(a throttled stage's burnout time is otherwise unknown)")
    return eg


#: one segment of a dotted override key: a name, optionally indexed (``stage[1]``)
OVERRIDE_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


def check_overrides(file, ov):
    """Check the form of an ``[overrides]`` table: quoted dotted scenario keys (``None``: no overrides).

    Returns a copy of the table (``{}`` for ``None``).  Only the keys' form is
    checked here (every segment a name, optionally indexed ``[N]``, at least two
    segments): whether a key exists and its value is right is the scenario's
    validation, with the overrides applied (:func:`campaign_scenario`).  Errors
    name ``file``, the file that gave the table.
    """
    if ov is None:
        return {}
    if not isinstance(ov, dict):
        raise InputError(file, "overrides", "must be a table of quoted dotted scenario keys, "
                                            "e.g. \"guidance.law\" = \"igm-flight\"")
    for k, v in ov.items():
        segs = k.split(".")
        if len(segs) < 2 or not all(OVERRIDE_SEGMENT.match(x) for x in segs):
            hint = (f" (write the dotted key in quotes: \"{k}.KEY\" = ...)" if isinstance(v, dict) else "")
            raise InputError(file, f"overrides.{k}" if "." not in k else f'overrides."{k}"',
                             "must be a quoted dotted scenario key such as \"guidance.law\" or "
                             "\"vehicle.stage[2].propellant_kg\"" + hint)
    return dict(ov)


def apply_overrides(data, overrides, file="<campaign>"):
    """A copy of a parsed scenario (dict) with dotted-key overrides set: ``"guidance.law"``,
    ``"vehicle.stage[2].propellant_kg"`` (a campaign's ``[overrides]``, their form checked by
    :func:`check_overrides`).  A key that does not fit the scenario's tables raises
    :class:`InputError` naming ``file`` and ``overrides."KEY"``; the values are not checked here."""
    data = copy.deepcopy(data)
    for key, value in overrides.items():
        where = f'overrides."{key}"'
        node = data
        segs = key.split(".")
        for n, seg in enumerate(segs):
            name, idx = OVERRIDE_SEGMENT.match(seg).groups()
            last = n == len(segs) - 1
            done = ".".join(segs[:n]) or "the scenario"
            if not isinstance(node, dict):
                raise InputError(file, where, f"{done} is not a table, so it has no key {seg!r}")
            if idx is not None:
                lst = node.get(name)
                i = int(idx)
                if not isinstance(lst, list):
                    raise InputError(file, where, f"the scenario has no array of tables {'.'.join(segs[:n] + [name])!r}")
                if not 1 <= i <= len(lst):
                    raise InputError(file, where, f"index {i} is not in 1 .. {len(lst)} (counted from 1)")
                if last:
                    lst[i - 1] = copy.deepcopy(value)
                else:
                    node = lst[i - 1]
                continue
            if last:
                node[name] = copy.deepcopy(value)
            else:
                if name not in node:
                    node[name] = {}
                node = node[name]
    return data


def load_scenario(path, overrides=None):
    """Read and validate a scenario TOML file; return a :class:`Scenario`.

    ``overrides``: dotted scenario keys set on the file's contents before validation, as a
    campaign's ``[overrides]`` table (:func:`apply_overrides`); an error names the file.
    """
    path = Path(path)
    text, data = limits.read_toml(path)  # a regular UTF-8 file, bounded in size and nesting
    return Scenario.from_data(data, str(path), text, overrides, str(path))


def campaign_scenario(raw, file, text, overrides, overrides_file):
    """The validated scenario of a campaign: a parsed scenario with the campaign's overrides set.

    Parameters
    ----------
    raw : dict
        The scenario's parsed TOML (a scenario file's, or a campaign's inline ``[scenario]``).
    file, text : str
        Where the scenario came from, and its text ("" for an inline one).
    overrides : dict
        The campaign's ``[overrides]``, their form checked (:func:`check_overrides`).
    overrides_file : str
        The campaign file, which the overrides' errors name.

    Returns
    -------
    Scenario

    Raises
    ------
    InputError
        The scenario alone is validated first: its own errors name ``file`` and the
        scenario key.  Then with the overrides set: an error they cause names
        ``overrides_file`` and the override to blame (``overrides."KEY"``), or
        ``overrides`` with the scenario key in the message when none of them is
        that key or holds it (a rule between keys, such as the liftoff mass).
    """
    base = validate(raw, file)
    if not overrides:
        return scenario_of(base, file, text)
    data = apply_overrides(raw, overrides, overrides_file)
    try:
        return scenario_of(validate(data, file), file, text)
    except InputError as e:
        k = e.key or ""
        hit = [o for o in overrides if o == k or o.startswith(k + ".") or k.startswith(o + ".")
               or k.startswith(o + "[")] if k else []
        if hit:
            raise InputError(overrides_file, f'overrides."{hit[0]}"', e.message) from None
        raise InputError(overrides_file, "overrides", f"{k or 'the scenario'}: {e.message}") from None


_STAGE_RE = re.compile(r"^vehicle\.stage\[(\d+)\]\.(\w+)$")


@dataclass(frozen=True)
class Parameter:
    """One dispersible parameter of a validated scenario (:meth:`Scenario.parameter`)."""

    path: str  # its path, e.g. "vehicle.stage[1].isp_s"
    target: str  # "truth" (the vehicle flown) or "guidance" (the guidance's knowledge of it)
    nominal: float  # its value in the scenario (NaN: target.speed_m_s left to the circular speed)
    domain: Domain  # the rule the loader enforces on its key (the object of SECTIONS)
    unit: str  # read from its key's name (unit_of)
    column: str  # its dataset column (column_of): the path, or "knowledge." + the path


class Scenario:
    """A validated scenario, the questions a campaign asks about its parameters, and its run records.

    Attributes
    ----------
    data : dict
        The validated scenario with defaults filled in.
    file : str
        Where it came from (used in error messages).
    text : str
        The file's text (stored in campaign manifests).
    """

    def __init__(self, data, file="<scenario>", text="", *, e_guidance_target=None):
        self.data = data
        self.file = file
        self.text = text
        self._e_guidance_target = e_guidance_target  # (tf, Gamma) resolved by for_flight, or None

    @classmethod
    def from_data(cls, data, file="<scenario>", text="", overrides=None, overrides_file="<campaign>"):
        """Validate a parsed scenario (dict), with ``overrides`` set first, into a :class:`Scenario`.

        An override that does not fit the scenario's tables names ``overrides_file``
        (:func:`apply_overrides`); every other error names ``file`` and the scenario key.
        """
        if overrides:
            data = apply_overrides(data, overrides, overrides_file)
        valid = validate(data, file)
        return scenario_of(valid, file, text)

    @property
    def name(self):
        return self.data["name"]

    @property
    def law(self):
        """The guidance law flown (``guidance.law``)."""
        return self.data["guidance"]["law"]

    @property
    def navigation_model(self):
        """``"perfect"`` or ``"ins"`` (``navigation.model``)."""
        return self.data["navigation"]["model"]

    def ins_groups(self):
        """The error-budget groups of the INS's own draws, ``{group: [1-sigma keys]}`` (empty unless an INS)."""
        return navigation.ins_groups(self.data["navigation"])

    # ---- the questions a campaign asks about the parameters --------------------------
    def paths(self, target="truth"):
        """The dispersible parameter paths of ``target`` (``"truth"`` or ``"guidance"``), in record order."""
        return list(self.parameters() if target == "truth" else self.knowledge())

    def parameter(self, path, target="truth"):
        """The :class:`Parameter` at ``path`` for ``target``.

        Raises
        ------
        KeyError
            If the scenario has no such parameter for ``target``
            (:meth:`parameter_problem` says why, in words).
        """
        table = self.parameters() if target == "truth" else self.knowledge()
        if target not in TARGETS or path not in table:
            raise KeyError(f"{path!r} is not a {target} parameter of this scenario")
        return Parameter(path, target, table[path], parameter_domain(path, target), unit_of(path),
                         column_of(path, target))

    def parameter_problem(self, path, applies_to):
        """Why ``path`` cannot be dispersed for ``applies_to`` (``"truth"``, ``"guidance"`` or ``"both"``).

        Returns
        -------
        str or None
            The reason in words (the INS's parameters need ``navigation.model =
            "ins"`` and apply to the truth only; the accelerometer of ``[sensor]`` is
            not dispersible with an INS; an unknown path lists the known ones), or
            None if every :meth:`parameter` that ``applies_to`` names exists.
        """
        if path.startswith("sensor.") and self.navigation_model == "ins":
            return (f"{path!r}: with navigation.model = \"ins\" the accelerometer is the "
                    "INS's; disperse its navigation.* parameters instead")
        return parameter_problem(self, path, applies_to)

    def rules(self):
        """The rules between this scenario's truth parameters (:func:`cross_rules`, the loader's order)."""
        return cross_rules(len(self.data["vehicle"]["stage"]))

    def rule_bounds(self, paths):
        """The bounds the rules between parameters set on one value given to every truth path of ``paths``.

        Returns
        -------
        list of (LinearRule, Domain)
            For each rule (in :meth:`rules` order) that reads ``paths`` and bounds
            their common value, the :class:`Domain` of that value with the other
            parameters at their nominal (:meth:`LinearRule.domain_for`).
        """
        paths = list(paths)
        if not paths:
            return []
        P = self.parameters()
        out = []
        for rule in self.rules():
            dom = rule.domain_for(P, paths) if rule.reads(paths) else None
            if dom is not None:
                out.append((rule, dom))
        return out

    def sample_check(self, inputs):
        """The :class:`SampleCheck` of sampled ``inputs`` (a manifest's ``inputs``) against this scenario."""
        return SampleCheck(self, inputs)

    def for_flight(self):
        """A copy that builds the same records and needs nothing more to: no text, and E guidance's
        target resolved here, once (``"from IGM"`` flies its reference now, not in every worker)."""
        target = self.e_guidance_target() if self.law == "e-guidance" else None
        return Scenario(self.data, self.file, "", e_guidance_target=target)

    # ---- parameters -----------------------------------------------------------
    def parameters(self):
        """Ordered dict of every dispersible truth parameter (path -> nominal value)."""
        d = self.data
        p = {}
        v = d["vehicle"]
        p["vehicle.liftoff_mass_kg"] = v["liftoff_mass_kg"]
        p["vehicle.diameter_m"] = v["diameter_m"]
        p["vehicle.cd_scale"] = v["cd_scale"]
        for n, st in enumerate(v["stage"], start=1):
            for k in SECTIONS["stage"]:
                p[f"vehicle.stage[{n}].{k}"] = st[k]
        p["environment.density_scale"] = d["environment"]["density_scale"]
        r = d["release"]
        for k in ("altitude_m", "x_m", "z_m", "drop_s"):
            p[f"release.{k}"] = r[k]
        if r["velocity_m_s"] is not None:
            for c, val in zip(XYZ, r["velocity_m_s"]):
                p[f"release.velocity_m_s.{c}"] = val
        else:
            for k in ("speed_m_s", "flight_path_angle_deg", "heading_deg"):
                p[f"release.{k}"] = r[k]
        t = d["target"]
        p["target.altitude_m"] = t["altitude_m"]
        p["target.speed_m_s"] = t["speed_m_s"] if t["speed_m_s"] is not None else math.nan
        p["target.flight_path_angle_deg"] = t["flight_path_angle_deg"]
        s = d["sensor"]
        for c, val in zip(XYZ, s["bias_m_s2"]):
            p[f"sensor.bias_m_s2.{c}"] = val
        p["sensor.scale_factor"] = s["scale_factor"]
        p["sensor.noise_m_s2"] = s["noise_m_s2"]
        p.update(navigation.parameters(d["navigation"]))
        return p

    def knowledge(self):
        """Ordered dict of the guidance's knowledge (path -> nominal value).

        Defaults to the true vehicle's nominal values; ``[guidance.knowledge]``
        overrides them.
        """
        v = self.data["vehicle"]
        kn = self.data["guidance"]["knowledge"]
        p = {"vehicle.liftoff_mass_kg": kn["liftoff_mass_kg"] if kn["liftoff_mass_kg"] is not None
             else v["liftoff_mass_kg"]}
        for n, st in enumerate(v["stage"], start=1):
            over = kn["stage"][n - 1] if n - 1 < len(kn["stage"]) else {}
            for k in KNOWLEDGE_FIELDS:
                val = over.get(k)
                p[f"vehicle.stage[{n}].{k}"] = val if val is not None else st[k]
        return p

    # ---- E guidance -------------------------------------------------------------------
    def e_guidance_target(self):
        """E guidance's final time from ignition (s) and insertion range angle Gamma (rad).

        Either is the scenario's number or, for ``"from IGM"``, taken from this
        scenario's nominal flown with ``igm-thesis`` (its time of flight, and
        the range angle of its insertion point): :func:`igm_reference`.  A scenario
        made by :meth:`for_flight` returns the target it resolved.
        """
        if self._e_guidance_target is not None:
            return self._e_guidance_target
        eg = self.data["guidance"]["e_guidance"]
        tf = eg["time_of_flight_s"]
        gam = eg["insertion_range_angle_deg"]
        if tf == FROM_IGM or gam == FROM_IGM:
            ref = igm_reference(self)
            if tf == FROM_IGM:
                tf = ref.time_of_flight
            gam = ref.range_angle if gam == FROM_IGM else math.radians(gam)
        else:
            gam = math.radians(gam)
        return float(tf), float(gam)

    # ---- records -------------------------------------------------------------------
    def records(self, n=1, truth=None, knowledge=None, seeds=None):
        """Build ``n`` run records.

        Parameters
        ----------
        n : int
            Number of runs.
        truth, knowledge : dict of path -> array (n,), optional
            Values replacing the nominal truth / guidance-knowledge parameters
            (others keep their nominal values).
        seeds : array of int (n,), optional
            Per-run seeds of the sensor noise (default 0).

        Returns
        -------
        ndarray of :data:`core.params.RUN_DTYPE`
        """
        P = {k: np.full(n, v, dtype=float) for k, v in self.parameters().items()}
        K = {k: np.full(n, v, dtype=float) for k, v in self.knowledge().items()}
        for src, dst, what in ((truth, P, "truth"), (knowledge, K, "guidance knowledge")):
            for k, arr in (src or {}).items():
                if k not in dst:
                    raise KeyError(f"{k!r} is not a {what} parameter of this scenario")
                dst[k] = np.broadcast_to(np.asarray(arr, dtype=float), (n,)).copy()
        d = self.data
        env = d["environment"]
        veh = d["vehicle"]
        nst = len(veh["stage"])
        R = np.zeros(n, dtype=RUN_DTYPE)
        R["m0"] = P["vehicle.liftoff_mass_kg"]
        R["n_stages"] = nst
        R["g_m0"] = K["vehicle.liftoff_mass_kg"]
        R["g_n_stages"] = nst
        fields = {"isp_s": ("st_isp", "g_isp"), "mass_flow_kg_s": ("st_mdot", "g_mdot"),
                  "burn_time_s": ("st_burn", "g_burn"), "propellant_kg": ("st_prop", None),
                  "jettison_mass_kg": ("st_jett", "g_jett"), "coast_after_s": ("st_coast", "g_coast"),
                  "min_throttle": ("st_thr_min", None), "max_throttle": ("st_thr_max", None)}
        for s in range(nst):
            for k, (tf, gf) in fields.items():
                R[tf][:, s] = P[f"vehicle.stage[{s + 1}].{k}"]
                if gf:
                    R[gf][:, s] = K[f"vehicle.stage[{s + 1}].{k}"]
        R["area"] = math.pi * 0.25 * P["vehicle.diameter_m"] ** 2
        ncd = len(veh["cd"])
        R["n_cd"] = ncd
        R["cd_mach"][:, :ncd] = veh["cd_mach"]
        R["cd_val"][:, :ncd] = veh["cd"]
        R["cd_scale"] = P["vehicle.cd_scale"]
        re_ = env["earth_radius_m"]
        R["mu"] = env["mu_m3_s2"]
        R["re"] = re_
        R["g0"] = env["g0_m_s2"]
        R["atmo_on"] = 1 if env["atmosphere"] == "us1976" else 0
        R["rho_scale"] = P["environment.density_scale"]
        lat = math.radians(env["latitude_deg"])
        lon = math.radians(env["longitude_deg"])
        az = math.radians(env["azimuth_deg"])
        R["lat"] = lat
        R["lon"] = lon
        R["azimuth"] = az
        ax = _axes_eci(lat, lon, az)
        w = EARTH_OMEGA * ax[:, 2]  # (0, 0, Omega) in ECI resolved on the xyz axes
        rot = bool(env["earth_rotation"])
        R["rot_on"] = 1 if rot else 0
        R["omega"] = w if rot else 0.0
        # release state
        rel = d["release"]
        R["r0"][:, 0] = P["release.x_m"]
        R["r0"][:, 1] = re_ + P["release.altitude_m"]
        R["r0"][:, 2] = P["release.z_m"]
        if rel["velocity_m_s"] is not None:
            vel = np.stack([P[f"release.velocity_m_s.{c}"] for c in XYZ], axis=1)
        else:
            V = P["release.speed_m_s"]
            fpa = np.radians(P["release.flight_path_angle_deg"])
            hdg = np.radians(P["release.heading_deg"])
            vel = np.stack([V * np.cos(fpa) * np.cos(hdg), V * np.sin(fpa),
                            V * np.cos(fpa) * np.sin(hdg)], axis=1)
        if rot:
            # release velocity is given relative to the Earth (the carrier's); add omega x r
            r0 = R["r0"]
            vel = vel + np.cross(np.broadcast_to(w, r0.shape), r0)
        R["v0"] = vel
        R["drop"] = P["release.drop_s"]
        tr = re_ + P["target.altitude_m"]
        R["tgt_r"] = tr
        tv = P["target.speed_m_s"]
        R["tgt_v"] = np.where(np.isnan(tv), np.sqrt(env["mu_m3_s2"] / tr), tv)
        R["tgt_fpa"] = np.radians(P["target.flight_path_angle_deg"])
        R["min_perigee"] = d["target"]["min_perigee_altitude_m"]
        g = d["guidance"]
        R["law"] = LAWS[g["law"]]
        R["steering"] = STEERINGS[g["steering"]]
        cut = g["cutoff"] or ("predicted" if g["law"] == "igm-flight" else "minimum")
        R["cut_mode"] = CUTOFFS[cut]
        R["upd"] = g["update_period_s"]
        R["hold"] = g["hold_time_to_go_s"]
        R["arm"] = g["cutoff_arm_time_to_go_s"]
        R["maxit"] = g["max_iterations"]
        R["tol"] = g["tolerance_s"]
        R["blend"] = g["tau_blend_s"]
        R["kdrop"] = g["drop_position_constraints_s"]
        R["acc_bias"] = np.stack([P[f"sensor.bias_m_s2.{c}"] for c in XYZ], axis=1)
        R["acc_scale"] = P["sensor.scale_factor"]
        R["acc_noise"] = P["sensor.noise_m_s2"]
        peg = g.get("peg") or _PEG_DEFAULTS
        R["peg_sense_tau"] = 1 if peg["sensed_tau"] else 0
        R["peg_downrange"] = PEG_DOWNRANGES[peg["downrange"]]
        if g["law"] == "e-guidance":
            eg = g["e_guidance"]
            tf, gam = self.e_guidance_target()
            R["eg_coef"] = eg["coefficients"]
            R["eg_tf"] = tf
            R["eg_gamma"] = gam
            R["eg_clip"] = 1 if eg["clip_throttle"] else 0
            R["upd"] = eg["update_period_s"]
            R["hold"] = eg["hold_time_to_go_s"]
        R["seed"] = 0 if seeds is None else np.asarray(seeds, dtype=np.int64)
        navigation.fill_records(R, d["navigation"], P, seeded=seeds is not None)
        sim = d["simulation"]
        R["dt"] = sim["step_s"]
        R["tmax"] = sim["max_time_s"]
        R["rec_every"] = sim["record_every"]
        return R


def _axes_eci(lat, lon, az):
    from core.models.frames import axes_eci

    return axes_eci(lat, lon, az)


def load_record_kernels():
    """Load (or compile) the kernel that :meth:`Scenario.records` calls (:func:`core.frames.axes_eci`),
    so that a worker's first records pay no load."""
    _axes_eci(0.7, 0.5, 1.5)


# ---- the IGM reference flight of E guidance's "from IGM" ------------------------------------------
_IGM_CACHE: dict = {}


@dataclass(frozen=True)
class IGMReference:
    """The scenario flown with ``igm-thesis`` (see :func:`igm_reference`)."""

    time_of_flight: float  # s from ignition to cut-off
    range_angle: float  # rad, Gamma of the insertion point: atan2(x, y) of the final position
    outputs: dict  # the run's outputs (mc.dataset.outputs_dict)


def with_guidance(scenario, law, e_guidance=None):
    """A copy of a validated scenario with another law and E-guidance settings (validated)."""
    data = copy.deepcopy(scenario.data)
    g = data["guidance"]
    g["law"] = law
    g["e_guidance"] = _e_guidance(scenario.file, {**g["e_guidance"], **(e_guidance or {})}, law,
                                  data["vehicle"]["stage"])
    return Scenario(data, scenario.file, scenario.text)


def igm_reference(scenario):
    """Fly the scenario's nominal with ``igm-thesis`` (its other ``[guidance]`` keys as given).

    Memoised per scenario content (the flight is deterministic).

    Returns
    -------
    IGMReference

    Raises
    ------
    InputError
        If that flight does not end ``ok``: ``"from IGM"`` has nothing to take.
    """
    from core.flight import simulate_batch

    from ..dataset import outputs_dict

    d = copy.deepcopy(scenario.data)
    d["guidance"]["e_guidance"] = None
    key = json.dumps(d, sort_keys=True, default=str)
    hit = _IGM_CACHE.get(key)
    if hit is not None:
        return hit
    ref = with_guidance(scenario, law="igm-thesis")
    row = simulate_batch(ref.records(1))[0]
    out = outputs_dict(row)
    if out["status"] != "ok":
        raise InputError(scenario.file, "guidance.e_guidance.time_of_flight_s",
                         f"'from IGM': this scenario flown with igm-thesis ends {out['status']!r} "
                         f"({out['reason']}); give time_of_flight_s and insertion_range_angle_deg as numbers")
    res = IGMReference(float(row["time_of_flight"]), float(math.atan2(row["rx"], row["ry"])), out)
    if len(_IGM_CACHE) > 64:
        _IGM_CACHE.clear()
    _IGM_CACHE[key] = res
    return res
