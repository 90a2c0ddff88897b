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
``[D_min, D_max]``: the last burn, a coast of free length, a burn of a stage that burns again
later -- a restart), burns with vacuum thrust ``F_k`` (N) and mass flow ``mdot_k`` (kg/s) (both 0
in a coast) and drops ``mdrop_k`` (kg) at its start::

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

Coasts and restarts.  The burns of one ``stage`` share its load: ``sum_b mdot_b D_b + sum_b
m_ign,b <= propellant_kg`` (an inequality when more than one of them is free); a burn's
ignition cost (a restart's ullage and start) is ``m_ign`` (kg, dropped at its start) and
``t_ign`` (s, unpowered, before its thrust).  The objective, ``m(t_f) = m_0 - sum mdrop -
sum mdot_b D_b - sum m_ign``, is then the least total propellant.  Path constraints beyond the
start's floor: :class:`AltitudeFloor` (``|r| >= Re + h_min`` from a named phase on) and
:class:`CoastPerigee` (the osculating perigee radius ``r_p = |h|^2 / (mu (1 + |e|)) >= Re +
h_p`` of coast arcs).  A coast in vacuum is the exact conic (:mod:`core.reference.kepler`: the
universal anomaly ``chi`` of each coast interval a variable, Kepler's time equation a constraint,
the Lagrange coefficients giving the end state, which conserves ``h`` and the energy for any
``chi``); a floor on it is imposed at ``coast_samples`` points of its radius ``r(chi)``.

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
from . import kepler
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
        Fixed duration, s (every phase that is not free).
    free : bool
        The duration is free, within ``[min_duration_s, max_duration]``: a burn (its length, and so
        its propellant, chosen by the optimum; bounded by its stage's load) or a coast (a coast of
        free length between burns).  A free burn that is not the last must share its stage with a
        later burn (a restart: its propellant stays on board for the next burn; an earlier stage cut
        short would carry its unburned propellant, which the fixed drop masses do not model).
    min_duration_s, max_duration_s : float, optional
        Bounds of a free phase's duration, s.  ``min_duration_s`` defaults to 1 ms for a burn and 0
        for a coast; ``max_duration_s`` to the burn's propellant (``propellant_kg / mdot``) or, for a
        coast, none.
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
        Propellant of the burn's stage, kg: with ``stage`` unset, the burn's own load (its duration
        at most ``propellant_kg / mass_flow_kg_s``); with ``stage`` set, the load that stage's burns
        share (given on one or more of them, the same value wherever given).  What is left is the
        result's ``residual_propellant`` (last phase) and ``stages[...]["residual"]``.
    stage : str, optional
        The stage a burn draws on.  Burns of one stage (a stage that is restarted) share its load:
        the sum of their propellant, ignition costs included, is at most ``propellant_kg``.
    ignition_propellant_kg, ignition_time_s : float
        The cost of this burn's ignition (a restart: ullage and start), stated per ignition:
        propellant taken from the stage at the burn's start (dropped from the mass there and counted
        against the stage's load), and a fixed time before the thrust starts (flown unpowered, as a
        coast, part of this phase; the thrust then lasts the phase's free or fixed duration).
    propagator : {"auto", "rk4", "kepler"}
        A coast's integrator in the NLP: ``"rk4"`` the RK4 steps of the burns (the full model,
        drag included); ``"kepler"`` the exact two-body conic (universal variable,
        :mod:`core.reference.kepler`; no drag: a vacuum coast, which in the 1976 atmosphere is
        exact above 86 km); ``"auto"``: Kepler for a free coast when the environment has no drag,
        RK4 otherwise.  The replay flies every coast on the full model.
    guess_duration_s : float, optional
        The initial guess of a free phase's duration, s (default: from the guessed flight,
        :func:`solve_ascent`).
    name : str
        A label (the name an :class:`AltitudeFloor` or :class:`CoastPerigee` refers to).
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
    min_duration_s: float | None = None
    stage: str | None = None
    ignition_propellant_kg: float = 0.0
    ignition_time_s: float = 0.0
    propagator: str = "auto"
    guess_duration_s: float | None = None

    def __post_init__(self):
        for k in ("thrust_n", "mass_flow_kg_s", "exit_area_m2", "mass_drop_kg", "ignition_propellant_kg",
                  "ignition_time_s"):
            x = float(getattr(self, k))
            if not (math.isfinite(x) and x >= 0.0):
                raise ValueError(f"phase {self.name!r}: {k} must be a finite number >= 0, got {x!r}")
        if (self.thrust_n > 0.0) != (self.mass_flow_kg_s > 0.0):
            raise ValueError(f"phase {self.name!r}: a burn has thrust and mass flow, a coast neither")
        if self.propagator not in ("auto", "rk4", "kepler"):
            raise ValueError(f"phase {self.name!r}: propagator must be 'auto', 'rk4' or 'kepler', "
                             f"got {self.propagator!r}")
        if self.burn and self.propagator == "kepler":
            raise ValueError(f"phase {self.name!r}: the Kepler propagator is for coasts, not burns")
        if not self.burn:
            for k in ("propellant_kg", "stage"):
                if getattr(self, k) is not None:
                    raise ValueError(f"phase {self.name!r}: a coast has no {k}")
            if self.ignition_propellant_kg > 0.0 or self.ignition_time_s > 0.0:
                raise ValueError(f"phase {self.name!r}: an ignition cost belongs to a burn, not a coast")
        if self.propellant_kg is not None and not (float(self.propellant_kg) >= 0.0
                                                   and math.isfinite(self.propellant_kg)):
            raise ValueError(f"phase {self.name!r}: propellant_kg must be a finite number >= 0, "
                             f"got {self.propellant_kg!r}")
        if self.free:
            if self.duration_s is not None:
                raise ValueError(f"phase {self.name!r}: a free phase takes min_duration_s and max_duration_s, "
                                 f"not duration_s")
            if self.burn and self.max_duration_s is None and self.propellant_kg is None and self.stage is None:
                raise ValueError(f"phase {self.name!r}: a free burn needs max_duration_s, propellant_kg or a "
                                 f"stage (whose load another of its burns gives)")
            if self.burn and self.propellant_kg is not None and self.ignition_propellant_kg > float(self.propellant_kg):
                raise ValueError(f"phase {self.name!r}: its ignition takes {self.ignition_propellant_kg:g} kg, more "
                                 f"than its stage's load of {float(self.propellant_kg):g} kg (no propellant left "
                                 f"for the burn)")
            lo = self.min_duration
            hi = self.max_duration
            if not (math.isfinite(lo) and lo >= 0.0) or (self.max_duration_s is not None
                                                         and not float(self.max_duration_s) > 0.0):
                raise ValueError(f"phase {self.name!r}: min_duration_s must be >= 0 and max_duration_s > 0, "
                                 f"got {self.min_duration_s!r}, {self.max_duration_s!r}")
            if not lo <= hi:
                raise ValueError(f"phase {self.name!r}: min_duration_s ({lo:g} s) is above the longest "
                                 f"duration ({hi:g} s: max_duration_s or the propellant's burn time)")
            if self.guess_duration_s is not None and not (lo <= float(self.guess_duration_s) <= hi):
                raise ValueError(f"phase {self.name!r}: guess_duration_s {self.guess_duration_s!r} is outside "
                                 f"[{lo:g}, {hi:g}] s")
        else:
            if self.duration_s is None or not (float(self.duration_s) > 0.0 and math.isfinite(self.duration_s)):
                raise ValueError(f"phase {self.name!r}: duration_s must be a positive number of seconds "
                                 f"(or free=True with max_duration_s), got {self.duration_s!r}")
            for k in ("min_duration_s", "max_duration_s", "guess_duration_s"):
                if getattr(self, k) is not None:
                    raise ValueError(f"phase {self.name!r}: {k} is for a free phase (free=True)")

    @property
    def burn(self):
        """The phase burns (thrust > 0)."""
        return self.thrust_n > 0.0

    @property
    def min_duration(self):
        """The shortest duration of a free phase, s (default 1 ms for a burn, 0 for a coast)."""
        if self.min_duration_s is not None:
            return float(self.min_duration_s)
        return 1e-3 if self.burn else 0.0

    @property
    def max_duration(self):
        """The longest duration of a free phase, s: ``min(max_duration_s, (propellant_kg -
        ignition_propellant_kg) / mdot)`` (inf for a coast without a bound)."""
        d = math.inf if self.max_duration_s is None else float(self.max_duration_s)
        if self.propellant_kg is not None and self.burn:
            d = min(d, (float(self.propellant_kg) - self.ignition_propellant_kg) / self.mass_flow_kg_s)
        return d


@dataclass(frozen=True)
class AltitudeFloor:
    """A path constraint: no altitude below ``altitude_m`` from the start of the phase named
    ``from_phase`` on (every RK4 step end, every node and the sampled points of every Kepler coast
    from there to the insertion).

    Parameters
    ----------
    altitude_m : float
        Altitude above the spherical Earth (``re``), m.
    from_phase : str
        The name of the phase it starts with (e.g. stage 2's first ignition).
    """

    altitude_m: float
    from_phase: str

    def __post_init__(self):
        if not math.isfinite(float(self.altitude_m)):
            raise ValueError(f"altitude floor: altitude_m must be a finite number, got {self.altitude_m!r}")
        if not isinstance(self.from_phase, str):
            raise ValueError(f"altitude floor: from_phase must be a phase's name, got {self.from_phase!r}")


@dataclass(frozen=True)
class CoastPerigee:
    """A path constraint: the osculating perigee of a coast arc at least ``altitude_m`` above the
    Earth (the coast's conic must not dip into the atmosphere, whether or not the arc flown passes
    its perigee), imposed at every node of the coast (a Kepler coast: its start; the conic is
    fixed).

    Parameters
    ----------
    altitude_m : float
        Perigee altitude above ``re``, m.
    phases : "free", "all" or tuple of str
        The coasts it applies to: every coast of free length (``"free"``, the default: the coasts
        between a stage's burns), every coast (``"all"``: a staging coast of a suborbital stage
        would make the problem infeasible), or the coasts with these names.
    """

    altitude_m: float
    phases: str | tuple = "free"

    def __post_init__(self):
        if not math.isfinite(float(self.altitude_m)):
            raise ValueError(f"coast perigee: altitude_m must be a finite number, got {self.altitude_m!r}")
        if isinstance(self.phases, str) and self.phases not in ("free", "all"):
            raise ValueError(f"coast perigee: phases must be 'free', 'all' or a tuple of phase names, "
                             f"got {self.phases!r}")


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


