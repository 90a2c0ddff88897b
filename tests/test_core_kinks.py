"""Steps that cross a jump or a kink of the right-hand side (core.flight.kinks.resolve_kinks).

Inside the atmosphere the model's right-hand side has a jump (density to zero at the 86 km top)
and kinks (the 1976 lapse rate changes at each layer base; Cd is linear between Mach
breakpoints).  A plain RK4 step straddling one loses its order.  Each test puts one such
crossing inside a 0.2 s step and compares the resolved step with an independent reference: the
same model integrated with 20,000 plain RK4 steps of 10 us (whose own straddling step then costs
at most ~1e-9 m/s; a smooth 0.2 s step agrees with it to ~5e-9 m/s, the floor of this check).
The unresolved single step is checked to be 100 times worse or more (1e-6 to 7e-5 m/s), so the
test would catch a resolution that does nothing.
"""
import math

import numpy as np
import pytest

import core.flight.kinks as sim  # the kink resolution
from core.nav.ins import NI
from core.guidance.igm import NSL, SL_CG, SL_P0, SL_SG
from core.dynamics import NS, rk4_step

from conftest import scenario_records

H = 0.2  # s, the project's default step
F = 30.0 * 3922.66  # N, stage-2-like thrust
MDOT = 30.0  # kg/s


def _rec():
    return scenario_records("thesis-mc-nominal")[0]


def _state(rec, alt, vr, vt, m=3000.0):
    """State at altitude ``alt`` (m) above the point (0, re, 0) with radial / horizontal speed."""
    s = np.zeros(NS)
    s[1] = rec["re"] + alt
    s[3] = vt
    s[4] = vr
    s[6] = m
    return s


def _law(pitch):
    law = np.zeros(NSL)
    law[SL_CG] = 1.0
    law[SL_SG] = 0.0
    law[SL_P0] = pitch  # klm pitch from the local horizontal (k = x, l = y at Gamma = 0)
    return law


def _resolve(rec, s, F, mdot, law, thrusting, out, sx, sy):
    """The step of length H from (0, s) in ``out`` re-taken at its kinks (held thrust, perfect navigation)."""
    thr = (F, mdot, 0.0, 0.0, 0.0, thrusting, False, False, False, False, 0)  # held thrust
    return sim.resolve_kinks(rec, int(rec["law"]), 0.0, s, H, thr, law, out, sx, sy, np.zeros(NI), np.zeros((1, 1)),
                             np.zeros(6))


def _fine(rec, s, law, thrusting, n=20000):
    a = s.copy()
    b = np.empty(NS)
    h = H / n
    for i in range(n):
        rk4_step(rec, i * h, a, h, F if thrusting else 0.0, MDOT if thrusting else 0.0, law, thrusting, b)
        a, b = b, a
    return a


def _compare(rec, s, law, thrusting):
    fa = F if thrusting else 0.0
    md = MDOT if thrusting else 0.0
    plain = np.empty(NS)
    rk4_step(rec, 0.0, s, H, fa, md, law, thrusting, plain)
    resolved = plain.copy()
    sx = np.empty(NS)
    sy = np.empty(NS)
    extra = _resolve(rec, s, fa, md, law, thrusting, resolved, sx, sy)
    ref = _fine(rec, s, law, thrusting)
    dv_plain = np.linalg.norm(plain[3:6] - ref[3:6])
    dv_res = np.linalg.norm(resolved[3:6] - ref[3:6])
    dr_res = np.linalg.norm(resolved[0:3] - ref[0:3])
    return extra, dv_plain, dv_res, dr_res


def _mach(rec, s):
    return sim.mach_at(rec, s)


@pytest.mark.parametrize("up", [True, False])
def test_step_across_the_top_of_the_atmosphere(up):
    rec = _rec()
    top = sim.Z_ATMO_TOP
    # ascending from 100 m below at 1000 m/s, or falling from 100 m above
    s = _state(rec, top - 100.0 if up else top + 100.0, 1000.0 if up else -1000.0, 2500.0)
    law = _law(0.4)
    extra, dv_plain, dv_res, dr_res = _compare(rec, s, law, True)
    assert extra >= 1
    assert dv_res < 1e-8, f"resolved step {dv_res:.2e} m/s from the fine reference"
    assert dr_res < 3e-8
    assert dv_plain > 100 * dv_res and dv_plain > 1e-5, f"plain step {dv_plain:.2e} m/s"


