"""The INS's error state against a tight integration of the same equations, at several step sizes.

    python bench/nav_convergence.py [--law igm-flight] [--steps 0.2 0.1 0.05] [--mu-ratio 1.0]

One flight of `bench/bench_nav.py`'s scenario of the law (the Monte Carlo nominal; E guidance: its Table 4.3 case) on an INS with hand-over errors of 1 km and 1 m/s and a 1 mg
accelerometer bias (no attitude error: the truth is steered as commanded), so that the gravity
gradient moves the errors by ~1e2 m and ~1 m/s.  The reference integrates the kernel's first-order
error equations, ``q'' = b + K(r(t)) q`` with ``K`` the inverse-square gravity's gradient, by scipy's
DOP853 at a 1e-12 tolerance along the flight's own truth (a cubic Hermite through the recorded
positions and velocities of every step).  Prints, per step size, the kernel's navigation error at
cut-off minus the reference's: the order of the kernel's error-state integration
(``tests/test_navigation_flight.py`` checks the default step; docs/navigation.md has the table).
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from core.nav import ins as nav  # noqa: E402
from core.models.frames import to_klm  # noqa: E402
from core.flight import simulate_one  # noqa: E402

#: the case's errors (xyz, SI): hand-over position and velocity, accelerometer bias (~1 mg per axis)
DR0 = np.array([600.0, -500.0, 620.0])
DV0 = np.array([0.6, 0.5, -0.62])
BA = np.array([1.0, -0.7, 0.5]) * 9.80665e-3


def case_errors():
    """``nav_fixed`` of the case (:data:`DR0`, :data:`DV0`, :data:`BA`; the rest zero)."""
    fixed = np.zeros(nav.NFIX)
    fixed[nav.FX_DR0:nav.FX_DR0 + 3] = DR0
    fixed[nav.FX_DV0:nav.FX_DV0 + 3] = DV0
    fixed[nav.FX_BA:nav.FX_BA + 3] = BA
    return fixed


def error_state_reference(traj, mu, q0, w0, b, t_end, mur=0.0):
    """``(q, w)`` at ``t_end`` (xyz, m and m/s) of ``q'' = b + mur g(r(t)) + K(r(t)) q`` from ``(q0, w0)``
    at the first row of ``traj`` (:data:`core.params.TRAJ_COLUMNS`, every step recorded), along its
    truth; ``mur = mu_ins / mu - 1`` (the INS's gravity model against the truth's, to first order)."""
    t = traj[:, 0]
    keep = np.concatenate([[True], np.diff(t) > 1e-9])  # an event recorded twice: one row
    t, r, v = t[keep], traj[keep, 1:4], traj[keep, 4:7]
    path = CubicHermiteSpline(t, r, v, axis=0)

    def rhs(tt, y):
        x = path(tt)
        r2 = x @ x
        q = y[:3]
        k = -mu / (r2 * math.sqrt(r2))
        kq = k * (q - 3.0 * (x @ q) / r2 * x)
        return np.concatenate([y[3:], b + mur * k * x + kq])

    sol = solve_ivp(rhs, (t[0], t_end), np.concatenate([q0, w0]), method="DOP853", rtol=1e-12, atol=1e-12,
                    max_step=1.0)
    return sol.y[:3, -1], sol.y[3:, -1]


def against_reference(rec):
    """Fly ``rec`` (an INS record with :func:`case_errors`, every step recorded); return the output row
    and the kernel's navigation errors minus the reference's at cut-off, klm (m, m/s: 3 each)."""
    out, traj = simulate_one(rec, trajectory=True)
    o = out[0]
    q, w = error_state_reference(traj, rec["mu"], DR0, DV0, BA, o["t_event"], rec["nav_mu"] / rec["mu"] - 1.0)
    gam = math.atan2(o["rx"], o["ry"])
    qk, wk = np.array(to_klm(gam, *q)), np.array(to_klm(gam, *w))
    dr = np.array([o["nav_err_rk"], o["nav_err_rl"], o["nav_err_rm"]])
    dv = np.array([o["nav_err_vk"], o["nav_err_vl"], o["nav_err_vm"]])
    return o, dr - qk, dv - wk, qk, wk


def main(argv=None):
    from bench.bench_nav import scenario
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--law", default="igm-flight", choices=["igm-thesis", "igm-flight", "e-guidance"])
    ap.add_argument("--steps", type=float, nargs="+", default=[0.2, 0.1, 0.05])
    ap.add_argument("--mu-ratio", type=float, default=1.0, help="the INS's mu over the environment's")
    a = ap.parse_args(argv)
    sc = scenario(a.law, "zero")  # bench_nav's scenario of the law, on an INS with no error drawn
    print(f"{a.law}: kernel's navigation error at cut-off minus DOP853's, |velocity| and |position|")
    for h in a.steps:
        R = sc.records(1, seeds=np.array([1]))
        R["nav_fixed"] = case_errors()
        R["rec_every"] = 1
        R["dt"] = h
        R["nav_mu"] = R["mu"] * a.mu_ratio
        o, er, ev, qk, wk = against_reference(R[0])
        print(f"  step {h:5.3f} s  status {o['status']}  {np.linalg.norm(ev):.2e} m/s ({np.linalg.norm(ev) / np.linalg.norm(wk):.1e}"
              f" of {np.linalg.norm(wk):.3f} m/s)  {np.linalg.norm(er) * 1e3:.3g} mm ({np.linalg.norm(er) / np.linalg.norm(qk):.1e})")


if __name__ == "__main__":
    main()