#: the thesis's vehicle (Tables 2.1, 2.2, 4.1): lift-off mass, payload, stage-1 propellant, the
#: stage-2 load of campaigns/thesis-comparison.toml (kg), mass flow (kg/s), Isp (s), g0 (m/s^2)
THESIS_VEHICLE = {"m0": 6500.0, "payload": 50.0, "stage1_propellant": 4800.0, "stage2_propellant": 1550.0,
                  "mdot": 30.0, "isp": 400.0, "g0": 9.80665}


def thesis_problem(altitude_m=270_000.0, restarts=0, floor_m=100_000.0, stage2_propellant_kg=1550.0, drop_s=5.0,
                   min_coast_s=0.0, max_coast_s=None, ignition_propellant_kg=0.0, ignition_time_s=0.0):
    """The thesis's Table 4.1 case in vacuum, direct or with restarts of stage 2.

    Vehicle (:data:`THESIS_VEHICLE`): 6 500 kg at release, two stages of ``F = mdot g0 Isp`` =
    30 x 9.80665 x 400 = 117 679.8 N, stage 1 burning 160 s (4 800 kg), a 5 s coast, stage 2 with
    ``stage2_propellant_kg`` (1 550 kg: 100 kg of structure and the 50 kg payload left) and nothing
    jettisoned.  Release at 10 km, 300 m/s horizontal, on the ECI equator (position along x,
    velocity along y; a non-rotating Earth of mu = 3.986004418e14 m^3/s^2, Re = 6 378 137 m, no
    atmosphere); ``drop_s`` of free fall to stage-1 ignition.  Target: a circular equatorial orbit
    ``altitude_m`` above Re.  Path constraints: the ground (``Start.min_altitude_m = 0``) and, with
    ``floor_m`` not None, :class:`AltitudeFloor` ``floor_m`` from stage 2's first ignition on (the
    atmosphere the vehicle would not survive skimming: the issue's independent figures use 100 km).

    Parameters
    ----------
    altitude_m : float
        Target altitude, m.
    restarts : int
        Stage-2 restarts (0: direct ascent, one free burn); each adds a free coast and a burn
        (:func:`with_restarts`).
    floor_m : float or None
        Altitude floor from stage-2 ignition on, m.
    stage2_propellant_kg : float or None
        Stage 2's load, kg; None: 1 650 kg (all but the payload: how much an orbit beyond the load
        needs, the "relaxed" bound of :mod:`core.reference.optimal`).
    drop_s : float
        Free fall from release to ignition, s (0: none).
    min_coast_s, max_coast_s, ignition_propellant_kg, ignition_time_s : float
        Passed to :func:`with_restarts`.

    Returns
    -------
    dict
        ``phases``, ``environment``, ``start``, ``target``, ``constraints``, ``options``: the
        arguments of :func:`solve_ascent` (``options``: the direct ascent's guess, ``{}`` with
        restarts; add your own to it, ``{**prob["options"], ...}``).
    """
    v = THESIS_VEHICLE
    thrust = v["mdot"] * v["g0"] * v["isp"]
    re, mu = 6_378_137.0, 3.986004418e14
    load = (v["m0"] - v["stage1_propellant"] - v["payload"]) if stage2_propellant_kg is None \
        else float(stage2_propellant_kg)
    phases = [Phase(duration_s=float(drop_s), name="drop")] if drop_s > 0.0 else []
    phases += [Phase(duration_s=v["stage1_propellant"] / v["mdot"], thrust_n=thrust, mass_flow_kg_s=v["mdot"],
                     name="stage 1"),
               Phase(duration_s=5.0, name="staging coast"),
               Phase(free=True, thrust_n=thrust, mass_flow_kg_s=v["mdot"], propellant_kg=load, name="stage 2")]
    if restarts:
        phases = with_restarts(phases, restarts, min_coast_s=min_coast_s, max_coast_s=max_coast_s,
                               ignition_propellant_kg=ignition_propellant_kg, ignition_time_s=ignition_time_s)
    env = Environment(mu=mu, re=re)
    start = Start((re + 10_000.0, 0.0, 0.0), (0.0, 300.0, 0.0), v["m0"], 0.0)
    target = CircularTarget(re + float(altitude_m), 0.0, 0.0)
    cons = () if floor_m is None else (AltitudeFloor(float(floor_m), phases[-1 - 2 * int(restarts)].name),)
    # the direct ascent's guess: the pitch programme's turn stretched over 300 s (39 deg above the
    # horizontal at stage-1 burnout): 21 Ipopt iterations where the turn by burnout takes 171-267
    opts = {} if restarts else {"guess_turn_time": 300.0}
    return {"phases": phases, "environment": env, "start": start, "target": target, "constraints": cons,
            "options": opts}


def with_restarts(phases, restarts=1, min_coast_s=0.0, max_coast_s=None, ignition_propellant_kg=0.0,
                  ignition_time_s=0.0):
    """A phase list whose last burn is restarted: split into ``restarts + 1`` free burns of its
    stage (sharing its load) with a coast of free length before each restart.

    Parameters
    ----------
    phases : sequence of Phase (or mappings)
        The direct ascent: its last phase a burn (free or fixed) with ``propellant_kg`` or
        ``max_duration_s`` (the load its burns share).
    restarts : int
        Restarts, >= 1.
    min_coast_s, max_coast_s : float or None
        Bounds of each coast's length, s (``max_coast_s`` None: unbounded).
    ignition_propellant_kg, ignition_time_s : float
        The cost of each restart (ullage and start): propellant taken from the stage and an
        unpowered time before the thrust, per restart (:class:`Phase`).

    Returns
    -------
    list of Phase
        The phases before the last; then burn 1 (``"<name> burn 1"``), ``"coast 1"``, ``"<name>
        burn 2"``, ...: every burn free, of stage ``<name>`` (or the last phase's ``stage``), its
        load ``propellant_kg`` (else ``mdot max_duration_s``); every coast free in ``[min_coast_s,
        max_coast_s]``.
    """
    out = _as_phases(phases)
    if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 1:
        raise ValueError(f"with_restarts: restarts must be an integer >= 1, got {restarts!r}")
    last = out[-1]
    load = last.propellant_kg
    if load is None:
        d = last.max_duration_s if last.free else last.duration_s
        load = last.mass_flow_kg_s * float(d)
    stage = last.stage if last.stage is not None else (last.name or "last stage")
    burn = dict(thrust_n=last.thrust_n, mass_flow_kg_s=last.mass_flow_kg_s, exit_area_m2=last.exit_area_m2,
                stage=stage, free=True, propellant_kg=float(load))
    new = [Phase(mass_drop_kg=last.mass_drop_kg, name=f"{last.name} burn 1", **burn)]
    for j in range(1, int(restarts) + 1):
        new.append(Phase(free=True, min_duration_s=float(min_coast_s), max_duration_s=max_coast_s,
                         name=f"coast {j}"))
        new.append(Phase(ignition_propellant_kg=float(ignition_propellant_kg), ignition_time_s=float(ignition_time_s),
                         name=f"{last.name} burn {j + 1}", **burn))
    return _as_phases(out[:-1] + new)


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
    states : ndarray (n + 1, 7)
        The state (r, v, m) at the start and at the end of every interval.
    min_altitude_by_phase : ndarray (nph,)
        Lowest altitude over each phase's accepted steps, m (a floor's check).
    coast_perigee_altitude : ndarray (nph,)
        Lowest osculating perigee altitude over each coast's accepted steps, m (nan for a burn).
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
    states: np.ndarray = field(default=None, repr=False)
    min_altitude_by_phase: np.ndarray = field(default=None, repr=False)
    coast_perigee_altitude: np.ndarray = field(default=None, repr=False)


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
        The last burn's duration (its thrust time), s.
    residual_propellant : float
        Propellant left in the last burn's stage at ``t_f``, kg (its load less what its burns and
        ignitions took; nan when it has no ``propellant_kg``).
    boundary_masses : ndarray (nph, 3)
        Per phase: the mass before its drop, at its start (after its drop and ignition
        propellant) and at its end, kg.
    t, position, velocity, mass, direction, phase, segment : ndarray
        Node histories: time (s), ECI position (m, (n, 3)), velocity (m/s, (n, 3)), mass (kg),
        unit thrust direction ((n, 3), nan in coasts), phase index, segment index (a burn with
        an ignition time is two segments).  A node shared by two segments appears twice (its mass
        and direction may differ across the boundary).
    durations, segment_durations : ndarray
        Each phase's duration (a burn's ignition time included) and each segment's, s.
    stages : dict
        Per stage (its ``stage`` name, or the burn's name): ``load``, ``burned`` (its burns and
        ignition propellant), ``ignition_propellant``, ``residual`` (kg), ``burns``.
    coasts : list of dict
        Per coast phase: ``phase``, ``name``, ``start``, ``duration`` (s), ``free``, and at its
        start the osculating ``perigee_altitude``, ``apogee_altitude`` (m), the lowest node
        ``min_altitude`` (m).
    propellant_used : float
        All the stages' propellant burned, ignition costs included, kg.
    perigee_margin : float
        Lowest osculating perigee above its :class:`CoastPerigee` bound over the constrained coast
        nodes, m (nan without one).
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
    segment: np.ndarray = field(default=None, repr=False)
    durations: np.ndarray = field(default=None, repr=False)
    segment_durations: np.ndarray = field(default=None, repr=False)
    stages: dict = field(default_factory=dict)
    coasts: list = field(default_factory=list)
    propellant_used: float = math.nan
    perigee_margin: float = math.nan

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
             "step": self.step, "min_altitude": self.min_altitude,
             "propellant_used": self.propellant_used}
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
    """Phases as :class:`Phase` (mappings accepted), checked: at least one, the last a burn, a free
    burn before the last sharing its stage with a later burn, one load per stage."""
    out = [p if isinstance(p, Phase) else Phase(**dict(p)) for p in phases]
    if not out:
        raise ValueError("phases: at least one phase is needed")
    if not out[-1].burn:
        raise ValueError("phases: the last phase must be a burn (its end is the insertion)")
    keys = [_stage_key(p, k) for k, p in enumerate(out)]
    for k, p in enumerate(out[:-1]):
        if p.free and p.burn and keys[k] not in keys[k + 1:]:
            raise ValueError(f"phases: the free burn {p.name or k!r} is not the last and no later burn shares its "
                             f"stage (give both the same stage=...: a restart); only the last burn, or a "
                             f"burn its stage burns again after, may be free")
    loads = {}
    for p in out:
        if p.burn and p.stage is not None and p.propellant_kg is not None:
            if p.stage in loads and loads[p.stage] != float(p.propellant_kg):
                raise ValueError(f"phases: stage {p.stage!r} is given two loads ({loads[p.stage]:g} and "
                                 f"{float(p.propellant_kg):g} kg); its burns share one")
            loads[p.stage] = float(p.propellant_kg)
    for k, p in enumerate(out):
        if p.burn and p.free and p.max_duration_s is None and p.propellant_kg is None and p.stage not in loads:
            raise ValueError(f"phases: the free burn {p.name or k!r} has no bound: give max_duration_s, or "
                             f"propellant_kg on a burn of its stage {p.stage!r}")
    return out


