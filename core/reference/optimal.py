"""Optimal reference ascent: minimum-propellant steering by direct multiple shooting (CasADi + Ipopt).

The one module of :mod:`core` that is not numba: it is not in the hot path
(one solve per scenario), and it imports CasADi only inside its functions, so
``import core`` does not need CasADi.

Problem (thesis Section 4.1.3, eqs 3.6, 3.7)
--------------------------------------------
From the ignition state (the release drop is flown first, as the simulator
flies it), fly the stage sequence of :func:`core.models.propulsion.stage_phases` --
for the thesis's vehicle *stage 1 burn* (160 s), *coast* (5 s), *stage 2 burn*
-- with the thrust direction as the control, and reach the target orbit with
the least propellant.  The burns of all but the last stage and the coasts have
their durations fixed by the vehicle (burn time or depletion); the last burn's
duration ``T`` is free, so at fixed thrust and mass flow the minimum
propellant ``J = int mdot dt`` (eq 3.6) is the minimum time ``T`` (eq 3.7),
which is what is minimised.  ``T`` is *not* bounded by the last stage's load
(``propellant="relaxed"``, the default; only by 99 % of the vehicle's mass):
where the load suffices the bound would be inactive and the optimum is the
same, and where it does not the optimum still exists and says how much more
propellant the orbit needs (``within_propellant``, ``propellant_margin``) --
an answer, where a bounded NLP would only fail as infeasible.

Dynamics: the simulator's (:func:`core.dynamics._rhs`, thesis eqs 2.27-2.29):
inverse-square gravity (eq 2.37), drag ``D = -1/2 rho |v_a| S Cd(M) v_a``
against the air-relative velocity (eqs 2.31, 2.32, rotating Earth if the
record says so), the 1976 standard atmosphere (:mod:`core.models.atmosphere`, eqs
2.38-2.55 corrected) written symbolically with the same layer equations
(:func:`atmosphere_casadi`; the simulator interpolates a 5 m table of them,
within 1e-7 relative), the same piecewise-linear ``Cd(Mach)`` table clamped at
its ends (:func:`cd_casadi`), the same ``rho_scale``/``cd_scale``, thrust
``F = mdot g0 Isp`` and exactly linear mass (eq 2.29), jettison masses at
burnout.

Control: pitch ``gp`` and yaw ``gy`` of the thrust direction in the xyz frame,
``u = (cos gp cos gy, sin gp cos gy, sin gy)`` (eq 3.52 with ``Gamma = 0``),
continuous and piecewise linear in time within each burn (values at the
nodes are the unknowns; they may jump between burns).  That is exactly a
sequence of the simulator's own steering laws (linear angles over an
interval), so the solution can be flown by :func:`core.dynamics.rk4_step`
unchanged (:func:`core.reference.replay.replay`).

Terminal constraints: the insertion conditions the simulator's IGM targets,
in the klm frame placed at the final position (:func:`core.flight.cutoff.velocity_error`,
eq 4.2 with 4.2c corrected): radius in the target plane ``sqrt(x^2 + y^2) =
r_f``, out-of-plane position ``z = 0``, horizontal and radial velocity
``v_k = v_f cos fpa_f``, ``v_l = v_f sin fpa_f``, out-of-plane velocity
``v_z = 0``.  Five conditions (radius, speed, flight-path angle, orbit plane);
the downrange position is free, as for IGM.

Transcription: direct multiple shooting.  The flight is cut into
``n_intervals`` intervals spread over the phases in proportion to their
durations; across each interval the state (position, velocity; scaled by
100 km and 1 km/s) is propagated by classical RK4 steps of the same form as
the simulator's (:func:`core.dynamics.rk4_step`: mass exact, angles evaluated at the
step's start, middle and end), at most ``step`` long (default: the scenario's
``dt``); continuity at the nodes is a constraint.  The last burn's intervals
scale with ``T``.  Ipopt (bundled with CasADi) solves the NLP with exact
second derivatives, from a warm start that never depends on one guidance law
flying (:func:`choose_warm_start`): the best of the IGM laws and steering forms
that reaches the orbit on the same record (the last stage's load lifted as in
the NLP), else a continuation from a lower target that one of them reaches.

The thesis used FALCON.m (direct collocation) with Ipopt, three phases, and
reports only the cost (Table 4.5: 6200.3 kg, 24.330 MN s) and the
trajectories (Figs 4.7-4.10).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..models.atmosphere import G0_ATM, GAMMA, H_TOP, R0_GEOPOT, R_AIR, T_TOP, _HB, _LB, _PB, _TB
from ..models.frames import to_klm
from ..models.gravity import gravity
from ..params import MAX_STAGES
from ..models.propulsion import PH_MDOT, PH_STAGE, PH_T0, PH_T1, PH_VEX, stage_phases
from .replay import _one, ignition_state, replay

L_SCALE = 1.0e5  # m, position scale of the NLP variables
V_SCALE = 1.0e3  # m/s, velocity scale
RESIDUALS = ("eps_rl", "eps_rm", "eps_vk", "eps_vl", "eps_vm")


def _ca():
    """The ``casadi`` module, imported on first use (``import core`` does not need it); ImportError
    with the install command if it is missing."""
    try:
        import casadi
    except ImportError as e:  # pragma: no cover - casadi is a declared dependency
        raise ImportError("core.reference.optimal needs CasADi (pip install 'casadi>=3.6')") from e
    return casadi


# ---------------------------------------------------------------------------------------------
# Symbolic models (the simulator's equations, in CasADi)
# ---------------------------------------------------------------------------------------------
def atmosphere_casadi(h):
    """Density (kg/m^3) and speed of sound (m/s) of the 1976 atmosphere, CasADi-symbolic.

    The layer equations of :func:`core.models.atmosphere.atmosphere` (thesis eqs
    2.38-2.55 corrected; NOAA-S/T 76-1562) in geopotential altitude
    ``H = r0 h / (r0 + h)``, selected by ``if_else``; density zero at and above
    ``H = 84 852 m`` (86 km geometric).  Each layer's formula is evaluated at
    ``H`` clamped into its own layer, so that the branches not selected stay
    finite (``if_else`` evaluates both, and so do their derivatives).  Below
    0 m the lowest layer is extrapolated, as in the numba model.

    Parameters
    ----------
    h : casadi.SX, casadi.MX, casadi.DM or float
        Geometric altitude, m.

    Returns
    -------
    rho, a : same type as ``h``
        Density (kg/m^3) and speed of sound ``sqrt(gamma R T)`` (m/s, eq 2.38).
    """
    ca = _ca()
    H = R0_GEOPOT * h / (R0_GEOPOT + h)
    n = len(_HB)
    rho_l = []
    T_l = []
    for i in range(n):
        hi = _HB[i + 1] if i + 1 < n else H_TOP
        Hc = ca.fmin(H, hi) if i == 0 else ca.fmin(ca.fmax(H, _HB[i]), hi)
        dh = Hc - _HB[i]
        if _LB[i] == 0.0:
            T = _TB[i] + 0.0 * dh
            p = _PB[i] * ca.exp(-G0_ATM * dh / (R_AIR * _TB[i]))
        else:
            T = _TB[i] + _LB[i] * dh
            p = _PB[i] * (T / _TB[i]) ** (-G0_ATM / (R_AIR * _LB[i]))
        rho_l.append(p / (R_AIR * T))
        T_l.append(T)
    above = H >= H_TOP
    rho = ca.if_else(above, 0.0, rho_l[-1])
    T = ca.if_else(above, T_TOP, T_l[-1])
    for i in range(n - 2, -1, -1):
        below = H < _HB[i + 1]
        rho = ca.if_else(below, rho_l[i], rho)
        T = ca.if_else(below, T_l[i], T)
    return rho, ca.sqrt(GAMMA * R_AIR * T)


def cd_casadi(mach, mach_tab, cd_tab):
    """Linear interpolation of a Cd table clamped at both ends, CasADi-symbolic.

    The same function as :func:`core.models.aero.cd_lookup`, written as a sum of
    clamped ramps ``Cd = Cd_0 + sum_i s_i clamp(M - M_i, 0, M_{i+1} - M_i)``.

    Parameters
    ----------
    mach : casadi expression
        Mach number, -.
    mach_tab, cd_tab : sequence of float
        Increasing Mach breakpoints and the drag coefficients at them.
    """
    ca = _ca()
    cd = cd_tab[0] + 0.0 * mach
    for i in range(len(mach_tab) - 1):
        dm = mach_tab[i + 1] - mach_tab[i]
        slope = (cd_tab[i + 1] - cd_tab[i]) / dm
        if slope != 0.0:
            cd = cd + slope * ca.fmin(ca.fmax(mach - mach_tab[i], 0.0), dm)
    return cd


def drag_casadi(rec, r, v):
    """Drag force (N), dynamic pressure (Pa) and Mach number (-), CasADi-symbolic.

    :func:`core.dynamics.aero_force` in CasADi: ``D = -1/2 rho |v_a| S Cd(M) v_a``
    with ``v_a = v - omega x r`` (eqs 2.31, 2.32), ``rho`` and ``Cd`` scaled by
    the record's ``rho_scale`` and ``cd_scale``; zero when the record has no
    atmosphere.

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
    r, v : casadi 3-vectors
        Position (m) and inertial velocity (m/s) in xyz.
    """
    ca = _ca()
    if int(rec["atmo_on"]) == 0:
        return 0.0 * r, 0.0 * r[0], 0.0 * r[0]
    va = v
    if int(rec["rot_on"]) != 0:
        va = v - ca.cross(ca.DM(np.asarray(rec["omega"], dtype=float)), r)
    h = ca.norm_2(r) - float(rec["re"])
    rho, snd = atmosphere_casadi(h)
    rho = rho * float(rec["rho_scale"])
    V = ca.norm_2(va)
    mach = V / snd
    n = int(rec["n_cd"])
    cd = cd_casadi(mach, [float(x) for x in rec["cd_mach"][:n]],
                   [float(x) for x in rec["cd_val"][:n]]) * float(rec["cd_scale"])
    hv = 0.5 * rho * V
    return -hv * float(rec["area"]) * cd * va, hv * V, mach


# ---------------------------------------------------------------------------------------------
# Result objects
# ---------------------------------------------------------------------------------------------
@dataclass
class Replay:
    """Re-flight of a steering history with the simulator's integrator (:func:`core.reference.replay.replay`).

    Attributes
    ----------
    refine : int
        RK4 steps per NLP step (1: the NLP's own steps).
    step : float
        Longest RK4 step, s.
    final : ndarray (7,)
        Final position (m), velocity (m/s), mass (kg).
    total_impulse : float
        N s.
    propellant_used : float
        kg.
    residuals : dict
        Insertion errors ``eps_rl, eps_rm`` (m), ``eps_vk, eps_vl, eps_vm`` (m/s).
    position_diff, velocity_diff : float
        ``|r - r_opt|`` (m) and ``|v - v_opt|`` (m/s) at the end, against the
        NLP's final state.
    traj : ndarray (n, 15)
        Time history, columns :data:`core.params.TRAJ_COLUMNS` (every RK4 step;
        pitch and yaw in the xyz frame).
    """

    refine: int
    step: float
    final: np.ndarray
    total_impulse: float
    propellant_used: float
    residuals: dict
    position_diff: float
    velocity_diff: float
    traj: np.ndarray = field(repr=False)


@dataclass
class OptimalResult:
    """Solution of the optimal reference problem (:func:`solve_optimal`).

    Attributes
    ----------
    converged : bool
        Ipopt reported success.
    status : str
        Ipopt's return status.
    iterations : int
        Ipopt iterations.
    solve_time, build_time : float
        Wall time of the Ipopt solve and of building the NLP, s.
    time_of_flight : float
        Ignition to insertion, s.
    last_burn : float
        Duration of the last (free) burn, s.
    propellant_used, final_mass : float
        kg (the propellant excludes jettisoned masses).
    total_impulse : float
        Integral of thrust, N s.
    residuals : dict
        Insertion errors of the NLP's final state in the klm frame (as
        :func:`core.flight.outputs.finish` reports them): ``eps_rl, eps_rm`` (m), ``eps_vk,
        eps_vl, eps_vm`` (m/s).
    t, position, velocity, mass, pitch, yaw, phase : ndarray
        Node histories of the NLP: time from ignition (s), xyz position (m,
        (n, 3)), velocity (m/s, (n, 3)), mass (kg), thrust pitch and yaw in the
        xyz frame (rad, nan in coasts), phase index.  A node shared by two
        phases appears twice (its controls and mass may differ across the
        boundary).
    intervals : dict of ndarray
        The steering history in the form :func:`core.reference.replay.replay` flies.
    n_intervals : int
        Shooting intervals (all phases).
    step : float
        Longest RK4 step of the transcription, s.
    phases : ndarray (nph, 6)
        The stage sequence (:func:`core.models.propulsion.stage_phases`), last burn
        end set to the solution's cut-off.
    insertion_range_angle : float
        The range angle the insertion point was held at, rad (nan: free).
    final_range_angle : float
        Range angle ``atan2(x, y)`` of the final position, rad.
    warm_start : dict
        The run used as the initial guess: ``time_of_flight`` (s),
        ``propellant_used`` (kg), ``status`` (code); when chosen by
        :func:`choose_warm_start`, also ``source`` (what it was, in words),
        ``law``, ``steering`` and ``continuation`` (the targets stepped
        through, m, if any).
    replay : Replay
        The same-step re-flight with :func:`core.dynamics.rk4_step`.
    last_stage_load, last_stage_burned : float
        Propellant loaded in the last stage, and what the optimum burns of it, kg.
    propellant_bound : str
        ``"relaxed"`` or ``"loaded"`` (:func:`solve_optimal`'s ``propellant``).
    within_propellant : bool
        The optimum fits the last stage's load (property).
    propellant_margin : float
        ``last_stage_load - last_stage_burned``, kg: what the best steering
        leaves; negative: how much more the orbit needs (property).
    out_of_reach : str or None
        :meth:`verdict` when converged beyond the load, else ``None`` (property).
    """

    converged: bool
    status: str
    iterations: int
    solve_time: float
    build_time: float
    time_of_flight: float
    last_burn: float
    propellant_used: float
    final_mass: float
    total_impulse: float
    residuals: dict
    t: np.ndarray = field(repr=False)
    position: np.ndarray = field(repr=False)
    velocity: np.ndarray = field(repr=False)
    mass: np.ndarray = field(repr=False)
    pitch: np.ndarray = field(repr=False)
    yaw: np.ndarray = field(repr=False)
    phase: np.ndarray = field(repr=False)
    intervals: dict = field(repr=False)
    n_intervals: int = 0
    step: float = 0.0
    phases: np.ndarray = field(default=None, repr=False)
    insertion_range_angle: float = math.nan
    final_range_angle: float = math.nan
    warm_start: dict = field(default_factory=dict)
    replay: Replay | None = field(default=None, repr=False)
    last_stage_load: float = math.nan
    last_stage_burned: float = math.nan
    propellant_bound: str = "relaxed"

    @property
    def propellant_margin(self):
        """``last_stage_load - last_stage_burned``, kg (negative: what the orbit needs beyond the load)."""
        return self.last_stage_load - self.last_stage_burned

    @property
    def within_propellant(self):
        """The optimum burns at most the last stage's load, within the solve's round-off (1e-6 kg)."""
        return bool(self.propellant_margin >= -1e-6)

    @property
    def out_of_reach(self):
        """The verdict (a string) when the optimum converged and needs more than the load, else ``None``."""
        return self.verdict() if self.converged and not self.within_propellant else None

    def verdict(self):
        """One sentence: converged or not, and whether the orbit is within the vehicle's propellant."""
        if not self.converged:
            return f"the optimum did not converge ({self.status}): no statement on the vehicle's reach"
        if self.within_propellant:
            return (f"within the vehicle's propellant: the best steering leaves {self.propellant_margin:.1f} kg "
                    f"of the last stage's {self.last_stage_load:.1f} kg")
        return (f"out of the vehicle's reach: the best steering needs {-self.propellant_margin:.1f} kg more "
                f"propellant than the last stage's {self.last_stage_load:.1f} kg")

    def trajectory(self):
        """Time history of the same-step re-flight (:data:`core.params.TRAJ_COLUMNS`)."""
        return None if self.replay is None else self.replay.traj

    def summary(self):
        """The figures of a Table 4.5-style row, as a flat dict (SI units).

        Keys: ``converged``, ``status``, ``iterations``, ``solve_time`` (s),
        ``build_time`` (s), ``time_of_flight`` (s), ``propellant_used`` (kg),
        ``total_impulse`` (N s), ``final_mass`` (kg), the five residuals
        ``eps_*`` (m, m/s), ``final_range_angle`` (rad), ``n_intervals``,
        ``step`` (s), ``within_propellant``, ``propellant_margin`` (kg),
        ``last_stage_load`` (kg), and the same-step re-flight's
        ``replay_position_diff`` (m), ``replay_velocity_diff`` (m/s).
        """
        d = {"converged": self.converged, "status": self.status, "iterations": self.iterations,
             "solve_time": self.solve_time, "build_time": self.build_time,
             "time_of_flight": self.time_of_flight, "propellant_used": self.propellant_used,
             "total_impulse": self.total_impulse, "final_mass": self.final_mass}
        d.update(self.residuals)
        d.update({"final_range_angle": self.final_range_angle, "n_intervals": self.n_intervals,
                  "step": self.step, "within_propellant": self.within_propellant,
                  "propellant_margin": self.propellant_margin, "last_stage_load": self.last_stage_load})
        if self.replay is not None:
            d["replay_position_diff"] = self.replay.position_diff
            d["replay_velocity_diff"] = self.replay.velocity_diff
        return d


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------
def insertion_errors(rec, r, v):
    """klm insertion errors of a state, as the simulator reports them (:func:`core.flight.outputs.finish`, eq 4.2).

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
    r, v : array-like (3,)
        Position (m) and velocity (m/s) in xyz.

    Returns
    -------
    dict
        ``eps_rl, eps_rm`` (m), ``eps_vk, eps_vl, eps_vm`` (m/s).
    """
    gam = math.atan2(r[0], r[1])
    rk, rl, rm = to_klm(gam, float(r[0]), float(r[1]), float(r[2]))
    vk, vl, vm = to_klm(gam, float(v[0]), float(v[1]), float(v[2]))
    V = float(rec["tgt_v"])
    fpa = float(rec["tgt_fpa"])
    return {"eps_rl": rl - float(rec["tgt_r"]), "eps_rm": rm,
            "eps_vk": vk - V * math.cos(fpa), "eps_vl": vl - V * math.sin(fpa), "eps_vm": vm}


def steering_angles_xyz(rec, traj):
    """Thrust pitch and yaw in the xyz frame, estimated from a recorded time history.

    The simulator records the IGM angles in the klm frame of the law in force
    (whose ``Gamma`` it does not record); this recovers the direction in xyz
    from the motion itself: over each recorded powered step, the mean
    acceleration ``(v_{k+1} - v_k) / dt`` minus gravity and drag per unit mass
    at the step's midpoint is the thrust acceleration, whose direction gives
    ``gp = atan2(a_y, a_x)``, ``gy = asin(a_z / |a|)``.  With one row per RK4
    step (``rec_every = 1``) the error is second order in the step (below
    1e-4 rad at 0.2 s on the thesis case).

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
    traj : ndarray (n, 15)
        Time history, columns :data:`core.params.TRAJ_COLUMNS`.

    Returns
    -------
    t, pitch, yaw, stage : ndarray
        Step midpoints (s), angles (rad), stage index of each powered step.
    """
    from ..dynamics import aero_force

    rec = _one(rec)
    traj = np.asarray(traj, dtype=float)
    t = traj[:, 0]
    dt = np.diff(t)
    keep = np.flatnonzero((traj[1:, 13] > 0.0) & (dt > 1e-9) & (t[:-1] >= -1e-9))
    k0 = keep
    k1 = keep + 1
    dtk = dt[keep][:, None]
    a = (traj[k1, 4:7] - traj[k0, 4:7]) / dtk
    rm = 0.5 * (traj[k0, 1:4] + traj[k1, 1:4])
    vm = 0.5 * (traj[k0, 4:7] + traj[k1, 4:7])
    mm = 0.5 * (traj[k0, 7] + traj[k1, 7])
    mu = float(rec["mu"])
    aT = np.empty_like(a)
    for j in range(keep.size):
        gx, gy, gz = gravity(rm[j, 0], rm[j, 1], rm[j, 2], mu)
        dx, dy, dz, _, _ = aero_force(rec, rm[j, 0], rm[j, 1], rm[j, 2], vm[j, 0], vm[j, 1], vm[j, 2])
        aT[j, 0] = a[j, 0] - gx - dx / mm[j]
        aT[j, 1] = a[j, 1] - gy - dy / mm[j]
        aT[j, 2] = a[j, 2] - gz - dz / mm[j]
    n = np.linalg.norm(aT, axis=1)
    pitch = np.arctan2(aT[:, 1], aT[:, 0])
    yaw = np.arcsin(np.clip(aT[:, 2] / n, -1.0, 1.0))
    return 0.5 * (t[k0] + t[k1]), pitch, yaw, traj[k1, 14].copy()


def _phases(rec):
    """The record's stage sequence (:func:`core.models.propulsion.stage_phases`), one row per phase."""
    ph = np.zeros((2 * MAX_STAGES + 1, 6))
    n = stage_phases(int(rec["n_stages"]), rec["st_isp"], rec["st_mdot"], rec["st_burn"],
                     rec["st_prop"], rec["st_coast"], float(rec["g0"]), ph)
    return ph[:n].copy()


def _allocate(durations, n_total):
    """Intervals per phase in proportion to the durations (at least one each; largest remainder)."""
    d = np.asarray(durations, dtype=float)
    share = d / d.sum() * n_total
    n = np.maximum(1, np.floor(share).astype(int))
    while n.sum() < n_total:
        n[np.argmax(share - n)] += 1
    while n.sum() > n_total and np.any(n > 1):
        i = np.argmax(np.where(n > 1, n - share, -np.inf))
        n[i] -= 1
    return n


# ---------------------------------------------------------------------------------------------
# The NLP
# ---------------------------------------------------------------------------------------------
def _interval_function(rec, nsub, thrusting, cache):
    """CasADi function: scaled state after one interval of ``nsub`` RK4 steps (rk4_step's form)."""
    key = (nsub, thrusting)
    if key in cache:
        return cache[key]
    ca = _ca()
    z0 = ca.SX.sym("z0", 6)
    m0 = ca.SX.sym("m0")
    h = ca.SX.sym("h")
    F = ca.SX.sym("F")
    mdot = ca.SX.sym("mdot")
    p0 = ca.SX.sym("p0")
    p1 = ca.SX.sym("p1")
    y0 = ca.SX.sym("y0")
    y1 = ca.SX.sym("y1")
    mu = float(rec["mu"])
    xref = ca.DM([0.0, float(rec["re"]), 0.0, 0.0, 0.0, 0.0])
    sc = ca.DM([L_SCALE] * 3 + [V_SCALE] * 3)
    x = xref + sc * z0

    def f(x, m, frac):
        r = x[0:3]
        v = x[3:6]
        r2 = ca.sumsqr(r)
        acc = -mu / (r2 * ca.sqrt(r2)) * r
        D, _, _ = drag_casadi(rec, r, v)
        acc = acc + D / m
        if thrusting:
            gp = p0 + (p1 - p0) * frac
            gy = y0 + (y1 - y0) * frac
            u = ca.vertcat(ca.cos(gp) * ca.cos(gy), ca.sin(gp) * ca.cos(gy), ca.sin(gy))
            acc = acc + F / m * u
        return ca.vertcat(v, acc)

    hs = h / nsub
    md = mdot if thrusting else 0.0
    m = m0
    for j in range(nsub):
        a0 = j / nsub
        ah = (j + 0.5) / nsub
        a1 = (j + 1.0) / nsub
        mh = m - 0.5 * hs * md
        k1 = f(x, m, a0)
        k2 = f(x + 0.5 * hs * k1, mh, ah)
        k3 = f(x + 0.5 * hs * k2, mh, ah)
        k4 = f(x + hs * k3, m - hs * md, a1)
        x = x + hs / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        m = m - hs * md
    z1 = (x - xref) / sc
    fn = ca.Function(f"iv_{nsub}_{int(thrusting)}", [z0, m0, h, F, mdot, p0, p1, y0, y1], [z1])
    cache[key] = fn
    return fn


def _warm_start(rec, traj, ph, t_nodes_list, burn):
    """States and angles of the IGM time history at the node times (linear interpolation)."""
    powered = traj[:, 0] >= -1e-9
    tr = traj[powered]
    t_all = tr[:, 0]
    # unique times (keep the last row of any repeated time)
    _, idx = np.unique(t_all[::-1], return_index=True)
    idx = len(t_all) - 1 - idx
    tr = tr[np.sort(idx)]
    tm, gp, gy, st = steering_angles_xyz(rec, traj)
    gp = np.unwrap(gp)
    states = []
    angles = []
    for k, tn in enumerate(t_nodes_list):
        states.append(np.stack([np.interp(tn, tr[:, 0], tr[:, 1 + j]) for j in range(6)]))
        if burn[k]:
            sel = st == ph[k, PH_STAGE]
            if not np.any(sel):
                sel = np.ones_like(st, dtype=bool)
            angles.append(np.stack([np.interp(tn, tm[sel], gp[sel]), np.interp(tn, tm[sel], gy[sel])]))
        else:
            angles.append(None)
    return states, angles


#: the laws :func:`choose_warm_start` flies: (law, steering) as in :mod:`core.params` (PEG's
#: steering field is unused; it is the closest to the optimum where it flies: within 0.03 % of its
#: propellant on the thesis's cases, docs/peg.md)
WARM_LAWS = (("igm-thesis", "linear-angle"), ("igm-thesis", "linear-tangent"),
             ("igm-flight", "linear-angle"), ("igm-flight", "linear-tangent"),
             ("peg", "linear-tangent"))


def _guidance_runs(rec):
    """Fly ``rec`` with every law of :data:`WARM_LAWS`, the last stage's load unlimited.

    Returns a list of ``(law, steering, out, traj)`` (one trajectory row per step).  The
    load is lifted as the relaxed NLP lifts it (:func:`solve_optimal`): a law that would
    reach the orbit with a few kilograms more still gives a flight to start from.
    """
    from ..params import CUTOFFS, LAWS, STEERINGS
    from ..flight import simulate_one

    runs = []
    for law, steering in WARM_LAWS:
        r1 = np.array([rec]).copy()
        r1["rec_every"] = 1
        r1["law"] = LAWS[law]
        r1["steering"] = STEERINGS[steering]
        if law == "igm-flight":
            r1["cut_mode"] = CUTOFFS["predicted"]
        r1["st_prop"][0, int(rec["n_stages"]) - 1] = np.inf
        out, traj = simulate_one(r1, trajectory=True)
        runs.append((law, steering, out, traj))
    return runs


def _law_name(law, steering):
    """``'igm-flight linear-tangent'``, ``'peg'`` (PEG has no IGM steering form)."""
    return f"{law} {steering}" if law.startswith("igm") else law


def _best_run(runs):
    """The run of :func:`_guidance_runs` that reaches the orbit (status ok) with the least propellant."""
    ok = [r for r in runs if int(r[2]["status"][0]) == 0]
    return min(ok, key=lambda r: float(r[2]["propellant_used"][0])) if ok else None


def _with_target(rec, lam, r_lo):
    """``rec`` with its target moved to a fraction ``lam`` of the way from a circular orbit of radius
    ``r_lo`` (``lam = 0``) to its own (``lam = 1``): radius, speed and flight-path angle interpolated."""
    r = np.array([rec]).copy()
    mu = float(rec["mu"])
    v_lo = math.sqrt(mu / r_lo)
    r["tgt_r"] = r_lo + lam * (float(rec["tgt_r"]) - r_lo)
    r["tgt_v"] = v_lo + lam * (float(rec["tgt_v"]) - v_lo)
    r["tgt_fpa"] = lam * float(rec["tgt_fpa"])
    return r[0]


def choose_warm_start(rec, n_intervals=105, step=None, tol=1e-10, max_iter=500, progress=None,
                      propellant="relaxed"):
    """An initial guess for :func:`solve_optimal` that never depends on one law flying.

    1. Fly the record with every law of :data:`WARM_LAWS` (the last stage's load unlimited,
       as the relaxed NLP has it) and take the one that reaches the orbit with the least
       propellant.
    2. If none does: continuation from a lower target.  The target is lowered (circular, in
       steps of a tenth of the climb from the release) until a law reaches it; the optimum
       there is solved, and the target raised back in steps (radius, speed and flight-path
       angle interpolated), each optimum starting from the last (a step that fails is
       halved, down to 1/64 of the way).

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
    n_intervals, step, tol, max_iter, propellant
        Passed to the continuation's solves (its intermediate targets at a tolerance of at
        most 1e-8).
    progress : callable, optional
        Called with a line of text at each continuation step.

    Returns
    -------
    warm : (out, traj) or OptimalResult
        What :func:`solve_optimal` takes as ``warm``.
    info : dict
        ``source`` (in words), ``law``, ``steering``, ``continuation`` (targets stepped
        through, m above the Earth's radius); after a continuation that reached the
        record's own target, ``solved``: that optimum (at the insertion conditions, point
        free), which :func:`solve_optimal` then returns instead of solving it again.

    Raises
    ------
    RuntimeError
        No law reaches any orbit from this release, down to 20 km above it (there is
        nothing to start from; the release itself is then the problem).
    """
    say = progress or (lambda msg: None)
    rec = _one(rec)
    best = _best_run(_guidance_runs(rec))
    if best is not None:
        law, steering, out, traj = best
        return (out, traj), {"source": f"{_law_name(law, steering)} (the best law reaching the orbit)", "law": law,
                             "steering": steering, "continuation": []}
    re_ = float(rec["re"])
    r_rel = float(np.linalg.norm(rec["r0"]))
    r_t = float(rec["tgt_r"])
    climb = r_t - r_rel
    found = None
    for k in range(1, 10):
        r_lo = r_t - k * 0.1 * climb
        if r_lo - r_rel < 20e3:
            break
        found = _best_run(_guidance_runs(_with_target(rec, 0.0, r_lo)))
        if found is not None:
            break
    if found is None:
        raise RuntimeError("no IGM law reaches an orbit from this release (down to 20 km above it): "
                           "no initial guess for the optimum")
    law, steering, out, traj = found
    say(f"continuation: {law} {steering} reaches {(r_lo - re_) / 1e3:.1f} km; raising the target")
    warm = (out, traj)
    lam = 0.0
    dlam = 0.25
    path = []
    res = None
    while lam < 1.0:
        nxt = min(1.0, lam + dlam)
        rk = rec if nxt == 1.0 else _with_target(rec, nxt, r_lo)
        trial = solve_optimal(rk, n_intervals=n_intervals, step=step, warm=warm,
                              tol=tol if nxt == 1.0 else max(tol, 1e-8), max_iter=max_iter, propellant=propellant)
        if trial.converged:
            res = trial
            warm = trial
            lam = nxt
            path.append(float(rk["tgt_r"]) - re_)
            say(f"continuation: optimum at {path[-1] / 1e3:.1f} km")
            dlam = min(0.5, 2.0 * dlam)
        else:
            dlam *= 0.5
            if dlam < 1.0 / 64.0:
                break
    src = (f"continuation from {(r_lo - re_) / 1e3:.1f} km ({_law_name(law, steering)}) through "
           + ", ".join(f"{h / 1e3:.1f}" for h in path) + " km")
    info = {"source": src, "law": law, "steering": steering, "continuation": path}
    if res is None or lam < 1.0:
        info["source"] += f"; stopped at {lam:.3f} of the way"
    else:
        info["solved"] = res
    return (res if res is not None else (out, traj)), info


@dataclass
class _Grid:
    """The transcription's grid (:func:`_grid`): one entry per phase of the stage sequence."""

    dur: np.ndarray  # phase durations, s (the last burn's: the reference ``T_ref``)
    N: np.ndarray  # shooting intervals per phase
    nsub: np.ndarray  # RK4 steps per interval
    burn: np.ndarray  # the phase burns (bool)
    mdot: np.ndarray  # mass flow, kg/s
    F: np.ndarray  # thrust, N
    jett: np.ndarray  # mass jettisoned at the phase's end, kg
    xref: np.ndarray  # (6,) the state the NLP's scaled state is measured from: (0, re, 0) m, 0 m/s
    sc: np.ndarray  # (6,) scales of the NLP's state: L_SCALE m, V_SCALE m/s
    ntot: int  # intervals in all


def _checked(rec, n_intervals, step, insertion, propellant):
    """:func:`solve_optimal`'s arguments checked: the record, the longest RK4 step (s) and the
    stage sequence (:func:`_phases`); raises TypeError or ValueError as it documents."""
    rec = _one(rec)
    if isinstance(n_intervals, bool) or not isinstance(n_intervals, (int, np.integer)):
        raise TypeError(f"n_intervals must be an integer, got {n_intervals!r}")
    step = float(rec["dt"]) if step is None else float(step)
    if not (step > 0.0 and math.isfinite(step)):
        raise ValueError(f"step must be a positive number of seconds, got {step!r}")
    ph = _phases(rec)
    nph = ph.shape[0]
    if n_intervals < nph:
        raise ValueError(f"n_intervals must be at least the number of phases ({nph}), got {n_intervals}")
    if not ph[-1, PH_MDOT] > 0.0:
        raise ValueError("the last phase of the stage sequence must be a burn")
    if isinstance(insertion, str):
        if insertion not in ("orbit", "igm"):
            raise ValueError(f"insertion must be 'orbit', 'igm' or a range angle in rad, got {insertion!r}")
    elif isinstance(insertion, bool) or not isinstance(insertion, (int, float, np.floating)) \
            or not math.isfinite(float(insertion)):
        raise ValueError(f"insertion must be 'orbit', 'igm' or a finite range angle in rad, got {insertion!r}")
    if propellant not in ("relaxed", "loaded"):
        raise ValueError(f"propellant must be 'relaxed' or 'loaded', got {propellant!r}")
    return rec, step, ph


def _warm_run(warm):
    """The output record (or its three figures: ``time_of_flight``, ``propellant_used``,
    ``status``) and the time history of a warm start: a guidance run ``(out, traj)``, or an
    :class:`OptimalResult` (its same-step re-flight)."""
    if isinstance(warm, OptimalResult):
        wtraj = warm.replay.traj
        wout = {"time_of_flight": warm.time_of_flight, "propellant_used": warm.propellant_used, "status": 0}
    else:
        wout, wtraj = warm
        wout = np.atleast_1d(wout)[0]
    return wout, wtraj


def _last_burn(rec, ph, wtraj, propellant):
    """The ignition state and the last burn's duration: its reference and its bound.

    Returns ``s_ign`` (7: position m, velocity m/s, mass kg at ignition: the warm start's
    ``t = 0`` row, else the release drop flown here, :func:`ignition_state`), ``T_ref`` (s: the
    warm start's last burn, within the bound; the NLP's variable is ``T / T_ref``) and ``T_max``
    (s: the load's depletion if ``propellant == "loaded"``, else the time to burn 99 % of the
    mass left at the last ignition).
    """
    nph = ph.shape[0]
    t_last0 = ph[-1, PH_T0]
    t_dep = ph[-1, PH_T1] - t_last0  # depletion of the last stage (inf if unlimited)
    # the simulator's ignition state (the warm start's t = 0 row), else the drop flown here
    at0 = np.flatnonzero(wtraj[:, 0] == 0.0)
    s_ign = wtraj[at0[-1], 1:8].copy() if at0.size else ignition_state(rec)
    # mass at the last ignition: the vehicle's at ignition less the earlier burns and jettisons
    m_last = float(s_ign[6])
    for k in range(nph - 1):
        if ph[k, PH_MDOT] > 0.0:
            m_last -= ph[k, PH_MDOT] * (ph[k, PH_T1] - ph[k, PH_T0]) + float(rec["st_jett"][int(ph[k, PH_STAGE])])
    T_mass = 0.99 * m_last / ph[-1, PH_MDOT]  # the relaxation's bound: 1 % of the mass left
    T_ref = float(wtraj[-1, 0]) - t_last0
    if not (T_ref > 1.0):
        T_ref = 0.5 * t_dep if math.isfinite(t_dep) else 10.0
    T_max = t_dep if (propellant == "loaded" and math.isfinite(t_dep)) else T_mass
    T_ref = min(T_ref, T_max)
    return s_ign, T_ref, T_max


def _grid(rec, ph, T_ref, n_intervals, step):
    """The shooting grid: ``n_intervals`` spread over the phases in proportion to their durations
    (the last burn's taken as ``T_ref``, s; :func:`_allocate`), each interval in RK4 steps of at
    most ``step`` (s), and the phases' thrust, mass flow and jettison masses."""
    nph = ph.shape[0]
    dur = ph[:, PH_T1] - ph[:, PH_T0]
    dur[-1] = T_ref
    N = _allocate(dur, int(n_intervals))
    burn = ph[:, PH_MDOT] > 0.0
    nsub = np.maximum(1, np.ceil(dur / N / step - 1e-9).astype(int))
    vex = ph[:, PH_VEX]
    mdot = ph[:, PH_MDOT]
    F = mdot * vex
    jett = np.array([float(rec["st_jett"][int(ph[k, PH_STAGE])]) if burn[k] else 0.0
                     for k in range(nph)])
    xref = np.array([0.0, float(rec["re"]), 0.0, 0.0, 0.0, 0.0])
    sc = np.array([L_SCALE] * 3 + [V_SCALE] * 3)
    return _Grid(dur=dur, N=N, nsub=nsub, burn=burn, mdot=mdot, F=F, jett=jett, xref=xref, sc=sc,
                 ntot=int(N.sum()))


def _shooting(ca, rec, g, T_ref, m_ign):
    """The NLP's variables and its continuity constraints (direct multiple shooting).

    Variables: the scaled state at every node ``Z`` (6 x (ntot + 1)), the pitch and yaw at the
    nodes of each burn ``U[k]`` (2 x (N[k] + 1), rad; None for a coast) and ``tau = T / T_ref``,
    the last burn's scaled duration.  Constraints: the state at each interval's end, propagated
    by :func:`_interval_function` from the node at its start (mass exactly linear from
    ``m_ign``, kg, less the jettisons), equals the next node.  Returns ``Z, U, tau, cons``.
    """
    nph = g.N.shape[0]
    Z = ca.MX.sym("Z", 6, g.ntot + 1)
    U = [ca.MX.sym(f"U{k}", 2, int(g.N[k]) + 1) if g.burn[k] else None for k in range(nph)]
    tau = ca.MX.sym("tau")
    T = T_ref * tau
    cons = []
    cache = {}
    node0 = 0
    m_start = m_ign
    for k in range(nph):
        n_k = int(g.N[k])
        Dk = T if k == nph - 1 else float(g.dur[k])
        h_k = Dk / n_k
        fn = _interval_function(rec, int(g.nsub[k]), bool(g.burn[k]), cache).map(n_k)
        j = np.arange(n_k)
        if k == nph - 1:
            m_iv = m_start - g.mdot[k] * h_k * ca.DM(j.reshape(1, -1))
            h_row = ca.repmat(h_k, 1, n_k)
        else:
            m_iv = ca.DM((m_start - g.mdot[k] * h_k * j).reshape(1, -1))
            h_row = ca.DM(np.full((1, n_k), h_k))
        if g.burn[k]:
            Uk = U[k]
            args = [Z[:, node0:node0 + n_k], m_iv, h_row, ca.DM(np.full((1, n_k), g.F[k])),
                    ca.DM(np.full((1, n_k), g.mdot[k])), Uk[0, 0:n_k], Uk[0, 1:n_k + 1],
                    Uk[1, 0:n_k], Uk[1, 1:n_k + 1]]
        else:
            zero = ca.DM.zeros(1, n_k)
            args = [Z[:, node0:node0 + n_k], m_iv, h_row, zero, zero, zero, zero, zero, zero]
        Zend = fn(*args)
        cons.append(ca.vec(Zend - Z[:, node0 + 1:node0 + n_k + 1]))
        m_start = m_start - g.mdot[k] * Dk - g.jett[k]
        node0 += n_k
    return Z, U, tau, cons


def _terminal(ca, rec, zf, xref, insertion, wtraj):
    """The insertion conditions on the last node's scaled state ``zf`` (module docstring), scaled
    like the state: radius in the target plane ``sqrt(x^2 + y^2) = r_f``, ``z = 0``,
    ``v_k = v_f cos fpa_f``, ``v_l = v_f sin fpa_f``, ``v_z = 0``; with a fixed insertion point
    (``insertion`` ``"igm"``: the warm start's final range angle, or a float: that angle, rad)
    also its downrange position in that point's klm frame, ``k = 0`` (eq 3.58a).

    Returns the list of constraint expressions and the fixed range angle (rad; nan: free).
    """
    rf = xref[0:3] + L_SCALE * zf[0:3]
    vf = V_SCALE * zf[3:6]
    rxy = ca.sqrt(rf[0] ** 2 + rf[1] ** 2)
    vk = (rf[1] * vf[0] - rf[0] * vf[1]) / rxy
    vl = (rf[0] * vf[0] + rf[1] * vf[1]) / rxy
    Vt = float(rec["tgt_v"])
    fpa = float(rec["tgt_fpa"])
    cons = [ca.vertcat((rxy - float(rec["tgt_r"])) / L_SCALE, rf[2] / L_SCALE,
                       (vk - Vt * math.cos(fpa)) / V_SCALE, (vl - Vt * math.sin(fpa)) / V_SCALE,
                       vf[2] / V_SCALE)]
    if insertion == "orbit":
        return cons, math.nan
    gam_f = (math.atan2(float(wtraj[-1, 1]), float(wtraj[-1, 2])) if insertion == "igm"
             else float(insertion))
    cons.append((math.cos(gam_f) * rf[0] - math.sin(gam_f) * rf[1]) / L_SCALE)
    return cons, gam_f


def _initial_guess(rec, ph, g, wtraj, s_ign, T_ref):
    """The NLP's initial guess, in its variables' order (``Z``, each burn's ``U``, ``tau``): the
    warm start's states and steering angles at the node times (:func:`_warm_start`; the last
    burn's nodes over ``T_ref``, s), the first node at the ignition state, ``tau = 1``."""
    nph = ph.shape[0]
    t_nodes = []
    for k in range(nph):
        Dk = T_ref if k == nph - 1 else float(g.dur[k])
        t_nodes.append(ph[k, PH_T0] + Dk * np.arange(int(g.N[k]) + 1) / g.N[k])
    st_guess, ang_guess = _warm_start(rec, wtraj, ph, t_nodes, g.burn)
    Z0 = np.zeros((6, g.ntot + 1))
    node0 = 0
    for k in range(nph):
        Z0[:, node0:node0 + int(g.N[k]) + 1] = ((st_guess[k].T - g.xref) / g.sc).T
        node0 += int(g.N[k])
    Z0[:, 0] = (s_ign[:6] - g.xref) / g.sc
    x0 = [Z0.ravel(order="F")]
    for k in range(nph):
        if g.burn[k]:
            x0.append(ang_guess[k].ravel(order="F"))
    x0.append([1.0])
    return np.concatenate(x0)


def _bounds(g, s_ign, T_ref, T_max):
    """Lower and upper bounds of the NLP's variables: the first node fixed at the ignition state,
    the other states free, pitch within +-2 pi and yaw within +-pi/2 (rad), the last burn between
    1 ms and ``T_max`` (s; ``tau`` scaled by ``T_ref``)."""
    z_ign = (s_ign[:6] - g.xref) / g.sc
    lbZ = np.full((6, g.ntot + 1), -np.inf)
    ubZ = np.full((6, g.ntot + 1), np.inf)
    lbZ[:, 0] = ubZ[:, 0] = z_ign
    lbx = [lbZ.ravel(order="F")]
    ubx = [ubZ.ravel(order="F")]
    for k in range(g.N.shape[0]):
        if g.burn[k]:
            lb = np.empty((2, int(g.N[k]) + 1))
            ub = np.empty((2, int(g.N[k]) + 1))
            lb[0] = -2.0 * math.pi
            ub[0] = 2.0 * math.pi
            lb[1] = -0.5 * math.pi
            ub[1] = 0.5 * math.pi
            lbx.append(lb.ravel(order="F"))
            ubx.append(ub.ravel(order="F"))
    lbx.append([1e-3 / T_ref])
    ubx.append([T_max / T_ref])
    return np.concatenate(lbx), np.concatenate(ubx)


def _ipopt(ca, wsym, tau, gsym, x0, lbx, ubx, tol, max_iter, print_level, t_build):
    """Minimise ``tau`` subject to ``gsym = 0`` and the bounds with Ipopt (exact Hessian).

    Returns the solution vector, Ipopt's statistics, the build time (s: from ``t_build``, a
    ``time.perf_counter()``, to the solver's creation) and the solve time (s).
    """
    nlp = {"x": wsym, "f": tau, "g": gsym}
    opts = {"ipopt.print_level": int(print_level), "print_time": False, "ipopt.sb": "yes",
            "ipopt.tol": float(tol), "ipopt.max_iter": int(max_iter)}
    solver = ca.nlpsol("optimal_ascent", "ipopt", nlp, opts)
    build_time = time.perf_counter() - t_build
    t0 = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
    solve_time = time.perf_counter() - t0
    return np.asarray(sol["x"]).ravel(), solver.stats(), build_time, solve_time


def _unpack(xs, g, T_ref):
    """The solution vector as node states (``(ntot + 1, 6)``: m, m/s, xyz), each burn's node
    angles (2 x (N[k] + 1), rad; None for a coast) and the last burn's duration (s)."""
    nz = 6 * (g.ntot + 1)
    Zs = xs[:nz].reshape((6, g.ntot + 1), order="F")
    off = nz
    Us = []
    for k in range(g.N.shape[0]):
        if g.burn[k]:
            n_u = 2 * (int(g.N[k]) + 1)
            Us.append(xs[off:off + n_u].reshape((2, int(g.N[k]) + 1), order="F"))
            off += n_u
        else:
            Us.append(None)
    T_opt = float(xs[off]) * T_ref
    return (Zs.T * g.sc + g.xref), Us, T_opt


def _histories(ph, g, X, Us, T_opt, m_ign):
    """The node histories and the steering intervals of a solution.

    Returns ``nodes`` (``t``, ``position``, ``velocity``, ``mass``, ``pitch``, ``yaw``,
    ``phase``: :class:`OptimalResult`'s, a node shared by two phases twice), the intervals
    :func:`core.reference.replay.replay` flies, and the final mass (kg: the last burn's
    jettison happens after insertion).
    """
    rows_t, rows_r, rows_v, rows_m, rows_p, rows_y, rows_k = [], [], [], [], [], [], []
    iv = {k: [] for k in ("t0", "h", "nsub", "F", "mdot", "p0", "p1", "y0", "y1", "jett", "stage")}
    nph = ph.shape[0]
    node0 = 0
    m_start = m_ign
    t_start = 0.0
    for k in range(nph):
        n_k = int(g.N[k])
        Dk = T_opt if k == nph - 1 else float(g.dur[k])
        h_k = Dk / n_k
        j = np.arange(n_k + 1)
        rows_t.append(t_start + h_k * j)
        rows_r.append(X[node0:node0 + n_k + 1, 0:3])
        rows_v.append(X[node0:node0 + n_k + 1, 3:6])
        rows_m.append(m_start - g.mdot[k] * h_k * j)
        if g.burn[k]:
            rows_p.append(Us[k][0])
            rows_y.append(Us[k][1])
        else:
            rows_p.append(np.full(n_k + 1, np.nan))
            rows_y.append(np.full(n_k + 1, np.nan))
        rows_k.append(np.full(n_k + 1, k))
        iv["t0"].append(t_start + h_k * j[:-1])
        iv["h"].append(np.full(n_k, h_k))
        iv["nsub"].append(np.full(n_k, int(g.nsub[k])))
        iv["F"].append(np.full(n_k, g.F[k] if g.burn[k] else 0.0))
        iv["mdot"].append(np.full(n_k, g.mdot[k]))
        iv["p0"].append(rows_p[-1][:-1])
        iv["p1"].append(rows_p[-1][1:])
        iv["y0"].append(rows_y[-1][:-1])
        iv["y1"].append(rows_y[-1][1:])
        jj = np.zeros(n_k)
        if k > 0:
            jj[0] = g.jett[k - 1]
        iv["jett"].append(jj)
        iv["stage"].append(np.full(n_k, ph[k, PH_STAGE]))
        m_start = m_start - g.mdot[k] * Dk - g.jett[k]
        t_start += Dk
        node0 += n_k
    nodes = {"t": rows_t, "position": rows_r, "velocity": rows_v, "mass": rows_m, "pitch": rows_p,
             "yaw": rows_y, "phase": rows_k}
    return ({k: np.concatenate(v) for k, v in nodes.items()}, {k: np.concatenate(v) for k, v in iv.items()},
            m_start + g.jett[-1])


def _result(rec, ph, g, xs, stats, times, T_ref, m_ign, gam_f, wout, chosen, propellant):
    """The :class:`OptimalResult` of Ipopt's solution ``xs`` (``times``: build and solve time, s),
    with its same-step re-flight (:func:`replay_optimal`)."""
    X, Us, T_opt = _unpack(xs, g, T_ref)
    nodes, iv, m_final = _histories(ph, g, X, Us, T_opt, m_ign)
    nph = ph.shape[0]
    burn = g.burn
    rF = X[-1, 0:3]
    vF = X[-1, 3:6]
    impulse = float(np.sum(g.F[burn] * np.where(np.arange(nph)[burn] == nph - 1, T_opt, g.dur[burn])))
    used = float(np.sum(g.mdot * np.where(np.arange(nph) == nph - 1, T_opt, g.dur)))
    phases_out = ph.copy()
    phases_out[-1, PH_T1] = phases_out[-1, PH_T0] + T_opt
    res = OptimalResult(
        converged=bool(stats.get("success", False)), status=str(stats.get("return_status", "")),
        iterations=int(stats.get("iter_count", -1)), solve_time=times[1], build_time=times[0],
        time_of_flight=float(ph[-1, PH_T0] + T_opt), last_burn=float(T_opt), propellant_used=used,
        final_mass=float(m_final), total_impulse=impulse, residuals=insertion_errors(rec, rF, vF),
        **nodes, intervals=iv, n_intervals=g.ntot,
        step=float(np.max(np.where(np.arange(nph) == nph - 1, T_opt, g.dur) / g.N / g.nsub)),
        phases=phases_out, insertion_range_angle=gam_f,
        final_range_angle=math.atan2(float(rF[0]), float(rF[1])),
        warm_start={"time_of_flight": float(wout["time_of_flight"]),
                    "propellant_used": float(wout["propellant_used"]), "status": int(wout["status"]),
                    **chosen},
        last_stage_load=float(rec["st_prop"][int(ph[-1, PH_STAGE])]),
        last_stage_burned=float(g.mdot[-1] * T_opt),
        propellant_bound=propellant)
    res.replay = replay_optimal(rec, res, refine=1)
    return res


def solve_optimal(rec, n_intervals=105, step=None, insertion="orbit", warm=None, tol=1e-10,
                  max_iter=500, print_level=0, propellant="relaxed"):
    """Solve the minimum-propellant ascent of a run record (see the module docstring).

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
        The true vehicle, environment, release, target (the guidance fields are
        used only by the IGM warm start).
    n_intervals : int
        Shooting intervals over the whole flight from ignition (spread over the
        phases in proportion to their durations, at least one each; the
        controls are piecewise linear over them).  Default 105: about 2 s each
        on the thesis case.
    step : float, optional
        Longest RK4 step inside an interval, s (default: ``rec.dt``, the
        simulator's step).
    insertion : {"orbit", "igm"} or float
        ``"orbit"`` (default): the five insertion conditions IGM targets, the
        downrange position free.  ``"igm"``: also the insertion point -- its
        range angle ``atan2(x, y)`` fixed at the IGM run's (the warm start's)
        final one, so the final position and velocity vectors are both fixed
        (the thesis's "same end conditions" as IGM and E guidance).  A float:
        that range angle, rad.
    warm : (out, traj) or OptimalResult, optional
        A guidance run of ``rec`` (:func:`core.flight.simulate_one` with
        ``trajectory=True``, one row per step), or another optimum (of a
        nearby problem: its same-step re-flight), to start from.  When not
        given, :func:`choose_warm_start` picks the best law that reaches the
        orbit, or continues from a lower target.
    tol : float
        Ipopt's convergence tolerance (on the scaled NLP).
    max_iter : int
        Ipopt's iteration limit.
    print_level : int
        Ipopt's output level (0: silent).
    propellant : {"relaxed", "loaded"}
        ``"relaxed"`` (default): the last burn may outlast the last stage's
        load (up to 99 % of the vehicle's mass), so that an orbit beyond the
        vehicle's propellant still has an optimum, which says how much is
        missing (``within_propellant``, ``propellant_margin``); where the
        load suffices the bound is inactive and the optimum is the same.
        ``"loaded"``: the last burn is bounded by the load (an orbit beyond it
        is then an infeasible NLP).

    Returns
    -------
    OptimalResult
        Always returned; ``converged`` says whether Ipopt succeeded,
        ``within_propellant`` whether the optimum fits the last stage's load.

    Raises
    ------
    ValueError, TypeError
        Bad arguments (not a run record, ``n_intervals`` below the number of
        phases, ``step`` not positive).

    Notes
    -----
    The steps: the arguments (:func:`_checked`), the warm start (:func:`choose_warm_start`,
    :func:`_warm_run`), the ignition state and the last burn's bounds (:func:`_last_burn`), the
    grid (:func:`_grid`), the transcription (:func:`_shooting`, :func:`_terminal`), the initial
    guess and bounds (:func:`_initial_guess`, :func:`_bounds`), the solve (:func:`_ipopt`) and
    the result (:func:`_result`).
    """
    rec, step, ph = _checked(rec, n_intervals, step, insertion, propellant)
    ca = _ca()
    t_build = time.perf_counter()
    chosen = {}
    if warm is None:
        warm, chosen = choose_warm_start(rec, n_intervals=n_intervals, step=step, tol=tol, max_iter=max_iter,
                                         propellant=propellant)
        solved = chosen.pop("solved", None)
        if solved is not None and insertion == "orbit":
            # the continuation's last step was this very problem
            solved.warm_start = {**solved.warm_start, **chosen}
            return solved
    wout, wtraj = _warm_run(warm)
    s_ign, T_ref, T_max = _last_burn(rec, ph, wtraj, propellant)
    g = _grid(rec, ph, T_ref, n_intervals, step)
    Z, U, tau, cons = _shooting(ca, rec, g, T_ref, s_ign[6])
    terminal, gam_f = _terminal(ca, rec, Z[:, g.ntot], g.xref, insertion, wtraj)
    w = [ca.vec(Z)] + [ca.vec(U[k]) for k in range(ph.shape[0]) if g.burn[k]] + [tau]
    wsym = ca.vertcat(*w)
    gsym = ca.vertcat(*(cons + terminal))
    x0 = _initial_guess(rec, ph, g, wtraj, s_ign, T_ref)
    lbx, ubx = _bounds(g, s_ign, T_ref, T_max)
    xs, stats, build_time, solve_time = _ipopt(ca, wsym, tau, gsym, x0, lbx, ubx, tol, max_iter, print_level,
                                               t_build)
    return _result(rec, ph, g, xs, stats, (build_time, solve_time), T_ref, s_ign[6], gam_f, wout, chosen,
                   propellant)


def replay_optimal(rec, result, refine=1):
    """Fly an optimal steering history open-loop with the simulator's integrator.

    Parameters
    ----------
    rec : record of :data:`core.params.RUN_DTYPE`
        The record the solution was computed for.
    result : OptimalResult
    refine : int
        RK4 steps per NLP RK4 step (1: the same steps as the NLP; larger: a
        finer step on the same steering law, a discretisation check).

    Returns
    -------
    Replay
    """
    if isinstance(refine, bool) or not isinstance(refine, (int, np.integer)) or refine < 1:
        raise ValueError(f"refine must be an integer >= 1, got {refine!r}")
    rec = _one(rec)
    iv = dict(result.intervals)
    iv["nsub"] = iv["nsub"] * int(refine)
    s0 = np.concatenate([result.position[0], result.velocity[0], result.mass[:1]])
    final, impulse, traj = replay(rec, iv, s0=s0, trajectory=True)
    m_ign = s0[6]
    jett = float(np.sum(iv["jett"]))
    return Replay(refine=int(refine), step=float(np.max(iv["h"] / iv["nsub"])), final=final,
                  total_impulse=impulse, propellant_used=float(m_ign - final[6] - jett),
                  residuals=insertion_errors(rec, final[0:3], final[3:6]),
                  position_diff=float(np.linalg.norm(final[0:3] - result.position[-1])),
                  velocity_diff=float(np.linalg.norm(final[3:6] - result.velocity[-1])),
                  traj=traj)


__all__ = ["OptimalResult", "Replay", "atmosphere_casadi", "cd_casadi", "choose_warm_start", "drag_casadi",
           "insertion_errors", "replay_optimal", "solve_optimal", "steering_angles_xyz"]
