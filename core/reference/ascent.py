"""Minimum-propellant ascent over a list of phases to an orbit given by its elements (CasADi + Ipopt).

The generalisation of :mod:`core.reference.optimal` (the thesis's air-launched two-stage vehicle,
a circular target, built on a run record) to any sequence of burns, coasts and jettisons, a pad or
air start and a target given by five orbital elements -- decoupled from the run record: the
problem is described by four plain objects (:class:`Phase`, :class:`Environment`, :class:`Start`,
:class:`ElementTarget` or :class:`CircularTarget`) and solved by :func:`solve_ascent`.  Like
``optimal.py`` it is not numba and imports CasADi only inside its functions, so ``import core``
does not need CasADi.  The benchmark it is checked against is the Delta III ascent (Betts 2010,
Ex. 6.15; :func:`delta_iii_problem`): 7529.71 kg delivered, ``t_f = 924.14 s``.

Problem
-------
State ``x = (r, v)`` (ECI position, m, and velocity, m/s) and mass ``m`` (kg); from the start
state at ``t = 0`` fly the phases in time order.  Phase ``k`` lasts ``D_k`` (fixed, or free in
``(0, D_max]`` for the last one), burns with vacuum thrust ``F_k`` (N) and mass flow ``mdot_k``
(kg/s) (both 0 in a coast) and drops ``mdrop_k`` (kg) at its start::

    r' = v
    v' = -mu r / |r|^3 + (F_k - p(h) A_k) / m u + D / m
    m' = -mdot_k,            m(t_k+) = m(t_k-) - mdrop_k
    D  = -1/2 rho(h) Cd(M) S |v_a| v_a,   v_a = v - omega x r,   h = |r| - Re,   M = |v_a| / a(h)

(spherical Earth, inverse-square gravity, co-rotating air; ``A_k`` the total nozzle exit area,
``p`` the ambient pressure; ``A_k = 0``: vacuum thrust at every altitude).  Control: the thrust
direction ``u`` (|u| = 1, no throttling).  Path constraint (the altitude floor) ``|r| >= Re +
h_min`` at the end of every RK4 step of the transcription.
Objective: maximise ``m(t_f)``; with every mass flow constant this is ``min D_last`` (eq 3.7 of
the thesis), the last burn bounded by ``max_duration_s`` and by the stage's propellant
(``propellant_kg / mdot``): the residual, the propellant the last stage keeps, is reported.

Terminal conditions (the true anomaly free): the angular momentum ``h = r x v`` (3 conditions)
and the two in-plane components of the eccentricity vector ``e = v x h / mu - r / |r|``::

    h(t_f) = h*,   e(t_f) . P* = e*,   e(t_f) . Q* = 0

with ``h*`` from ``a, e, i, RAAN, argp`` (``|h*| = sqrt(mu a (1 - e^2))`` along
``(sin i sin RAAN, -sin i cos RAAN, cos i)``), ``P*`` the target's periapsis direction and
``Q* = h*/|h*| x P*`` (MechJeb's ``Kepler5Reduced``).  Exactly five conditions for the five
elements: ``e`` is always normal to ``h``, so once ``h = h*`` the eccentricity vector lies in the
target plane and its two in-plane components fix it -- the sixth, ``e . h* = 0``, is implied, and
matching the full vectors (6 equations) would be a redundant set whose Jacobian is rank deficient
at the solution.  The Jacobian of the five is of full rank for any non-rectilinear orbit (also
``e = 0``: the circular target, :class:`CircularTarget`, is ``e* = 0`` with ``P*`` the node
line), and no angle appears, so there is no quadrant to get wrong; the achieved elements are
reported with ``atan2`` quadrants (:func:`rv_to_elements`).

Transcription
-------------
Direct multiple shooting.  ``n_intervals`` intervals are spread over the phases in proportion to
their durations (the free last burn's taken as its reference value; at least one each); the state
(``r / L_SCALE``, ``v / V_SCALE``: 100 km, 1 km/s) at every node is a variable, and across each
interval it is propagated by ``nsub`` classical RK4 steps of at most ``step`` seconds, mass exact
(linear in time: it is not a variable); continuity at the nodes is a constraint (the state is
continuous across a jettison; the mass is not, and follows from the data exactly).  The last
burn's intervals scale with its free duration.

Control: the thrust direction as a 3-vector ``w_j`` at every node of a burn (free to jump at a
phase boundary), ``|w_j|^2 = 1`` a constraint, linear in time within an interval and *normalised*
there, ``u(t) = w(t) / |w(t)|`` -- exactly unit everywhere (no hidden throttling between the
nodes), continuous, and without the singularities and 2 pi wraps of two angles (a pad start is
vertical, and the direction sweeps through ~100 deg of an inclined plane in ECI; pitch/yaw angles
degenerate at yaw = +-90 deg).  The node constraint removes the scale that normalisation would
leave free.

Drag uses ``sqrt(|v_a|^2 + (1 mm/s)^2)`` for ``|v_a|`` so that its derivatives exist at a pad
start (``v_a = 0``; asset adds 1e-5 m/s to ``v0`` for the same reason): a relative change below
5e-7 above 1 m/s.  The altitude floor is written ``|r| / L_SCALE - (Re + h_min) / L_SCALE >= 0``
at the end of every RK4 step, linear in the distance: on Delta III (five grids of 30-120
intervals) it takes 18-37 Ipopt iterations, and 11-29 without the floor (which does not bind
there after lift-off); written ``|r|^2 >= (Re + h_min)^2`` at the nodes it took 38-118, the
fraction-to-the-boundary rule cutting the first steps to about 1 %.  Ipopt (bundled with CasADi)
solves the NLP with exact second derivatives and the adaptive barrier update (the monotone one
took 43-83 iterations on the same grids without the floor), from a warm start
(a previous :class:`AscentResult`) or from a forward flight of a guessed steering
(:func:`guess_flight`: up the local vertical, turned towards the target plane's downrange
direction).

The result carries an independent check (:class:`AscentReplay`): the control history re-flown with
scipy's ``solve_ivp`` (DOP853, rtol 1e-12) on the same equations written again in numpy, mass as
a state, exact ``|v_a|``, interval by interval; its final state against the NLP's, and the
elements it reaches.

Sources: J. T. Betts, *Practical Methods for Optimal Control and Estimation Using Nonlinear
Programming*, 2nd ed., SIAM 2010, Ex. 6.15 (Delta III); MechJeb2 ``MechJebLib/PVG`` (the
``Kepler5Reduced`` terminal conditions); D. A. Vallado, *Fundamentals of Astrodynamics and
Applications*, Algorithms 9 and 10 (elements <-> r, v); the benchmark's data and the
implementations' conventions: ``shared/notes/vehicles-and-missions.md``, section 1.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from ..models.atmosphere import GAMMA
from ..models.atmosphere import atmosphere as atmosphere_1976
from .optimal import L_SCALE, V_SCALE, _allocate, _ca, atmosphere_casadi, cd_casadi

#: sea-level pressure of the exponential atmosphere unless given, Pa (its speed of sound is then
#: ``sqrt(GAMMA p0 / rho0)``, 340.3 m/s for rho0 = 1.225 kg/m^3)
P0_SEA_LEVEL = 101_325.0
#: smoothing speed in the drag's ``|v_a|``, m/s (derivatives at ``v_a = 0``)
V_EPS = 1.0e-3
#: the terminal conditions' names: h components (m^2/s), in-plane e components (-)
TERMINAL = ("h_x", "h_y", "h_z", "e_p", "e_q")


# ---------------------------------------------------------------------------------------------
# The problem's description
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Phase:
    """One phase of the flight, in time order (a burn at constant thrust and mass flow, or a coast).

    Parameters
    ----------
    duration_s : float, optional
        Fixed duration, s (every phase but a free last burn).
    free : bool
        The duration is free (minimised with the propellant): only the last phase, a burn.
    max_duration_s : float, optional
        Upper bound of a free phase's duration, s (default: its propellant's burn time).
    thrust_n : float
        Total vacuum thrust of the engines burning, N (0 in a coast).
    mass_flow_kg_s : float
        Total mass flow, kg/s (0 in a coast).  Isp = thrust / (mass flow g0) in vacuum.
    exit_area_m2 : float
        Total nozzle exit area, m^2: thrust ``F = thrust_n - p(h) exit_area_m2`` at ambient
        pressure ``p`` (0: the vacuum thrust at every altitude).
    mass_drop_kg : float
        Mass dropped at the phase's start (boosters' cases, a stage's structure, a fairing), kg.
    propellant_kg : float, optional
        Propellant available to a free last burn, kg: its duration is at most
        ``propellant_kg / mass_flow_kg_s``, and what is left is the result's ``residual_propellant``.
    name : str
        A label.
    """

    duration_s: float | None = None
    free: bool = False
    max_duration_s: float | None = None
    thrust_n: float = 0.0
    mass_flow_kg_s: float = 0.0
    exit_area_m2: float = 0.0
    mass_drop_kg: float = 0.0
    propellant_kg: float | None = None
    name: str = ""

    def __post_init__(self):
        for k in ("thrust_n", "mass_flow_kg_s", "exit_area_m2", "mass_drop_kg"):
            x = float(getattr(self, k))
            if not (math.isfinite(x) and x >= 0.0):
                raise ValueError(f"phase {self.name!r}: {k} must be a finite number >= 0, got {x!r}")
        if (self.thrust_n > 0.0) != (self.mass_flow_kg_s > 0.0):
            raise ValueError(f"phase {self.name!r}: a burn has thrust and mass flow, a coast neither")
        if self.free:
            if self.thrust_n <= 0.0:
                raise ValueError(f"phase {self.name!r}: a free phase must be a burn")
            if self.duration_s is not None:
                raise ValueError(f"phase {self.name!r}: a free phase takes max_duration_s, not duration_s")
            if self.max_duration_s is None and self.propellant_kg is None:
                raise ValueError(f"phase {self.name!r}: a free phase needs max_duration_s or propellant_kg")
        elif self.duration_s is None or not (float(self.duration_s) > 0.0 and math.isfinite(self.duration_s)):
            raise ValueError(f"phase {self.name!r}: duration_s must be a positive number of seconds "
                             f"(or free=True with max_duration_s), got {self.duration_s!r}")

    @property
    def burn(self):
        """The phase burns (thrust > 0)."""
        return self.thrust_n > 0.0

    @property
    def max_duration(self):
        """The longest duration of a free phase, s: ``min(max_duration_s, propellant_kg / mdot)``."""
        d = math.inf if self.max_duration_s is None else float(self.max_duration_s)
        if self.propellant_kg is not None:
            d = min(d, float(self.propellant_kg) / self.mass_flow_kg_s)
        return d


@dataclass(frozen=True)
class Environment:
    """The Earth: gravity, rotation, atmosphere, drag.

    Parameters
    ----------
    mu : float
        Gravitational parameter, m^3/s^2 (inverse-square gravity).
    re : float
        Radius of the spherical Earth, m (altitude ``h = |r| - re``).
    omega : float
        Rotation rate about ECI z, rad/s; the air co-rotates (drag on ``v - omega x r``).
    atmosphere : tuple
        ``("exponential", rho0, scale_height[, p0])`` (kg/m^3, m, Pa: ``rho = rho0 exp(-h/H)``,
        ``p = p0 exp(-h/H)``, p0 default 101 325 Pa, speed of sound ``sqrt(1.4 p0/rho0)``),
        ``("us1976",)`` (the 1976 standard atmosphere's layer equations,
        :func:`core.reference.optimal.atmosphere_casadi`; ``p = rho a^2 / 1.4``) or ``("none",)``.
    cd : float or (sequence, sequence)
        A constant drag coefficient, or a table ``(mach, cd)`` interpolated linearly and
        clamped at its ends (:func:`core.reference.optimal.cd_casadi`).
    area_m2 : float
        Reference area ``S``, m^2.
    """

    mu: float
    re: float
    omega: float = 0.0
    atmosphere: tuple = ("none",)
    cd: float | tuple = 0.0
    area_m2: float = 0.0

    def __post_init__(self):
        if not (self.mu >= 0.0 and self.re > 0.0 and math.isfinite(self.omega)):
            raise ValueError("environment: mu >= 0, re > 0 and a finite omega are needed")
        kind = self.atmosphere[0] if len(self.atmosphere) else None
        if kind not in ("exponential", "us1976", "none"):
            raise ValueError(f"environment: atmosphere must be ('exponential', rho0, H[, p0]), ('us1976',) or "
                             f"('none',), got {self.atmosphere!r}")
        if kind == "exponential" and not (len(self.atmosphere) in (3, 4) and self.atmosphere[1] >= 0.0
                                          and self.atmosphere[2] > 0.0):
            raise ValueError(f"environment: ('exponential', rho0 >= 0, H > 0[, p0]), got {self.atmosphere!r}")
        if not np.isscalar(self.cd):
            mach, cdv = (np.asarray(x, dtype=float) for x in self.cd)
            if mach.ndim != 1 or mach.shape != cdv.shape or mach.size < 1 or np.any(np.diff(mach) <= 0.0):
                raise ValueError("environment: cd table must be (increasing mach, cd) of the same length")

    @property
    def omega_vec(self):
        """Earth's rotation vector in ECI, rad/s."""
        return np.array([0.0, 0.0, float(self.omega)])

    @property
    def p0(self):
        """Sea-level pressure of the exponential atmosphere, Pa."""
        return float(self.atmosphere[3]) if len(self.atmosphere) == 4 else P0_SEA_LEVEL