def _stage_key(p, k):
    """The stage a phase draws on: its ``stage``, or (no stage given) a stage of its own; None in a coast."""
    if not p.burn:
        return None
    return p.stage if p.stage is not None else f"#{k} {p.name}"


def _stages(phases):
    """Per stage (key: ``stage``, or the burn's own): its load (kg, None: unbounded), its phase indices."""
    out = {}
    for k, p in enumerate(phases):
        key = _stage_key(p, k)
        if key is None:
            continue
        st = out.setdefault(key, {"load": None, "phases": [], "name": p.stage if p.stage is not None else p.name})
        st["phases"].append(k)
        if p.propellant_kg is not None:
            st["load"] = float(p.propellant_kg)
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
    """Per phase: mass before its drop, at its start (after its drop and its ignition propellant)
    and at its end (kg); every free burn at its longest (the end of the last is then the lower
    bound of the final mass).  Exact: they follow from the data, not from the solve."""
    phases = [p if isinstance(p, Phase) else Phase(**dict(p)) for p in phases]
    out = np.zeros((len(phases), 3))
    m = float(m0)
    for k, p in enumerate(phases):
        out[k, 0] = m
        m -= p.mass_drop_kg + p.ignition_propellant_kg
        out[k, 1] = m
        if p.burn:
            m -= p.mass_flow_kg_s * (p.max_duration if p.free else float(p.duration_s))
        out[k, 2] = m
    return out


@dataclass
class _Seg:
    """One segment of the transcription: a phase, or a burn's unpowered ignition time before it."""

    owner: int  # the phase (index) it belongs to
    name: str
    thrust_n: float
    mass_flow_kg_s: float
    exit_area_m2: float
    mass_drop_kg: float  # at its start: the phase's drop and ignition propellant on its first segment
    free: bool
    duration: float | None  # fixed duration, s
    lo: float  # bounds of a free one, s
    hi: float
    kepler: bool
    ignition: bool  # the unpowered ignition time of a burn
    guess: float | None

    @property
    def burn(self):
        return self.thrust_n > 0.0


def _has_drag(env):
    return env.atmosphere[0] != "none" and env.area_m2 > 0.0


def _segments(phases, env):
    """The phases as segments: a burn with an ignition time is two (the unpowered ignition time,
    then the thrust); a coast's propagator resolved (Kepler or RK4, :class:`Phase`)."""
    segs = []
    for k, p in enumerate(phases):
        drop = p.mass_drop_kg + p.ignition_propellant_kg
        if p.burn and p.ignition_time_s > 0.0:
            kep = bool(segs) and segs[-1].kepler
            segs.append(_Seg(k, f"{p.name} (ignition)", 0.0, 0.0, 0.0, drop, False, float(p.ignition_time_s), 0.0,
                             0.0, kep, True, None))
            drop = 0.0
        kep = (not p.burn) and (p.propagator == "kepler" or (p.propagator == "auto" and p.free and not _has_drag(env)))
        segs.append(_Seg(k, p.name, float(p.thrust_n), float(p.mass_flow_kg_s), float(p.exit_area_m2), drop,
                         bool(p.free), None if p.free else float(p.duration_s), p.min_duration if p.free else 0.0,
                         p.max_duration if p.free else 0.0, kep, False,
                         None if p.guess_duration_s is None else float(p.guess_duration_s)))
    return segs


def _stage_bounds(phases, segs, stages):
    """Each free burn segment's longest duration (its phase's and its stage's bound: the load less
    the stage's fixed burns, ignition propellant and the other free burns' minimum), and the
    stages whose burns share a load through a constraint (more than one free burn).  ValueError
    for a stage whose fixed needs exceed its load (e.g. a restart with no propellant left)."""
    hi = {}
    shared = []
    for key, st in stages.items():
        if st["load"] is None:
            continue
        fixed = sum(phases[k].ignition_propellant_kg for k in st["phases"])
        mins = 0.0
        frees = []
        for k in st["phases"]:
            p = phases[k]
            if p.free:
                frees.append(k)
                mins += p.mass_flow_kg_s * p.min_duration
            else:
                fixed += p.mass_flow_kg_s * float(p.duration_s)
        if fixed + mins > st["load"] * (1.0 + 1e-12) + 1e-9:
            raise ValueError(f"stage {st['name']!r}: its fixed burns, ignition propellant and shortest burns need "
                             f"{fixed + mins:.3f} kg, more than its load of {st['load']:.3f} kg (no propellant "
                             f"left for its burns)")
        for k in frees:
            p = phases[k]
            own = p.mass_flow_kg_s * p.min_duration
            hi[k] = (st["load"] - fixed - (mins - own)) / p.mass_flow_kg_s
        if len(frees) > 1:
            shared.append(key)
    for s in segs:
        if s.free and s.burn and s.owner in hi:
            s.hi = min(s.hi, hi[s.owner])
    return shared


@dataclass
class _Grid:
    dur: np.ndarray  # segment durations, s (the free ones': their references)
    N: np.ndarray  # intervals per segment
    nsub: np.ndarray  # RK4 steps per interval (a Kepler coast: radius samples per interval)
    t0: np.ndarray  # segment start times (with the reference durations), s
    m_start: np.ndarray  # mass at each segment's start after its drop (reference durations), kg
    kepler: np.ndarray  # segment is a Kepler coast
    node0: np.ndarray  # first node of each segment
    ntot: int


def _grid(segs, m0, T_refs, n_intervals, step, coast_intervals=1, coast_samples=16):
    dur = np.array([T_refs[i] if s.free else float(s.duration) for i, s in enumerate(segs)])
    kep = np.array([s.kepler for s in segs], dtype=bool)
    N = np.zeros(len(segs), dtype=int)
    nsub = np.zeros(len(segs), dtype=int)
    if np.any(~kep):
        d = dur[~kep]
        N[~kep] = _allocate(d if d.sum() > 0.0 else np.ones_like(d), int(n_intervals))
        nsub[~kep] = np.maximum(1, np.ceil(d / N[~kep] / step - 1e-9).astype(int))
    N[kep] = int(coast_intervals)
    nsub[kep] = int(coast_samples)
    t0 = np.concatenate([[0.0], np.cumsum(dur)[:-1]])
    m = float(m0)
    ms = np.zeros(len(segs))
    for i, s in enumerate(segs):
        m -= s.mass_drop_kg
        ms[i] = m
        m -= s.mass_flow_kg_s * dur[i]
    node0 = np.concatenate([[0], np.cumsum(N)[:-1]]).astype(int)
    return _Grid(dur=dur, N=N, nsub=nsub, t0=t0, m_start=ms, kepler=kep, node0=node0, ntot=int(N.sum()))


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



def _in_orbit(env, start):
    """The start is on an orbit (its perigee above the Earth): its guess steers horizontally from
    the first second."""
    r = np.asarray(start.position_m, dtype=float)
    v = np.asarray(start.velocity_m_s, dtype=float)
    if env.mu <= 0.0:
        return False
    el = rv_to_elements(r, v, env.mu)
    return el["e"] < 1.0 and el["r_p"] > env.re


def _target_radii(target, mu):
    """Apoapsis radius and specific energy of the target orbit (m, J/kg)."""
    d = target.as_dict()
    return d["a"] * (1.0 + d["e"]), -mu / (2.0 * d["a"])


def _osculating(r, v, mu):
    """Apoapsis radius (inf when not an ellipse) and specific energy of the state's conic."""
    rn = math.sqrt(r @ r)
    en = 0.5 * float(v @ v) - mu / rn
    if en >= 0.0:
        return math.inf, en
    a = -mu / (2.0 * en)
    h = np.cross(r, v)
    e = float(np.linalg.norm(np.cross(v, h) / mu - r / rn))
    return a * (1.0 + e), en


def _steering_of(guide):
    """A guess steering ``(t, r, v) -> unit vector or None`` from a callable or an
    :class:`AscentResult` (its control as flown; None in its coasts)."""
    if guide is None:
        return None
    if isinstance(guide, AscentResult):
        def f(t, r, v):
            u = guide.direction_at(t)
            return None if not np.all(np.isfinite(u)) else u
        return f
    if callable(guide):
        return guide
    raise TypeError(f"options: guess_steering must be a callable (t, r, v) -> direction or an AscentResult, "
                    f"got {type(guide).__name__}")