def test_step_across_a_cd_breakpoint():
    rec = _rec()
    # Mach just below 3.0 at 30 km, thrust along the velocity: Mach rises through the breakpoint
    bp = 3.0
    assert bp in list(rec["cd_mach"][: rec["n_cd"]])
    s0 = _state(rec, 30000.0, 0.0, 1.0)
    a = sim.mach_at(rec, s0)  # Mach of 1 m/s: 1 / speed of sound
    s = _state(rec, 30000.0, 0.0, (bp - 0.008) / a, m=1500.0)
    law = _law(0.0)
    extra, dv_plain, dv_res, dr_res = _compare(rec, s, law, True)
    assert extra >= 2
    assert dv_res < 1e-8, f"resolved step {dv_res:.2e} m/s from the fine reference"
    assert dr_res < 3e-8
    assert dv_plain > 100 * dv_res and dv_plain > 1e-6, f"plain step {dv_plain:.2e} m/s"


def test_step_across_a_layer_base():
    rec = _rec()
    zb = sim.KINK_Z[2]  # 32 km geopotential layer base, geometric altitude
    s = _state(rec, zb - 60.0, 600.0, 900.0)
    law = _law(0.6)
    extra, dv_plain, dv_res, dr_res = _compare(rec, s, law, True)
    assert extra >= 1
    assert dv_res < 1e-8, f"resolved step {dv_res:.2e} m/s from the fine reference"
    assert dr_res < 3e-8
    assert dv_plain > 100 * dv_res and dv_plain > 1e-6, f"plain step {dv_plain:.2e} m/s"


def test_smooth_step_is_left_alone():
    """A step that crosses nothing is not touched (bit for bit)."""
    rec = _rec()
    s = _state(rec, 25000.0, 300.0, 1000.0)
    law = _law(0.3)
    out = np.empty(NS)
    rk4_step(rec, 0.0, s, H, F, MDOT, law, True, out)
    before = out.copy()
    extra = _resolve(rec, s, F, MDOT, law, True, out, np.empty(NS), np.empty(NS))
    assert extra == 0
    assert np.array_equal(out, before)


def test_guided_flight_converges_at_the_default_step():
    """The insertion state at 0.2 s within 0.1 mm of the same flight at 0.0025 s steps."""
    from core.flight import simulate_batch

    recs = scenario_records("thesis-mc-nominal", 2)
    recs["dt"] = [0.0025, 0.2]
    out = simulate_batch(recs)
    assert np.all(out["status"] == 0)
    r = np.stack([out["rx"], out["ry"], out["rz"]], axis=1)
    v = np.stack([out["vx"], out["vy"], out["vz"]], axis=1)
    assert np.linalg.norm(r[1] - r[0]) < 1e-4
    assert np.linalg.norm(v[1] - v[0]) < 1e-7
    assert math.isclose(out["time_of_flight"][0], out["time_of_flight"][1], abs_tol=1e-6)


def test_e_guidance_converges_at_the_default_step():
    """E guidance (commanded thrust, throttled) crosses the same kinks through the same loop: its
    insertion state at 0.2 s within 0.1 mm and 1e-6 m/s of the flight at 0.0125 s steps (before the
    one loop split its steps at no kink: 7.7 mm and 2e-4 m/s), its propellant within 1e-6 kg."""
    from core.flight import simulate_batch

    recs = scenario_records("thesis-comparison-e-guidance", 2)
    recs["dt"] = [0.0125, 0.2]
    out = simulate_batch(recs)
    assert np.all(out["status"] == 0)
    r = np.stack([out["rx"], out["ry"], out["rz"]], axis=1)
    v = np.stack([out["vx"], out["vy"], out["vz"]], axis=1)
    assert np.linalg.norm(r[1] - r[0]) < 1e-4
    assert np.linalg.norm(v[1] - v[0]) < 1e-6
    assert abs(out["propellant_used"][1] - out["propellant_used"][0]) < 1e-6
