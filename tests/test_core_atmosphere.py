"""core.atmosphere against the published U.S. Standard Atmosphere 1976.

Reference: *U.S. Standard Atmosphere, 1976*, NOAA-S/T 76-1562 (NASA-TM-X-74335),
Washington DC 1976, Table I ("geometric altitude, SI units"): temperature (K),
pressure (Pa) and density (kg/m^3) at geometric altitude Z.  The rows below are
transcribed from that table (5 significant digits as printed); they are data,
not output of our code.  Layer-base pressures at the geopotential heights
H_b = 11, 20, 32, 47, 51, 71 km are the standard's Table 4 values.
"""
import math

import numpy as np
import pytest

from core.models.atmosphere import atmosphere, geopotential, speed_of_sound

#: flies nothing and starts no process that does (its own small kernels only): runs while the session
#: compiles the flight's kernels
pytestmark = pytest.mark.flight_free

# Z (km): (T K, p Pa, rho kg/m^3) -- NOAA-S/T 76-1562 Table I
TABLE_I = {
    0: (288.150, 1.01325e5, 1.2250e0),
    1: (281.651, 8.9876e4, 1.1117e0),
    2: (275.154, 7.9501e4, 1.0066e0),
    3: (268.659, 7.0121e4, 9.0925e-1),
    5: (255.676, 5.4048e4, 7.3643e-1),
    8: (236.215, 3.5651e4, 5.2579e-1),
    10: (223.252, 2.6500e4, 4.1351e-1),
    11: (216.774, 2.2700e4, 3.6480e-1),
    15: (216.650, 1.2111e4, 1.9476e-1),
    20: (216.650, 5.5293e3, 8.8910e-2),
    25: (221.552, 2.5492e3, 4.0084e-2),
    30: (226.509, 1.1970e3, 1.8410e-2),
    32: (228.490, 8.8906e2, 1.3555e-2),
    35: (236.513, 5.7459e2, 8.4634e-3),
    40: (250.350, 2.8714e2, 3.9957e-3),
    45: (264.164, 1.4910e2, 1.9663e-3),
    50: (270.650, 7.9779e1, 1.0269e-3),
    55: (260.771, 4.2525e1, 5.6810e-4),
    60: (247.021, 2.1958e1, 3.0968e-4),
    65: (233.292, 1.0929e1, 1.6321e-4),
    70: (219.585, 5.2209e0, 8.2829e-5),
    75: (208.399, 2.3881e0, 3.9921e-5),
    80: (198.639, 1.0524e0, 1.8458e-5),
    84: (190.841, 5.3105e-1, 9.6940e-6),
    85: (188.893, 4.4568e-1, 8.2196e-6),
}

# geopotential base height (m): base pressure (Pa) -- NOAA-S/T 76-1562 Table 4
LAYER_BASE_P = {11000.0: 22632.06, 20000.0: 5474.889, 32000.0: 868.0187,
                47000.0: 110.9063, 51000.0: 66.93887, 71000.0: 3.956420}
R0 = 6356766.0  # m, the standard's effective Earth radius for geopotential height


@pytest.mark.parametrize("z_km", sorted(TABLE_I))
def test_table_I_density_temperature_pressure(z_km):
    T_ref, p_ref, rho_ref = TABLE_I[z_km]
    T, p, rho = atmosphere(z_km * 1000.0)
    assert rho == pytest.approx(rho_ref, rel=5e-3), f"density at {z_km} km"
    assert p == pytest.approx(p_ref, rel=5e-3), f"pressure at {z_km} km"
    # above 80 km the table's kinetic temperature differs from the molecular-scale
    # temperature by the M/M0 factor (< 0.04 %); 0.1 % covers it
    assert T == pytest.approx(T_ref, rel=1e-3), f"temperature at {z_km} km"


