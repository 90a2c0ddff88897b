"""The ``[navigation]`` section of a scenario: the INS the guidance flies on (validation, parameters, records).

::

    [navigation]
    model = "ins"                  # "perfect" (default: the guidance knows the true state) | "ins"
    grade = "tactical"             # optional: the 1-sigma figures of [navigation.grades.tactical]
    draw = true                    # draw the INS's random errors from each run's seed (default true;
                                   # false: the fixed errors alone; or an array of the 1-sigma keys to draw)
    group = "navigation"           # error-budget group of those draws (mc budget; default "navigation"),
                                   # or a table by 1-sigma key, e.g. { gyro_bias_deg_h = "gyro",
                                   # default = "navigation" }
    gravity_mu_m3_s2 = 3.986004418e14  # the INS's gravity model (default: environment.mu_m3_s2)
    # 1-sigma figures per axis (>= 0); given here they override the grade's
    alignment_tilt_mrad = 0.3      # transfer alignment: about the horizontal x and z axes at release
    alignment_heading_mrad = 2.0   #                     about the vertical y axis
    handover_position_m = 7.5      # hand-over state from the carrier (per axis)
    handover_velocity_m_s = 0.075

    [navigation.fixed]             # fixed errors of this INS, added to the draws (default 0)
    accel_bias_micro_g = { x = 50.0, y = 0.0, z = 0.0 }

    [navigation.grades.tactical]   # presets: data, any of the 1-sigma keys
    gyro_bias_deg_h = 5.0
    ...

The 1-sigma keys (:data:`SIGMA_KEYS`) and the fixed errors (:data:`FIXED_KEYS`) are
in datasheet units named in the key; the records hold them in SI (the layout of
:mod:`core.nav`).  A run of a campaign draws each error component as
``fixed + sigma n`` with ``n`` a standard normal of its own counter of the run's
seed (:func:`core.nav.constant_errors`), and its noise processes likewise; a
scenario flown alone (``mc simulate``, the nominal of a campaign) draws nothing.

Dispersible parameters (paths): ``navigation.<sigma key>``,
``navigation.fixed.<key>.<component>`` and ``navigation.gravity_mu_m3_s2``
(with ``model = "ins"`` only).  With an INS the accelerometer is the INS's: the
``[sensor]`` model (which only fed flight IGM's tau with perfect navigation)
must then be left at zero.
"""
from __future__ import annotations

import math
import re

import numpy as np

from ..errors import InputError

MODELS = ("perfect", "ins")
G_STD = 9.80665  # m/s^2: the g of micro-g
_DEG = math.pi / 180.0

#: 1-sigma key -> (index in the record's nav_sigma, factor to SI, SI unit, description)
SIGMA_KEYS = {
    "alignment_tilt_mrad": (0, 1e-3, "rad", "alignment error at release about the horizontal x and z axes"),
    "alignment_heading_mrad": (1, 1e-3, "rad", "alignment error at release about the vertical y axis"),
    "gyro_bias_deg_h": (2, _DEG / 3600.0, "rad/s", "gyro bias (drift of the attitude error), per axis"),
    "angle_random_walk_deg_rt_h": (3, _DEG / 60.0, "rad/sqrt(s)", "gyro angle random walk"),
    "accel_bias_micro_g": (4, 1e-6 * G_STD, "m/s^2", "accelerometer bias, per axis"),
    "accel_scale_factor_ppm": (5, 1e-6, "-", "accelerometer scale-factor error, per axis"),
    "accel_misalignment_mrad": (6, 1e-3, "rad", "accelerometer misalignment, per off-diagonal term"),
    "velocity_random_walk_m_s_rt_h": (7, 1.0 / 60.0, "m/s/sqrt(s)", "accelerometer white noise (velocity random walk)"),
    "handover_position_m": (8, 1.0, "m", "hand-over position error from the carrier, per axis"),
    "handover_velocity_m_s": (9, 1.0, "m/s", "hand-over velocity error from the carrier, per axis"),
}
XYZ = ("x", "y", "z")
MIS = ("xy", "xz", "yx", "yz", "zx", "zy")  # A[i][j]: axis j's specific force sensed on axis i
#: fixed-error key -> (offset in the record's nav_fixed, components, factor to SI)
FIXED_KEYS = {
    "alignment_mrad": (0, XYZ, 1e-3),
    "gyro_bias_deg_h": (3, XYZ, _DEG / 3600.0),
    "accel_bias_micro_g": (6, XYZ, 1e-6 * G_STD),
    "accel_scale_factor_ppm": (9, XYZ, 1e-6),
    "accel_misalignment_mrad": (12, MIS, 1e-3),
    "handover_position_m": (18, XYZ, 1.0),
    "handover_velocity_m_s": (21, XYZ, 1.0),
}
TOP_KEYS = ("model", "grade", "draw", "group", "gravity_mu_m3_s2", "fixed", "grades") + tuple(SIGMA_KEYS)
_GROUP_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


