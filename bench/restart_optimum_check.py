"""The restart optimum of the thesis's Table 4.1 vehicle, solved twice: by core.reference.ascent and by yapss.

The independent check of docs/optimal-reference.md, "Coasts and restarts".  The same problem --
the Table 4.1 release (10 km, 300 m/s horizontal), a 5 s drop, stage 1 for 160 s, a 5 s staging
coast, stage 2 (1 550 kg) direct or burning twice with a coast of free length between, in vacuum
about a non-rotating spherical Earth, no altitude below ``--floor`` from stage-2 ignition on, a
circular equatorial target -- is written a second time here, from the data alone, in another
formulation:

* yapss (Legendre-Gauss-Lobatto pseudospectral collocation; ``pip install yapss``: not a
  dependency of the project) on the planar equations in polar coordinates, state ``(r, theta,
  v_r, v_t, m)``, control the thrust angle ``beta`` above the local horizontal::

      r' = v_r,   theta' = v_t / r,   v_r' = v_t^2 / r - mu / r^2 + (F / m) sin beta,
      v_t' = -v_r v_t / r + (F / m) cos beta,   m' = -mdot

  one yapss phase per burn or coast (a coast's control fixed at 0 by its bounds), the phases
  linked in time and state, the floor a path constraint on ``r`` at the collocation points, the
  target ``r = R*, v_r = 0, v_t = sqrt(mu / R*)``, stage 2's load a bound on the final mass;
  the guess a forward flight of a fixed steering (``scipy.integrate.solve_ivp``), not our
  solution;
* core.reference.ascent (direct multiple shooting in ECI Cartesian coordinates, RK4 burns, the
  coast an exact conic) through :func:`core.reference.ascent.thesis_problem`.

Usage::

    python bench/restart_optimum_check.py                        # 270 km and 500 km, 100 km floor
    python bench/restart_optimum_check.py --altitude 300 --floor 200

prints, per case, both solvers' propellant, burn and coast durations, and the saving of a restart.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# the problem's data, stated again (thesis Tables 2.1, 2.2, 4.1; campaigns/thesis-comparison.toml)
MU, RE, G0 = 3.986004418e14, 6_378_137.0, 9.80665
M0, MDOT, ISP = 6500.0, 30.0, 400.0
F = MDOT * G0 * ISP
T_DROP, T_S1, T_STAGING = 5.0, 160.0, 5.0
LOAD2 = 1550.0
H0, V0 = 10_000.0, 300.0


def _flight(beta_of_t, durations, thrusts):
    """Forward flight of a steering (polar state, scipy DOP853) over phases of given durations."""
    from scipy.integrate import solve_ivp

    y = np.array([RE + H0, 0.0, 0.0, V0, M0])
    t0 = 0.0
    out = []
    for k, (d, on) in enumerate(zip(durations, thrusts)):
        def f(t, s, on=on, k=k):
            r, _, vr, vt, m = s
            a = F / m if on else 0.0
            b = beta_of_t(k, t) if on else 0.0
            return [vr, vt / r, vt * vt / r - MU / r ** 2 + a * math.sin(b), -vr * vt / r + a * math.cos(b),
                    -MDOT if on else 0.0]
        ts = np.linspace(t0, t0 + d, 21)
        sol = solve_ivp(f, (t0, t0 + d), y, t_eval=ts, method="DOP853", rtol=1e-9, atol=1e-6)
        out.append((sol.t, sol.y, np.array([beta_of_t(k, t) if on else 0.0 for t in sol.t])))
        y = sol.y[:, -1]
        t0 += d
    return out


#: the guesses' stage-1 pitch programmes: linear from the first to the second angle above the
#: local horizontal over the 160 s burn, deg (the problem has local optima: the best is kept)
PITCH_GUESSES = ((75.0, 15.0), (70.0, 20.0), (75.0, 25.0), (70.0, 10.0), (85.0, 30.0), (60.0, 0.0))


def yapss_solve(altitude_m, restarts, floor_m, load_kg):
    """The problem in yapss from every guess of :data:`PITCH_GUESSES`: the best converged solution,
    with ``optima`` the propellant (kg) of each start (module docstring)."""
    runs = [_yapss_once(altitude_m, restarts, floor_m, load_kg, pg) for pg in PITCH_GUESSES]
    ok = [r for r in runs if r["ok"]] or runs
    best = dict(min(ok, key=lambda r: r["propellant"]))
    best["optima"] = [round(r["propellant"], 3) if r["ok"] else None for r in runs]
    best["wall"] = sum(r["wall"] for r in runs)
    return best


def _yapss_once(altitude_m, restarts, floor_m, load_kg, pitch):
    """One yapss solve from the guess of the stage-1 pitch programme ``pitch`` (deg, deg)."""
    from yapss import Problem

    r_t = RE + altitude_m
    burns2 = restarts + 1
    # phases: drop, stage 1, staging, then burn, (coast, burn) * restarts
    kinds = ["coast", "burn", "coast"] + ["burn"] + ["coast", "burn"] * restarts
    nph = len(kinds)
    ocp = Problem(name="Table 4.1 with restarts", nx=[5] * nph, nu=[1] * nph, nh=[1] * nph, nd=6 * (nph - 1) + 3)

    def continuous(arg):
        for p in arg.phase_list:
            r, _, vr, vt, m = arg.phase[p].state
            (b,) = arg.phase[p].control
            if kinds[p] == "burn":
                a = F / m
                arg.phase[p].dynamics[:] = (vr, vt / r, vt * vt / r - MU / r ** 2 + a * np.sin(b),
                                            -vr * vt / r + a * np.cos(b), -MDOT + 0.0 * m)
            else:
                arg.phase[p].dynamics[:] = (vr, vt / r, vt * vt / r - MU / r ** 2, -vr * vt / r, 0.0 * m)
            arg.phase[p].path[:] = (r,)

    def discrete(arg):
        ph = arg.phase
        d = []
        for p in range(nph - 1):
            d.append(ph[p].final_time - ph[p + 1].initial_time)
            d.extend(ph[p].final_state - ph[p + 1].initial_state)
        xf = ph[nph - 1].final_state
        d.extend([xf[0] - r_t, xf[2], xf[3] - math.sqrt(MU / r_t)])
        arg.discrete[:] = d

    def objective(arg):
        arg.objective = arg.phase[nph - 1].final_state[4]

    ocp.functions.objective = objective
    ocp.functions.continuous = continuous
    ocp.functions.discrete = discrete
    ocp.sense = "maximize"
    m2 = M0 - MDOT * T_S1
    m_end = m2 - load_kg
    tb = load_kg / MDOT
    for p in range(nph):
        b = ocp.bounds.phase[p]
        b.state.lower[:] = (RE, -10.0, -2e4, -2e4, m_end - 1.0)
        b.state.upper[:] = (3 * RE, 10.0, 2e4, 2e4, M0)
        b.path.lower[:] = (RE + (floor_m if p >= 3 else 0.0),)
        b.path.upper[:] = (3 * RE,)
        if kinds[p] == "burn":
            b.control.lower[:] = (-math.pi,)
            b.control.upper[:] = (math.pi,)
        else:
            b.control.lower[:] = b.control.upper[:] = (0.0,)
    fixed = [(0.0, T_DROP), (T_DROP, T_DROP + T_S1), (T_DROP + T_S1, T_DROP + T_S1 + T_STAGING)]
    for p, (a, c) in enumerate(fixed):
        ocp.bounds.phase[p].initial_time.lower = ocp.bounds.phase[p].initial_time.upper = a
        ocp.bounds.phase[p].final_time.lower = ocp.bounds.phase[p].final_time.upper = c
    ocp.bounds.phase[0].initial_state.lower[:] = ocp.bounds.phase[0].initial_state.upper[:] = (RE + H0, 0.0, 0.0,
                                                                                                V0, M0)
    for p in range(3, nph):
        ocp.bounds.phase[p].duration.lower = 1e-3 if kinds[p] == "burn" else 0.0
        ocp.bounds.phase[p].duration.upper = tb if kinds[p] == "burn" else 20_000.0
        ocp.bounds.phase[p].final_time.upper = 30_000.0
    ocp.bounds.phase[nph - 1].final_state.lower[4] = m_end
    ocp.bounds.discrete.lower[:] = ocp.bounds.discrete.upper[:] = 0.0

    # the guess: a fixed steering flown forward, the burns' guessed lengths by rules of thumb
    if restarts:  # the guesses are for low orbits (up to about 1 000 km)
        d2 = [15.0] + [270.0, 15.0] * restarts
    else:
        d2 = [min(0.95 * tb, 45.0 + (altitude_m - 270e3) / 25e3)]
    durs = [T_DROP, T_S1, T_STAGING] + d2
    def beta(k, t):
        return math.radians(pitch[0] + (pitch[1] - pitch[0]) * (t - T_DROP) / T_S1) if k == 1 else 0.0
    for p, (t, y, b) in enumerate(_flight(beta, durs, [k == "burn" for k in kinds])):
        g = ocp.guess.phase[p]
        g.time = t
        g.state = y
        g.control = b[None, :]
    vs = math.sqrt(MU / RE)
    for p in range(nph):
        s = ocp.scale.phase[p]
        s.state[:] = (RE, 1.0, vs, vs, M0)
        s.dynamics[:] = (vs, vs / RE, vs * vs / RE, vs * vs / RE, MDOT)
        s.time = RE / vs
        s.path[:] = (RE,)
    for p in range(nph):
        ocp.mesh.phase[p].collocation_points = (8,) * (4 if kinds[p] == "coast" else 8)
        ocp.mesh.phase[p].fraction = (1.0 / (4 if kinds[p] == "coast" else 8),) * (4 if kinds[p] == "coast" else 8)
    ocp.spectral_method = "lgl"
    ocp.derivatives.method = "auto"
    ocp.derivatives.order = "second"
    ocp.ipopt_options.print_level = 0
    ocp.ipopt_options.max_iter = 3000
    ocp.ipopt_options.tol = 1e-10
    t0 = time.perf_counter()
    with warnings.catch_warnings():  # a start that does not converge is reported as such, not warned about
        warnings.simplefilter("ignore")
        sol = ocp.solve()
    wall = time.perf_counter() - t0
    mf = float(sol.objective)
    d = [float(sol.phase[p].duration) for p in range(nph)]
    hmin = min(float(np.min(sol.phase[p].state[0])) for p in range(3, nph)) - RE
    return {"status": sol.nlp_info.ipopt_status_message, "ok": sol.nlp_info.ipopt_status in (0, 1),
            "propellant": M0 - mf, "durations": d[3:], "min_alt_from_s2": hmin, "wall": wall, "burns": burns2}


def ours_solve(altitude_m, restarts, floor_m, load_kg):
    """The same problem by core.reference.ascent (60 intervals, RK4 <= 2 s)."""
    from core.reference.ascent import solve_ascent, thesis_problem

    prob = thesis_problem(altitude_m, restarts=restarts, floor_m=floor_m, stage2_propellant_kg=load_kg)
    t0 = time.perf_counter()
    res = solve_ascent(**prob, n_intervals=60, step=2.0)
    wall = time.perf_counter() - t0
    nfix = 3
    return {"status": res.status, "ok": res.converged, "propellant": res.propellant_used,
            "durations": [float(x) for x in res.durations[nfix:]],
            "min_alt_from_s2": float(np.min(res.replay.min_altitude_by_phase[nfix:])), "wall": wall,
            "replay_m": res.replay.position_diff}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--altitude", type=float, nargs="*", default=[270.0, 500.0], help="target altitudes, km")
    ap.add_argument("--floor", type=float, default=100.0, help="altitude floor from stage-2 ignition on, km")
    ap.add_argument("--restarts", type=int, default=1)
    a = ap.parse_args(argv)
    print(f"Table 4.1 vehicle, vacuum, floor {a.floor:g} km from stage-2 ignition; propellant in kg "
          f"(loaded: {MDOT * T_S1 + LOAD2:.0f} kg of which stage 2 "
          f"{LOAD2:.0f}); stage-2 durations burn/coast/burn in s")
    for alt in a.altitude:
        rows = []
        for rs in (0, a.restarts):
            # direct ascent with the load relaxed (all but the payload): the propellant it needs
            load = (M0 - MDOT * T_S1 - 50.0) if rs == 0 else LOAD2
            for name, fn in (("yapss", yapss_solve), ("ascent", ours_solve)):
                r = fn(alt * 1e3, rs, a.floor * 1e3, load)
                rows.append((rs, name, r))
                print(f"{alt:6.0f} km  {'direct' if rs == 0 else f'{rs} restart':9s} {name:7s} "
                      f"{r['propellant']:9.3f} kg  {'ok ' if r['ok'] else 'NOT'} "
                      f"durations {' / '.join(f'{x:.2f}' for x in r['durations'])}  "
                      f"lowest from s2 {r['min_alt_from_s2'] / 1e3:.2f} km  {r['wall']:.1f} s"
                      + (f"  (the starts: {r['optima']})" if "optima" in r else ""), flush=True)
        for name in ("yapss", "ascent"):
            d = [r for rs, n, r in rows if n == name]
            if not d[1]["ok"]:
                print(f"{alt:6.0f} km  {name}: the restart problem did not converge")
                continue
            if not d[0]["ok"]:
                print(f"{alt:6.0f} km  {name}: {d[1]['propellant']:.3f} kg with {a.restarts} restart; the direct "
                      f"ascent did not converge (beyond even all but the payload)")
                continue
            save = d[0]["propellant"] - d[1]["propellant"]
            print(f"{alt:6.0f} km  saving of {a.restarts} restart ({name}): {save:.3f} kg "
                  f"({100 * save / d[0]['propellant']:.2f} %); "
                  f"{'within' if d[1]['propellant'] <= M0 - 150.0 + 1e-6 else 'beyond'} the load with it, "
                  f"{'within' if d[0]['propellant'] <= M0 - 150.0 + 1e-6 else 'beyond'} direct")
    return 0


if __name__ == "__main__":
    sys.exit(main())