@pytest.mark.parametrize("H_b", sorted(LAYER_BASE_P))
def test_layer_base_pressures_and_continuity(H_b):
    z = R0 * H_b / (R0 - H_b)  # geometric altitude of the geopotential base
    assert geopotential(z) == pytest.approx(H_b, abs=1e-6)
    T_lo, p_lo, rho_lo = atmosphere(z - 1e-3)
    T_hi, p_hi, rho_hi = atmosphere(z + 1e-3)
    assert p_hi == pytest.approx(LAYER_BASE_P[H_b], rel=1e-5)
    # continuous across the layer boundary
    assert T_hi == pytest.approx(T_lo, rel=1e-6)
    assert p_hi == pytest.approx(p_lo, rel=1e-6)
    assert rho_hi == pytest.approx(rho_lo, rel=1e-6)


def test_hydrostatic_and_gas_law():
    """dp/dH = -rho g0 (geopotential) and p = rho R T, at many altitudes (independent of tables)."""
    for z in np.linspace(500.0, 85500.0, 60):
        T, p, rho = atmosphere(z)
        assert p == pytest.approx(rho * 287.053 * T, rel=1e-12)
        dz = 1.0
        _, p1, _ = atmosphere(z - dz)
        _, p2, _ = atmosphere(z + dz)
        dH = geopotential(z + dz) - geopotential(z - dz)
        assert (p2 - p1) / dH == pytest.approx(-rho * 9.80665, rel=1e-5), f"hydrostatic at {z} m"


def test_zero_density_above_86_km():
    for z in (86000.0 + 1.0, 90000.0, 120000.0, 270000.0, 1.0e7):
        T, p, rho = atmosphere(z)
        assert rho == 0.0 and p == 0.0, f"atmosphere not empty at {z} m"
        assert T > 0.0
    # and not zero just below
    assert atmosphere(85900.0)[2] > 0.0
    # 86 km geometric = 84 852 m geopotential (the model's top)
    assert geopotential(86000.0) == pytest.approx(84852.0, abs=0.5)


def test_monotonic_density():
    z = np.linspace(0.0, 85999.0, 2000)
    rho = np.array([atmosphere(v)[2] for v in z])
    assert np.all(np.diff(rho) < 0.0)


def test_speed_of_sound():
    # sea level: 340.294 m/s (Table I prints 340.29)
    assert speed_of_sound(288.15) == pytest.approx(340.29, abs=0.005)
    for T in (186.946, 216.65, 250.0, 288.15):
        assert speed_of_sound(T) == pytest.approx(math.sqrt(1.4 * 287.053 * T), rel=1e-14)
    # Table I speed of sound: 11 km 295.15 m/s, 20 km 295.07 m/s, 50 km 329.80 m/s
    for z, a_ref in ((11000.0, 295.15), (20000.0, 295.07), (50000.0, 329.80)):
        assert speed_of_sound(atmosphere(z)[0]) == pytest.approx(a_ref, abs=0.05)


def test_tabulated_atmosphere_matches_the_exact_equations():
    """The run loop's table (core.models.atmosphere.density_sound) against the exact layer equations."""
    from core.models.atmosphere import atmosphere, density_sound, speed_of_sound

    hs = np.concatenate([np.linspace(0.0, 85_999.0, 43_001), [11_000.0, 20_000.0, 32_000.0, 47_000.0]])
    rho_t = np.empty_like(hs)
    a_t = np.empty_like(hs)
    rho_x = np.empty_like(hs)
    a_x = np.empty_like(hs)
    for k, h in enumerate(hs):
        T, p, rho = atmosphere(h)
        rho_x[k] = rho
        a_x[k] = speed_of_sound(T)
        rho_t[k], a_t[k] = density_sound(h)
    assert np.max(np.abs(rho_t / rho_x - 1.0)) < 1e-5
    assert np.max(np.abs(a_t / a_x - 1.0)) < 1e-6
    for h in (86_000.0, 86_000.5, 120_000.0):
        assert density_sound(h)[0] == 0.0