def _num(file, key, v, low=None):
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(float(v)):
        raise InputError(file, key, f"must be a finite number, got {v!r}")
    v = float(v)
    if low == "nonneg" and v < 0:
        raise InputError(file, key, f"is a 1-sigma figure: must be >= 0 (got {v!r})")
    if low == "pos" and v <= 0:
        raise InputError(file, key, f"must be > 0 (got {v!r})")
    return v


def _sigmas(file, prefix, table):
    if not isinstance(table, dict):
        raise InputError(file, prefix, "must be a table of 1-sigma figures")
    out = {}
    for k, v in table.items():
        if k not in SIGMA_KEYS:
            raise InputError(file, f"{prefix}.{k}", f"unknown key (allowed: {', '.join(SIGMA_KEYS)})")
        out[k] = _num(file, f"{prefix}.{k}", v, "nonneg")
    return out


def validate(file, table, mu_env):
    """Validate ``[navigation]`` (``None``: absent) and return it with defaults and the grade filled in.

    The result holds ``model``, ``grade``, ``draw``, ``group``, ``gravity_mu_m3_s2``,
    ``sigma`` (every 1-sigma key: the grade's, overridden by the section's own),
    ``fixed`` (every fixed key: a dict of components) and ``grades``.
    """
    table = {} if table is None else table
    if not isinstance(table, dict):
        raise InputError(file, "navigation", "must be a table")
    for k in table:
        if k not in TOP_KEYS:
            raise InputError(file, f"navigation.{k}", f"unknown key (allowed: {', '.join(TOP_KEYS)})")
    model = table.get("model", "perfect")
    if model not in MODELS:
        raise InputError(file, "navigation.model", f"must be one of {', '.join(map(repr, MODELS))} (got {model!r})")
    grades_t = table.get("grades", {})
    if not isinstance(grades_t, dict) or not all(isinstance(g, dict) for g in grades_t.values()):
        raise InputError(file, "navigation.grades", "must hold tables [navigation.grades.NAME] of 1-sigma figures")
    grades = {name: _sigmas(file, f"navigation.grades.{name}", g) for name, g in grades_t.items()}
    grade = table.get("grade")
    sigma = {k: 0.0 for k in SIGMA_KEYS}
    if grade is not None:
        if not isinstance(grade, str):
            raise InputError(file, "navigation.grade", f"must be the name of a preset (a string), got {grade!r}")
        if grade not in grades:
            known = (f"this scenario's presets: {', '.join(sorted(grades))}" if grades
                     else "this scenario defines no [navigation.grades.NAME] tables")
            raise InputError(file, "navigation.grade", f"unknown preset {grade!r} ({known})")
        sigma.update(grades[grade])
    sigma.update(_sigmas(file, "navigation", {k: table[k] for k in SIGMA_KEYS if k in table}))
    draw = table.get("draw", True)
    if isinstance(draw, bool):
        draw = list(SIGMA_KEYS) if draw else []
    elif isinstance(draw, list) and all(isinstance(k, str) for k in draw):
        for k in draw:
            if k not in SIGMA_KEYS:
                raise InputError(file, "navigation.draw", f"{k!r} is not a 1-sigma key (allowed: {', '.join(SIGMA_KEYS)})")
        draw = [k for k in SIGMA_KEYS if k in draw]
    else:
        raise InputError(file, "navigation.draw", f"must be true, false or an array of 1-sigma keys, got {draw!r}")
    group = table.get("group", "navigation")
    groups_of = {}
    if isinstance(group, dict):
        default = "navigation"
        for k, g in group.items():
            if k not in SIGMA_KEYS and k != "default":
                raise InputError(file, f"navigation.group.{k}", f"unknown key (allowed: default, {', '.join(SIGMA_KEYS)})")
            if not isinstance(g, str) or not _GROUP_RE.match(g):
                raise InputError(file, f"navigation.group.{k}", f"must be a group name (letters, digits, _ . -), got {g!r}")
        default = group.get("default", default)
        groups_of = {k: group.get(k, default) for k in SIGMA_KEYS}
    elif isinstance(group, str) and _GROUP_RE.match(group):
        groups_of = {k: group for k in SIGMA_KEYS}
    else:
        raise InputError(file, "navigation.group", "must be a group name (letters, digits, _ . -) or a table of them "
                                                   f"by 1-sigma key, got {group!r}")
    mu = _num(file, "navigation.gravity_mu_m3_s2", table.get("gravity_mu_m3_s2", mu_env), "pos")
    fixed_t = table.get("fixed", {})
    if not isinstance(fixed_t, dict):
        raise InputError(file, "navigation.fixed", "must be a table of fixed errors")
    fixed = {}
    for k, (_, comps, _) in FIXED_KEYS.items():
        v = fixed_t.get(k, {})
        key = f"navigation.fixed.{k}"
        if not isinstance(v, dict):
            raise InputError(file, key, f"must be a table {{ {', '.join(c + ' = ...' for c in comps)} }}")
        for c in v:
            if c not in comps:
                raise InputError(file, f"{key}.{c}", f"unknown component (allowed: {', '.join(comps)})")
        fixed[k] = {c: _num(file, f"{key}.{c}", v[c]) if c in v else 0.0 for c in comps}
    for k in fixed_t:
        if k not in FIXED_KEYS:
            raise InputError(file, f"navigation.fixed.{k}", f"unknown key (allowed: {', '.join(FIXED_KEYS)})")
    return {"model": model, "grade": grade, "draw": draw, "group": groups_of, "gravity_mu_m3_s2": mu,
            "sigma": sigma, "fixed": fixed, "grades": grades}