@dataclass(frozen=True)
class Start:
    """The state at ``t = 0`` and the flight's altitude floor.

    Parameters
    ----------
    position_m, velocity_m_s : array-like (3,)
        ECI position (m) and inertial velocity (m/s) (a pad: :func:`pad_start`).
    mass_kg : float
        Mass at ``t = 0`` before the first phase's ``mass_drop_kg``, kg.
    min_altitude_m : float or None
        Path constraint ``|r| >= re + min_altitude_m`` at every node after the first (None: none).
    """

    position_m: tuple
    velocity_m_s: tuple
    mass_kg: float
    min_altitude_m: float | None = 0.0

    @property
    def state(self):
        """``(r, v)`` as one (6,) array, m and m/s."""
        return np.concatenate([np.asarray(self.position_m, dtype=float), np.asarray(self.velocity_m_s, dtype=float)])


def pad_start(latitude, longitude, mass_kg, environment, altitude_m=0.0, min_altitude_m=0.0):
    """The :class:`Start` of a pad launch: the Earth-fixed site, ``v = omega x r``.

    Parameters
    ----------
    latitude, longitude : float
        Geocentric latitude and the site's ECI longitude at ``t = 0`` (from ECI x), rad.
    mass_kg : float
        Lift-off mass, kg.
    environment : Environment
    altitude_m, min_altitude_m : float
        The site's altitude above ``re`` and the flight's altitude floor, m.
    """
    rr = float(environment.re) + float(altitude_m)
    r = rr * np.array([math.cos(latitude) * math.cos(longitude), math.cos(latitude) * math.sin(longitude),
                       math.sin(latitude)])
    v = np.cross(environment.omega_vec, r)
    return Start(tuple(float(x) for x in r), tuple(float(x) for x in v), float(mass_kg), min_altitude_m)


@dataclass(frozen=True)
class ElementTarget:
    """A target orbit by five classical elements, the true anomaly free (ECI; RAAN from ECI x).

    Parameters
    ----------
    a_m : float
        Semi-major axis, m.
    e : float
        Eccentricity, 0 <= e < 1.
    i, raan, argp : float
        Inclination, right ascension of the ascending node (from ECI x) and argument of
        periapsis, rad (:meth:`degrees` takes degrees).
    """

    a_m: float
    e: float
    i: float
    raan: float
    argp: float

    @classmethod
    def degrees(cls, a_m, e, i_deg, raan_deg, argp_deg):
        """The target with its angles given in degrees."""
        return cls(float(a_m), float(e), math.radians(i_deg), math.radians(raan_deg), math.radians(argp_deg))

    def vectors(self, mu):
        """``h*`` (m^2/s), ``P*``, ``Q*`` (unit) and ``e*`` of the terminal conditions (module docstring)."""
        if not (0.0 <= self.e < 1.0 and self.a_m > 0.0):
            raise ValueError(f"target: a > 0 and 0 <= e < 1 are needed, got a={self.a_m!r}, e={self.e!r}")
        Rm = _perifocal(self.i, self.raan, self.argp)
        hmag = math.sqrt(mu * self.a_m * (1.0 - self.e ** 2))
        return hmag * Rm[:, 2], Rm[:, 0], Rm[:, 1], float(self.e)

    def as_dict(self):
        """The elements (m, -, rad)."""
        return {"a": self.a_m, "e": self.e, "i": self.i, "raan": self.raan, "argp": self.argp}


@dataclass(frozen=True)
class CircularTarget:
    """A circular target orbit: its radius and plane (inclination, node), the insertion point free.

    Parameters
    ----------
    radius_m : float
        Orbit radius, m.
    i, raan : float
        Inclination and right ascension of the ascending node (from ECI x), rad.
    """

    radius_m: float
    i: float
    raan: float

    def vectors(self, mu):
        """``h*`` (m^2/s), ``P*`` (the node line), ``Q*`` and ``e* = 0``."""
        Rm = _perifocal(self.i, self.raan, 0.0)
        return math.sqrt(mu * self.radius_m) * Rm[:, 2], Rm[:, 0], Rm[:, 1], 0.0

    def as_dict(self):
        """The elements (m, -, rad): ``a`` = the radius, ``e = 0``."""
        return {"a": self.radius_m, "e": 0.0, "i": self.i, "raan": self.raan}


def _perifocal(i, raan, argp):
    """Columns P (periapsis), Q, W (orbit normal) of the perifocal frame in ECI (Vallado eq 2-105)."""
    cO, sO = math.cos(raan), math.sin(raan)
    co, so = math.cos(argp), math.sin(argp)
    ci, si = math.cos(i), math.sin(i)
    return np.array([[cO * co - sO * so * ci, -cO * so - sO * co * ci, sO * si],
                     [sO * co + cO * so * ci, -sO * so + cO * co * ci, -cO * si],
                     [so * si, co * si, ci]])


