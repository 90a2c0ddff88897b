"""PEG (the Shuttle's Unified Powered Flight Guidance, ``core/peg.py``) against independent references.

* the thesis's cases: terminal errors, and the propellant against the free optimum solved here by
  ``core.optimal`` (CasADi/Ipopt, the coarse grid of ``tests/test_optimal.py``) and against the
  independent figure of the notes (Table 4.1 case: 6085.7 kg);
* the targets above the IGM angle form's reach (350-400 km from the Table 4.1 release, with and
  without the drop), which the optimum says are within the propellant; 450 km, which it says is
  not, ends ``propellant_depleted``;
* the predictor: the cut-off state PEG predicts against an independent integration (scipy DOP853)
  of its own steering law over its own time to go, in vacuum;
* Lawden's necessary condition (the thrust along the primer vector) on the vacuum flight;
* the accelerometer's tau, the Shuttle's use of the free downrange, scenario keys and their bad
  values, campaigns by ``[overrides]`` and ``mc rerun``.
"""
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import CAMPAIGNS, ROOT, scenario_records
from core.params import LAWS, MAX_STAGES, PEG_DOWNRANGES, STATUS
from core.flight import simulate_batch, simulate_one
from fixtures.cli import mc_in_process

#: one worker for this module and tests/test_optimal.py: they share the thesis cases' optimum
pytestmark = pytest.mark.xdist_group("optimum")

PEG = LAWS["peg"]
THESIS3 = ("thesis-comparison", "thesis-scenario-1", "thesis-scenario-2")


def peg_records(name, n=1, **fields):
    return scenario_records(name, n, law=PEG, **fields)


def ev(o):
    return math.sqrt(o["eps_vk"] ** 2 + o["eps_vl"] ** 2 + o["eps_vm"] ** 2)


def with_target(rec, alt_m, drop_s):
    """The record with a circular target at ``alt_m`` and the release drop ``drop_s``."""
    rec = rec.copy()
    rec["tgt_r"] = rec["re"] + alt_m
    rec["tgt_v"] = np.sqrt(rec["mu"] / rec["tgt_r"])
    rec["drop"] = drop_s
    return rec


# ---- the thesis's cases ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def optima(thesis_optimum):
    """The free optimum's propellant of the three cases (``fixtures.optimum``: 42 intervals, 0.5 s steps)."""
    res = {}
    for name in THESIS3:
        r = thesis_optimum(name)
        assert r.converged
        res[name] = r.propellant_used
    return res


@pytest.mark.parametrize("name", THESIS3 + ("thesis-mc-nominal",))
def test_thesis_cases_reach_the_target(name):
    o = simulate_batch(peg_records(name))[0]
    assert STATUS[int(o["status"])] == "ok"
    assert ev(o) <= 0.1 and abs(o["eps_rl"]) <= 1.0 and abs(o["eps_rm"]) <= 1.0
    # the orbit itself (independent of the klm errors): circular at the target radius
    r = float(scenario_records(name)["tgt_r"][0])
    assert abs(o["sma"] - r) < 5.0 and o["ecc"] < 1e-5
    assert int(o["iter_max"]) < 100


def test_propellant_within_half_a_percent_of_the_free_optimum(optima):
    outs = simulate_batch(np.concatenate([peg_records(n) for n in THESIS3]))
    for name, o in zip(THESIS3, outs):
        opt = optima[name]
        # within 0.5 % above it (the bound), and not below it by more than the grid's error
        assert opt - 0.5 <= o["propellant_used"] <= 1.005 * opt, (name, o["propellant_used"], opt)
    # the independent figure (shared/notes/steering-laws.md: the free optimum of the Table 4.1 case)
    assert outs[0]["propellant_used"] <= 1.005 * 6085.7
    assert abs(optima["thesis-comparison"] - 6085.7) < 0.5


@pytest.mark.parametrize("upd", [1.0, 5.0])
@pytest.mark.parametrize("hold", [0.0, 1.0, 8.0])
def test_short_time_to_go_and_hold(upd, hold):
    """Re-solved up to the last second (hold 0: the rate is kept below 2 s to go) or held from 8 s out."""
    o = simulate_batch(peg_records("thesis-comparison", upd=upd, hold=hold))[0]
    assert STATUS[int(o["status"])] == "ok"
    assert ev(o) <= 0.1 and abs(o["eps_rl"]) <= 1.0
    assert o["tgo_last"] >= hold