def check_sensor(file, nav, sensor):
    """With an INS the accelerometer is the INS's: the ``[sensor]`` model must be left at zero."""
    if nav["model"] != "ins":
        return
    for c, b in zip(XYZ, sensor["bias_m_s2"]):
        if b != 0.0:
            raise InputError(file, f"sensor.bias_m_s2.{c}", _SENSOR_MSG.format(what="navigation.fixed.accel_bias_micro_g "
                                                                                     "or accel_bias_micro_g"))
    if sensor["scale_factor"] != 0.0:
        raise InputError(file, "sensor.scale_factor", _SENSOR_MSG.format(what="accel_scale_factor_ppm"))
    if sensor["noise_m_s2"] != 0.0:
        raise InputError(file, "sensor.noise_m_s2", _SENSOR_MSG.format(what="velocity_random_walk_m_s_rt_h"))


_SENSOR_MSG = ("must be 0 with navigation.model = \"ins\": the accelerometer is then the INS's "
               "(give its errors in [navigation]: {what})")


def parameters(nav):
    """Ordered dict of the dispersible navigation parameters (path -> nominal value), empty unless an INS."""
    if nav["model"] != "ins":
        return {}
    p = {f"navigation.{k}": v for k, v in nav["sigma"].items()}
    for k, comps in nav["fixed"].items():
        for c, v in comps.items():
            p[f"navigation.fixed.{k}.{c}"] = v
    p["navigation.gravity_mu_m3_s2"] = nav["gravity_mu_m3_s2"]
    return p


def is_path(path):
    return path.startswith("navigation.")


def fill_records(R, nav, P, seeded):
    """Set the navigation fields of the records ``R`` from the parameters ``P`` (path -> array, SI here).

    ``seeded``: the runs have per-run seeds (a campaign); a scenario flown alone draws nothing.
    """
    if nav["model"] != "ins":
        return
    n = len(R)
    R["nav_on"] = 1
    R["nav_draw"] = sum(1 << SIGMA_KEYS[k][0] for k in nav["draw"]) if seeded else 0
    sig = np.zeros((n, len(SIGMA_KEYS)))
    for k, (j, f, _, _) in SIGMA_KEYS.items():
        sig[:, j] = P[f"navigation.{k}"] * f
    R["nav_sigma"] = sig
    fix = np.zeros((n, R["nav_fixed"].shape[1]))
    for k, (off, comps, f) in FIXED_KEYS.items():
        for i, c in enumerate(comps):
            fix[:, off + i] = P[f"navigation.fixed.{k}.{c}"] * f
    R["nav_fixed"] = fix
    R["nav_mu"] = P["navigation.gravity_mu_m3_s2"]


def ins_groups(nav):
    """The error-budget groups of the INS's own draws: ``{group: [1-sigma keys]}`` (sources drawn, sigma > 0)."""
    out = {}
    if nav["model"] != "ins":
        return out
    for k in nav["draw"]:
        if nav["sigma"][k] > 0:
            out.setdefault(nav["group"][k], []).append(k)
    return out