# ---------------------------------------------------------------------------------------------
# Elements (numpy)
# ---------------------------------------------------------------------------------------------
def elements_to_rv(a, e, i, raan, argp, nu, mu):
    """Position and velocity from classical elements (Vallado Algorithm 10).

    Parameters
    ----------
    a : float
        Semi-major axis, m.
    e : float
        Eccentricity (< 1).
    i, raan, argp, nu : float
        Inclination, node, argument of periapsis, true anomaly, rad.
    mu : float
        Gravitational parameter, m^3/s^2.

    Returns
    -------
    r, v : ndarray (3,)
        ECI position (m) and velocity (m/s): ``r = p/(1 + e cos nu) (cos nu P + sin nu Q)``,
        ``v = sqrt(mu/p) (-sin nu P + (e + cos nu) Q)``, ``p = a (1 - e^2)``.
    """
    Rm = _perifocal(i, raan, argp)
    p = a * (1.0 - e * e)
    rr = p / (1.0 + e * math.cos(nu))
    r = Rm @ np.array([rr * math.cos(nu), rr * math.sin(nu), 0.0])
    v = Rm @ (math.sqrt(mu / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0]))
    return r, v


def orbit_vectors(r, v, mu):
    """Angular momentum ``h = r x v`` (m^2/s) and eccentricity vector ``e = v x h / mu - r/|r|``."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    h = np.cross(r, v)
    return h, np.cross(v, h) / mu - r / np.linalg.norm(r)


def rv_to_elements(r, v, mu):
    """Classical elements from position and velocity, every angle by ``atan2`` (Vallado Algorithm 9).

    ``i = atan2(|h_xy|, h_z)``; ``RAAN = atan2(n_y, n_x)`` with the node vector ``n = z x h``;
    ``argp = atan2((n x e) . h/|h|, n . e)`` and ``nu = atan2((e x r) . h/|h|, e . r)`` -- right in
    every quadrant (no ``acos`` whose sign must be guessed from ``e_z`` or ``r . v``).  For an
    equatorial orbit the node is taken on ECI x; for a circular one argp is 0 and ``nu`` the
    argument of latitude.

    Parameters
    ----------
    r, v : array-like (3,)
        ECI position (m) and velocity (m/s).
    mu : float
        Gravitational parameter, m^3/s^2.

    Returns
    -------
    dict
        ``a`` (m), ``e`` (-), ``i``, ``raan``, ``argp``, ``nu`` (rad, ``raan``, ``argp``, ``nu`` in
        [0, 2 pi)), ``h`` and ``e_vec`` (the vectors), ``r_p``, ``r_a`` (periapsis and apoapsis
        radii, m).
    """
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    h, ev = orbit_vectors(r, v, mu)
    hn = np.linalg.norm(h)
    w = h / hn
    e = float(np.linalg.norm(ev))
    a = 1.0 / (2.0 / np.linalg.norm(r) - v @ v / mu)
    i = math.atan2(math.hypot(h[0], h[1]), h[2])
    n = np.array([-h[1], h[0], 0.0])
    if np.linalg.norm(n) <= 1e-12 * hn:
        n = np.array([1.0, 0.0, 0.0])
    n = n / np.linalg.norm(n)
    raan = math.atan2(n[1], n[0]) % (2.0 * math.pi)
    if e > 1e-12:
        argp = math.atan2(np.cross(n, ev) @ w, n @ ev) % (2.0 * math.pi)
        nu = math.atan2(np.cross(ev, r) @ w, ev @ r) % (2.0 * math.pi)
    else:
        argp = 0.0
        nu = math.atan2(np.cross(n, r) @ w, n @ r) % (2.0 * math.pi)
    return {"a": float(a), "e": e, "i": float(i), "raan": float(raan), "argp": float(argp), "nu": float(nu),
            "h": h, "e_vec": ev, "r_p": float(a * (1.0 - e)), "r_a": float(a * (1.0 + e))}


def _wrap(x):
    """An angle difference into (-pi, pi], rad."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def element_errors(achieved, target):
    """Achieved minus target elements: ``a`` (m), ``e`` (-), and the angles (rad, wrapped into
    (-pi, pi]) that the target fixes (``argp`` not for a circular target)."""
    t = target.as_dict()
    d = {"a": achieved["a"] - t["a"], "e": achieved["e"] - t["e"]}
    for k in ("i", "raan", "argp"):
        if k in t:
            d[k] = _wrap(achieved[k] - t[k])
    return d


# ---------------------------------------------------------------------------------------------
# The Delta III benchmark (Betts 2010, Ex. 6.15)
# ---------------------------------------------------------------------------------------------
def delta_iii_problem():
    """The Delta III ascent (Betts 2010, Ex. 6.15), as every implementation states it.

    Vehicle (notes, section 1): 9 SRBs of 19 290 kg (17 010 propellant), 628 500 N, 75.2 s; stage 1
    104 380 kg (95 550), 1 083 100 N, 261 s; stage 2 19 300 kg (16 820), 110 094 N, 700 s at most;
    payload 4 164 kg.  Mass flow = propellant / burn time; thrust the vacuum value at every
    altitude.  Phases: 0-75.2 s 6 SRBs + stage 1; 75.2-150.4 s 3 SRBs + stage 1 (6 cases dropped);
    150.4-261 s stage 1 (3 cases dropped); 261 s - t_f stage 2 (stage-1 structure dropped), free,
    ``t_f <= 961 s``.  Environment: mu = 3.986012e14 m^3/s^2, Re = 6 378 145 m, omega =
    7.29211585e-5 rad/s, rho = 1.225 exp(-h/7200) kg/m^3, Cd = 0.5, S = 4 pi m^2.  Launch at
    geocentric latitude 28.5 deg on the ECI x-z plane, ``v0 = omega x r0``, ``|r| >= Re``.
    Target: a = 24 361 140 m, e = 0.7308, i = 28.5 deg, RAAN = 269.8 deg, argp = 130.5 deg.
    Published optimum: m(t_f) = 7529.712412 kg, t_f = 924.139 s (SOCS).

    Returns
    -------
    dict
        ``phases`` (list of :class:`Phase`), ``environment``, ``start``, ``target``: the
        arguments of :func:`solve_ascent`.
    """
    srb_total, srb_prop, srb_thrust, srb_burn = 19_290.0, 17_010.0, 628_500.0, 75.2
    s1_total, s1_prop, s1_thrust, s1_burn = 104_380.0, 95_550.0, 1_083_100.0, 261.0
    s2_total, s2_prop, s2_thrust, s2_burn = 19_300.0, 16_820.0, 110_094.0, 700.0
    payload = 4_164.0
    srb_flow, s1_flow, s2_flow = srb_prop / srb_burn, s1_prop / s1_burn, s2_prop / s2_burn
    srb_dry, s1_dry = srb_total - srb_prop, s1_total - s1_prop
    phases = [
        Phase(duration_s=srb_burn, thrust_n=6 * srb_thrust + s1_thrust, mass_flow_kg_s=6 * srb_flow + s1_flow,
              name="6 SRB + stage 1"),
        Phase(duration_s=srb_burn, thrust_n=3 * srb_thrust + s1_thrust, mass_flow_kg_s=3 * srb_flow + s1_flow,
              mass_drop_kg=6 * srb_dry, name="3 SRB + stage 1"),
        Phase(duration_s=s1_burn - 2 * srb_burn, thrust_n=s1_thrust, mass_flow_kg_s=s1_flow,
              mass_drop_kg=3 * srb_dry, name="stage 1"),
        Phase(free=True, max_duration_s=s2_burn, thrust_n=s2_thrust, mass_flow_kg_s=s2_flow,
              mass_drop_kg=s1_dry, propellant_kg=s2_prop, name="stage 2"),
    ]
    env = Environment(mu=3.986012e14, re=6_378_145.0, omega=7.29211585e-5,
                      atmosphere=("exponential", 1.225, 7200.0), cd=0.5, area_m2=4.0 * math.pi)
    m0 = 9 * srb_total + s1_total + s2_total + payload
    start = pad_start(math.radians(28.5), 0.0, m0, env, min_altitude_m=0.0)
    target = ElementTarget.degrees(24_361_140.0, 0.7308, 28.5, 269.8, 130.5)
    return {"phases": phases, "environment": env, "start": start, "target": target}


#: the published Delta III optimum (Betts 2010 with SOCS, as quoted by the JuMP examples): kg, s
DELTA_III_PUBLISHED = {"final_mass": 7529.712412, "time_of_flight": 924.139}


# ---------------------------------------------------------------------------------------------
# Symbolic models (CasADi)
# ---------------------------------------------------------------------------------------------
def air_casadi(env, h):
    """Density (kg/m^3), pressure (Pa) and speed of sound (m/s) at altitude ``h`` (m), CasADi-symbolic.

    ``exponential``: ``rho0 exp(-h/H)``, ``p0 exp(-h/H)``, ``sqrt(1.4 p0 / rho0)``; ``us1976``:
    :func:`core.reference.optimal.atmosphere_casadi` and ``p = rho a^2 / 1.4`` (``p = rho R T``,
    ``a^2 = 1.4 R T``); ``none``: zero density and pressure.
    """
    ca = _ca()
    kind = env.atmosphere[0]
    if kind == "exponential":
        x = ca.exp(-h / float(env.atmosphere[2]))
        rho0 = float(env.atmosphere[1])
        return rho0 * x, env.p0 * x, math.sqrt(GAMMA * env.p0 / rho0) if rho0 > 0.0 else 340.0
    if kind == "us1976":
        rho, a = atmosphere_casadi(h)
        return rho, rho * a * a / GAMMA, a
    return 0.0 * h, 0.0 * h, 340.0 + 0.0 * h