def _vehicle(kind):
    import tomllib

    from mc.inputs.scenario import Scenario, validate

    f = CAMPAIGNS / "thesis-comparison-peg.toml"
    d = tomllib.loads(f.read_text())
    st = d["vehicle"]["stage"]
    if kind == "jettison":
        st[0]["jettison_mass_kg"] = 100.0
        st[1]["propellant_kg"] = 1500.0
    elif kind == "long-coast":
        st[0]["coast_after_s"] = 20.0
    elif kind == "no-coast":
        st[0]["coast_after_s"] = 0.0
    elif kind == "three-stages":
        st[0].update(propellant_kg=3600.0, burn_time_s=120.0, jettison_mass_kg=60.0)
        mid = dict(st[0], propellant_kg=1200.0, burn_time_s=40.0, jettison_mass_kg=30.0, coast_after_s=3.0)
        st[1]["propellant_kg"] = 1500.0
        d["vehicle"]["stage"] = [st[0], mid, st[1]]
    return Scenario(validate(d, str(f)), str(f)).records(1)


@pytest.mark.parametrize("kind", ["jettison", "long-coast", "no-coast", "three-stages"])
def test_other_stage_lists(kind):
    """The stage list is the guidance's: jettisoned masses, coasts of 0-20 s, three stages."""
    rec = _vehicle(kind)
    tangent = rec.copy()
    tangent["law"] = LAWS["igm-thesis"]
    tangent["steering"] = 1
    o, o_igm = simulate_batch(np.concatenate([rec, tangent]))
    assert STATUS[int(o["status"])] == "ok"
    assert ev(o) <= 0.1 and abs(o["eps_rl"]) <= 1.0
    assert o["propellant_used"] < o_igm["propellant_used"]  # below the IGM tangent form, as on the thesis's cases


@pytest.mark.parametrize("sense", [0, 1])
def test_predicted_cutoff_mode(sense):
    """The run loop's other cut-off (timed from the sensed acceleration every step, as igm-flight flies it)."""
    from core.params import CUTOFFS

    rec = peg_records("thesis-mc-nominal", upd=2.0, hold=1.0, cut_mode=CUTOFFS["predicted"], peg_sense_tau=sense)
    o = simulate_batch(rec)[0]
    assert STATUS[int(o["status"])] == "ok"
    assert ev(o) <= 0.1 and abs(o["eps_rl"]) <= 1.0


# ---- above the IGM angle form's reach ----------------------------------------------------------------
# the free optimum's propellant (docs/steering.md, core.optimal at 105 intervals) and the load
REACH = [(350e3, 5.0, 6236.9), (380e3, 5.0, 6287.7), (400e3, 5.0, 6319.0), (400e3, 0.0, 6304.0)]


@pytest.mark.parametrize("alt,drop,opt", REACH)
def test_reaches_the_orbits_the_optimum_reaches(alt, drop, opt):
    rec = with_target(peg_records("thesis-comparison"), alt, drop)
    o = simulate_batch(rec)[0]
    assert STATUS[int(o["status"])] == "ok", STATUS[int(o["status"])]
    assert ev(o) <= 0.1 and abs(o["eps_rl"]) <= 1.0
    assert abs(o["perigee_alt"] - alt) < 10.0 and abs(o["apogee_alt"] - alt) < 10.0
    assert o["propellant_used"] <= 1.005 * opt and o["propellant_margin"] > 0.0


def test_orbit_beyond_the_propellant_is_a_recorded_failure():
    # 450 km without the drop: the optimum needs 37.5 kg more than the 1550 kg of stage 2 (docs/steering.md)
    rec = with_target(peg_records("thesis-comparison"), 450e3, 0.0)
    o = simulate_batch(rec)[0]
    assert STATUS[int(o["status"])] == "propellant_depleted"
    assert abs(o["propellant_margin"]) < 1e-9


