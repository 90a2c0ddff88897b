"""The kernels of vehicle description 2 (engine sets, an event sequence, a pad launch, a target by
its elements) against independent figures: the Delta III benchmark's phase-boundary masses
(Betts 2010, Ex. 6.15; shared/notes/vehicles-and-missions.md, section 1), the rocket equation, the
thrust of a nozzle at ambient pressure, a solid motor's thrust table against its propellant, an
event met in flight, and PEG flying Delta III closed loop to its GTO.

The run records are built here field by field (:func:`delta_iii`), independently of the scenario
files that describe the same vehicle.
"""
import math

import numpy as np
import pytest

from core.flight import simulate_batch, simulate_one
from core.flight.sequence import sequence_phases, NPHASES_V2
from core.models.frames import axes_eci, elements_to_vectors, rv2coe
from core.models.propulsion import NPH, PH_F, PH_MDOT, PH_T0, PH_T1, set_thrust
from core.params import (ATMO_EXPONENTIAL, ATMO_NONE, ATMO_US1976, CUT_MINIMUM, EV_DROP, EV_GUIDE, EV_IGNITE,
                         EV_JETTISON, LAW_OPEN_LOOP, LAWS, MAX_GROUPS, PEG_DOWNRANGE_SHUTTLE, RUN_DTYPE, STATUS, TGT_ELEMENTS,
                         TR_ALTITUDE, TR_BURNOUT, TR_TIME)

G0 = 9.80665
MU, RE, OMEGA = 3.986012e14, 6378145.0, 7.29211585e-5  # the benchmark's constants
#: Delta III's engine sets: engines, vacuum thrust per engine (N), propellant and dry mass per
#: engine (kg), burn time (s)
SETS = [(6, 628500.0, 17010.0, 2280.0, 75.2), (3, 628500.0, 17010.0, 2280.0, 75.2),
        (1, 1083100.0, 95550.0, 8830.0, 261.0), (1, 110094.0, 16820.0, 2480.0, 700.0)]
TARGET = (24361140.0, 0.7308, 28.5, 269.8, 130.5)  # a (m), e, i, RAAN, argp (deg)


def delta_iii(guide=("burnout", 0), rise=6.0, kick=10.0, kick_time=5.0, dt=0.5):
    """One Delta III run record: launch at geocentric 28.5 deg on the x-z plane of ECI (the launch
    meridian at lift-off), x of the simulation frame due east, the benchmark's Earth, exponential
    atmosphere and drag, its engine sets and staging, PEG from the event ``guide`` after an open-loop
    vertical rise, pitch-over and gravity turn."""
    r = np.zeros(1, dtype=RUN_DTYPE)
    lat, az = math.radians(28.5), math.radians(90.0)
    ax = axes_eci(lat, 0.0, az)
    r["mu"], r["re"], r["g0"] = MU, RE, G0
    r["atmo_on"], r["rho0"], r["h_scale"], r["rho_scale"] = ATMO_EXPONENTIAL, 1.225, 7200.0, 1.0
    r["rot_on"] = 1
    r["omega"] = ax @ np.array([0.0, 0.0, OMEGA])
    r["lat"], r["azimuth"] = lat, az
    r["area"], r["n_cd"], r["cd_scale"] = 4.0 * math.pi, 1, 1.0
    r["cd_val"][0, 0] = 0.5
    r["r0"] = [0.0, RE, 0.0]
    r["v0"] = np.cross(r["omega"][0], r["r0"][0])
    r["m0"] = sum(n * (p + d) for n, _, p, d, _ in SETS) + 4164.0  # 301 454 kg
    r["g_m0"] = r["m0"]
    r["v2"], r["gr_count"] = 1, len(SETS)
    for g, (n, tv, p, d, tb) in enumerate(SETS):
        r["gr_n"][0, g], r["gr_tvac"][0, g], r["gr_mdot"][0, g] = n, tv, p / tb
        r["gr_isp"][0, g] = tv * tb / (p * G0)
        r["gr_prop"][0, g], r["gr_dry"][0, g] = n * p, n * d
    for f in ("tvac", "mdot", "prop", "dry"):
        r[f"g_gr_{f}"] = r[f"gr_{f}"]
    events = [(EV_IGNITE, 0, TR_TIME, 0, 0.0), (EV_IGNITE, 2, TR_TIME, 0, 0.0),
              (EV_JETTISON, 0, TR_BURNOUT, 0, 0.0), (EV_IGNITE, 1, TR_BURNOUT, 0, 0.0),
              (EV_JETTISON, 1, TR_BURNOUT, 1, 0.0), (EV_JETTISON, 2, TR_BURNOUT, 2, 0.0),
              (EV_IGNITE, 3, TR_BURNOUT, 2, 0.0)]
    if guide is not None:
        events.append((EV_GUIDE, 0, TR_BURNOUT if guide[0] == "burnout" else TR_TIME, guide[1],
                       0.0 if guide[0] == "burnout" else guide[1]))
    r["ev_count"] = len(events)
    for e, (kind, g, trig, ref, val) in enumerate(events):
        r["ev_kind"][0, e], r["ev_group"][0, e], r["ev_trig"][0, e] = kind, g, trig
        r["ev_ref"][0, e], r["ev_value"][0, e] = ref, val
    r["ol_rise"], r["ol_kick"], r["ol_kick_time"] = rise, math.radians(kick), kick_time
    a, e, i, raan, argp = TARGET
    _, _, h, p = elements_to_vectors(a, e, math.radians(i), math.radians(raan), math.radians(argp), 0.0, MU)
    r["tgt_kind"], r["tgt_a"], r["tgt_e"] = TGT_ELEMENTS, a, e
    r["tgt_h"], r["tgt_p"] = ax @ h, ax @ p
    r["min_perigee"] = 100e3
    r["law"], r["peg_downrange"] = LAWS["peg"], PEG_DOWNRANGE_SHUTTLE
    r["upd"], r["hold"], r["arm"], r["maxit"], r["tol"], r["cut_mode"] = 2.0, 5.0, 20.0, 60, 1e-4, CUT_MINIMUM
    r["dt"], r["tmax"], r["rec_every"], r["nav_mu"] = dt, 1000.0, 1, MU
    return r