def acceleration_casadi(env, r, v, m, thrust, exit_area, u):
    """``v'`` (m/s^2) of the module docstring's equations, CasADi-symbolic.

    Parameters
    ----------
    env : Environment
    r, v : casadi 3-vectors
        ECI position (m) and velocity (m/s).
    m : casadi scalar
        Mass, kg.
    thrust, exit_area : float or casadi scalar
        Vacuum thrust (N, 0: a coast) and nozzle exit area (m^2).
    u : casadi 3-vector or None
        Unit thrust direction.
    """
    ca = _ca()
    r2 = ca.sumsqr(r)
    rn = ca.sqrt(r2)
    acc = -float(env.mu) / (r2 * rn) * r
    h = rn - float(env.re)
    need_air = env.atmosphere[0] != "none" and (env.area_m2 > 0.0 or (u is not None and exit_area > 0.0))
    if need_air:
        rho, p, snd = air_casadi(env, h)
    if env.atmosphere[0] != "none" and env.area_m2 > 0.0:
        w = float(env.omega)
        va = v - ca.vertcat(-w * r[1], w * r[0], 0.0)
        V = ca.sqrt(ca.sumsqr(va) + V_EPS ** 2)
        if np.isscalar(env.cd):
            cd = float(env.cd)
        else:
            cd = cd_casadi(V / snd, [float(x) for x in env.cd[0]], [float(x) for x in env.cd[1]])
        acc = acc - 0.5 * rho * cd * float(env.area_m2) * V / m * va
    if u is not None:
        F = thrust - p * exit_area if (need_air and exit_area > 0.0) else thrust
        acc = acc + F / m * u
    return acc


def _interval_function(env, nsub, burn, exit_area, cache):
    """CasADi function: the scaled state after one interval of ``nsub`` RK4 steps.

    Inputs ``z0`` (6: ``r / L_SCALE``, ``v / V_SCALE``), ``m0`` (kg), ``h`` (s), ``F`` (N), ``mdot``
    (kg/s), ``w0``, ``w1`` (3 each: the direction at the interval's ends); the direction inside is
    ``(w0 + (w1 - w0) s) / |...|`` at the fraction ``s`` of the interval; mass exact
    (``m0 - mdot t``); the classical RK4 stages at each step's start, middle and end.  Outputs the
    scaled end state and the radius at the end of every RK4 step (``nsub``, in ``L_SCALE``: the
    altitude floor's points)."""
    key = (nsub, burn, exit_area)
    if key in cache:
        return cache[key]
    ca = _ca()
    z0 = ca.SX.sym("z0", 6)
    m0, h, F, mdot = ca.SX.sym("m0"), ca.SX.sym("h"), ca.SX.sym("F"), ca.SX.sym("mdot")
    w0, w1 = ca.SX.sym("w0", 3), ca.SX.sym("w1", 3)
    sc = ca.DM([L_SCALE] * 3 + [V_SCALE] * 3)

    def f(x, m, s):
        u = None
        if burn:
            w = w0 + (w1 - w0) * s
            u = w / ca.norm_2(w)
        return ca.vertcat(x[3:6], acceleration_casadi(env, x[0:3], x[3:6], m, F, exit_area, u))

    x = sc * z0
    hs = h / nsub
    md = mdot if burn else 0.0
    m = m0
    radii = []
    for j in range(nsub):
        s0, sh, s1 = j / nsub, (j + 0.5) / nsub, (j + 1.0) / nsub
        k1 = f(x, m, s0)
        k2 = f(x + 0.5 * hs * k1, m - 0.5 * hs * md, sh)
        k3 = f(x + 0.5 * hs * k2, m - 0.5 * hs * md, sh)
        k4 = f(x + hs * k3, m - hs * md, s1)
        x = x + hs / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        m = m - hs * md
        radii.append(ca.norm_2(x[0:3]) / L_SCALE)
    fn = ca.Function(f"asc_iv_{nsub}_{int(burn)}", [z0, m0, h, F, mdot, w0, w1], [x / sc, ca.vertcat(*radii)])
    cache[key] = fn
    return fn


# ---------------------------------------------------------------------------------------------
# The same equations in numpy (the replay and the guess)
# ---------------------------------------------------------------------------------------------
def _air_numpy(env, h):
    """Density (kg/m^3), pressure (Pa), speed of sound (m/s) at ``h`` (m), numpy (the numba layer
    equations of :func:`core.models.atmosphere.atmosphere` for ``us1976``)."""
    kind = env.atmosphere[0]
    if kind == "exponential":
        x = math.exp(-h / float(env.atmosphere[2]))
        rho0 = float(env.atmosphere[1])
        return rho0 * x, env.p0 * x, math.sqrt(GAMMA * env.p0 / rho0) if rho0 > 0.0 else 340.0
    if kind == "us1976":
        T, p, rho = atmosphere_1976(h)
        return rho, p, math.sqrt(GAMMA * p / rho) if rho > 0.0 else math.sqrt(GAMMA * 287.05287 * T)
    return 0.0, 0.0, 340.0


def acceleration_numpy(env, r, v, m, thrust, exit_area, u):
    """The right-hand side's ``v'`` (m/s^2) in numpy, exact ``|v_a|`` (:func:`acceleration_casadi`'s
    equations written again; ``u`` None in a coast)."""
    rn = math.sqrt(r @ r)
    acc = -env.mu / rn ** 3 * r
    h = rn - env.re
    if env.atmosphere[0] != "none" and (env.area_m2 > 0.0 or exit_area > 0.0):
        rho, p, snd = _air_numpy(env, h)
    else:
        rho, p, snd = 0.0, 0.0, 340.0
    if rho > 0.0 and env.area_m2 > 0.0:
        va = v - np.cross(env.omega_vec, r)
        V = math.sqrt(va @ va)
        cd = float(env.cd) if np.isscalar(env.cd) else float(np.interp(V / snd, env.cd[0], env.cd[1]))
        acc = acc - 0.5 * rho * cd * env.area_m2 * V / m * va
    if u is not None:
        acc = acc + (thrust - p * exit_area) / m * u
    return acc


def _direction(w0, w1, s):
    """The normalised linear direction ``(w0 + (w1 - w0) s) / |...|``."""
    w = w0 + (w1 - w0) * s
    return w / math.sqrt(w @ w)


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------
@dataclass
class AscentReplay:
    """The control history re-flown by an independent integrator (:func:`replay_ascent`).

    Attributes
    ----------
    method : str
        ``"DOP853"`` (scipy ``solve_ivp``, interval by interval).
    rtol : float
        Its relative tolerance.
    final : ndarray (7,)
        Final position (m), velocity (m/s), mass (kg; integrated, ``m' = -mdot``).
    position_diff, velocity_diff, mass_diff : float
        ``|r - r_nlp|`` (m), ``|v - v_nlp|`` (m/s), ``m - m_nlp`` (kg) at the end.
    elements, element_errors : dict
        Elements of the final state (:func:`rv_to_elements`) and their errors against the target
        (:func:`element_errors`).
    min_altitude : float
        Lowest altitude over the dense output (m; every accepted step).
    nfev : int
        Right-hand-side evaluations.
    """

    method: str
    rtol: float
    final: np.ndarray
    position_diff: float
    velocity_diff: float
    mass_diff: float
    elements: dict
    element_errors: dict
    min_altitude: float
    nfev: int