# ---- the predictor against an independent integration of its own steering ------------------------
def _guidance_sequence(rec):
    from core.models.propulsion import NPH, PH_MDOT, PH_STAGE, stage_phases

    ph = np.zeros((2 * MAX_STAGES + 1, NPH))
    n = stage_phases(rec["g_n_stages"], rec["g_isp"], rec["g_mdot"], rec["g_burn"], np.full(MAX_STAGES, np.inf),
                     rec["g_coast"], rec["g0"], ph)
    jett = np.zeros(2 * MAX_STAGES + 1)
    for k in range(n):
        if ph[k, PH_MDOT] > 0.0:
            jett[k] = rec["g_jett"][int(ph[k, PH_STAGE])]
    return ph, n, jett


def _solve_at(rec, t, r, v, law=None):
    from core.guidance import peg

    ph, n, jett = _guidance_sequence(rec)
    work = np.zeros((2 * MAX_STAGES + 1, 7))
    prev = np.zeros(peg.NPEG) if law is None else law
    if law is None:
        peg.init_law(prev)
    new = np.zeros(peg.NPEG)
    ok, it = peg.peg_solve(t, np.asarray(r, float), np.asarray(v, float), rec["g_m0"], ph, n, jett, rec["mu"],
                           rec["tgt_r"], rec["tgt_v"], rec["tgt_fpa"], 200, 1e-9, work, prev, new, math.nan,
                           law is not None, False, (0.0,) * 11)  # the circular target of the xy plane
    return ok, it, new


def _fly_open_loop(rec, t0, r, v, law):
    """DOP853 from (t0, r, v) to the predicted cut-off along u = unit(lambda + lambda_dot (t - t_lambda)),
    vacuum, inverse-square gravity, the guidance's mass model (burns and coasts of the g_* fields)."""
    from core.guidance import peg
    from core.models.propulsion import PH_MDOT, PH_T0, PH_T1, PH_VEX

    ph, n, jett = _guidance_sequence(rec)
    mu = rec["mu"]
    lam = law[peg.PL_LAM:peg.PL_LAM + 3]
    ldot = law[peg.PL_LDOT:peg.PL_LDOT + 3]
    tl = law[peg.PL_TLAM]

    def mass(t):
        m = rec["g_m0"]
        for k in range(n):
            if t <= ph[k, PH_T0]:
                break
            m -= ph[k, PH_MDOT] * (min(t, ph[k, PH_T1]) - ph[k, PH_T0])
            if t >= ph[k, PH_T1]:
                m -= jett[k]
        return m

    def rhs(t, y, k):
        rr = y[:3]
        a = -mu * rr / np.linalg.norm(rr) ** 3
        if ph[k, PH_MDOT] > 0.0:
            u = lam + ldot * (t - tl)
            a = a + ph[k, PH_MDOT] * ph[k, PH_VEX] / mass(t) * u / np.linalg.norm(u)
        return np.concatenate([y[3:], a])

    tf = t0 + law[peg.PL_TGO]
    y = np.concatenate([r, v])
    t = t0
    for k in range(n):  # phase by phase: the right-hand side is smooth inside each
        a, b = max(t, ph[k, PH_T0]), min(tf, ph[k, PH_T1])
        if b > a:
            y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-12, atol=1e-6, args=(k,)).y[:, -1]
            t = b
    return y


@pytest.fixture(scope="module")
def vacuum_flight():
    rec = peg_records("thesis-comparison", atmo_on=0, rec_every=1)
    out, traj = simulate_one(rec, trajectory=True)
    assert STATUS[int(out[0]["status"])] == "ok"
    return rec, out[0], traj


