"""Linear-tangent IGM steering (core.igm, eqs 3.51, 3.63, 3.64 re-derived for the tangent variables).

References:

* a plain-numpy/scipy re-implementation of one guidance solution (thrust integrals by
  quadrature, the derivatives of ``u`` by finite differences, the position constraints by
  ``numpy.linalg.solve``), evaluated at the kernel's converged Gamma and time to go;
* the CasADi minimum-propellant optimum (core.optimal) of a flat-Earth, constant-gravity,
  vacuum ascent, the problem whose exact solution is the linear-tangent law: its tangents are
  linear in time (the yaw measured in the km plane, not the spherical yaw), and IGM flown with
  it lands near the optimum while the angle form does not;
* the figures of an independent scipy implementation of the same IGM written from the thesis
  (shared/notes/steering-laws.md): the three thesis cases, and the targets the angle form
  cannot reach from the Table 4.1 release.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

import core.guidance.igm as igm
import core.dynamics as sim
from core.params import STATUS, STATUS_DEPLETED, STATUS_OK, STEERINGS
from core.flight import simulate_batch, simulate_one

from conftest import CAMPAIGNS, scenario_records

G0 = 9.80665
TANGENT = STEERINGS["linear-tangent"]


def _u_tangent(tp, ty):
    v = np.array([1.0, tp, ty])
    return v / np.linalg.norm(v)


# ---------------------------------------------------------------- the thrust direction
def test_tangent_directions_vs_numpy():
    """thrust_direction and step_directions of a linear-tangent law: u ~ (1, tan gp, tan gy) in klm,
    resolved in xyz by the rotation Gamma about z (eq 3.58b)."""
    law = np.zeros(igm.NSL)
    gam = 0.0123
    law[igm.SL_GAMMA] = gam
    law[igm.SL_CG] = math.cos(gam)
    law[igm.SL_SG] = math.sin(gam)
    law[igm.SL_TS] = 12.0
    law[igm.SL_P0], law[igm.SL_P1], law[igm.SL_Y0], law[igm.SL_Y1] = 2.5, -0.03, 0.04, -0.002
    law[igm.SL_FORM] = TANGENT
    C_T = np.array([[math.cos(gam), math.sin(gam), 0.0], [-math.sin(gam), math.cos(gam), 0.0], [0, 0, 1.0]])

    def ref(t):
        s = t - 12.0
        return C_T @ _u_tangent(2.5 - 0.03 * s, 0.04 - 0.002 * s)

    for t in (12.0, 30.0, 100.0, 200.0):
        ux, uy, uz, gp, gy = igm.thrust_direction(t, law)
        u = np.array([ux, uy, uz])
        assert np.allclose(u, ref(t), rtol=0, atol=1e-15)
        uk = _u_tangent(2.5 - 0.03 * (t - 12.0), 0.04 - 0.002 * (t - 12.0))
        assert gp == pytest.approx(math.atan2(uk[1], uk[0]), abs=1e-15)  # pitch: tan gp = u_l / u_k
        assert gy == pytest.approx(math.asin(uk[2]), abs=1e-15)  # recorded yaw: out of the kl plane
        d = igm.step_directions(t, 0.2, law)
        for j, tj in enumerate((t, t + 0.1, t + 0.2)):
            assert np.allclose(d[3 * j:3 * j + 3], ref(tj), rtol=0, atol=1e-15)


# ---------------------------------------------------------------- one guidance solution
def _reference_solution(r, v, t, rec, law):
    """The tangent-form K equations in numpy at the kernel's Gamma and time to go."""
    mu = float(rec["mu"])
    cg, sg = law[igm.SL_CG], law[igm.SL_SG]
    C = np.array([[cg, -sg, 0.0], [sg, cg, 0.0], [0.0, 0.0, 1.0]])  # xyz -> klm
    T = law[igm.SL_TGO]
    rk = C @ r
    vk = C @ v
    tgt_r, tgt_v = float(rec["tgt_r"]), float(rec["tgt_v"])
    gi = C @ (-mu * r / np.linalg.norm(r) ** 3)
    gbar = 0.5 * (gi + np.array([0.0, -mu / tgt_r ** 2, 0.0]))
    # guidance's acceleration: stage 1 burns until 160 s, coasts 5 s, stage 2 (6500 kg, 30 kg/s, Isp 400 s)
    vex = float(rec["g_isp"][0]) * float(rec["g0"])
    mdot = float(rec["g_mdot"][0])
    m0 = float(rec["g_m0"])

    def mass(tt):  # no jettison on this vehicle
        return m0 - mdot * (min(tt, 160.0) + max(0.0, tt - 165.0))

    def a(s):
        tt = t + s
        return 0.0 if 160.0 < tt < 165.0 else mdot * vex / mass(tt)

    pieces = [(0.0, 160.0 - t), (165.0 - t, T)]
    Lq = sum(quad(a, p, q, epsabs=0, epsrel=1e-13)[0] for p, q in pieces)
    Jq = sum(quad(lambda s: a(s) * s, p, q, epsabs=0, epsrel=1e-13)[0] for p, q in pieces)
    Pq = sum(quad(lambda s: a(s) * s * s, p, q, epsabs=0, epsrel=1e-13)[0] for p, q in pieces)
    S = T * Lq - Jq
    Q = T * Jq - Pq
    dV = np.array([tgt_v, 0.0, 0.0]) - vk - gbar * T
    tp, ty = dV[1] / dV[0], dV[2] / dV[0]
    u0 = _u_tangent(tp, ty)
    x = rk + vk * T + 0.5 * gbar * T * T + S * u0
    h = 1e-6
    e_p = (_u_tangent(tp + h, ty) - _u_tangent(tp - h, ty)) / (2 * h)
    e_y = (_u_tangent(tp, ty + h) - _u_tangent(tp, ty - h)) / (2 * h)
    A = np.array([[e_p[1], e_y[1]], [e_p[2], e_y[2]]])
    Dp, Dy = np.linalg.solve(A, [tgt_r - x[1], -x[2]])
    D = Q - Jq * S / Lq
    K2, K4 = Dp / D, Dy / D
    x_ins = x + e_p * Dp + e_y * Dy
    return dict(p0=tp - K2 * Jq / Lq, p1=K2, y0=ty - K4 * Jq / Lq, y1=K4, L=Lq, dv=np.linalg.norm(dV),
                x_ins=x_ins)


