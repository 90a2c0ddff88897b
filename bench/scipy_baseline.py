"""Plain numpy + scipy.integrate.solve_ivp baseline of one ascent (the model of core/sim.py).

The equations of motion are written here again in numpy/Python, independently of
:mod:`core`: inverse-square gravity, the U.S. Standard Atmosphere 1976 (0-86 km; either the
kernel's model -- the standard's equations tabulated every 5 m of geopotential altitude and
interpolated linearly, ``atmosphere="table"``, the default, reading the numpy table that
:mod:`core.atmosphere` builds -- or this file's own implementation of the equations from the
standard's constants, ``atmosphere="exact"``, a model that differs from the kernel's by up to
1e-7 in density and moves the insertion point by ~0.1 mm), drag from the Cd table with
``np.interp`` (clamped), the air-relative velocity on a rotating Earth, and the stage
sequence with its coast.  The guidance is the project's IGM run as *pure Python*: the
``py_func`` of :func:`core.guidance.igm.igm_solve` with every jitted helper it calls replaced by
its own ``py_func`` (see :func:`pythonize`), so that nothing of the baseline runs
compiled code.

Each segment between events (guidance cycles every ``upd`` seconds, burnout, coast end)
is integrated by ``solve_ivp`` (DOP853, tight tolerances).  The cut-off (thesis eq 4.4:
``|eps_v|`` stops decreasing) is a terminal event on ``d|eps_v|^2/dt = 0`` crossing from
negative to positive, armed in the last burn when the predicted time to go is below
``arm`` -- located by solve_ivp's root finder on the dense output.

Usage::

    PYTHONPATH=. python bench/scipy_baseline.py [campaigns/thesis-mc-nominal.toml]
"""
from __future__ import annotations

import inspect
import math
import sys
import time
import types
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import core.models.atmosphere as catm  # noqa: E402
import core.guidance.igm as igm  # noqa: E402
import core.models.propulsion as prop  # noqa: E402
from core.params import MAX_STAGES  # noqa: E402


# ------------------------------------------------------------------ pure-Python guidance
def pythonize(dispatcher, _cache=None):
    """The pure-Python version of a numba dispatcher, with its jitted callees pythonized too."""
    import numba.core.registry

    cache = {} if _cache is None else _cache
    if dispatcher in cache:
        return cache[dispatcher]
    f = dispatcher.py_func
    g = dict(f.__globals__)
    pf = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
    cache[dispatcher] = pf
    for name, val in list(g.items()):
        if isinstance(val, numba.core.registry.CPUDispatcher):
            g[name] = pythonize(val, cache)
    return pf


igm_solve_py = pythonize(igm.igm_solve)
stage_phases_py = pythonize(prop.stage_phases)
_IGM_HAS_TAU = "tau_now" in inspect.signature(igm.igm_solve.py_func).parameters
_IGM_HAS_STEERING = "steering" in inspect.signature(igm.igm_solve.py_func).parameters

# ------------------------------------------------------------------ US 1976 atmosphere
_RSTAR, _M0, _G0, _R0 = 8.31432, 28.9644e-3, 9.80665, 6356766.0
_RAIR = _RSTAR / _M0
_HB = np.array([0.0, 11e3, 20e3, 32e3, 47e3, 51e3, 71e3, 84852.0])
_LB = np.array([-6.5e-3, 0.0, 1e-3, 2.8e-3, 0.0, -2.8e-3, -2e-3])
_TB = [288.15]
_PB = [101325.0]
for _i in range(7):
    _dh = _HB[_i + 1] - _HB[_i]
    _T1 = _TB[_i] + _LB[_i] * _dh
    _PB.append(_PB[_i] * math.exp(-_G0 * _dh / (_RAIR * _TB[_i])) if _LB[_i] == 0.0
               else _PB[_i] * (_T1 / _TB[_i]) ** (-_G0 / (_RAIR * _LB[_i])))
    _TB.append(_T1)


