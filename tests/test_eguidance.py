"""E guidance (thesis Sections 3.2, 4.1.2): the coefficient solve, the flight, the design, the throttle.

References: a plain numpy/scipy version of eqs 3.25-3.30 built from the thesis's own
integrals by quadrature (``scipy.integrate.quad`` / ``dblquad``, the double integral with the
inner limit at ``s``); thesis Table 4.4 (E-guidance errors in xyz: 2.35 m, -2.62 m, 0.0 m,
0.02 m/s, -0.41 m/s, 0.00 m/s); the IGM run of the same case for the time of flight and the
insertion point (Section 4.1.2); the time history for the thrust statistics.
"""
import math

import numpy as np
import pytest
from scipy import integrate

from core.guidance import eguidance as eg
from core.params import LAW_E_GUIDANCE, STATUS
from core.models.propulsion import NPH, stage_phases
from core.flight import simulate_batch, simulate_one

from conftest import CAMPAIGNS

MU = 3.986004418e14
EG_CASE = CAMPAIGNS / "thesis-comparison-e-guidance.toml"
#: thesis Table 4.4 (printed to 0.01 m and 0.01 m/s: a printed 0.0 stands for less than 0.005)
TABLE_4_4 = {"eps_rx": 2.35, "eps_ry": 2.62, "eps_rz": 0.005, "eps_vx": 0.02, "eps_vy": 0.41, "eps_vz": 0.005}


def _scenario(path=EG_CASE):
    from mc.inputs.scenario import load_scenario

    return load_scenario(path)


# ---- the coefficient solve against a plain numpy reference ---------------------------------
def _reference_solve(t, r, v, rf, vf, tf, a, burns):
    """eqs 3.25-3.30 by quadrature: F from the thesis's single and double integrals of y1, y2,
    zero outside the burn intervals ``burns`` (times from ignition), coast gravity at ``r``."""
    def on(s):
        return any(b0 <= s <= b1 for b0, b1 in burns)

    def y1(s):
        tau = tf - s
        return (a[0] + a[1] * tau + a[2] * tau * tau) if on(s) else 0.0

    def y2(s):
        return y1(s) * (tf - s)

    def coast(s):
        return 0.0 if on(s) else 1.0

    pts = sorted({p for b in burns for p in b if t < p < tf})
    opts = {"epsabs": 1e-12, "epsrel": 1e-12, "limit": 200}

    def quad(f, lo, hi):  # piecewise over the burn/coast boundaries (the integrands jump there)
        edges = [lo] + [p for p in pts if lo < p < hi] + [hi]
        return sum(integrate.quad(f, x0, x1, **opts)[0] for x0, x1 in zip(edges, edges[1:]) if x1 > x0)

    def single(f):
        return quad(f, t, tf)

    def double(f):  # int_t^tf int_t^s f(u) du ds  (eqs 3.21, 3.28c/d with the inner limit at s)
        return quad(lambda s: quad(f, t, s), t, tf)

    F = np.array([[single(y1), single(y2)], [double(y1), double(y2)]])
    T = tf - t
    g = -MU * r / np.linalg.norm(r) ** 3
    tc, pc = single(coast), double(coast)
    C = np.empty((2, 3))
    for j in range(3):
        b = np.array([vf[j] - v[j] - g[j] * tc, rf[j] - r[j] - v[j] * T - g[j] * pc])
        C[:, j] = np.linalg.solve(F, b)
    return C


def _phases(burns):
    """A guidance stage sequence with burns at the given intervals (coasts between them)."""
    n = len(burns)
    isp = np.full(4, 400.0)
    mdot = np.full(4, 30.0)
    burn = np.full(4, np.inf)
    coast = np.zeros(4)
    for k, (b0, b1) in enumerate(burns):
        burn[k] = b1 - b0
        if k + 1 < n:
            coast[k] = burns[k + 1][0] - b1
    burn[n - 1] = np.inf
    ph = np.zeros((9, NPH))
    nph = stage_phases(n, isp, mdot, burn, np.full(4, np.inf), coast, 9.80665, ph)
    return ph, nph