@dataclass
class AscentResult:
    """The solution of :func:`solve_ascent` (converged or not: it never raises on that).

    Attributes
    ----------
    converged : bool
        Ipopt reported success.
    status : str
        Ipopt's return status (or the exception's text, if an evaluation failed).
    iterations : int
        Ipopt iterations.
    build_time, solve_time, replay_time : float
        Wall time of building the NLP, of Ipopt, of the replay, s.
    final_mass : float
        ``m(t_f)``, kg (the objective).
    time_of_flight : float
        ``t_f``, s from ``t = 0``.
    last_duration : float
        The free last burn's duration, s.
    residual_propellant : float
        Propellant left in the last stage at ``t_f``, kg (``propellant_kg - mdot D_last``; nan
        when the phase has no ``propellant_kg``).
    boundary_masses : ndarray (nph, 3)
        Per phase: the mass before its drop, at its start (after the drop) and at its end, kg.
    t, position, velocity, mass, direction, phase : ndarray
        Node histories: time (s), ECI position (m, (n, 3)), velocity (m/s, (n, 3)), mass (kg),
        unit thrust direction ((n, 3), nan in coasts), phase index.  A node shared by two
        phases appears twice (its mass and direction may differ across the boundary).
    elements, element_errors : dict
        Elements of the NLP's final state (:func:`rv_to_elements`) and their errors
        (:func:`element_errors`: m, -, rad).
    residuals : dict
        The terminal conditions' residuals at the NLP's final state: ``h_x, h_y, h_z`` (m^2/s),
        ``e_p, e_q`` (-) (:data:`TERMINAL`).
    min_altitude : float
        Lowest node altitude, m.
    n_intervals, step : int, float
        Shooting intervals, longest RK4 step (s).
    intervals : dict of ndarray
        The control history interval by interval: ``t0``, ``h`` (s), ``phase``, ``nsub``,
        ``w0``, ``w1`` ((n, 3): the direction at each interval's ends; nan in coasts).
    replay : AscentReplay or None
        The independent re-flight (None if not asked for).
    passes : list of str
        The Ipopt solves made (with or without the altitude floor; ``altitude_floor="auto"`` may
        make two, ``iterations`` is their sum).
    floor_margin : float
        Lowest altitude above the floor over the RK4 step ends, m (nan without a floor; a floor
        that binds shows about 0, to Ipopt's tolerance: 1e-3 m).
    problem : dict
        The arguments solved (``phases``, ``environment``, ``start``, ``target``).
    """

    converged: bool
    status: str
    iterations: int
    build_time: float
    solve_time: float
    final_mass: float
    time_of_flight: float
    last_duration: float
    residual_propellant: float
    boundary_masses: np.ndarray
    t: np.ndarray = field(repr=False)
    position: np.ndarray = field(repr=False)
    velocity: np.ndarray = field(repr=False)
    mass: np.ndarray = field(repr=False)
    direction: np.ndarray = field(repr=False)
    phase: np.ndarray = field(repr=False)
    elements: dict = field(default_factory=dict)
    element_errors: dict = field(default_factory=dict)
    residuals: dict = field(default_factory=dict)
    min_altitude: float = math.nan
    n_intervals: int = 0
    step: float = 0.0
    intervals: dict = field(default_factory=dict, repr=False)
    replay: AscentReplay | None = None
    replay_time: float = 0.0
    passes: list = field(default_factory=list)
    floor_margin: float = math.nan
    problem: dict = field(default_factory=dict, repr=False)

    def direction_at(self, t):
        """The thrust direction at time ``t`` (s): unit (3,), nan in a coast (the control as flown)."""
        iv = self.intervals
        k = int(np.clip(np.searchsorted(iv["t0"], t, side="right") - 1, 0, iv["t0"].size - 1))
        if np.isnan(iv["w0"][k, 0]):
            return np.full(3, np.nan)
        return _direction(iv["w0"][k], iv["w1"][k], float(np.clip((t - iv["t0"][k]) / iv["h"][k], 0.0, 1.0)))

    def summary(self):
        """The headline figures as a flat dict (SI; element angles in rad)."""
        d = {"converged": self.converged, "status": self.status, "iterations": self.iterations,
             "build_time": self.build_time, "solve_time": self.solve_time, "final_mass": self.final_mass,
             "time_of_flight": self.time_of_flight, "last_duration": self.last_duration,
             "residual_propellant": self.residual_propellant, "n_intervals": self.n_intervals,
             "step": self.step, "min_altitude": self.min_altitude}
        d.update({f"res_{k}": v for k, v in self.residuals.items()})
        d.update({f"err_{k}": v for k, v in self.element_errors.items()})
        if self.replay is not None:
            d.update({"replay_position_diff": self.replay.position_diff,
                      "replay_velocity_diff": self.replay.velocity_diff,
                      "replay_mass_diff": self.replay.mass_diff})
            d.update({f"replay_err_{k}": v for k, v in self.replay.element_errors.items()})
        return d


# ---------------------------------------------------------------------------------------------
# The grid, the guess
# ---------------------------------------------------------------------------------------------
def _as_phases(phases):
    """Phases as :class:`Phase` (mappings accepted), checked: at least one, only the last free, and
    it a burn."""
    out = [p if isinstance(p, Phase) else Phase(**dict(p)) for p in phases]
    if not out:
        raise ValueError("phases: at least one phase is needed")
    if any(p.free for p in out[:-1]):
        raise ValueError("phases: only the last phase may be free")
    if not out[-1].burn:
        raise ValueError("phases: the last phase must be a burn (its end is the insertion)")
    return out


def _as(obj, cls):
    """``obj`` as ``cls`` (a mapping of its fields accepted)."""
    if isinstance(obj, cls):
        return obj
    if isinstance(obj, Mapping):
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in obj.items() if k in names})
    raise TypeError(f"expected {cls.__name__} or a mapping of its fields, got {type(obj).__name__}")


def boundary_masses(phases, m0):
    """Per phase: mass before its drop, at its start and at its end (kg); the free last burn at
    its longest (its end is then the lower bound of the final mass).  Exact: they follow from the
    data, not from the solve."""
    phases = [p if isinstance(p, Phase) else Phase(**dict(p)) for p in phases]
    out = np.zeros((len(phases), 3))
    m = float(m0)
    for k, p in enumerate(phases):
        out[k, 0] = m
        m -= p.mass_drop_kg
        out[k, 1] = m
        D = p.max_duration if p.free else float(p.duration_s)
        m -= p.mass_flow_kg_s * D
        out[k, 2] = m
    return out


@dataclass
class _Grid:
    dur: np.ndarray  # phase durations, s (the free one's: its reference)
    N: np.ndarray  # intervals per phase
    nsub: np.ndarray  # RK4 steps per interval
    t0: np.ndarray  # phase start times (with the reference duration), s
    m_start: np.ndarray  # mass at each phase's start after its drop, kg
    ntot: int


def _grid(phases, m0, T_ref, n_intervals, step):
    dur = np.array([T_ref if p.free else float(p.duration_s) for p in phases])
    N = _allocate(dur, int(n_intervals))
    nsub = np.maximum(1, np.ceil(dur / N / step - 1e-9).astype(int))
    t0 = np.concatenate([[0.0], np.cumsum(dur)[:-1]])
    bm = boundary_masses(phases, m0)
    return _Grid(dur=dur, N=N, nsub=nsub, t0=t0, m_start=bm[:, 1], ntot=int(N.sum()))


def _node_times(g, k, D):
    return g.t0[k] + D * np.arange(int(g.N[k]) + 1) / g.N[k]


def guess_flight(phases, environment, start, target, last_duration, turn_time=None, final_pitch=None, step=1.0):
    """A forward flight of a guessed steering: the NLP's default initial guess.

    The thrust points up the local vertical turned by the angle ``theta(t)`` towards the downrange
    direction of the target plane (``h*/|h*| x r/|r|``): ``theta`` grows linearly from 0 at
    ``t = 0`` to ``final_pitch`` (default 90 deg: horizontal) at ``turn_time`` (default: the end of
    the fixed phases, or half the flight if there are none) and is held after.  Flown with RK4
    (the numpy equations) at ``step`` s.

    Returns
    -------
    callable
        ``(t, r, v) -> unit direction``, and
    ndarray (n, 7), ndarray (n,)
        The flown states (r, v, m) and their times (s), one row per step.
    """
    phases = _as_phases(phases)
    env = _as(environment, Environment)
    hstar = target.vectors(env.mu)[0]
    W = hstar / np.linalg.norm(hstar)
    fixed = sum(float(p.duration_s) for p in phases if not p.free)
    total = fixed + float(last_duration)
    tt = float(turn_time) if turn_time is not None else (fixed if fixed > 0.0 else 0.5 * total)
    th_f = math.radians(90.0) if final_pitch is None else float(final_pitch)

    def steer(t, r, v):
        rh = r / np.linalg.norm(r)
        d = np.cross(W, rh)
        if np.linalg.norm(d) < 1e-9:
            d = np.cross([0.0, 0.0, 1.0], rh)
        d = d / np.linalg.norm(d)
        th = th_f * min(1.0, t / tt) if tt > 0.0 else th_f
        return math.cos(th) * rh + math.sin(th) * d

    s = np.concatenate([start.state, [start.mass_kg]])
    ts, xs = [0.0], [s.copy()]
    t = 0.0
    for p in phases:
        s[6] -= p.mass_drop_kg
        D = float(last_duration) if p.free else float(p.duration_s)
        n = max(1, int(math.ceil(D / step)))
        hs = D / n
        md = p.mass_flow_kg_s

        def f(tt_, y, m):
            u = steer(tt_, y[0:3], y[3:6]) if p.burn else None
            return np.concatenate([y[3:6], acceleration_numpy(env, y[0:3], y[3:6], m, p.thrust_n,
                                                              p.exit_area_m2, u)])
        for _ in range(n):
            y, m = s[:6], s[6]
            k1 = f(t, y, m)
            k2 = f(t + 0.5 * hs, y + 0.5 * hs * k1, m - 0.5 * hs * md)
            k3 = f(t + 0.5 * hs, y + 0.5 * hs * k2, m - 0.5 * hs * md)
            k4 = f(t + hs, y + hs * k3, m - hs * md)
            s[:6] = y + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            s[6] = m - hs * md
            t += hs
            ts.append(t)
            xs.append(s.copy())
    return steer, np.array(xs), np.array(ts)


def _initial_guess(phases, env, start, target, g, T_ref, warm, opts):
    """Node states (6, ntot + 1; unscaled) and node directions (per burn, 3 x (N_k + 1))."""
    Z = np.zeros((6, g.ntot + 1))
    W = []
    node0 = 0
    if warm is not None:
        # the previous solution, phase by phase in normalised time
        for k in range(len(phases)):
            D = T_ref if phases[k].free else g.dur[k]
            sel = warm.phase == k
            tw = warm.t[sel]
            s = (_node_times(g, k, D) - g.t0[k]) / D
            sw = (tw - tw[0]) / max(tw[-1] - tw[0], 1e-12)
            X = np.column_stack([warm.position[sel], warm.velocity[sel]])
            Z[:, node0:node0 + int(g.N[k]) + 1] = np.array([np.interp(s, sw, X[:, j]) for j in range(6)])
            if phases[k].burn:
                U = np.array([np.interp(s, sw, warm.direction[sel][:, j]) for j in range(3)])
                W.append(U / np.linalg.norm(U, axis=0))
            else:
                W.append(None)
            node0 += int(g.N[k])
    else:
        steer, xs, ts = guess_flight(phases, env, start, target, T_ref, turn_time=opts.get("guess_turn_time"),
                                     final_pitch=opts.get("guess_final_pitch"), step=opts.get("guess_step", 1.0))
        for k in range(len(phases)):
            tn = _node_times(g, k, g.dur[k])
            X = np.array([np.interp(tn, ts, xs[:, j]) for j in range(6)])
            Z[:, node0:node0 + int(g.N[k]) + 1] = X
            if phases[k].burn:
                W.append(np.array([steer(tn[j], X[0:3, j], X[3:6, j]) for j in range(tn.size)]).T)
            else:
                W.append(None)
            node0 += int(g.N[k])
    Z[:, 0] = start.state
    return Z, W