def _phases(rec):
    ph = np.zeros((NPHASES_V2, NPH))
    jett = np.zeros(NPHASES_V2)
    t_ign = np.zeros(MAX_GROUPS)
    t_bo = np.zeros(MAX_GROUPS)
    r = rec[0]
    n = sequence_phases(r, r["gr_prop"], r["gr_mdot"], r["gr_tvac"], r["gr_dry"], True, ph, jett, t_ign, t_bo)
    return ph[:n], jett[:n]


@pytest.mark.flight_free  # the phases' small kernel only
def test_delta_iii_phases_and_their_boundary_masses_are_the_benchmarks():
    ph, jett = _phases(delta_iii())
    burns = ph[ph[:, PH_MDOT] > 0]
    assert np.allclose(burns[:, PH_T0], [0.0, 75.2, 150.4, 261.0]) and burns[-1, PH_T1] == pytest.approx(961.0)
    assert np.allclose(burns[:, PH_F], [4854100.0, 2968600.0, 1083100.0, 110094.0])
    assert np.allclose(burns[:, PH_MDOT], [1723.273, 1044.682, 366.092, 24.02857], atol=1e-3)
    # the masses at each phase's start and end (the notes' table, to the gram)
    m = 301454.0
    want = [(301454.0, 171863.885), (158183.885, 79623.770), (72783.770, 32294.000), (23464.000, None)]
    k = 0
    for row, j in zip(ph, jett):
        if row[PH_MDOT] == 0.0:
            m -= j
            continue
        assert m == pytest.approx(want[k][0], abs=1e-3)
        m -= row[PH_MDOT] * (row[PH_T1] - row[PH_T0])
        if want[k][1] is not None:
            assert m == pytest.approx(want[k][1], abs=1e-3)
        m -= j
        k += 1


def test_the_flown_masses_are_the_phase_tables():
    rec = delta_iii(guide=None)
    rec["law"] = LAW_OPEN_LOOP  # the open-loop steering to burnout
    out, tr = simulate_one(rec, trajectory=True)
    md = [n * p / tb for n, _, p, _, tb in SETS]
    m1 = 301454.0 - 75.2 * (md[0] + md[2])
    m2 = m1 - 6 * 2280.0 - 75.2 * (md[1] + md[2])
    m3 = m2 - 3 * 2280.0 - 110.6 * md[2]
    for t, m, table in ((75.2, m1, 171863.885), (150.4, m2, 79623.770), (261.0, m3, 32294.000)):
        assert m == pytest.approx(table, abs=1e-3)  # the notes' table, to the gram
        k = np.flatnonzero(np.isclose(tr[:, 0], t))
        assert k.size and tr[k[0], 7] == pytest.approx(m, rel=1e-12), (t, tr[k, 7])


