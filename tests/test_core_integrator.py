"""RK4 (core.dynamics.rk4_step) and the unpowered run loop against analytic Kepler orbits."""
import math

import numpy as np
import pytest

import core.guidance.igm as igm
from core.guidance.igm import NSL
from core.dynamics import rk4_step
from core.flight import simulate_one

from conftest import scenario_records

MU = 3.986004418e14
RE = 6378137.0


def kepler_propagate(r0, v0, t, mu=MU):
    """Analytic two-body propagation of an ellipse (numpy; Kepler's equation by Newton)."""
    r0 = np.asarray(r0, float)
    v0 = np.asarray(v0, float)
    rn = np.linalg.norm(r0)
    h = np.cross(r0, v0)
    evec = np.cross(v0, h) / mu - r0 / rn
    e = np.linalg.norm(evec)
    a = 1.0 / (2.0 / rn - v0 @ v0 / mu)
    p_hat = evec / e
    q_hat = np.cross(h / np.linalg.norm(h), p_hat)
    # eccentric anomaly at t0
    cosE0 = (1 - rn / a) / e
    sinE0 = (r0 @ v0) / (e * math.sqrt(mu * a))
    E0 = math.atan2(sinE0, cosE0)
    M = E0 - e * math.sin(E0) + math.sqrt(mu / a ** 3) * t
    E = M
    for _ in range(50):
        dE = (E - e * math.sin(E) - M) / (1 - e * math.cos(E))
        E -= dE
        if abs(dE) < 1e-15:
            break
    b = a * math.sqrt(1 - e * e)
    r = a * (math.cos(E) - e) * p_hat + b * math.sin(E) * q_hat
    rr = a * (1 - e * math.cos(E))
    n = math.sqrt(mu / a ** 3)
    v = (-a * math.sin(E) * p_hat + b * math.cos(E) * q_hat) * (n * a / rr)
    return r, v


from core.dynamics import NS  # length of the integrated state (r, v, m, then auxiliary states)  # noqa: E402


def _law():
    law = np.zeros(NSL)
    if hasattr(igm, "SL_CG"):
        law[igm.SL_CG] = 1.0  # Gamma = 0: cos, sin stored with the law
    return law


def _state(r, v, m):
    s = np.zeros(NS)
    s[:3] = r
    s[3:6] = v
    s[6] = m
    return s


def _vacuum_record(**kw):
    rec = scenario_records("thesis-comparison", atmo_on=0, **kw)
    return rec


def _elliptic_state(e_boost=1.08, fpa=0.05, incl=0.4):
    r0 = np.array([0.0, RE + 300e3, 0.0])
    vc = math.sqrt(MU / r0[1])
    V = e_boost * vc
    v0 = V * np.array([math.cos(fpa) * math.cos(incl), math.sin(fpa), math.cos(fpa) * math.sin(incl)])
    return r0, v0


def _rk4_coast(rec, r0, v0, h, t_end):
    s = _state(r0, v0, 1000.0)
    out = np.empty(NS)
    law = _law()
    t = 0.0
    n = int(round(t_end / h))
    for _ in range(n):
        rk4_step(rec, t, s, h, 0.0, 0.0, law, False, out)
        s[:] = out
        t += h
    return s


@pytest.mark.flight_free
def test_kepler_propagation_reference_is_consistent():
    """Sanity of the test's own reference: one period returns to the start; energy is conserved."""
    r0, v0 = _elliptic_state()
    a = 1.0 / (2.0 / np.linalg.norm(r0) - v0 @ v0 / MU)
    P = 2 * math.pi * math.sqrt(a ** 3 / MU)
    r, v = kepler_propagate(r0, v0, P)
    np.testing.assert_allclose(r, r0, atol=1e-5)
    np.testing.assert_allclose(v, v0, atol=1e-8)
    r, v = kepler_propagate(r0, v0, 0.37 * P)
    assert 0.5 * v @ v - MU / np.linalg.norm(r) == pytest.approx(0.5 * v0 @ v0 - MU / np.linalg.norm(r0), rel=1e-12)


