"""U.S. Standard Atmosphere 1976, 0-86 km (thesis Section 2.5, eqs 2.38-2.55).

The thesis prints the layer equations in terms of altitude ``h``; they are the
1976 model's equations in *geopotential* altitude ``H``, so the geometric
altitude is converted first, ``H = r0 h / (r0 + h)`` with the model's
``r0 = 6 356 766 m`` (NOAA-S/T 76-1562, eq 18).  Corrections to the print:

* eq 2.38 is ``a = sqrt(gamma R T)`` (the root is lost in the print);
* eq 2.52 is ``T = 356.65 - 0.002 H`` (the print has ``+``);
* eq 2.53's base temperature is 214.65 K (the print has 228.65 K);
* Table 2.3's ``rho0`` is in kg/m^3.

Each layer is written as the 1976 model writes it (base geopotential height,
base temperature, lapse rate and base pressure), which is algebraically the
thesis's equations 2.40-2.53 after those corrections.  Density is zero above
86 km geometric altitude (``H = 84 852 m``), as in the thesis.

:func:`atmosphere` evaluates the equations; the run loop reads
:func:`density_sound`, a 5 m table of the same equations built at import
(linear interpolation: within 6e-7 in density, the most near 72 km, and 1e-9 in speed of sound).
"""
import math

from .._jit import jit

R_AIR = 287.053  # J/(kg K), Table 2.3 (8314.32 / 28.9644)
GAMMA = 1.4
G0_ATM = 9.80665  # m/s^2, the model's own standard gravity
R0_GEOPOT = 6356766.0  # m, NOAA-S/T 76-1562
H_TOP = 84852.0  # m geopotential = 86 km geometric

# layer bases: geopotential height (m), temperature (K), lapse (K/m), pressure (Pa)
_HB = (0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0)
_TB = (288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65)
_LB = (-0.0065, 0.0, 0.001, 0.0028, 0.0, -0.0028, -0.002)
_PB = (101325.0, 22632.06, 5474.889, 868.0187, 110.9063, 66.93887, 3.956420)
T_TOP = 186.946  # K at 84 852 m geopotential (eq 2.54)


@jit
def geopotential(h):
    """Geopotential altitude, m, of geometric altitude ``h`` (m)."""
    return R0_GEOPOT * h / (R0_GEOPOT + h)


@jit
def atmosphere(h):
    """Temperature, pressure and density of the 1976 standard atmosphere.

    Parameters
    ----------
    h : float
        Geometric altitude above the spherical Earth, m.  Values below zero
        are evaluated in the lowest layer (extrapolated).

    Returns
    -------
    T : float
        Temperature, K.  Held at 186.946 K above 86 km.
    p : float
        Pressure, Pa (0 above 86 km).
    rho : float
        Density, kg/m^3 (0 above 86 km), ``rho = p / (R T)`` (eq 2.39).
    """
    H = geopotential(h)
    if H >= H_TOP:
        return T_TOP, 0.0, 0.0
    i = 0
    for k in range(1, 7):
        if H >= _HB[k]:
            i = k
    dh = H - _HB[i]
    lapse = _LB[i]
    if lapse == 0.0:
        T = _TB[i]
        p = _PB[i] * math.exp(-G0_ATM * dh / (R_AIR * T))
    else:
        T = _TB[i] + lapse * dh
        p = _PB[i] * (T / _TB[i]) ** (-G0_ATM / (R_AIR * lapse))
    return T, p, p / (R_AIR * T)


@jit
def speed_of_sound(T):
    """Speed of sound, m/s, at temperature ``T`` (K): ``sqrt(gamma R T)`` (eq 2.38 corrected)."""
    return math.sqrt(GAMMA * R_AIR * T)