def test_a_vacuum_burn_meets_the_rocket_equation():
    """Delta III's stage 2 alone from rest, no gravity, no air, thrust along a fixed radius: the
    speed after 700 s is vex ln(m0 / m1) = 5781.09 m/s (the notes' check 2), to 1e-9."""
    r = delta_iii(guide=None, rise=1e9, dt=0.5)
    r["law"] = LAW_OPEN_LOOP
    r["mu"], r["atmo_on"], r["rot_on"], r["omega"], r["v0"] = 1e-30, ATMO_NONE, 0, 0.0, 0.0
    r["gr_count"], r["ev_count"] = 4, 1
    r["ev_kind"][0, 0], r["ev_group"][0, 0], r["ev_trig"][0, 0], r["ev_value"][0, 0] = EV_IGNITE, 3, TR_TIME, 0.0
    r["m0"] = 23464.0
    r["tmax"] = 2000.0
    out = simulate_batch(r)[0]
    # the open-loop law's cut-off is its last burnout: the state there is judged as an orbit (none here)
    assert STATUS[int(out["status"])] == "missed_orbit" and out["t_event"] == pytest.approx(700.0)
    assert out["time_of_flight"] == out["t_event"]
    vex = 110094.0 / (16820.0 / 700.0)
    assert vex == pytest.approx(4581.80, abs=0.01)
    assert out["final_mass"] == pytest.approx(23464.0 - 16820.0, rel=1e-12)
    v = math.sqrt(out["vx"] ** 2 + out["vy"] ** 2 + out["vz"] ** 2)
    assert v == pytest.approx(vex * math.log(23464.0 / 6644.0), rel=1e-9)
    assert vex * math.log(23464.0 / 6644.0) == pytest.approx(5781.09, abs=0.01)
    assert out["thrust_dv"] == pytest.approx(vex * math.log(23464.0 / 6644.0), rel=1e-9)


@pytest.mark.flight_free  # the thrust's and the ambient pressure's small kernels only
def test_thrust_falls_with_ambient_pressure():
    """T = T_vac - A_e p (the notes' check 3): 1000 kN, A_e = 1 m^2, sea level (101 325 Pa of the
    1976 atmosphere) gives 898.675 kN; the mass flow does not change."""
    r = delta_iii(guide=None)
    r["gr_n"][0, 0], r["gr_tvac"][0, 0], r["gr_mdot"][0, 0], r["gr_ae"][0, 0] = 1, 1.0e6, 300.0, 1.0
    r["atmo_on"] = ATMO_US1976
    from core.dynamics import ambient_pressure
    p0 = ambient_pressure(r[0], 0.0)
    assert p0 == pytest.approx(101325.0, rel=1e-9)
    F, md = set_thrust(r[0], 0, 1.0, p0)
    assert F == pytest.approx(898675.0, rel=1e-9) and md == 300.0
    assert set_thrust(r[0], 0, 1.0, 0.0) == (1.0e6, 300.0)


def test_a_solid_motors_thrust_table_burns_its_propellant():
    """A thrust table over burn time (the Orion 50SXL's mean: 611 kN for 68.6 s, here a ramped
    profile of the same impulse, 41.9 MN s at 284.6 s): the motor ends empty, its impulse / (Isp g0)
    is its propellant (the notes' check 4)."""
    r = delta_iii(guide=None, rise=1e9, dt=0.1)
    r["law"] = LAW_OPEN_LOOP
    r["mu"], r["atmo_on"], r["rot_on"], r["omega"], r["v0"] = 1e-30, ATMO_NONE, 0, 0.0, 0.0
    isp, prop, tb = 284.6, 15014.0, 68.6
    t = np.linspace(0.0, tb, 9)
    shape = 1.0 + 0.25 * np.sin(np.pi * t / tb)  # peaks 25 % above its start
    f = shape * prop * isp * G0 / np.trapezoid(shape, t)  # scaled to the motor's impulse
    r["gr_count"], r["ev_count"] = 1, 1
    r["gr_n"][0, 0], r["gr_isp"][0, 0], r["gr_prop"][0, 0], r["gr_ntab"][0, 0] = 1, isp, prop, t.size
    r["gr_tab_t"][0, 0, :t.size], r["gr_tab_f"][0, 0, :t.size] = t, f
    r["ev_kind"][0, 0], r["ev_group"][0, 0], r["ev_trig"][0, 0], r["ev_value"][0, 0] = EV_IGNITE, 0, TR_TIME, 0.0
    r["m0"] = prop + 1000.0
    out = simulate_batch(r)[0]
    assert out["t_event"] == pytest.approx(tb)
    assert out["propellant_used"] == pytest.approx(prop, rel=1e-9)  # empty at the table's end
    assert out["total_impulse"] == pytest.approx(prop * isp * G0, rel=1e-9)
    assert prop * isp * G0 == pytest.approx(41.9e6, rel=2e-3)