@pytest.mark.parametrize("t_sol", [0.0, 50.0, 100.0, 150.0, 170.0, 190.0, 200.0])
def test_predicted_cutoff_state_against_an_independent_integration(vacuum_flight, t_sol):
    """PEG's cut-off prediction (thrust integrals, rotation biases, the conic of Brand et al.'s fictitious
    state) against DOP853 on its own steering: the error falls like T^4 (position) and T^3 (velocity),
    so the closed loop converges on the target; a few metres at 40 s to go, millimetres at 8 s."""
    from core.guidance import peg
    from core.models.frames import from_klm

    rec, out, traj = vacuum_flight
    rec = rec[0]
    i = int(np.argmin(np.abs(traj[:, 0] - t_sol)))
    t0, r, v = traj[i, 0], traj[i, 1:4], traj[i, 4:7]
    ok, it, law = _solve_at(rec, t0, r, v)
    assert ok
    T = law[peg.PL_TGO]
    y = _fly_open_loop(rec, t0, r, v, law)
    rd = law[peg.PL_RD:peg.PL_RD + 3]
    vd = np.array(from_klm(law[peg.PL_GAM], rec["tgt_v"] * math.cos(rec["tgt_fpa"]),
                           rec["tgt_v"] * math.sin(rec["tgt_fpa"]), 0.0))
    # the predicted cut-off point and velocity are the target's there (r_d, v_d); the flight of the
    # steering over the predicted time to go lands on them to the predictor's accuracy
    dr = np.linalg.norm(y[:3] - rd)
    dv = np.linalg.norm(y[3:] - vd)
    assert abs(np.linalg.norm(rd) - rec["tgt_r"]) < 1e-6 and abs(rd[2]) < 1e-9
    # measured: 2.7 km / 29 m/s at T = 208 s, 207 m / 3.9 m/s at 108 s, 1.4 m / 0.07 m/s at 38 s
    assert dr < 2.5e-6 * T ** 4 + 1e-3 and dv < 5e-6 * T ** 3 + 1e-5, (T, dr, dv)


def test_vacuum_flight_reaches_the_target_and_predicts_its_cutoff_time(vacuum_flight):
    rec, out, traj = vacuum_flight
    assert ev(out) <= 0.1 and abs(out["eps_rl"]) <= 1.0
    # the first solution's time to go (at ignition, from no previous solution) against the flown time
    ok, it, law = _solve_at(rec[0], 0.0, rec[0]["r0"] if rec[0]["drop"] == 0 else traj[traj[:, 0] >= 0][0, 1:4],
                            traj[traj[:, 0] >= 0][0, 4:7])
    from core.guidance import peg

    assert ok and abs(law[peg.PL_TGO] - out["time_of_flight"]) < 0.5


def test_vacuum_steering_follows_the_primer_vector(vacuum_flight):
    """Lawden's necessary condition (tests/test_optimal.py's check): the thrust along the primer."""
    import importlib.util

    from core.reference.optimal import steering_angles_xyz

    spec = importlib.util.spec_from_file_location("t_opt", ROOT / "tests" / "test_optimal.py")
    pytest.importorskip("casadi")
    t_opt = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(t_opt)
    rec, out, traj = vacuum_flight
    traj = traj[traj[:, 0] >= 0.0]
    tm, gp, gy, st = steering_angles_xyz(rec[0], traj)
    rows = np.full(traj.shape[0], np.nan)
    rows[np.searchsorted(traj[:, 0], tm)] = gp
    misfit = t_opt._primer_misfit(rec[0]["mu"], traj[:, 0], traj[:, 1:4], rows)
    # the optimum: < 3e-3 rad; the IGM angle form: > 0.05 rad (tests/test_optimal.py); PEG, re-solved
    # every 5 s on a uniform-field model of the primer: 7.5e-3 rad (0.43 deg)
    assert misfit < 0.01, misfit


# ---- tau from the accelerometer ---------------------------------------------------------------------
def test_sensed_tau_follows_the_true_vehicle():
    """The true engine flows 31 kg/s where the guidance believes 30 (thesis Table 4.9's dispersion):
    with tau from the accelerometer PEG reaches the orbit, with the mass model's tau it does not."""
    rec = peg_records("thesis-mc-nominal", upd=2.0, hold=1.0)  # flight IGM's cycle (thesis-mc-nominal-flight)
    rec["st_mdot"][0, :2] = 31.0
    rec["st_burn"][0, 0] = 4800.0 / 31.0
    sensed = rec.copy()
    sensed["peg_sense_tau"] = 1
    o_model, o_sensed = simulate_batch(np.concatenate([rec, sensed]))
    assert STATUS[int(o_sensed["status"])] == "ok"
    assert ev(o_sensed) <= 0.1 and abs(o_sensed["eps_rl"]) <= 1.0
    # at the last solution (stage 2): the sensed tau is the true m / mdot, the model's is 35 % off
    assert abs(o_sensed["tau_guidance"] / o_sensed["tau_true"] - 1.0) < 2e-3
    assert abs(o_model["tau_guidance"] / o_model["tau_true"] - 1.0) > 0.1
    assert STATUS[int(o_model["status"])] != "ok"