# ---------------------------------------------------------------------------------------------
# Tabulated evaluation for the integrator.  The exact layer equations above cost a `pow` or an
# `exp` per call; the run loop calls the atmosphere four times per RK4 step for the first ~117 s
# of flight.  `density_sound` interpolates density and speed of sound linearly in a table of the
# exact equations at TAB_STEP of geopotential altitude, with every layer base on a node, so the
# interpolation error is second order within smooth layers: below 6e-7 relative in density (the
# most near 72 km) and 1e-9 in speed of sound (tests/test_core_atmosphere.py checks it against `atmosphere`).
TAB_STEP = 5.0  # m of geopotential altitude (every layer base is a multiple)


def _build_table():
    """Density and speed of sound at every TAB_STEP of geopotential altitude (exact equations)."""
    import numpy as np

    n = int(H_TOP // TAB_STEP) + 2  # one node past the top (the last layer extended)
    H = np.arange(n) * TAB_STEP
    k = np.searchsorted(np.array(_HB), H, side="right") - 1
    hb = np.array(_HB)[k]
    tb = np.array(_TB)[k]
    lb = np.array(_LB)[k]
    pb = np.array(_PB)[k]
    dh = H - hb
    iso = lb == 0.0
    T = np.where(iso, tb, tb + lb * dh)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(iso, pb * np.exp(-G0_ATM * dh / (R_AIR * tb)),
                     pb * (T / tb) ** (-G0_ATM / (R_AIR * np.where(iso, 1.0, lb))))
    return p / (R_AIR * T), np.sqrt(GAMMA * R_AIR * T), p


_RHO_TAB, _SND_TAB, _P_TAB = _build_table()
_ISND_TAB = 1.0 / _SND_TAB  # the reciprocal, for Mach numbers without a division (density_isound)
_INV_STEP = 1.0 / TAB_STEP


@jit
def density_sound(h):
    """Density (kg/m^3) and speed of sound (m/s) at geometric altitude ``h`` (m), tabulated.

    Linear interpolation in geopotential altitude of the exact 1976 equations
    (:func:`atmosphere`) on a 5 m grid whose nodes include every layer base.
    Density is zero at and above 86 km geometric altitude; below 0 m the first
    table interval is extrapolated.
    """
    H = R0_GEOPOT * h / (R0_GEOPOT + h)
    if H >= H_TOP:
        return 0.0, math.sqrt(GAMMA * R_AIR * T_TOP)
    x = H * _INV_STEP
    i = int(x)
    if i < 0:
        i = 0
    w = x - i
    return (_RHO_TAB[i] + w * (_RHO_TAB[i + 1] - _RHO_TAB[i]),
            _SND_TAB[i] + w * (_SND_TAB[i + 1] - _SND_TAB[i]))


@jit
def pressure(h):
    """Pressure (Pa) at geometric altitude ``h`` (m), tabulated as :func:`density_sound` (zero at and
    above 86 km, as the density)."""
    H = R0_GEOPOT * h / (R0_GEOPOT + h)
    if H >= H_TOP:
        return 0.0
    x = H * _INV_STEP
    i = int(x)
    if i < 0:
        i = 0
    w = x - i
    return _P_TAB[i] + w * (_P_TAB[i + 1] - _P_TAB[i])


@jit
def density_isound(h):
    """Density (kg/m^3) and the reciprocal of the speed of sound (s/m) at geometric altitude ``h`` (m).

    :func:`density_sound` with the reciprocal ``1/a`` interpolated in its own
    table (the nodes' exact values), so that the run loop's Mach number
    ``V / a`` is one multiplication: a division less on the dependency chain
    of every right-hand side in the atmosphere.  Between nodes ``1/a`` is
    interpolated linearly instead of ``a``: within 2e-9 of the exact ``1/a``
    (second order in a 5 m cell).
    """
    H = R0_GEOPOT * h / (R0_GEOPOT + h)
    if H >= H_TOP:
        return 0.0, 1.0 / math.sqrt(GAMMA * R_AIR * T_TOP)
    x = H * _INV_STEP
    i = int(x)
    if i < 0:
        i = 0
    w = x - i
    return (_RHO_TAB[i] + w * (_RHO_TAB[i + 1] - _RHO_TAB[i]),
            _ISND_TAB[i] + w * (_ISND_TAB[i + 1] - _ISND_TAB[i]))