def atmosphere_1976(z):
    """(T K, p Pa, rho kg/m^3) at geometric altitude z (m); vacuum above 86 km."""
    H = _R0 * z / (_R0 + z)
    if H >= _HB[7]:
        return 186.946, 0.0, 0.0
    i = int(np.searchsorted(_HB[:7], H, side="right")) - 1
    i = max(i, 0)
    L = _LB[i]
    if L == 0.0:
        T = _TB[i]
        p = _PB[i] * math.exp(-_G0 * (H - _HB[i]) / (_RAIR * T))
    else:
        T = _TB[i] + L * (H - _HB[i])
        p = _PB[i] * (T / _TB[i]) ** (-_G0 / (_RAIR * L))
    return T, p, p / (_RAIR * T)


def atmosphere_table(z):
    """(rho kg/m^3, speed of sound m/s) at geometric altitude z (m): the kernel's tabulated model
    (core.models.atmosphere.density_sound's arithmetic on its numpy table, in plain Python)."""
    H = catm.R0_GEOPOT * z / (catm.R0_GEOPOT + z)
    if H >= catm.H_TOP:
        return 0.0, math.sqrt(catm.GAMMA * catm.R_AIR * catm.T_TOP)
    x = H / catm.TAB_STEP
    i = max(int(x), 0)
    w = x - i
    rt, st = _RHO_LIST, _SND_LIST
    return rt[i] + w * (rt[i + 1] - rt[i]), st[i] + w * (st[i + 1] - st[i])


# the kernel's tables as Python floats (indexing a numpy array from Python costs ~10x more)
_RHO_LIST = catm._RHO_TAB.tolist()
_SND_LIST = catm._SND_TAB.tolist()


# ------------------------------------------------------------------ equations of motion
class Model:
    """Right-hand side for one run record (vehicle, environment, target)."""

    def __init__(self, rec, atmosphere="table"):
        if atmosphere not in ("table", "exact"):
            raise ValueError(f"atmosphere must be 'table' or 'exact', not {atmosphere!r}")
        self.table = atmosphere == "table"
        self.rec = rec
        self.mu = float(rec["mu"])
        self.re = float(rec["re"])
        self.area = float(rec["area"])
        n = int(rec["n_cd"])
        self.cd_m = np.array(rec["cd_mach"][:n], float)
        self.cd_v = np.array(rec["cd_val"][:n], float) * float(rec["cd_scale"])
        self.atmo = int(rec["atmo_on"]) != 0
        self.rho_scale = float(rec["rho_scale"])
        self.omega = np.array(rec["omega"], float) if int(rec["rot_on"]) else np.zeros(3)
        self.vkf = float(rec["tgt_v"]) * math.cos(float(rec["tgt_fpa"]))
        self.vlf = float(rec["tgt_v"]) * math.sin(float(rec["tgt_fpa"]))
        self.F = 0.0
        self.mdot = 0.0
        self.law = None
        self.nrhs = 0

    def accel(self, t, y):
        r = y[0:3]
        v = y[3:6]
        m = y[6]
        rn = math.sqrt(r @ r)
        a = -self.mu / rn ** 3 * r
        h = rn - self.re
        if self.atmo and h < 86000.0:
            va = v - np.cross(self.omega, r)
            V = math.sqrt(va @ va)
            if V > 0.0:
                if self.table:
                    rho, snd = atmosphere_table(h)
                else:
                    T, p, rho = atmosphere_1976(h)
                    snd = math.sqrt(1.4 * 287.053 * T)
                rho *= self.rho_scale
                cd = np.interp(V / snd, self.cd_m, self.cd_v)
                a = a - (0.5 * rho * V * self.area * cd / m) * va
        if self.F > 0.0:
            law = self.law
            s = t - law[igm.SL_TS]
            gp = law[igm.SL_P0] + law[igm.SL_P1] * s
            gy = law[igm.SL_Y0] + law[igm.SL_Y1] * s
            uk = math.cos(gp) * math.cos(gy)
            ul = math.sin(gp) * math.cos(gy)
            c = math.cos(law[igm.SL_GAMMA])
            sg = math.sin(law[igm.SL_GAMMA])
            a = a + (self.F / m) * np.array([c * uk + sg * ul, -sg * uk + c * ul, math.sin(gy)])
        return a

    def rhs(self, t, y):
        self.nrhs += 1
        a = self.accel(t, y)
        return np.array([y[3], y[4], y[5], a[0], a[1], a[2], -self.mdot])

    def errors(self, y):
        """klm errors at the state's own insertion frame (as core.flight.outputs.finish)."""
        x, yy, z = y[0:3]
        gam = math.atan2(x, yy)
        c, s = math.cos(gam), math.sin(gam)
        rl = s * x + c * yy
        vk = c * y[3] - s * y[4]
        vl = s * y[3] + c * y[4]
        return (rl - float(self.rec["tgt_r"]), z, vk - self.vkf, vl - self.vlf, y[5])

    def dev2_dt(self, t, y):
        """d|eps_v|^2/dt / 2 with eps_v resolved at the state's own range angle."""
        x, yy = y[0], y[1]
        vx, vy, vz = y[3], y[4], y[5]
        a = self.accel(t, y)
        rho = math.hypot(x, yy)
        vk = (yy * vx - x * vy) / rho
        vl = (x * vx + yy * vy) / rho
        ak = (yy * a[0] - x * a[1]) / rho
        al = (x * a[0] + yy * a[1]) / rho
        gdot = vk / rho
        return (vk - self.vkf) * (ak - gdot * vl) + (vl - self.vlf) * (al + gdot * vk) + vz * a[2]