def guess_events(phases, environment, start, target, options=None, step=1.0):
    """The guessed flight of a problem with coasts and restarts: the free durations chosen by events.

    A forward flight (RK4 at ``step`` s on the numpy equations; a Kepler coast exact) of a guessed
    steering: ``options["guess_steering"]`` (a callable ``(t, r, v) -> unit vector`` or a previous
    :class:`AscentResult`, e.g. the direct ascent's optimum) until the first free coast, else the
    pitch program of :func:`guess_flight` (up the local vertical, turned to the horizontal of the
    target plane by the end of the fixed phases before the first free one; horizontal from the
    start when the start is already on an orbit); after the first free coast, horizontal in the
    target plane.  A free phase without ``guess_duration_s`` lasts:

    * a burn followed (later) by a free coast: until the osculating apoapsis reaches the target's
      apoapsis radius (burn 1 of a transfer);
    * the first free coast: to the next apoapsis of its conic (the half-period of a Hohmann
      ellipse started at its perigee), within its bounds; a later one 5 s, within its bounds (the
      first coast did the climb: the later restarts start short);
    * any other free burn: until the orbit's energy reaches the target's (the circularisation);

    each burn within its phase's bound and what its stage has left (less the later burns' minimum
    and ignition propellant).

    Returns
    -------
    durations : ndarray (nseg,)
        Per segment (:func:`_segments`), s.
    ts, xs : ndarray
        The flight's times (s) and states (n, 7: r, v, m).
    steer : callable
        ``(segment, t, r, v) -> unit direction`` of the guessed control.
    """
    opts = dict(options or {})
    phases = _as_phases(phases)
    env = _as(environment, Environment)
    start = _as(start, Start)
    segs = _segments(phases, env)
    stages = _stages(phases)
    _stage_bounds(phases, segs, stages)
    hstar = target.vectors(env.mu)[0]
    W = hstar / np.linalg.norm(hstar)
    r_apo, e_star = _target_radii(target, env.mu)
    user = _steering_of(opts.get("guess_steering"))
    first_free_coast = next((i for i, s in enumerate(segs) if s.free and not s.burn), len(segs))
    first_free = next((i for i, s in enumerate(segs) if s.free), len(segs))
    if opts.get("guess_turn_time") is not None:
        tt = float(opts["guess_turn_time"])
    elif _in_orbit(env, start):
        tt = 0.0
    else:
        tt = sum(float(s.duration) for s in segs[:first_free])
        tt = tt if tt > 0.0 else 60.0
    th_f = math.radians(90.0) if opts.get("guess_final_pitch") is None else float(opts["guess_final_pitch"])

    def horizontal(r, th):
        rh = r / np.linalg.norm(r)
        d = np.cross(W, rh)
        if np.linalg.norm(d) < 1e-9:
            d = np.cross([0.0, 0.0, 1.0], rh)
        d = d / np.linalg.norm(d)
        return math.cos(th) * rh + math.sin(th) * d

    def steer(i, t, r, v):
        if i < first_free_coast:
            if user is not None:
                u = user(t, r, v)
                if u is not None:
                    return np.asarray(u, dtype=float) / np.linalg.norm(u)
            return horizontal(r, th_f * min(1.0, t / tt) if tt > 0.0 else th_f)
        return horizontal(r, th_f)

    # what each stage has left, and what its later burns need at least
    left = {key: (st["load"] if st["load"] is not None else math.inf) for key, st in stages.items()}
    keys = [_stage_key(phases[s.owner], s.owner) for s in segs]

    def later_needs(i):
        key = keys[i]
        need = 0.0
        for j in range(i + 1, len(segs)):
            if keys[j] == key and segs[j].burn:
                sj = segs[j]
                need += sj.mass_flow_kg_s * (sj.lo if sj.free else float(sj.duration))
        for k in stages.get(key, {"phases": []})["phases"]:
            if k > segs[i].owner:
                need += phases[k].ignition_propellant_kg
        return need

    s = np.concatenate([start.state, [start.mass_kg]])
    ts, xs = [0.0], [s.copy()]
    durs = np.zeros(len(segs))
    t = 0.0
    prev_owner = -1
    for i, sg in enumerate(segs):
        s[6] -= sg.mass_drop_kg
        if sg.owner != prev_owner:
            key = _stage_key(phases[sg.owner], sg.owner)
            if key in left:
                left[key] -= phases[sg.owner].ignition_propellant_kg
            prev_owner = sg.owner
        if not sg.free:
            D_cap, event = float(sg.duration), None
        elif sg.guess is not None:
            D_cap, event = sg.guess, None
        elif sg.burn:
            D_cap = min(sg.hi, (left[keys[i]] - later_needs(i)) / sg.mass_flow_kg_s)
            D_cap = max(D_cap, sg.lo)
            event = "apoapsis" if any(x.free and not x.burn for x in segs[i + 1:]) else "energy"
        else:
            D_cap, event = None, "coast"
        if event == "coast" and i != first_free_coast:
            D = min(max(5.0, sg.lo), sg.hi)  # a later restart: short (the first coast did the climb)
        elif event == "coast":
            D = kepler.time_to_apoapsis(s[0:3], s[3:6], env.mu) if env.mu > 0.0 else sg.lo
            D = min(max(D if math.isfinite(D) else sg.lo, sg.lo), sg.hi)
        else:
            D = D_cap
        if not sg.burn and sg.kepler:
            n = 48
            for j in range(1, n + 1):
                r1, v1 = kepler.propagate(s[0:3], s[3:6], D * j / n, env.mu, env.re)
                ts.append(t + D * j / n)
                xs.append(np.concatenate([r1, v1, [s[6]]]))
            s = xs[-1].copy()
            t += D
            durs[i] = D
            continue
        n = max(1, int(math.ceil(D / step)))
        hs = D / n
        md = sg.mass_flow_kg_s
        thr = sg.thrust_n

        def f(tt_, y, m, i=i, thr=thr, sg=sg):
            u = steer(i, tt_, y[0:3], y[3:6]) if sg.burn else None
            return np.concatenate([y[3:6], acceleration_numpy(env, y[0:3], y[3:6], m, thr, sg.exit_area_m2, u)])
        flown = 0.0
        for _ in range(n):
            y, m = s[:6], s[6]
            k1 = f(t, y, m)
            k2 = f(t + 0.5 * hs, y + 0.5 * hs * k1, m - 0.5 * hs * md)
            k3 = f(t + 0.5 * hs, y + 0.5 * hs * k2, m - 0.5 * hs * md)
            k4 = f(t + hs, y + hs * k3, m - hs * md)
            s[:6] = y + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            s[6] = m - hs * md
            t += hs
            flown += hs
            ts.append(t)
            xs.append(s.copy())
            if event is not None and flown >= sg.lo:
                ra, en = _osculating(s[0:3], s[3:6], env.mu)
                if (event == "apoapsis" and ra >= r_apo) or (event == "energy" and en >= e_star):
                    break
        durs[i] = flown
        if sg.burn and keys[i] in left:
            left[keys[i]] -= md * flown
    return durs, np.array(ts), np.array(xs), steer


def _chi_guess(Z, g, env, D):
    """The universal anomaly of every Kepler interval from the guessed nodes (canonical units)."""
    du, tu, vu = kepler.units(env.mu, env.re)
    out = []
    for i in np.flatnonzero(g.kepler):
        n = int(g.N[i])
        for j in range(n):
            c = int(g.node0[i]) + j
            out.append(kepler.solve_chi(Z[0:3, c] / du, Z[3:6, c] / vu, D[i] / n / tu))
    return np.array(out)


def _initial_guess(phases, segs, env, start, target, g, T_refs, warm, opts, legacy):
    """Node states (6, ntot + 1; unscaled) and node directions (per segment, 3 x (N + 1), None in
    a coast)."""
    Z = np.zeros((6, g.ntot + 1))
    W = []
    if warm is not None:
        # the previous solution, segment by segment in normalised time
        wseg = warm.segment if getattr(warm, "segment", None) is not None and len(warm.segment) else warm.phase
        if int(np.max(wseg)) + 1 != len(segs):
            raise ValueError("warm: a result of the same phase list is needed (its segments differ)")
        for k in range(len(segs)):
            D = T_refs[k] if segs[k].free else g.dur[k]
            sel = wseg == k
            tw = warm.t[sel]
            s = (_node_times(g, k, D) - g.t0[k]) / D if D > 0.0 else np.linspace(0.0, 1.0, int(g.N[k]) + 1)
            sw = (tw - tw[0]) / max(tw[-1] - tw[0], 1e-12)
            X = np.column_stack([warm.position[sel], warm.velocity[sel]])
            n0 = int(g.node0[k])
            Z[:, n0:n0 + int(g.N[k]) + 1] = np.array([np.interp(s, sw, X[:, j]) for j in range(6)])
            if segs[k].burn:
                U = np.array([np.interp(s, sw, warm.direction[sel][:, j]) for j in range(3)])
                W.append(U / np.linalg.norm(U, axis=0))
            else:
                W.append(None)
    elif legacy:
        steer, xs, ts = guess_flight(phases, env, start, target, T_refs[-1], turn_time=opts.get("guess_turn_time"),
                                     final_pitch=opts.get("guess_final_pitch"), step=opts.get("guess_step", 1.0))
        for k in range(len(segs)):
            tn = _node_times(g, k, g.dur[k])
            X = np.array([np.interp(tn, ts, xs[:, j]) for j in range(6)])
            n0 = int(g.node0[k])
            Z[:, n0:n0 + int(g.N[k]) + 1] = X
            if segs[k].burn:
                W.append(np.array([steer(tn[j], X[0:3, j], X[3:6, j]) for j in range(tn.size)]).T)
            else:
                W.append(None)
    else:
        _, ts, xs, steer = guess_events(phases, env, start, target, opts, step=opts.get("guess_step", 1.0))
        for k in range(len(segs)):
            tn = _node_times(g, k, g.dur[k])
            # inside the segment: the flight's rows after its start (a boundary's time appears twice)
            lo_ = np.searchsorted(ts, g.t0[k], side="left")
            hi_ = np.searchsorted(ts, g.t0[k] + g.dur[k], side="right")
            tk, xk = ts[lo_:hi_], xs[lo_:hi_]
            if tk.size < 2:
                tk, xk = ts, xs
            X = np.array([np.interp(tn, tk, xk[:, j]) for j in range(6)])
            n0 = int(g.node0[k])
            Z[:, n0:n0 + int(g.N[k]) + 1] = X
            if segs[k].burn:
                W.append(np.array([steer(k, tn[j], X[0:3, j], X[3:6, j]) for j in range(tn.size)]).T)
            else:
                W.append(None)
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