# ---------------------------------------------------------------------------------------------
# The solver
# ---------------------------------------------------------------------------------------------
def _check(n_intervals, step, nph):
    if isinstance(n_intervals, bool) or not isinstance(n_intervals, (int, np.integer)):
        raise TypeError(f"n_intervals must be an integer, got {n_intervals!r}")
    if n_intervals < nph:
        raise ValueError(f"n_intervals must be at least the number of phases ({nph}), got {n_intervals}")
    step = float(step)
    if not (step > 0.0 and math.isfinite(step)):
        raise ValueError(f"step must be a positive number of seconds, got {step!r}")
    return step


def solve_ascent(phases, environment, start, target, n_intervals=60, step=4.0, warm=None, options=None):
    """Maximise the final mass over a phase list to an element target (see the module docstring).

    Parameters
    ----------
    phases : sequence of Phase (or mappings of its fields)
        The flight in time order; only the last may be free (``free=True``), and it must burn.
    environment : Environment (or a mapping)
        Gravity, rotation, atmosphere, drag.
    start : Start (or a mapping)
        State and mass at ``t = 0``, the altitude floor (:func:`pad_start` for a pad).
    target : ElementTarget or CircularTarget
        The orbit, the true anomaly free.
    n_intervals : int
        Shooting intervals over the whole flight (in proportion to the phases' durations, at
        least one each).  Default 60: about 15 s each on Delta III (the control is linear over
        each; 60 intervals deliver 7529.7 kg within 0.01 kg of finer grids, docs/optimal-reference.md).
    step : float
        Longest RK4 step inside an interval, s (default 4).
    warm : AscentResult, optional
        A previous solution to start from (its histories interpolated onto this grid, phase by
        phase in normalised time; its last burn's duration the reference); default the forward
        flight of :func:`guess_flight`.
    options : dict, optional
        ``tol`` (Ipopt's, default 1e-10), ``max_iter`` (500), ``print_level`` (0), ``replay``
        (True: run :func:`replay_ascent`), ``replay_rtol`` (1e-12), ``last_duration`` (the free
        burn's reference and first guess, s; default 0.9 of its bound), ``guess_turn_time``,
        ``guess_final_pitch`` (rad), ``guess_step`` (:func:`guess_flight`), ``altitude_floor``
        (``"always"``, the default: the floor is in the NLP; ``"auto"``: solved without it first,
        and again with it from that solution only if the solution goes below it -- the same
        optimum, fewer iterations where it does not bind), and any ``"ipopt.*"`` option passed on
        (``"ipopt.mu_strategy"`` is ``"adaptive"`` unless given).

    Returns
    -------
    AscentResult
        Always returned; ``converged`` and ``iterations`` say how Ipopt ended.

    Raises
    ------
    ValueError, TypeError
        Bad arguments only (a phase list that is not a problem, ``n_intervals`` below the number
        of phases, a non-positive step).
    """
    opts = dict(options or {})
    t_build = time.perf_counter()
    phases = _as_phases(phases)
    env = _as(environment, Environment)
    start = _as(start, Start)
    step = _check(n_intervals, step, len(phases))
    floor = str(opts.get("altitude_floor", "always"))
    if floor not in ("auto", "always"):
        raise ValueError(f"options: altitude_floor must be 'auto' or 'always', got {floor!r}")
    last = phases[-1]
    T_max = last.max_duration if last.free else float(last.duration_s)
    T_ref = float(warm.last_duration) if warm is not None else float(opts.get("last_duration", 0.9 * T_max))
    T_ref = min(T_ref, T_max)
    g = _grid(phases, start.mass_kg, T_ref, n_intervals, step)
    ca = _ca()
    nlp = _transcribe(ca, phases, env, start, target, g, T_ref, T_max)
    x0 = _guess_vector(phases, env, start, target, g, T_ref, warm, opts)

    ip = {"ipopt.print_level": int(opts.get("print_level", 0)), "print_time": False, "ipopt.sb": "yes",
          "ipopt.tol": float(opts.get("tol", 1e-10)), "ipopt.max_iter": int(opts.get("max_iter", 500)),
          "ipopt.mu_strategy": "adaptive", "error_on_fail": False}
    ip.update({k: v for k, v in opts.items() if k.startswith("ipopt.")})
    with_floor = floor == "always" and nlp["floor"] is not None
    build_time = time.perf_counter() - t_build
    solve_time = 0.0
    iters = 0
    passes = []
    while True:
        t0 = time.perf_counter()
        xs, converged, status, it = _ipopt_solve(ca, nlp, with_floor, x0, ip)
        solve_time += time.perf_counter() - t0
        iters += max(it, 0)
        passes.append("with the altitude floor" if with_floor else "without the altitude floor")
        if with_floor or nlp["floor"] is None or not converged:
            break
        # the floor was left out; impose it (from this solution) only if the solution breaks it
        low = float(np.min(np.asarray(nlp["radii_fn"](xs)).ravel())) - nlp["r_floor"]
        if low >= -1e-9:
            break
        with_floor = True
        x0 = xs
    res = _result(phases, env, start, target, g, xs, T_ref, converged, status, iters, build_time, solve_time,
                  step)
    res.passes = passes
    if nlp["floor"] is not None:
        res.floor_margin = (float(np.min(np.asarray(nlp["radii_fn"](xs)).ravel())) - nlp["r_floor"]) * L_SCALE
    if opts.get("replay", True):
        t1 = time.perf_counter()
        res.replay = replay_ascent(res, rtol=float(opts.get("replay_rtol", 1e-12)))
        res.replay_time = time.perf_counter() - t1
    return res


def _transcribe(ca, phases, env, start, target, g, T_ref, T_max):
    """The NLP of :func:`solve_ascent`: variables, objective, constraints and bounds.

    Variables: the scaled node states ``Z`` (6 x (ntot + 1)), the node directions of every burn
    ``W_k`` (3 x (N_k + 1)), and ``tau = D_last / T_ref`` if the last burn is free.  Equality
    constraints: continuity of the state at every node (:func:`_interval_function`), ``|w|^2 = 1``
    at every direction node, the five terminal conditions (scaled by ``sqrt(mu re)`` and 1).  The
    altitude floor, kept apart (``floor``): ``|r| / L_SCALE - r_floor >= 0`` at the end of every RK4
    step.  Objective ``-m(t_f) / m_last`` (``m_last``: the mass at the last phase's start).
    """
    hstar, Pst, Qst, estar = target.vectors(env.mu)
    nph = len(phases)
    last = phases[-1]
    Z = ca.MX.sym("Z", 6, g.ntot + 1)
    U = [ca.MX.sym(f"W{k}", 3, int(g.N[k]) + 1) if phases[k].burn else None for k in range(nph)]
    tau = ca.MX.sym("tau")
    D_last = T_ref * tau if last.free else float(last.duration_s)
    cons = []
    radii = []
    cache = {}
    node0 = 0
    for k, p in enumerate(phases):
        n_k = int(g.N[k])
        Dk = D_last if k == nph - 1 else float(g.dur[k])
        h_k = Dk / n_k
        fn = _interval_function(env, int(g.nsub[k]), p.burn, float(p.exit_area_m2), cache).map(n_k)
        j = np.arange(n_k).reshape(1, -1)
        if k == nph - 1 and last.free:
            m_iv = g.m_start[k] - p.mass_flow_kg_s * h_k * ca.DM(j)
            h_row = ca.repmat(h_k, 1, n_k)
        else:
            m_iv = ca.DM(g.m_start[k] - p.mass_flow_kg_s * float(h_k) * j)
            h_row = ca.DM(np.full((1, n_k), float(h_k)))
        if p.burn:
            w0, w1 = U[k][:, 0:n_k], U[k][:, 1:n_k + 1]
            cons.append(ca.vec(ca.sum1(U[k] ** 2) - 1.0))
        else:
            w0 = w1 = ca.DM.zeros(3, n_k)
        Zend, rad = fn(Z[:, node0:node0 + n_k], m_iv, h_row, ca.DM(np.full((1, n_k), p.thrust_n)),
                       ca.DM(np.full((1, n_k), p.mass_flow_kg_s)), w0, w1)
        cons.append(ca.vec(Zend - Z[:, node0 + 1:node0 + n_k + 1]))
        radii.append(ca.vec(rad))
        node0 += n_k
    rf = L_SCALE * Z[0:3, g.ntot]
    vf = V_SCALE * Z[3:6, g.ntot]
    hf = ca.cross(rf, vf)
    ef = ca.cross(vf, hf) / env.mu - rf / ca.norm_2(rf)
    cons.append(ca.vertcat((hf - ca.DM(hstar)) / math.sqrt(env.mu * env.re), ca.dot(ef, ca.DM(Pst)) - estar,
                           ca.dot(ef, ca.DM(Qst))))
    m_f = g.m_start[-1] - last.mass_flow_kg_s * D_last
    w = [ca.vec(Z)] + [ca.vec(U[k]) for k in range(nph) if phases[k].burn] + ([tau] if last.free else [])
    wsym = ca.vertcat(*w)
    radii = ca.vertcat(*radii)
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    lbZ = np.full((6, g.ntot + 1), -np.inf)
    ubZ = np.full((6, g.ntot + 1), np.inf)
    lbZ[:, 0] = ubZ[:, 0] = start.state / sc
    nw = [3 * (int(g.N[k]) + 1) for k in range(nph) if phases[k].burn]
    lbx = [lbZ.ravel(order="F")] + [np.full(n, -1.5) for n in nw]
    ubx = [ubZ.ravel(order="F")] + [np.full(n, 1.5) for n in nw]
    if last.free:
        lbx.append([1e-3 / T_ref])
        ubx.append([T_max / T_ref])
    floor = None if start.min_altitude_m is None else radii
    return {"x": wsym, "f": -m_f / g.m_start[-1], "g": ca.vertcat(*cons), "floor": floor,
            "r_floor": (env.re + float(start.min_altitude_m or 0.0)) / L_SCALE,
            "radii_fn": ca.Function("radii", [wsym], [radii]),
            "lbx": np.concatenate(lbx), "ubx": np.concatenate(ubx)}