# ---- the Shuttle's use of the free downrange -----------------------------------------------------
def test_shuttle_downrange_form():
    rec = peg_records("thesis-comparison")
    sh = rec.copy()
    sh["peg_downrange"] = PEG_DOWNRANGES["shuttle"]
    high = with_target(sh, 350e3, 5.0)
    o_t, o_s, o_h = simulate_batch(np.concatenate([rec, sh, high]))
    assert STATUS[int(o_s["status"])] == "ok" and ev(o_s) <= 0.1 and abs(o_s["eps_rl"]) <= 1.0
    # lambda . lambda_dot = 0 is not the optimum's condition: it costs propellant (7 kg here)
    assert o_s["propellant_used"] > o_t["propellant_used"] + 1.0
    # from 10 km, 350 km needs turns the Shuttle's form does not follow (the optimum reaches it with 113 kg
    # left, the default form too): a recorded failure, never a crash
    assert STATUS[int(o_h["status"])] in ("guidance_not_converged", "missed_orbit", "ground_impact")


# ---- scenario keys, campaigns, rerun ------------------------------------------------------------------
def test_shipped_peg_scenario_simulates(tmp_path):
    p = mc_in_process("simulate", CAMPAIGNS / "thesis-comparison-peg.toml", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["status"] == "ok" and abs(d["eps_rl"]) < 1.0
    o = simulate_batch(peg_records("thesis-comparison"))[0]
    assert d["propellant_used"] == pytest.approx(float(o["propellant_used"]), abs=1e-9)


@pytest.mark.parametrize("line,message", [
    ('downrange = "shuttles"', "guidance.peg.downrange: must be one of ['shuttle', 'transversality']"),
    ("sensed_tau = 1", "guidance.peg.sensed_tau: must be"),
    ("hold = 2.0", "guidance.peg.hold: unknown key"),
])
def test_bad_peg_keys_are_one_line_exit_2_nothing_written(tmp_path, line, message):
    text = (CAMPAIGNS / "thesis-comparison-peg.toml").read_text()
    assert 'downrange = "transversality"' in text
    key = line.split(" ")[0]
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith(key + " "))
    text = text.replace("[guidance.peg]\n", f"[guidance.peg]\n{line}\n")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    traj = tmp_path / "traj.parquet"
    p = mc_in_process("simulate", bad, "--trajectory", traj)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and message in lines[0], p.stderr
    assert not traj.exists()


def test_campaign_by_overrides_and_rerun(tmp_path, capsys):
    import mc
    from mc.cli import main

    camp = tmp_path / "peg.toml"
    camp.write_text(f"""schema_version = 1
name = "peg-ovr"
scenario = "{CAMPAIGNS / 'thesis-mc-nominal.toml'}"
runs = 8
seed = 3
sampling = "random"

[overrides]
"guidance.law" = "peg"
"guidance.peg.sensed_tau" = true
"guidance.update_period_s" = 2.0
"guidance.hold_time_to_go_s" = 1.0

[[dispersion]]
name = "mdot"
paths = ["vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s"]
distribution = {{ dist = "uniform", half_width = 1.0 }}
""")
    d = tmp_path / "o"
    assert main(["run", str(camp), "--out", str(d), "--quiet"]) == 0
    capsys.readouterr()
    df = mc.load_dataset(d)
    assert (df["status"] == "ok").all()
    assert (df["eps_rl"].abs() <= 1.0).all()
    assert (np.hypot(df["eps_vk"], df["eps_vl"]) <= 0.1).all()
    for rid in (0, 5):
        assert main(["rerun", str(d), "--run", str(rid), "--json"]) == 0
        got = json.loads(capsys.readouterr().out)
        assert got["reproduced"] is True