@pytest.mark.parametrize("t_now, dz, dvz", [(0.0, 0.0, 0.0), (40.0, 3000.0, 25.0), (170.0, -800.0, -12.0)])
def test_tangent_solution_vs_numpy_reference(t_now, dz, dvz):
    """One solution from a state of the Table 4.1 flight (moved out of the plane: yaw couples in)."""
    rec = scenario_records("thesis-comparison", rec_every=1)
    out, traj = simulate_one(rec, trajectory=True)
    row = traj[np.flatnonzero(traj[:, 0] >= t_now - 1e-9)[0]]
    r = row[1:4].copy()
    v = row[4:7].copy()
    r[2] += dz
    v[2] += dvz
    t = row[0]
    rec0 = rec[0]
    big = 2 * 4 + 1
    gph = np.zeros((big, 6))
    from core.models.propulsion import stage_phases
    gnph = stage_phases(2, rec0["g_isp"], rec0["g_mdot"], rec0["g_burn"], np.full(4, np.inf), rec0["g_coast"],
                        rec0["g0"], gph)
    law = np.zeros(igm.NSL)
    seg = np.zeros((big, igm.SEG_COLS))
    ok, it = igm.igm_solve(t, r, v, rec0["g_m0"], gph, gnph, np.zeros(big), rec0["mu"], rec0["tgt_r"],
                           rec0["tgt_v"], rec0["tgt_fpa"], math.nan, math.nan, True, 100, 1e-9, seg, law,
                           math.nan, TANGENT)
    assert ok and it < 100
    assert law[igm.SL_FORM] == TANGENT
    ref = _reference_solution(r, v, t, rec0, law)
    # the time to go spends the velocity to be gained (eq 3.46)
    assert ref["L"] == pytest.approx(ref["dv"], rel=1e-8)
    for k, slot in (("p0", igm.SL_P0), ("p1", igm.SL_P1), ("y0", igm.SL_Y0), ("y1", igm.SL_Y1)):
        assert law[slot] == pytest.approx(ref[k], rel=1e-6, abs=1e-9 if k.startswith("y") else 0), k
    # converged Gamma: the predicted insertion point lies on the l axis at the target radius
    assert abs(ref["x_ins"][0]) < 1.0
    assert ref["x_ins"][1] == pytest.approx(rec0["tgt_r"], abs=1e-3)
    assert abs(ref["x_ins"][2]) < 1e-3
    if dz == 0.0:
        assert law[igm.SL_Y0] == 0.0 and law[igm.SL_Y1] == 0.0