def _guess_vector(phases, env, start, target, g, T_ref, warm, opts):
    """The initial guess in the NLP's variables' order (:func:`_initial_guess`, scaled)."""
    Zg, Wg = _initial_guess(phases, env, start, target, g, T_ref, warm, opts)
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    x0 = [(Zg / sc[:, None]).ravel(order="F")] + [Wg[k].ravel(order="F") for k in range(len(phases))
                                                   if phases[k].burn]
    if phases[-1].free:
        x0.append([1.0])
    return np.concatenate(x0)


def _ipopt_solve(ca, nlp, with_floor, x0, ip):
    """One Ipopt solve of the NLP (with or without the altitude floor): ``(x, converged, status,
    iterations)``; an evaluation error is a non-converged result, not an exception."""
    gsym = nlp["g"]
    lbg = np.zeros(gsym.numel())
    ubg = np.zeros(gsym.numel())
    if with_floor:
        gsym = ca.vertcat(gsym, nlp["floor"] - nlp["r_floor"])
        lbg = np.concatenate([lbg, np.zeros(nlp["floor"].numel())])
        ubg = np.concatenate([ubg, np.full(nlp["floor"].numel(), np.inf)])
    solver = ca.nlpsol("ascent", "ipopt", {"x": nlp["x"], "f": nlp["f"], "g": gsym}, ip)
    try:
        sol = solver(x0=x0, lbx=nlp["lbx"], ubx=nlp["ubx"], lbg=lbg, ubg=ubg)
        st = solver.stats()
        return (np.asarray(sol["x"]).ravel(), bool(st.get("success", False)), str(st.get("return_status", "")),
                int(st.get("iter_count", -1)))
    except RuntimeError as exc:  # an evaluation error Ipopt could not recover from
        return np.asarray(x0, dtype=float), False, f"error: {exc}", -1


def _result(phases, env, start, target, g, xs, T_ref, converged, status, iters, build_time, solve_time, step):
    """The :class:`AscentResult` of the solution vector ``xs``."""
    nph = len(phases)
    nz = 6 * (g.ntot + 1)
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    X = xs[:nz].reshape((6, g.ntot + 1), order="F").T * sc
    off = nz
    Ws = []
    for k in range(nph):
        if phases[k].burn:
            n_u = 3 * (int(g.N[k]) + 1)
            Ws.append(xs[off:off + n_u].reshape((3, int(g.N[k]) + 1), order="F").T)
            off += n_u
        else:
            Ws.append(None)
    last = phases[-1]
    D_last = float(xs[off]) * T_ref if last.free else float(last.duration_s)
    durs = np.array([D_last if k == nph - 1 else g.dur[k] for k in range(nph)])
    rows = {k: [] for k in ("t", "position", "velocity", "mass", "direction", "phase")}
    iv = {k: [] for k in ("t0", "h", "phase", "nsub", "w0", "w1")}
    bm = np.zeros((nph, 3))
    node0 = 0
    t_start = 0.0
    m = float(start.mass_kg)
    for k, p in enumerate(phases):
        n_k = int(g.N[k])
        h_k = durs[k] / n_k
        j = np.arange(n_k + 1)
        bm[k, 0] = m
        m -= p.mass_drop_kg
        bm[k, 1] = m
        rows["t"].append(t_start + h_k * j)
        rows["position"].append(X[node0:node0 + n_k + 1, 0:3])
        rows["velocity"].append(X[node0:node0 + n_k + 1, 3:6])
        rows["mass"].append(m - p.mass_flow_kg_s * h_k * j)
        Wn = Ws[k] / np.linalg.norm(Ws[k], axis=1)[:, None] if p.burn else np.full((n_k + 1, 3), np.nan)
        rows["direction"].append(Wn)
        rows["phase"].append(np.full(n_k + 1, k))
        iv["t0"].append(t_start + h_k * j[:-1])
        iv["h"].append(np.full(n_k, h_k))
        iv["phase"].append(np.full(n_k, k))
        iv["nsub"].append(np.full(n_k, int(g.nsub[k])))
        Wr = Ws[k] if p.burn else np.full((n_k + 1, 3), np.nan)
        iv["w0"].append(Wr[:-1])
        iv["w1"].append(Wr[1:])
        m -= p.mass_flow_kg_s * durs[k]
        bm[k, 2] = m
        t_start += durs[k]
        node0 += n_k
    rows = {k: np.concatenate(v) for k, v in rows.items()}
    iv = {k: np.concatenate(v) for k, v in iv.items()}
    rF, vF = X[-1, 0:3], X[-1, 3:6]
    el = rv_to_elements(rF, vF, env.mu)
    hstar, Pst, Qst, estar = target.vectors(env.mu)
    hf, ef = orbit_vectors(rF, vF, env.mu)
    residuals = dict(zip(TERMINAL, [*(hf - hstar), float(ef @ Pst - estar), float(ef @ Qst)]))
    resid_prop = (float(last.propellant_kg) - last.mass_flow_kg_s * D_last) if last.propellant_kg is not None \
        else math.nan
    alt = np.linalg.norm(rows["position"], axis=1) - env.re
    return AscentResult(
        converged=converged, status=status, iterations=iters, build_time=build_time, solve_time=solve_time,
        final_mass=float(m), time_of_flight=float(t_start), last_duration=D_last, residual_propellant=resid_prop,
        boundary_masses=bm, **rows, elements=el, element_errors=element_errors(el, target), residuals=residuals,
        min_altitude=float(alt.min()), n_intervals=g.ntot,
        step=float(np.max(durs / g.N / g.nsub)), intervals=iv,
        problem={"phases": phases, "environment": env, "start": start, "target": target})


def replay_ascent(result, rtol=1e-12, method="DOP853"):
    """Re-fly a solution's control history with scipy's ``solve_ivp`` on the same equations.

    Independent of the NLP's integrator and of CasADi (:func:`reflight`): the equations of the
    module docstring in numpy (:func:`acceleration_numpy`, exact ``|v_a|``), the mass a state
    (``m' = -mdot``, the drops applied at each phase's start), integrated interval by interval (the
    control is smooth inside one: the normalised linear direction of
    :attr:`AscentResult.intervals`).

    Parameters
    ----------
    result : AscentResult
    rtol : float
        Relative tolerance (``atol``: 1e-9 of ``re``, of 1 km/s, of the start mass).
    method : str
        ``solve_ivp``'s method.

    Returns
    -------
    AscentReplay
    """
    pr = result.problem
    env, target = pr["environment"], pr["target"]
    s, hmin, nfev = reflight(pr["phases"], env, pr["start"], result.intervals, rtol=rtol, method=method)
    el = rv_to_elements(s[0:3], s[3:6], env.mu)
    return AscentReplay(method=method, rtol=float(rtol), final=s,
                        position_diff=float(np.linalg.norm(s[0:3] - result.position[-1])),
                        velocity_diff=float(np.linalg.norm(s[3:6] - result.velocity[-1])),
                        mass_diff=float(s[6] - result.mass[-1]), elements=el,
                        element_errors=element_errors(el, target), min_altitude=hmin, nfev=nfev)