def _constraints(constraints, phases):
    """The path constraints checked: ``(floors, perigees)``, floors as ``(altitude_m, phase index)``,
    perigees as ``(altitude_m, set of phase indices)``."""
    names = [p.name for p in phases]
    floors, perigees = [], []
    for c in constraints or ():
        if isinstance(c, AltitudeFloor):
            hits = [k for k, n in enumerate(names) if n == c.from_phase]
            if len(hits) != 1:
                raise ValueError(f"altitude floor: from_phase {c.from_phase!r} must name exactly one phase "
                                 f"({len(hits)} do; the phases: {names})")
            floors.append((float(c.altitude_m), hits[0]))
        elif isinstance(c, CoastPerigee):
            if c.phases == "free":
                sel = {k for k, p in enumerate(phases) if not p.burn and p.free}
            elif c.phases == "all":
                sel = {k for k, p in enumerate(phases) if not p.burn}
            else:
                sel = set()
                for n in c.phases:
                    hits = [k for k, x in enumerate(names) if x == n]
                    if len(hits) != 1 or phases[hits[0]].burn:
                        raise ValueError(f"coast perigee: {n!r} must name exactly one coast (the phases: {names})")
                    sel.add(hits[0])
            if not sel:
                raise ValueError(f"coast perigee: no coast to apply it to ({c.phases!r})")
            perigees.append((float(c.altitude_m), sel))
        else:
            raise TypeError(f"constraints: AltitudeFloor or CoastPerigee expected, got {type(c).__name__}")
    return floors, perigees


def _references(phases, segs, env, start, target, free, legacy, warm, opts):
    """The reference duration ``T_ref`` of every free segment (s; 0 for a fixed one) and the
    initial ``tau = D / T_ref``: the warm start's durations, else (one free last burn, as before)
    ``options["last_duration"]`` or 0.9 of its bound, else the events of :func:`guess_events`; a
    guessed zero duration takes a reference of 1 s (or its bound) and ``tau = 0``."""
    T_refs = np.array([0.0 if not s.free else math.nan for s in segs])
    if warm is not None:
        wd = getattr(warm, "segment_durations", None)
        if wd is None or len(wd) != len(segs):
            if len(free) == 1 and free[0] == len(segs) - 1:
                wd = np.full(len(segs), float(warm.last_duration))
            else:
                raise ValueError("warm: a result of the same phase list is needed (its segments differ)")
        for i in free:
            T_refs[i] = min(float(wd[i]), segs[i].hi)
    elif legacy:
        T_max = segs[-1].hi
        T_refs[-1] = min(float(opts.get("last_duration", 0.9 * T_max)), T_max)
    else:
        durs, _, _, _ = guess_events(phases, env, start, target, opts, step=opts.get("guess_step", 1.0))
        T_refs[free] = durs[free]
    tau0 = np.ones(len(free))
    for j, i in enumerate(free):
        if not T_refs[i] > 0.0:  # a guessed zero duration: a reference of 1 s (or the bound), tau 0
            T_refs[i] = min(1.0, segs[i].hi) if segs[i].hi > 0.0 else 1.0
            tau0[j] = 0.0
    return T_refs, tau0


def solve_ascent(phases, environment, start, target, n_intervals=60, step=4.0, warm=None, options=None,
                 constraints=None):
    """Maximise the final mass over a phase list to an element target (see the module docstring).

    Parameters
    ----------
    phases : sequence of Phase (or mappings of its fields)
        The flight in time order: burns and coasts, fixed or free (:class:`Phase`: a free burn
        before the last shares its stage with a later burn -- a restart; coasts of free length
        between them), the last a burn.
    environment : Environment (or a mapping)
        Gravity, rotation, atmosphere, drag.
    start : Start (or a mapping)
        State and mass at ``t = 0``, the altitude floor over the whole flight (:func:`pad_start`
        for a pad).
    target : ElementTarget or CircularTarget
        The orbit, the true anomaly (the insertion point) free.
    n_intervals : int
        Shooting intervals over the burns and RK4 coasts (in proportion to their durations, the
        free ones' by their references, at least one each); a Kepler coast adds
        ``options["coast_intervals"]`` of its own.  Default 60: about 15 s each on Delta III
        (the control is linear over each; 60 intervals deliver 7529.7 kg within 0.01 kg of finer
        grids, docs/optimal-reference.md).
    step : float
        Longest RK4 step inside an interval, s (default 4).
    warm : AscentResult, optional
        A previous solution of the same phase list to start from (its histories interpolated onto
        this grid, segment by segment in normalised time; its free durations the references);
        default the guessed flight (:func:`guess_flight` when the last burn is the only free
        phase, as before; else :func:`guess_events`).
    options : dict, optional
        ``tol`` (Ipopt's, default 1e-10), ``max_iter`` (500), ``print_level`` (0), ``replay``
        (True: run :func:`replay_ascent`), ``replay_rtol`` (1e-12), ``last_duration`` (the free
        last burn's reference and first guess, s, when it is the only free phase; default 0.9 of
        its bound), ``guess_turn_time``, ``guess_final_pitch`` (rad), ``guess_step``
        (:func:`guess_flight`, :func:`guess_events`), ``guess_steering`` (a callable ``(t, r, v)
        -> direction`` or an :class:`AscentResult`: the guessed flight's steering up to the first
        free coast, :func:`guess_events`), ``coast_intervals`` (shooting intervals per Kepler
        coast, default 1: the conic is exact), ``regrid`` (True: a problem with more than one free
        phase is solved again from its optimum, up to twice, while a free burn's duration is
        outside [0.5, 2] of the reference its intervals were allocated on or its RK4 steps exceed
        1.25 ``step``; if that solve fails, the first solution is returned with ``converged``
        False and both statuses), ``coast_samples`` (points per Kepler interval where
        a floor is imposed, default 16), ``altitude_floor`` (``"always"``, the default: the path
        constraints are in the NLP; ``"auto"``: solved without them first, and again with them
        from that solution only if it breaks one -- the same optimum, fewer iterations where they
        do not bind), and any ``"ipopt.*"`` option passed on (``"ipopt.mu_strategy"`` is
        ``"adaptive"`` unless given).
    constraints : sequence of AltitudeFloor, CoastPerigee, optional
        Path constraints (on top of the start's floor): a minimum altitude from a named phase on,
        a minimum osculating perigee of coast arcs.

    Returns
    -------
    AscentResult
        Always returned; ``converged`` and ``iterations`` say how Ipopt ended.

    Raises
    ------
    ValueError, TypeError
        Bad arguments only (a phase list that is not a problem -- a free burn before the last that
        no later burn of its stage follows, a stage whose fixed burns and ignitions exceed its load
        --, a constraint naming no phase, ``n_intervals`` below the number of phases, a
        non-positive step, a warm start of another phase list).
    """
    opts = dict(options or {})
    t_build = time.perf_counter()
    phases = _as_phases(phases)
    env = _as(environment, Environment)
    start = _as(start, Start)
    segs = _segments(phases, env)
    step = _check(n_intervals, step, int(sum(not s.kepler for s in segs)))
    floors, perigees = _constraints(constraints, phases)
    floor = str(opts.get("altitude_floor", "always"))
    if floor not in ("auto", "always"):
        raise ValueError(f"options: altitude_floor must be 'auto' or 'always', got {floor!r}")
    ci, cs = opts.get("coast_intervals", 1), opts.get("coast_samples", 16)
    for k, v in (("coast_intervals", ci), ("coast_samples", cs)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"options: {k} must be an integer >= 1, got {v!r}")
    if any(s.kepler for s in segs) and not env.mu > 0.0:
        raise ValueError("a Kepler coast needs gravity (environment mu > 0)")
    stages = _stages(phases)
    shared = _stage_bounds(phases, segs, stages)
    free = [i for i, s in enumerate(segs) if s.free]
    legacy = warm is None and free == [len(segs) - 1] and not any(s.ignition for s in segs)
    T_refs, tau0 = _references(phases, segs, env, start, target, free, legacy, warm, opts)
    g = _grid(segs, start.mass_kg, T_refs, n_intervals, step, int(ci), int(cs))
    ca = _ca()
    nlp = _transcribe(ca, phases, segs, env, start, target, g, T_refs, stages, shared, floors, perigees)
    Zg, Wg = _initial_guess(phases, segs, env, start, target, g, T_refs, warm, opts, legacy)
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    Dg = np.array([T_refs[i] * (tau0[free.index(i)] if segs[i].free else 1.0) if segs[i].free else g.dur[i]
                   for i in range(len(segs))])
    x0 = np.concatenate([(Zg / sc[:, None]).ravel(order="F")]
                        + [Wg[k].ravel(order="F") for k in range(len(segs)) if segs[k].burn]
                        + [tau0, _chi_guess(Zg, g, env, Dg)])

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
        # the path constraints were left out; impose them (from this solution) only if it breaks one
        low = float(np.min(np.asarray(nlp["path_fn"](xs)).ravel()))
        if low >= -1e-9:
            break
        with_floor = True
        x0 = xs
    res = _result(phases, segs, env, start, target, g, xs, T_refs, nlp, stages, converged, status, iters,
                  build_time, solve_time, step)
    res.passes = passes
    res.problem["constraints"] = tuple(constraints or ())
    if nlp["floor"] is not None:
        pv = np.asarray(nlp["path_fn"](xs)).ravel() * L_SCALE
        kind = nlp["path_kind"]
        if np.any(kind == 0):
            res.floor_margin = float(np.min(pv[kind == 0]))
        if np.any(kind == 1):
            res.perigee_margin = float(np.min(pv[kind == 1]))
    depth = int(opts.get("_regrid", 0))
    single = free == [len(segs) - 1] and not any(s.ignition for s in segs)
    if converged and not single and opts.get("regrid", True) and depth < 2 and _coarse(segs, g, res, T_refs, step):
        # the grid was laid on the guessed durations and the optimum's are far from them: again on its own
        again = solve_ascent(phases, env, start, target, n_intervals, step, warm=res,
                             options={**opts, "_regrid": depth + 1}, constraints=constraints)
        if again.converged:
            again.passes = passes + ["regridded on the optimum's durations"] + again.passes
            again.iterations += iters
            again.build_time += build_time
            again.solve_time += solve_time
            return again
        # this solution's grid is off its durations and the regrid failed: kept, but not converged
        passes.append(f"regridded on the optimum's durations: {again.status}")
        res.iterations += again.iterations
        res.converged = False
        res.status = f"{status}, on a grid off its durations; regridded: {again.status}"
    if opts.get("replay", True):
        t1 = time.perf_counter()
        res.replay = replay_ascent(res, rtol=float(opts.get("replay_rtol", 1e-12)))
        res.replay_time = time.perf_counter() - t1
    return res