# ---------------------------------------------------------------- flat Earth: the law is the optimum
def _flat_earth_record(steering, yaw=True):
    """The thesis vehicle on a flat Earth: radius 1000 x, mu = g0 R^2 (gravity 9.80665 m/s^2, varying
    by 6e-5 over the climb), vacuum, no drop; 200 km at 6 km/s horizontal; the release 2 km and
    30 m/s out of the target plane (yaw)."""
    rec = scenario_records("thesis-comparison", rec_every=1)
    re = 6378137.0e3
    rec["re"] = re
    rec["mu"] = G0 * re * re
    rec["atmo_on"] = 0
    rec["drop"] = 0.0
    rec["r0"] = [0.0, re + 10e3, 2000.0 if yaw else 0.0]
    rec["v0"] = [300.0, 0.0, 30.0 if yaw else 0.0]
    rec["tgt_r"] = re + 200e3
    rec["tgt_v"] = 6000.0
    rec["tgt_fpa"] = 0.0
    rec["min_perigee"] = -1e300  # a flat-Earth "orbit" is no orbit: judge the insertion only
    rec["steering"] = steering
    return rec


@pytest.fixture(scope="module")
def flat_earth():
    runs = {}
    for form in (0, TANGENT):
        rec = _flat_earth_record(form)
        out, traj = simulate_one(rec, trajectory=True)
        runs[form] = (out, traj)
    from core.reference.optimal import solve_optimal

    res = solve_optimal(_flat_earth_record(TANGENT)[0], n_intervals=60, warm=runs[TANGENT])
    return runs, res


@pytest.mark.xdist_group("flat-earth")  # one worker solves the module's flat-Earth optimum once
def test_flat_earth_optimum_is_linear_tangent(flat_earth):
    """The optimum's tan(pitch) and tan(yaw in the km plane) = u_z / u_x are linear in time; the
    spherical yaw's tangent (sin gy = u_z) is not -- the form core.igm flies is the optimum's."""
    _, res = flat_earth
    assert res.converged, res.status
    ok = np.isfinite(res.pitch)
    t, gp, gy = res.t[ok], res.pitch[ok], res.yaw[ok]

    def nonlinearity(y):
        c = np.polyfit(t, y, 1)
        return np.max(np.abs(np.polyval(c, t) - y)) / np.ptp(y)

    assert nonlinearity(np.tan(gp)) < 3e-4
    assert nonlinearity(np.tan(gy) / np.cos(gp)) < 3e-4  # u_z / u_x
    assert nonlinearity(np.tan(gy)) > 0.1


@pytest.mark.xdist_group("flat-earth")  # one worker solves the module's flat-Earth optimum once
def test_flat_earth_igm_tangent_lands_near_the_optimum(flat_earth):
    runs, res = flat_earth
    o_a = runs[0][0][0]
    o_t = runs[TANGENT][0][0]
    for o in (o_a, o_t):
        assert int(o["status"]) == STATUS_OK, STATUS[int(o["status"])]
        assert abs(o["eps_rl"]) < 1.0 and abs(o["eps_rm"]) < 1.0
        assert max(abs(o["eps_vk"]), abs(o["eps_vl"]), abs(o["eps_vm"])) < 0.05
    opt = res.propellant_used
    gap_t = o_t["propellant_used"] - opt
    gap_a = o_a["propellant_used"] - opt
    # the optimum is below both laws; the tangent form within 0.3 % of it (what the linearised K
    # equations leave: about 12 kg of 5650), the angle form 7x further
    assert 0.0 <= gap_t < 0.003 * opt
    assert gap_a > 7.0 * gap_t
    # steering against the optimum's (pitch in xyz, from the motion): the angle form starts past the
    # vertical (115 deg against the optimum's 75: its gp0 - K1), which the tangent form cannot; the
    # tangent form's linearised K1 leaves it about 10 deg low at ignition, closing in as the
    # correction shrinks
    from core.reference.optimal import steering_angles_xyz

    p_ok = np.isfinite(res.pitch)
    dev = {}
    for form in (0, TANGENT):
        tm, pitch, _, _ = steering_angles_xyz(_flat_earth_record(form)[0], runs[form][1])
        dev[form] = np.abs(pitch - np.interp(tm, res.t[p_ok], res.pitch[p_ok]))
        assert (form == 0) == (np.max(pitch) > math.pi / 2)
    assert np.max(dev[TANGENT]) < math.radians(12.0)
    assert np.max(dev[0]) > math.radians(35.0)