def reflight(phases, environment, start, intervals, rtol=1e-12, method="DOP853"):
    """Fly a control history with ``solve_ivp`` on the numpy equations (the replay's integrator).

    Parameters
    ----------
    phases, environment, start
        As :func:`solve_ascent`.
    intervals : dict
        ``t0``, ``h`` (s), ``phase`` (index), ``w0``, ``w1`` ((n, 3): the direction at each
        interval's ends, normalised linear in between; ignored in a coast), as
        :attr:`AscentResult.intervals`; a phase's mass drop is applied at its first interval.
    rtol : float
        Relative tolerance (``atol``: 1e-9 of ``re``, of 1 km/s, of the start mass).
    method : str
        ``solve_ivp``'s method.

    Returns
    -------
    final : ndarray (7,)
        Position (m), velocity (m/s), mass (kg) at the end.
    min_altitude : float
        Lowest altitude at the integrator's accepted steps, m.
    nfev : int
        Right-hand-side evaluations.
    """
    from scipy.integrate import solve_ivp

    phases = _as_phases(phases)
    env = _as(environment, Environment)
    start = _as(start, Start)
    iv = intervals
    s = np.concatenate([start.state, [start.mass_kg]])
    atol = 1e-9 * np.array([env.re] * 3 + [1e3] * 3 + [max(start.mass_kg, 1.0)])
    nfev = 0
    hmin = np.inf
    kprev = -1
    for i in range(np.asarray(iv["t0"]).size):
        k = int(iv["phase"][i])
        p = phases[k]
        if k != kprev:
            s[6] -= p.mass_drop_kg
            kprev = k
        t0, h = float(iv["t0"][i]), float(iv["h"][i])
        w0, w1 = np.asarray(iv["w0"][i], dtype=float), np.asarray(iv["w1"][i], dtype=float)

        def f(t, y, p=p, w0=w0, w1=w1, t0=t0, h=h):
            u = _direction(w0, w1, (t - t0) / h) if p.burn else None
            return np.concatenate([y[3:6], acceleration_numpy(env, y[0:3], y[3:6], y[6], p.thrust_n,
                                                              p.exit_area_m2, u), [-p.mass_flow_kg_s]])
        sol = solve_ivp(f, (t0, t0 + h), s, method=method, rtol=rtol, atol=atol)
        nfev += int(sol.nfev)
        s = sol.y[:, -1].copy()
        hmin = min(hmin, float(np.min(np.linalg.norm(sol.y[0:3], axis=0))) - env.re)
    return s, hmin, nfev


def fly_intervals(phases, environment, start, directions, durations=None, n_intervals=None, step=4.0):
    """Fly a control history with the NLP's own integrator (the CasADi interval functions, evaluated
    numerically): what the transcription computes for given controls.

    Parameters
    ----------
    phases, environment, start
        As :func:`solve_ascent` (a free last phase flies ``durations[-1]``).
    directions : sequence
        Per phase: the node directions ``(N_k + 1, 3)`` (None for a coast), or one (3,) vector held
        over the phase.
    durations : sequence of float, optional
        Per phase, s (default: the fixed durations; a free phase needs it).
    n_intervals : sequence of int, optional
        Intervals per phase (default: from ``directions``' node counts, else 1).
    step : float
        Longest RK4 step, s.

    Returns
    -------
    ndarray (7,)
        The final position (m), velocity (m/s), mass (kg).
    """
    phases = _as_phases(phases)
    env = _as(environment, Environment)
    start = _as(start, Start)
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    z = start.state / sc
    m = float(start.mass_kg)
    cache = {}
    for k, p in enumerate(phases):
        D = float(durations[k]) if durations is not None else float(p.duration_s)
        W = None if directions[k] is None else np.atleast_2d(np.asarray(directions[k], dtype=float))
        if n_intervals is not None:
            n_k = int(n_intervals[k])
        else:
            n_k = W.shape[0] - 1 if (W is not None and W.shape[0] > 1) else 1
        if W is not None and W.shape[0] == 1:
            W = np.repeat(W, n_k + 1, axis=0)
        h = D / n_k
        nsub = max(1, int(math.ceil(h / step - 1e-9)))
        fn = _interval_function(env, nsub, p.burn, float(p.exit_area_m2), cache)
        m -= p.mass_drop_kg
        for j in range(n_k):
            w0 = W[j] if p.burn else np.zeros(3)
            w1 = W[j + 1] if p.burn else np.zeros(3)
            z = np.asarray(fn(z, m, h, p.thrust_n, p.mass_flow_kg_s, w0, w1)[0]).ravel()
            m -= p.mass_flow_kg_s * h
    return np.concatenate([z * sc, [m]])


__all__ = ["AscentReplay", "AscentResult", "CircularTarget", "DELTA_III_PUBLISHED", "ElementTarget",
           "Environment", "P0_SEA_LEVEL", "Phase", "Start", "TERMINAL", "acceleration_casadi",
           "acceleration_numpy", "air_casadi", "boundary_masses", "delta_iii_problem", "element_errors",
           "elements_to_rv", "fly_intervals", "guess_flight", "orbit_vectors", "pad_start", "reflight",
           "replay_ascent", "rv_to_elements", "solve_ascent"]


def ascent_problem(rec):
    """The :func:`solve_ascent` problem of a run record of vehicle description 2 (the truth's vehicle).

    The phases follow from the record's engine sets and events (:func:`core.flight.sequence.sequence_phases`),
    the last burn free (at most its burn time and its propellant); a thrust table's phases carry
    their mean thrust (:func:`core.flight.sequence.sequence_phases` splits them at every table
    point); the environment and start are the record's, resolved in ECI (the simulation frame's
    axes, :func:`core.models.frames.axes_eci`), the start's altitude floor 0; the target the record's
    elements (argp fixed: :class:`ElementTarget`).

    Parameters
    ----------
    rec : record or ndarray (1,) of :data:`core.params.RUN_DTYPE` with ``v2 == 1``

    Returns
    -------
    dict
        ``phases``, ``environment``, ``start``, ``target``.

    Raises
    ------
    ValueError
        The record is not of description 2, its target is not an orbit by its elements with its
        periapsis fixed, or the drag has scales other than 1 (what the optimum does not model).
    """
    from ..flight.sequence import NPHASES_V2, sequence_phases
    from ..models.frames import axes_eci
    from ..models.propulsion import NPH, PH_AE, PH_F, PH_MDOT, PH_STAGE, PH_T0, PH_T1
    from ..params import ATMO_EXPONENTIAL, ATMO_US1976, MAX_GROUPS, TGT_ELEMENTS

    r = np.atleast_1d(rec)[0]
    if int(r["v2"]) != 1:
        raise ValueError("ascent_problem: the record is not of vehicle description 2 (engine sets, events)")
    if int(r["tgt_kind"]) != TGT_ELEMENTS or int(r["tgt_argp_free"]) != 0:
        raise ValueError("ascent_problem: the optimum needs a target by its elements with its periapsis fixed")
    ph = np.zeros((NPHASES_V2, NPH))
    jett = np.zeros(NPHASES_V2)
    t_ign = np.zeros(MAX_GROUPS)
    t_bo = np.zeros(MAX_GROUPS)
    n = sequence_phases(r, r["gr_prop"], r["gr_mdot"], r["gr_tvac"], r["gr_dry"], True, ph, jett, t_ign, t_bo)
    phases = []
    drop = 0.0
    last = max(k for k in range(1, n) if ph[k, PH_MDOT] > 0.0)
    for k in range(1, last + 1):
        d = float(ph[k, PH_T1] - ph[k, PH_T0])
        if d <= 0.0:
            drop += float(jett[k])
            continue
        common = dict(thrust_n=float(ph[k, PH_F]), mass_flow_kg_s=float(ph[k, PH_MDOT]),
                      exit_area_m2=float(ph[k, PH_AE]), mass_drop_kg=drop, name=f"phase {k}")
        if k == last:
            g = int(ph[k, PH_STAGE])
            phases.append(Phase(free=True, max_duration_s=d, propellant_kg=float(ph[k, PH_MDOT]) * d, **common))
        else:
            phases.append(Phase(duration_s=d, **common))
        drop = float(jett[k])
    if float(r["rho_scale"]) != 1.0 or float(r["cd_scale"]) != 1.0:
        raise ValueError("ascent_problem: the optimum models no density or drag scale (rho_scale, cd_scale = 1)")
    kind = int(r["atmo_on"])
    atmo = (("exponential", float(r["rho0"]), float(r["h_scale"])) if kind == ATMO_EXPONENTIAL
            else ("us1976",) if kind == ATMO_US1976 else ("none",))
    ncd = int(r["n_cd"])
    cd = float(r["cd_val"][0]) if ncd == 1 else (np.array(r["cd_mach"][:ncd]), np.array(r["cd_val"][:ncd]))
    ax = axes_eci(float(r["lat"]), float(r["lon"]), float(r["azimuth"]))  # rows: the xyz axes in ECI
    omega = float(np.linalg.norm(r["omega"])) if int(r["rot_on"]) else 0.0
    env = Environment(mu=float(r["mu"]), re=float(r["re"]), omega=omega, atmosphere=atmo, cd=cd,
                      area_m2=float(r["area"]))
    start = Start(tuple(ax.T @ np.asarray(r["r0"])), tuple(ax.T @ np.asarray(r["v0"])), float(r["m0"]), 0.0)
    h = ax.T @ np.asarray(r["tgt_h"])
    p = ax.T @ np.asarray(r["tgt_p"])
    i = math.acos(max(-1.0, min(1.0, h[2])))
    raan = math.atan2(h[0], -h[1]) % (2.0 * math.pi)
    node = np.array([math.cos(raan), math.sin(raan), 0.0])
    argp = math.atan2(float(np.dot(np.cross(node, p), h)), float(np.dot(node, p))) % (2.0 * math.pi)
    target = ElementTarget(float(r["tgt_a"]), float(r["tgt_e"]), i, raan, argp)
    return {"phases": phases, "environment": env, "start": start, "target": target}