def test_a_fairing_dropped_at_an_altitude_is_dropped_there():
    r = delta_iii()
    n = int(r["ev_count"][0])
    r["ev_kind"][0, n], r["ev_trig"][0, n], r["ev_value"][0, n], r["ev_mass"][0, n] = EV_DROP, TR_ALTITUDE, 110e3, 800.0
    r["ev_count"] = n + 1
    out, tr = simulate_one(r, trajectory=True)
    base, trb = simulate_one(delta_iii(), trajectory=True)
    k = np.flatnonzero(np.isclose(tr[:, 10], 110e3, atol=1e-3))  # a row at the crossing, to the mm
    assert k.size == 1
    m_before = np.interp(tr[k[0], 0], trb[:, 0], trb[:, 7])
    assert tr[k[0] + 1, 7] < m_before - 799.0  # 800 kg less from there on
    assert out["propellant_used"] == pytest.approx(base["propellant_used"], rel=0.05)  # it flies as before


@pytest.mark.flight_free  # the frames' small kernels only
def test_elements_round_trip_and_the_benchmarks_vectors():
    """Elements -> (r, v) -> elements at several true anomalies, RAAN in every quadrant and argp on
    both sides of 180 deg; the Delta III target's h and e vectors are the notes'."""
    for raan in (20.0, 110.0, 200.0, 290.0):
        for argp in (40.0, 250.0):
            for nu in (0.0, 95.0, 230.0):
                rr, vv, _, _ = elements_to_vectors(2.4e7, 0.7, math.radians(28.5), math.radians(raan),
                                                   math.radians(argp), math.radians(nu), MU)
                got = rv2coe(*rr, *vv, MU)
                assert got[0] == pytest.approx(2.4e7, rel=1e-12) and got[1] == pytest.approx(0.7, rel=1e-12)
                d = (np.degrees(got[2:]) - [28.5, raan, argp, nu] + 180.0) % 360.0 - 180.0  # angles modulo 360
                # rv2coe takes the true anomaly from an arccosine: ~1e-8 rad at periapsis
                assert (np.abs(d) < 1e-5).all(), (raan, argp, nu, np.degrees(got[2:]))
    a, e, i, raan, argp = TARGET
    rr, vv, _, _ = elements_to_vectors(a, e, math.radians(i), math.radians(raan), math.radians(argp), 0.3, MU)
    h = np.cross(rr, vv) / (RE * math.sqrt(MU / RE))
    ev = (np.dot(vv, vv) - MU / np.linalg.norm(rr)) * rr / MU - np.dot(rr, vv) * vv / MU
    assert h == pytest.approx([-0.63654, 0.00222, 1.17236], abs=1e-5)
    assert ev == pytest.approx([0.49002, 0.47291, 0.26516], abs=1e-5)


@pytest.fixture(scope="module")
def peg_delta_iii():
    return simulate_batch(delta_iii())[0]


def test_peg_flies_delta_iii_into_its_gto(peg_delta_iii):
    """PEG from the ground sets' burnout (75.2 s) after a 6 s rise, a 10 deg pitch-over in 5 s and a
    gravity turn: the orbit's elements within the issue's tolerances, the delivered mass within
    1.5 % of the published optimum, 7529.71 kg (SOCS, Betts 2010)."""
    o = peg_delta_iii
    assert STATUS[int(o["status"])] == "ok"
    a, e, i, raan, argp = TARGET
    assert abs(o["sma_error"]) < 20e3 and abs(o["ecc_error"]) < 0.002
    assert abs(math.degrees(o["inc"]) - i) < 0.05
    assert abs(math.degrees(o["raan"]) - raan) < 0.2 and abs(math.degrees(o["argp_error"])) < 0.2
    assert abs(math.degrees(o["argp"]) - argp) < 0.2
    assert o["final_mass"] > 7529.71 * (1.0 - 0.015)
    assert o["final_mass"] < 7529.71  # no law beats the optimum