@pytest.mark.xdist_group("flat-earth")  # one worker solves the module's flat-Earth optimum once
def test_flat_earth_optimum_flown_as_one_linear_tangent_law(flat_earth):
    """The optimum (60 intervals of piecewise-linear angles) fitted by ONE linear-tangent law (four
    coefficients) and flown open-loop by the simulator's RK4 with that law reaches the optimum's
    end state: the law's form and its direction kernels are the optimum's."""
    _, res = flat_earth
    rec = _flat_earth_record(TANGENT)[0]
    ok = np.isfinite(res.pitch)
    t, gp, gy = res.t[ok], res.pitch[ok], res.yaw[ok]
    cp = np.polyfit(t, np.tan(gp), 1)
    cy = np.polyfit(t, np.tan(gy) / np.cos(gp), 1)
    law = np.zeros(igm.NSL)
    law[igm.SL_CG] = 1.0  # Gamma = 0: klm = xyz (the range angle is 2e-5 rad here)
    law[igm.SL_FORM] = TANGENT
    law[igm.SL_P0], law[igm.SL_P1], law[igm.SL_Y0], law[igm.SL_Y1] = cp[1], cp[0], cy[1], cy[0]
    s = np.zeros(sim.NS)
    s[:3], s[3:6], s[6] = res.position[0], res.velocity[0], res.mass[0]
    out = np.zeros(sim.NS)
    F = 30.0 * 400.0 * G0
    for t0, t1, on in ((0.0, 160.0, True), (160.0, 165.0, False), (165.0, res.time_of_flight, True)):
        n = int(math.ceil((t1 - t0) / 0.1 - 1e-9))
        h = (t1 - t0) / n
        for j in range(n):
            sim.rk4_step(rec, t0 + j * h, s, h, F if on else 0.0, 30.0 if on else 0.0, law, on, out)
            s[:] = out
    assert np.linalg.norm(s[:3] - res.position[-1]) < 100.0  # m, of 200 km climbed and ~700 km flown
    assert np.linalg.norm(s[3:6] - res.velocity[-1]) < 1.0  # m/s, of 6000
    assert s[6] == pytest.approx(res.final_mass, abs=1e-6)


# ---------------------------------------------------------------- the independent figures
def _igm_records(name, steering, flight=False, alt_km=None, drop=None):
    rec = scenario_records(name)
    rec["steering"] = steering
    if alt_km is not None:
        rec["tgt_r"] = rec["re"] + alt_km * 1e3
        rec["tgt_v"] = np.sqrt(rec["mu"] / rec["tgt_r"])
    if drop is not None:
        rec["drop"] = drop
    if flight:  # the flight-style law as thesis-mc-nominal-flight.toml flies it
        rec["law"] = 1
        rec["cut_mode"] = 1
        rec["upd"] = 2.0
        rec["hold"] = 1.0
    return rec


INDEPENDENT_THESIS = {  # linear tangent, independent scipy code (notes/steering-laws.md)
    "thesis-comparison": (208.782, 6113.5),
    "thesis-scenario-1": (206.013, 6030.4),
    "thesis-scenario-2": (204.625, 5988.7),
}


def test_thesis_cases_with_linear_tangent_vs_independent_code():
    names = list(INDEPENDENT_THESIS)
    out = simulate_batch(np.concatenate([_igm_records(n, TANGENT) for n in names]))
    for n, o in zip(names, out):
        tof, prop = INDEPENDENT_THESIS[n]
        assert int(o["status"]) == STATUS_OK, n
        assert o["time_of_flight"] == pytest.approx(tof, abs=0.2), n
        assert o["propellant_used"] == pytest.approx(prop, abs=10.0), n
        assert abs(o["eps_rl"]) < 1.0 and max(abs(o["eps_vk"]), abs(o["eps_vl"])) < 0.2, n


REACH = [  # (target km, drop s, independent tof s, propellant kg); from the Table 4.1 release
    (350.0, 5.0, 214.003, 6270.1),
    (380.0, 5.0, 215.712, 6321.4),
    (400.0, 0.0, 216.18, 6335.5),
]