@pytest.mark.flight_free  # the RK4 step's kernel on its own
def test_rk4_fourth_order_on_kepler_orbit():
    rec = _vacuum_record()[0]
    r0, v0 = _elliptic_state()
    t_end = 2400.0  # about 0.4 of the period, through perigee-to-apogee curvature
    r_ex, v_ex = kepler_propagate(r0, v0, t_end)
    hs = [120.0, 60.0, 30.0, 15.0]
    errs = []
    for h in hs:
        s = _rk4_coast(rec, r0, v0, h, t_end)
        errs.append(np.linalg.norm(s[:3] - r_ex))
        # no thrust: the mass is untouched
        assert s[6] == 1000.0
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    for p in orders:
        assert 3.7 <= p <= 4.3, f"RK4 convergence order {orders} (errors {errs} m)"
    assert errs[-1] < 0.05


@pytest.mark.flight_free  # the RK4 step's kernel on its own
def test_rk4_drag_free_mass_flow_is_exact():
    """With thrust on and dm/dt = -mdot constant, RK4 integrates the mass exactly."""
    rec = _vacuum_record()[0]
    s = _state([0.0, RE + 100e3, 0.0], [3000.0, 0.0, 0.0], 5000.0)
    out = np.empty(NS)
    law = _law()
    law[igm.SL_P0] = 0.3  # some pitch
    rk4_step(rec, 0.0, s, 0.7, 30.0 * 3922.66, 30.0, law, True, out)
    assert out[6] == pytest.approx(5000.0 - 30.0 * 0.7, rel=1e-15)


def test_unpowered_coast_of_the_run_loop_conserves_and_matches_kepler():
    """The run loop's unpowered phase (the release drop) flown for 1.2 orbits in vacuum."""
    r0, v0 = _elliptic_state(e_boost=1.1, fpa=0.02, incl=0.3)
    a = 1.0 / (2.0 / np.linalg.norm(r0) - v0 @ v0 / MU)
    P = 2 * math.pi * math.sqrt(a ** 3 / MU)
    T = 1.2 * P
    rec = _vacuum_record(drop=T, tmax=0.0, dt=0.1)
    rec["r0"] = r0
    rec["v0"] = v0
    out, traj = simulate_one(rec, trajectory=True)
    # the run ends at ignition (t = 0) right away: time limit (or guidance failure)
    assert out["t_event"][0] == pytest.approx(0.0, abs=1e-9)
    t = traj[:, 0]
    assert t[0] == pytest.approx(-T) and t[-1] == pytest.approx(0.0, abs=1e-9)
    r = traj[:, 1:4]
    v = traj[:, 4:7]
    rn = np.linalg.norm(r, axis=1)
    energy = 0.5 * np.einsum("ij,ij->i", v, v) - MU / rn
    h = np.cross(r, v)
    dE = np.max(np.abs(energy / energy[0] - 1))
    dh = np.max(np.linalg.norm(h - h[0], axis=1)) / np.linalg.norm(h[0])
    assert dE < 1e-10, f"energy drift {dE:.2e}"
    assert dh < 1e-10, f"angular momentum drift {dh:.2e}"
    assert np.all(traj[:, 7] == rec["m0"][0]), "mass changed in a coast"
    # final state against the analytic orbit
    rf = np.array([out["rx"][0], out["ry"][0], out["rz"][0]])
    vf = np.array([out["vx"][0], out["vy"][0], out["vz"][0]])
    r_ex, v_ex = kepler_propagate(r0, v0, T)
    assert np.linalg.norm(rf - r_ex) < 1e-3, f"position error {np.linalg.norm(rf - r_ex):.3e} m"
    assert np.linalg.norm(vf - v_ex) < 1e-6, f"velocity error {np.linalg.norm(vf - v_ex):.3e} m/s"
    # and every intermediate sample
    for i in range(0, len(t), 997):
        r_i, _ = kepler_propagate(r0, v0, t[i] + T)
        assert np.linalg.norm(r[i] - r_i) < 1e-3
    # osculating elements of the output match the initial orbit
    assert out["sma"][0] == pytest.approx(a, rel=1e-11)