def _coarse(segs, g, res, T_refs, step):
    """The grid of a solution is off its durations: a free RK4 segment of at least ``step``
    whose duration is outside ``[0.5, 2]`` of its reference (its intervals were allocated on the
    reference) or whose RK4 steps grew beyond 1.25 ``step``."""
    for i, sg in enumerate(segs):
        if not sg.free or g.kepler[i] or not T_refs[i] > 0.0:
            continue
        d = float(res.segment_durations[i])
        if d < step:  # a burn or coast (nearly) left out: its intervals do not matter
            continue
        if not 0.5 <= d / T_refs[i] <= 2.0 or d / int(g.N[i]) / int(g.nsub[i]) > 1.25 * step:
            return True
    return False


def _transcribe(ca, phases, segs, env, start, target, g, T_refs, stages, shared, floors, perigees):
    """The NLP of :func:`solve_ascent`: variables, objective, constraints and bounds.

    Variables: the scaled node states ``Z`` (6 x (ntot + 1)), the node directions of every burn
    segment ``W_s`` (3 x (N_s + 1)), ``tau_s = D_s / T_ref_s`` of every free segment, and the
    universal anomaly ``chi`` (canonical units) of every Kepler coast interval.  Equality
    constraints, segment by segment: ``|w|^2 = 1`` at every direction node and continuity of the
    state at every node (RK4, :func:`_interval_function`, or the conic,
    :func:`core.reference.kepler.coast_function`, whose time equation is a constraint too); then
    the five terminal conditions (scaled by ``sqrt(mu re)`` and 1).  Inequalities: the shared load
    of every stage with more than one free burn, ``(sum mdot D + ignition propellant - load) /
    load <= 0``.  Path constraints, kept apart (``floor``): ``|r| / L_SCALE - r_floor >= 0`` at the
    end of every RK4 step and at the samples of every Kepler interval where a floor applies (the
    start's, and an :class:`AltitudeFloor`'s from its phase on, its phase's first node included),
    and the osculating perigee of selected coasts at their nodes (``path_kind`` 0: floor, 1:
    perigee).  Objective ``-m(t_f) / m_ref`` (``m_ref``: the mass at the last segment's start on
    the reference durations).
    """
    hstar, Pst, Qst, estar = target.vectors(env.mu)
    nseg = len(segs)
    Z = ca.MX.sym("Z", 6, g.ntot + 1)
    U = [ca.MX.sym(f"W{k}", 3, int(g.N[k]) + 1) if segs[k].burn else None for k in range(nseg)]
    free = [i for i, s in enumerate(segs) if s.free]
    tau = ca.MX.sym("tau", len(free))
    nchi = int(sum(int(g.N[i]) for i in range(nseg) if g.kepler[i]))
    chi = ca.MX.sym("chi", nchi)
    D = [T_refs[i] * tau[free.index(i)] if segs[i].free else float(g.dur[i]) for i in range(nseg)]
    du, tu, vu = kepler.units(env.mu, env.re) if env.mu > 0.0 else (1.0, 1.0, 1.0)
    # the floor of each phase: the start's everywhere, an AltitudeFloor's from its phase on
    nph = len(phases)
    fl = [None if start.min_altitude_m is None else float(start.min_altitude_m)] * nph
    for alt, k0 in floors:
        for k in range(k0, nph):
            fl[k] = alt if fl[k] is None else max(fl[k], alt)
    first_floored = {k0 for _, k0 in floors}
    coast_rp = {}
    for alt, sel in perigees:
        for k in sel:
            coast_rp[k] = max(coast_rp.get(k, -math.inf), alt)
    cons = []
    path, pval, pkind = [], [], []
    cache = {}
    kep_fns = {}
    m = float(start.mass_kg)
    mdep = False  # the mass depends on a free duration
    ichi = 0
    seen = set()

    def perigee(z):
        r = L_SCALE * z[0:3]
        v = V_SCALE * z[3:6]
        h = ca.cross(r, v)
        ev = ca.cross(v, h) / env.mu - r / ca.norm_2(r)
        return ca.sumsqr(h) / env.mu / (1.0 + ca.sqrt(ca.sumsqr(ev) + 1e-12)) / L_SCALE

    for k, sg in enumerate(segs):
        n_k = int(g.N[k])
        n0 = int(g.node0[k])
        Dk = D[k]
        h_k = Dk / n_k
        m = m - sg.mass_drop_kg
        if sg.kepler:
            ns = int(g.nsub[k])
            if ns not in kep_fns:
                kep_fns[ns] = kepler.coast_function(ns, f"kepler_{ns}")
            fn = kep_fns[ns].map(n_k)
            r0 = Z[0:3, n0:n0 + n_k] * (L_SCALE / du)
            v0 = Z[3:6, n0:n0 + n_k] * (V_SCALE / vu)
            r1, v1, tres, rad = fn(r0, v0, ca.reshape(chi[ichi:ichi + n_k], 1, n_k), ca.repmat(h_k / tu, 1, n_k))
            ichi += n_k
            cons.append(ca.vec(ca.vertcat(r1 * (du / L_SCALE), v1 * (vu / V_SCALE)) - Z[:, n0 + 1:n0 + n_k + 1]))
            cons.append(ca.vec(tres))
            rad = rad * (du / L_SCALE)
        else:
            fn = _interval_function(env, int(g.nsub[k]), sg.burn, float(sg.exit_area_m2), cache).map(n_k)
            j = np.arange(n_k).reshape(1, -1)
            if sg.free or mdep:
                m_iv = m - sg.mass_flow_kg_s * h_k * ca.DM(j)
                h_row = ca.repmat(h_k, 1, n_k)
            else:
                m_iv = ca.DM(m - sg.mass_flow_kg_s * float(h_k) * j)
                h_row = ca.DM(np.full((1, n_k), float(h_k)))
            if sg.burn:
                w0, w1 = U[k][:, 0:n_k], U[k][:, 1:n_k + 1]
                cons.append(ca.vec(ca.sum1(U[k] ** 2) - 1.0))
            else:
                w0 = w1 = ca.DM.zeros(3, n_k)
            Zend, rad = fn(Z[:, n0:n0 + n_k], m_iv, h_row, ca.DM(np.full((1, n_k), sg.thrust_n)),
                           ca.DM(np.full((1, n_k), sg.mass_flow_kg_s)), w0, w1)
            cons.append(ca.vec(Zend - Z[:, n0 + 1:n0 + n_k + 1]))
        f_k = fl[sg.owner]
        if f_k is not None:
            if sg.owner in first_floored and sg.owner not in seen:
                path.append(ca.norm_2(Z[0:3, n0]))
                pval.append([(env.re + f_k) / L_SCALE])
                pkind.append([0])
            path.append(ca.vec(rad))
            pval.append(np.full(int(rad.numel()), (env.re + f_k) / L_SCALE))
            pkind.append(np.zeros(int(rad.numel()), dtype=int))
        if not sg.burn and not sg.ignition and sg.owner in coast_rp:
            nodes = [n0] if sg.kepler else range(n0, n0 + n_k + 1)
            for c in nodes:
                path.append(perigee(Z[:, c]))
                pval.append([(env.re + coast_rp[sg.owner]) / L_SCALE])
                pkind.append([1])
        seen.add(sg.owner)
        if sg.burn:
            m = m - sg.mass_flow_kg_s * Dk
            if sg.free:
                mdep = True
    rf = L_SCALE * Z[0:3, g.ntot]
    vf = V_SCALE * Z[3:6, g.ntot]
    hf = ca.cross(rf, vf)
    ef = ca.cross(vf, hf) / env.mu - rf / ca.norm_2(rf)
    cons.append(ca.vertcat((hf - ca.DM(hstar)) / math.sqrt(env.mu * env.re), ca.dot(ef, ca.DM(Pst)) - estar,
                           ca.dot(ef, ca.DM(Qst))))
    # shared loads
    ineq = []
    for key in shared:
        st = stages[key]
        used = 0.0
        for i, sg in enumerate(segs):
            if sg.burn and sg.owner in st["phases"]:
                used = used + sg.mass_flow_kg_s * D[i]
        used = used + sum(phases[k].ignition_propellant_kg for k in st["phases"])
        ineq.append((used - st["load"]) / st["load"])
    w = [ca.vec(Z)] + [ca.vec(U[k]) for k in range(nseg) if segs[k].burn] + [tau, chi]
    wsym = ca.vertcat(*w)
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    lbZ = np.full((6, g.ntot + 1), -np.inf)
    ubZ = np.full((6, g.ntot + 1), np.inf)
    lbZ[:, 0] = ubZ[:, 0] = start.state / sc
    nw = [3 * (int(g.N[k]) + 1) for k in range(nseg) if segs[k].burn]
    lbx = [lbZ.ravel(order="F")] + [np.full(n, -1.5) for n in nw]
    ubx = [ubZ.ravel(order="F")] + [np.full(n, 1.5) for n in nw]
    lbx.append([segs[i].lo / T_refs[i] for i in free])
    ubx.append([segs[i].hi / T_refs[i] for i in free])
    lbx.append(np.zeros(nchi))
    ubx.append(np.full(nchi, np.inf))
    floor = ca.vertcat(*path) if path else None
    r_floor = np.concatenate([np.asarray(v, dtype=float) for v in pval]) if path else np.zeros(0)
    m_ref = float(g.m_start[-1])
    return {"x": wsym, "f": -m / m_ref, "g": ca.vertcat(*cons),
            "ineq": ca.vertcat(*ineq) if ineq else None, "floor": floor, "r_floor": r_floor,
            "path_kind": np.concatenate([np.asarray(v, dtype=int) for v in pkind]) if path else np.zeros(0, int),
            "path_fn": ca.Function("path", [wsym], [floor - ca.DM(r_floor)]) if path else None,
            "lbx": np.concatenate([np.asarray(v, dtype=float).ravel() for v in lbx]),
            "ubx": np.concatenate([np.asarray(v, dtype=float).ravel() for v in ubx]),
            "nz": 6 * (g.ntot + 1), "nchi": nchi, "free": free}