@pytest.mark.parametrize("case", [
    # (t, tf, coefficients, burn intervals from ignition)
    (0.0, 210.3, (352.56, -4.02, 0.117), [(0.0, 1e9)]),          # thesis Table 4.3, one burn
    (37.0, 210.3, (352.56, -5.4536, 0.0248), [(0.0, 160.0), (165.0, 1e9)]),  # a coast ahead
    (162.0, 210.3, (1.0, -0.004, 2e-5), [(0.0, 160.0), (165.0, 1e9)]),     # inside the coast
    (200.0, 210.3, (5.0, 3.0, -0.1), [(0.0, 1e9)]),                        # a few seconds to go
])
def test_coefficients_match_a_numpy_quadrature_reference(case):
    t, tf, a, burns = case
    rng = np.random.default_rng(3)
    r = np.array([1.2e4, 6.45e6, 3.0e2]) + rng.normal(0, 1e3, 3)
    v = np.array([1500.0, 800.0, 5.0]) + rng.normal(0, 10, 3)
    gam = 0.04
    rf = np.array([6.648e6 * math.sin(gam), 6.648e6 * math.cos(gam), 0.0])
    vf = 7743.0 * np.array([math.cos(gam), -math.sin(gam), 0.0])
    ph, nph = _phases(burns)
    law = np.zeros(eg.NEG)
    code = eg.solve(t, r, v, rf, vf, tf, a[0], a[1], a[2], ph, nph, MU, law)
    assert code == eg.EG_OK
    C = _reference_solve(t, r, v, rf, vf, tf, a, burns)
    np.testing.assert_allclose(law[eg.EG_C1:eg.EG_C1 + 3], C[0], rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(law[eg.EG_C2:eg.EG_C2 + 3], C[1], rtol=1e-7, atol=1e-12)
    # F is symmetric with y2 = tau y1 (f12 = f21): the moments against the reference's first row
    m0, m1, m2 = eg.y1_moments(a[0], a[1], a[2], 0.0, tf - t)
    ref = [integrate.quad(lambda s, k=k: (tf - s) ** k * (a[0] + a[1] * (tf - s) + a[2] * (tf - s) ** 2),
                          t, tf, epsrel=1e-13)[0] for k in range(3)]
    np.testing.assert_allclose([m0, m1, m2], ref, rtol=1e-11)


def test_commanded_acceleration_meets_the_boundary_conditions():
    """Integrating the commanded total acceleration (quadrature) gains exactly the velocity and position asked."""
    t, tf, a = 10.0, 200.0, (352.56, -4.02, 0.117)
    r = np.array([0.0, 6.39e6, 0.0])
    v = np.array([300.0, -40.0, 2.0])
    rf = np.array([2.4e5, 6.64e6, 0.0])
    vf = np.array([7740.0, -280.0, 0.0])
    ph, nph = _phases([(0.0, 1e9)])
    law = np.zeros(eg.NEG)
    assert eg.solve(t, r, v, rf, vf, tf, *a, ph, nph, MU, law) == eg.EG_OK
    for j in range(3):
        acc = lambda s, j=j: eg.commanded_accel(s, law)[j]  # noqa: E731
        dv = integrate.quad(acc, t, tf, epsrel=1e-13)[0]
        dr = integrate.quad(lambda s: (tf - s) * acc(s), t, tf, epsrel=1e-13)[0]
        assert dv == pytest.approx(vf[j] - v[j], rel=1e-9, abs=1e-7)
        assert dr == pytest.approx(rf[j] - r[j] - v[j] * (tf - t), rel=1e-9, abs=1e-5)


def test_singular_and_degenerate_solutions_are_statuses():
    r = np.array([0.0, 6.4e6, 0.0])
    v = np.array([300.0, 0.0, 0.0])
    ph, nph = _phases([(0.0, 1e9)])
    law = np.full(eg.NEG, -7.0)
    assert eg.solve(0.0, r, v, r, v, 100.0, 0.0, 0.0, 0.0, ph, nph, MU, law) == eg.EG_SINGULAR
    assert eg.solve(100.0, r, v, r, v, 100.0, 1.0, 0.0, 0.0, ph, nph, MU, law) == eg.EG_NO_TIME
    assert np.all(law == -7.0)  # untouched on failure
    # in the run loop: a record with y1 = 0 ends with the guidance_singular status and a reason
    from mc.dataset import outputs_dict

    recs = _scenario().records(1)
    recs["eg_coef"] = 0.0
    o = outputs_dict(simulate_batch(recs)[0])
    assert o["status"] == "guidance_singular" and "singular" in o["reason"]


# ---- the thesis case (Table 4.1) ------------------------------------------------------------
@pytest.fixture(scope="module")
def thesis_case():
    from mc.dataset import outputs_dict

    sc = _scenario()
    igm = simulate_batch(_scenario(CAMPAIGNS / "thesis-comparison.toml").records(1))[0]
    out, traj = simulate_one(sc.records(1), trajectory=True)
    return sc, igm, out[0], outputs_dict(out[0]), traj


def test_thesis_case_meets_the_terminal_state_within_table_4_4(thesis_case):
    sc, igm, row, o, traj = thesis_case
    assert o["status"] == "ok", o["reason"]
    # the target, built here from the IGM run: its time of flight and insertion point (Section 4.1.2)
    assert o["time_of_flight"] == pytest.approx(float(igm["time_of_flight"]), abs=1e-9)
    gam = math.atan2(igm["rx"], igm["ry"])
    rt = 6378137.0 + 270e3
    vt = math.sqrt(MU / rt)
    target = {"eps_rx": rt * math.sin(gam), "eps_ry": rt * math.cos(gam), "eps_rz": 0.0,
              "eps_vx": vt * math.cos(gam), "eps_vy": -vt * math.sin(gam), "eps_vz": 0.0}
    final = {"eps_rx": row["rx"], "eps_ry": row["ry"], "eps_rz": row["rz"],
             "eps_vx": row["vx"], "eps_vy": row["vy"], "eps_vz": row["vz"]}
    for k, lim in TABLE_4_4.items():
        err = final[k] - target[k]
        assert abs(err) <= lim, f"{k} = {err:+.4g} exceeds the thesis's Table 4.4 ({lim})"
        assert o[k] == pytest.approx(err, abs=1e-6)
    # on the target orbit: circular at 270 km
    assert o["perigee_alt"] == pytest.approx(270e3, abs=1.0) and o["apogee_alt"] == pytest.approx(270e3, abs=1.0)
    # the time history ends on the target, and the thrust it records is the mass flow's (F = mdot g0 Isp)
    assert traj[-1, 0] == pytest.approx(o["time_of_flight"], abs=1e-9)
    burn = traj[:, 13] > 0
    assert burn.sum() > 500


def test_thesis_case_cost_beside_igm(thesis_case):
    """Table 4.5's shape: E guidance lower in propellant, because it throttles (its thrust varies)."""
    sc, igm, row, o, traj = thesis_case
    assert o["propellant_used"] < float(igm["propellant_used"])
    assert o["thrust_dv"] < float(igm["thrust_dv"])
    assert o["throttle_cmd_max"] > 1.0 > o["throttle_cmd_min"]  # it throttles, beyond the rated thrust too
    # propellant, impulse and eq 3.17's cost agree with the time history (independent quadratures)
    t, m, F = traj[:, 0], traj[:, 7], traj[:, 13]
    seg = t >= 0.0
    assert float(np.trapezoid(F[seg], t[seg])) == pytest.approx(o["total_impulse"], rel=2e-3)
    assert float(np.trapezoid((F / m)[seg], t[seg])) == pytest.approx(o["thrust_dv"], rel=2e-3)
    assert o["total_impulse"] == pytest.approx(o["propellant_used"] * 400.0 * 9.80665, rel=1e-9)
    # IGM's thrust outputs: its rated thrust, in range, and eq 3.17 = vex ln(m0 / mf) in one stage sequence
    assert float(igm["thrust_cmd_min"]) == float(igm["thrust_cmd_max"]) == pytest.approx(30.0 * 400.0 * 9.80665)
    assert float(igm["throttle_out_of_range"]) == 0.0
    assert float(igm["thrust_dv"]) == pytest.approx(400.0 * 9.80665 * math.log(6500.0 / float(igm["final_mass"])),
                                                    rel=1e-9)


# ---- the design (Nelder-Mead on eq 3.17) ----------------------------------------------------
def test_design_lowers_eq_3_17_from_its_start():
    from mc.studies.eguidance_design import design_cost, design_e_guidance, fly

    sc = _scenario()
    d = design_e_guidance(sc, start=(352.56, -4.02, 0.117))
    coefficients, tf, cost, converged = d
    assert converged and d.evaluations > 10
    assert cost < d.cost_start
    assert coefficients[0] == 352.56 and tf == pytest.approx(sc.e_guidance_target()[0])
    assert d.outputs["status"] == "ok"
    # the designed flight, flown again here, has the cost reported; nearby coefficients do no better
    row, _ = fly(sc, coefficients)
    assert design_cost(row, tf) == pytest.approx(cost, rel=1e-9)
    assert d.outputs["propellant_used"] <= 4800.0 + 1550.0
    for j, dp in ((1, 0.01), (1, -0.01), (2, 0.01), (2, -0.01)):
        c = list(coefficients)
        c[j] *= 1.0 + dp
        r2, _ = fly(sc, c)
        if r2["status"] == 0:
            assert design_cost(r2, tf) >= cost - 1e-6 * cost
    # the thesis's unconstrained search ("none") goes lower still in eq 3.17
    free = design_e_guidance(sc, start=coefficients, constrain="none")
    assert free.cost <= cost + 1e-6 * cost


def test_design_rejects_bad_arguments():
    from mc.studies.eguidance_design import design_e_guidance

    with pytest.raises(ValueError, match="constrain"):
        design_e_guidance(_scenario(), constrain="everything")
    with pytest.raises(ValueError, match="a0"):
        design_e_guidance(_scenario(), start=(0.0, 1.0, 1.0))


# ---- throttle range: reporting and clipping --------------------------------------------------
def _fly(max_throttle, min_throttle=0.0, clip=False):
    recs = _scenario().records(1)
    recs["st_thr_max"][:, :2] = max_throttle
    recs["st_thr_min"][:, :2] = min_throttle
    recs["eg_clip"] = 1 if clip else 0
    out, traj = simulate_one(recs, trajectory=True)
    return out[0], traj


def test_throttle_range_is_reported():
    rated = 30.0 * 400.0 * 9.80665
    wide, traj = _fly(10.0, 0.0)
    assert wide["status"] == 0 and wide["throttle_out_of_range"] == 0.0 and wide["time_out_of_range"] == 0.0
    F = traj[:, 13]
    on = F > 0
    # the commanded range covers every thrust the time history records (unclipped: delivered = commanded)
    assert wide["thrust_cmd_max"] >= F[on].max() - 1e-6 and wide["thrust_cmd_min"] <= F[on].min() + 1e-6
    assert wide["thrust_cmd_max"] == pytest.approx(F[on].max(), rel=2e-2)
    assert wide["throttle_cmd_max"] == pytest.approx(wide["thrust_cmd_max"] / rated, rel=1e-12)
    # a narrower engine: reported as left, for about the time the history spends outside it
    lo, hi = 0.6, 1.5
    narrow, _ = _fly(hi, lo)
    assert narrow["throttle_out_of_range"] == 1.0
    t = traj[:, 0]
    outside = on & ((F > hi * rated) | (F < lo * rated))
    est = float(np.sum(np.diff(t)[outside[1:]]))
    assert narrow["time_out_of_range"] == pytest.approx(est, abs=1.0)
    # unclipped, the flight itself does not depend on the range
    for k in ("rx", "ry", "vx", "vy", "propellant_used"):
        assert narrow[k] == wide[k]


def test_clipping_keeps_the_thrust_in_range_and_costs_accuracy():
    rated = 30.0 * 400.0 * 9.80665
    lo, hi = 0.6, 1.5
    free, _ = _fly(hi, lo, clip=False)
    clipped, traj = _fly(hi, lo, clip=True)
    F = traj[:, 13]
    on = F > 0
    assert F[on].max() <= hi * rated * (1 + 1e-9) and F[on].min() >= lo * rated * (1 - 1e-9)
    # the command still leaves the range (that is what is reported), the delivered thrust does not
    assert clipped["throttle_out_of_range"] == 1.0 and clipped["thrust_cmd_max"] > hi * rated
    # the law cannot be flown as asked: the terminal state is missed by far more than unclipped
    miss = lambda o: math.hypot(o["eps_vx"], o["eps_vy"])  # noqa: E731
    assert miss(clipped) > 100.0 * max(miss(free), 1e-6)


def test_scenario_keys_are_validated(tmp_path):
    from mc.errors import InputError
    from mc.inputs.scenario import load_scenario

    text = EG_CASE.read_text()
    bad = {
        "guidance.e_guidance.coefficients": ("coefficients = [352.56, -5.453594056158754, 0.02479167421763324]",
                                             "coefficients = [1.0, 2.0]"),
        "guidance.e_guidance.time_of_flight_s": ('time_of_flight_s = "from IGM"', 'time_of_flight_s = "from igm"'),
        "vehicle.stage[1].min_throttle": ("min_throttle = 0.0             #", "min_throttle = 2.0             #"),
        "vehicle.stage[1].burn_time_s": ("burn_time_s = 160.0", "# no timer"),
        "guidance.e_guidance.update_period_s": ("update_period_s = 1.0", "update_period_s = -1.0"),
    }
    for key, (old, new) in bad.items():
        assert old in text, old
        p = tmp_path / "bad.toml"
        p.write_text(text.replace(old, new, 1))
        with pytest.raises(InputError) as e:
            load_scenario(p)
        assert e.value.key == key and str(p) in str(e.value)
    # a number instead of "from IGM", and the IGM keys untouched
    p = tmp_path / "num.toml"
    p.write_text(text.replace('time_of_flight_s = "from IGM"', "time_of_flight_s = 215.0")
                 .replace('insertion_range_angle_deg = "from IGM"', "insertion_range_angle_deg = 2.5"))
    rec = load_scenario(p).records(1)
    assert rec["law"][0] == LAW_E_GUIDANCE and rec["eg_tf"][0] == 215.0
    assert rec["eg_gamma"][0] == pytest.approx(math.radians(2.5)) and rec["upd"][0] == 1.0


# ---- in a campaign ----------------------------------------------------------------------------
def test_e_guidance_in_a_small_campaign_ends_with_statuses(tmp_path):
    import mc

    camp = tmp_path / "eg.toml"
    camp.write_text(f'''schema_version = 1
name = "eg-small"
scenario = "{CAMPAIGNS / 'thesis-mc-nominal.toml'}"
runs = 16
seed = 11
sampling = "random"
chunk_size = 8

[overrides]
"guidance.law" = "e-guidance"
"guidance.e_guidance.coefficients" = [352.56, -5.453594056158754, 0.02479167421763324]

[[dispersion]]
name = "mdot"
paths = ["vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s"]
applies_to = "truth"
distribution = {{ dist = "uniform", nominal = 30.0, half_width = 2.0 }}

[[dispersion]]
name = "isp"
paths = ["vehicle.stage[1].isp_s", "vehicle.stage[2].isp_s"]
applies_to = "truth"
distribution = {{ dist = "normal", mean = 400.0, sigma = 3.0 }}
''')
    res = mc.run_campaign(camp, tmp_path / "out", jobs=1)
    assert res.complete
    df = mc.load_dataset(tmp_path / "out")
    assert len(df) == 16 and set(df["status"]) <= set(STATUS.values()) - {"exception"}
    for c in ("eps_rx", "eps_vy", "thrust_cmd_max", "throttle_out_of_range", "time_out_of_range", "thrust_dv"):
        assert c in df.columns
    ok = df[df["status"] == "ok"]
    assert len(ok) > 0
    # the true mass flow does not change the flight (the engine delivers the commanded thrust):
    # only the throttle fraction it takes follows it
    r = ok["throttle_cmd_max"] * ok["vehicle.stage[1].mass_flow_kg_s"]
    assert float(r.std() / r.mean()) < 0.02
    assert float(np.abs(ok[["eps_rx", "eps_ry"]]).max().max()) < 1.0