def simulate_scipy(rec, method="DOP853", rtol=1e-10, atol=1e-7, atmosphere="table"):
    """Fly one run record with solve_ivp; return a dict of outputs like core.sim's."""
    rec = rec if rec.ndim == 0 else rec[0]
    M = Model(rec, atmosphere)
    big = 2 * MAX_STAGES + 1
    nst = int(rec["n_stages"])
    ph = np.zeros((big, prop.NPH))
    nph = stage_phases_py(nst, rec["st_isp"], rec["st_mdot"], rec["st_burn"], rec["st_prop"],
                          rec["st_coast"], float(rec["g0"]), ph)
    jett = np.zeros(big)
    for k in range(nph):
        if ph[k, prop.PH_MDOT] > 0.0:
            jett[k] = rec["st_jett"][int(ph[k, prop.PH_STAGE])]
    gph = np.zeros((big, prop.NPH))
    gnph = stage_phases_py(int(rec["g_n_stages"]), rec["g_isp"], rec["g_mdot"], rec["g_burn"],
                           np.full(MAX_STAGES, np.inf), rec["g_coast"], float(rec["g0"]), gph)
    gjett = np.zeros(big)
    for k in range(gnph):
        if gph[k, prop.PH_MDOT] > 0.0:
            gjett[k] = rec["g_jett"][int(gph[k, prop.PH_STAGE])]
    seg = np.zeros((big, igm.SEG_COLS))
    law = np.zeros(igm.NSL)
    law_try = np.zeros(igm.NSL)
    y = np.concatenate([rec["r0"], rec["v0"], [rec["m0"]]]).astype(float)
    kw = dict(method=method, rtol=rtol, atol=atol)

    def ground(t, yy):
        return math.sqrt(yy[0] ** 2 + yy[1] ** 2 + yy[2] ** 2) - M.re
    ground.terminal = True
    ground.direction = -1

    def result(status, t, yy, tcut=math.nan):
        e = M.errors(yy)
        return dict(status=status, t_event=t, time_of_flight=tcut, final_mass=yy[6],
                    eps_rl=e[0], eps_rm=e[1], eps_vk=e[2], eps_vl=e[3], eps_vm=e[4],
                    r=yy[0:3].copy(), v=yy[3:6].copy(), nrhs=M.nrhs, n_updates=nupd)

    nupd = 0
    drop = float(rec["drop"])
    if drop > 0.0:
        M.F = 0.0
        M.mdot = 0.0
        sol = solve_ivp(M.rhs, (-drop, 0.0), y, events=ground, **kw)
        y = sol.y[:, -1].copy()
        if sol.status == 1:
            return result("ground_impact", sol.t[-1], y)
    t = 0.0
    kph = 0
    next_guid = 0.0
    eps_t = 1e-9
    upd = float(rec["upd"])
    tmax = float(rec["tmax"])
    last_burn = nph - 1
    while True:
        while kph < nph and t >= ph[kph, prop.PH_T1] - eps_t:
            if ph[kph, prop.PH_MDOT] > 0.0:
                y[6] -= jett[kph]
            kph += 1
        if kph >= nph:
            return result("propellant_depleted", t, y)
        mdot = ph[kph, prop.PH_MDOT]
        M.mdot = mdot
        M.F = mdot * ph[kph, prop.PH_VEX]
        if t >= next_guid - eps_t:
            tgo_est = law[igm.SL_TGO] - (t - law[igm.SL_TS])
            if nupd == 0 or tgo_est >= rec["hold"]:
                args = [t, y[0:3].copy(), y[3:6].copy(), float(rec["g_m0"]), gph, gnph, gjett, M.mu,
                        float(rec["tgt_r"]), float(rec["tgt_v"]), float(rec["tgt_fpa"]),
                        law[igm.SL_GAMMA] if nupd > 0 else math.nan,
                        tgo_est if nupd > 0 else math.nan, True, int(rec["maxit"]), float(rec["tol"]),
                        seg, law_try]
                if _IGM_HAS_TAU:
                    args.append(math.nan)
                if _IGM_HAS_STEERING:
                    args.append(0)  # linear-angle: the form this baseline's thrust direction flies
                ok, nit = igm_solve_py(*args)
                nupd += 1
                law[:] = law_try
                if not ok:
                    return result("guidance_not_converged", t, y)
            while next_guid <= t + eps_t:
                next_guid += upd
        M.law = law.copy()
        if t >= tmax - eps_t:
            return result("time_limit", t, y)
        t_ev = min(ph[kph, prop.PH_T1], next_guid, tmax)
        events = [ground]
        tgo_end = law[igm.SL_TGO] - (t_ev - law[igm.SL_TS])
        armed = mdot > 0.0 and kph == last_burn and tgo_end < rec["arm"]
        if armed:
            def cutoff(tt, yy):
                return M.dev2_dt(tt, yy)
            cutoff.terminal = True
            cutoff.direction = 1
            events.append(cutoff)
        sol = solve_ivp(M.rhs, (t, t_ev), y, events=events, **kw)
        y = sol.y[:, -1].copy()
        if sol.status == 1:
            if sol.t_events[0].size:
                return result("ground_impact", sol.t[-1], y)
            tc = float(sol.t_events[1][0])
            return result("ok", tc, sol.y_events[1][0].copy(), tc)
        t = t_ev


def main(argv=None):
    from mc.inputs.scenario import load_scenario

    argv = sys.argv[1:] if argv is None else argv
    f = argv[0] if argv else ROOT / "campaigns" / "thesis-mc-nominal.toml"
    rec = load_scenario(f).records(1)
    t0 = time.perf_counter()
    res = simulate_scipy(rec)
    dt = time.perf_counter() - t0
    print(f"{Path(f).name}: {res['status']}  tof {res['time_of_flight']:.6f} s  "
          f"{dt * 1e3:.0f} ms  ({res['nrhs']} RHS evaluations, {res['n_updates']} guidance solutions)")
    print("  eps_rl {eps_rl:+.5f} m  eps_rm {eps_rm:+.5f} m  eps_vk {eps_vk:+.6f}  eps_vl {eps_vl:+.6f}  "
          "eps_vm {eps_vm:+.6f} m/s".format(**res))


if __name__ == "__main__":
    main()