def _ipopt_solve(ca, nlp, with_floor, x0, ip):
    """One Ipopt solve of the NLP (with or without the path constraints): ``(x, converged, status,
    iterations)``; an evaluation error is a non-converged result, not an exception."""
    gsym = nlp["g"]
    lbg = [np.zeros(gsym.numel())]
    ubg = [np.zeros(gsym.numel())]
    if nlp["ineq"] is not None:
        gsym = ca.vertcat(gsym, nlp["ineq"])
        lbg.append(np.full(nlp["ineq"].numel(), -np.inf))
        ubg.append(np.zeros(nlp["ineq"].numel()))
    if with_floor:
        gsym = ca.vertcat(gsym, nlp["floor"] - ca.DM(nlp["r_floor"]))
        lbg.append(np.zeros(nlp["floor"].numel()))
        ubg.append(np.full(nlp["floor"].numel(), np.inf))
    solver = ca.nlpsol("ascent", "ipopt", {"x": nlp["x"], "f": nlp["f"], "g": gsym}, ip)
    try:
        sol = solver(x0=x0, lbx=nlp["lbx"], ubx=nlp["ubx"], lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
        st = solver.stats()
        return (np.asarray(sol["x"]).ravel(), bool(st.get("success", False)), str(st.get("return_status", "")),
                int(st.get("iter_count", -1)))
    except RuntimeError as exc:  # an evaluation error Ipopt could not recover from
        return np.asarray(x0, dtype=float), False, f"error: {exc}", -1


def _result(phases, segs, env, start, target, g, xs, T_refs, nlp, stages, converged, status, iters, build_time,
            solve_time, step):
    """The :class:`AscentResult` of the solution vector ``xs``."""
    nseg = len(segs)
    nph = len(phases)
    nz = nlp["nz"]
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    X = xs[:nz].reshape((6, g.ntot + 1), order="F").T * sc
    off = nz
    Ws = []
    for k in range(nseg):
        if segs[k].burn:
            n_u = 3 * (int(g.N[k]) + 1)
            Ws.append(xs[off:off + n_u].reshape((3, int(g.N[k]) + 1), order="F").T)
            off += n_u
        else:
            Ws.append(None)
    free = nlp["free"]
    taus = xs[off:off + len(free)]
    durs = np.array([T_refs[k] * taus[free.index(k)] if segs[k].free else float(g.dur[k]) for k in range(nseg)])
    rows = {k: [] for k in ("t", "position", "velocity", "mass", "direction", "phase", "segment")}
    iv = {k: [] for k in ("t0", "h", "phase", "segment", "nsub", "w0", "w1")}
    bm = np.zeros((nph, 3))
    pdur = np.zeros(nph)
    t_start = 0.0
    m = float(start.mass_kg)
    burned = {}
    prev = -1
    for k, p in enumerate(segs):
        n_k = int(g.N[k])
        n0 = int(g.node0[k])
        h_k = durs[k] / n_k
        j = np.arange(n_k + 1)
        if p.owner != prev:
            bm[p.owner, 0] = m
        m -= p.mass_drop_kg
        if p.owner != prev:
            bm[p.owner, 1] = m
            prev = p.owner
        rows["t"].append(t_start + h_k * j)
        rows["position"].append(X[n0:n0 + n_k + 1, 0:3])
        rows["velocity"].append(X[n0:n0 + n_k + 1, 3:6])
        rows["mass"].append(m - p.mass_flow_kg_s * h_k * j)
        Wn = Ws[k] / np.linalg.norm(Ws[k], axis=1)[:, None] if p.burn else np.full((n_k + 1, 3), np.nan)
        rows["direction"].append(Wn)
        rows["phase"].append(np.full(n_k + 1, p.owner))
        rows["segment"].append(np.full(n_k + 1, k))
        iv["t0"].append(t_start + h_k * j[:-1])
        iv["h"].append(np.full(n_k, h_k))
        iv["phase"].append(np.full(n_k, p.owner))
        iv["segment"].append(np.full(n_k, k))
        iv["nsub"].append(np.full(n_k, int(g.nsub[k]) if not g.kepler[k] else 0))
        Wr = Ws[k] if p.burn else np.full((n_k + 1, 3), np.nan)
        iv["w0"].append(Wr[:-1])
        iv["w1"].append(Wr[1:])
        if p.burn:
            key = _stage_key(phases[p.owner], p.owner)
            burned[key] = burned.get(key, 0.0) + p.mass_flow_kg_s * durs[k]
        m -= p.mass_flow_kg_s * durs[k]
        bm[p.owner, 2] = m
        pdur[p.owner] += durs[k]
        t_start += durs[k]
    rows = {k: np.concatenate(v) for k, v in rows.items()}
    iv = {k: np.concatenate(v) for k, v in iv.items()}
    rF, vF = X[-1, 0:3], X[-1, 3:6]
    el = rv_to_elements(rF, vF, env.mu)
    hstar, Pst, Qst, estar = target.vectors(env.mu)
    hf, ef = orbit_vectors(rF, vF, env.mu)
    residuals = dict(zip(TERMINAL, [*(hf - hstar), float(ef @ Pst - estar), float(ef @ Qst)]))
    st_out = {}
    for key, st in stages.items():
        ign = sum(phases[k].ignition_propellant_kg for k in st["phases"])
        used = burned.get(key, 0.0) + ign
        st_out[st["name"]] = {"load": st["load"] if st["load"] is not None else math.nan, "burned": used,
                              "ignition_propellant": ign, "burns": len(st["phases"]),
                              "residual": (st["load"] - used) if st["load"] is not None else math.nan}
    last_key = _stage_key(phases[-1], nph - 1)
    resid_prop = st_out[stages[last_key]["name"]]["residual"]
    coasts = []
    for k, p in enumerate(phases):
        if p.burn:
            continue
        sel = rows["phase"] == k
        r0, v0 = rows["position"][sel][0], rows["velocity"][sel][0]
        e0 = rv_to_elements(r0, v0, env.mu) if env.mu > 0.0 else {"r_p": math.nan, "r_a": math.nan}
        coasts.append({"phase": k, "name": p.name, "start": float(rows["t"][sel][0]), "duration": float(pdur[k]),
                       "free": bool(p.free), "perigee_altitude": e0["r_p"] - env.re,
                       "apogee_altitude": e0["r_a"] - env.re,
                       "min_altitude": float(np.min(np.linalg.norm(rows["position"][sel], axis=1)) - env.re)})
    alt = np.linalg.norm(rows["position"], axis=1) - env.re
    rk = ~g.kepler
    return AscentResult(
        converged=converged, status=status, iterations=iters, build_time=build_time, solve_time=solve_time,
        final_mass=float(m), time_of_flight=float(t_start), last_duration=float(durs[-1]),
        residual_propellant=resid_prop, boundary_masses=bm, **rows, elements=el,
        element_errors=element_errors(el, target), residuals=residuals,
        min_altitude=float(alt.min()), n_intervals=g.ntot,
        step=float(np.max(durs[rk] / g.N[rk] / g.nsub[rk])) if np.any(rk) else 0.0, intervals=iv,
        durations=pdur, segment_durations=durs, stages=st_out, coasts=coasts,
        propellant_used=float(sum(v["burned"] for v in st_out.values())),
        problem={"phases": phases, "environment": env, "start": start, "target": target})


def replay_ascent(result, rtol=1e-12, method="DOP853"):
    """Re-fly a solution's control history with scipy's ``solve_ivp`` on the same equations.

    Independent of the NLP's integrator and of CasADi (:func:`reflight`): the equations of the
    module docstring in numpy (:func:`acceleration_numpy`, exact ``|v_a|``), the mass a state
    (``m' = -mdot``, the drops applied at each segment's start), integrated interval by interval
    (the control is smooth inside one: the normalised linear direction of
    :attr:`AscentResult.intervals`).  A Kepler coast of the NLP is flown here on the full model
    (drag too, if the environment has any): the check that it was a vacuum coast.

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
    out = _reflight(pr["phases"], env, pr["start"], result.intervals, rtol=rtol, method=method)
    s = out["final"]
    el = rv_to_elements(s[0:3], s[3:6], env.mu)
    return AscentReplay(method=method, rtol=float(rtol), final=s,
                        position_diff=float(np.linalg.norm(s[0:3] - result.position[-1])),
                        velocity_diff=float(np.linalg.norm(s[3:6] - result.velocity[-1])),
                        mass_diff=float(s[6] - result.mass[-1]), elements=el,
                        element_errors=element_errors(el, target), min_altitude=out["min_altitude"],
                        nfev=out["nfev"], states=out["states"], min_altitude_by_phase=out["min_altitude_by_phase"],
                        coast_perigee_altitude=out["coast_perigee_altitude"])


def reflight(phases, environment, start, intervals, rtol=1e-12, method="DOP853"):
    """Fly a control history with ``solve_ivp`` on the numpy equations (the replay's integrator).

    Parameters
    ----------
    phases, environment, start
        As :func:`solve_ascent`.
    intervals : dict
        ``t0``, ``h`` (s), ``phase`` (index), ``w0``, ``w1`` ((n, 3): the direction at each
        interval's ends, normalised linear in between; ignored in a coast), as
        :attr:`AscentResult.intervals`, and optionally ``segment`` (the segment index, when a
        burn's ignition time makes a phase two segments; default ``phase``); a segment's mass
        drop (its phase's drop and ignition propellant) is applied at its first interval.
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
    out = _reflight(phases, environment, start, intervals, rtol=rtol, method=method)
    return out["final"], out["min_altitude"], out["nfev"]


def _reflight(phases, environment, start, intervals, rtol=1e-12, method="DOP853"):
    """:func:`reflight` with the details: the state at every interval's end, the lowest altitude
    per phase and the lowest osculating perigee altitude over each coast (nan for a burn)."""
    from scipy.integrate import solve_ivp

    phases = _as_phases(phases)
    env = _as(environment, Environment)
    start = _as(start, Start)
    segs = _segments(phases, env)
    iv = intervals
    seg_of = np.asarray(iv["segment"] if "segment" in iv else iv["phase"], dtype=int)
    s = np.concatenate([start.state, [start.mass_kg]])
    atol = 1e-9 * np.array([env.re] * 3 + [1e3] * 3 + [max(start.mass_kg, 1.0)])
    nfev = 0
    hmin = np.inf
    by_phase = np.full(len(phases), np.inf)
    rp_phase = np.full(len(phases), np.nan)
    states = [s.copy()]
    kprev = -1
    for i in range(np.asarray(iv["t0"]).size):
        k = int(seg_of[i])
        p = segs[k]
        if k != kprev:
            s[6] -= p.mass_drop_kg
            kprev = k
        t0, h = float(iv["t0"][i]), float(iv["h"][i])
        w0, w1 = np.asarray(iv["w0"][i], dtype=float), np.asarray(iv["w1"][i], dtype=float)

        def f(t, y, p=p, w0=w0, w1=w1, t0=t0, h=h):
            u = _direction(w0, w1, (t - t0) / h) if p.burn else None
            return np.concatenate([y[3:6], acceleration_numpy(env, y[0:3], y[3:6], y[6], p.thrust_n,
                                                              p.exit_area_m2, u), [-p.mass_flow_kg_s]])
        if h > 0.0:
            sol = solve_ivp(f, (t0, t0 + h), s, method=method, rtol=rtol, atol=atol)
            nfev += int(sol.nfev)
            ys = sol.y
            s = ys[:, -1].copy()
        else:
            ys = s[:, None]
        alt = np.linalg.norm(ys[0:3], axis=0) - env.re
        hmin = min(hmin, float(np.min(alt)))
        by_phase[p.owner] = min(by_phase[p.owner], float(np.min(alt)))
        if not p.burn and not p.ignition and env.mu > 0.0:
            rps = [rv_to_elements(ys[0:3, j], ys[3:6, j], env.mu)["r_p"] - env.re for j in range(ys.shape[1])]
            rp_phase[p.owner] = np.nanmin([rp_phase[p.owner], min(rps)])
        states.append(s.copy())
    return {"final": s, "min_altitude": hmin, "nfev": nfev, "states": np.array(states),
            "min_altitude_by_phase": by_phase, "coast_perigee_altitude": rp_phase}


def fly_intervals(phases, environment, start, directions, durations=None, n_intervals=None, step=4.0):
    """Fly a control history with the NLP's own integrator (the CasADi interval functions, evaluated
    numerically): what the transcription computes for given controls.

    Parameters
    ----------
    phases, environment, start
        As :func:`solve_ascent` (a free phase flies ``durations[k]``).
    directions : sequence
        Per phase: the node directions ``(N_k + 1, 3)`` (None for a coast), or one (3,) vector held
        over the phase.
    durations : sequence of float, optional
        Per phase, s: a burn's thrust time (its ignition time, if any, is flown first, unpowered,
        in one interval) (default: the fixed durations; a free phase needs it).
    n_intervals : sequence of int, optional
        Intervals per phase (default: from ``directions``' node counts, else 1).
    step : float
        Longest RK4 step, s.  A Kepler coast (:class:`Phase` ``propagator``) is the NLP's conic:
        ``chi`` solved in numpy (:func:`core.reference.kepler.solve_chi`), the state from the
        CasADi coast function.

    Returns
    -------
    ndarray (7,)
        The final position (m), velocity (m/s), mass (kg).
    """
    phases = _as_phases(phases)
    env = _as(environment, Environment)
    start = _as(start, Start)
    segs = _segments(phases, env)
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    z = start.state / sc
    m = float(start.mass_kg)
    cache = {}
    kep = None
    for sg in segs:
        k = sg.owner
        p = phases[k]
        m -= sg.mass_drop_kg
        if sg.ignition:
            D, n_k, W = float(sg.duration), 1, None
        else:
            D = float(durations[k]) if durations is not None else float(p.duration_s)
            W = None if directions[k] is None else np.atleast_2d(np.asarray(directions[k], dtype=float))
            if n_intervals is not None:
                n_k = int(n_intervals[k])
            else:
                n_k = W.shape[0] - 1 if (W is not None and W.shape[0] > 1) else 1
            if W is not None and W.shape[0] == 1:
                W = np.repeat(W, n_k + 1, axis=0)
        h = D / n_k
        if sg.kepler:
            du, tu, vu = kepler.units(env.mu, env.re)
            kep = kep or kepler.coast_function(1)
            for _ in range(n_k):
                r0, v0 = z[0:3] * L_SCALE / du, z[3:6] * V_SCALE / vu
                c = kepler.solve_chi(r0, v0, h / tu)
                r1, v1, _, _ = kep(r0, v0, c, h / tu)
                z = np.concatenate([np.asarray(r1).ravel() * du / L_SCALE, np.asarray(v1).ravel() * vu / V_SCALE])
            continue
        nsub = max(1, int(math.ceil(h / step - 1e-9)))
        fn = _interval_function(env, nsub, sg.burn, float(sg.exit_area_m2), cache)
        for j in range(n_k):
            w0 = W[j] if sg.burn else np.zeros(3)
            w1 = W[j + 1] if sg.burn else np.zeros(3)
            z = np.asarray(fn(z, m, h, sg.thrust_n, sg.mass_flow_kg_s, w0, w1)[0]).ravel()
            m -= sg.mass_flow_kg_s * h
    return np.concatenate([z * sc, [m]])


__all__ = ["AscentReplay", "AscentResult", "CircularTarget", "DELTA_III_PUBLISHED", "ElementTarget",
           "Environment", "P0_SEA_LEVEL", "Phase", "Start", "TERMINAL", "acceleration_casadi",
           "acceleration_numpy", "air_casadi", "boundary_masses", "delta_iii_problem", "element_errors",
           "elements_to_rv", "fly_intervals", "guess_flight", "orbit_vectors", "pad_start", "reflight",
           "replay_ascent", "rv_to_elements", "solve_ascent", "AltitudeFloor", "CoastPerigee", "guess_events",
           "ascent_problem", "THESIS_VEHICLE", "thesis_problem", "with_restarts"]


def ascent_problem(rec):
    """The :func:`solve_ascent` problem of a run record of vehicle description 2 (the truth's vehicle).

    The phases follow from the record's engine sets and events (:func:`core.flight.sequence.sequence_phases`),
    the last burn free (at most its burn time and its propellant); a thrust table's phases carry
    their mean thrust (:func:`core.flight.sequence.sequence_phases` splits them at every table
    point); the environment and start are the record's, resolved in ECI (the simulation frame's
    axes, :func:`core.models.frames.axes_eci`), the start's altitude floor 0 (a carrier's release:
    the start is the release, its drop a coast of its own before the first ignition); the target
    the record's elements (argp fixed: :class:`ElementTarget`; a circular one: :class:`CircularTarget`).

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
        The record is not of description 2, its target is neither circular nor an orbit by its
        elements with its periapsis fixed, or the drag has scales other than 1 (what the optimum does not model).
    """
    from ..flight.sequence import NPHASES_V2, sequence_phases
    from ..models.frames import axes_eci
    from ..models.propulsion import NPH, PH_AE, PH_F, PH_MDOT, PH_STAGE, PH_T0, PH_T1
    from ..params import ATMO_EXPONENTIAL, ATMO_US1976, MAX_GROUPS, TGT_ELEMENTS

    r = np.atleast_1d(rec)[0]
    if int(r["v2"]) != 1:
        raise ValueError("ascent_problem: the record is not of vehicle description 2 (engine sets, events)")
    circular = int(r["tgt_argp_free"]) != 0 and float(r["tgt_e"]) == 0.0
    if int(r["tgt_kind"]) != TGT_ELEMENTS or (int(r["tgt_argp_free"]) != 0 and not circular):
        raise ValueError("ascent_problem: the optimum needs a target by its elements with its periapsis fixed, "
                         "or a circular one")
    ph = np.zeros((NPHASES_V2, NPH))
    jett = np.zeros(NPHASES_V2)
    t_ign = np.zeros(MAX_GROUPS)
    t_bo = np.zeros(MAX_GROUPS)
    n = sequence_phases(r, r["gr_prop"], r["gr_mdot"], r["gr_tvac"], r["gr_dry"], True, ph, jett, t_ign, t_bo)
    phases = []
    if float(r["drop"]) > 0.0:  # a carrier's release: the drop is a coast before the first ignition
        phases.append(Phase(duration_s=float(r["drop"]), thrust_n=0.0, mass_flow_kg_s=0.0, name="drop"))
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
    if circular:
        target = CircularTarget(float(r["tgt_a"]), i, raan)
    else:
        argp = math.atan2(float(np.dot(np.cross(node, p), h)), float(np.dot(node, p))) % (2.0 * math.pi)
        target = ElementTarget(float(r["tgt_a"]), float(r["tgt_e"]), i, raan, argp)
    return {"phases": phases, "environment": env, "start": start, "target": target}