@pytest.mark.parametrize("flight", [False, True], ids=["igm-thesis", "igm-flight"])
def test_reach_beyond_the_angle_form(flight):
    """Targets the angle form crashes on (ground impact) are reached by the tangent form."""
    recs = []
    for alt, drop, _, _ in REACH:
        recs += [_igm_records("thesis-comparison", s, flight, alt, drop) for s in (0, TANGENT)]
    recs.append(_igm_records("thesis-comparison", TANGENT, flight, 400.0, 5.0))
    out = simulate_batch(np.concatenate(recs))
    for k, (alt, drop, tof, prop) in enumerate(REACH):
        o_a, o_t = out[2 * k], out[2 * k + 1]
        assert STATUS[int(o_a["status"])] == "ground_impact", (alt, drop)
        assert int(o_t["status"]) == STATUS_OK, (alt, drop, STATUS[int(o_t["status"])])
        assert o_t["time_of_flight"] == pytest.approx(tof, abs=0.5), (alt, drop)
        assert o_t["propellant_used"] == pytest.approx(prop, abs=15.0), (alt, drop)
        assert o_t["perigee_alt"] == pytest.approx(alt * 1e3, abs=1000.0)
    # 400 km with the drop: the independent code needs 6353.8 kg of the 6350 loaded
    o = out[-1]
    if flight:  # the flight law's 2 s cycles and predicted cut-off spend a few kg less: it just reaches
        assert STATUS[int(o["status"])] in ("ok", "propellant_depleted")
    else:
        assert int(o["status"]) == STATUS_DEPLETED
        assert o["propellant_margin"] == pytest.approx(0.0, abs=1e-9)


# ---------------------------------------------------------------- scenario key
def test_scenario_steering_key(tmp_path, capsys):
    from mc.cli import main
    from mc.inputs.scenario import load_scenario

    sc = load_scenario(CAMPAIGNS / "thesis-comparison.toml")
    assert sc.data["guidance"]["steering"] == "linear-angle"
    assert sc.records(1)["steering"][0] == STEERINGS["linear-angle"]
    text = (CAMPAIGNS / "thesis-comparison.toml").read_text()
    assert text.count('steering = "linear-angle"') == 1
    default = tmp_path / "default.toml"
    default.write_text(text.replace('steering = "linear-angle"', ""))
    assert load_scenario(default).records(1)["steering"][0] == STEERINGS["linear-angle"]
    good = tmp_path / "tan.toml"
    good.write_text(text.replace('steering = "linear-angle"', 'steering = "linear-tangent"'))
    assert load_scenario(good).records(1)["steering"][0] == TANGENT
    for bad_value, what in (('"linear-tan"', "must be one of"), ("1", "must be a string")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text.replace('steering = "linear-angle"', f"steering = {bad_value}"))
        assert main(["simulate", str(bad)]) == 2
        cap = capsys.readouterr()
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {bad}: guidance.steering: "), cap.err
        assert what in lines[0] and cap.out == ""


@pytest.mark.flight_free
def test_every_shipped_file_states_its_steering():
    """Every shipped scenario states guidance.steering; every campaign sets it in [overrides] or
    names a scenario that states it, or says so in a comment (the thesis campaigns)."""
    import tomllib

    for f in sorted(CAMPAIGNS.rglob("*.toml")):
        text = f.read_text()
        data = tomllib.loads(text)
        if "scenario" not in data:  # a scenario file
            if data.get("guidance", {}).get("law") == "peg":  # PEG has no IGM steering form (docs/peg.md)
                continue
            assert "steering" in data.get("guidance", {}), f"{f.name}: no guidance.steering"
            continue
        ov = data.get("overrides", {})
        scn = data["scenario"]
        inline = isinstance(scn, dict)
        named = scn if inline else tomllib.loads((f.parent / scn).read_text())
        if named.get("guidance", {}).get("law") == "peg" and "guidance.law" not in ov:
            continue  # PEG has no IGM steering form (docs/peg.md)
        states = ("guidance.steering" in ov
                  or (inline and "steering" in scn.get("guidance", {}))
                  or (not inline and "steering" in tomllib.loads((f.parent / scn).read_text()).get("guidance", {})))
        assert states, f"{f.name}: its steering form is stated nowhere"
        if "guidance.steering" not in ov:
            assert "steering" in text, f"{f.name}: say which steering form the campaign flies"
