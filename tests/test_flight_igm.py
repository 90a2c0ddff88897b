"""Flight-style IGM (issue 5): sensed tau, predicted cut-off, accelerometer model."""
import math
from pathlib import Path

import numpy as np
import pytest

from core.models import rng
from core.params import CUT_MINIMUM, CUT_PREDICTED, LAW_IGM_FLIGHT, LAW_IGM_THESIS, STATUS
from core.flight import simulate_batch
from core.nav.accelerometer import tau_from_dv
from mc.inputs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
FLIGHT = ROOT / "campaigns" / "thesis-mc-nominal-flight.toml"
MDOT = ("vehicle.stage[1].mass_flow_kg_s", "vehicle.stage[2].mass_flow_kg_s")


def _ev(o):
    return np.sqrt(o["eps_vk"] ** 2 + o["eps_vl"] ** 2 + o["eps_vm"] ** 2)


def test_tau_from_dv_is_exact_for_constant_mass_flow():
    # a burn of constant mass flow: m(t) = m1 + mdot (window - t) over the window
    vex, mdot, m_end, window = 3922.66, 31.0, 600.0, 2.0
    tau_end = m_end / mdot
    dv = vex * math.log((m_end + mdot * window) / m_end)
    assert tau_from_dv(dv, window, vex) == pytest.approx(tau_end, rel=1e-12)
    # the first-order form vex / a_mean is biased by about window / 2
    a_mean = dv / window
    assert vex / a_mean - tau_end == pytest.approx(window / 2, rel=0.02)


def test_sensed_tau_converges_to_the_true_vehicle():
    """The guidance's tau equals the true m / mdot of a vehicle it was told wrongly about."""
    sc = load_scenario(FLIGHT)
    truth = {MDOT[0]: [32.0, 28.5, 30.0], MDOT[1]: [32.0, 28.5, 30.0],
             "vehicle.liftoff_mass_kg": [6530.0, 6480.0, 6500.0]}
    o = simulate_batch(sc.records(3, truth=truth))
    assert (o["status"] == 0).all(), [STATUS[s] for s in o["status"]]
    # exact but for the turning of the thrust over the 2 s window: |sum of dv| is a
    # little shorter than the path length (relative deficit ~ (turn angle)^2 / 24)
    assert np.allclose(o["tau_guidance"], o["tau_true"], rtol=5e-4)
    # with a wrong exhaust velocity it estimates the tau that reproduces the sensed
    # velocity gain over its window w with its own vex:
    # tau_g = w / expm1((vex_true / vex_g) ln(1 + w / tau_true))  (~ tau_true vex_g / vex_true)
    isp = np.array([410.0, 395.0, 400.0])
    truth["vehicle.stage[2].isp_s"] = isp
    o = simulate_batch(sc.records(3, truth=truth))
    assert (o["status"] == 0).all()
    w = 2.0
    expect = w / np.expm1(isp / 400.0 * np.log1p(w / o["tau_true"]))
    assert np.allclose(o["tau_guidance"], expect, rtol=5e-4)
    assert not np.allclose(o["tau_guidance"][:2], o["tau_true"][:2], rtol=1e-2)
    # the thesis-style law keeps its nominal tau, which is wrong for the dispersed runs
    R = sc.records(3, truth=truth)
    R["law"] = LAW_IGM_THESIS
    R["cut_mode"] = CUT_MINIMUM
    R["upd"] = 5.0
    R["hold"] = 3.0
    ot = simulate_batch(R)
    assert abs(ot["tau_guidance"][0] / ot["tau_true"][0] - 1) > 0.05


def test_tau_error_follows_a_scale_factor_error():
    """A scale-factor error k makes the sensed velocity gain (1+k) too big: tau comes out smaller."""
    sc = load_scenario(FLIGHT)
    R = sc.records(2, truth={"sensor.scale_factor": [0.0, 0.01]})
    o = simulate_batch(R)
    assert (o["status"] == 0).all()
    # tau = w / expm1(dv/vex): with dv -> 1.01 dv, tau shrinks by about 1 %
    assert o["tau_guidance"][1] / o["tau_true"][1] == pytest.approx(1 / 1.01, rel=2e-3)


def test_predicted_cutoff_matches_the_exactly_located_one():
    """Velocity-based cut-off from sensed acceleration vs the minimum of |eps_v| located exactly."""
    sc = load_scenario(FLIGHT)
    md = np.linspace(28.5, 32.0, 8)
    outs = {}
    for mode in (CUT_PREDICTED, CUT_MINIMUM):
        R = sc.records(len(md), truth={MDOT[0]: md, MDOT[1]: md})
        R["cut_mode"] = mode
        outs[mode] = simulate_batch(R)
    p, m = outs[CUT_PREDICTED], outs[CUT_MINIMUM]
    assert (p["status"] == 0).all() and (m["status"] == 0).all()
    # same trajectory up to the last step: cut-off times within 1 ms, velocities within 5 cm/s
    assert np.abs(p["time_of_flight"] - m["time_of_flight"]).max() < 1e-3
    dv = np.sqrt((p["vx"] - m["vx"]) ** 2 + (p["vy"] - m["vy"]) ** 2 + (p["vz"] - m["vz"]) ** 2)
    assert dv.max() < 0.05
    # and the predicted cut-off leaves at most a few cm/s (a sampled 0.2 s cut-off: ~50 m/s here)
    assert _ev(p).max() < 0.05


def test_flight_law_on_the_thesis_nominal_cases_is_as_accurate():
    for name in ("thesis-comparison", "thesis-scenario-1", "thesis-scenario-2", "thesis-mc-nominal"):
        sc = load_scenario(ROOT / "campaigns" / f"{name}.toml")
        base = simulate_batch(sc.records(1))[0]
        R = sc.records(1)
        R["law"] = LAW_IGM_FLIGHT
        R["cut_mode"] = CUT_PREDICTED
        R["upd"] = 2.0
        R["hold"] = 1.0
        f = simulate_batch(R)[0]
        assert f["status"] == 0 and base["status"] == 0
        for k in ("eps_rl", "eps_rm"):
            assert abs(f[k]) <= 1.0, (name, k, f[k])
        for k in ("eps_vk", "eps_vl", "eps_vm"):
            assert abs(f[k]) <= 0.1, (name, k, f[k])
        assert abs(f["eps_rl"]) <= abs(base["eps_rl"]) + 0.05, name


def test_flight_law_fixes_the_mass_flow_dispersion():
    sc = load_scenario(FLIGHT)
    md = np.linspace(28.5, 32.0, 8)
    o = simulate_batch(sc.records(len(md), truth={MDOT[0]: md, MDOT[1]: md}))
    assert (o["status"] == 0).all()
    assert _ev(o).max() < 0.05 and np.abs(o["eps_rl"]).max() < 1.0
    R = sc.records(len(md), truth={MDOT[0]: md, MDOT[1]: md})
    R["law"] = LAW_IGM_THESIS
    R["cut_mode"] = CUT_MINIMUM
    R["upd"] = 5.0
    R["hold"] = 3.0
    t = simulate_batch(R)
    assert np.nanmax(_ev(t)) > 100 * _ev(o).max()


def test_sensor_noise_is_reproducible_per_run_and_seed():
    sc = load_scenario(FLIGHT)
    truth = {"sensor.noise_m_s2": [0.05] * 4}
    seeds = np.array([11, 11, 12, 13])
    o = simulate_batch(sc.records(4, truth=truth, seeds=seeds))
    assert (o["status"] == 0).all()
    assert o[0].tobytes() == o[1].tobytes()  # same seed: bit-identical outputs
    assert o["eps_vk"][0] != o["eps_vk"][2] and o["eps_vk"][2] != o["eps_vk"][3]
    # order and batch independence: run alone gives the same bits
    alone = simulate_batch(sc.records(1, truth={"sensor.noise_m_s2": [0.05]}, seeds=[12]))
    assert alone[0].tobytes() == o[2].tobytes()


def test_counter_based_normal_deviates():
    x = np.array([rng.normal(2024, i) for i in range(100_000)])
    assert abs(x.mean()) < 0.015 and abs(x.std() - 1) < 0.01
    assert abs((x ** 4).mean() - 3) < 0.1
    # independent of call order
    assert rng.normal(2024, 500) == x[500]
    assert rng.normal(2025, 500) != x[500]


def test_errors_grow_with_accelerometer_bias():
    """Worse sensors, bigger insertion errors (bias along the thrust makes tau and cut-off wrong)."""
    sc = load_scenario(FLIGHT)
    b = np.array([0.0, 1e-3, 1e-2, 1e-1])
    o = simulate_batch(sc.records(len(b), truth={"sensor.bias_m_s2.x": b * 0.0 + b,
                                                "sensor.bias_m_s2.y": b}))
    assert (o["status"] == 0).all()
    ev = _ev(o)
    assert ev[3] > ev[2] > ev[1]
